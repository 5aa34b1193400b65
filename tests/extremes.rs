//! Numerical stability at the extremes. Every case states what it checks; the common
//! invariants ([`Run::check`]) after every step are: no NaN or infinity, the particle count
//! conserved (ids a permutation), every particle inside the container, the position
//! guard's corrections bounded (inside the container holds by construction, since the
//! guard puts escaped particles back: what is checked is how often the walls needed it),
//! and the largest speed bounded by what gravity and the control forces can inject over
//! the container's size (`v^2 <= 2 (|g| + a_ctrl) L`, with a margin). A run that cannot
//! go on must halt with a reason ([`SimulationClock::halted`]), never explode silently.

mod common;
use bevy::prelude::*;
use bevy_fluid_morph::control::state::MorphState;
use bevy_fluid_morph::prelude::*;
use common::*;

/// Scene text for a water block `[0, w]^3` at spacing `d` in a box twice as wide.
fn block(d: f32, w: f32, extra: &str) -> String {
    format!(
        "(
            fluid: (spacing: {d}, blocks: [(min: (0, 0, 0), max: ({w}, {w}, {w}))]),
            container: (min: (0, 0, 0), max: ({c}, {w}, {w})),
            {extra}
        )",
        c = 2.0 * w
    )
}

struct Run {
    app: App,
    n: usize,
    /// Bound on the largest speed (m/s).
    v_bound: f32,
    max_speed: f32,
    /// Bound on the position guard's corrections as a share of the particle-steps run, or
    /// `None` where the guard is the wall ([`GUARD_SHARE`]).
    guard_share: Option<f64>,
}

/// The default bound on the position guard's corrections: 3 % of the particle-steps.
/// Measured (DFSPH and WCSPH, every case of this file): 0-0.3 % for blocks and morphs of
/// hundreds of particles or more, 1.0-1.4 % in the dense coincident and strong-control
/// cases, 2.6 % at most (125 coincident particles, WCSPH). Tiny groups (fewer than a kernel's
/// worth of particles) have too little density for the particle walls to push: there the
/// guard is the wall (75 % of the steps of a particle resting on the floor) and the cases
/// say so. (Measured with Akinci's particles, before issue 17; with the implicit walls, the
/// default since, every case passes the same bound; the per-case shares were not
/// re-measured.)
const GUARD_SHARE: f64 = 0.03;

impl Run {
    /// `a_ctrl`: the largest non-gravity, non-pressure acceleration the scene can apply
    /// (m/s^2), e.g. the control weights.
    fn new(scene: &FluidScene, a_ctrl: f32) -> Self {
        let app = app_with(scene);
        let w = app.world();
        let n = w.resource::<FluidParticles>().len();
        let p = w.resource::<FluidParams>();
        let l = (p.container.1 - p.container.0).length();
        let g = scene.gravity.length();
        // Pressure only gives back what gravity or the control put in, plus the
        // compression the scene starts with: a factor 2 on the speed and 0.5 m/s of slack.
        let v_bound = 2.0 * (2.0 * (g + a_ctrl) * l).sqrt() + 0.5;
        Self {
            app,
            n,
            v_bound,
            max_speed: 0.0,
            guard_share: Some(GUARD_SHARE),
        }
    }

    fn check(&mut self) {
        let w = self.app.world();
        assert_invariants(w, self.n);
        let v = w.resource::<StepStats>().max_speed;
        // Once a step over the stability limit has been reported (CFL violations), the
        // energy bound is no longer promised: only the invariants above are.
        let reported = w.resource::<StepStats>().cfl_violations > 0;
        assert!(
            reported || v <= self.v_bound,
            "speed {v} m/s over the bound {} m/s",
            self.v_bound
        );
        self.max_speed = self.max_speed.max(v);
        // The guard: at most `guard_share` of the particle-steps so far, with a first
        // step's slack of 10 corrections and 5 % of the particles (a block started
        // compressed puts 87 of 1,728 back in its first step, measured). Not promised once
        // steps over the stability limit were reported, like the speed bound.
        if let Some(share) = self.guard_share {
            let corrections = w.resource::<StepStats>().boundary_corrections;
            let steps = w.resource::<SimulationClock>().steps;
            let allowed = share * (self.n as u64 * steps) as f64 + 10.0 + 0.05 * self.n as f64;
            assert!(
                reported || corrections as f64 <= allowed,
                "{corrections} position guard corrections in {steps} steps of {} particles \
                 (at most {allowed:.0})",
                self.n
            );
        }
    }

    /// Steps to `t` (or `max_steps`), checking after every step. Returns the halt reason,
    /// if the simulation halted (the state is then checked once more: the last good one).
    fn run(&mut self, t: f64, max_steps: u64) -> Option<String> {
        self.app
            .world_mut()
            .resource_mut::<SimulationClock>()
            .stop_at = Some(t);
        for _ in 0..max_steps {
            if self.clock().time >= t - 1e-9 {
                break;
            }
            self.app.world_mut().run_schedule(FluidStep);
            if let Some(r) = self.clock().halted.clone() {
                assert_invariants(self.app.world(), self.n);
                return Some(r);
            }
            self.check();
        }
        None
    }

    fn clock(&self) -> &SimulationClock {
        self.app.world().resource::<SimulationClock>()
    }

    fn stats(&self) -> &StepStats {
        self.app.world().resource::<StepStats>()
    }
}

fn stable(text: &str, a_ctrl: f32, t: f64) -> Run {
    stable_with_guard(text, a_ctrl, t, Some(GUARD_SHARE))
}

/// [`stable`] with its own bound on the guard's corrections ([`Run::guard_share`]).
fn stable_with_guard(text: &str, a_ctrl: f32, t: f64, guard_share: Option<f64>) -> Run {
    let mut r = Run::new(&scene(text), a_ctrl);
    r.guard_share = guard_share;
    if let Some(why) = r.run(t, 100_000) {
        panic!("halted: {why}\nscene: {text}");
    }
    assert!(
        r.clock().time >= t - 1e-9,
        "did not reach t = {t}: {} s after {} steps (dt {})\nscene: {text}",
        r.clock().time,
        r.clock().steps,
        r.stats().dt
    );
    r
}

// ---------------------------------------------------------------- time step

/// The smallest step the CFL condition chose in an adaptive run of the dam break.
fn cfl_limit(solver: &str) -> f32 {
    let text = block(0.02, 0.2, &format!("solver: {solver},"));
    let mut r = Run::new(&scene(&text), 0.0);
    let mut dt_min = f32::MAX;
    r.app.world_mut().resource_mut::<SimulationClock>().stop_at = None;
    while r.clock().time < 0.3 {
        r.app.world_mut().run_schedule(FluidStep);
        r.check();
        dt_min = dt_min.min(r.stats().dt);
    }
    assert_eq!(r.stats().cfl_violations, 0);
    dt_min
}

#[test]
fn adaptive_step_stays_stable_and_fixed_steps_over_the_limit_are_reported() {
    for solver in ["Dfsph()", "Wcsph()"] {
        let limit = cfl_limit(solver);
        for factor in [1.0f32, 2.0, 10.0] {
            let dt = limit * factor;
            let text = block(
                0.02,
                0.2,
                &format!("solver: {solver}, time: (dt_min: {dt}, dt_max: {dt}),"),
            );
            let mut r = Run::new(&scene(&text), 0.0);
            // Checked up to the halt, if any: never a NaN, never outside.
            let halted = r.run(0.3, 100_000);
            let violations = r.stats().cfl_violations;
            let warnings: Vec<FluidStepWarning> = r
                .app
                .world()
                .resource::<Messages<FluidStepWarning>>()
                .iter_current_update_messages()
                .cloned()
                .collect();
            if factor > 1.5 {
                // Over the limit: reported in the statistics, once as a message to the
                // host (and logged), however it ends.
                assert!(violations > 0, "{solver} at {factor}x: not reported");
                assert_eq!(warnings.len(), 1, "{solver} at {factor}x");
                assert!(
                    warnings[0].reason.contains("dt_min"),
                    "{}",
                    warnings[0].reason
                );
            } else {
                // At the limit a run may touch it (the trajectory differs from the adaptive
                // one): still one message at most.
                assert!(warnings.len() <= 1, "{solver} at {factor}x: {warnings:?}");
            }
            if factor <= 1.0 {
                assert!(halted.is_none(), "{solver} at the limit halted: {halted:?}");
            }
            if let Some(why) = halted {
                assert!(why.contains("CFL violations"), "{why}");
            }
        }
    }
}

// ---------------------------------------------------------------- particle counts

#[test]
fn no_fluid_at_all_steps_as_an_empty_simulation() {
    let text =
        "(fluid: (spacing: 0.02, blocks: []), container: (min: (0,0,0), max: (0.2,0.2,0.2)))";
    let r = stable(text, 0.0, 0.1);
    assert_eq!(r.n, 0);
    assert!(r.clock().steps > 0);
    assert_eq!(r.stats().kinetic_energy, 0.0);
}

#[test]
fn one_and_two_particles_fall_and_rest_on_the_floor() {
    let energy = |w: &World| {
        let f = w.resource::<FluidParticles>();
        f.position
            .iter()
            .zip(&f.velocity)
            .map(|(p, v)| 9.81 * p.y + 0.5 * v.length_squared())
            .sum::<f32>()
    };
    // (block width, particles, solver)
    let cases = [
        (0.02f32, 1usize, ""),
        (0.04, 2, ""),
        (0.04, 2, "solver: Wcsph(),"),
    ];
    for (w, expect, solver) in cases {
        // A block one or two sites long: w x 0.02 x 0.02 at spacing 0.02.
        let text = format!(
            "(fluid: (spacing: 0.02, blocks: [(min: (0, 0.1, 0), max: ({w}, 0.12, 0.02))]),
              container: (min: (0, 0, 0), max: (0.2, 0.2, 0.2)), {solver})"
        );
        let mut r = Run::new(&scene(&text), 0.0);
        // One or two particles have no density to push against the wall particles with:
        // the guard holds them on the floor (75-77 % of the particle-steps, measured).
        r.guard_share = None;
        let e0 = energy(r.app.world());
        let mut peak = e0;
        r.app.world_mut().resource_mut::<SimulationClock>().stop_at = Some(1.0);
        while r.clock().time < 1.0 - 1e-9 {
            r.app.world_mut().run_schedule(FluidStep);
            assert!(r.clock().halted.is_none());
            r.check();
            peak = peak.max(energy(r.app.world()));
        }
        assert_eq!(r.n, expect);
        // Gravity, the floor's pressure and viscosity: no energy is gained at any step,
        // and the particles have fallen to near the floor. (Two particles with DFSPH
        // reached 3.31 J/kg from 2.16 while the divergence solve warm-started particles it
        // no longer constrained: measured, fixed in `dfsph::divergence_solve`.)
        assert!(
            peak <= e0 * 1.01,
            "{expect} particles [{solver}]: energy {e0} -> peak {peak} J/kg"
        );
        let f = r.app.world().resource::<FluidParticles>();
        assert!(f.position.iter().any(|p| p.y < 0.03), "{:?}", f.position);
    }
}

#[test]
fn all_particles_in_one_cell_and_coincident_particles_keep_the_invariants() {
    // Spacing h/2 in a block of h: 8 particles in one grid cell.
    let one_cell =
        "(fluid: (spacing: 0.01, blocks: [(min: (0.1, 0.1, 0.1), max: (0.12, 0.12, 0.12))]),
                    container: (min: (0, 0, 0), max: (0.3, 0.3, 0.3)))";
    // Eight particles have too little density for the particle walls to hold them: the
    // guard put them back in 58 % of the particle-steps (measured), so it is not bounded
    // here.
    let r = stable_with_guard(one_cell, 0.0, 0.5, None);
    assert_eq!(r.n, 8);
    // The same block three times fills the block once (blocks fill their union).
    let thrice = "(fluid: (spacing: 0.02, blocks: [
                     (min: (0, 0, 0), max: (0.1, 0.1, 0.1)),
                     (min: (0, 0, 0), max: (0.1, 0.1, 0.1)),
                     (min: (0, 0, 0), max: (0.1, 0.1, 0.1))]),
                  container: (min: (0, 0, 0), max: (0.3, 0.3, 0.3)))";
    assert_eq!(
        app_with(&scene(thrice))
            .world()
            .resource::<FluidParticles>()
            .len(),
        125
    );
    // Coincident particles made through the API: every other particle of a block moved
    // onto its neighbour (62 pairs). The kernel gradient is zero at r = 0, so no pressure
    // can part such a pair: before the neighbour stage separated them (measured), the 62
    // pairs stayed together through 0.3 s in both solvers, moving as 63 particles of twice
    // the mass. Now every particle ends with its own position. (Morphs make such pairs too:
    // the control pulls sparse particles, which have no pressure, onto one point.)
    let block_text = block(0.02, 0.1, "");
    for solver in ["Dfsph()", "Wcsph()"] {
        let text = block_text.replace("container:", &format!("solver: {solver}, container:"));
        let mut r = Run::new(&scene(&text), 0.0);
        let sound_speed = r.app.world().resource::<FluidParams>().sound_speed;
        if solver.starts_with("Wcsph") {
            // The block starts at twice the rest density: a weakly compressible fluid gives
            // that compression back as speed up to u = c (drho / rho) = c.
            r.v_bound = r.v_bound.max(sound_speed);
        }
        stack_onto_neighbour(&mut r.app, 2);
        // Every step: finite, all particles kept, all inside, the speed bound (in `run`).
        assert!(r.run(0.3, 100_000).is_none(), "{solver}");
        assert!(r.clock().time >= 0.3 - 1e-9);
        // Counted, all in the first step.
        assert_eq!(r.stats().coincident_separated, 62, "{solver}");
        // Each stacked pair has parted (their ids are 2k and 2k + 1), and no two
        // particles share a position. (Any two particles may pass close later: the
        // block expands into a spray below the rest density, where the clamped pressure
        // is zero and particles do not interact; the closest pair at 0.3 s was 0.045 d
        // apart with WCSPH once the walls got their contact force, in the middle of the
        // tank.)
        let f = r.app.world().resource::<FluidParticles>();
        let mut by_id = vec![Vec3::ZERO; f.len()];
        for (k, &id) in f.id.iter().enumerate() {
            by_id[id as usize] = f.position[k];
        }
        let parted = by_id
            .chunks_exact(2)
            .map(|p| p[0].distance(p[1]))
            .fold(f32::INFINITY, f32::min);
        assert!(
            parted > 0.1 * 0.02,
            "{solver}: a stacked pair is still {parted} m apart"
        );
        let closest = (0..f.len())
            .flat_map(|i| (i + 1..f.len()).map(move |j| (i, j)))
            .map(|(i, j)| f.position[i].distance(f.position[j]))
            .fold(f32::INFINITY, f32::min);
        assert!(closest > 1e-5, "{solver}: two particles {closest} m apart");
    }
}

/// Through the API: moves particle `k + 1` onto particle `k` for every `every`-th `k`.
fn stack_onto_neighbour(app: &mut App, every: usize) {
    let mut f = app.world_mut().resource_mut::<FluidParticles>();
    for k in (0..f.len() - 1).step_by(every) {
        let p = f.position[k];
        f.position[k + 1] = p;
    }
}

/// The separation of coincident particles gives the same bits on one and two threads.
#[cfg(feature = "parallel")]
#[test]
fn separating_coincident_particles_does_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        on_threads(threads, || {
            // 1,728 particles: several chunks of the list search and of the parallel loops.
            // A third more particles than sites is a strong compression, which DFSPH
            // removes within a few steps: 6.1 m/s against the gravity bound of 5.3
            // (measured), so only the other invariants are checked here.
            let mut r = Run::new(&scene(&block(0.01, 0.12, "")), f32::INFINITY);
            assert!(r.n > 1024, "{}", r.n);
            stack_onto_neighbour(&mut r.app, 3);
            assert!(r.run(0.1, 100_000).is_none());
            assert!(r.stats().coincident_separated > 0);
            let f = r.app.world().resource::<FluidParticles>();
            let bits: Vec<u32> = f
                .position
                .iter()
                .chain(&f.velocity)
                .flat_map(|v| v.to_array().map(f32::to_bits))
                .chain(f.id.iter().copied())
                .collect();
            bits
        })
    };
    assert!(run(1) == run(2), "one and two threads differ");
}

// ---------------------------------------------------------------- control

/// A morph scene without gravity: a ball of fluid, source = the ball, one target.
fn morph(control_extra: &str, target: &str, t_spacing: f32, s_spacing: f32) -> String {
    format!(
        "(
            fluid: (spacing: 0.01, shapes: [(shape: (kind: Sphere(radius: 0.05), translation: (0.1, 0.1, 0.1)))]),
            container: (min: (0, 0, 0), max: (0.4, 0.2, 0.2)),
            gravity: (0, 0, 0),
            viscosity: Xsph(strength: 0.05),
            control: (
                spacing: {t_spacing},
                source_spacing: {s_spacing},
                source: (kind: Sphere(radius: 0.05), translation: (0.1, 0.1, 0.1)),
                targets: [({target}, translation: (0.28, 0.1, 0.1))],
                {control_extra}
            ),
        )"
    )
}

const BALL: &str = "kind: Sphere(radius: 0.05)";

/// Fraction of fluid particles within `r` of the target centre.
fn near_target(w: &World, r: f32) -> f32 {
    let f = w.resource::<FluidParticles>();
    let c = Vec3::new(0.28, 0.1, 0.1);
    f.position.iter().filter(|p| p.distance(c) < r).count() as f32 / f.len() as f32
}

#[test]
fn control_particle_ratios_from_001_to_100_still_move_the_fluid() {
    // r = N_s / N_t for equal volumes goes as (t_spacing / s_spacing)^3.
    for (t_spacing, s_spacing, label) in [
        (0.02f32, 0.0043f32, "r = 100"),
        (0.02, 0.02, "r = 1"),
        (0.0043, 0.02, "r = 0.01"),
    ] {
        let text = morph("", BALL, t_spacing, s_spacing);
        let a = 200.0; // the preset's weights, summed, with room
        let r = stable(&text, a, 1.2);
        let w = r.app.world();
        let src = w.resource::<SourceControlParticles>().0.position.len();
        let tgt = w.resource::<TargetControlParticles>().0.position.len();
        assert!(src >= 1 && tgt >= 1, "{label}: {src} / {tgt}");
        // The morph converges: most of the fluid ends in the target ball.
        let frac = near_target(w, 0.07);
        assert!(
            frac > 0.6,
            "{label} ({src} / {tgt}): {frac} of the fluid reached the target"
        );
    }
}

#[test]
fn a_single_control_particle_pulls_the_fluid_over() {
    // Boxes smaller than the control spacing, centred on a lattice site ((k + 1/2) s):
    // one source and one target particle.
    let text = morph("", BALL, 0.045, 0.045)
        .replace(
            "source: (kind: Sphere(radius: 0.05), translation: (0.1, 0.1, 0.1))",
            "source: (kind: Box(half_extents: (0.03, 0.03, 0.03)), translation: (0.1125, 0.1125, 0.1125))",
        )
        .replace(
            "targets: [(kind: Sphere(radius: 0.05), translation: (0.28, 0.1, 0.1))]",
            "targets: [(kind: Box(half_extents: (0.03, 0.03, 0.03)), translation: (0.2925, 0.1125, 0.1125))]",
        );
    let r = stable(&text, 200.0, 2.0);
    let w = r.app.world();
    assert_eq!(w.resource::<SourceControlParticles>().0.position.len(), 1);
    assert_eq!(w.resource::<TargetControlParticles>().0.position.len(), 1);
    assert!(near_target(w, 0.09) > 0.5, "{}", near_target(w, 0.09));
}

#[test]
fn an_empty_target_shape_is_refused_naming_it() {
    let text = morph("", "kind: Sphere(radius: 0.001)", 0.02, 0.02);
    let s = FluidScene::from_ron_str(&text, "t.fluid.ron", &SimulationLimits::default());
    let err = match s {
        Err(e) => e.to_string(),
        Ok(s) => {
            let e = SimulationResources::from_scene(&s, &SimulationLimits::default())
                .expect_err("an empty target must be refused");
            e.to_string()
        }
    };
    assert!(err.contains("control.targets[0]"), "{err}");
}

#[test]
fn control_weights_at_zero_and_very_large_stay_stable() {
    let terms = [
        (
            "attraction",
            "attraction: On((weight: W, scaling: FillDensity(mu: 100.0)))",
        ),
        ("velocity correction", "velocity_correction: On(W)"),
        (
            "spring",
            "spring: On((strength: W, gamma: 6.0, delta: 600.0))",
        ),
        ("velocity constraint", "velocity_constraint: On(W)"),
        ("coarse scale", "coarse_scale: W"),
    ];
    for (name, term) in terms {
        // Stiff terms shorten the step (`ControlParams::time_step_limit`): the large
        // weights run 0.02 s only.
        for (w, t) in [(0.0f32, 0.3), (1e4, 0.02)] {
            let extra = format!("{},", term.replace('W', &format!("{w:.1}")));
            let text = morph(&extra, BALL, 0.02, 0.02);
            // The injected acceleration is bounded by the weights times speeds of order 1.
            let r = stable(&text, 200.0 + 2.0 * w, t);
            assert!(r.max_speed.is_finite(), "{name} = {w}");
        }
    }
}

#[test]
fn mover_and_sigmoid_extremes_stay_stable() {
    let cases = [
        (
            "tau tiny (TS = 1)",
            "mover: Geometric(time_constant: 0.000001, match_distance: 0.001),",
        ),
        (
            "tau huge",
            "mover: Geometric(time_constant: 1000000.0, match_distance: 0.001),",
        ),
        (
            "eps huge",
            "mover: Geometric(time_constant: 0.5, match_distance: 10.0),",
        ),
        (
            "eps tiny",
            "mover: Geometric(time_constant: 0.5, match_distance: 0.0000001),",
        ),
        (
            "eps = 0",
            "mover: Geometric(time_constant: 0.5, match_distance: 0.0),",
        ),
        (
            "mu tiny",
            "attraction: On((weight: 40.0, scaling: FillDensity(mu: 0.000001))),",
        ),
        (
            "sigmoid a step",
            "spring: On((strength: 20.0, gamma: 6000.0, delta: 600000.0)),",
        ),
    ];
    for (name, extra) in cases {
        let text = morph(extra, BALL, 0.02, 0.02);
        let mut r = Run::new(&scene(&text), 1e3);
        if let Some(why) = r.run(0.5, 100_000) {
            panic!("{name}: halted: {why}");
        }
    }
}

// ---------------------------------------------------------------- physics parameters

#[test]
fn stiff_and_soft_equations_of_state_and_gravity_extremes_stay_stable() {
    let cases = [
        (
            "soft WCSPH (c = 5 m/s, gamma 1)",
            "solver: Wcsph(stiffness_exponent: 1.0, speed_of_sound: 5.0),",
            9.81,
        ),
        (
            "stiff WCSPH (c = 200 m/s, gamma 7)",
            "solver: Wcsph(speed_of_sound: 200.0),",
            9.81,
        ),
        ("zero gravity", "gravity: (0, 0, 0),", 0.0),
        ("strong gravity (100 g)", "gravity: (0, -981.0, 0),", 981.0),
    ];
    for (name, extra, g) in cases {
        let text = block(0.02, 0.2, extra);
        let mut r = Run::new(&scene(&text), 0.0);
        if let Some(why) = r.run(0.2, 100_000) {
            panic!("{name}: halted: {why}");
        }
        if g == 0.0 {
            // Nothing moves a block at rest without gravity.
            assert!(r.max_speed < 0.05, "{name}: {}", r.max_speed);
        }
        let _ = g;
    }
}

#[test]
fn very_small_and_very_large_spacing_behave_alike() {
    // The same dam at 1 mm and at 10 m scale (spacing w / 10): the column falls the same
    // number of particle sizes per sqrt(w / g). Without wall friction: a kinematic
    // viscosity is not scale-free (with the default 3e-5 m^2/s the 1 mm column spreads to
    // 1.16 widths, the 10 m one to 1.60: the Reynolds number, not the numerics).
    let mut fronts = Vec::new();
    for w in [0.01f32, 100.0] {
        let text = block(w / 10.0, w, "boundary: (friction: 0.0),");
        let t = 0.5 * (w / 9.81).sqrt() as f64;
        let r = stable(&text, 0.0, t);
        let f = r.app.world().resource::<FluidParticles>();
        let front = f.position.iter().map(|p| p.x).fold(0.0f32, f32::max) / w;
        fronts.push(front);
    }
    assert!(
        fronts.iter().all(|&f| f > 1.0),
        "the columns spread: {fronts:?}"
    );
    assert!(
        (fronts[0] - fronts[1]).abs() < 0.15,
        "scale-free: {fronts:?}"
    );
}

// ---------------------------------------------------------------- geometry

fn mesh_dir() -> std::path::PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("extremes_meshes");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Loads a scene whose fluid is the mesh `obj` (written to a temporary folder).
fn mesh_fluid(name: &str, obj: &str, size: &str) -> Result<FluidScene, String> {
    let dir = mesh_dir();
    std::fs::write(dir.join(name), obj).unwrap();
    let text = format!(
        "(fluid: (spacing: 0.01, shapes: [(shape: (kind: Mesh(path: \"{name}\"{size}), translation: (0.15, 0.15, 0.15)))]),
          container: (min: (0, 0, 0), max: (0.3, 0.3, 0.3)))"
    );
    let file = dir.join("m.fluid.ron");
    let limits = SimulationLimits::default();
    let s = FluidScene::from_ron_str_in(&text, &file, &dir, &limits).map_err(|e| e.to_string())?;
    SimulationResources::build(&s)
        .map(|_| s.into_scene())
        .map_err(|e| e.to_string())
}

const CUBE: &str = "v -0.05 -0.05 -0.05\nv 0.05 -0.05 -0.05\nv 0.05 0.05 -0.05\nv -0.05 0.05 -0.05
v -0.05 -0.05 0.05\nv 0.05 -0.05 0.05\nv 0.05 0.05 0.05\nv -0.05 0.05 0.05
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

#[test]
fn degenerate_meshes_are_refused_or_filled_as_their_volume_says() {
    // Flat: a square of two triangles has no inside.
    let flat = "v 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\nf 1 2 3\nf 1 3 4\n";
    let e = mesh_fluid("flat.obj", flat, "").unwrap_err();
    assert!(e.contains("fluid.shapes[0]"), "{e}");
    // NaN and out-of-range indices: refused with the line.
    let e = mesh_fluid("nan.obj", &CUBE.replacen("v -0.05", "v NaN", 1), "").unwrap_err();
    assert!(e.contains("nan.obj:1") && e.contains("not finite"), "{e}");
    let e = mesh_fluid("idx.obj", &format!("{CUBE}f 1 2 99\n"), "").unwrap_err();
    assert!(
        e.contains("idx.obj:21") && e.contains("out of range"),
        "{e}"
    );
    // Inverted normals: the same particles as the right way round.
    let good = mesh_fluid("cube.obj", CUBE, "").unwrap();
    let flipped: String = CUBE
        .lines()
        .map(|l| match l.strip_prefix("f ") {
            Some(f) => {
                let v: Vec<&str> = f.split_whitespace().collect();
                format!("f {} {} {}\n", v[0], v[2], v[1])
            }
            None => format!("{l}\n"),
        })
        .collect();
    let inverted = mesh_fluid("inverted.obj", &flipped, "").unwrap();
    let count = |s: &FluidScene| {
        SimulationResources::from_scene(s, &SimulationLimits::default())
            .unwrap()
            .fluid
            .len()
    };
    assert_eq!(count(&good), count(&inverted));
    assert_eq!(count(&good), 1000, "a 0.1 m cube at 0.01 m spacing");
    // A hole (one face removed): the winding number still fills it within 5 %.
    let holed = CUBE.replace("f 5 6 7\n", "");
    let n = count(&mesh_fluid("holed.obj", &holed, "").unwrap());
    assert!((n as f32 - 1000.0).abs() < 50.0, "{n}");
    // Huge coordinates: fitted to a size they fill like the small cube.
    let huge: String = CUBE.replace("0.05", "5e30");
    let n = count(&mesh_fluid("huge.obj", &huge, ", size: 0.1").unwrap());
    assert!((n as f32 - 1000.0).abs() < 100.0, "{n}");
    // Unfitted, they are over any budget: refused with the numbers.
    let e = mesh_fluid("huge2.obj", &huge, "").unwrap_err();
    assert!(e.contains("fluid"), "{e}");
}

#[test]
fn a_shape_partly_outside_the_container_is_refused_naming_it() {
    // Not clipped silently: the user is told which shape and where it is.
    let text = "(fluid: (spacing: 0.01, shapes: [(shape: (kind: Box(half_extents: (0.05, 0.05, 0.05)), translation: (0.0, 0.15, 0.15)))]),
                 container: (min: (0, 0, 0), max: (0.3, 0.3, 0.3)))";
    let e = FluidScene::from_ron_str(text, "out.fluid.ron", &SimulationLimits::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("out.fluid.ron") && e.contains("fluid.shapes[0]"),
        "{e}"
    );
    assert!(e.contains("inside the container"), "{e}");
}

// ---------------------------------------------------------------- long runs

#[test]
fn a_morph_sequence_back_and_forth_for_thousands_of_steps_keeps_mass_and_shape() {
    // Ball -> ball beside it -> back -> ... : eight morphs, at least 4000 steps.
    let targets: Vec<String> = (0..8)
        .map(|k| {
            let x = if k % 2 == 0 { 0.28 } else { 0.1 };
            format!("(kind: Sphere(radius: 0.05), translation: ({x}, 0.1, 0.1))")
        })
        .collect();
    let text = morph("", BALL, 0.02, 0.02).replace(
        "targets: [(kind: Sphere(radius: 0.05), translation: (0.28, 0.1, 0.1))]",
        &format!("targets: [{}]", targets.join(", ")),
    );
    let s = scene(&text);
    let mut r = Run::new(&s, 200.0);
    // The mass the density field accounts for, `sum_i rho_i V` (`V = d^3`, the particle
    // volume at rest density), over the particles' mass: 1 for a body of fluid at rest
    // density throughout, lower where particles lack neighbours (a surface, a splash),
    // higher where the fluid is compressed. (The particles' own mass is conserved by
    // construction: the count and the ids are checked every step.) Measured: 0.887 after
    // the first step (the ball's surface layer has too few neighbours), 1.000 after the
    // eight morphs (the attraction gathers the surface layer to rest density, which the
    // solver's clamp at zero pressure does not resist; the interior stays at rest density).
    let field_mass = |w: &World| {
        let f = w.resource::<FluidParticles>();
        let p = w.resource::<FluidParams>();
        let seen =
            f.density.iter().map(|&rho| f64::from(rho)).sum::<f64>() * f64::from(p.spacing).powi(3);
        seen / (f64::from(p.particle_mass) * f.len() as f64)
    };
    let mut steps = 0u64;
    let mut density_ok = 0u64;
    // Targets reached: a morph that reaches its target starts the next one in the same
    // step, so each change of the current target is one reached, and the last counts once
    // it is finished.
    let mut started = 0usize;
    let mut current = 0usize;
    let mut start_field_mass = None;
    while steps < 4000 || r.clock().time < 8.0 {
        r.app.world_mut().run_schedule(FluidStep);
        if let Some(why) = r.clock().halted.clone() {
            panic!("halted after {steps} steps: {why}");
        }
        r.check();
        steps += 1;
        if r.stats().density_error_avg < 5.0 {
            density_ok += 1;
        }
        start_field_mass.get_or_insert_with(|| field_mass(r.app.world()));
        let now = r.app.world().resource::<MorphState>().current;
        if now != current {
            assert_eq!(now, current + 1, "a target was skipped");
            started += 1;
            current = now;
        }
        if steps > 20_000 {
            break;
        }
    }
    let w = r.app.world();
    let m = w.resource::<MorphState>();
    let reached = started + usize::from(m.finished);
    assert_eq!(
        (reached, m.current),
        (8, 7),
        "targets reached and the current one after {steps} steps ({:.2} s)",
        r.clock().time
    );
    let (m0, m1) = (start_field_mass.unwrap(), field_mass(w));
    eprintln!("density field mass over particle mass: {m0:.3} after one step, {m1:.3} at the end");
    assert!(
        m1 > 0.85 && m1 < 1.03,
        "the density field holds {m1:.3} of the mass at the end ({m0:.3} at the start): \
         scattered (< 0.85) or compressed (> 1.03)"
    );
    assert!(steps >= 4000, "{steps}");
    assert!(
        density_ok as f64 > 0.95 * steps as f64,
        "density error over 5 % too often"
    );
    // The fluid is still one ball somewhere on the track (not scattered).
    let f = w.resource::<FluidParticles>();
    let c = f.position.iter().copied().sum::<Vec3>() / r.n as f32;
    let spread = f.position.iter().filter(|p| p.distance(c) < 0.08).count() as f32 / r.n as f32;
    assert!(
        spread > 0.8,
        "{spread} of the fluid within 8 cm of its centre"
    );
}
