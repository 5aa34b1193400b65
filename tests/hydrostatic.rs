//! Hydrostatic tank: after settling, density error and the pressure profile
//! p = rho_0 g (H - y); no particle crosses a wall.

mod common;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::scene::SolverSpec;
use bevy_fluid_morph::validation::hydrostatic::{self, Settled, TankSetup};
use common::*;

fn tank(solver: &str) -> TankSetup {
    TankSetup {
        solver: ron::from_str::<SolverSpec>(solver).unwrap(),
        ..Default::default()
    }
}

/// The settled tank, and the closest any particle came to a wall over the run (spacings).
fn settle(solver: &str) -> (Settled, f32) {
    let (r, clearance, _) = settle_counting(solver);
    (r, clearance)
}

/// [`settle`], and the divergence solve's iterations over the run.
fn settle_counting(solver: &str) -> (Settled, f32, u64) {
    let setup = tank(solver);
    let s = setup.scene();
    let mut n = None;
    let mut steps = 0u64;
    let (min, max) = (s.container.min, s.container.max);
    let mut closest = f32::MAX;
    let mut divergence_iterations = 0u64;
    let r = hydrostatic::settle(&setup, &s, |w| {
        divergence_iterations += w.resource::<StepStats>().divergence_iterations as u64;
        let f = w.resource::<FluidParticles>();
        let count = *n.get_or_insert(f.len());
        steps += 1;
        if steps.is_multiple_of(50) {
            assert_invariants(w, count);
        }
        for x in &f.position {
            closest = closest.min((*x - min).min_element().min((max - *x).min_element()));
        }
    });
    let clearance = closest / s.fluid.spacing;
    eprintln!("{solver}: closest to a wall {clearance:.3} spacings");
    eprintln!(
        "{solver}: slope {} rho g, rms {} rho g H, layers {:?}",
        r.pressure_slope_ratio, r.pressure_rms_error, r.bulk_layers
    );
    assert!(r.bulk_layers.len() >= 5, "too few bulk layers");
    // Deeper layers carry more pressure.
    for w in r.bulk_layers.windows(2) {
        assert!(
            w[1].1 < w[0].1,
            "pressure not decreasing upwards: {:?}",
            r.bulk_layers
        );
    }
    (r, clearance, divergence_iterations)
}

fn check((r, clearance): &(Settled, f32), density_limit: f32) {
    assert!(
        r.density_error < density_limit,
        "average density error {} %",
        r.density_error
    );
    // Layer means over 0.25 s at h = 2 d, 12 layers: measured slope 1.18 rho_0 g (DFSPH)
    // and 1.06 (WCSPH), rms deviation 5 % and 2.4 % of rho_0 g H. The settled packing is
    // not the cubic lattice, which makes the discrete pressure gradient a little weak.
    assert!(
        (0.85..1.3).contains(&r.pressure_slope_ratio),
        "dp/ddepth = {} rho_0 g",
        r.pressure_slope_ratio
    );
    assert!(
        r.pressure_rms_error < 0.2,
        "pressure rms error {} of rho_0 g H",
        r.pressure_rms_error
    );
    // Settled: kinetic energy tiny against the pool's potential energy (~ 22 J).
    assert!(
        r.kinetic_energy < 0.05,
        "kinetic energy {} J",
        r.kinetic_energy
    );
    assert_eq!(r.corrections, 0, "particles crossed a wall");
    // The implicit walls hold the fluid off: no particle within a tenth of a spacing of a
    // wall at any step (the guard never acts).
    assert!(
        *clearance >= 0.1,
        "a particle came within {clearance} spacings of a wall"
    );
}

#[test]
fn wcsph_tank_settles_under_one_percent() {
    let r = settle("Wcsph()");
    check(&r, 1.0);
}

#[test]
fn dfsph_tank_settles_under_a_tenth_of_a_percent() {
    let (r, clearance, iterations) =
        settle_counting("Dfsph(max_density_error: 0.02, max_divergence_error: 0.05)");
    eprintln!(
        "with the divergence solve: density error {} %",
        r.density_error
    );
    assert!(iterations > 0, "the divergence solve never ran");
    check(&(r, clearance), 0.1);
}

/// The same tank and tolerances without the divergence solve
/// (`divergence_solve: false`, the trade-off study's dial): the solve does not run, and the
/// tank settles within the same bounds. Measured: density error 0.0105 % against 0.0106 %
/// with it, pressure slope 1.16 against 1.14 `rho_0 g`, rms 0.072 against 0.051 of
/// `rho_0 g H`, closest to a wall 0.226 against 0.222 spacings.
#[test]
fn dfsph_tank_without_the_divergence_solve_settles_within_the_same_bounds() {
    let (r, clearance, iterations) = settle_counting(
        "Dfsph(max_density_error: 0.02, max_divergence_error: 0.05, divergence_solve: false)",
    );
    eprintln!(
        "without the divergence solve: density error {} %",
        r.density_error
    );
    assert_eq!(iterations, 0, "the divergence solve ran");
    check(&(r, clearance), 0.1);
}

/// At `quality: Preview` (two pressure iterations a step at most) the tank still carries
/// its weight: the pressure grows with depth at `rho_0 g` within the same bounds. Before
/// the pressure solve's first update was made a plain Jacobi one (the Chebyshev
/// recurrence after it), its slope was 0.60 `rho_0 g` (measured).
#[test]
fn dfsph_tank_at_preview_quality_carries_its_weight() {
    let setup = tank("Dfsph()");
    let mut s = setup.scene();
    s.apply_quality(Quality::Preview);
    let r = hydrostatic::settle(&setup, &s, |_| {});
    eprintln!(
        "Preview: slope {} rho g, rms {} rho g H, density error {} %, kinetic energy {} J",
        r.pressure_slope_ratio, r.pressure_rms_error, r.density_error, r.kinetic_energy
    );
    // Measured: slope 0.995, rms 0.118, density error 0.14 %. Preview's looser tolerance
    // leaves the tank moving more than the settled bound of `check` (0.21 J against
    // 0.05), so the pressure profile, the density and the guard are checked.
    assert!(
        (0.85..1.3).contains(&r.pressure_slope_ratio),
        "dp/ddepth = {} rho_0 g",
        r.pressure_slope_ratio
    );
    assert!(r.pressure_rms_error < 0.2, "{}", r.pressure_rms_error);
    assert!(r.density_error < 1.0, "{} %", r.density_error);
    // The implicit walls hold without the guard here too (Akinci's particles needed 173
    // corrections over the run, measured).
    assert_eq!(r.corrections, 0, "position guard corrections");
}

/// Akinci's boundary particles (`boundary: (method: Akinci)`, without wall friction, as
/// before issue 17) still hold the WCSPH tank without the guard and settle it as they did.
#[test]
fn akinci_walls_still_hold_the_wcsph_tank() {
    let setup = tank("Wcsph()");
    let mut s = setup.scene();
    s.boundary.method = bevy_fluid_morph::scene::BoundaryMethod::Akinci;
    s.boundary.friction = 0.0;
    let r = hydrostatic::settle(&setup, &s, |_| {});
    assert_eq!(r.corrections, 0, "particles crossed a wall");
    assert!(r.density_error < 1.0, "{} %", r.density_error);
    assert!(
        (0.85..1.3).contains(&r.pressure_slope_ratio),
        "dp/ddepth = {} rho_0 g",
        r.pressure_slope_ratio
    );
}

/// The fresh lattice is at rest density everywhere a wall is flat: particles one half
/// spacing from a single wall (away from edges) start within 0.05 % of rho_0, so the first
/// step does not kick the fluid off the walls.
#[test]
fn fresh_tank_starts_at_rest_density_on_the_walls() {
    let s = tank("Dfsph()").scene();
    let mut app = app_with(&s);
    // One step computes the densities of the initial positions (before they move).
    app.world_mut().run_schedule(FluidStep);
    let w = app.world();
    let f = w.resource::<FluidParticles>();
    let p = w.resource::<FluidParams>();
    let d = p.spacing;
    let h = p.support_radius;
    let (min, max) = p.container;
    let mut checked = 0;
    for (x, rho) in f.position.iter().zip(&f.density) {
        // Distances to the six walls, and the fluid's top at 0.3 m.
        let dist = [
            x.x - min.x,
            max.x - x.x,
            x.y - min.y,
            x.z - min.z,
            max.z - x.z,
        ];
        let near: Vec<f32> = dist.iter().copied().filter(|&t| t < h).collect();
        let below_surface = 0.3 - x.y > h;
        if near.len() == 1 && near[0] < 0.75 * d && below_surface {
            let err = (rho / p.rest_density - 1.0).abs();
            assert!(err < 5e-4, "wall particle at {x}: density off by {err}");
            checked += 1;
        }
    }
    assert!(checked > 100, "only {checked} wall particles checked");
}

/// A lone particle thrown at the ceiling (no gravity, implicit walls): nothing but the
/// walls can stop it, and it has no pressure however close it comes (0.9 `rho_0` on the
/// wall's surface). The walls' contact force turns it back more than a tenth of a spacing
/// from the wall without the guard at every speed up to 6 m/s (0.4 spacing per step at
/// DFSPH's CFL limit). Measured: DFSPH 0.18 / 0.14 / 0.14 spacings at 1 / 3 / 6 m/s (0.018
/// without the contact force, where the pressure solve's walls at the moved position
/// stopped it; with the tangent instead, before that, the particle at 3 m/s crossed in
/// one step from 0.3 spacings), WCSPH 0.18; WCSPH's leaves no faster than it came, DFSPH's
/// contact (backward Euler) takes the normal speed out.
#[test]
fn a_lone_particle_thrown_at_a_wall_stops_short_of_it() {
    for solver in ["Dfsph()", "Wcsph()"] {
        for speed in [1.0, 3.0, 6.0] {
            let s = scene(&format!(
                "(name: \"lone\", fluid: (spacing: 0.01, rest_density: 1000.0,
                    blocks: [(min: (0.1, 0.1, 0.1), max: (0.11, 0.11, 0.11),
                              velocity: (0.0, {speed:?}, 0.0))]),
                  container: (min: (0.0, 0.0, 0.0), max: (0.2, 0.2, 0.2)),
                  solver: {solver}, gravity: (0.0, 0.0, 0.0),
                  time: (duration: 0.2))"
            ));
            let mut app = app_with(&s);
            let mut closest = f32::MAX;
            run_until(&mut app, 0.2, |w| {
                // The ceiling, and the floor for a particle that bounces back.
                let y = w.resource::<FluidParticles>().position[0].y;
                closest = closest.min(0.2 - y).min(y);
            });
            let w = app.world();
            let v = w.resource::<FluidParticles>().velocity[0];
            let at = format!("{solver} {speed} m/s");
            eprintln!("{at}: closest {:.3} d, velocity {v}", closest / 0.01);
            assert_eq!(w.resource::<StepStats>().boundary_corrections, 0, "{at}");
            assert!(closest > 0.1 * 0.01, "{at}: {closest} m from the wall");
            if solver == "Dfsph()" {
                // Stopped: what is left of the speed towards the wall is gone (it may
                // drift back).
                assert!(v.y <= 0.01 * speed, "{at}: still moving in at {}", v.y);
            } else {
                // Bounced (off the ceiling, and at 6 m/s off the floor as well within
                // the 0.2 s), no faster than it came: measured 0.97, 0.95 and 0.93 of it.
                assert!(v.length() <= speed * 1.001, "{at}: leaves at {v}");
                assert!(v.length() > 0.5 * speed, "{at}: stuck at {v}");
            }
        }
    }
}
