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
/// Type parameters go in `<..>` as usual; const parameters follow in brackets:
/// `fn f<K: SphKernel> [const C: bool] (k: &K) -> f32 { .. }`.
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
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident <$($g:ident : $bound:path),+> $([$(const $c:ident : $ct:ty),+])?
        ($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name<$($g: $bound),+ $($(, const $c: $ct)+)?>($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body<$($g: $bound),+ $($(, const $c: $ct)+)?>($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn wide<$($g: $bound),+ $($(, const $c: $ct)+)?>($($arg: $ty),*) -> $ret {
                body::<$($g),+ $($(, $c)+)?>($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide_available() {
                // SAFETY: `wide` only enables the `avx2` and `fma` target features, which
                // `wide_available` has checked this CPU supports.
                return unsafe { wide::<$($g),+ $($(, $c)+)?>($($arg),*) };
            }
            body::<$($g),+ $($(, $c)+)?>($($arg),*)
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

/// Bit `l` set where `d2[l] < r2` (false for NaN, as `<`).
///
/// On x86-64 two SSE compares and `movmskps` (SSE is part of the baseline, so this needs
/// no detection); LLVM turns the portable loop into a long chain of shuffles instead.
#[inline(always)]
pub fn below(d2: &[f32; LANES], r2: f32) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cmplt_ps, _mm_loadu_ps, _mm_movemask_ps, _mm_set1_ps};
        // SAFETY: SSE is enabled on every x86-64 target; the two unaligned loads read
        // `d2[0..4]` and `d2[4..8]`, inside the array.
        unsafe {
            let r = _mm_set1_ps(r2);
            let lo = _mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(d2.as_ptr()), r));
            let hi = _mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(d2.as_ptr().add(4)), r));
            (lo | (hi << 4)) as u32
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    below_portable(d2, r2)
}

/// [`below`] as a plain loop (the reference the tests compare it with).
#[inline(always)]
pub fn below_portable(d2: &[f32; LANES], r2: f32) -> u32 {
    let mut mask = 0u32;
    for (l, d) in d2.iter().enumerate() {
        mask |= ((*d < r2) as u32) << l;
    }
    mask
}

/// Cell-ordered coordinates as separate x / y / z arrays, so `LANES` consecutive points
/// load as one vector per axis. Each array holds `LANES` entries more than there are
/// points, far away ([`FAR`]), so a block of lanes may start at any point: the filters
/// never need a scalar tail.
#[derive(Debug, Clone, Default)]
pub struct SoaPoints {
    /// x of each point, then the padding.
    pub x: Vec<f32>,
    /// y of each point, then the padding.
    pub y: Vec<f32>,
    /// z of each point, then the padding.
    pub z: Vec<f32>,
}

/// The coordinate of the padding: far enough that a squared distance to it overflows to
/// infinity, finite so that a zero weight times an offset to it is zero, not NaN.
pub const FAR: f32 = 1e30;

impl SoaPoints {
    /// Resizes the three arrays to `n` points plus the padding (no allocation once grown);
    /// the points keep their values up to `n`, the padding is reset.
    pub fn resize(&mut self, n: usize) {
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            if v.capacity() < n + LANES {
                // Exactly what is needed (no doubling: the copy is 12 bytes a point).
                v.reserve_exact(n + LANES - v.len());
            }
            v.resize(n, 0.0);
            v.extend_from_slice(&[FAR; LANES]);
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len().saturating_sub(LANES)
    }

    /// No point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes held (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.x.capacity() + self.y.capacity() + self.z.capacity()) * 4
    }

    /// Squared distances from `q` to the points `k..k + LANES`, and which of them are
    /// below `r2` and before `end` (bit `l` for point `k + l`). The filters below are
    /// loops over these blocks; a hot caller can write the loop itself (a closure the
    /// compiler does not inline loses the wide instructions).
    #[inline(always)]
    pub fn block(&self, k: usize, end: usize, q: glam::Vec3, r2: f32) -> ([f32; LANES], u32) {
        let x: &[f32; LANES] = self.x[k..k + LANES].try_into().unwrap();
        let y: &[f32; LANES] = self.y[k..k + LANES].try_into().unwrap();
        let z: &[f32; LANES] = self.z[k..k + LANES].try_into().unwrap();
        let mut d2 = [0.0f32; LANES];
        for l in 0..LANES {
            let dx = q.x - x[l];
            let dy = q.y - y[l];
            let dz = q.z - z[l];
            d2[l] = dx * dx + dy * dy + dz * dz;
        }
        let mut mask = below(&d2, r2);
        let live = end - k;
        if live < LANES {
            mask &= (1u32 << live) - 1;
        }
        (d2, mask)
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
        let mut k = range.start;
        while k < range.end {
            let (d2, mut mask) = self.block(k, range.end, q, r2);
            while mask != 0 {
                let l = mask.trailing_zeros() as usize;
                f(k + l, d2[l]);
                mask &= mask - 1;
            }
            k += LANES;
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
        assert_eq!(s.len(), n);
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
    fn lane_mask_matches_the_plain_comparison() {
        let vals = [
            0.0,
            -0.0,
            0.5,
            1.0,
            f32::NAN,
            f32::INFINITY,
            -1.0,
            f32::MIN_POSITIVE,
            1.0 - f32::EPSILON,
        ];
        for a in 0..vals.len() {
            for r2 in [0.0, 1.0, f32::INFINITY, f32::NAN] {
                let d2: [f32; LANES] = std::array::from_fn(|l| vals[(a + 3 * l) % vals.len()]);
                assert_eq!(below(&d2, r2), below_portable(&d2, r2), "{d2:?} < {r2}");
            }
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
