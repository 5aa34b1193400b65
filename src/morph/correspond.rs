//! Correspondence between source and target control particles (§1.3.1, eq. 4).
//!
//! Both sets are expressed relative to their own centroid, sorted, and source `i` is
//! matched with the centroid of a cluster of about `r = N_t / N_s` consecutive targets.
//! Clusters are the ranges `[floor(i N_t / N_s), floor((i + 1) N_t / N_s))`: every target
//! is in exactly one cluster and cluster sizes differ by at most one; when `r < 1` the range
//! is empty and source `i` shares target `floor(i N_t / N_s)` with its neighbours in the
//! order. The matched position is the cluster centroid placed on the target shape
//! (target centroid + relative cluster centroid).
//!
//! The paper says only "sort by position". [`SortOrder::Lexicographic`] is the literal
//! reading (x, then y, then z); [`SortOrder::Morton`] is a space-filling-curve order that
//! keeps neighbours together. [`CorrespondenceSpec::Transport`] is an alternative to the
//! paper's: a capacity-constrained nearest assignment in the centroid-aligned frame (a
//! greedy approximation of optimal transport), which shortens the paths.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Order in which both control sets are sorted before clustering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SortOrder {
    /// By x, then y, then z (the literal reading of the paper).
    #[default]
    Lexicographic,
    /// By Morton (Z-order) code of the lattice cell, a space-filling curve.
    Morton,
}

/// How source control particles find their target positions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CorrespondenceSpec {
    /// The paper's eq. 4: sorted sets, consecutive clusters of `r` targets.
    Clusters {
        /// Sort order of both sets.
        #[serde(default)]
        order: SortOrder,
    },
    /// Capacity-constrained nearest assignment in the centroid-aligned frame: each source
    /// takes `floor(r)` or `ceil(r)` of the targets nearest to it (each target once), or, for
    /// `r < 1`, each target is shared by `floor(1 / r)` or `ceil(1 / r)` sources.
    Transport,
    /// One target per source (Madill & Mould 2013, the matching the paper's eq. 4 replaces):
    /// the first target of the source's eq. 4 cluster in the lexicographic order. With more
    /// targets than sources (`r > 1`) the rest of each cluster has no source of its own.
    OneToOne,
}

impl Default for CorrespondenceSpec {
    fn default() -> Self {
        CorrespondenceSpec::Clusters {
            order: SortOrder::default(),
        }
    }
}

/// The result: for every source, its target position and the targets it stands for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Matching {
    /// Target position of each source control particle (world, m).
    pub target: Vec<Vec3>,
    /// Targets (indices into the target set) of each source, flattened: source `i` owns
    /// `members[offsets[i]..offsets[i + 1]]`.
    pub members: Vec<u32>,
    /// See `members`.
    pub offsets: Vec<u32>,
}

impl Matching {
    /// Targets matched with source `i`.
    pub fn members_of(&self, i: usize) -> &[u32] {
        &self.members[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Mean and largest distance from the sources to their targets (m).
    pub fn travel(&self, source: &[Vec3]) -> (f32, f32) {
        let mut sum = 0.0f64;
        let mut max = 0.0f32;
        for (s, t) in source.iter().zip(&self.target) {
            let d = s.distance(*t);
            sum += d as f64;
            max = max.max(d);
        }
        ((sum / source.len().max(1) as f64) as f32, max)
    }
}

/// Centroid of `points` (zero for none).
pub fn centroid(points: &[Vec3]) -> Vec3 {
    if points.is_empty() {
        return Vec3::ZERO;
    }
    let s = points
        .iter()
        .fold(glam::DVec3::ZERO, |a, p| a + p.as_dvec3());
    (s / points.len() as f64).as_vec3()
}

/// The cluster of source `i` among `n_s` sources over `n_t` targets (eq. 4 ranges).
pub fn cluster(i: usize, n_s: usize, n_t: usize) -> Range<usize> {
    let a = (i as u128 * n_t as u128 / n_s as u128) as usize;
    let b = ((i as u128 + 1) * n_t as u128 / n_s as u128) as usize;
    if b > a {
        a..b
    } else {
        a.min(n_t - 1)..a.min(n_t - 1) + 1
    }
}

/// Indices of `points` in the given order (relative positions; `cell` is the lattice
/// spacing used to quantise Morton codes). Ties are broken by index, so the order is
/// deterministic.
pub fn sorted(points: &[Vec3], order: SortOrder, cell: f32) -> Vec<u32> {
    let mut idx: Vec<u32> = (0..points.len() as u32).collect();
    match order {
        SortOrder::Lexicographic => idx.sort_by(|&a, &b| {
            let (p, q) = (points[a as usize], points[b as usize]);
            p.x.total_cmp(&q.x)
                .then(p.y.total_cmp(&q.y))
                .then(p.z.total_cmp(&q.z))
                .then(a.cmp(&b))
        }),
        SortOrder::Morton => {
            let lo = points.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
            let key = |p: Vec3| morton(((p - lo) / cell).round().as_uvec3().to_array());
            let keys: Vec<u64> = points.iter().map(|p| key(*p)).collect();
            idx.sort_by(|&a, &b| keys[a as usize].cmp(&keys[b as usize]).then(a.cmp(&b)));
        }
    }
    idx
}

/// Interleaves the low 21 bits of three coordinates (x in bit 0).
fn morton(c: [u32; 3]) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut x = (v & 0x1f_ffff) as u64;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        x = (x | x << 2) & 0x1249249249249249;
        x
    }
    spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2
}

/// Matches `source` with `target` (both world positions, non-empty). `cell` is the
/// control spacing.
pub fn correspond(
    source: &[Vec3],
    target: &[Vec3],
    spec: CorrespondenceSpec,
    cell: f32,
) -> Matching {
    assert!(!source.is_empty() && !target.is_empty());
    let (cs, ct) = (centroid(source), centroid(target));
    let rel_s: Vec<Vec3> = source.iter().map(|p| *p - cs).collect();
    let rel_t: Vec<Vec3> = target.iter().map(|p| *p - ct).collect();
    let groups = match spec {
        CorrespondenceSpec::Clusters { order } => clusters(&rel_s, &rel_t, order, cell),
        CorrespondenceSpec::Transport => transport(&rel_s, &rel_t, cell),
        CorrespondenceSpec::OneToOne => {
            let mut groups = clusters(&rel_s, &rel_t, SortOrder::Lexicographic, cell);
            // Clusters are never empty (`cluster`).
            groups.iter_mut().for_each(|g| g.truncate(1));
            groups
        }
    };
    let mut m = Matching {
        target: Vec::with_capacity(source.len()),
        members: Vec::with_capacity(target.len().max(source.len())),
        offsets: Vec::with_capacity(source.len() + 1),
    };
    m.offsets.push(0);
    for g in &groups {
        let c = g.iter().fold(Vec3::ZERO, |a, &j| a + rel_t[j as usize]) / g.len() as f32;
        m.target.push(ct + c);
        m.members.extend_from_slice(g);
        m.offsets.push(m.members.len() as u32);
    }
    m
}

fn clusters(rel_s: &[Vec3], rel_t: &[Vec3], order: SortOrder, cell: f32) -> Vec<Vec<u32>> {
    let (ns, nt) = (rel_s.len(), rel_t.len());
    let os = sorted(rel_s, order, cell);
    let ot = sorted(rel_t, order, cell);
    let mut groups = vec![Vec::new(); ns];
    for (rank, &i) in os.iter().enumerate() {
        groups[i as usize] = cluster(rank, ns, nt).map(|k| ot[k]).collect();
    }
    groups
}

/// Greedy capacity-constrained nearest assignment: candidate pairs within a growing
/// radius, shortest first.
fn transport(rel_s: &[Vec3], rel_t: &[Vec3], cell: f32) -> Vec<Vec<u32>> {
    let (ns, nt) = (rel_s.len(), rel_t.len());
    // Capacity of each source (targets it takes) and of each target (sources sharing it).
    let src_cap: Vec<usize> = (0..ns).map(|i| cluster(i, ns, nt).len()).collect();
    // With more sources than targets, the `ns` shares are spread as evenly as eq. 4 spreads
    // them (`floor` or `ceil` of `ns / nt` per target, summing to `ns`), so every target is
    // claimed: a flat `ceil` cap left 32 of 83 targets unclaimed in the input the property test
    // in tests/properties.rs found.
    let tgt_cap: Vec<usize> = (0..nt)
        .map(|j| {
            if nt >= ns {
                1
            } else {
                cluster(j, nt, ns).len()
            }
        })
        .collect();
    let mut groups: Vec<Vec<u32>> = vec![Vec::new(); ns];
    let mut tgt_used = vec![0usize; nt];
    let (lo, hi) = rel_s
        .iter()
        .chain(rel_t)
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), p| {
            (a.min(*p), b.max(*p))
        });
    let extent = (hi - lo).max_element().max(cell);
    let mut radius = 2.0 * cell;
    let mut open: Vec<usize> = (0..ns).collect();
    while !open.is_empty() {
        let grid = crate::grid::NeighbourGrid::over(rel_t, radius);
        let mut pairs: Vec<(f32, u32, u32)> = Vec::new();
        for &i in &open {
            grid.for_each_within(rel_t, rel_s[i], radius, |j, _, r2| {
                if tgt_used[j as usize] < tgt_cap[j as usize] {
                    pairs.push((r2, i as u32, j));
                }
            });
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        for (_, i, j) in pairs {
            let (i, j) = (i as usize, j as usize);
            if groups[i].len() < src_cap[i] && tgt_used[j] < tgt_cap[j] {
                groups[i].push(j as u32);
                tgt_used[j] += 1;
            }
        }
        open.retain(|&i| groups[i].len() < src_cap[i]);
        if radius > 4.0 * extent {
            // Whatever is left (capacities exhausted nearby): nearest free targets by scan.
            for &i in &open {
                while groups[i].len() < src_cap[i] {
                    let j = nearest(rel_s[i], rel_t, |j| {
                        tgt_used[j] < tgt_cap[j] && !groups[i].contains(&(j as u32))
                    });
                    match j {
                        Some(j) => {
                            groups[i].push(j as u32);
                            tgt_used[j] += 1;
                        }
                        None => break,
                    }
                }
            }
            break;
        }
        radius *= 2.0;
    }
    refine_by_swaps(rel_s, rel_t, &mut groups, cell);
    // A source left without a target (only possible when all capacity is used) takes
    // its nearest target regardless.
    for (i, g) in groups.iter_mut().enumerate() {
        if g.is_empty() {
            let j = nearest(rel_s[i], rel_t, |_| true).expect("targets are not empty");
            g.push(j as u32);
        }
    }
    groups
}

/// Index of the point of `points` nearest to `p` among those `allowed` (linear scan).
fn nearest(p: Vec3, points: &[Vec3], allowed: impl Fn(usize) -> bool) -> Option<usize> {
    (0..points.len()).filter(|&j| allowed(j)).min_by(|&a, &b| {
        p.distance_squared(points[a])
            .total_cmp(&p.distance_squared(points[b]))
    })
}

/// Pairwise exchange: swaps the owners of two nearby targets whenever that lowers the
/// transport cost `sum_i sum_(j in i) |s_i - t_j|^2`, until no swap helps (at most 20
/// passes). Greedy assignment leaves long edges for the last sources; this removes most.
fn refine_by_swaps(rel_s: &[Vec3], rel_t: &[Vec3], groups: &mut [Vec<u32>], cell: f32) {
    let nt = rel_t.len();
    let mut owner = vec![u32::MAX; nt];
    let mut slot = vec![0u32; nt];
    for (i, g) in groups.iter().enumerate() {
        for (k, &j) in g.iter().enumerate() {
            // With shared targets (r < 1) a target has several owners: no swaps then.
            if owner[j as usize] != u32::MAX {
                return;
            }
            owner[j as usize] = i as u32;
            slot[j as usize] = k as u32;
        }
    }
    let radius = 3.0 * cell;
    let grid = crate::grid::NeighbourGrid::over(rel_t, radius);
    for _ in 0..20 {
        let mut improved = false;
        for a in 0..nt {
            let ia = owner[a];
            if ia == u32::MAX {
                continue;
            }
            let sa = rel_s[ia as usize];
            let mut best = (0.0f32, u32::MAX);
            grid.for_each_within(rel_t, rel_t[a], radius, |b, _, _| {
                let ib = owner[b as usize];
                if ib == u32::MAX || ib == ia {
                    return;
                }
                let sb = rel_s[ib as usize];
                let (ta, tb) = (rel_t[a], rel_t[b as usize]);
                let gain = sa.distance_squared(ta) + sb.distance_squared(tb)
                    - sa.distance_squared(tb)
                    - sb.distance_squared(ta);
                if gain > best.0 + 1e-12 {
                    best = (gain, b);
                }
            });
            if best.1 != u32::MAX {
                let b = best.1 as usize;
                let ib = owner[b];
                groups[ia as usize][slot[a] as usize] = b as u32;
                groups[ib as usize][slot[b] as usize] = a as u32;
                owner.swap(a, b);
                slot.swap(a, b);
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clusters_cover_every_target_and_differ_by_at_most_one() {
        for (ns, nt) in [
            (10, 10),
            (10, 25),
            (7, 3),
            (3, 7),
            (100, 99),
            (99, 100),
            (1, 5),
            (5, 1),
        ] {
            let mut seen = vec![0usize; nt];
            let mut sizes = Vec::new();
            for i in 0..ns {
                let c = cluster(i, ns, nt);
                assert!(
                    !c.is_empty() && c.end <= nt,
                    "{ns}/{nt}: source {i} got {c:?}"
                );
                sizes.push(c.len());
                for k in c {
                    seen[k] += 1;
                }
            }
            assert!(
                seen.iter().all(|&s| s >= 1),
                "{ns}/{nt}: a target is in no cluster"
            );
            if nt >= ns {
                assert!(
                    seen.iter().all(|&s| s == 1),
                    "{ns}/{nt}: a target is in two clusters"
                );
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1, "{ns}/{nt}: sizes {lo}..{hi}");
            } else {
                // r < 1: sources share targets, each target by floor or ceil of 1/r.
                let (lo, hi) = (seen.iter().min().unwrap(), seen.iter().max().unwrap());
                assert!(hi - lo <= 1, "{ns}/{nt}: sharing {lo}..{hi}");
            }
        }
    }

    const ALL: [CorrespondenceSpec; 3] = [
        CorrespondenceSpec::Clusters {
            order: SortOrder::Lexicographic,
        },
        CorrespondenceSpec::Clusters {
            order: SortOrder::Morton,
        },
        CorrespondenceSpec::Transport,
    ];

    fn lattice(n: [i32; 3], d: f32, offset: Vec3) -> Vec<Vec3> {
        let mut v = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    v.push(offset + Vec3::new(i as f32, j as f32, k as f32) * d);
                }
            }
        }
        v
    }

    #[test]
    fn identical_sets_match_one_to_one_in_place() {
        let s = lattice([4, 5, 3], 0.1, Vec3::ZERO);
        let t: Vec<Vec3> = s.iter().map(|p| *p + Vec3::new(2.0, 0.0, 0.0)).collect();
        for spec in ALL {
            let m = correspond(&s, &t, spec, 0.1);
            for (i, p) in s.iter().enumerate() {
                let want = *p + Vec3::new(2.0, 0.0, 0.0);
                assert!(m.target[i].distance(want) < 1e-5, "{spec:?}: source {i}");
                assert_eq!(m.members_of(i).len(), 1);
            }
            let (mean, max) = m.travel(&s);
            assert!((mean - 2.0).abs() < 1e-5 && (max - 2.0).abs() < 1e-5);
        }
    }

    #[test]
    fn unequal_counts_use_every_target_once() {
        let s = lattice([4, 4, 4], 0.1, Vec3::ZERO); // 64
        let t = lattice([6, 5, 5], 0.08, Vec3::splat(1.0)); // 150, r = 2.34
        for spec in ALL {
            let m = correspond(&s, &t, spec, 0.1);
            let mut used = m.members.clone();
            used.sort_unstable();
            assert_eq!(used, (0..150).collect::<Vec<u32>>(), "{spec:?}");
            let sizes: Vec<usize> = (0..64).map(|i| m.members_of(i).len()).collect();
            assert!(
                sizes.iter().all(|&k| k == 2 || k == 3),
                "{spec:?}: {sizes:?}"
            );
            // Matched positions lie within the target's bounds.
            for p in &m.target {
                assert!(p.cmpge(Vec3::splat(0.99)).all() && p.cmple(Vec3::splat(1.41)).all());
            }
        }
    }

    #[test]
    fn transport_travels_no_further_than_the_paper() {
        // A slab that becomes a column: the sorted clusters cross over, the transport
        // assignment moves each source to nearby targets.
        let s = lattice([12, 2, 6], 0.05, Vec3::ZERO);
        let t = lattice([3, 8, 6], 0.05, Vec3::new(0.2, 0.0, 0.0));
        let paper = correspond(&s, &t, CorrespondenceSpec::default(), 0.05).travel(&s);
        let ot = correspond(&s, &t, CorrespondenceSpec::Transport, 0.05).travel(&s);
        assert!(
            ot.0 <= paper.0,
            "mean travel: transport {} against paper {}",
            ot.0,
            paper.0
        );
    }
}
