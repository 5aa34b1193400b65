//! A solid of any shape for the implicit walls: its signed distance sampled on a sparse
//! grid near the surface, as Koschier & Bender 2017 store their density maps (there on
//! cubic polynomials over every cell of the box around the solid; here trilinear on
//! bricks of `BRICK^3` cells, only where the surface is within reach).
//!
//! The field knows nothing of kernels: [`crate::boundary::DensityMap`] integrates the
//! kernel over the solid it describes. The position guard and the wall friction read the
//! distance and its gradient (the normal) from it.

use glam::Vec3;
use std::sync::Arc;

/// The field's cell for a fluid of support radius `h`: a quarter support.
pub fn cell_for(h: f32) -> f32 {
    0.25 * h
}

/// How far from a shape's surface its field is kept for a fluid of support radius `h`:
/// one and a half supports, so that every point whose support reaches the solid's
/// calibrated surface (at most half a support from the true one) is inside the band.
pub fn band_for(h: f32) -> f32 {
    1.5 * h
}

/// What the field of a shape with world bounds `bounds` may take: the cells of its whole
/// grid (the budget's measure; only the bricks near the surface are stored) and the bytes
/// of the bricks a shell of the bounding box's surface and twice the band would store,
/// with its correction table (an estimate for the memory budget).
pub fn budget(bounds: (Vec3, Vec3), cell: f32, band: f32) -> (u64, u64) {
    let grow = Vec3::splat(band + 2.0 * cell);
    let e = ((bounds.1 - bounds.0 + 2.0 * grow) / cell).max(Vec3::ONE);
    let cells = (e.x as f64) * (e.y as f64) * (e.z as f64);
    let b = e / BRICK as f32 + Vec3::ONE;
    let shell = 2.0
        * (b.x * b.y + b.y * b.z + b.z * b.x) as f64
        * ((2.0 * band / (cell * BRICK as f32)) as f64 + 1.0);
    let bricks = shell.min((b.x * b.y * b.z) as f64);
    let bytes = bricks * (BRICK_NODES * 32) as f64 + (b.x * b.y * b.z) as f64 * 4.0;
    (
        cells.min(u64::MAX as f64 / 4.0) as u64,
        bytes.min(u64::MAX as f64 / 4.0) as u64,
    )
}

/// Cells per brick edge.
pub const BRICK: usize = 8;
/// Nodes per brick edge (a brick stores its own copy of the nodes on its faces).
const BN: usize = BRICK + 1;
/// Nodes per brick.
pub const BRICK_NODES: usize = BN * BN * BN;

/// The exact signed distance of a solid (m, negative inside), as the grid samples it.
pub type ExactDistance = Arc<dyn Fn(Vec3) -> f32 + Send + Sync>;

/// What a brick of the grid holds.
const OUTSIDE: u32 = u32::MAX;
const INSIDE: u32 = u32::MAX - 1;

/// Where a point lies in the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Located {
    /// Within a stored brick: the index of the lower corner node of its cell in the node
    /// arrays, and the point's position in the cell (`[0, 1]^3`).
    Near {
        /// Index of the cell's lower corner node.
        base: usize,
        /// Position in the cell.
        frac: Vec3,
    },
    /// Further than the field's band inside the solid.
    Inside,
    /// Further than the band outside the solid, or outside the grid.
    Outside,
}

/// The signed distance of one solid near its surface.
#[derive(Clone)]
pub struct SdfField {
    origin: Vec3,
    cell: f32,
    band: f32,
    bricks: [usize; 3],
    /// Per brick: its slot among the stored bricks, or [`INSIDE`] / [`OUTSIDE`].
    index: Vec<u32>,
    /// Per stored brick, `BRICK_NODES` nodes in x-fastest order: the signed distance and
    /// its gradient (central differences of the exact distance's samples).
    nodes: Vec<[f32; 4]>,
    exact: ExactDistance,
}

impl std::fmt::Debug for SdfField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SdfField")
            .field("origin", &self.origin)
            .field("cell", &self.cell)
            .field("band", &self.band)
            .field("bricks", &self.bricks)
            .field("stored", &self.stored_bricks())
            .finish()
    }
}

impl PartialEq for SdfField {
    fn eq(&self, o: &Self) -> bool {
        self.origin == o.origin
            && self.cell == o.cell
            && self.band == o.band
            && self.index == o.index
            && self.nodes == o.nodes
    }
}

impl SdfField {
    /// Samples `exact` at cell size `cell` over the bounds `(lo, hi)` of the solid, grown
    /// by `band` and a cell, keeping the bricks that come within `band` of the surface.
    /// Deterministic (each brick's nodes depend on its own samples only).
    pub fn new(exact: ExactDistance, bounds: (Vec3, Vec3), cell: f32, band: f32) -> Self {
        let grow = Vec3::splat(band + 2.0 * cell);
        let origin = bounds.0 - grow;
        let extent = bounds.1 + grow - origin;
        let brick_size = cell * BRICK as f32;
        let bricks = [0, 1, 2].map(|a| ((extent[a] / brick_size).ceil() as usize).max(1));
        let count = bricks[0] * bricks[1] * bricks[2];
        let corner = |b: usize| {
            let (i, j, k) = (
                b % bricks[0],
                (b / bricks[0]) % bricks[1],
                b / (bricks[0] * bricks[1]),
            );
            origin + Vec3::new(i as f32, j as f32, k as f32) * brick_size
        };
        // A brick whose centre is further from the surface than the band plus its own
        // half diagonal holds no point within the band (a distance is 1-Lipschitz).
        let reach = band + 0.5 * 3f32.sqrt() * brick_size;
        let mut class = vec![0u32; count];
        crate::parallel::for_each_task_mut(&mut class, |b, c| {
            let s = exact(corner(b) + Vec3::splat(0.5 * brick_size));
            *c = if s > reach {
                OUTSIDE
            } else if s < -reach {
                INSIDE
            } else {
                0
            };
        });
        let mut stored = Vec::new();
        let mut index = class;
        for (b, c) in index.iter_mut().enumerate() {
            if *c == 0 {
                *c = stored.len() as u32;
                stored.push(b);
            }
        }
        let mut per_brick: Vec<Vec<[f32; 4]>> = vec![Vec::new(); stored.len()];
        crate::parallel::for_each_task_mut(&mut per_brick, |s, out| {
            // The brick's nodes with a halo of one node for the central differences.
            const H: usize = BN + 2;
            let base = corner(stored[s]) - Vec3::splat(cell);
            let mut d = vec![0.0f32; H * H * H];
            for k in 0..H {
                for j in 0..H {
                    for i in 0..H {
                        d[(k * H + j) * H + i] =
                            exact(base + Vec3::new(i as f32, j as f32, k as f32) * cell);
                    }
                }
            }
            let at = |i: usize, j: usize, k: usize| d[(k * H + j) * H + i];
            out.reserve_exact(BRICK_NODES);
            for k in 1..=BN {
                for j in 1..=BN {
                    for i in 1..=BN {
                        let g = Vec3::new(
                            at(i + 1, j, k) - at(i - 1, j, k),
                            at(i, j + 1, k) - at(i, j - 1, k),
                            at(i, j, k + 1) - at(i, j, k - 1),
                        ) / (2.0 * cell);
                        out.push([at(i, j, k), g.x, g.y, g.z]);
                    }
                }
            }
        });
        Self {
            origin,
            cell,
            band,
            bricks,
            index,
            nodes: per_brick.concat(),
            exact,
        }
    }

    /// Cell size (m).
    pub fn cell(&self) -> f32 {
        self.cell
    }

    /// How far from the surface the stored bricks reach at least (m).
    pub fn band(&self) -> f32 {
        self.band
    }

    /// Number of bricks stored.
    pub fn stored_bricks(&self) -> usize {
        self.nodes.len() / BRICK_NODES
    }

    /// The nodes: signed distance and gradient, `BRICK_NODES` per stored brick.
    pub fn nodes(&self) -> &[[f32; 4]] {
        &self.nodes
    }

    /// The positions of every node, in the order of [`SdfField::nodes`].
    pub fn node_positions(&self) -> Vec<Vec3> {
        let mut out = vec![Vec3::ZERO; self.nodes.len()];
        for (b, &slot) in self.index.iter().enumerate() {
            if slot >= INSIDE {
                continue;
            }
            let bi = [
                b % self.bricks[0],
                (b / self.bricks[0]) % self.bricks[1],
                b / (self.bricks[0] * self.bricks[1]),
            ];
            let corner = self.origin
                + Vec3::new(bi[0] as f32, bi[1] as f32, bi[2] as f32) * (BRICK as f32 * self.cell);
            for r in 0..BRICK_NODES {
                let (i, j, k) = (r % BN, (r / BN) % BN, r / (BN * BN));
                out[slot as usize * BRICK_NODES + r] =
                    corner + Vec3::new(i as f32, j as f32, k as f32) * self.cell;
            }
        }
        out
    }

    /// Where `x` lies.
    #[inline]
    pub fn locate(&self, x: Vec3) -> Located {
        let u = (x - self.origin) / self.cell;
        if !(u.cmpge(Vec3::ZERO).all()) {
            return Located::Outside;
        }
        let (bx, by, bz) = (
            u.x as usize / BRICK,
            u.y as usize / BRICK,
            u.z as usize / BRICK,
        );
        if bx >= self.bricks[0] || by >= self.bricks[1] || bz >= self.bricks[2] {
            return Located::Outside;
        }
        let slot = self.index[(bz * self.bricks[1] + by) * self.bricks[0] + bx];
        match slot {
            OUTSIDE => Located::Outside,
            INSIDE => Located::Inside,
            s => {
                let c = [
                    (u.x as usize - bx * BRICK).min(BRICK - 1),
                    (u.y as usize - by * BRICK).min(BRICK - 1),
                    (u.z as usize - bz * BRICK).min(BRICK - 1),
                ];
                let frac = u - Vec3::new(
                    (bx * BRICK + c[0]) as f32,
                    (by * BRICK + c[1]) as f32,
                    (bz * BRICK + c[2]) as f32,
                );
                Located::Near {
                    base: s as usize * BRICK_NODES + (c[2] * BN + c[1]) * BN + c[0],
                    frac,
                }
            }
        }
    }

    /// Trilinear interpolation of `values` (one per node, in the order of
    /// [`SdfField::nodes`]) at a located point.
    #[inline]
    pub fn interpolate(values: &[[f32; 4]], base: usize, frac: Vec3) -> [f32; 4] {
        let v = |o: usize| values[base + o];
        let lerp =
            |a: [f32; 4], b: [f32; 4], t: f32| [0, 1, 2, 3].map(|c| a[c] + (b[c] - a[c]) * t);
        let (sx, sy, sz) = (1, BN, BN * BN);
        let x00 = lerp(v(0), v(sx), frac.x);
        let x10 = lerp(v(sy), v(sy + sx), frac.x);
        let x01 = lerp(v(sz), v(sz + sx), frac.x);
        let x11 = lerp(v(sz + sy), v(sz + sy + sx), frac.x);
        lerp(lerp(x00, x10, frac.y), lerp(x01, x11, frac.y), frac.z)
    }

    /// The signed distance and its gradient at a located point: the trilinear blend of
    /// each corner's value carried half way along its gradient, `sum_i w_i (s_i + g_i .
    /// (x - x_i) / 2)`, which is exact for every quadratic distance (plain trilinear
    /// interpolation is exact for linear ones only, and a distance is curved wherever the
    /// surface is), and the trilinear gradient.
    #[inline]
    pub fn distance_at(&self, base: usize, frac: Vec3) -> (f32, Vec3) {
        let (sx, sy, sz) = (1, BN, BN * BN);
        let mut s = 0.0;
        let mut g = Vec3::ZERO;
        for c in 0..8 {
            let o = Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, (c >> 2) as f32);
            let w = (Vec3::ONE - o + (2.0 * o - Vec3::ONE) * frac).element_product();
            let [v, gx, gy, gz] =
                self.nodes[base + (c & 1) * sx + ((c >> 1) & 1) * sy + (c >> 2) * sz];
            let gc = Vec3::new(gx, gy, gz);
            s += w * (v + 0.5 * self.cell * gc.dot(frac - o));
            g += w * gc;
        }
        (s, g)
    }

    /// The signed distance and its gradient at `x` from the grid, or `None` further than
    /// the band from the surface ([`Located::Inside`] / [`Located::Outside`]).
    #[inline]
    pub fn near(&self, x: Vec3) -> Option<(f32, Vec3)> {
        match self.locate(x) {
            Located::Near { base, frac } => Some(self.distance_at(base, frac)),
            _ => None,
        }
    }

    /// The signed distance at `x` (m): from the grid near the surface, else the exact one.
    pub fn signed_distance(&self, x: Vec3) -> f32 {
        match self.near(x) {
            Some((s, _)) => s,
            None => (self.exact)(x),
        }
    }

    /// The outward unit normal and signed distance at `x`: from the grid near the surface,
    /// else by central differences of the exact distance.
    pub fn distance_and_normal(&self, x: Vec3) -> (f32, Vec3) {
        let (s, g) = self.near(x).unwrap_or_else(|| {
            let e = 0.5 * self.cell;
            let f = &self.exact;
            let g = Vec3::new(
                f(x + Vec3::X * e) - f(x - Vec3::X * e),
                f(x + Vec3::Y * e) - f(x - Vec3::Y * e),
                f(x + Vec3::Z * e) - f(x - Vec3::Z * e),
            ) / (2.0 * e);
            (f(x), g)
        });
        (s, g.try_normalize().unwrap_or(Vec3::Y))
    }

    /// Bytes held (capacity).
    pub fn heap_bytes(&self) -> usize {
        self.index.capacity() * 4 + self.nodes.capacity() * 16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_reproduces_a_sphere_s_distance_near_its_surface_only() {
        let (c, r) = (Vec3::new(0.1, 0.2, 0.3), 0.25);
        let exact: ExactDistance = Arc::new(move |p: Vec3| (p - c).length() - r);
        let cell = 0.005;
        let band = 0.03;
        let f = SdfField::new(exact, (c - Vec3::splat(r), c + Vec3::splat(r)), cell, band);
        let total = f.index.len();
        assert!(
            f.stored_bricks() < total / 2,
            "{} of {total} bricks",
            f.stored_bricks()
        );
        // The nodes are where node_positions says, and every point within the band of
        // the surface is near, with the distance to second order in the cell.
        let pos = f.node_positions();
        for n in [0, 100, f.nodes.len() - 1] {
            assert!((f.nodes[n][0] - ((pos[n] - c).length() - r)).abs() < 1e-5);
        }
        let mut state = 3u32;
        let mut rand = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1 << 24) as f32
        };
        for _ in 0..2000 {
            let dir = Vec3::new(rand() - 0.5, rand() - 0.5, rand() - 0.5).normalize();
            let s = (2.0 * rand() - 1.0) * band;
            let p = c + dir * (r + s);
            let (d, g) = f.near(p).expect("within the band");
            assert!((d - s).abs() < 2e-6, "{p}: {d} against {s}");
            assert!((g - dir).length() < 0.01, "{p}: gradient {g}");
            let (d2, n) = f.distance_and_normal(p);
            assert_eq!(d2, d);
            assert!((n.length() - 1.0).abs() < 1e-5);
        }
        assert_eq!(f.locate(c), Located::Inside);
        assert_eq!(f.locate(c + Vec3::splat(10.0)), Located::Outside);
        assert!((f.signed_distance(c) + r).abs() < 1e-6);
        let (s, n) = f.distance_and_normal(c + Vec3::new(0.0, 0.1, 0.0));
        assert!((s + 0.15).abs() < 1e-5 && (n - Vec3::Y).length() < 1e-3);
    }
}
