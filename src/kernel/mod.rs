//! SPH smoothing kernels as pure functions.
//!
//! One support-radius convention everywhere in this crate: `h` is the **support radius**,
//! the distance at which a kernel and its gradient become exactly zero (`W(r, h) = 0` for
//! `r >= h`). With particle spacing `d`, scenes default to `h = 2 d`
//! ([`crate::scene::FluidSpec::support_factor`]). This is the convention of SPlisHSPlasH
//! (support radius = 4 particle radii).
//!
//! Kernels are small `Copy` structs with their normalisation precomputed; the hot loops are
//! generic over [`SphKernel`] so each kernel is monomorphised, with no branch per evaluation.

mod cubic_spline;
mod wendland;

pub use cubic_spline::CubicSpline;
pub use wendland::WendlandC2;

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// A radially symmetric smoothing kernel with compact support.
pub trait SphKernel: Copy + Send + Sync + 'static {
    /// Builds the kernel for the support radius `h` (metres).
    fn new(h: f32) -> Self;
    /// The support radius `h` (metres).
    fn support(&self) -> f32;
    /// `W(r)` for a distance `r >= 0` (1/m^3); zero for `r >= h`.
    fn w(&self, r: f32) -> f32;
    /// `W(0)`, the self contribution.
    fn w_zero(&self) -> f32;
    /// `grad W(x)` for the offset `x = x_i - x_j` whose length is `r` (1/m^4).
    /// Points from `x_i` towards `x_j` (the kernel decreases outwards); zero at `r = 0`
    /// and for `r >= h`.
    fn grad_w(&self, x: Vec3, r: f32) -> Vec3;
    /// `W` of `LANES` distances at once, as plain lane arithmetic (multiplies, adds and
    /// `max`, no branch), so that a loop over lanes compiles to vector instructions. The
    /// same function as [`SphKernel::w`], rounded differently (within a few ulps of
    /// `W(0)`); zero at and beyond the support, and for an infinite distance.
    fn w_lanes(&self, r: &[f32; crate::simd::LANES]) -> [f32; crate::simd::LANES];
    /// [`SphKernel::w`] and [`SphKernel::grad_w`] of `LANES` offsets `(x, y, z)` with
    /// lengths `r` at once, bit for bit the scalar functions' values in every lane (the
    /// same operations in the same order, the pieces chosen by selects instead of
    /// branches, so that a loop over lanes compiles to vector instructions): the kernel
    /// values and the gradients' three components.
    #[inline(always)]
    fn w_grad_lanes(&self, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 4] {
        let mut out = [[0.0; crate::simd::LANES]; 4];
        for l in 0..crate::simd::LANES {
            let g = self.grad_w(Vec3::new(x[l], y[l], z[l]), r[l]);
            out[0][l] = self.w(r[l]);
            (out[1][l], out[2][l], out[3][l]) = (g.x, g.y, g.z);
        }
        out
    }
}

/// `LANES` values of one quantity, one per lane.
pub type Lanes = [f32; crate::simd::LANES];

/// `max(x, 0)` as a compare and select that maps to one `maxps` (`x > 0 ? x : 0`; NaN
/// gives 0).
#[inline(always)]
pub(crate) fn positive(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}

/// Which kernel a scene uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum KernelKind {
    /// Cubic B-spline (Monaghan 1992), the common SPH default.
    #[default]
    CubicSpline,
    /// Wendland C2 (Wendland 1995): smoother, free of the pairing instability.
    WendlandC2,
}

/// Calls `$body` with `$k` bound to the concrete kernel that `$kind` names, built for
/// the support radius `$h`. Keeps kernel dispatch out of the hot loops.
#[macro_export]
#[doc(hidden)]
macro_rules! with_kernel {
    ($kind:expr, $h:expr, |$k:ident| $body:expr) => {
        match $kind {
            $crate::kernel::KernelKind::CubicSpline => {
                let $k = <$crate::kernel::CubicSpline as $crate::kernel::SphKernel>::new($h);
                $body
            }
            $crate::kernel::KernelKind::WendlandC2 => {
                let $k = <$crate::kernel::WendlandC2 as $crate::kernel::SphKernel>::new($h);
                $body
            }
        }
    };
}

#[cfg(test)]
mod tests {
    //! Property tests shared by every kernel (after SPlisHSPlasH's kernel tests).
    use super::*;

    fn lattice(d: f32, h: f32) -> Vec<Vec3> {
        let n = (h / d).ceil() as i32 + 1;
        let mut v = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    v.push(Vec3::new(i as f32, j as f32, k as f32) * d);
                }
            }
        }
        v
    }

    fn partition_of_unity<K: SphKernel>(support_factor: f32, tol: f32) {
        let d = 0.01;
        let h = support_factor * d;
        let k = K::new(h);
        // Evaluate at the lattice origin and at an off-lattice point.
        for x0 in [Vec3::ZERO, Vec3::new(0.3, 0.45, 0.1) * d] {
            let sum: f32 = lattice(d, h)
                .iter()
                .map(|p| k.w((x0 - *p).length()) * d * d * d)
                .sum();
            assert!(
                (sum - 1.0).abs() < tol,
                "sum W V = {sum} at h = {support_factor} d"
            );
        }
    }

    fn gradient_sum_zero<K: SphKernel>() {
        let d = 0.01;
        let h = 2.0 * d;
        let k = K::new(h);
        let g: Vec3 = lattice(d, h)
            .iter()
            .map(|p| {
                let x = -*p;
                k.grad_w(x, x.length()) * d * d * d
            })
            .sum();
        // Scale: a single gradient term is ~1/h.
        assert!(g.length() * h < 1e-5, "sum grad W V = {g}");
    }

    /// The gradient of a linear field reproduces it: sum V (x_j - x_i) (x) grad W = -I.
    fn gradient_consistency<K: SphKernel>() {
        let d = 0.01;
        let h = 3.0 * d;
        let k = K::new(h);
        let mut sxx = 0.0;
        let mut sxy = 0.0;
        for p in lattice(d, h) {
            let x = -p; // x_i - x_j with x_i = 0
            let g = k.grad_w(x, x.length()) * d * d * d;
            sxx += p.x * g.x;
            sxy += p.x * g.y;
        }
        assert!((sxx - 1.0).abs() < 0.02, "sum V x_j grad_x W = {sxx}");
        assert!(sxy.abs() < 1e-5);
    }

    fn symmetry_and_support<K: SphKernel>() {
        let h = 0.04;
        let k = K::new(h);
        let dirs = [Vec3::X, Vec3::NEG_Y, Vec3::new(0.3, -0.5, 0.8).normalize()];
        let mut prev = f32::INFINITY;
        for s in 0..=100 {
            let r = h * s as f32 / 100.0;
            let w = k.w(r);
            assert!(w >= 0.0, "W({r}) = {w} < 0");
            assert!(w <= prev + 1e-3, "W not monotone at r = {r}");
            prev = w;
            for d in dirs {
                let g1 = k.grad_w(d * r, r);
                let g2 = k.grad_w(-d * r, r);
                // Antisymmetric gradient, pointing inwards.
                assert!((g1 + g2).length() <= 1e-3 * (1.0 + g1.length()));
                assert!(g1.dot(d) <= 1e-6, "gradient points outwards at r = {r}");
            }
        }
        assert_eq!(k.w(h), 0.0);
        assert_eq!(k.w(1.5 * h), 0.0);
        assert_eq!(k.grad_w(Vec3::X * h, h), Vec3::ZERO);
        assert_eq!(k.grad_w(Vec3::X * 2.0 * h, 2.0 * h), Vec3::ZERO);
        assert_eq!(k.grad_w(Vec3::ZERO, 0.0), Vec3::ZERO);
        assert_eq!(k.w(0.0), k.w_zero());
    }

    /// The analytic gradient matches a central difference of W.
    fn gradient_matches_finite_difference<K: SphKernel>() {
        let h = 0.04;
        let k = K::new(h);
        let eps = 1e-5;
        for s in 1..20 {
            let r = h * s as f32 / 20.0;
            let fd = (k.w(r + eps) - k.w(r - eps)) / (2.0 * eps);
            let g = k.grad_w(Vec3::X * r, r).x;
            assert!(
                (fd - g).abs() <= 2e-3 * k.w_zero() / h + 1e-3 * g.abs(),
                "dW/dr at {r}: analytic {g}, finite difference {fd}"
            );
        }
    }

    /// Integral of W over its support is 1 (normalisation), by radial quadrature.
    fn normalised<K: SphKernel>() {
        let h = 1.0;
        let k = K::new(h);
        let n = 20000;
        let dr = h / n as f32;
        let total: f64 = (0..n)
            .map(|i| {
                let r = (i as f32 + 0.5) * dr;
                (4.0 * std::f32::consts::PI * r * r * k.w(r) * dr) as f64
            })
            .sum();
        assert!((total - 1.0).abs() < 1e-4, "integral W = {total}");
    }

    /// The lane form is the same function: within a few ulps of `W(0)` everywhere, zero
    /// at and beyond the support and at an infinite distance (the far padding).
    fn lanes_match_scalar<K: SphKernel>() {
        use crate::simd::LANES;
        let h = 0.04;
        let k = K::new(h);
        for s in 0..=125 {
            let r: [f32; LANES] = std::array::from_fn(|l| h * (s * LANES + l) as f32 / 1000.0);
            let w = k.w_lanes(&r);
            for l in 0..LANES {
                let want = k.w(r[l]);
                assert!(
                    (w[l] - want).abs() <= 4.0 * f32::EPSILON * k.w_zero(),
                    "W({}) lanes {} against {want}",
                    r[l],
                    w[l]
                );
                if r[l] >= h {
                    assert_eq!(w[l], 0.0);
                }
            }
        }
        assert_eq!(k.w_lanes(&[f32::INFINITY; LANES]), [0.0; LANES]);
    }

    /// The lanes of `w_grad_lanes` are the scalar `w` and `grad_w`, bit for bit, at
    /// offsets across the support (both pieces of the cubic spline and the joint between
    /// them), at the support and beyond it, at zero and at NaN (each kernel's override;
    /// the trait's default calls the scalar functions themselves).
    fn gradient_lanes_are_the_scalar_bits<K: SphKernel>() {
        use crate::simd::LANES;
        let h = 0.04;
        let k = K::new(h);
        let dir = Vec3::new(0.3, -0.5, 0.8).normalize();
        let mut offsets: Vec<Vec3> = (0..=300).map(|s| dir * (h * s as f32 / 250.0)).collect();
        offsets.extend([
            Vec3::ZERO,
            Vec3::X * (0.5 * h),
            Vec3::NEG_Z * h,
            Vec3::new(1e-10, 0.0, 0.0),
            Vec3::splat(f32::NAN),
            Vec3::new(0.011, -0.007, 0.002),
        ]);
        for block in offsets.chunks(LANES) {
            let lane = |f: fn(Vec3) -> f32| -> [f32; LANES] {
                std::array::from_fn(|l| block.get(l).map_or(0.0, |&x| f(x)))
            };
            let (x, y, z, r) = (
                lane(|v| v.x),
                lane(|v| v.y),
                lane(|v| v.z),
                lane(|v| v.length()),
            );
            let [w, gx, gy, gz] = k.w_grad_lanes(&x, &y, &z, &r);
            for (l, &off) in block.iter().enumerate() {
                let g = k.grad_w(off, r[l]);
                let want = [k.w(r[l]), g.x, g.y, g.z];
                let got = [w[l], gx[l], gy[l], gz[l]];
                assert_eq!(
                    got.map(f32::to_bits),
                    want.map(f32::to_bits),
                    "offset {off}: lanes {got:?} against {want:?}"
                );
            }
        }
    }

    macro_rules! kernel_tests {
        ($m:ident, $k:ty) => {
            mod $m {
                use super::*;
                #[test]
                fn normalised_over_support() {
                    normalised::<$k>();
                }
                #[test]
                fn partition_of_unity_on_lattice() {
                    // Coarse support (the scene default h = 2 d) and a fine one.
                    partition_of_unity::<$k>(2.0, 0.06);
                    partition_of_unity::<$k>(4.0, 0.002);
                }
                #[test]
                fn gradient_sums_to_zero_on_lattice() {
                    gradient_sum_zero::<$k>();
                }
                #[test]
                fn gradient_reproduces_linear_field() {
                    gradient_consistency::<$k>();
                }
                #[test]
                fn symmetric_monotone_compact() {
                    symmetry_and_support::<$k>();
                }
                #[test]
                fn gradient_is_derivative() {
                    gradient_matches_finite_difference::<$k>();
                }
                #[test]
                fn lane_form_matches_scalar() {
                    lanes_match_scalar::<$k>();
                }
                #[test]
                fn gradient_lanes_match_the_scalar_bits() {
                    gradient_lanes_are_the_scalar_bits::<$k>();
                }
            }
        };
    }
    kernel_tests!(cubic, CubicSpline);
    kernel_tests!(wendland, WendlandC2);
}
