//! Step-cost benchmark: the dam break at several particle counts, both solvers, 1 and 2
//! threads. Reports ms per step (median), steps/s, simulated seconds per wall second and
//! peak heap bytes per fluid particle (counted by a wrapping global allocator).
//!
//! `cargo bench --bench dam_break` runs all sizes; `cargo bench --bench dam_break -- 25000 50000`
//! runs the sizes given; `-- scaling` runs the default DFSPH from 10k to 400k particles on
//! 1 and 2 threads and prints the log-log slope and the parallel efficiency; `-- memory`
//! runs about 150k particles on 2 threads (the memory target); `-- lists` times neighbour
//! lists against iterating the grid's cells in every pass (50k and 150k particles); `-- skin`
//! measures a Verlet skin (pairs, builds saved, extra pass cost; 100k); `-- half`
//! times symmetric (half) pair loops against the full lists on one thread. Each case: 5 warm-up steps after 0.05 s of collapse, then 10
//! timed steps. DFSPH runs with each `performance.pair_cache` (`Vector`, the default;
//! `Radial`; `Off`): the memory/speed trade of the solver.

use bevy::prelude::*;
use bevy_fluid_morph::grid::ListKind;
use bevy_fluid_morph::prelude::*;
use std::sync::atomic::Ordering;
use std::time::Instant;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
#[path = "common/cpu.rs"]
mod cpu;
#[path = "common/step.rs"]
mod step;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

/// Print where the memory is (the `memory` mode).
static BREAKDOWN: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The DFSPH variant with a fixed iteration count.
const FIXED: &str = "DFSPH, 4 + 4 iterations";

fn scene(particles: usize, solver: &str, cache: &str) -> FluidScene {
    // Column 0.4 x 0.8 x 0.25 m (a = 0.4 m, depth 0.25 m); spacing from the count.
    let volume = 0.4 * 0.8 * 0.25f32;
    let d = (volume / particles as f32).cbrt();
    let text = format!(
        "(
            fluid: (spacing: {d}, blocks: [(min: (0, 0, 0), max: (0.4, 0.8, 0.25))]),
            container: (min: (0, 0, 0), max: (2.0, 1.0, 0.25)),
            solver: {solver},
            viscosity: Xsph(strength: 0.01),
            performance: (pair_cache: {cache}),
        )"
    );
    FluidScene::from_ron_str(&text, "bench.fluid.ron", &SimulationLimits::default())
        .unwrap()
        .into_scene()
}

struct Row {
    particles: usize,
    solver: &'static str,
    threads: usize,
    ms: f64,
    sim_per_wall: f64,
    bytes_per_particle: f64,
    iterations: f64,
}

fn case(particles: usize, solver: &'static str, threads: usize) -> Row {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let base = counting_alloc::reset_peak();
        let s = scene(
            particles,
            match solver {
                "WCSPH" => "Wcsph()",
                // Fixed work per step (4 constant-density and 4 divergence iterations): the
                // scaling rows compare sizes at the same iteration count.
                FIXED => {
                    "Dfsph(max_density_error: 0.000001, max_divergence_error: 0.000001, min_iterations: 4, max_iterations: 4)"
                }
                _ => "Dfsph()",
            },
            match solver {
                "DFSPH, radial pair cache" => "Radial",
                "DFSPH, no pair cache" => "Off",
                _ => "Vector",
            },
        );
        let sim = SimulationResources::from_scene(&s, &SimulationLimits::default()).unwrap();
        let n = sim.fluid.len();
        let mut app = bevy_fluid_morph::headless_app(sim);
        let w = app.world_mut();
        while w.resource::<SimulationClock>().time < 0.05 {
            step::step(w);
        }
        for _ in 0..5 {
            step::step(w);
        }
        let mut times = Vec::new();
        let mut sim_time = 0.0;
        let mut its = 0.0;
        for _ in 0..10 {
            let t0 = Instant::now();
            step::step(w);
            times.push(t0.elapsed().as_secs_f64());
            sim_time += w.resource::<StepStats>().dt as f64;
            let st = w.resource::<StepStats>();
            its += (st.pressure_iterations + st.divergence_iterations) as f64;
        }
        let wall: f64 = times.iter().sum();
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let peak = counting_alloc::peak_since(base);
        if BREAKDOWN.load(Ordering::Relaxed) {
            let nb = w.resource::<bevy_fluid_morph::resources::FluidNeighbours>();
            let b = w.resource::<BoundaryParticles>();
            let per = |bytes: usize| bytes as f64 / n as f64;
            let dfsph = w
                .get_resource::<bevy_fluid_morph::pressure::dfsph::DfsphState>()
                .map_or(0, |d| d.heap_bytes());
            println!(
                "  {solver}: B/particle held after the steps: fluid arrays {:.0}, fluid grid {:.0}, fluid lists {:.0} ({:.1} pairs/particle), boundary lists {:.0}, reorder scratch {:.0}, DFSPH state {:.0}, boundary particles ({}) {:.0}",
                per(w.resource::<FluidParticles>().heap_bytes()),
                per(nb.grid.heap_bytes()),
                per(nb.fluid.heap_bytes()),
                nb.fluid.pairs() as f64 / n as f64,
                per(nb.boundary.heap_bytes()),
                per(nb.heap_bytes() - nb.grid.heap_bytes() - nb.fluid.heap_bytes() - nb.boundary.heap_bytes()),
                per(dfsph),
                b.position.len(),
                per(b.position.capacity() * 16 + b.grid.heap_bytes()),
            );
        }
        Row {
            particles: n,
            solver,
            threads,
            ms: times[times.len() / 2] * 1e3,
            sim_per_wall: sim_time / wall,
            bytes_per_particle: peak as f64 / n as f64,
            iterations: its / 10.0,
        }
    })
}

/// Median of `reps` timings of `f` (ms).
fn median_ms(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[reps / 2]
}

/// The density-kind pass of the `lists` and `skin` modes: a kernel sum over each
/// particle's whole list (`W = 0` beyond the support), median of 11, ms.
fn density_pass_ms(
    k: &bevy_fluid_morph::kernel::CubicSpline,
    x: &[Vec3],
    lists: &bevy_fluid_morph::grid::NeighbourLists,
    out: &mut [f32],
) -> f64 {
    use bevy_fluid_morph::kernel::SphKernel;
    median_ms(11, || {
        bevy_fluid_morph::parallel::for_each_mut(out, |i, o| {
            let xi = x[i];
            let mut s = k.w_zero();
            for &j in lists.of(i) {
                s += k.w(xi.distance(x[j as usize]));
            }
            *o = s;
        })
    })
}

/// The default DFSPH dam break of about `particles` fluid particles after 0.05 s of
/// collapse (the state the `lists` and `half` modes time their passes on).
fn collapsed(particles: usize) -> App {
    let s = scene(particles, "Dfsph()", "Vector");
    let sim = SimulationResources::from_scene(&s, &SimulationLimits::default()).unwrap();
    let mut app = bevy_fluid_morph::headless_app(sim);
    let w = app.world_mut();
    while w.resource::<SimulationClock>().time < 0.05 {
        step::step(w);
    }
    app
}

/// `lists` mode: neighbour lists against iterating the grid's cells in every pass, on the
/// dam break's state after 0.05 s (cell-ordered). Times building the lists (full, and the
/// simulation's lists of each pair once), and one pass
/// each way of the two kinds the solvers run: a kernel sum (density) and a gradient sum
/// (the density rate of DFSPH without a pair cache). The lists pay when a step makes more
/// passes than `build / (cells pass - lists pass)`.
fn lists_against_cells(sizes: &[usize]) {
    use bevy_fluid_morph::grid::NeighbourLists;
    use bevy_fluid_morph::kernel::{CubicSpline, SphKernel};
    use bevy_fluid_morph::parallel::for_each_mut;
    println!(
        "| fluid particles | threads | pairs/particle | candidates/particle | build lists: full / half (ms) | density pass: lists / cells (ms) | gradient pass: lists / cells (ms) | break-even passes (density, gradient) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for &particles in sizes {
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut app = collapsed(particles);
                let w = app.world_mut();
                let f = w.resource::<FluidParticles>();
                let x = f.position.clone();
                let v = f.velocity.clone();
                let n = x.len();
                let h = w.resource::<FluidParams>().support_radius;
                // The step's grid, rebuilt over the positions the step ended with (the lists
                // search the grid's own cell-ordered copy of the points it was built over).
                let mut grid = w
                    .resource::<bevy_fluid_morph::resources::FluidNeighbours>()
                    .grid
                    .clone();
                grid.build(&x);
                let k = CubicSpline::new(h);
                let mut lists = NeighbourLists::default();
                lists.build(&grid, &x, h, ListKind::Full);
                let build = median_ms(11, || {
                    lists.build(&grid, &x, h, ListKind::Full);
                });
                // The simulation's lists: each pair once.
                let mut half = NeighbourLists::default();
                half.build(&grid, &x, h, ListKind::Half);
                let build_half = median_ms(11, || {
                    half.build(&grid, &x, h, ListKind::Half);
                });
                let mut out = vec![0.0f32; n];
                let mut candidates = 0usize;
                for &p in &x {
                    grid.for_each_candidate(p, |_| candidates += 1);
                }
                let dens_lists = density_pass_ms(&k, &x, &lists, &mut out);
                let check: f32 = out.iter().sum();
                let dens_cells = median_ms(11, || {
                    for_each_mut(&mut out, |i, o| {
                        let xi = x[i];
                        let mut s = 0.0;
                        grid.for_each_within(&x, xi, h, |_, _, d2| s += k.w(d2.sqrt()));
                        *o = s;
                    })
                });
                let again: f32 = out.iter().sum();
                assert!((check - again).abs() <= 1e-3 * check.abs(), "{check} {again}");
                let grad_lists = median_ms(11, || {
                    for_each_mut(&mut out, |i, o| {
                        let (xi, vi) = (x[i], v[i]);
                        let mut s = 0.0;
                        for &j in lists.of(i) {
                            let j = j as usize;
                            let d = xi - x[j];
                            s += (vi - v[j]).dot(k.grad_w(d, d.length()));
                        }
                        *o = s;
                    })
                });
                let grad_cells = median_ms(11, || {
                    for_each_mut(&mut out, |i, o| {
                        let (xi, vi) = (x[i], v[i]);
                        let mut s = 0.0;
                        grid.for_each_within(&x, xi, h, |j, d, d2| {
                            s += (vi - v[j as usize]).dot(k.grad_w(d, d2.sqrt()));
                        });
                        *o = s;
                    })
                });
                let even = |a: f64, b: f64| {
                    if b > a {
                        format!("{:.1}", build / (b - a))
                    } else {
                        "never".into()
                    }
                };
                println!(
                    "| {n} | {threads} | {:.1} | {:.1} | {build:.2} / {build_half:.2} | {dens_lists:.2} / {dens_cells:.2} | {grad_lists:.2} / {grad_cells:.2} | {}, {} |",
                    lists.pairs() as f64 / n as f64,
                    candidates as f64 / n as f64,
                    even(dens_lists, dens_cells),
                    even(grad_lists, grad_cells),
                );
            });
        }
    }
}

/// `skin` mode: a Verlet skin (issue 14), measured before building one. Lists built with
/// radius `h (1 + s)` stay valid until some particle has moved `s h / 2` since the build, so
/// a step could skip the search (and the reordering) until then, but every pass over the
/// lists then tests the extra pairs. On the dam break from 0.05 s on, 2 threads, for each
/// skin `s`: the pairs listed, the build at that radius (a grid of cells that wide), the
/// steps until the fastest particle has moved `s h / 2` (counted over 40 steps of the run
/// itself), and a density pass over those lists (kernel 0 beyond `h`) against the exact
/// lists. The skin pays where `build_exact - build_skin / steps` exceeds the passes a
/// step makes over the lists times the extra cost of a pass. (The time step is CFL-limited,
/// `0.4 d / v_max`, so the fastest particle moves `0.2 h` a step at `h = 2 d`.)
fn skin(sizes: &[usize]) {
    use bevy_fluid_morph::grid::{NeighbourGrid, NeighbourLists};
    use bevy_fluid_morph::kernel::{CubicSpline, SphKernel};
    println!(
        "| fluid particles | skin s / h | pairs/particle | build lists (ms) | steps per build | density pass (ms) | saved per step by the build, less one pass's extra cost (ms) | break-even passes per step |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let skins = [0.0f32, 0.1, 0.2, 0.4, 0.8];
    for &particles in sizes {
        let mut app = collapsed(particles);
        let w = app.world_mut();
        let h = w.resource::<FluidParams>().support_radius;
        let (lo, hi) = w.resource::<FluidParams>().container;
        let by_id = |w: &World| {
            let f = w.resource::<FluidParticles>();
            let mut x = vec![Vec3::ZERO; f.len()];
            for (k, &id) in f.id.iter().enumerate() {
                x[id as usize] = f.position[k];
            }
            x
        };
        // The run itself: positions by id over 40 steps.
        let mut track = vec![by_id(w)];
        for _ in 0..40 {
            step::step(w);
            track.push(by_id(w));
        }
        let f = w.resource::<FluidParticles>();
        let mut grid = NeighbourGrid::new(lo, hi, h);
        grid.build(&f.position);
        let order = grid.sorted_indices().to_vec();
        let x: Vec<Vec3> = order.iter().map(|&i| f.position[i as usize]).collect();
        let n = x.len();
        let k = CubicSpline::new(h);
        let mut exact = (0.0, 0.0);
        for &s in &skins {
            let r = h * (1.0 + s);
            let mut g = NeighbourGrid::new(lo, hi, r);
            g.build(&x);
            // In the order of this grid's cells, as a step would keep them.
            let x: Vec<Vec3> = g.sorted_indices().iter().map(|&i| x[i as usize]).collect();
            g.build(&x);
            let mut lists = NeighbourLists::default();
            lists.build(&g, &x, r, ListKind::Full);
            let build = median_ms(11, || {
                lists.build(&g, &x, r, ListKind::Full);
            });
            let mut out = vec![0.0f32; n];
            let pass = density_pass_ms(&k, &x, &lists, &mut out);
            // Rebuilds over the tracked run: a build lasts while every particle stays
            // within `s h / 2` of where it was at the build.
            let mut builds = 0;
            let mut at = 0;
            for t in 1..track.len() {
                let moved = track[t]
                    .iter()
                    .zip(&track[at])
                    .map(|(a, b)| a.distance(*b))
                    .fold(0.0f32, f32::max);
                if moved > 0.5 * s * h {
                    builds += 1;
                    at = t;
                }
            }
            let steps = (track.len() - 1) as f64 / builds.max(1) as f64;
            if s == 0.0 {
                exact = (build, pass);
            }
            let saved = exact.0 - build / steps;
            let extra = pass - exact.1;
            let even = if s == 0.0 {
                "-".to_string()
            } else if saved <= 0.0 {
                "never (the builds cost more)".to_string()
            } else if extra > 0.0 {
                format!("{:.1}", saved / extra)
            } else {
                "always".to_string()
            };
            println!(
                "| {n} | {s} | {:.1} | {build:.2} | {steps:.1} | {pass:.2} | {:.2} | {even} |",
                lists.pairs() as f64 / n as f64,
                saved - extra,
            );
        }
    }
}

/// `half` mode: how much a symmetric (half) pair loop would save, on one thread (where a
/// scatter needs no colouring), before building one into the solver (issue 14). On the
/// dam break's state after 0.05 s, cell-ordered: the density sum over the full lists
/// against each pair once (`j > i`) added to both ends, and a pair-cache pass of the
/// DFSPH kind (`sum_j g_ij . (v_i - v_j)` from stored `g_ij = grad W_ij`) over full
/// against half caches (`g_ji = -g_ij`, so the pair's term is the same at both ends).
fn half_pairs(sizes: &[usize]) {
    use bevy_fluid_morph::grid::NeighbourLists;
    use bevy_fluid_morph::kernel::{CubicSpline, SphKernel};
    println!(
        "| fluid particles | pairs/particle (full) | density: full / half lists (ms) | cached-gradient pass: full / half (ms) | gradients + indices bytes/particle: full / half | compute_density, 1 thread: own lists / each pair once (ms) | the same, 2 threads |"
    );
    println!("|---|---|---|---|---|---|---|");
    for &particles in sizes {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| {
            let mut app = collapsed(particles);
            let w = app.world_mut();
            let f = w.resource::<FluidParticles>();
            let h = w.resource::<FluidParams>().support_radius;
            let mut grid = w
                .resource::<bevy_fluid_morph::resources::FluidNeighbours>()
                .grid
                .clone();
            grid.build(&f.position);
            // In cell order, as a step keeps them.
            let order = grid.sorted_indices().to_vec();
            let x: Vec<Vec3> = order.iter().map(|&i| f.position[i as usize]).collect();
            let v: Vec<Vec3> = order.iter().map(|&i| f.velocity[i as usize]).collect();
            grid.build(&x);
            let n = x.len();
            let k = CubicSpline::new(h);
            let mut lists = NeighbourLists::default();
            lists.build(&grid, &x, h, ListKind::Full);
            // Half lists (j > i) in CSR form, and both pair caches.
            let mut start = vec![0u32; n + 1];
            let mut half = Vec::new();
            let (mut g_full, mut g_half) = (Vec::new(), Vec::new());
            for i in 0..n {
                for &j in lists.of(i) {
                    let d = x[i] - x[j as usize];
                    let g = k.grad_w(d, d.length());
                    g_full.push(g);
                    if j as usize > i {
                        half.push(j);
                        g_half.push(g);
                    }
                }
                start[i + 1] = half.len() as u32;
            }
            let mut out = vec![0.0f32; n];
            let dens_full = median_ms(11, || {
                for (i, o) in out.iter_mut().enumerate() {
                    let xi = x[i];
                    let mut s = k.w_zero();
                    for &j in lists.of(i) {
                        s += k.w(xi.distance(x[j as usize]));
                    }
                    *o = s;
                }
            });
            let full_sum: f64 = out.iter().map(|&a| a as f64).sum();
            let dens_half = median_ms(11, || {
                out.iter_mut().for_each(|o| *o = k.w_zero());
                for i in 0..n {
                    let xi = x[i];
                    let mut s = 0.0;
                    for &j in &half[start[i] as usize..start[i + 1] as usize] {
                        let w = k.w(xi.distance(x[j as usize]));
                        s += w;
                        out[j as usize] += w;
                    }
                    out[i] += s;
                }
            });
            let half_sum: f64 = out.iter().map(|&a| a as f64).sum();
            assert!((full_sum - half_sum).abs() <= 1e-4 * full_sum, "{full_sum} {half_sum}");
            let grad_full = median_ms(11, || {
                let mut p = 0;
                for (i, o) in out.iter_mut().enumerate() {
                    let vi = v[i];
                    let mut s = 0.0;
                    for &j in lists.of(i) {
                        s += g_full[p].dot(vi - v[j as usize]);
                        p += 1;
                    }
                    *o = s;
                }
            });
            let gfull_sum: f64 = out.iter().map(|&a| a.abs() as f64).sum();
            let grad_half = median_ms(11, || {
                out.iter_mut().for_each(|o| *o = 0.0);
                for i in 0..n {
                    let vi = v[i];
                    let mut s = 0.0;
                    let (a, b) = (start[i] as usize, start[i + 1] as usize);
                    for (&j, g) in half[a..b].iter().zip(&g_half[a..b]) {
                        let d = g.dot(vi - v[j as usize]);
                        s += d;
                        out[j as usize] += d;
                    }
                    out[i] += s;
                }
            });
            let ghalf_sum: f64 = out.iter().map(|&a| a.abs() as f64).sum();
            assert!(
                (gfull_sum - ghalf_sum).abs() <= 1e-3 * gfull_sum.max(1e-9),
                "{gfull_sum} {ghalf_sum}"
            );
            // The library's density pass (each pair once) against the sum over each
            // particle's own list (`density_of`, the pass it replaced), on 1 and 2
            // threads, without boundary.
            let mut none = NeighbourLists::default();
            none.set_empty(n);
            let ctx = bevy_fluid_morph::sph::SphContext {
                kernel: k,
                position: &x,
                fluid_nb: &lists,
                boundary_nb: &none,
                boundary_position: &[],
                boundary_volume: &[],
                walls: bevy_fluid_morph::boundary::DensityMap::empty(),
                mass: 1.0,
                rest_density: 1000.0,
            };
            let mut library = Vec::new();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| {
                    let own = median_ms(11, || {
                        bevy_fluid_morph::parallel::for_each_mut(&mut out, |i, o| {
                            *o = bevy_fluid_morph::density::density_of(&ctx, i)
                        })
                    });
                    let pairs = median_ms(11, || {
                        bevy_fluid_morph::density::compute_density(&ctx, &mut out)
                    });
                    library.push(format!("{own:.2} / {pairs:.2}"));
                });
            }
            println!(
                "| {n} | {:.1} | {dens_full:.2} / {dens_half:.2} | {grad_full:.2} / {grad_half:.2} | {:.0} / {:.0} | {} | {} |",
                lists.pairs() as f64 / n as f64,
                (g_full.len() * 16) as f64 / n as f64,
                (g_half.len() * 16) as f64 / n as f64,
                library[0],
                library[1],
            );
        });
    }
}

/// Least-squares slope of `ln y` against `ln x`.
fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

fn print_row(r: &Row) {
    println!(
        "| {} | {} | {} | {:.1} | {:.1} | {:.4} | {:.1} | {:.0} |",
        r.particles,
        r.solver,
        r.threads,
        r.ms,
        1e3 / r.ms,
        r.sim_per_wall,
        r.iterations,
        r.bytes_per_particle
    );
}

fn header() {
    println!(
        "| fluid particles | solver | threads | ms/step (median) | steps/s | sim s / wall s | solver iterations/step | peak heap B/particle |"
    );
    println!("|---|---|---|---|---|---|---|---|");
}

/// `scaling`: DFSPH from 10k to 400k particles on 1 and 2 threads, at its default
/// tolerance (the iteration count then differs with the flow) and at a fixed 4 + 4
/// iterations, whose rows give the log-log slope of cost against particle count and the
/// parallel efficiency.
fn scaling(sizes: &[usize]) {
    header();
    let mut rows = Vec::new();
    for &n in sizes {
        for solver in ["DFSPH", FIXED] {
            let one = case(n, solver, 1);
            print_row(&one);
            let two = case(n, solver, 2);
            print_row(&two);
            if solver == FIXED {
                rows.push((one, two));
            }
        }
    }
    println!("\nFixed work per step ({FIXED}):\n");
    println!(
        "| fluid particles | ms/step, 1 thread | ms/step, 2 threads | speed-up | parallel efficiency | ns per particle-step (2 threads) |"
    );
    println!("|---|---|---|---|---|---|");
    for (a, b) in &rows {
        println!(
            "| {} | {:.1} | {:.1} | {:.2} | {:.0} % | {:.0} |",
            a.particles,
            a.ms,
            b.ms,
            a.ms / b.ms,
            50.0 * a.ms / b.ms,
            1e6 * b.ms / b.particles as f64
        );
    }
    let slope = |pick: fn(&(Row, Row)) -> &Row| {
        log_log_slope(
            &rows
                .iter()
                .map(|r| (pick(r).particles as f64, pick(r).ms))
                .collect::<Vec<_>>(),
        )
    };
    if rows.len() < 2 {
        println!("\nlog-log slope: needs two sizes or more");
        return;
    }
    println!(
        "\nlog-log slope of ms/step against particles: {:.3} (1 thread), {:.3} (2 threads)",
        slope(|r| &r.0),
        slope(|r| &r.1)
    );
}

fn main() {
    println!("{}", cpu::describe());
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut sizes: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if args.iter().any(|a| a == "scaling") {
        if sizes.is_empty() {
            sizes = vec![10_000, 25_000, 50_000, 100_000, 200_000, 400_000];
        }
        scaling(&sizes);
        return;
    }
    if args.iter().any(|a| a == "half") {
        if sizes.is_empty() {
            sizes = vec![50_000, 150_000];
        }
        half_pairs(&sizes);
        return;
    }
    if args.iter().any(|a| a == "skin") {
        if sizes.is_empty() {
            sizes = vec![100_000];
        }
        skin(&sizes);
        return;
    }
    if args.iter().any(|a| a == "lists") {
        if sizes.is_empty() {
            sizes = vec![50_000, 150_000];
        }
        lists_against_cells(&sizes);
        return;
    }
    let memory = args.iter().any(|a| a == "memory");
    BREAKDOWN.store(memory, Ordering::Relaxed);
    if sizes.is_empty() {
        sizes = if memory {
            vec![156_000]
        } else {
            vec![25_000, 50_000, 100_000, 200_000]
        };
    }
    let threads: &[usize] = if memory { &[2] } else { &[1, 2] };
    header();
    for &n in &sizes {
        for solver in [
            "DFSPH",
            "DFSPH, radial pair cache",
            "DFSPH, no pair cache",
            "WCSPH",
        ] {
            for &t in threads {
                print_row(&case(n, solver, t));
            }
        }
    }
}
