//! The real schedule: stage order, what a scene makes run, determinism.

mod common;
use bevy::prelude::*;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::pressure::dfsph::DfsphState;
use bevy_fluid_morph::resources::WcsphParams;
use common::*;

fn small(solver: &str, extra: &str) -> FluidScene {
    scene(&format!(
        "(
            fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.1, 0.2, 0.06))]),
            container: (min: (0, 0, 0), max: (0.4, 0.3, 0.06)),
            solver: {solver},
            {extra}
        )"
    ))
}

#[derive(Resource, Default)]
struct Order(Vec<FluidSystems>);

#[test]
fn stages_run_in_the_documented_order() {
    let mut app = app_with(&small("Dfsph()", ""));
    app.init_resource::<Order>();
    for set in FluidSystems::ALL.into_iter().rev() {
        app.add_systems(
            FluidStep,
            (move |mut o: ResMut<Order>| o.0.push(set)).in_set(set),
        );
    }
    app.world_mut().run_schedule(FluidStep);
    assert_eq!(
        app.world().resource::<Order>().0,
        FluidSystems::ALL.to_vec()
    );
}

/// Which rayon worker each stage ran on (`None`: a thread outside the pool).
#[derive(Resource, Default)]
struct Workers(Vec<Option<usize>>);

/// The step runs on a worker of the rayon pool however it is run (here from the test's
/// own thread, outside the pool), so its parallel passes start from a worker; and it
/// still runs every stage once, in order.
#[cfg(feature = "parallel")]
#[test]
fn the_step_runs_on_a_rayon_worker() {
    let mut app = app_with(&small("Dfsph()", ""));
    app.init_resource::<Workers>();
    app.init_resource::<Order>();
    for set in FluidSystems::ALL {
        app.add_systems(
            FluidStep,
            (move |mut w: ResMut<Workers>, mut o: ResMut<Order>| {
                w.0.push(rayon::current_thread_index());
                o.0.push(set);
            })
            .in_set(set),
        );
    }
    assert_eq!(rayon::current_thread_index(), None);
    app.world_mut().run_schedule(FluidStep);
    let workers = &app.world().resource::<Workers>().0;
    assert_eq!(workers.len(), FluidSystems::ALL.len());
    assert!(workers.iter().all(Option::is_some), "{workers:?}");
    assert_eq!(
        app.world().resource::<Order>().0,
        FluidSystems::ALL.to_vec()
    );
}

#[test]
fn plugin_steps_in_the_host_schedule_with_substeps() {
    let mut app = create_app(3);
    SimulationResources::from_scene(&small("Wcsph()", ""), &SimulationLimits::default())
        .unwrap()
        .insert_into(app.world_mut());
    app.update(); // the first update runs no fixed step
    app.update();
    app.update();
    assert_eq!(app.world().resource::<SimulationClock>().steps, 6);
    app.world_mut().resource_mut::<SimulationClock>().paused = true;
    app.update();
    assert_eq!(app.world().resource::<SimulationClock>().steps, 6);
}

#[test]
fn the_scene_decides_what_is_allocated() {
    let mut app = app_with(&small("Wcsph()", ""));
    let w = app.world_mut();
    assert!(!w.contains_resource::<DfsphState>());
    assert!(w.contains_resource::<WcsphParams>());
    // Implicit walls (the default): no boundary particle, the container's walls in the map.
    let b = w.resource::<BoundaryParticles>();
    assert!(b.position.is_empty() && !b.walls.is_empty());
    let container_map = b.walls.heap_bytes();
    // Switching the same world to a DFSPH scene with an obstacle swaps the solver state
    // and adds the obstacle: to the map, or as particles with Akinci's walls.
    let obstacle = "obstacles: [Sphere(center: (0.25, 0.05, 0.03), radius: 0.04)],";
    let s = small("Dfsph()", obstacle);
    SimulationResources::from_scene(&s, &SimulationLimits::default())
        .unwrap()
        .insert_into(w);
    assert!(w.contains_resource::<DfsphState>());
    assert!(!w.contains_resource::<WcsphParams>());
    let b = w.resource::<BoundaryParticles>();
    assert!(b.position.is_empty() && b.walls.heap_bytes() > container_map);
    let akinci = |extra: &str| {
        let s = small("Dfsph()", &format!("boundary: (method: Akinci), {extra}"));
        let r = SimulationResources::from_scene(&s, &SimulationLimits::default()).unwrap();
        assert!(r.boundary.walls.is_empty());
        r.boundary.position.len()
    };
    assert!(akinci(obstacle) > akinci(""));
    // No control particles in a scene without control, and no morph state (so the
    // control stages' systems do not run).
    assert!(w.resource::<SourceControlParticles>().0.position.is_empty());
    assert!(w.resource::<TargetControlParticles>().0.position.is_empty());
    assert!(!w.contains_resource::<bevy_fluid_morph::control::state::MorphState>());
    // A control scene adds them; switching back removes them again.
    let morph = FluidScene::load(
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/morph_quick.fluid.ron"),
        &SimulationLimits::default(),
    )
    .unwrap();
    SimulationResources::from_scene(&morph, &SimulationLimits::default())
        .unwrap()
        .insert_into(w);
    assert!(w.contains_resource::<bevy_fluid_morph::control::state::MorphState>());
    assert!(!w.resource::<SourceControlParticles>().0.position.is_empty());
    SimulationResources::from_scene(&s, &SimulationLimits::default())
        .unwrap()
        .insert_into(w);
    assert!(!w.contains_resource::<bevy_fluid_morph::control::state::MorphState>());
    assert!(w.resource::<TargetControlParticles>().0.position.is_empty());
}

/// DFSPH keeps each pair's kernel value for the step only where the scene has XSPH
/// viscosity (which reads them) and the vector pair cache (the speed setting; `Radial` and
/// `Off` save memory); the viscosity then finds them for the current lists.
#[test]
fn kernel_values_are_kept_only_for_xsph() {
    for (viscosity, cache, kept) in [
        ("viscosity: Xsph(strength: 0.02),", "Vector", true),
        ("viscosity: Xsph(strength: 0.02),", "Radial", false),
        ("viscosity: Xsph(strength: 0.02),", "Off", false),
        ("viscosity: None,", "Vector", false),
        (
            "viscosity: Laminar(kinematic_viscosity: 1e-4),",
            "Vector",
            false,
        ),
    ] {
        let s = small(
            "Dfsph()",
            &format!("{viscosity} performance: (pair_cache: {cache}),"),
        );
        let mut app = app_with(&s);
        for _ in 0..3 {
            app.world_mut().run_schedule(FluidStep);
        }
        let w = app.world();
        let st = w.resource::<DfsphState>();
        let lists = &w
            .resource::<bevy_fluid_morph::resources::FluidNeighbours>()
            .fluid;
        assert_eq!(
            st.pair_kernel_for(lists).is_some(),
            kept,
            "{viscosity} {cache}"
        );
        if !kept {
            assert_eq!(st.pair_kernel.capacity(), 0, "{viscosity} {cache}");
        }
    }
}

#[test]
fn obstacle_keeps_fluid_out() {
    let s = small(
        "Dfsph()",
        "obstacles: [Box(center: (0.25, 0.03, 0.03), half_extents: (0.03, 0.03, 0.03))],",
    );
    let mut app = app_with(&s);
    let n = app.world().resource::<FluidParticles>().len();
    let solid = s.obstacles[0].analytic().expect("a box");
    let mut inside = 0usize;
    run_until(&mut app, 0.4, |w| {
        inside += w
            .resource::<FluidParticles>()
            .position
            .iter()
            .filter(|p| solid.signed_distance(**p) < 0.0)
            .count();
    });
    assert_invariants(app.world(), n);
    assert_eq!(inside, 0, "fluid inside the obstacle");
    let corrections = app.world().resource::<StepStats>().boundary_corrections;
    // Open: at this resolution (obstacle 3 spacings wide) the surge still gets within half
    // a spacing of the obstacle's boundary layer: measured 138 guard corrections in 0.4 s.
    eprintln!("guard corrections: {corrections} over the run, {n} particles");
    // The fluid reached the obstacle (the surge hits it within 0.4 s).
    let reached = app
        .world()
        .resource::<FluidParticles>()
        .position
        .iter()
        .any(|p| p.x > 0.22);
    assert!(reached);
}

fn state_hash(w: &World) -> u64 {
    use std::hash::{Hash, Hasher};
    let f = w.resource::<FluidParticles>();
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for k in 0..f.len() {
        f.id[k].hash(&mut h);
        for c in f.position[k]
            .to_array()
            .iter()
            .chain(f.velocity[k].to_array().iter())
        {
            c.to_bits().hash(&mut h);
        }
    }
    w.resource::<SimulationClock>().time.to_bits().hash(&mut h);
    h.finish()
}

/// Stage timings are off unless asked for (no resource), and asked for twice they still
/// stamp each stage once: every step counted once, each stage's time finite and not
/// negative, their sum within the wall time of the steps, the shares adding up to 100 %;
/// the timed steps give the same bits as the untimed ones; and a host that removes the
/// resource stops the timing, not the step.
#[test]
fn stage_timings_count_each_step_once_and_change_nothing() {
    let s = small("Dfsph()", "");
    let mut off = app_with(&s);
    let mut on = app_with(&s);
    bevy_fluid_morph::enable_stage_timings(on.world_mut());
    bevy_fluid_morph::enable_stage_timings(on.world_mut());
    let t0 = std::time::Instant::now();
    for _ in 0..5 {
        on.world_mut().run_schedule(FluidStep);
    }
    let wall = t0.elapsed().as_secs_f64();
    for _ in 0..5 {
        off.world_mut().run_schedule(FluidStep);
    }
    assert!(
        off.world()
            .get_resource::<bevy_fluid_morph::StageTimings>()
            .is_none()
    );
    let t = on.world().resource::<bevy_fluid_morph::StageTimings>();
    assert_eq!(t.steps, 5);
    assert!(
        t.seconds.iter().all(|s| s.is_finite() && *s >= 0.0),
        "{t:?}"
    );
    let sum: f64 = t.seconds.iter().sum();
    assert!(sum > 0.0 && sum <= wall, "{sum} s of stages in {wall} s");
    let shares: f64 = t.shares_percent().iter().sum();
    assert!((shares - 100.0).abs() < 1e-9);
    assert_eq!(state_hash(on.world()), state_hash(off.world()));
    // A host that removes the resource stops the timing, not the step; enabling again
    // counts from zero.
    on.world_mut()
        .remove_resource::<bevy_fluid_morph::StageTimings>();
    on.world_mut().run_schedule(FluidStep);
    bevy_fluid_morph::enable_stage_timings(on.world_mut());
    on.world_mut().run_schedule(FluidStep);
    assert_eq!(
        on.world()
            .resource::<bevy_fluid_morph::StageTimings>()
            .steps,
        1
    );
    // The plugin's switch does the same.
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, FluidMorphPlugin::new().with_stage_timings()));
    assert!(
        app.world()
            .contains_resource::<bevy_fluid_morph::StageTimings>()
    );
}

fn run_dam(solver: &str) -> (u64, World) {
    let mut app = app_with(&small(solver, ""));
    let n = app.world().resource::<FluidParticles>().len();
    run_until(&mut app, 0.15, |_| {});
    assert_invariants(app.world(), n);
    let h = state_hash(app.world());
    (h, std::mem::take(app.world_mut()))
}

#[test]
fn same_scene_twice_is_bit_identical() {
    for solver in ["Dfsph()", "Wcsph()"] {
        let (a, wa) = run_dam(solver);
        let (b, _) = run_dam(solver);
        assert_eq!(a, b, "{solver}: two runs differ");
        // And the run did something: the column has collapsed.
        let moved = wa
            .resource::<FluidParticles>()
            .position
            .iter()
            .any(|p| p.x > 0.15);
        assert!(moved);
    }
}

#[cfg(feature = "parallel")]
#[test]
fn result_does_not_depend_on_the_thread_count() {
    let (a, _) = on_threads(1, || run_dam("Dfsph()"));
    let (b, _) = on_threads(2, || run_dam("Dfsph()"));
    assert_eq!(a, b);
}

/// A DFSPH column collapsing for 0.1 s with `performance` settings: the positions by
/// particle id, the solver iterations of every step, the state hash and the pair caches'
/// sizes (vector, radial) at the end.
struct Collapse {
    by_id: Vec<Vec3>,
    iterations: Vec<u32>,
    /// The mean over the steps of the average density error (%).
    density_error: f32,
    hash: u64,
    caches: (usize, usize),
}

fn collapse(performance: &str) -> Collapse {
    let s = small("Dfsph()", &format!("performance: ({performance}),"));
    let mut app = app_with(&s);
    let n = app.world().resource::<FluidParticles>().len();
    let mut iterations = Vec::new();
    let mut error = 0.0;
    run_until(&mut app, 0.1, |w| {
        let st = w.resource::<StepStats>();
        iterations.push(st.pressure_iterations + st.divergence_iterations);
        error += st.density_error_avg;
    });
    let w = app.world();
    assert_invariants(w, n);
    let st = w.resource::<DfsphState>();
    let f = w.resource::<FluidParticles>();
    let mut by_id = f.position.clone();
    for (k, &id) in f.id.iter().enumerate() {
        by_id[id as usize] = f.position[k];
    }
    Collapse {
        density_error: error / iterations.len().max(1) as f32,
        by_id,
        iterations,
        hash: state_hash(w),
        caches: (st.pair_gradient.len(), st.pair_radial.len()),
    }
}

/// `b` is the physics of `a` with the sums associated differently: the same step count,
/// the same solver iterations in at least 90 % of the steps, and every particle within
/// 2e-5 m (a thousandth of the spacing).
fn assert_same_physics(label: &str, a: &Collapse, b: &Collapse) {
    assert_eq!(
        a.iterations.len(),
        b.iterations.len(),
        "{label}: different step counts"
    );
    let same = a
        .iterations
        .iter()
        .zip(&b.iterations)
        .filter(|(x, y)| x == y)
        .count();
    assert!(
        same * 10 >= a.iterations.len() * 9,
        "{label}: iterations differ in more than 10 % of the steps"
    );
    let worst = a
        .by_id
        .iter()
        .zip(&b.by_id)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0f32, f32::max);
    assert!(
        worst < 1e-3 * 0.02,
        "{label}: positions differ by {worst} m"
    );
}

/// The per-pair gradient cache is a speed/memory knob, not physics: with the vector cache,
/// the radial-factor cache and none, a collapsing column takes the same solver iterations
/// and ends within rounding of the same state (the sums are only associated differently).
#[test]
fn pair_gradient_cache_does_not_change_the_physics() {
    let a = collapse("pair_cache: Vector");
    assert!(
        a.caches.0 > 0 && a.caches.1 == 0,
        "vector cache sizes {:?}",
        a.caches
    );
    // Both caches hold each pair once.
    for (cache, sizes) in [("Radial", (0, a.caches.0)), ("Off", (0, 0))] {
        let b = collapse(&format!("pair_cache: {cache}"));
        assert_eq!(b.caches, sizes, "{cache}: cache sizes");
        assert_same_physics(cache, &a, &b);
    }
}

/// The solver iteration is a speed dial reached from the scene file: a collapsing column
/// with Chebyshev-accelerated stiffness updates (the default) against plain Jacobi
/// (`performance: (solver_iteration: Jacobi)`), nothing else changed, takes at least 20 %
/// fewer solver iterations, ends as close to rest density on average (both solves stop at
/// the same tolerances), and ends within a tenth of the spacing of the Jacobi state.
#[test]
fn chebyshev_takes_fewer_iterations_than_jacobi_for_the_same_physics() {
    let jacobi = collapse("solver_iteration: Jacobi");
    let chebyshev = collapse("");
    let total = |c: &Collapse| c.iterations.iter().map(|&i| i as u64).sum::<u64>();
    let (tj, tc) = (total(&jacobi), total(&chebyshev));
    eprintln!(
        "iterations over {} steps: Jacobi {tj}, Chebyshev {tc}; mean density error {} / {} %",
        jacobi.iterations.len(),
        jacobi.density_error,
        chebyshev.density_error
    );
    assert!(tc * 5 <= tj * 4, "Chebyshev {tc} against Jacobi {tj}");
    assert!(
        chebyshev.density_error <= 1.1 * jacobi.density_error,
        "mean density error {} against {} %",
        chebyshev.density_error,
        jacobi.density_error
    );
    let apart = jacobi
        .by_id
        .iter()
        .zip(&chebyshev.by_id)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    assert!(
        apart < 0.1 * 0.02,
        "a particle ends {apart} m from its Jacobi position"
    );
}

/// Reordering the particles by cell is a speed dial, not physics: with the particles never
/// reordered (`reorder_interval: 0`, so the lists of each pair once are searched from
/// points out of cell order: filtered and sorted) or every 3 steps, a collapsing column
/// takes the same solver iterations and ends within rounding of the state reordered every
/// step; out of order, 1 and 2 threads still give the same bits.
#[test]
fn reordering_does_not_change_the_physics() {
    let a = collapse("reorder_interval: 1");
    for every in [0, 3] {
        let b = collapse(&format!("reorder_interval: {every}"));
        assert_same_physics(&format!("reordered every {every}"), &a, &b);
    }
    #[cfg(feature = "parallel")]
    {
        let one = on_threads(1, || collapse("reorder_interval: 0").hash);
        let two = on_threads(2, || collapse("reorder_interval: 0").hash);
        assert_eq!(one, two, "out of cell order, 1 and 2 threads differ");
    }
}

/// The density system of a DFSPH scene with the vector cache fills the pair gradients in
/// the same sweep: the densities are bit for bit those of the density pass, and the pair
/// gradients, boundary gradients and factors those of the factor pass alone; the factor
/// pass then finds them filled and leaves them. With every cache, the factors summed over
/// each pair once equal, to rounding, a direct f64 sum over every particle's own list.
#[test]
fn fused_density_and_pair_gradients_match_the_separate_passes() {
    use bevy_fluid_morph::density::compute_density;
    use bevy_fluid_morph::kernel::{CubicSpline, SphKernel};
    use bevy_fluid_morph::particles::BoundaryParticles;
    use bevy_fluid_morph::pressure::dfsph::{
        PairCache, compute_factor, density_and_pair_gradients,
    };
    use bevy_fluid_morph::resources::FluidNeighbours;
    // Both wall representations: the implicit walls (the default) and Akinci's particles.
    for extra in ["", "boundary: (method: Akinci),"] {
        let s = small("Dfsph()", extra);
        let mut app = app_with(&s);
        run_until(&mut app, 0.05, |_| {});
        let w = app.world();
        let params = w.resource::<FluidParams>();
        let fluid = w.resource::<FluidParticles>();
        let nb = w.resource::<FluidNeighbours>();
        let b = w.resource::<BoundaryParticles>();
        let touching =
            nb.boundary.pairs() > 0 || fluid.position.iter().any(|&x| b.walls.sample(x).psi > 0.0);
        assert!(touching, "{extra}: the block should touch the walls");
        let ctx = bevy_fluid_morph::resources::sph_context(
            CubicSpline::new(params.support_radius),
            params,
            &fluid.position,
            nb,
            b,
        );
        let n = fluid.len();
        let mut separate = DfsphState::default();
        separate.resize(n);
        let mut rho_separate = vec![0.0f32; n];
        compute_density(&ctx, &mut rho_separate);
        compute_factor(&ctx, &mut separate, PairCache::Vector);
        let mut fused = DfsphState::default();
        fused.resize(n);
        let mut rho_fused = vec![0.0f32; n];
        density_and_pair_gradients(&ctx, &mut fused, PairCache::Vector, false, &mut rho_fused);
        assert_eq!(
            fused.filled_for,
            Some((nb.fluid.generation(), PairCache::Vector))
        );
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&rho_fused), bits(&rho_separate));
        assert_eq!(fused.pair_gradient.len(), nb.fluid.later_pairs());
        assert_eq!(2 * fused.pair_gradient.len(), nb.fluid.pairs());
        assert_eq!(fused.pair_gradient, separate.pair_gradient);
        assert_eq!(fused.boundary_gradient, separate.boundary_gradient);
        assert_eq!(bits(&fused.factor), bits(&separate.factor));
        assert!(rho_fused.iter().all(|r| *r > 0.5 * params.rest_density));
        // Filled for these lists: the factor pass does not recompute (a marked factor stays).
        let mut marked = fused.clone();
        let i = (0..n).find(|&i| nb.fluid.count(i) > 0).unwrap();
        marked.factor[i] = -1.0;
        compute_factor(&ctx, &mut marked, PairCache::Vector);
        assert_eq!(marked.factor[i], -1.0);
        // Each pair once against a direct sum, every particle over its own list (f64), for
        // every cache.
        let k = ctx.kernel;
        let v = (params.particle_mass / params.rest_density) as f64;
        // Every particle's whole neighbourhood, from the pairs the lists hold once.
        let mut all: Vec<Vec<u32>> = vec![Vec::new(); n];
        for i in 0..n {
            for &j in nb.fluid.later(i) {
                all[i].push(j);
                all[j as usize].push(i as u32);
            }
        }
        // The fill counted each particle's neighbours on both sides.
        assert!((0..n).all(|i| all[i].len() == fused.factor_sums[i].neighbours as usize));
        let direct: Vec<f64> = (0..n)
            .map(|i| {
                let (mut sum, mut sq) = (separate.boundary_gradient[i].as_dvec3(), 0.0f64);
                for &j in &all[i] {
                    let x = fluid.position[i] - fluid.position[j as usize];
                    let g = k.grad_w(x, x.length()).as_dvec3() * v;
                    sum += g;
                    sq += g.length_squared();
                }
                1.0 / (sum.length_squared() + sq)
            })
            .collect();
        for cache in [PairCache::Vector, PairCache::Radial, PairCache::Off] {
            let mut st = DfsphState::default();
            compute_factor(&ctx, &mut st, cache);
            assert_eq!(st.boundary_gradient, separate.boundary_gradient);
            let mut worst = 0.0f64;
            for (a, d) in st.factor.iter().zip(&direct) {
                assert!(
                    *a > 0.0,
                    "{cache:?}: a particle of the block without factor"
                );
                worst = worst.max((*a as f64 - d).abs() / d);
            }
            assert!(
                worst < 1e-4,
                "{cache:?}: factors differ by {worst} (relative)"
            );
        }
    }
}
