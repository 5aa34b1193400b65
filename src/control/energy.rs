//! Control energy (§1.4.1, eq. 5-15): the accelerations control particles apply to the
//! fluid. Pure functions over slices; the systems in `crate::systems` call only the terms a
//! scene enables.
//!
//! Conventions (the paper leaves them open):
//! - One control radius `H` for every term (the paper writes `h` in eq. 5, 6, 13 and `H`
//!   in eq. 7, 9). Kernel sums use the normalised kernel `W~(r) = W(r, H) / W(0, H)`, 1 at
//!   the control particle and 0 at `H`, so the weights `w_a` (m/s^2) and `w_v`, `eta`
//!   (1/s) are plain accelerations and rates, independent of `H`.
//! - Every term is an acceleration added to the fluid particle.

use crate::grid::NeighbourGrid;
use crate::kernel::SphKernel;
use crate::simd::{Cluster, LANES, lane_weights};
use glam::Vec3;

/// One control particle set as the terms read it: a grid with cells of `H / SET_REACH`
/// and copies of the positions, velocities and attraction scalings in the grid's cell
/// order, so the search reads them straight through, plus the set's bounds (a fluid
/// particle more than `2 H` outside them skips the set).
#[derive(Debug, Clone, Default)]
pub struct ControlSet {
    grid: NeighbourGrid,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
    scale: Vec<f32>,
    lo: Vec3,
    hi: Vec3,
}

impl ControlSet {
    /// An empty set over `grid` (its cells should be `H / SET_REACH`).
    pub fn new(grid: NeighbourGrid) -> Self {
        Self {
            grid,
            lo: Vec3::INFINITY,
            hi: Vec3::NEG_INFINITY,
            ..Default::default()
        }
    }

    /// Bins the control particles and copies positions and velocities into cell order;
    /// every scaling is reset to 1 (see [`ControlSet::set_scale`]). No allocation once the
    /// buffers have grown to the set's size.
    pub fn set_points(&mut self, position: &[Vec3], velocity: &[Vec3]) {
        assert_eq!(position.len(), velocity.len());
        self.grid.build(position);
        let order = self.grid.sorted_indices();
        self.position.clear();
        self.position
            .extend(order.iter().map(|&i| position[i as usize]));
        self.velocity.clear();
        self.velocity
            .extend(order.iter().map(|&i| velocity[i as usize]));
        self.scale.clear();
        self.scale.resize(position.len(), 1.0);
        (self.lo, self.hi) = position
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), p| {
                (a.min(*p), b.max(*p))
            });
    }

    /// Sets the attraction scaling of every control particle (`scale[i]` for particle `i`
    /// of the slices given to [`ControlSet::set_points`]).
    pub fn set_scale(&mut self, scale: &[f32]) {
        assert_eq!(scale.len(), self.scale.len());
        for (s, &i) in self.scale.iter_mut().zip(self.grid.sorted_indices()) {
            *s = scale[i as usize];
        }
    }

    /// Number of control particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// No control particle.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Whether `p` lies within `margin` of the set's bounding box.
    #[inline]
    fn near(&self, p: Vec3, margin: f32) -> bool {
        p.cmpge(self.lo - margin).all() && p.cmple(self.hi + margin).all()
    }
}

/// The grid over the fluid for eq. 9 has cells of `H / GRID_REACH` and is searched
/// `GRID_REACH` cells around a control particle: `(2 GRID_REACH + 1)^3 / GRID_REACH^3 =
/// 15.6 H^3` of candidates against `27 H^3` with cells of `H` (the fluid is dense, so
/// the rows are long either way).
pub const GRID_REACH: u32 = 2;

/// The control sets' own grids have cells of `H / SET_REACH` and the terms search
/// `SET_REACH` cells around a fluid particle. Control sets are sparse (about one
/// particle per cell of `H / 2`), so with cells of `H / 2` the 25 rows of a search held
/// about two candidates each and the walk cost more than the candidates; cells of `H`
/// give 9 rows of about 13, tested `LANES` at a time. The spring's nearest control
/// particle is found exactly up to `2 H`: when none lies within `H` (the distance the
/// block guarantees), a ball search up to the nearest candidate seen, at most `2 H`,
/// follows. (Cells of `H / 2` with a search cut to `H` once doubled the leaked particles
/// of the Fig. 7 quick scene, 50 to 95.)
pub const SET_REACH: u32 = 1;

/// Eq. 9: fluid density at every control particle, `rho_i = sum_j m W(x_ij, H)`
/// (`fluid_grid`: cells of `H / GRID_REACH`, built over the fluid positions).
pub fn control_density<K: SphKernel>(
    kernel: &K,
    control: &[Vec3],
    fluid_grid: &NeighbourGrid,
    mass: f32,
    out: &mut [f32],
) {
    crate::parallel::for_each_mut(out, |i, rho| {
        *rho = mass * density_at(kernel, control[i], fluid_grid);
    });
}

crate::wide_fn! {
    /// `sum_j W(|p - x_j|, H)` over the points of `grid` (cells of `H / GRID_REACH`) within
    /// `H`: candidates `LANES` at a time, every lane weighed (0 outside `H`) and summed in
    /// its own lane, the lanes added in order at the end (no branch per candidate).
    fn density_at<K: SphKernel>(kernel: &K, p: Vec3, grid: &NeighbourGrid) -> f32 {
        let h = kernel.support();
        let pts = grid.points();
        let mut s = [0.0f32; LANES];
        let block = grid.block(p, GRID_REACH);
        for z in block.z0..=block.z1 {
            for y in block.y0..=block.y1 {
                let row = grid.row(&block, y, z);
                let mut k = row.start;
                while k < row.end {
                    let (d2, mask) = pts.block(k, row.end, p, h * h);
                    let m = lane_weights(mask);
                    let r: [f32; LANES] = std::array::from_fn(|l| d2[l].sqrt());
                    let w = kernel.w_lanes(&r);
                    for l in 0..LANES {
                        s[l] += w[l] * m[l];
                    }
                    k += LANES;
                }
            }
        }
        s.iter().sum()
    }
}

/// Eq. 8: the paper's fill-density scaling `beta_i = 1 + rho_0 / (rho_i + mu)`: poorly
/// filled control particles pull harder.
pub fn fill_density_scaling(rho: &[f32], rest_density: f32, mu: f32, out: &mut [f32]) {
    for (b, r) in out.iter_mut().zip(rho) {
        *b = 1.0 + rest_density / (r + mu);
    }
}

/// Eq. 5's `a_i` after Thürey et al. 2009: `1 - min(1, rho_i / rho_0)`, zero where the
/// control particle is already surrounded by enough fluid.
pub fn thuerey_scaling(rho: &[f32], rest_density: f32, out: &mut [f32]) {
    for (a, r) in out.iter_mut().zip(rho) {
        *a = 1.0 - (r / rest_density).min(1.0);
    }
}

/// The control terms a scene enables, for one control set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Terms {
    /// `w_a` of eq. 7 / 5 (m/s^2); 0 with `w_v = 0` switches the coarse energy off.
    pub w_a: f32,
    /// `w_v` of eq. 6 (1/s).
    pub w_v: f32,
    /// `zeta` of eq. 10.
    pub zeta: f32,
    /// Eq. 11-12 `(psi, gamma, delta)`, if on.
    pub spring: Option<(f32, f32, f32)>,
    /// Eq. 13-14 `eta` (1/s), if on.
    pub eta: Option<f32>,
}

/// Adds the enabled terms of eq. 5-15 of one control set to `out`, in one pass over each
/// fluid particle's control neighbours. The combination of terms is a compile-time choice
/// (eight monomorphised loops), so a term that is off costs nothing in the loop.
///
/// - Coarse (eq. 7 or 5, 6, 10): `zeta (w_a sum_i s_i (p_i - p_j) / |p_i - p_j| W~ +
///   w_v sum_i (v_i - v_j) W~)` over control particles within `H`.
/// - Spring (eq. 11-12, in the behaviour the text describes): with `q_j` the nearest
///   control particle to `p_j` within `2 H` and `d = |p_j - q_j|`,
///   `f(d) = 1 / (1 + exp(gamma - delta d))` and `E_s = psi (2 f(d) - 1) (q_j - p_j) / d`:
///   it pulls towards `q_j` beyond the rest distance `d_0 = gamma / delta` (where `f = 1/2`),
///   up to `psi` far away, and pushes away inside it. (Eq. 12 as printed points away from
///   `q_j` at every distance.) Particles with no control particle that near feel nothing.
/// - Velocity constraint (eq. 13-14): `eta (dv_j - v_j)` with
///   `dv_j = sum_i v_i W / sum_i W` over control particles within `H` (none: no term).
pub fn add_control<K: SphKernel>(
    kernel: &K,
    set: &ControlSet,
    fluid_position: &[Vec3],
    fluid_velocity: &[Vec3],
    terms: &Terms,
    out: &mut [Vec3],
) {
    if set.is_empty() {
        return;
    }
    debug_assert!(
        (set.grid.cell_size() * SET_REACH as f32 - kernel.support()).abs()
            <= 1e-4 * kernel.support(),
        "control set grids have cells of H / SET_REACH"
    );
    let coarse = terms.w_a != 0.0 || terms.w_v != 0.0;
    let args = (kernel, set, fluid_position, fluid_velocity, terms, out);
    match (coarse, terms.spring.is_some(), terms.eta.is_some()) {
        (false, false, false) => {}
        (true, false, false) => fused::<K, true, false, false>(args),
        (false, true, false) => fused::<K, false, true, false>(args),
        (false, false, true) => fused::<K, false, false, true>(args),
        (true, true, false) => fused::<K, true, true, false>(args),
        (true, false, true) => fused::<K, true, false, true>(args),
        (false, true, true) => fused::<K, false, true, true>(args),
        (true, true, true) => fused::<K, true, true, true>(args),
    }
}

type Args<'a, K> = (
    &'a K,
    &'a ControlSet,
    &'a [Vec3],
    &'a [Vec3],
    &'a Terms,
    &'a mut [Vec3],
);

fn fused<K: SphKernel, const C: bool, const S: bool, const V: bool>(args: Args<K>) {
    let (kernel, set, fluid_position, fluid_velocity, t, out) = args;
    let reach = if S {
        2.0 * kernel.support()
    } else {
        kernel.support()
    };
    let h2 = kernel.support() * kernel.support();
    crate::parallel::for_each_part_mut(out, 512, |start, part| {
        // The fluid comes in cell order: consecutive particles in the same cell of the
        // set's grid form a run with one cluster of candidates, the control particles
        // within H of the run's bounding box (the same candidates each would find, in the
        // same order), tested by each particle of the run instead of the 27 cells.
        let mut cluster = Cluster::default();
        let mut run = 0;
        while run < part.len() {
            let first = fluid_position[start + run];
            let cell = set.grid.cell_coords(first);
            let (mut lo, mut hi) = (first, first);
            let mut end = run + 1;
            while end < part.len() && set.grid.cell_coords(fluid_position[start + end]) == cell {
                let p = fluid_position[start + end];
                (lo, hi) = (lo.min(p), hi.max(p));
                end += 1;
            }
            // Built when the run's first particle near the set needs it.
            let mut built = None;
            for (k, e) in part[run..end].iter_mut().enumerate() {
                let j = start + run + k;
                let pj = fluid_position[j];
                if set.near(pj, reach) {
                    let clustered = *built.get_or_insert_with(|| {
                        end - run >= 2
                            && cluster.fill(
                                set.grid.points(),
                                None,
                                set.grid.rows_around(cell).iter(),
                                lo,
                                hi,
                                h2,
                            )
                    });
                    let c = clustered.then_some(&cluster);
                    *e += control_at::<K, C, S, V>(kernel, set, c, pj, fluid_velocity[j], t);
                }
            }
            run = end;
        }
    });
}

crate::wide_fn! {
    /// The enabled terms at one fluid particle `(pj, vj)` (see [`add_control`]): the
    /// control particles of `cluster` (its run's candidates), or else of the 27 cells of
    /// `H` around it, are tested `LANES` at a time, and those within `H` add their terms
    /// in slot order.
    fn control_at<K: SphKernel> [const C: bool, const S: bool, const V: bool] (
        kernel: &K,
        set: &ControlSet,
        cluster: Option<&Cluster>,
        pj: Vec3,
        vj: Vec3,
        t: &Terms,
    ) -> Vec3 {
        let h = kernel.support();
        let h2 = h * h;
        // The spring reaches 2 H; the other terms H.
        let reach2 = if S { 4.0 * h2 } else { h2 };
        let inv_w0 = 1.0 / kernel.w(0.0);
        let (psi, gamma, delta) = t.spring.unwrap_or((0.0, 0.0, 1.0));
        let eta = t.eta.unwrap_or(0.0);
        let (pos, vel, scale) = (&set.position[..], &set.velocity[..], &set.scale[..]);
        let mut fa = Vec3::ZERO;
        let mut fv = Vec3::ZERO;
        let mut sv = Vec3::ZERO;
        let mut sw = 0.0f32;
        // The nearest within H (distance squared, slot), and the smallest distance squared
        // of any candidate.
        let mut best = (f32::INFINITY, u32::MAX);
        let mut lowest = f32::INFINITY;
        // The candidates within H are packed (slot, distance squared) into a small
        // buffer without branches, then their terms added in slot order: a loop over the
        // kept lanes of each block mispredicted its exit about once a block.
        const CAP: usize = 128;
        let mut slots = [0u32; CAP];
        let mut d2s_kept = [0.0f32; CAP];
        let mut n = 0usize;
        // Written as a macro, used twice: a closure here was not inlined (and so not
        // compiled with the wide instructions).
        macro_rules! terms {
            ($slots:expr, $d2s:expr) => {
                for (&i, &d2) in $slots.iter().zip($d2s) {
                    let i = i as usize;
                    if S && d2 < best.0 {
                        best = (d2, i as u32);
                    }
                    if C || V {
                        let r = d2.sqrt();
                        let w = kernel.w(r);
                        if C {
                            let wn = w * inv_w0;
                            if r > 0.0 {
                                // x = p_j - p_i; the attraction points from p_j to p_i.
                                fa -= (scale[i] * wn / r) * (pj - pos[i]);
                            }
                            fv += wn * (vel[i] - vj);
                        }
                        if V {
                            sv += w * vel[i];
                            sw += w;
                        }
                    }
                }
            };
        }
        // The kept lanes of a block (`id(l)`: lane `l`'s slot) appended to the buffer,
        // which is emptied into the terms when it nears full.
        macro_rules! keep {
            ($d2s:expr, $mask:expr, $id:expr) => {
                let id = $id;
                let lanes = &crate::simd::PACK[$mask as usize];
                let out: &mut [u32; LANES] = (&mut slots[n..n + LANES]).try_into().unwrap();
                let out_d2: &mut [f32; LANES] =
                    (&mut d2s_kept[n..n + LANES]).try_into().unwrap();
                for t in 0..LANES {
                    out[t] = id(lanes[t] as usize);
                    out_d2[t] = $d2s[lanes[t] as usize];
                }
                n += $mask.count_ones() as usize;
                if n > CAP - LANES {
                    terms!(&slots[..n], &d2s_kept[..n]);
                    n = 0;
                }
            };
        }
        if let Some(cl) = cluster {
            let mut b = 0;
            while b < cl.len() {
                let (d2s, mask) = cl.block(b, pj, h2);
                if S {
                    for &d in &d2s {
                        lowest = if d < lowest { d } else { lowest };
                    }
                }
                let ids = cl.slots(b);
                keep!(d2s, mask, |l: usize| ids[l]);
                b += LANES;
            }
        } else {
            let pts = set.grid.points();
            let block = set.grid.block(pj, SET_REACH);
            for z in block.z0..=block.z1 {
                for y in block.y0..=block.y1 {
                    let row = set.grid.row(&block, y, z);
                    let mut k = row.start;
                    while k < row.end {
                        let (d2s, mask) = pts.block(k, row.end, pj, h2);
                        if S {
                            let live = row.end - k;
                            for (l, &d2) in d2s.iter().enumerate() {
                                let d = if l < live { d2 } else { f32::INFINITY };
                                lowest = if d < lowest { d } else { lowest };
                            }
                        }
                        keep!(d2s, mask, |l: usize| (k + l) as u32);
                        k += LANES;
                    }
                }
            }
        }
        terms!(&slots[..n], &d2s_kept[..n]);
        if S && best.0 >= h2 {
            // Every control particle within H was seen (the block of cells reaches at
            // least H from `p_j`): the nearest is farther. Search the ball up to the
            // nearest candidate seen (padded against rounding), at most 2 H.
            let r = lowest.min(reach2).sqrt() * (1.0 + 1e-5);
            for row in set.grid.ball_rows(pj, r) {
                for i in row {
                    let d2 = (pj - pos[i]).length_squared();
                    if d2 < best.0 {
                        best = (d2, i as u32);
                    }
                }
            }
        }
        let mut acc = Vec3::ZERO;
        if C {
            acc += t.zeta * (t.w_a * fa + t.w_v * fv);
        }
        if S && best.0 < reach2 && best.0 > 0.0 {
            let d = best.0.sqrt();
            let f = 1.0 / (1.0 + (gamma - delta * d).exp());
            acc += (psi * (2.0 * f - 1.0) / d) * (pos[best.1 as usize] - pj);
        }
        if V && sw > 0.0 {
            acc += eta * (sv / sw - vj);
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    fn grid(points: &[Vec3], h: f32) -> NeighbourGrid {
        let mut g = NeighbourGrid::new(Vec3::splat(-1.0), Vec3::splat(1.0), h);
        g.build(points);
        g
    }

    fn control_set(position: &[Vec3], velocity: &[Vec3], scale: &[f32], h: f32) -> ControlSet {
        let g = NeighbourGrid::new(Vec3::splat(-1.0), Vec3::splat(1.0), h / SET_REACH as f32);
        let mut s = ControlSet::new(g);
        s.set_points(position, velocity);
        s.set_scale(scale);
        s
    }

    #[test]
    fn attraction_and_velocity_terms_match_hand_values() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        // One control particle at the origin, fluid at 0.05 on x (q = 1/2: W~ = 1/4).
        let cp = [Vec3::ZERO];
        let vel = [Vec3::new(0.0, 2.0, 0.0)];
        let scale = [3.0];
        let set = &control_set(&cp, &vel, &scale, h);
        let fp = [Vec3::new(0.05, 0.0, 0.0)];
        let fv = [Vec3::new(1.0, 0.0, 0.0)];
        let mut out = [Vec3::ZERO];
        let coarse = Terms {
            w_a: 10.0,
            w_v: 4.0,
            zeta: 0.5,
            ..Default::default()
        };
        add_control(&k, set, &fp, &fv, &coarse, &mut out);
        // zeta (w_a beta W~ (-x) + w_v W~ (v_i - v_j)) = 0.5 (10 3 0.25 (-1, 0, 0) + 4 0.25 (-1, 2, 0))
        let want = 0.5 * (Vec3::new(-7.5, 0.0, 0.0) + Vec3::new(-1.0, 2.0, 0.0));
        assert!((out[0] - want).length() < 1e-4, "{} against {want}", out[0]);
        // Outside H: nothing.
        let mut far = [Vec3::ZERO];
        add_control(&k, set, &[Vec3::new(0.2, 0.0, 0.0)], &fv, &coarse, &mut far);
        assert_eq!(far[0], Vec3::ZERO);
    }

    #[test]
    fn scalings_follow_eq_8_and_thuerey() {
        let rho = [0.0, 500.0, 1000.0, 2000.0];
        let mut b = [0.0; 4];
        fill_density_scaling(&rho, 1000.0, 100.0, &mut b);
        assert!((b[0] - 11.0).abs() < 1e-5 && (b[2] - (1.0 + 1000.0 / 1100.0)).abs() < 1e-5);
        assert!(
            b.windows(2).all(|w| w[1] < w[0]),
            "emptier must pull harder"
        );
        thuerey_scaling(&rho, 1000.0, &mut b);
        assert_eq!(b, [1.0, 0.5, 0.0, 0.0]);
    }

    #[test]
    fn spring_pulls_beyond_rest_distance_and_pushes_inside() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        let cp = [Vec3::ZERO];
        let set = &control_set(&cp, &[Vec3::ZERO], &[1.0], h);
        // d0 = gamma / delta = 0.05.
        let (psi, gamma, delta) = (2.0, 5.0, 100.0);
        let mut out = [Vec3::ZERO; 3];
        let fp = [
            Vec3::new(0.08, 0.0, 0.0),
            Vec3::new(0.02, 0.0, 0.0),
            Vec3::new(0.05, 0.0, 0.0),
        ];
        let spring = Terms {
            spring: Some((psi, gamma, delta)),
            ..Default::default()
        };
        add_control(&k, set, &fp, &[Vec3::ZERO; 3], &spring, &mut out);
        let f = |d: f32| 1.0 / (1.0 + (gamma - delta * d).exp());
        assert!(
            (out[0].x + psi * (2.0 * f(0.08) - 1.0)).abs() < 1e-5,
            "pull {}",
            out[0]
        );
        assert!(
            out[0].x < 0.0,
            "beyond d0 it pulls towards the control particle"
        );
        assert!(out[1].x > 0.0, "inside d0 it pushes away");
        assert!(out[2].length() < 1e-5, "no force at the rest distance");
    }

    #[test]
    fn spring_finds_the_nearest_up_to_two_h_and_nothing_beyond() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        // Control particles at 0 and 0.5 on x: fluid at 0.17 (nearest 0, 1.7 H away, not
        // in the first block search), at 0.33 (nearest 0.5, 1.7 H) and at 0.25 + 0.21 on
        // y (2.3 H from both: no spring).
        let cp = [Vec3::ZERO, Vec3::new(0.5, 0.0, 0.0)];
        let set = &control_set(&cp, &[Vec3::ZERO; 2], &[1.0; 2], h);
        let fp = [
            Vec3::new(0.17, 0.0, 0.0),
            Vec3::new(0.33, 0.0, 0.0),
            Vec3::new(0.25, 0.21, 0.0),
        ];
        let spring = Terms {
            spring: Some((2.0, 5.0, 100.0)),
            ..Default::default()
        };
        let mut out = [Vec3::ZERO; 3];
        add_control(&k, set, &fp, &[Vec3::ZERO; 3], &spring, &mut out);
        let f = 1.0 / (1.0 + (5.0f32 - 100.0 * 0.17).exp());
        let pull = 2.0 * (2.0 * f - 1.0);
        assert!(
            (out[0] - Vec3::new(-pull, 0.0, 0.0)).length() < 1e-4,
            "{}",
            out[0]
        );
        assert!(
            (out[1] - Vec3::new(pull, 0.0, 0.0)).length() < 1e-4,
            "{}",
            out[1]
        );
        assert_eq!(out[2], Vec3::ZERO);
    }

    #[test]
    fn velocity_constraint_and_control_density() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        let cp = [Vec3::new(-0.02, 0.0, 0.0), Vec3::new(0.02, 0.0, 0.0)];
        let vel = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0)];
        let set = &control_set(&cp, &vel, &[1.0; 2], h);
        // Fluid midway: equal weights, dv = 2; E = eta (2 - 0.5).
        let mut out = [Vec3::ZERO];
        let vc = Terms {
            eta: Some(4.0),
            ..Default::default()
        };
        add_control(
            &k,
            set,
            &[Vec3::ZERO],
            &[Vec3::new(0.5, 0.0, 0.0)],
            &vc,
            &mut out,
        );
        assert!((out[0].x - 6.0).abs() < 1e-4, "{}", out[0]);
        // All three at once add up to the three alone (one fused pass).
        let all = Terms {
            w_a: 3.0,
            w_v: 2.0,
            zeta: 1.5,
            spring: Some((2.0, 5.0, 100.0)),
            eta: Some(4.0),
        };
        let p = [Vec3::new(0.01, 0.03, -0.02)];
        let v = [Vec3::new(0.5, -0.2, 0.1)];
        let mut together = [Vec3::ZERO];
        add_control(&k, set, &p, &v, &all, &mut together);
        let mut apart = [Vec3::ZERO];
        for t in [
            Terms {
                w_a: 3.0,
                w_v: 2.0,
                zeta: 1.5,
                ..Default::default()
            },
            Terms {
                spring: all.spring,
                ..Default::default()
            },
            Terms {
                eta: all.eta,
                ..Default::default()
            },
        ] {
            add_control(&k, set, &p, &v, &t, &mut apart);
        }
        assert!((together[0] - apart[0]).length() < 1e-4 * apart[0].length().max(1.0));
        // Density of two fluid particles at one control particle: m (W(0) + W(0.05)).
        let fluid = [Vec3::ZERO, Vec3::new(0.05, 0.0, 0.0)];
        let fg = grid(&fluid, h);
        let mut rho = [0.0];
        control_density(&k, &[Vec3::ZERO], &fg, 2.0, &mut rho);
        let want = 2.0 * (k.w(0.0) + k.w(0.05));
        assert!((rho[0] - want).abs() / want < 1e-5);
    }
}
