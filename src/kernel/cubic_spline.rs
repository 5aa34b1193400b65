//! Cubic B-spline kernel (Monaghan 1992) in the support-radius form of SPlisHSPlasH.

use super::{Lanes, SphKernel};
use crate::simd::LANES;
use glam::Vec3;
use std::f32::consts::PI;

/// Cubic spline with support radius `h`, `q = r / h`:
/// `W = k (6 q^3 - 6 q^2 + 1)` for `q <= 1/2`, `W = 2 k (1 - q)^3` for `q <= 1`,
/// `k = 8 / (pi h^3)`.
#[derive(Debug, Clone, Copy)]
pub struct CubicSpline {
    h: f32,
    inv_h: f32,
    k: f32,
    l: f32,
}

impl SphKernel for CubicSpline {
    fn new(h: f32) -> Self {
        let h3 = h * h * h;
        Self {
            h,
            inv_h: 1.0 / h,
            k: 8.0 / (PI * h3),
            l: 48.0 / (PI * h3),
        }
    }

    #[inline]
    fn support(&self) -> f32 {
        self.h
    }

    #[inline]
    fn w(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        if q <= 0.5 {
            let q2 = q * q;
            self.k * (6.0 * q2 * q - 6.0 * q2 + 1.0)
        } else if q < 1.0 {
            let a = 1.0 - q;
            self.k * 2.0 * a * a * a
        } else {
            0.0
        }
    }

    /// `k (2 a^3 - 8 b^3)` with `a = max(1 - q, 0)`, `b = max(1/2 - q, 0)`: both pieces
    /// of the spline in one polynomial of clamped terms.
    #[inline(always)]
    fn w_lanes(&self, r: &[f32; crate::simd::LANES]) -> [f32; crate::simd::LANES] {
        let mut out = [0.0; crate::simd::LANES];
        for (o, &r) in out.iter_mut().zip(r) {
            let q = r * self.inv_h;
            let a = super::positive(1.0 - q);
            let b = super::positive(0.5 - q);
            *o = self.k * (2.0 * (a * a * a) - 8.0 * (b * b * b));
        }
        out
    }

    #[inline(always)]
    fn w_grad_lanes(&self, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 4] {
        let mut out = [[0.0; LANES]; 4];
        for l in 0..LANES {
            let q = r[l] * self.inv_h;
            // `w`'s pieces, both computed, one selected.
            let q2 = q * q;
            let inner = self.k * (6.0 * q2 * q - 6.0 * q2 + 1.0);
            let a = 1.0 - q;
            let outer = self.k * 2.0 * a * a * a;
            out[0][l] = if q <= 0.5 {
                inner
            } else if q < 1.0 {
                outer
            } else {
                0.0
            };
            // `grad_w`'s: `(x * (inv_h / r)) * piece` per component.
            let c = self.inv_h / r[l];
            let piece = if q <= 0.5 {
                self.l * q * (3.0 * q - 2.0)
            } else {
                -self.l * a * a
            };
            let zero = r[l] <= 1e-9 || q >= 1.0;
            out[1][l] = if zero { 0.0 } else { x[l] * c * piece };
            out[2][l] = if zero { 0.0 } else { y[l] * c * piece };
            out[3][l] = if zero { 0.0 } else { z[l] * c * piece };
        }
        out
    }

    #[inline]
    fn w_zero(&self) -> f32 {
        self.k
    }

    #[inline]
    fn grad_w(&self, x: Vec3, r: f32) -> Vec3 {
        let q = r * self.inv_h;
        if r <= 1e-9 || q >= 1.0 {
            return Vec3::ZERO;
        }
        // dW/dr = l/h * f(q); grad = dW/dr * x / r
        let gradq = x * (self.inv_h / r);
        if q <= 0.5 {
            gradq * (self.l * q * (3.0 * q - 2.0))
        } else {
            let a = 1.0 - q;
            gradq * (-self.l * a * a)
        }
    }
}
