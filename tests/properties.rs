//! Property tests (proptest) on random inputs: the neighbour grid against brute force, the
//! correspondence's bookkeeping for any `N_s` and `N_t`, and the voxelizer's points for
//! random shapes, placements and spacings. Failing inputs are shrunk by proptest and
//! printed; the seed is fixed so a CI run is repeatable.

use bevy_fluid_morph::grid::{ListKind, NeighbourGrid, NeighbourLists};
use bevy_fluid_morph::morph::correspond::{CorrespondenceSpec, SortOrder, correspond};
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::morph::voxelize::{lattice_volume, voxelize};
use glam::Vec3;
use proptest::prelude::*;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn point(lo: f32, hi: f32) -> impl Strategy<Value = Vec3> {
    (lo..hi, lo..hi, lo..hi).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Points in `[0, 1]^3`, some pushed outside the grid box and some duplicated.
fn cloud() -> impl Strategy<Value = Vec<Vec3>> {
    (
        prop::collection::vec(point(-0.2, 1.2), 0..300),
        prop::collection::vec(0usize..300, 0..20),
    )
        .prop_map(|(mut pts, dups)| {
            for d in dups {
                if let Some(&p) = pts.get(d) {
                    pts.push(p);
                }
            }
            pts
        })
}

proptest! {
    #![proptest_config(config(256))]

    /// The lists hold exactly the points within the radius (self excluded), ascending,
    /// whatever the points: outside the grid box, coincident, clustered, or none; half
    /// lists the ones above each point.
    #[test]
    fn neighbour_lists_equal_brute_force(points in cloud(), r in 0.02f32..0.3) {
        let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, r);
        grid.build(&points);
        let (mut lists, mut half) = (NeighbourLists::default(), NeighbourLists::default());
        lists.build(&grid, &points, r, ListKind::Full);
        half.build(&grid, &points, r, ListKind::Half);
        for (i, p) in points.iter().enumerate() {
            let want: Vec<u32> = points
                .iter()
                .enumerate()
                .filter(|&(j, q)| j != i && (*p - *q).length_squared() < r * r)
                .map(|(j, _)| j as u32)
                .collect();
            prop_assert_eq!(lists.of(i), &want[..], "neighbours of {} at {}", i, p);
            // Each pair once: the neighbours above `i`.
            let above: Vec<u32> = want.iter().copied().filter(|&j| j as usize > i).collect();
            prop_assert_eq!(half.of(i), &above[..], "half list of {} at {}", i, p);
            prop_assert_eq!(half.count(i), above.len());
        }
    }

    /// Every source gets at least one target and a target position that is the centroid
    /// of its members; targets are used evenly: each exactly once when `N_s <= N_t`, and
    /// `floor` or `ceil` of `N_s / N_t` times otherwise. For both methods and orders.
    #[test]
    fn correspondence_covers_every_target_evenly(
        source in prop::collection::vec(point(0.0, 1.0), 1..120),
        target in prop::collection::vec(point(0.0, 1.0), 1..120),
        method in 0usize..3,
    ) {
        let spec = match method {
            0 => CorrespondenceSpec::Clusters { order: SortOrder::Lexicographic },
            1 => CorrespondenceSpec::Clusters { order: SortOrder::Morton },
            _ => CorrespondenceSpec::Transport,
        };
        let m = correspond(&source, &target, spec, 0.05);
        let (ns, nt) = (source.len(), target.len());
        prop_assert_eq!(m.target.len(), ns);
        let mut uses = vec![0usize; nt];
        for i in 0..ns {
            let members = m.members_of(i);
            prop_assert!(!members.is_empty(), "source {} has no target", i);
            let mut c = Vec3::ZERO;
            for &t in members {
                prop_assert!((t as usize) < nt);
                uses[t as usize] += 1;
                c += target[t as usize];
            }
            c /= members.len() as f32;
            prop_assert!((m.target[i] - c).length() < 1e-4, "target {} is not its centroid", i);
        }
        if ns <= nt {
            prop_assert!(uses.iter().all(|&u| u == 1), "{:?}", uses);
        } else {
            let (lo, hi) = (ns / nt, ns.div_ceil(nt));
            prop_assert!(uses.iter().all(|&u| u >= lo && u <= hi), "{:?}: {:?} not in {}..={}", spec, uses, lo, hi);
        }
    }

    /// Voxelized points lie inside the shape, on the lattice `(k + 1/2) s`, each once; the
    /// count times `s^3` is the shape's volume within what the surface layer allows.
    #[test]
    fn voxelized_points_fill_the_shape(
        kind in 0usize..3,
        size in 0.02f32..0.3,
        aspect in 0.3f32..1.0,
        centre in point(-1.0, 1.0),
        rot in point(-180.0, 180.0),
        spacing in 0.005f32..0.05,
    ) {
        let (kind, volume) = match kind {
            0 => (ShapeKind::Sphere { radius: size }, 4.0 / 3.0 * std::f64::consts::PI * (size as f64).powi(3)),
            1 => {
                let h = Vec3::new(size, size * aspect, size * 0.5 * (1.0 + aspect));
                (ShapeKind::Box { half_extents: h }, 8.0 * (h.x * h.y * h.z) as f64)
            }
            _ => {
                let (a, b) = (size, size * aspect * 0.5);
                (
                    ShapeKind::Torus { major_radius: a, minor_radius: b },
                    2.0 * std::f64::consts::PI.powi(2) * a as f64 * (b as f64).powi(2),
                )
            }
        };
        let spec = ShapeSpec { kind, translation: centre, rotation_degrees: rot, scale: 1.0 };
        let shape = spec.prepare_with(None).expect("analytic shape");
        let points = voxelize(&shape, spacing, 5_000_000).unwrap();
        for p in &points {
            prop_assert!(shape.contains(*p), "{} outside", p);
            let k = *p / spacing - Vec3::splat(0.5);
            prop_assert!((k - k.round()).abs().max_element() < 1e-2, "{} off the lattice", p);
        }
        let mut keys: Vec<[i64; 3]> = points
            .iter()
            .map(|p| (*p / spacing - Vec3::splat(0.5)).round().as_i64vec3().to_array())
            .collect();
        keys.sort_unstable();
        keys.dedup();
        prop_assert_eq!(keys.len(), points.len(), "a site twice");
        // The lattice volume differs from the true one by at most a surface layer of half
        // a spacing on each side (area bounded through the bounding box).
        let (lo, hi) = shape.bounds();
        let e = (hi - lo).as_dvec3();
        let area = 2.0 * (e.x * e.y + e.y * e.z + e.z * e.x) * 2.0;
        let slack = area * spacing as f64;
        let got = lattice_volume(points.len(), spacing);
        prop_assert!((got - volume).abs() <= slack, "volume {} vs {} (slack {})", got, volume, slack);
    }
}
