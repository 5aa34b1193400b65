use super::*;

fn brute(points: &[Vec3], queries: &[Vec3], r: f32, exclude_self: bool) -> Vec<Vec<u32>> {
    queries
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let mut v: Vec<u32> = points
                .iter()
                .enumerate()
                .filter(|(j, p)| !(exclude_self && *j == i) && (*q - **p).length_squared() < r * r)
                .map(|(j, _)| j as u32)
                .collect();
            v.sort();
            v
        })
        .collect()
}

fn check(points: &[Vec3], min: Vec3, max: Vec3, r: f32) {
    let mut grid = NeighbourGrid::new(min, max, r);
    grid.build(points);
    let mut lists = NeighbourLists::default();
    lists.build(&grid, points, r, ListKind::Full);
    let expected = brute(points, points, r, true);
    for (i, e) in expected.iter().enumerate() {
        let mut got = lists.of(i).to_vec();
        got.sort();
        assert_eq!(&got, e, "neighbours of {i} at {}", points[i]);
    }
    // Half lists (points not in cell order: the ids filtered and sorted): the neighbours
    // above each query, ascending.
    lists.build(&grid, points, r, ListKind::Half);
    for (i, e) in expected.iter().enumerate() {
        let above: Vec<u32> = e.iter().copied().filter(|&j| j as usize > i).collect();
        assert_eq!(lists.of(i), &above[..], "half list of {i}");
        assert_eq!(lists.count(i), above.len(), "count of {i}");
    }
    // A grid of half the cell size searched with reach 2 finds the same neighbours.
    let mut fine = NeighbourGrid::new(min, max, 0.5 * r);
    fine.build(points);
    for (i, e) in expected.iter().enumerate() {
        let mut got = Vec::new();
        fine.for_each_within_reach(points, points[i], r, 2, |j, _, _| {
            if j as usize != i {
                got.push(j)
            }
        });
        got.sort();
        assert_eq!(&got, e, "reach-2 neighbours of {i}");
    }
    // Sorted indices are a permutation in cell order.
    let mut s = grid.sorted_indices().to_vec();
    s.sort();
    assert_eq!(s, (0..points.len() as u32).collect::<Vec<_>>());
    check_cell_ordered(points, min, max, r);
}

/// With the points put in cell order (the step's state), the search takes the cluster
/// path for queries that share a cell: the lists must hold every neighbour in increasing
/// slot order, exactly as the cells would give them; the same for cross lists.
fn check_cell_ordered(points: &[Vec3], min: Vec3, max: Vec3, r: f32) {
    let mut grid = NeighbourGrid::new(min, max, r);
    grid.build(points);
    let ordered: Vec<Vec3> = grid
        .sorted_indices()
        .iter()
        .map(|&i| points[i as usize])
        .collect();
    grid.build(&ordered);
    assert!(grid.is_identity());
    let mut lists = NeighbourLists::default();
    let expected = brute(&ordered, &ordered, r, true);
    // Full lists, then half lists (which skip the candidates below each query).
    for kind in [ListKind::Full, ListKind::Half] {
        let closest = lists.build(&grid, &ordered, r, kind);
        let mut low = f32::INFINITY;
        for (i, e) in expected.iter().enumerate() {
            let want: Vec<u32> = match kind {
                ListKind::Half => e.iter().copied().filter(|&j| j as usize > i).collect(),
                _ => e.clone(),
            };
            assert_eq!(
                lists.of(i),
                &want[..],
                "cell-ordered {kind:?} neighbours of {i}"
            );
            assert_eq!(lists.count(i), want.len(), "{kind:?} count of {i}");
            for &j in e {
                low = low.min((ordered[i] - ordered[j as usize]).length_squared());
            }
        }
        assert_eq!(closest.to_bits(), low.to_bits(), "{kind:?}");
    }
    // Cross lists: queries shifted off the points, none excluded.
    let queries: Vec<Vec3> = ordered.iter().map(|p| *p + Vec3::splat(0.1 * r)).collect();
    lists.build(&grid, &queries, r, ListKind::Against);
    for (i, e) in brute(&ordered, &queries, r, false).iter().enumerate() {
        assert_eq!(lists.of(i), &e[..], "cross neighbours of {i}");
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (splitmix64).
fn rand_iter(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || {
        s = s.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[test]
fn random_points_match_brute_force() {
    let mut r = rand_iter(1);
    let pts: Vec<Vec3> = (0..2000)
        .map(|_| Vec3::new(r(), r(), r()) * Vec3::new(1.0, 0.5, 0.7))
        .collect();
    check(&pts, Vec3::ZERO, Vec3::new(1.0, 0.5, 0.7), 0.07);
}

#[test]
fn all_points_in_one_cell() {
    let mut r = rand_iter(2);
    let pts: Vec<Vec3> = (0..300)
        .map(|_| Vec3::new(0.5, 0.5, 0.5) + Vec3::new(r(), r(), r()) * 0.01)
        .collect();
    check(&pts, Vec3::ZERO, Vec3::ONE, 0.1);
}

#[test]
fn more_candidates_than_a_cluster_holds() {
    // 1,500 points in one cell: the cluster overflows and the cells are searched directly.
    let mut r = rand_iter(3);
    let pts: Vec<Vec3> = (0..1500)
        .map(|_| Vec3::new(0.5, 0.5, 0.5) + Vec3::new(r(), r(), r()) * 0.05)
        .collect();
    check(&pts, Vec3::ZERO, Vec3::ONE, 0.1);
}

#[test]
fn points_on_cell_borders() {
    let h = 0.1;
    let mut pts = Vec::new();
    for i in 0..=10 {
        for j in 0..=10 {
            for k in 0..=3 {
                pts.push(Vec3::new(i as f32, j as f32, k as f32) * h);
            }
        }
    }
    // Radius equal to the lattice spacing: pairs at exactly h are excluded (strict <).
    check(&pts, Vec3::ZERO, Vec3::ONE, h);
    check(&pts, Vec3::ZERO, Vec3::ONE, h * 1.0001);
}

#[test]
fn points_outside_the_domain() {
    let mut r = rand_iter(3);
    let pts: Vec<Vec3> = (0..1500)
        .map(|_| Vec3::new(r(), r(), r()) * 3.0 - Vec3::splat(1.0))
        .collect();
    // Domain is only [0, 1]^3: most points are outside and clamp to border cells.
    check(&pts, Vec3::ZERO, Vec3::ONE, 0.15);
}

#[test]
fn coincident_points_are_neighbours() {
    let pts = vec![Vec3::splat(0.3); 5];
    check(&pts, Vec3::ZERO, Vec3::ONE, 0.1);
}

#[test]
fn cross_lists_between_two_sets() {
    let mut r = rand_iter(4);
    let a: Vec<Vec3> = (0..500).map(|_| Vec3::new(r(), r(), r())).collect();
    let b: Vec<Vec3> = (0..700).map(|_| Vec3::new(r(), r(), r())).collect();
    let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, 0.1);
    grid.build(&b);
    let mut lists = NeighbourLists::default();
    lists.build(&grid, &a, 0.1, ListKind::Against);
    let expected = brute(&b, &a, 0.1, false);
    for (i, e) in expected.iter().enumerate() {
        let mut got = lists.of(i).to_vec();
        got.sort();
        assert_eq!(&got, e);
    }
}

#[test]
fn reordering_keeps_neighbourhoods() {
    let mut r = rand_iter(5);
    let mut pts: Vec<Vec3> = (0..1000).map(|_| Vec3::new(r(), r(), r())).collect();
    let ids: Vec<u32> = (0..1000).collect();
    let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, 0.1);
    grid.build(&pts);
    let before = brute(&pts, &pts, 0.1, true);
    let perm = grid.sorted_indices().to_vec();
    let mut scratch = Vec::new();
    let mut ids_p = ids.clone();
    let mut scratch_u = Vec::new();
    permute(&mut pts, &perm, &mut scratch);
    permute(&mut ids_p, &perm, &mut scratch_u);
    grid.mark_reordered();
    let mut lists = NeighbourLists::default();
    lists.build(&grid, &pts, 0.1, ListKind::Full);
    // Consecutive slots are in non-decreasing cell order.
    let cells: Vec<[u32; 3]> = pts.iter().map(|p| grid.cell_coords(*p)).collect();
    let lin = |c: [u32; 3]| c[0] + 10 * (c[1] + 10 * c[2]);
    assert!(cells.windows(2).all(|w| lin(w[0]) <= lin(w[1])));
    for k in 0..pts.len() {
        let orig = ids_p[k] as usize;
        let mut got: Vec<u32> = lists.of(k).iter().map(|&j| ids_p[j as usize]).collect();
        got.sort();
        assert_eq!(got, before[orig]);
    }
}

#[test]
fn ball_rows_hold_every_point_in_the_ball_and_fewer_than_the_block() {
    let mut r = rand_iter(7);
    let (min, max) = (Vec3::ZERO, Vec3::new(1.0, 0.5, 0.7));
    // Some points outside the domain: they live in the clamped border cells.
    let pts: Vec<Vec3> = (0..3000)
        .map(|_| Vec3::new(r(), r(), r()) * Vec3::new(1.4, 0.9, 1.1) - Vec3::splat(0.2))
        .collect();
    let mut grid = NeighbourGrid::new(min, max, 0.05);
    grid.build(&pts);
    let (mut ball, mut block) = (0usize, 0usize);
    for k in 0..300 {
        let q = Vec3::new(r(), r(), r()) * Vec3::new(1.6, 1.1, 1.3) - Vec3::splat(0.3);
        let radius = [0.03, 0.05, 0.1, 0.17][k % 4];
        let mut got: Vec<u32> = Vec::new();
        for slots in grid.ball_rows(q, radius) {
            got.extend(&grid.sorted_indices()[slots]);
        }
        ball += got.len();
        let reach = (radius / 0.05).ceil() as u32;
        grid.for_each_candidate_reach(q, reach, |_| block += 1);
        let mut within: Vec<u32> = got
            .iter()
            .copied()
            .filter(|&j| (q - pts[j as usize]).length_squared() < radius * radius)
            .collect();
        within.sort();
        let want = brute(&pts, &[q], radius, false).remove(0);
        assert_eq!(within, want, "ball of {radius} around {q}");
        let mut unique = got.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), got.len(), "a row was visited twice");
    }
    assert!(
        (ball as f64) < 0.8 * block as f64,
        "ball rows {ball} candidates against the block's {block}"
    );
}

#[test]
fn build_returns_the_closest_listed_pair() {
    let mut r = rand_iter(9);
    let pts: Vec<Vec3> = (0..800).map(|_| Vec3::new(r(), r(), r())).collect();
    let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, 0.1);
    grid.build(&pts);
    let mut lists = NeighbourLists::default();
    let closest = lists.build(&grid, &pts, 0.1, ListKind::Half);
    assert_eq!(closest, lists.build(&grid, &pts, 0.1, ListKind::Full));
    let mut expected = f32::INFINITY;
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            let d2 = pts[i].distance_squared(pts[j]);
            if d2 < 0.01 {
                expected = expected.min(d2);
            }
        }
    }
    assert_eq!(closest, expected);
    // No pair within the radius: infinity.
    let far = [Vec3::ZERO, Vec3::ONE];
    grid.build(&far);
    assert_eq!(lists.build(&grid, &far, 0.1, ListKind::Half), f32::INFINITY);
}

#[test]
fn direction_of_an_id_is_a_fixed_unit_vector_spread_over_the_sphere() {
    let dirs: Vec<Vec3> = (0..4000).map(direction_of).collect();
    assert!(dirs.iter().all(|d| (d.length() - 1.0).abs() < 1e-5));
    assert_eq!(direction_of(17), dirs[17]);
    // Uniform on the sphere: the mean is near zero and each octant holds about 1/8.
    let mean = dirs.iter().copied().sum::<Vec3>() / dirs.len() as f32;
    assert!(mean.length() < 0.05, "mean direction {mean}");
    let mut octants = [0usize; 8];
    for d in &dirs {
        let o = (d.x > 0.0) as usize | ((d.y > 0.0) as usize) << 1 | ((d.z > 0.0) as usize) << 2;
        octants[o] += 1;
    }
    assert!(
        octants.iter().all(|&c| (400..600).contains(&c)),
        "{octants:?}"
    );
}

#[test]
fn coincident_particles_are_moved_apart_inside_the_box() {
    // Three particles at one point in a corner of the box, two at another, one alone.
    let corner = Vec3::splat(0.001);
    let mut pts = vec![
        corner,
        corner,
        corner,
        Vec3::splat(0.5),
        Vec3::splat(0.5),
        Vec3::new(0.8, 0.2, 0.5),
    ];
    let ids = [5, 9, 2, 7, 3, 11];
    let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, 0.1);
    grid.build(&pts);
    let mut lists = NeighbourLists::default();
    let closest = lists.build(&grid, &pts, 0.1, ListKind::Half);
    assert_eq!(closest, 0.0);
    let before = pts.clone();
    let mut which = Vec::new();
    let box_ = (Vec3::ZERO, Vec3::ONE);
    let moved = separate_coincident(&mut pts, &ids, &lists, 1e-4, 0.01, box_, &mut which);
    assert_eq!(moved, 3);
    assert_eq!(which, [1, 2, 4]);
    // The first of each group and the lone particle stay; the others moved by the push.
    for k in [0, 3, 5] {
        assert_eq!(pts[k], before[k]);
    }
    for k in [1, 2, 4] {
        assert!((pts[k].distance(before[k]) - 0.01).abs() < 1e-6);
        assert!(pts[k].cmpge(Vec3::ZERO).all() && pts[k].cmple(Vec3::ONE).all());
    }
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            assert!(pts[i].distance(pts[j]) > 1e-4, "{i} and {j} still coincide");
        }
    }
    // Nothing closer than the threshold: nothing moves.
    grid.build(&pts);
    lists.build(&grid, &pts, 0.1, ListKind::Half);
    let again = pts.clone();
    assert_eq!(
        separate_coincident(&mut pts, &ids, &lists, 1e-4, 0.01, box_, &mut which),
        0
    );
    assert!(which.is_empty());
    assert_eq!(pts, again);
}

/// Lists against another set skip whole chunks of queries that have no point near
/// (`NeighbourGrid::any_in_box`): the lists are still exactly the brute-force ones, for
/// chunks far from the points, near them, and straddling.
#[test]
fn cross_lists_skip_chunks_far_from_every_point() {
    use lists::CHUNK;
    let mut r = rand_iter(12);
    // Points on the wall x = 0 only; queries first near it, then far from it, then both.
    let wall: Vec<Vec3> = (0..2000).map(|_| Vec3::new(0.0, r(), r())).collect();
    let mut queries: Vec<Vec3> = (0..CHUNK)
        .map(|_| Vec3::new(0.05 * r(), r(), r()))
        .collect();
    queries.extend((0..CHUNK).map(|_| Vec3::new(0.5 + 0.4 * r(), r(), r())));
    queries.extend((0..CHUNK).map(|_| Vec3::new(r(), r(), r())));
    let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, 0.1);
    grid.build(&wall);
    assert!(grid.any_in_box(Vec3::splat(-0.1), Vec3::new(0.15, 1.1, 1.1)));
    assert!(!grid.any_in_box(Vec3::new(0.4, -0.1, -0.1), Vec3::splat(1.0)));
    let mut lists = NeighbourLists::default();
    lists.build(&grid, &queries, 0.1, ListKind::Against);
    let expected = brute(&wall, &queries, 0.1, false);
    for (i, e) in expected.iter().enumerate() {
        let mut got = lists.of(i).to_vec();
        got.sort();
        assert_eq!(&got, e, "query {i} at {}", queries[i]);
    }
    assert!((0..CHUNK).any(|i| lists.count(i) > 0));
    assert!((CHUNK..2 * CHUNK).all(|i| lists.count(i) == 0));
}

/// A grid fitted to its points' span gives the whole-domain grid's cell order, lists
/// and ball rows, bit for bit, wherever the points lie (a corner of a large domain, its
/// middle, partly outside it), and refits as they move.
#[test]
fn a_fitted_grid_is_the_whole_grid_over_fewer_cells() {
    let (min, max, h) = (Vec3::ZERO, Vec3::new(2.0, 1.0, 1.5), 0.05);
    let mut r = rand_iter(11);
    let mut fitted = NeighbourGrid::new(min, max, h);
    for (centre, spread) in [
        (Vec3::new(0.1, 0.1, 0.1), 0.08),
        (Vec3::new(1.0, 0.5, 0.7), 0.2),
        (Vec3::new(1.95, 0.95, 1.45), 0.15),
    ] {
        let points: Vec<Vec3> = (0..600)
            .map(|_| centre + spread * (Vec3::new(r(), r(), r()) * 2.0 - Vec3::ONE))
            .collect();
        let mut whole = NeighbourGrid::new(min, max, h);
        whole.build(&points);
        fitted.build_fitted(&points);
        let cells = |g: &NeighbourGrid| g.dims().iter().product::<u32>();
        assert!(cells(&fitted) < cells(&whole) / 4, "{:?}", fitted.dims());
        assert_eq!(fitted.sorted_indices(), whole.sorted_indices());
        let (mut a, mut b) = (NeighbourLists::default(), NeighbourLists::default());
        a.build(&whole, &points, h, ListKind::Half);
        b.build(&fitted, &points, h, ListKind::Half);
        for i in 0..points.len() {
            assert_eq!(a.of(i), b.of(i), "lists of {i}");
        }
        // Ball rows around points and around a query outside the points' span.
        for q in points
            .iter()
            .step_by(37)
            .chain([&(centre + Vec3::splat(0.5))])
        {
            let set = |g: &NeighbourGrid| {
                let mut v: Vec<u32> = g
                    .ball_rows(*q, 2.0 * h)
                    .flat_map(|rows| g.sorted_indices()[rows].to_vec())
                    .filter(|&j| points[j as usize].distance(*q) < 2.0 * h)
                    .collect();
                v.sort();
                v
            };
            assert_eq!(set(&fitted), set(&whole), "ball around {q}");
        }
    }
}

/// Moving a few points within their cells and searching again only the chunks near them
/// gives the lists, reach and closest pair of a whole build over the moved points, to the
/// bit; a point that leaves its cell is refused and the grid is left to be built again.
#[test]
fn relisting_moved_points_is_a_whole_build() {
    let r = 0.05;
    let (min, max) = (Vec3::ZERO, Vec3::new(0.6, 0.4, 0.3));
    for (kind, ordered) in [
        (ListKind::Half, true),
        (ListKind::Full, true),
        (ListKind::Half, false),
    ] {
        let mut rnd = rand_iter(17);
        let mut pts: Vec<Vec3> = (0..6000)
            .map(|_| Vec3::new(rnd(), rnd(), rnd()) * max)
            .collect();
        let mut grid = NeighbourGrid::fitted(min, max, r);
        if ordered {
            grid.build_fitted(&pts);
            pts = grid
                .sorted_indices()
                .iter()
                .map(|&k| pts[k as usize])
                .collect();
        }
        grid.build_fitted(&pts);
        assert_eq!(grid.is_identity(), ordered);
        let mut lists = NeighbourLists::default();
        lists.build(&grid, &pts, r, kind);
        // Small moves that keep each point in its cell (found by trying), one point twice.
        let mut moved = Vec::new();
        for &m in &[3usize, 700, 701, 2500, 5999, 700] {
            let mut probe = grid.clone();
            for k in 0..50 {
                let d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * (0.3 * r);
                if probe.move_point(m, pts[m] + d) {
                    pts[m] += d;
                    moved.push(m as u32);
                    break;
                }
                assert!(k < 49, "no move of {m} inside its cell");
            }
        }
        let original = lists.clone();
        let closest = lists.relist_moved(&mut grid, &pts, r, &moved).unwrap();
        let mut whole_grid = NeighbourGrid::fitted(min, max, r);
        whole_grid.build_fitted(&pts);
        let mut whole = NeighbourLists::default();
        let want = whole.build(&whole_grid, &pts, r, kind);
        assert_eq!(closest.to_bits(), want.to_bits());
        assert_eq!(lists.stored(), whole.stored());
        for i in 0..pts.len() {
            assert_eq!(lists.of(i), whole.of(i), "{kind:?}: lists of {i}");
            assert_eq!(lists.later_range(i), whole.later_range(i));
        }
        for c in 0..lists.chunk_count() {
            assert_eq!(lists.reach(c), whole.reach(c));
            assert_eq!(
                lists.chunk_closest(c).to_bits(),
                whole.chunk_closest(c).to_bits()
            );
        }
        assert_eq!(lists.scatter_chunk(), whole.scatter_chunk());
        // The moves changed some lists (a chunk left as it was would have been caught).
        assert_ne!(original.stored(), 0);
        assert!(
            (0..pts.len()).any(|i| original.of(i) != lists.of(i)),
            "{kind:?}: no list changed"
        );
    }
    // A point moved out of its cell: refused.
    let pts = vec![Vec3::splat(0.12), Vec3::splat(0.13)];
    let mut grid = NeighbourGrid::fitted(min, max, r);
    grid.build_fitted(&pts);
    assert!(!grid.move_point(0, Vec3::splat(0.16)));
    assert_eq!(grid.point(0), pts[0]);
    assert!(grid.move_point(0, Vec3::splat(0.11)));
    assert_eq!(grid.point(0), Vec3::splat(0.11));
}

/// The fitted grid's span is the lowest to the highest cell of its points, taken from
/// their lowest and highest coordinates: the same as a scan of every point's cell, with
/// NaN (cell 0 of the domain), infinities and points outside the domain (clamped into
/// it) among them, and so the whole grid's cell order.
#[test]
fn a_fitted_grids_span_is_that_of_its_points_cells() {
    let (min, max, h) = (Vec3::ZERO, Vec3::new(2.0, 1.0, 1.5), 0.05);
    let mut r = rand_iter(23);
    let cloud: Vec<Vec3> = (0..500)
        .map(|_| Vec3::new(1.0, 0.5, 0.7) + 0.2 * (Vec3::new(r(), r(), r()) * 2.0 - Vec3::ONE))
        .collect();
    let odd = [
        Vec3::new(f32::NAN, 0.5, 0.7),
        Vec3::new(1.0, f32::INFINITY, 0.7),
        Vec3::new(1.0, 0.5, f32::NEG_INFINITY),
        Vec3::new(3.0, -1.0, 0.7),
        Vec3::new(1.1, 0.4, 1.5),
    ];
    for extra in [&[][..], &odd[..1], &odd[1..3], &odd[3..], &odd[..]] {
        for at in [0, 250, 500] {
            let mut points = cloud.clone();
            points.splice(at..at, extra.iter().copied());
            let mut whole = NeighbourGrid::new(min, max, h);
            whole.build(&points);
            let mut fitted = NeighbourGrid::new(min, max, h);
            fitted.build_fitted(&points);
            let cells: Vec<[u32; 3]> = points.iter().map(|&p| whole.cell_coords(p)).collect();
            let want: Vec<u32> = (0..3)
                .map(|a| {
                    let lo = cells.iter().map(|c| c[a]).min().unwrap();
                    let hi = cells.iter().map(|c| c[a]).max().unwrap();
                    hi - lo + 1
                })
                .collect();
            assert_eq!(fitted.dims().to_vec(), want, "{extra:?} at {at}");
            assert_eq!(fitted.sorted_indices(), whole.sorted_indices());
        }
    }
    // No point: one cell.
    let mut empty = NeighbourGrid::new(min, max, h);
    empty.build_fitted(&[]);
    assert_eq!(empty.dims(), [1, 1, 1]);
}
