//! Boundaries: the container box and static obstacles, sampled with one layer of boundary
//! particles whose volumes follow Akinci et al. 2012, plus the geometric description used
//! to detect (and count) any particle that still gets through.

pub mod density_map;
pub mod sdf_field;

pub use density_map::{DensityMap, WallCounts, WallPoint, WallSample};
pub use sdf_field::SdfField;

use crate::grid::NeighbourGrid;
use crate::kernel::SphKernel;
use crate::sampling::{box_surface_count, surface_intervals};
use glam::Vec3;

/// Points on the surface of the box `[min, max]`, on a lattice of at most `d` spacing
/// (edges and corners once each).
pub fn sample_box_surface(min: Vec3, max: Vec3, d: f32, out: &mut Vec<Vec3>) {
    let e = max - min;
    let n = [
        surface_intervals(e.x, d),
        surface_intervals(e.y, d),
        surface_intervals(e.z, d),
    ];
    out.reserve(box_surface_count(n) as usize);
    let step = e / Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32);
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                let on = i == 0 || i == n[0] || j == 0 || j == n[1] || k == 0 || k == n[2];
                if on {
                    out.push(min + step * Vec3::new(i as f32, j as f32, k as f32));
                }
            }
        }
    }
}

/// Points on a sphere by the Fibonacci lattice, about `d` apart.
pub fn sample_sphere_surface(center: Vec3, radius: f32, d: f32, out: &mut Vec<Vec3>) {
    let n = crate::sampling::sphere_surface_count(radius, d) as usize;
    let golden = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
    for i in 0..n {
        let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
        let r = (1.0 - y * y).max(0.0).sqrt();
        let t = golden * i as f32;
        out.push(center + radius * Vec3::new(r * t.cos(), y, r * t.sin()));
    }
}

/// Akinci volumes `V_b = 1 / sum_k W(x_b - x_k)` over the boundary particles (self
/// included), using a grid built over `positions`.
pub fn akinci_volumes<K: SphKernel>(
    kernel: &K,
    positions: &[Vec3],
    grid: &NeighbourGrid,
) -> Vec<f32> {
    let mut out = vec![0.0; positions.len()];
    let h = kernel.support();
    crate::parallel::for_each_mut(&mut out, |b, v| {
        let mut s = 0.0;
        grid.for_each_within(positions, positions[b], h, |_, x, _| {
            s += kernel.w(x.length());
        });
        *v = 1.0 / s;
    });
    out
}

/// Scale for Akinci volumes so that fluid resting one spacing from a flat wall has exactly
/// the rest density: the interior particle of a flat wall sampled at spacing `d` gets the
/// fluid particle volume `fluid_volume` (`m / rho_0`). With `h = 2 d` a resting wall
/// particle then continues the fluid lattice exactly; edges and curved walls keep Akinci's
/// relative weighting.
pub fn akinci_scale<K: SphKernel>(kernel: &K, d: f32, fluid_volume: f32) -> f32 {
    let n = (kernel.support() / d).ceil() as i32;
    let mut s = 0.0f64;
    for i in -n..=n {
        for j in -n..=n {
            s += kernel.w(Vec3::new(i as f32, j as f32, 0.0).length() * d) as f64;
        }
    }
    (fluid_volume as f64 * s) as f32
}

/// How far behind the wall plane `D = d/2 + offset` the boundary layer goes so that fluid
/// resting on a flat wall (first layer `d/2` from the plane) has exactly the rest density
/// with volumes `scale` times [`akinci_scale`]: solves
/// `scale * S(d + offset) = S(d)` with `S(D) = sum_ij W(|(i d, j d, D)|)`, the in-plane
/// lattice being aligned with the fluid's. Returns 0 for `scale <= 1`.
pub fn wall_offset<K: SphKernel>(kernel: &K, d: f32, scale: f32) -> f32 {
    let n = (kernel.support() / d).ceil() as i32;
    let s = |dist: f32| -> f64 {
        let mut sum = 0.0f64;
        for i in -n..=n {
            for j in -n..=n {
                sum += kernel.w(Vec3::new(i as f32 * d, j as f32 * d, dist).length()) as f64;
            }
        }
        sum
    };
    let target = s(d) / scale as f64;
    if scale <= 1.0 {
        return 0.0;
    }
    // S decreases with the distance: bisection on [0, h - d].
    let (mut lo, mut hi) = (0.0f32, (kernel.support() - d).max(0.0));
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if s(d + mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Moves the points of a box surface sampled on `[min, max]` outward (`by > 0`) or inward
/// (`by < 0`) by `by` along the normal of every face they lie on, keeping their in-plane
/// lattice.
pub fn offset_box_surface(points: &mut [Vec3], min: Vec3, max: Vec3, by: f32) {
    for p in points {
        for a in 0..3 {
            if p[a] <= min[a] {
                p[a] -= by;
            } else if p[a] >= max[a] {
                p[a] += by;
            }
        }
    }
}

/// Extra weight of the boundary volumes over [`akinci_scale`], with the boundary layer moved
/// back by [`wall_offset`] so that resting fluid still starts at the rest density. The
/// boundary pushes with the fluid particle's own pressure (Akinci's one-sided coupling), so
/// with exactly calibrated volumes on the plain `d/2` layer, surface particles with little
/// pressure drift into the walls: in a 12-layer hydrostatic tank (spacing 0.025 m) the
/// position guard had to catch 742 (WCSPH) particles in 2.25 s at scale 1.0, 41 at 1.1 and
/// none at 1.2. Without the offset, scale 1.2 started wall layers 1.3 % over-dense, a kick
/// that put the Martin & Moyce front 6 % (DFSPH) to 40 % (WCSPH) further ahead.
pub const WALL_VOLUME_SCALE: f32 = 1.2;

/// A solid the fluid must stay out of: a scene's static obstacle
/// ([`crate::scene::ObstacleSpec`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    /// Axis-aligned box.
    Box {
        /// Centre (m).
        center: Vec3,
        /// Half edge lengths (m).
        half_extents: Vec3,
    },
    /// Sphere.
    Sphere {
        /// Centre (m).
        center: Vec3,
        /// Radius (m).
        radius: f32,
    },
    /// Any shape, by its signed distance sampled near the surface (implicit walls only).
    Field(std::sync::Arc<SdfField>),
}

impl Solid {
    /// Signed distance from `p` to the surface (negative inside).
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        match *self {
            Solid::Box {
                center,
                half_extents,
            } => {
                let q = (p - center).abs() - half_extents;
                q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
            }
            Solid::Sphere { center, radius } => (p - center).length() - radius,
            Solid::Field(ref f) => f.signed_distance(p),
        }
    }

    /// The nearest point of the solid (its surface, for `p` outside; `p` itself inside).
    pub fn closest_point(&self, p: Vec3) -> Vec3 {
        match *self {
            Solid::Box {
                center,
                half_extents,
            } => p.clamp(center - half_extents, center + half_extents),
            Solid::Sphere { center, radius } => {
                let l = p - center;
                let r = l.length();
                if r <= radius {
                    p
                } else {
                    center + l * (radius / r)
                }
            }
            Solid::Field(ref f) => {
                let (s, n) = f.distance_and_normal(p);
                if s <= 0.0 { p } else { p - s * n }
            }
        }
    }

    /// If `p` is inside, the nearest surface point and the outward normal there.
    pub fn push_out(&self, p: Vec3) -> Option<(Vec3, Vec3)> {
        match *self {
            Solid::Box {
                center,
                half_extents,
            } => {
                let l = p - center;
                let q = l.abs() - half_extents;
                if q.max_element() >= 0.0 {
                    return None;
                }
                // Leave through the nearest face.
                let axis = if q.x >= q.y && q.x >= q.z {
                    0
                } else if q.y >= q.z {
                    1
                } else {
                    2
                };
                let mut n = Vec3::ZERO;
                n[axis] = if l[axis] >= 0.0 { 1.0 } else { -1.0 };
                let mut s = p;
                s[axis] = center[axis] + n[axis] * half_extents[axis];
                Some((s, n))
            }
            Solid::Sphere { center, radius } => {
                let l = p - center;
                let r = l.length();
                if r >= radius {
                    return None;
                }
                let n = if r > 1e-12 { l / r } else { Vec3::Y };
                Some((center + n * radius, n))
            }
            Solid::Field(ref f) => {
                if matches!(f.locate(p), sdf_field::Located::Outside) {
                    return None;
                }
                let (s, n) = f.distance_and_normal(p);
                (s < 0.0).then(|| (p - s * n, n))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    #[test]
    fn box_surface_sampling_is_complete_and_unique() {
        let mut pts = Vec::new();
        sample_box_surface(Vec3::ZERO, Vec3::new(1.0, 0.5, 0.25), 0.05, &mut pts);
        let n = [20u64, 10, 5];
        assert_eq!(pts.len() as u64, box_surface_count(n));
        for p in &pts {
            let on = [p.x, p.y, p.z]
                .iter()
                .zip([1.0, 0.5, 0.25])
                .any(|(c, m)| c.abs() < 1e-5 || (c - m).abs() < 1e-5);
            assert!(on, "{p} not on the surface");
        }
        let mut keys: Vec<[i64; 3]> = pts
            .iter()
            .map(|p| [(p.x * 1e4) as i64, (p.y * 1e4) as i64, (p.z * 1e4) as i64])
            .collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), pts.len(), "duplicate boundary samples");
    }

    #[test]
    fn wall_offset_restores_the_rest_density_of_a_stronger_wall() {
        use crate::kernel::WendlandC2;
        let d = 0.01;
        let plane = |k: &dyn Fn(f32) -> f32, dist: f32| -> f64 {
            let mut s = 0.0f64;
            for i in -4..=4 {
                for j in -4..=4 {
                    s += k(Vec3::new(i as f32 * d, j as f32 * d, dist).length()) as f64;
                }
            }
            s
        };
        let cubic = CubicSpline::new(2.0 * d);
        let wendland = WendlandC2::new(2.0 * d);
        for (k, name) in [
            (&(|r| cubic.w(r)) as &dyn Fn(f32) -> f32, "cubic"),
            (&(|r| wendland.w(r)) as &dyn Fn(f32) -> f32, "wendland"),
        ] {
            let eps = if name == "cubic" {
                wall_offset(&cubic, d, 1.2)
            } else {
                wall_offset(&wendland, d, 1.2)
            };
            assert!(eps > 0.0 && eps < 0.5 * d, "{name}: offset {eps}");
            let rel = 1.2 * plane(k, d + eps) / plane(k, d) - 1.0;
            assert!(rel.abs() < 1e-4, "{name}: wall density off by {rel}");
        }
        assert_eq!(wall_offset(&cubic, d, 1.0), 0.0);
        // Outward on every face a point lies on, in-plane coordinates kept.
        let mut p = [Vec3::new(0.0, 0.5, 1.0), Vec3::new(0.5, 0.5, 0.5)];
        offset_box_surface(&mut p, Vec3::ZERO, Vec3::ONE, 0.1);
        assert_eq!(p[0], Vec3::new(-0.1, 0.5, 1.1));
        assert_eq!(p[1], Vec3::splat(0.5));
    }

    #[test]
    fn akinci_volume_of_a_flat_wall_is_near_d_cubed() {
        // A dense plane sampled at spacing d has volume ~ d^3 / (sum W d^3) per particle:
        // between d^3 / 2 and 2 d^3, and the same for every interior sample.
        let d = 0.01;
        let mut pts = Vec::new();
        sample_box_surface(Vec3::ZERO, Vec3::new(0.4, 0.4, 0.4), d, &mut pts);
        let k = CubicSpline::new(2.0 * d);
        let mut grid = NeighbourGrid::new(Vec3::splat(-0.05), Vec3::splat(0.45), 2.0 * d);
        grid.build(&pts);
        let v = akinci_volumes(&k, &pts, &grid);
        let centre = pts
            .iter()
            .position(|p| (p.x - 0.2).abs() < 1e-4 && (p.y - 0.2).abs() < 1e-4 && p.z == 0.0)
            .unwrap();
        let vc = v[centre];
        assert!(vc > 0.5 * d * d * d && vc < 2.0 * d * d * d, "V_b = {vc}");
        // Corners see fewer neighbours, so their volume is larger.
        assert!(v[0] > vc);
    }

    #[test]
    fn solids_push_out_to_their_surface() {
        let s = Solid::Sphere {
            center: Vec3::ZERO,
            radius: 1.0,
        };
        let (p, n) = s.push_out(Vec3::new(0.5, 0.0, 0.0)).unwrap();
        assert!((p - Vec3::X).length() < 1e-6 && (n - Vec3::X).length() < 1e-6);
        assert!(s.push_out(Vec3::new(1.5, 0.0, 0.0)).is_none());
        assert!((s.signed_distance(Vec3::new(0.0, 2.0, 0.0)) - 1.0).abs() < 1e-6);
        let b = Solid::Box {
            center: Vec3::ZERO,
            half_extents: Vec3::new(1.0, 2.0, 3.0),
        };
        let (p, n) = b.push_out(Vec3::new(0.9, 0.0, 0.0)).unwrap();
        assert!((p.x - 1.0).abs() < 1e-6 && n == Vec3::X);
        assert!(b.signed_distance(Vec3::ZERO) < 0.0);
        assert!(b.push_out(Vec3::new(0.0, 2.5, 0.0)).is_none());
    }
}
