//! The same dam break in bevy_fluid_morph and in salva3d (crates.io), side by side.
//!
//! `cd benches/salva_peer && cargo run --release -- [COUNTS…] [--threads N]`
//!
//! Both simulators get the same fluid particles, the same boundary particles (ours,
//! sampled on the container walls), the same spacing, support radius (`h = 2 d`, cubic
//! spline), fixed time step, gravity, XSPH strength, DFSPH tolerances (ours 0.05 % density,
//! 0.1 % divergence; salva takes them as fractions) and iteration caps, and run in the same
//! rayon pool, with the same particle mass (`rho_0 d^3`; salva's default would be 0.8 of
//! it). Each runs 0.05 s of collapse, then 10 timed steps (median reported). The
//! density error of both is measured the same way afterwards: `rho_i = rho_0 (sum_f V_f W +
//! sum_b V_b W)` with each simulator's own fluid and boundary volumes, averaged over
//! `max(rho / rho_0 - 1, 0)`.

use bevy::prelude::*;
use bevy_fluid_morph::kernel::{CubicSpline, SphKernel};
use bevy_fluid_morph::prelude::*;
use salva3d::LiquidWorld;
use salva3d::kernel::CubicSplineKernel;
use salva3d::math::Vector;
use salva3d::object::interaction_groups::InteractionGroups;
use salva3d::object::{Boundary, Fluid};
use salva3d::solver::{DFSPHSolver, DfsphParameters, XSPHViscosity};
use std::collections::HashMap;
use std::time::Instant;

const DT: f32 = 0.001;
const WARM_UP: f32 = 0.05;
const TIMED: usize = 10;

fn scene(particles: usize) -> FluidScene {
    let volume = 0.4 * 0.8 * 0.25f32;
    let d = (volume / particles as f32).cbrt();
    let text = format!(
        "(
            fluid: (spacing: {d}, kernel: CubicSpline, blocks: [(min: (0, 0, 0), max: (0.4, 0.8, 0.25))]),
            container: (min: (0, 0, 0), max: (2.0, 1.0, 0.25)),
            solver: Dfsph(max_density_error: 0.05, max_divergence_error: 0.1, min_iterations: 2, max_iterations: 100),
            viscosity: Xsph(strength: 0.01),
            // The same boundary particles for both simulators, and no wall friction
            // (salva3d has none): the comparison is of the solvers.
            boundary: (method: Akinci, friction: 0.0),
            time: (cfl: 1.0, dt_min: {DT}, dt_max: {DT}),
        )"
    );
    FluidScene::from_ron_str(&text, "salva_peer.fluid.ron", &SimulationLimits::default())
        .unwrap()
        .into_scene()
}

/// Density error (%) measured the same way for both simulators.
fn density_error(
    fluid: &[Vec3],
    fluid_volume: &[f32],
    boundary: &[Vec3],
    boundary_volume: &[f32],
    h: f32,
) -> f64 {
    let k = CubicSpline::new(h);
    let cell = |p: Vec3| {
        let c = (p / h).floor();
        (c.x as i32, c.y as i32, c.z as i32)
    };
    let mut cells: HashMap<(i32, i32, i32), Vec<(Vec3, f32)>> = HashMap::new();
    for (p, v) in fluid
        .iter()
        .zip(fluid_volume)
        .chain(boundary.iter().zip(boundary_volume))
    {
        cells.entry(cell(*p)).or_default().push((*p, *v));
    }
    let mut sum = 0.0f64;
    for p in fluid {
        let (cx, cy, cz) = cell(*p);
        let mut rho = 0.0f32;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        for (q, v) in list {
                            rho += v * k.w(p.distance(*q));
                        }
                    }
                }
            }
        }
        sum += (rho as f64 - 1.0).max(0.0);
    }
    100.0 * sum / fluid.len().max(1) as f64
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[t.len() / 2]
}

struct Side {
    ms: f64,
    density_error: f64,
    own_error: Option<f64>,
}

fn ours(s: &FluidScene) -> (Side, Vec<Vec3>, Vec<Vec3>, f32) {
    let sim = SimulationResources::from_scene(s, &SimulationLimits::default()).unwrap();
    let fluid0 = sim.fluid.position.clone();
    let boundary0 = sim.boundary.position.clone();
    let h = sim.params.support_radius;
    let mut app = App::new();
    app.add_plugins(FluidMorphPlugin::new());
    sim.insert_into(app.world_mut());
    let w = app.world_mut();
    while w.resource::<SimulationClock>().time < WARM_UP as f64 {
        w.run_schedule(FluidStep);
    }
    let mut times = Vec::new();
    let mut own = 0.0;
    for _ in 0..TIMED {
        let t0 = Instant::now();
        w.run_schedule(FluidStep);
        times.push(t0.elapsed().as_secs_f64());
        own += w.resource::<StepStats>().density_error_avg as f64;
    }
    let f = w.resource::<FluidParticles>();
    let b = w.resource::<BoundaryParticles>();
    let p = w.resource::<FluidParams>();
    let v = p.particle_mass / p.rest_density;
    let err = density_error(&f.position, &vec![v; f.len()], &b.position, &b.volume, h);
    (
        Side {
            ms: median(times) * 1e3,
            density_error: err,
            own_error: Some(own / TIMED as f64),
        },
        fluid0,
        boundary0,
        h,
    )
}

fn salva(fluid: &[Vec3], boundary: &[Vec3], d: f32, h: f32) -> Side {
    let params = DfsphParameters {
        min_pressure_iter: 2,
        max_pressure_iter: 100,
        max_density_error: 0.0005,
        min_divergence_iter: 1,
        max_divergence_iter: 100,
        max_divergence_error: 0.001,
    };
    let solver: DFSPHSolver<CubicSplineKernel, CubicSplineKernel> =
        DFSPHSolver::with_parameters(params);
    let r = d / 2.0;
    let mut world = LiquidWorld::new(solver, r, h / d, 1.0);
    let v = |p: &Vec3| Vector::new(p.x, p.y, p.z);
    let mut f = Fluid::new(
        fluid.iter().map(v).collect(),
        r,
        1000.0,
        InteractionGroups::default(),
    );
    // Salva's default particle volume is 0.8 d^3 (a lattice then starts 20 % under rest
    // density); ours is d^3. Same mass for both, so both columns start at rest density.
    let volume = d * d * d;
    f.volumes.iter_mut().for_each(|v| *v = volume);
    f.nonpressure_forces
        .push(Box::new(XSPHViscosity::new(0.01, 0.0)));
    let _ = world.add_fluid(f);
    let _ = world.add_boundary(Boundary::new(
        boundary.iter().map(v).collect(),
        InteractionGroups::default(),
    ));
    let g = Vector::new(0.0, -9.81, 0.0);
    let mut t = 0.0;
    while t < WARM_UP {
        world.step(DT, &g);
        t += DT;
    }
    let mut times = Vec::new();
    for _ in 0..TIMED {
        let t0 = Instant::now();
        world.step(DT, &g);
        times.push(t0.elapsed().as_secs_f64());
    }
    let (_, fl) = world.fluids().iter().next().unwrap();
    let (_, bd) = world.boundaries().iter().next().unwrap();
    let to = |p: &Vector<f32>| Vec3::new(p.x, p.y, p.z);
    let fp: Vec<Vec3> = fl.positions.iter().map(to).collect();
    let bp: Vec<Vec3> = bd.positions.iter().map(to).collect();
    Side {
        ms: median(times) * 1e3,
        density_error: density_error(&fp, &fl.volumes, &bp, &bd.volumes, h),
        own_error: None,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let threads = args
        .iter()
        .position(|a| a == "--threads")
        .and_then(|i| args.get(i + 1))
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut counts: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 0 || args[i - 1] != "--threads")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    if counts.is_empty() {
        counts = vec![25_000, 50_000];
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    println!(
        "| fluid particles | boundary particles | threads | ours ms/step | salva3d ms/step | ours / salva | density error ours (%) | density error salva3d (%) | our solver's own error (%) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for n in counts {
        pool.install(|| {
            let s = scene(n);
            let (a, fluid, boundary, h) = ours(&s);
            let b = salva(&fluid, &boundary, s.fluid.spacing, h);
            println!(
                "| {} | {} | {threads} | {:.1} | {:.1} | {:.2} | {:.3} | {:.3} | {:.3} |",
                fluid.len(),
                boundary.len(),
                a.ms,
                b.ms,
                a.ms / b.ms,
                a.density_error,
                b.density_error,
                a.own_error.unwrap_or(f64::NAN)
            );
        });
    }
}
