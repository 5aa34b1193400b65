//! Coincident particles: two fluid particles at (nearly) the same point. The kernel
//! gradient is zero at `r = 0`, so no pressure force can push such a pair apart: both get
//! the same force, move as one particle of twice the mass, and the fluid around them takes
//! the whole compression. Two things make them: positions written through the API, and
//! the control forces of a morph, which pull sparse particles (under the rest density, so
//! without pressure: it is clamped at zero) onto one point (138 times in the 1,768 steps of
//! the default bunny morph, measured). The neighbour stage then moves one particle of each
//! pair a fixed, deterministic distance off so the pressure can act.

use super::NeighbourLists;
use glam::Vec3;

/// Pairs closer than this fraction of the particle spacing count as coincident.
pub const COINCIDENT_FRACTION: f32 = 1e-3;

/// How far a coincident particle is moved, as a fraction of the particle spacing.
pub const SEPARATION_FRACTION: f32 = 0.25;

/// A unit direction chosen by the particle's id alone (a 32-bit hash mapped uniformly onto
/// the sphere), so the separation does not depend on the particle order or thread count.
pub fn direction_of(id: u32) -> Vec3 {
    let mut h = id.wrapping_mul(0x9E37_79B9) ^ 0x85EB_CA6B;
    let mut next = || {
        h ^= h >> 16;
        h = h.wrapping_mul(0x7FEB_352D);
        h ^= h >> 15;
        h = h.wrapping_mul(0x846C_A68B);
        h ^= h >> 16;
        (h >> 8) as f32 / (1u32 << 24) as f32
    };
    let z = 2.0 * next() - 1.0;
    let phi = std::f32::consts::TAU * next();
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// Moves the later particle of every pair closer than `min_distance` by `push` along
/// [`direction_of`] its id, each axis reflected where it would leave the box `[lo, hi]`.
/// Particles are visited in index order and distances are read from the moved positions,
/// so three particles at one point end up at three points. `lists` are the neighbour lists
/// built from `position` before the move; only the chunks of queries whose closest listed
/// pair is under `min_distance` are visited ([`NeighbourLists::chunk_closest`]: the same
/// moves as visiting them all, unless a move lands a particle within `min_distance` of
/// another). Each moved particle's index goes into `moved` (cleared first) once per move.
/// Returns the number of moves.
pub fn separate_coincident(
    position: &mut [Vec3],
    id: &[u32],
    lists: &NeighbourLists,
    min_distance: f32,
    push: f32,
    (lo, hi): (Vec3, Vec3),
    moved: &mut Vec<u32>,
) -> usize {
    let min2 = min_distance * min_distance;
    moved.clear();
    for c in (0..lists.chunk_count()).filter(|&c| lists.chunk_closest(c) < min2) {
        for i in lists.chunk_range(c) {
            for &j in lists.later(i) {
                let j = j as usize;
                if position[i].distance_squared(position[j]) >= min2 {
                    continue;
                }
                let d = push * direction_of(id[j]);
                let p = position[j];
                let q = p + d;
                // Reflect the axes that would leave the box (clamped only where the box is
                // thinner than the push).
                let flip = q.cmplt(lo) | q.cmpgt(hi);
                position[j] = Vec3::select(flip, p - d, q).clamp(lo, hi);
                moved.push(j as u32);
            }
        }
    }
    moved.len()
}
