//! The machine a benchmark ran on, printed above every table (the VM's CPU differs
//! between sessions; only numbers from the same CPU compare).

/// `model name` of the first CPU in `/proc/cpuinfo` with its family and model (a VM
/// often names only the vendor, "AMD EPYC", and the family tells a Zen 1 from a Zen 5),
/// whether it has AVX-512, the thread count rayon uses, and whether the AVX2 + FMA paths
/// of the hot loops are taken.
pub fn describe() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    // The first CPU's `key : value` lines (the key padded with tabs).
    let field = |key: &str| {
        info.lines()
            .take_while(|l| !l.trim().is_empty())
            .find_map(|l| {
                let (k, v) = l.split_once(':')?;
                (k.trim() == key).then(|| v.trim().to_string())
            })
    };
    let model = field("model name").unwrap_or_else(|| "unknown CPU".to_string());
    let family = match (field("cpu family"), field("model")) {
        (Some(f), Some(m)) => format!(" (family {f} model {m})"),
        _ => String::new(),
    };
    let avx512 = field("flags").is_some_and(|f| f.split_whitespace().any(|x| x == "avx512f"));
    format!(
        "CPU: {model}{family}, AVX-512: {avx512}, {} threads, wide (AVX2 + FMA) paths: {}",
        rayon::current_num_threads(),
        bevy_fluid_morph::simd::wide_available()
    )
}
