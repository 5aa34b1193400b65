//! Wide instructions for the hot loops, chosen at run time.
//!
//! The loops are written once, in plain safe Rust over fixed-width lanes (`[f32; LANES]`),
//! which LLVM turns into vector instructions. [`wide_fn!`](crate::wide_fn) compiles a
//! function a second time with AVX2 and FMA enabled and calls that one when the CPU has
//! them (checked once, at run time), so the portable build (x86-64 baseline, SSE2) still
//! gets 8-wide vectors on the machines that have them. Both versions perform the same
//! IEEE operations in the same order (Rust never contracts a multiply and an add into an
//! FMA on its own), so they give the same bits: `tests` compare them. Setting the
//! environment variable `BEVY_FLUID_MORPH_NO_SIMD` forces the baseline path (for
//! comparisons).

/// Lanes of the candidate filters (8 f32 = one AVX2 register).
pub const LANES: usize = 8;

/// Defines a function whose body is compiled twice: for the baseline and with AVX2 + FMA
/// enabled; a call takes the second where the CPU has them ([`wide_available`], checked
/// once). Write the whole hot loop in the body (what it inlines gets the wider
/// instructions; mark the helpers it calls `#[inline(always)]`). Both versions perform the
/// same IEEE operations in the same order, so they give the same bits.
///
/// ```
/// bevy_fluid_morph::wide_fn! {
///     /// Sum of squares.
///     pub fn sum_sq(x: &[f32]) -> f32 {
///         x.iter().map(|v| v * v).sum()
///     }
/// }
/// assert_eq!(sum_sq(&[1.0, 2.0]), 5.0);
/// ```
#[macro_export]
macro_rules! wide_fn {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident ($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn wide($($arg: $ty),*) -> $ret {
                body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide_available() {
                // SAFETY: `wide` only enables the `avx2` and `fma` target features, which
                // `wide_available` has checked this CPU supports.
                return unsafe { wide($($arg),*) };
            }
            body($($arg),*)
        }
    };
}

/// Whether the functions of [`wide_fn!`](crate::wide_fn) take the AVX2 + FMA path on this
/// CPU (and the override `BEVY_FLUID_MORPH_NO_SIMD` is not set).
pub fn wide_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static WIDE: OnceLock<bool> = OnceLock::new();
        *WIDE.get_or_init(|| {
            std::env::var_os("BEVY_FLUID_MORPH_NO_SIMD").is_none()
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Cell-ordered coordinates as separate x / y / z arrays, so `LANES` consecutive points
/// load as one vector per axis.
#[derive(Debug, Clone, Default)]
pub struct SoaPoints {
    /// x of each point.
    pub x: Vec<f32>,
    /// y of each point.
    pub y: Vec<f32>,
    /// z of each point.
    pub z: Vec<f32>,
}

impl SoaPoints {
    /// Resizes the three arrays to `n` points (no allocation once grown).
    pub fn resize(&mut self, n: usize) {
        self.x.resize(n, 0.0);
        self.y.resize(n, 0.0);
        self.z.resize(n, 0.0);
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// No point.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Bytes held (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.x.capacity() + self.y.capacity() + self.z.capacity()) * 4
    }

    /// Calls `f(k, d2)` for every point `k` in `range` with `d2 = |q - p_k|^2 < r2`, in
    /// increasing `k`. `d2` is computed as `(dx dx + dy dy) + dz dz` with `d = q - p_k`,
    /// the same bits as `glam::Vec3::length_squared` of the difference.
    #[inline(always)]
    pub fn for_each_within(
        &self,
        range: std::ops::Range<usize>,
        q: glam::Vec3,
        r2: f32,
        mut f: impl FnMut(usize, f32),
    ) {
        let (xs, ys, zs) = (
            &self.x[range.clone()],
            &self.y[range.clone()],
            &self.z[range.clone()],
        );
        let n = xs.len();
        let full = n - n % LANES;
        let mut k = 0;
        while k < full {
            let x: &[f32; LANES] = xs[k..k + LANES].try_into().unwrap();
            let y: &[f32; LANES] = ys[k..k + LANES].try_into().unwrap();
            let z: &[f32; LANES] = zs[k..k + LANES].try_into().unwrap();
            let mut d2 = [0.0f32; LANES];
            for l in 0..LANES {
                let dx = q.x - x[l];
                let dy = q.y - y[l];
                let dz = q.z - z[l];
                d2[l] = dx * dx + dy * dy + dz * dz;
            }
            let mut mask = 0u32;
            for (l, d) in d2.iter().enumerate() {
                mask |= ((*d < r2) as u32) << l;
            }
            while mask != 0 {
                let l = mask.trailing_zeros() as usize;
                f(range.start + k + l, d2[l]);
                mask &= mask - 1;
            }
            k += LANES;
        }
        for k in full..n {
            let dx = q.x - xs[k];
            let dy = q.y - ys[k];
            let dz = q.z - zs[k];
            let d2 = dx * dx + dy * dy + dz * dz;
            if d2 < r2 {
                f(range.start + k, d2);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn points(n: usize) -> (Vec<Vec3>, SoaPoints) {
        // A deterministic cloud (no rand dependency): a scrambled lattice.
        let p: Vec<Vec3> = (0..n)
            .map(|i| {
                let h = (i as u32).wrapping_mul(2_654_435_761);
                Vec3::new(
                    (h % 1000) as f32 * 1e-3,
                    ((h >> 10) % 1000) as f32 * 1e-3,
                    ((h >> 20) % 1000) as f32 * 1e-3,
                )
            })
            .collect();
        let mut s = SoaPoints::default();
        s.resize(n);
        for (k, q) in p.iter().enumerate() {
            (s.x[k], s.y[k], s.z[k]) = (q.x, q.y, q.z);
        }
        (p, s)
    }

    fn filtered(s: &SoaPoints, range: std::ops::Range<usize>, q: Vec3) -> Vec<(usize, u32)> {
        let mut out = Vec::new();
        s.for_each_within(range, q, 0.09, |k, d2| out.push((k, d2.to_bits())));
        out
    }

    crate::wide_fn! {
        fn filtered_wide(s: &SoaPoints, range: std::ops::Range<usize>, q: Vec3) -> Vec<(usize, u32)> {
            filtered(s, range, q)
        }
    }

    #[test]
    fn filter_matches_the_scalar_distance_test_bit_for_bit() {
        let (p, s) = points(1000);
        for (qi, range) in [
            (3usize, 0..1000),
            (500, 17..530),
            (999, 990..997),
            (0, 5..5),
        ] {
            let q = p[qi] + Vec3::new(0.01, -0.02, 0.005);
            let want: Vec<(usize, u32)> = range
                .clone()
                .filter_map(|k| {
                    let d2 = (q - p[k]).length_squared();
                    (d2 < 0.09).then_some((k, d2.to_bits()))
                })
                .collect();
            assert!(!want.is_empty() || range.is_empty());
            // Baseline and wide versions, each against the scalar test.
            let base = filtered(&s, range.clone(), q);
            let wide = filtered_wide(&s, range.clone(), q);
            assert_eq!(base, want);
            assert_eq!(wide, want);
        }
    }
}
