//! Counts of the lattice and surface samplings (how many particles a block, a box's surface
//! or a sphere's surface gets at a spacing): shared by the scene's validation, which
//! estimates a scene's size before building it, and the samplers, which must agree with it.

/// Lattice sites per axis for an extent at spacing `d`: `floor(extent / d)`, tolerant to
/// rounding (an extent of exactly `n d` gives `n`).
pub fn lattice_count(extent: f32, d: f32) -> u64 {
    let n = (extent as f64 / d as f64 + 1e-4).floor();
    if n.is_finite() && n > 0.0 {
        n.min(u64::MAX as f64 / 4.0) as u64
    } else {
        0
    }
}

/// Intervals per axis of a surface sampling at spacing at most `d`.
pub fn surface_intervals(extent: f32, d: f32) -> u64 {
    let n = (extent as f64 / d as f64 - 1e-4).ceil();
    if n.is_finite() && n >= 1.0 {
        n.min(1e12) as u64
    } else {
        1
    }
}

/// Number of lattice points on the surface of a box with `n` intervals per axis.
pub fn box_surface_count(n: [u64; 3]) -> u64 {
    let all = (n[0] as f64 + 1.0) * (n[1] as f64 + 1.0) * (n[2] as f64 + 1.0);
    let inner =
        (n[0] as f64 - 1.0).max(0.0) * (n[1] as f64 - 1.0).max(0.0) * (n[2] as f64 - 1.0).max(0.0);
    (all - inner).min(u64::MAX as f64 / 4.0) as u64
}

/// Points of the Fibonacci sampling of a sphere of radius `r` at spacing `d`.
pub fn sphere_surface_count(r: f32, d: f32) -> u64 {
    let n = (4.0 * std::f64::consts::PI * (r as f64 / d as f64).powi(2)).ceil();
    n.clamp(1.0, u64::MAX as f64 / 4.0) as u64
}
