//! The machine a benchmark ran on, printed above every table (the VM's CPU differs
//! between sessions; only numbers from the same CPU compare).

/// `model name` of the first CPU in `/proc/cpuinfo`, the thread count rayon uses, and
/// whether the AVX2 + FMA paths of the hot loops are taken.
pub fn describe() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    format!(
        "CPU: {model}, {} threads, wide (AVX2 + FMA) paths: {}",
        rayon::current_num_threads(),
        bevy_fluid_morph::simd::wide_available()
    )
}
