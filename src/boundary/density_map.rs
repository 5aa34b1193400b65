//! Implicit walls in the sense of the density maps of Koschier & Bender 2017: a static
//! boundary contributes `rho_0 psi(x)` to the density of a fluid particle at `x`, with
//! `psi(x) = int_B W(x - x') dx'` the kernel's integral over the solid `B`, and pushes with
//! the gradient `grad psi` where Akinci's particles use `sum_b V_b grad W_ib`. No boundary
//! particle, no fluid-boundary list, and no memory per unit of wall area.
//!
//! Koschier & Bender store `psi` on a grid around each boundary; the solids of a scene here
//! (the container box, box and sphere obstacles) have exact low-dimensional forms, so the
//! "map" is a few tables in the kernel's normalised distance, built once per scene:
//!
//! - the outside of a box is the union of six half-spaces of which only faces on
//!   different axes overlap, so by inclusion-exclusion its integral is a sum of
//!   half-space (1-D table), quarter-space (2-D) and octant (3-D) integrals of the signed
//!   distances to the faces — exact for every box, thin ones included;
//! - a sphere's integral depends on the distance to its centre only (1-D table per sphere).
//!
//! A point further than `h` outside any face sees none of a box obstacle (and lies
//! entirely in a container's wall). The tables are midpoint sums on a lattice of `h / 64`
//! (half- and quarter-spaces) and `h / 16` (octants), interpolated linearly; the
//! half-space table is the quarter-space table's edge, so the two agree exactly where the
//! inclusion-exclusion needs it.

use crate::boundary::Solid;
use crate::boundary::sdf_field::{Located, SdfField};
use crate::kernel::SphKernel;
use glam::Vec3;
use std::sync::Arc;

/// Cells per axis of the half- and quarter-space tables over `s / h` in `[-1, 1]`.
const M2: usize = 128;
/// Cells per axis of the octant tables.
const M3: usize = 32;
/// Intervals of the table of the kernel's line integral over `[0, h]`.
const NL: usize = 2048;

/// How much faster than the kernel's integral the walls' density rises as a particle
/// closes in on them (the map's `psi` is scaled by it and the calibration shift moved so
/// that fluid resting on a flat wall still starts at the rest density). The exact
/// integral (1) lets particles that carry little pressure (a free surface at the wall, a
/// corner the fluid has thinned) drift into the wall: in the hydrostatic tank
/// (`tests/hydrostatic.rs`, 2.25 s, no wall friction) the position guard put back 25,432
/// (DFSPH) and 1,841 (WCSPH) particles at 1, 907 and 0 at 1.2, none from 1.5 on; the
/// closest approach to a wall was 0.04 (DFSPH) and 0.10 (WCSPH) spacings at 1.5, 0.16
/// and 0.15 at 2, 0.22 and 0.15 at 3. Akinci's particles need the same kind of margin
/// ([`crate::boundary::WALL_VOLUME_SCALE`]).
pub const WALL_DENSITY_SCALE: f32 = 3.0;

/// Where WCSPH's contact force starts ([`DensityMap::contact_excess`]), in fluid
/// spacings from a wall's surface. Fluid at rest keeps half a spacing from a wall, and the
/// hydrostatic tanks came no closer than 0.22 spacings without it, so it acts on
/// particles that approach closer than any resting or pressed fluid does: lone splashes,
/// whose density (their own share and the wall's, 0.9 `rho_0` for a lone particle on the
/// surface) never gives them a pressure to push with. Measured on WCSPH (the bundled dam
/// break, 1 s; Martin & Moyce at a/24): without it 87 guard corrections and a closest
/// approach of 0.10 spacings; from 0.25 spacings 0 corrections, 0.24 spacings, the
/// surge front unchanged (7.3 % from T = 1.4 on). From 0.5, two particles dropped on the
/// floor still bounced after a second (`one_and_two_particles_fall_and_rest_on_the_floor`).
/// An earlier form, the wall pushing with the larger of the particle's pressure and the
/// contact pressure, was not the gradient of a potential and gained energy (the two
/// particles rose from 2.16 to 2.56 J/kg); from 0.5 it also put the front 12.3 % ahead
/// (closest approach 0.39), from 0.35 9.8 % (0.32).
pub const WCSPH_CONTACT_DISTANCE: f32 = 0.25;

/// Where DFSPH's contact force starts ([`crate::integrate::add_wall_contact`]), in fluid
/// spacings. Measured (DFSPH; the bundled dam break, Martin & Moyce at a/24, the bunny dam
/// break, 1 s each): without it 0 / 0 / 1,513 guard corrections, closest approach in the
/// column 0.03 spacings, a lone particle thrown at a wall 0.018; from 0.2 0 / 0 / 0, 0.19
/// and 0.14 spacings, the front the same from T = 1.4 on (9.8 %), the late front speed
/// 1.204 (1.212 without; experiment 1.319), the dam break's worst density error 9.8 %
/// (8.8 %); from 0.15 the lone particle came to 0.093 spacings (and the bunny needed 13
/// corrections with the force taken at the start of the step instead of where the step
/// goes). With that earlier form, from 0.25: the front 10.6 % ahead, 1 correction in the
/// dam break.
pub const DFSPH_CONTACT_DISTANCE: f32 = 0.2;

/// The integral of the kernel over a solid near `x`, and its gradient.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WallSample {
    /// `psi = int_B W(x - x') dx'` (dimensionless; 0 far from the solid, 1 deep inside).
    pub psi: f32,
    /// `grad psi` (1/m): points into the solid.
    pub gradient: Vec3,
}

impl std::ops::AddAssign for WallSample {
    fn add_assign(&mut self, o: Self) {
        self.psi += o.psi;
        self.gradient += o.gradient;
    }
}

/// Kernel integrals over half-spaces, quarter-spaces and octants as functions of the
/// signed distances to their planes (positive on the fluid's side), in units of `h`, and
/// their slopes.
#[derive(Debug, Clone, Default)]
struct WallTables {
    h: f32,
    /// `psi_1(t)` at the `M2 + 1` nodes `t = -1 + 2 k / M2`.
    half: Vec<f32>,
    /// `-h d psi_1 / ds`.
    half_slope: Vec<f32>,
    /// `psi_2(t_a, t_b)`, row-major in `a`.
    quarter: Vec<f32>,
    /// `-h d psi_2 / ds_a` at `(t_a, t_b)`.
    quarter_slope: Vec<f32>,
    /// `psi_3(t_a, t_b, t_c)`.
    octant: Vec<f32>,
    /// `-h d psi_3 / ds_a` at `(t_a, t_b, t_c)` (symmetric in `b, c`).
    octant_slope: Vec<f32>,
    /// Weights of the half-space, quarter-space and octant terms (see
    /// [`DensityMap::new`]).
    weights: [f32; 3],
}

/// Composite Simpson rule of `f` over `[a, b]` with `n` (even) intervals.
fn simpson(a: f64, b: f64, n: usize, f: impl Fn(f64) -> f64) -> f64 {
    if b <= a {
        return 0.0;
    }
    let dx = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * dx) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * dx / 3.0
}

/// What the sites of a cubic lattice of spacing `d` missing beyond walls half a spacing
/// from a particle at the origin, on the first `walls` axes (1: a flat wall, 2: an edge,
/// 3: a corner), would add to its density, in units of `rho_0`: `rest_volume sum W`.
fn missing_sites<K: SphKernel>(k: &K, d: f32, rest_volume: f32, walls: usize) -> f32 {
    let n = (k.support() / d).ceil() as i32;
    let mut sum = 0.0f64;
    for i in -n..=n {
        for j in -n..=n {
            for l in -n..=n {
                let c = [i, j, l];
                if c[..walls].iter().any(|&v| v <= -1) {
                    let r = Vec3::new(i as f32, j as f32, l as f32).length() * d;
                    sum += k.w(r) as f64;
                }
            }
        }
    }
    (sum * rest_volume as f64) as f32
}

/// Linear interpolation position of `t` in `[-1, 1]` on `m` cells: `(cell, fraction)`.
#[inline(always)]
fn locate(t: f32, m: usize) -> (usize, f32) {
    let u = ((t + 1.0) * 0.5 * m as f32).clamp(0.0, m as f32);
    let i = (u as usize).min(m - 1);
    (i, u - i as f32)
}

impl WallTables {
    fn new<K: SphKernel>(k: &K) -> Self {
        let h = k.support() as f64;
        let w = |r: f64| k.w(r as f32) as f64;
        // The kernel's integral along a line at distance rho from its centre.
        let line: Vec<f64> = (0..=NL)
            .map(|n| {
                let rho = h * n as f64 / NL as f64;
                let top = (h * h - rho * rho).max(0.0).sqrt();
                2.0 * simpson(0.0, top, 64, |z| w((rho * rho + z * z).sqrt()))
            })
            .collect();
        let line_at = |rho: f64| -> f64 {
            let u = rho / h * NL as f64;
            if u >= NL as f64 {
                return 0.0;
            }
            let i = u as usize;
            let f = u - i as f64;
            line[i] * (1.0 - f) + line[i + 1] * f
        };
        // Quarter-spaces: midpoint sums of the line integral over the cells of [-h, h]^2.
        let m = M2;
        let d2 = 2.0 * h / m as f64;
        let centre = |i: usize, d: f64| -h + (i as f64 + 0.5) * d;
        let node = |a: usize, d: f64| -h + a as f64 * d;
        let mut prefix = vec![0.0f64; (m + 1) * (m + 1)];
        for i in 0..m {
            for j in 0..m {
                let g = line_at(centre(i, d2).hypot(centre(j, d2))) * d2 * d2;
                prefix[(i + 1) * (m + 1) + j + 1] =
                    g + prefix[i * (m + 1) + j + 1] + prefix[(i + 1) * (m + 1) + j]
                        - prefix[i * (m + 1) + j];
            }
        }
        // The wall beyond the plane at distance s: cells with centre < -s.
        let p2 = |a: usize, b: usize| prefix[(m - a) * (m + 1) + (m - b)];
        let mut quarter = vec![0.0f32; (m + 1) * (m + 1)];
        let mut quarter_slope = vec![0.0f32; (m + 1) * (m + 1)];
        for a in 0..=m {
            let ta = node(a, d2);
            // Running sum over v < -t_b, from b = m (nothing) down to b = 0 (everything).
            let mut run = 0.0f64;
            let mut slope = vec![0.0f64; m + 1];
            for b in (0..=m).rev() {
                slope[b] = run;
                if b > 0 {
                    run += line_at(ta.hypot(centre(m - b, d2))) * d2;
                }
            }
            for b in 0..=m {
                quarter[a * (m + 1) + b] = p2(a, b) as f32;
                quarter_slope[a * (m + 1) + b] = (slope[b] * h) as f32;
            }
        }
        let half: Vec<f32> = (0..=m).map(|b| quarter[b]).collect();
        let half_slope: Vec<f32> = (0..=m).map(|a| quarter_slope[a * (m + 1)]).collect();
        // Octants: midpoint sums of the kernel over the cells of [-h, h]^3.
        let n = M3;
        let d3 = 2.0 * h / n as f64;
        let n1 = n + 1;
        let at = |i: usize, j: usize, l: usize| (i * n1 + j) * n1 + l;
        let mut q = vec![0.0f64; n1 * n1 * n1];
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let (x, y, z) = (centre(i, d3), centre(j, d3), centre(l, d3));
                    let v = w((x * x + y * y + z * z).sqrt()) * d3 * d3 * d3;
                    q[at(i + 1, j + 1, l + 1)] = v
                        + q[at(i, j + 1, l + 1)]
                        + q[at(i + 1, j, l + 1)]
                        + q[at(i + 1, j + 1, l)]
                        - q[at(i, j, l + 1)]
                        - q[at(i, j + 1, l)]
                        - q[at(i + 1, j, l)]
                        + q[at(i, j, l)];
                }
            }
        }
        let mut octant = vec![0.0f32; n1 * n1 * n1];
        let mut octant_slope = vec![0.0f32; n1 * n1 * n1];
        let mut plane = vec![0.0f64; n1 * n1];
        for a in 0..=n {
            let ta = node(a, d3);
            // 2-D prefix sums over (v, w) of the kernel on the plane u = t_a.
            for j in 0..n {
                for l in 0..n {
                    let (y, z) = (centre(j, d3), centre(l, d3));
                    let v = w((ta * ta + y * y + z * z).sqrt()) * d3 * d3;
                    plane[(j + 1) * n1 + l + 1] =
                        v + plane[j * n1 + l + 1] + plane[(j + 1) * n1 + l] - plane[j * n1 + l];
                }
            }
            for b in 0..=n {
                for c in 0..=n {
                    octant[at(a, b, c)] = q[at(n - a, n - b, n - c)] as f32;
                    octant_slope[at(a, b, c)] = (plane[(n - b) * n1 + (n - c)] * h) as f32;
                }
            }
        }
        Self {
            h: h as f32,
            half,
            half_slope,
            quarter,
            quarter_slope,
            octant,
            octant_slope,
            weights: [1.0; 3],
        }
    }

    /// See [`DensityMap::calibration_shift`].
    fn calibration_shift<K: SphKernel>(&self, k: &K, d: f32, rest_volume: f32) -> f32 {
        let h = k.support();
        let target = missing_sites(k, d, rest_volume, 1);
        // psi_1 decreases with the distance: bisection on the distance over [-h, h].
        let (mut lo, mut hi) = (-h, h);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if Self::lerp1(&self.half, mid / h) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi) - 0.5 * d
    }

    /// The weights of the quarter-space and octant terms for which a cubic lattice at
    /// spacing `d` resting in a concave edge and corner of walls at distance `s` (`d / 2`
    /// plus the shift) has the density its missing sites would give, the half-space terms
    /// weighted `w1`.
    fn edge_weights<K: SphKernel>(
        &self,
        k: &K,
        d: f32,
        rest_volume: f32,
        s: f32,
        w1: f32,
    ) -> [f32; 3] {
        let h = k.support();
        let missing = |walls: usize| missing_sites(k, d, rest_volume, walls);
        let t = s / h;
        let (p1, p2, p3) = (
            Self::lerp1(&self.half, t),
            Self::lerp2(&self.quarter, t, t),
            Self::lerp3(&self.octant, t, t, t),
        );
        let w2 = if p2 > 1e-6 {
            (2.0 * w1 * p1 - missing(2)) / p2
        } else {
            w1
        };
        let w3 = if p3 > 1e-6 {
            (missing(3) - 3.0 * w1 * p1 + 3.0 * w2 * p2) / p3
        } else {
            w1
        };
        [w1, w2, w3]
    }

    #[inline]
    fn lerp1(table: &[f32], t: f32) -> f32 {
        let (i, f) = locate(t, M2);
        table[i] + (table[i + 1] - table[i]) * f
    }

    #[inline]
    fn lerp2(table: &[f32], ta: f32, tb: f32) -> f32 {
        let m1 = M2 + 1;
        let ((i, fa), (j, fb)) = (locate(ta, M2), locate(tb, M2));
        let v = |a: usize, b: usize| table[a * m1 + b];
        let lo = v(i, j) + (v(i, j + 1) - v(i, j)) * fb;
        let hi = v(i + 1, j) + (v(i + 1, j + 1) - v(i + 1, j)) * fb;
        lo + (hi - lo) * fa
    }

    #[inline]
    fn lerp3(table: &[f32], ta: f32, tb: f32, tc: f32) -> f32 {
        let n1 = M3 + 1;
        let ((i, fa), (j, fb), (l, fc)) = (locate(ta, M3), locate(tb, M3), locate(tc, M3));
        let v = |a: usize, b: usize, c: usize| table[(a * n1 + b) * n1 + c];
        let plane = |a: usize| {
            let lo = v(a, j, l) + (v(a, j, l + 1) - v(a, j, l)) * fc;
            let hi = v(a, j + 1, l) + (v(a, j + 1, l + 1) - v(a, j + 1, l)) * fc;
            lo + (hi - lo) * fb
        };
        let (lo, hi) = (plane(i), plane(i + 1));
        lo + (hi - lo) * fa
    }

    /// The integral over the outside of the box `[min, max]` at `x`, or `None` when `x` is
    /// `h` or more outside one of its faces (the support lies wholly beyond that face).
    fn outside_box<const GRADIENT: bool>(
        &self,
        min: Vec3,
        max: Vec3,
        x: Vec3,
    ) -> Option<WallSample> {
        let h = self.h;
        // Faces within reach: (axis, s / h, the normal's sign on that axis).
        let mut faces = [(0usize, 0.0f32, 0.0f32); 6];
        let mut n = 0;
        for a in 0..3 {
            for (s, sign) in [(x[a] - min[a], 1.0), (max[a] - x[a], -1.0)] {
                if s <= -h {
                    return None;
                }
                if s < h {
                    faces[n] = (a, s / h, sign);
                    n += 1;
                }
            }
        }
        let mut out = WallSample::default();
        if n == 0 {
            return Some(out);
        }
        let normal = |f: (usize, f32, f32)| {
            let mut v = Vec3::ZERO;
            v[f.0] = f.2;
            v
        };
        // psi_1' = -slope: the gradient of each term is its slope along the inward normal.
        let [w1, w2, w3] = self.weights;
        let (mut s1, mut g1) = (0.0, Vec3::ZERO);
        let (mut s2, mut g2) = (0.0, Vec3::ZERO);
        let (mut s3, mut g3) = (0.0, Vec3::ZERO);
        for &f in &faces[..n] {
            s1 += Self::lerp1(&self.half, f.1);
            if GRADIENT {
                g1 -= Self::lerp1(&self.half_slope, f.1) * normal(f);
            }
        }
        for p in 0..n {
            for q in p + 1..n {
                let (a, b) = (faces[p], faces[q]);
                if a.0 == b.0 {
                    continue;
                }
                s2 += Self::lerp2(&self.quarter, a.1, b.1);
                if GRADIENT {
                    g2 -= Self::lerp2(&self.quarter_slope, a.1, b.1) * normal(a)
                        + Self::lerp2(&self.quarter_slope, b.1, a.1) * normal(b);
                }
                for &c in &faces[q + 1..n] {
                    if c.0 == a.0 || c.0 == b.0 {
                        continue;
                    }
                    s3 += Self::lerp3(&self.octant, a.1, b.1, c.1);
                    if GRADIENT {
                        g3 -= Self::lerp3(&self.octant_slope, a.1, b.1, c.1) * normal(a)
                            + Self::lerp3(&self.octant_slope, b.1, a.1, c.1) * normal(b)
                            + Self::lerp3(&self.octant_slope, c.1, a.1, b.1) * normal(c);
                    }
                }
            }
        }
        out.psi = w1 * s1 - w2 * s2 + w3 * s3;
        out.gradient = (w1 * g1 - w2 * g2 + w3 * g3) / h;
        Some(out)
    }
}

/// `psi` of a ball of radius `radius` as a function of the distance to its centre over
/// `[max(0, radius - h), radius + h]`, and its slope.
#[derive(Debug, Clone)]
struct SphereTable {
    center: Vec3,
    radius: f32,
    lo: f32,
    step: f32,
    psi: Vec<f32>,
    slope: Vec<f32>,
}

/// Nodes of a sphere's table.
const SPHERE_NODES: usize = 256;

impl SphereTable {
    fn new<K: SphKernel>(k: &K, center: Vec3, radius: f32) -> Self {
        let h = k.support() as f64;
        let r0 = radius as f64;
        let lo = (r0 - h).max(0.0);
        let step = (r0 + h - lo) / SPHERE_NODES as f64;
        // Fraction of the sphere of radius r around a point at distance dist from the centre
        // that lies inside the ball, and its derivative in dist.
        let frac = |r: f64, dist: f64| -> (f64, f64) {
            if dist < 1e-12 {
                return (if r < r0 { 1.0 } else { 0.0 }, 0.0);
            }
            let c = (dist * dist + r * r - r0 * r0) / (2.0 * dist * r);
            if c <= -1.0 {
                (1.0, 0.0)
            } else if c >= 1.0 {
                (0.0, 0.0)
            } else {
                let dc = (dist * dist - r * r + r0 * r0) / (2.0 * dist * dist * r);
                (0.5 * (1.0 - c), -0.5 * dc)
            }
        };
        let w = |r: f64| k.w(r as f32) as f64;
        let shell = |r: f64| 4.0 * std::f64::consts::PI * r * r;
        let (mut psi, mut slope) = (Vec::new(), Vec::new());
        for i in 0..=SPHERE_NODES {
            let dist = lo + i as f64 * step;
            psi.push(simpson(0.0, h, 512, |r| w(r) * shell(r) * frac(r, dist).0) as f32);
            slope.push(simpson(0.0, h, 512, |r| w(r) * shell(r) * frac(r, dist).1) as f32);
        }
        Self {
            center,
            radius,
            lo: lo as f32,
            step: step as f32,
            psi,
            slope,
        }
    }

    fn sample(&self, x: Vec3, h: f32) -> WallSample {
        let l = x - self.center;
        let dist = l.length();
        if dist >= self.radius + h {
            return WallSample::default();
        }
        if dist <= self.lo && self.lo > 0.0 {
            return WallSample {
                psi: 1.0,
                gradient: Vec3::ZERO,
            };
        }
        let u = ((dist - self.lo) / self.step).clamp(0.0, SPHERE_NODES as f32);
        let i = (u as usize).min(SPHERE_NODES - 1);
        let f = u - i as f32;
        let psi = self.psi[i] + (self.psi[i + 1] - self.psi[i]) * f;
        let slope = self.slope[i] + (self.slope[i + 1] - self.slope[i]) * f;
        let dir = if dist > 1e-12 { l / dist } else { Vec3::ZERO };
        WallSample {
            psi,
            gradient: slope * dir,
        }
    }
}

/// Quadrature points per support radius of a shape's kernel integrals (8: a torus whose
/// tube is 1.25 supports thick within 2.5e-3 of the exact integral, against 4.4e-3 at 6,
/// `a_shape_s_walls_are_the_kernel_integral_over_it`; the build's cost grows as its cube).
const FIELD_QUADRATURE: usize = 8;

/// The walls of a shape given by its signed distance `s` ([`SdfField`]): `psi(x) =
/// psi_1(s(x) + shift) + c(x)`, the half-space table at the (shifted) distance plus a
/// correction `c` stored per node of the field. `c` is the kernel's integral over the
/// solid less that over the tangent half-space at the node, both by the same quadrature
/// (points `h / 8` apart, the solid's edge smoothed over one point spacing), so it is
/// zero on flat faces to rounding and small and smooth on curved ones; only the
/// curvature and the edges are interpolated, never the steep profile across the wall.
#[derive(Debug, Clone)]
struct FieldTable {
    field: Arc<SdfField>,
    /// Per node of the field: `c` and its gradient (1/m).
    correction: Vec<[f32; 4]>,
}

impl FieldTable {
    fn new<K: SphKernel>(k: &K, field: Arc<SdfField>, shift: f32) -> Self {
        let h = k.support();
        let delta = h / FIELD_QUADRATURE as f32;
        // Points of a lattice of spacing delta within the support, with the kernel's
        // weights (normalised to integrate to one) and its gradient's.
        let mut points: Vec<(Vec3, f32, Vec3)> = Vec::new();
        let n = 2 * FIELD_QUADRATURE;
        for k3 in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let r = (Vec3::new(i as f32, j as f32, k3 as f32) + Vec3::splat(0.5)) * delta
                        - Vec3::splat(h);
                    let l = r.length();
                    if l < h {
                        let v = delta * delta * delta;
                        points.push((r, k.w(l) * v, k.grad_w(r, l) * v));
                    }
                }
            }
        }
        let total: f32 = points.iter().map(|p| p.1).sum();
        for p in &mut points {
            p.1 /= total;
            p.2 /= total;
        }
        let cover = |phi: f32| (0.5 - phi / delta).clamp(0.0, 1.0);
        let sdf = |x: Vec3| match field.locate(x) {
            Located::Near { base, frac } => field.distance_at(base, frac).0,
            Located::Inside => f32::NEG_INFINITY,
            Located::Outside => f32::INFINITY,
        };
        let positions = field.node_positions();
        let mut correction = vec![[0.0f32; 4]; positions.len()];
        crate::parallel::for_each_mut(&mut correction, |node, out| {
            let x = positions[node];
            let [s0, gx, gy, gz] = field.nodes()[node];
            if (s0 + shift).abs() >= h + delta {
                return;
            }
            let normal = Vec3::new(gx, gy, gz).try_normalize().unwrap_or(Vec3::Y);
            let (mut c, mut g) = (0.0f32, Vec3::ZERO);
            for &(r, w, gw) in &points {
                let solid = cover(sdf(x + r) + shift);
                let plane = cover(s0 + shift + normal.dot(r));
                let diff = solid - plane;
                if diff != 0.0 {
                    c += w * diff;
                    g -= gw * diff;
                }
            }
            *out = [c, g.x, g.y, g.z];
        });
        Self { field, correction }
    }

    #[inline]
    fn sample<const GRADIENT: bool>(&self, t: &WallTables, shift: f32, x: Vec3) -> WallSample {
        match self.field.locate(x) {
            Located::Near { base, frac } => {
                let (s, g) = self.field.distance_at(base, frac);
                let [c, cx, cy, cz] = SdfField::interpolate(&self.correction, base, frac);
                let u = (s + shift) / t.h;
                let psi = WallTables::lerp1(&t.half, u) + c;
                let gradient = if GRADIENT {
                    Vec3::new(cx, cy, cz) - WallTables::lerp1(&t.half_slope, u) / t.h * g
                } else {
                    Vec3::ZERO
                };
                WallSample { psi, gradient }
            }
            Located::Inside => WallSample {
                psi: 1.0,
                gradient: Vec3::ZERO,
            },
            Located::Outside => WallSample::default(),
        }
    }
}

/// A point of a wall near a fluid particle, for the wall's friction: the nearest point of
/// one wall surface, the unit normal there (towards the fluid), and the wall volume
/// within the particle's support (the spherical cap of a flat wall at that distance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallPoint {
    /// Nearest point of the surface (m).
    pub point: Vec3,
    /// Unit normal towards the fluid.
    pub normal: Vec3,
    /// Wall volume within the support (m^3).
    pub volume: f32,
}

/// What a [`DensityMap`] holds ([`DensityMap::counts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WallCounts {
    /// Whether the container's walls are in the map.
    pub container: bool,
    /// Box obstacles (closed form).
    pub boxes: usize,
    /// Sphere obstacles (a radial table each).
    pub spheres: usize,
    /// Obstacles through a signed-distance field (capsules, tori, meshes).
    pub fields: usize,
    /// Bricks the fields store (only those near a surface).
    pub field_bricks: usize,
    /// Nodes the fields store.
    pub field_nodes: usize,
    /// Bytes the map holds (capacity), tables and fields together.
    pub heap_bytes: usize,
}

/// The implicit walls of a scene: the container's walls and its obstacles, evaluated per
/// fluid particle. Empty (and free) where a scene's walls are boundary particles.
#[derive(Debug, Clone, Default)]
pub struct DensityMap {
    tables: Option<Box<WallTables>>,
    container: Option<(Vec3, Vec3)>,
    boxes: Vec<(Vec3, Vec3)>,
    spheres: Vec<SphereTable>,
    fields: Vec<FieldTable>,
    shift: f32,
    /// The fluid spacing the map was calibrated for (m; 0 without calibration).
    spacing: f32,
}

/// The map of no wall.
static NO_WALLS: DensityMap = DensityMap::none();

impl DensityMap {
    /// No implicit wall: every sample is zero.
    pub const fn none() -> Self {
        Self {
            tables: None,
            container: None,
            boxes: Vec::new(),
            spheres: Vec::new(),
            fields: Vec::new(),
            shift: 0.0,
            spacing: 0.0,
        }
    }

    /// A shared empty map.
    pub fn empty() -> &'static Self {
        &NO_WALLS
    }

    /// The walls of the box `container` (the fluid inside, `None`: no container walls) and
    /// of the solids (the fluid outside), for `kernel`, calibrated for fluid on a cubic
    /// lattice of spacing `spacing` with particle volume `rest_volume` (`m / rho_0`): every
    /// wall acts from [`DensityMap::calibration_shift`] behind its surface, so that a
    /// lattice resting on a flat wall (first layer half a spacing from it) has exactly the
    /// rest density, as it has in the bulk.
    pub fn new<K: SphKernel>(
        kernel: &K,
        spacing: f32,
        rest_volume: f32,
        container: Option<(Vec3, Vec3)>,
        solids: &[Solid],
    ) -> Self {
        let mut tables = WallTables::new(kernel);
        let w1 = WALL_DENSITY_SCALE;
        let shift = tables.calibration_shift(kernel, spacing, rest_volume / w1);
        tables.weights =
            tables.edge_weights(kernel, spacing, rest_volume, 0.5 * spacing + shift, w1);
        let mut map = Self::with_shift(kernel, tables, shift, container, solids);
        map.spacing = spacing;
        map
    }

    /// The map with every wall acting `shift` behind its surface.
    fn with_shift<K: SphKernel>(
        kernel: &K,
        tables: WallTables,
        shift: f32,
        container: Option<(Vec3, Vec3)>,
        solids: &[Solid],
    ) -> Self {
        let mut boxes = Vec::new();
        let mut spheres = Vec::new();
        let mut fields = Vec::new();
        for s in solids {
            match *s {
                Solid::Box {
                    center,
                    half_extents,
                } => {
                    let e = (half_extents - Vec3::splat(shift)).max(Vec3::splat(1e-6));
                    boxes.push((center - e, center + e))
                }
                Solid::Sphere { center, radius } => {
                    spheres.push(SphereTable::new(kernel, center, (radius - shift).max(1e-6)))
                }
                Solid::Field(ref f) => {
                    // The field's band must hold every point whose support reaches the
                    // shifted solid.
                    debug_assert!(f.band() >= kernel.support() + shift.abs());
                    fields.push(FieldTable::new(kernel, f.clone(), shift))
                }
            }
        }
        Self {
            tables: Some(Box::new(tables)),
            container: container
                .map(|(min, max)| (min - Vec3::splat(shift), max + Vec3::splat(shift))),
            boxes,
            spheres,
            fields,
            shift,
            spacing: 0.0,
        }
    }

    /// How far behind its surface each wall acts (m; negative: in front of it): the
    /// shift that makes a flat wall supply exactly what the missing half of a cubic
    /// lattice would (`psi_1(d / 2 + shift) = V sum_{k >= 1} sum_ij W(|(i d, j d, k d)|)`),
    /// since the kernel's integral over a half-space differs from the lattice's sum.
    pub fn calibration_shift(&self) -> f32 {
        self.shift
    }

    /// Whether the map holds no wall.
    pub fn is_empty(&self) -> bool {
        self.container.is_none()
            && self.boxes.is_empty()
            && self.spheres.is_empty()
            && self.fields.is_empty()
    }

    /// The support radius the map was built for (0 for an empty map).
    pub fn support(&self) -> f32 {
        self.tables.as_ref().map_or(0.0, |t| t.h)
    }

    /// `psi` and its gradient at `x`, summed over every wall (solids that touch the
    /// container, or each other, count their overlap twice).
    #[inline]
    pub fn sample(&self, x: Vec3) -> WallSample {
        self.sample_with::<true>(x)
    }

    /// `psi` alone at `x`: [`DensityMap::sample`] without the gradient (the box terms skip
    /// their slope tables), for the solves' predictions at a moved position.
    #[inline]
    pub fn psi(&self, x: Vec3) -> f32 {
        self.sample_with::<false>(x).psi
    }

    /// Whether no wall reaches `x`: the map has no walls (no tables), or it holds the
    /// container alone and `x` lies at least the support inside each of its faces (the
    /// faces' own test in `WallTables::outside_box` and [`DensityMap::for_each_wall_point`],
    /// so the early answers are the full ones, bit for bit). Most of a scene's fluid is
    /// there; the full path for it cost about 4 % of the Fig. 7 step (sampled with `perf`).
    /// The early test of the sample, the wall walk and the contact excess, inlined into
    /// their callers' loops.
    #[inline(always)]
    fn beyond_reach(&self, x: Vec3) -> bool {
        if self.tables.is_none() {
            return true;
        }
        let Some((min, max)) = self.container else {
            return false;
        };
        if !(self.boxes.is_empty() && self.spheres.is_empty() && self.fields.is_empty()) {
            return false;
        }
        // One compare per side for all three axes (`(0..3).all(..)` was a call per
        // particle, 1.9 % of the Fig. 6 samples); NaN compares false, as it did.
        let h = Vec3::splat(self.support());
        (x - min).cmpge(h).all() && (max - x).cmpge(h).all()
    }

    /// [`DensityMap::sample`], the box gradients only `if GRADIENT` (zero otherwise). The
    /// test for no wall within reach is inlined into the callers' loops (most particles
    /// end there); the rest is [`DensityMap::sample_near`].
    #[inline(always)]
    fn sample_with<const GRADIENT: bool>(&self, x: Vec3) -> WallSample {
        if self.beyond_reach(x) {
            return WallSample::default();
        }
        self.sample_near::<GRADIENT>(x)
    }

    /// [`DensityMap::sample_with`] past its early test.
    #[inline(never)]
    fn sample_near<const GRADIENT: bool>(&self, x: Vec3) -> WallSample {
        let mut out = WallSample::default();
        let Some(t) = self.tables.as_deref() else {
            return out;
        };
        let w1 = t.weights[0];
        if let Some((min, max)) = self.container {
            out += t
                .outside_box::<GRADIENT>(min, max, x)
                .unwrap_or(WallSample {
                    psi: w1,
                    gradient: Vec3::ZERO,
                });
        }
        for &(min, max) in &self.boxes {
            if let Some(o) = t.outside_box::<GRADIENT>(min, max, x) {
                out.psi += w1 - o.psi;
                out.gradient -= o.gradient;
            }
        }
        for s in &self.spheres {
            let o = s.sample(x, t.h);
            out.psi += w1 * o.psi;
            out.gradient += w1 * o.gradient;
        }
        for f in &self.fields {
            let o = f.sample::<GRADIENT>(t, self.shift, x);
            out.psi += w1 * o.psi;
            out.gradient += w1 * o.gradient;
        }
        out
    }

    /// Calls `f` with each wall surface within the support of `x`: every container face,
    /// and the nearest point of each solid. (The test for no wall within reach is inlined
    /// into the caller; the walk itself is not.)
    #[inline(always)]
    pub fn for_each_wall_point(&self, x: Vec3, f: impl FnMut(WallPoint)) {
        if self.beyond_reach(x) {
            return;
        }
        self.wall_points_near(x, f);
    }

    /// [`DensityMap::for_each_wall_point`] past its early test.
    #[inline(never)]
    fn wall_points_near(&self, x: Vec3, mut f: impl FnMut(WallPoint)) {
        let h = self.support();
        let ball = 4.0 / 3.0 * std::f32::consts::PI * h * h * h;
        let volume = |s: f32| {
            let t = (s / h).clamp(-1.0, 1.0);
            ball * (1.0 - t) * (1.0 - t) * (2.0 + t) * 0.25
        };
        if let Some((min, max)) = self.container {
            for a in 0..3 {
                let sides = [(x[a] - min[a], 1.0, min[a]), (max[a] - x[a], -1.0, max[a])];
                for (s, sign, plane) in sides {
                    if s < h {
                        let mut point = x;
                        point[a] = plane;
                        let mut normal = Vec3::ZERO;
                        normal[a] = sign;
                        f(WallPoint {
                            point,
                            normal,
                            volume: volume(s),
                        });
                    }
                }
            }
        }
        for t in &self.fields {
            if let Some((s, g)) = t.field.near(x) {
                // From the surface the wall acts from, as for the boxes and spheres.
                let normal = g.try_normalize().unwrap_or(Vec3::Y);
                let s = s + self.shift;
                if s < h {
                    f(WallPoint {
                        point: x - s * normal,
                        normal,
                        volume: volume(s),
                    });
                }
            }
        }
        let solid_point = |solid: Solid, f: &mut dyn FnMut(WallPoint)| {
            let s = solid.signed_distance(x);
            if s >= h {
                return;
            }
            let (point, normal) = match solid.push_out(x) {
                Some((p, n)) => (p, n),
                None => {
                    let p = solid.closest_point(x);
                    let l = x - p;
                    let len = l.length();
                    (p, if len > 1e-12 { l / len } else { Vec3::Y })
                }
            };
            f(WallPoint {
                point,
                normal,
                volume: volume(s),
            });
        };
        for &(min, max) in &self.boxes {
            solid_point(
                Solid::Box {
                    center: 0.5 * (min + max),
                    half_extents: 0.5 * (max - min),
                },
                &mut f,
            );
        }
        for s in &self.spheres {
            solid_point(
                Solid::Sphere {
                    center: s.center,
                    radius: s.radius,
                },
                &mut f,
            );
        }
    }

    /// How much more the nearest wall surface adds to the density at `x` than it adds at
    /// the contact distance `at` (in spacings from the surface), in units of `rho_0`, and
    /// its gradient (1/m): the largest over the walls within reach of `e = w (psi_1(s) -
    /// psi_1(s_c))`, with `s` the distance to the surface the wall acts from and `s_c` the
    /// contact distance there, or 0. A function of the position alone (the contact
    /// forces: [`crate::pressure::wcsph`], [`crate::integrate::add_wall_contact`]).
    #[inline(always)]
    pub fn contact_excess(&self, x: Vec3, at: f32) -> (f32, Vec3) {
        if self.beyond_reach(x) {
            // No wall point (the test `for_each_wall_point` makes first), so no excess:
            // most of a scene's fluid, every step (inlined into the caller's loop).
            return (0.0, Vec3::ZERO);
        }
        self.contact_excess_near(x, at)
    }

    /// [`DensityMap::contact_excess`] past its early test.
    #[inline(never)]
    fn contact_excess_near(&self, x: Vec3, at: f32) -> (f32, Vec3) {
        let Some(t) = self.tables.as_deref() else {
            return (0.0, Vec3::ZERO);
        };
        let rest = WallTables::lerp1(&t.half, (at * self.spacing + self.shift) / t.h);
        let (mut worst, mut gradient) = (0.0f32, Vec3::ZERO);
        self.for_each_wall_point(x, |p| {
            let s = (x - p.point).dot(p.normal);
            let e = WallTables::lerp1(&t.half, s / t.h) - rest;
            if e > worst {
                worst = e;
                gradient = -WallTables::lerp1(&t.half_slope, s / t.h) / t.h * p.normal;
            }
        });
        let w = t.weights[0];
        (w * worst, w * gradient)
    }

    /// Wall volume within the support of `x` over every wall (m^3), as
    /// [`DensityMap::for_each_wall_point`] counts it.
    #[inline]
    pub fn volume_near(&self, x: Vec3) -> f32 {
        let mut v = 0.0;
        self.for_each_wall_point(x, |p| v += p.volume);
        v
    }

    /// What the map holds, for reports (`fluid-morph check`).
    pub fn counts(&self) -> WallCounts {
        WallCounts {
            container: self.container.is_some(),
            boxes: self.boxes.len(),
            spheres: self.spheres.len(),
            fields: self.fields.len(),
            field_bricks: self.fields.iter().map(|f| f.field.stored_bricks()).sum(),
            field_nodes: self.fields.iter().map(|f| f.field.nodes().len()).sum(),
            heap_bytes: self.heap_bytes(),
        }
    }

    /// Bytes held (capacity).
    pub fn heap_bytes(&self) -> usize {
        let t = self.tables.as_deref().map_or(0, |t| {
            std::mem::size_of::<WallTables>()
                + 4 * (t.half.capacity()
                    + t.half_slope.capacity()
                    + t.quarter.capacity()
                    + t.quarter_slope.capacity()
                    + t.octant.capacity()
                    + t.octant_slope.capacity())
        });
        t + self.boxes.capacity() * 24
            + self
                .spheres
                .iter()
                .map(|s| {
                    std::mem::size_of::<SphereTable>() + 4 * (s.psi.capacity() + s.slope.capacity())
                })
                .sum::<usize>()
            + self
                .fields
                .iter()
                .map(|f| f.field.heap_bytes() + 16 * f.correction.capacity())
                .sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{CubicSpline, WendlandC2};

    impl DensityMap {
        /// The map of the walls where they are (no calibration shift).
        fn exact<K: SphKernel>(k: &K, container: Option<(Vec3, Vec3)>, solids: &[Solid]) -> Self {
            Self::with_shift(k, WallTables::new(k), 0.0, container, solids)
        }
    }

    /// The map's gradient at `x` is the derivative of its `psi` (central differences)
    /// within `tol` on every axis.
    fn gradient_is_the_derivative(map: &DensityMap, x: Vec3, tol: f32, what: &str) {
        let g = map.sample(x).gradient;
        let e = 1e-4;
        for a in 0..3 {
            let mut dx = Vec3::ZERO;
            dx[a] = e;
            let fd = (map.psi(x + dx) - map.psi(x - dx)) / (2.0 * e);
            assert!(
                (fd - g[a]).abs() < tol,
                "{what} at {x}, axis {a}: gradient {} against {fd}",
                g[a]
            );
        }
    }

    /// `int_B W(x - x') dx'` by brute force: midpoint sums over the support's cube at
    /// `cells` per axis, `inside(x')` telling the solid.
    fn brute<K: SphKernel>(k: &K, x: Vec3, cells: usize, inside: impl Fn(Vec3) -> bool) -> f64 {
        let h = k.support();
        let d = 2.0 * h / cells as f32;
        let mut s = 0.0f64;
        for i in 0..cells {
            for j in 0..cells {
                for l in 0..cells {
                    let o = Vec3::new(i as f32, j as f32, l as f32) * d - Vec3::splat(h - 0.5 * d);
                    if inside(x + o) {
                        s += k.w(o.length()) as f64;
                    }
                }
            }
        }
        s * (d as f64).powi(3)
    }

    /// The container alone answers points beyond every wall's reach early
    /// (`beyond_reach`); those answers are the full path's, bit for bit: the same container
    /// with a sphere far from every point (so the early answer is off) gives the same
    /// samples, wall points and volumes, inside, at and across the reach of each face.
    #[test]
    fn points_beyond_the_walls_reach_get_the_full_answers() {
        let k = CubicSpline::new(0.04);
        let (cmin, cmax) = (Vec3::ZERO, Vec3::new(0.5, 0.3, 0.4));
        let alone = DensityMap::new(&k, 0.02, 8e-6, Some((cmin, cmax)), &[]);
        let far = Solid::Sphere {
            center: Vec3::new(5.0, 5.0, 5.0),
            radius: 0.05,
        };
        let with_far = DensityMap::new(&k, 0.02, 8e-6, Some((cmin, cmax)), &[far]);
        let h = alone.support();
        let (min, max) = alone.container.expect("a container");
        let mut early = 0;
        for i in 0..=40 {
            for j in 0..=24 {
                for l in 0..=32 {
                    let mut x = Vec3::new(i as f32, j as f32, l as f32) * 0.0125;
                    // Some points exactly at the reach of the low faces.
                    if i == 3 {
                        x.x = min.x + h;
                    }
                    early += alone.beyond_reach(x) as usize;
                    assert!(!with_far.beyond_reach(x));
                    assert_eq!(alone.sample(x), with_far.sample(x), "{x}");
                    assert_eq!(alone.psi(x).to_bits(), with_far.psi(x).to_bits(), "{x}");
                    assert_eq!(
                        alone.volume_near(x).to_bits(),
                        with_far.volume_near(x).to_bits(),
                        "{x}"
                    );
                    let (e, g) = alone.contact_excess(x, 0.5);
                    let (e2, g2) = with_far.contact_excess(x, 0.5);
                    assert_eq!((e.to_bits(), g), (e2.to_bits(), g2), "{x}");
                }
            }
        }
        assert!(early > 1000, "{early} points beyond reach");
        assert!(!alone.beyond_reach(max - Vec3::splat(0.5 * h)));
    }

    #[test]
    fn the_tables_are_the_kernel_integrals_over_the_walls() {
        let h = 0.04;
        for kind in ["cubic", "wendland"] {
            let check = |map: &DensityMap, x: Vec3, inside: &dyn Fn(Vec3) -> bool| {
                let s = map.sample(x);
                let want = match kind {
                    "cubic" => brute(&CubicSpline::new(h), x, 96, inside),
                    _ => brute(&WendlandC2::new(h), x, 96, inside),
                };
                assert!(
                    (s.psi as f64 - want).abs() < 2e-3,
                    "{kind} at {x}: psi {} against {want}",
                    s.psi
                );
                gradient_is_the_derivative(map, x, 0.02 / h, kind);
            };
            let (cmin, cmax) = (Vec3::ZERO, Vec3::new(0.5, 0.3, 0.4));
            let sphere = Solid::Sphere {
                center: Vec3::new(0.25, 0.15, 0.2),
                radius: 0.05,
            };
            let obstacle = Solid::Box {
                center: Vec3::new(0.1, 0.2, 0.1),
                half_extents: Vec3::new(0.02, 0.01, 0.03),
            };
            let map = match kind {
                "cubic" => DensityMap::exact(
                    &CubicSpline::new(h),
                    Some((cmin, cmax)),
                    &[sphere.clone(), obstacle.clone()],
                ),
                _ => DensityMap::exact(
                    &WendlandC2::new(h),
                    Some((cmin, cmax)),
                    &[sphere.clone(), obstacle.clone()],
                ),
            };
            let outside_container = |p: Vec3| !(p.cmpge(cmin).all() && p.cmple(cmax).all());
            let solid = |p: Vec3| {
                outside_container(p)
                    || sphere.signed_distance(p) < 0.0
                    || obstacle.signed_distance(p) < 0.0
            };
            // Away from everything, on a face, an edge, a corner, beyond a wall, by the
            // sphere, by the thin box's edge and inside it. Every plane lies on a cell
            // edge of the brute-force sums (multiples of h / 48), so they resolve it.
            for x in [
                Vec3::new(0.4, 0.15, 0.3),
                Vec3::new(0.4, 0.005, 0.3),
                Vec3::new(0.4, 0.01, 0.0125),
                Vec3::new(0.49, 0.0125, 0.0075),
                Vec3::new(0.4, -0.01, 0.3),
                Vec3::new(0.25, 0.15, 0.262),
                Vec3::new(0.13, 0.215, 0.135),
                Vec3::new(0.1, 0.2, 0.1),
            ] {
                check(&map, x, &solid);
            }
        }
    }

    #[test]
    fn a_shape_s_walls_are_the_kernel_integral_over_it() {
        use crate::boundary::sdf_field::{ExactDistance, band_for, cell_for};
        let h = 0.04;
        let k = CubicSpline::new(h);
        // A torus about y (no box or sphere table can give it) and a box as a field.
        let (c, big, small) = (Vec3::new(0.3, 0.25, 0.2), 0.12, 0.05);
        let torus = move |p: Vec3| {
            let q = p - c;
            let ring = Vec3::new(q.x, 0.0, q.z).length() - big;
            (ring * ring + q.y * q.y).sqrt() - small
        };
        let (bc, be) = (Vec3::new(0.3, 0.25, 0.2), Vec3::new(0.1, 0.06, 0.08));
        let block = move |p: Vec3| {
            let q = (p - bc).abs() - be;
            q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
        };
        let field = |f: ExactDistance, lo: Vec3, hi: Vec3| {
            Solid::Field(Arc::new(SdfField::new(
                f,
                (lo, hi),
                cell_for(h),
                band_for(h),
            )))
        };
        let e = Vec3::new(big + small, small, big + small);
        let torus_map = DensityMap::exact(&k, None, &[field(Arc::new(torus), c - e, c + e)]);
        for x in [
            c + Vec3::new(big + small + 0.01, 0.0, 0.0),
            c + Vec3::new(0.0, small - 0.005, big),
            c + Vec3::new(-big, 0.0, 0.0),
            c + Vec3::new(0.0, 0.0, big - small - 0.02),
            c + Vec3::new(0.09, 0.04, 0.09),
            c + Vec3::new(big + small + 0.05, 0.0, 0.0),
        ] {
            let got = torus_map.sample(x);
            let want = brute(&k, x, 96, |p| torus(p) < 0.0);
            assert!(
                (got.psi as f64 - want).abs() < 3e-3,
                "torus at {x}: psi {} against {want}",
                got.psi
            );
            gradient_is_the_derivative(&torus_map, x, 0.05 / h, "torus");
        }
        // A box as a field agrees with the box's exact tables, on its faces to rounding.
        let as_field = DensityMap::exact(&k, None, &[field(Arc::new(block), bc - be, bc + be)]);
        let as_box = DensityMap::exact(
            &k,
            None,
            &[Solid::Box {
                center: bc,
                half_extents: be,
            }],
        );
        // At its edges and corners to the field's cell: a sharp edge is rounded over
        // about a cell (h / 4), where the sampled distance is curved.
        for (x, tol) in [
            (bc + Vec3::new(0.0, be.y + 0.01, 0.0), 2e-4),
            (bc + Vec3::new(be.x - 0.01, 0.0, 0.0), 2e-4),
            (bc + Vec3::new(be.x + 0.01, be.y + 0.01, 0.0), 0.01),
            (bc + Vec3::new(be.x + 0.005, be.y + 0.005, 0.0), 0.04),
            (bc + be + Vec3::splat(0.004), 0.04),
        ] {
            let (f, b) = (as_field.sample(x), as_box.sample(x));
            assert!(
                (f.psi - b.psi).abs() < tol,
                "{x}: {} against {}",
                f.psi,
                b.psi
            );
            assert!(
                (f.gradient - b.gradient).length() < 2000.0 * tol,
                "{x}: {} against {}",
                f.gradient,
                b.gradient
            );
        }
        assert_eq!(
            as_field.sample(bc + Vec3::splat(0.5)),
            WallSample::default()
        );
        assert!((as_field.sample(bc).psi - 1.0).abs() < 1e-5);
    }

    #[test]
    fn walls_far_away_and_no_walls_give_nothing() {
        let k = CubicSpline::new(0.04);
        let map = DensityMap::exact(&k, Some((Vec3::ZERO, Vec3::ONE)), &[]);
        assert_eq!(map.sample(Vec3::splat(0.5)), WallSample::default());
        assert_eq!(
            DensityMap::empty().sample(Vec3::ZERO),
            WallSample::default()
        );
        let deep = map.sample(Vec3::new(0.5, -0.1, 0.5));
        assert_eq!(deep.psi, 1.0);
        // Half the kernel lies beyond a flat wall through the particle.
        let on = map.sample(Vec3::new(0.5, 0.0, 0.5));
        assert!((on.psi - 0.5).abs() < 1e-4, "{}", on.psi);
        assert!(on.gradient.y < 0.0 && on.gradient.x == 0.0);
        let mut n = 0;
        map.for_each_wall_point(Vec3::new(0.5, 0.01, 0.99), |p| {
            n += 1;
            assert!(p.volume > 0.0 && p.normal.length() == 1.0);
        });
        assert_eq!(n, 2);
    }
}
