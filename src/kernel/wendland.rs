//! Wendland C2 kernel (Wendland 1995) for three dimensions.

use super::{Lanes, SphKernel};
use crate::simd::LANES;
use glam::Vec3;
use std::f32::consts::PI;

/// Wendland C2 with support radius `h`, `q = r / h`:
/// `W = k (1 - q)^4 (1 + 4 q)` for `q < 1`, `k = 21 / (2 pi h^3)`.
#[derive(Debug, Clone, Copy)]
pub struct WendlandC2 {
    h: f32,
    inv_h: f32,
    k: f32,
}

impl SphKernel for WendlandC2 {
    fn new(h: f32) -> Self {
        Self {
            h,
            inv_h: 1.0 / h,
            k: 21.0 / (2.0 * PI * h * h * h),
        }
    }

    #[inline]
    fn support(&self) -> f32 {
        self.h
    }

    #[inline]
    fn w(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        if q < 1.0 {
            let a = 1.0 - q;
            let a2 = a * a;
            self.k * a2 * a2 * (1.0 + 4.0 * q)
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn w_lanes(&self, r: &[f32; crate::simd::LANES]) -> [f32; crate::simd::LANES] {
        let mut out = [0.0; crate::simd::LANES];
        for (o, &r) in out.iter_mut().zip(r) {
            let q = r * self.inv_h;
            let a = super::positive(1.0 - q);
            let a2 = a * a;
            // `q` capped at 1 so an infinite distance gives 0, not 0 * inf.
            let qc = if q < 1.0 { q } else { 1.0 };
            *o = self.k * a2 * a2 * (1.0 + 4.0 * qc);
        }
        out
    }

    #[inline(always)]
    fn w_grad_lanes(&self, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 4] {
        let mut out = [[0.0; LANES]; 4];
        for l in 0..LANES {
            let q = r[l] * self.inv_h;
            let a = 1.0 - q;
            let a2 = a * a;
            let inside = q < 1.0;
            let w = self.k * a2 * a2 * (1.0 + 4.0 * q);
            out[0][l] = if inside { w } else { 0.0 };
            let dwdr = -20.0 * self.k * q * a * a * a * self.inv_h;
            let f = dwdr / r[l];
            let zero = r[l] <= 1e-9 || q >= 1.0;
            out[1][l] = if zero { 0.0 } else { x[l] * f };
            out[2][l] = if zero { 0.0 } else { y[l] * f };
            out[3][l] = if zero { 0.0 } else { z[l] * f };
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
        // dW/dq = -20 k q (1 - q)^3; dW/dr = dW/dq / h; grad = dW/dr x / r
        let a = 1.0 - q;
        let dwdr = -20.0 * self.k * q * a * a * a * self.inv_h;
        x * (dwdr / r)
    }
}
