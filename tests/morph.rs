//! The paper's method end to end on the quick morph (a ball of water becomes a torus):
//! the fluid ends in the target, the paper's Fig. 7 and Fig. 8 claims hold (each term
//! switched off alone, `validation::ablation`), morphs hold under gravity, sequences and
//! run-time requests work, and control errors name their field.

mod common;
use bevy::prelude::*;
use bevy_fluid_morph::messages::{MorphFinished, MorphStarted, MorphTo};
use bevy_fluid_morph::metrics::MorphMetrics;
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::run::measure;
use bevy_fluid_morph::validation::ablation::{MorphRun, Variant, run_morph, with_gravity};
use common::*;

const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/morph_quick.fluid.ron");

fn quick() -> FluidScene {
    FluidScene::load(QUICK, &SimulationLimits::default())
        .unwrap()
        .into_scene()
}

/// Runs `scene` for `t` seconds; returns the final metrics and the app.
fn run(scene: &FluidScene, t: f64) -> (MorphMetrics, App) {
    let mut app = app_with(scene);
    let n = app.world().resource::<FluidParticles>().len();
    run_until(&mut app, t, |_| {});
    assert_invariants(app.world(), n);
    (measure(app.world()).unwrap(), app)
}

#[test]
fn ball_becomes_a_torus() {
    let s = quick();
    // 2 s of the paper's mover and the default ease-in's delay (half the ease, the ramp's
    // integral).
    let t = 2.0 + 0.5 * f64::from(bevy_fluid_morph::morph::mover::DEFAULT_EASE_IN);
    let (m, app) = run(&s, t);
    eprintln!("FengLiu2018 after {t} s: {m:?}");
    assert!(m.progress > 0.98, "progress {}", m.progress);
    assert!(m.fill_ratio > 0.7, "fill ratio {}", m.fill_ratio);
    // Fluid within a quarter of a control spacing of the target on average.
    assert!(m.chamfer < 0.25 * 0.02, "chamfer {} m", m.chamfer);
    assert_eq!(m.leaked, 0);
    let w = app.world();
    assert_eq!(w.resource::<Messages<MorphFinished>>().len(), 1);
    // Control particle counts follow the shapes' volumes at the control spacing.
    let src = w.resource::<SourceControlParticles>().0.position.len() as f64;
    let tgt = w.resource::<TargetControlParticles>().0.position.len() as f64;
    let ball = 4.0 / 3.0 * std::f64::consts::PI * 0.08f64.powi(3) / 8e-6;
    let torus = 2.0 * std::f64::consts::PI.powi(2) * 0.09 * 0.04f64.powi(2) / 8e-6;
    assert!(
        (src / ball - 1.0).abs() < 0.1 && (tgt / torus - 1.0).abs() < 0.1,
        "{src} {tgt}"
    );
}

fn paper(name: &str) -> FluidScene {
    let path = format!(
        "{}/scenes/paper/{name}.fluid.ron",
        env!("CARGO_MANIFEST_DIR")
    );
    FluidScene::load(&path, &SimulationLimits::default())
        .unwrap()
        .into_scene()
}

/// Fig. 7 (quick variant): a ball of water becomes a bunny of the same volume with 1.75
/// target control particles per source. With energy transfer the unfilled part of the
/// target is at most half of what it is without, and the fluid lies closer to the target.
#[test]
fn energy_transfer_fills_the_target_better() {
    let with = run(&paper("fig7_transfer_quick"), 2.5).0;
    let without = run(&paper("fig7_no_transfer_quick"), 2.5).0;
    eprintln!(
        "Fig. 7 quick: fill with transfer {:.3}, without {:.3}; Chamfer {:.4} / {:.4} m",
        with.fill_ratio, without.fill_ratio, with.chamfer, without.chamfer
    );
    assert!(
        1.0 - with.fill_ratio <= 0.5 * (1.0 - without.fill_ratio),
        "unfilled {:.3} with transfer against {:.3} without",
        1.0 - with.fill_ratio,
        1.0 - without.fill_ratio
    );
    assert!(with.chamfer < without.chamfer);
}

/// Runs the quick paper scene `name` changed by `variant` (under gravity `g` m/s^2) for
/// `t` seconds.
fn ablated(name: &str, variant: Variant, g: f32, t: f64) -> MorphRun {
    let s = variant.scene(&with_gravity(&paper(name), g)).unwrap();
    let r = run_morph(&s, t, 24.0).unwrap();
    eprintln!(
        "{name}, {}, g {g}: fill {:.3}, leaked {} (worst {}), Chamfer {:.1} mm, detail {:.2} mJ/kg, peak {:.2} m/s",
        variant.label(),
        r.end.fill_ratio,
        r.end.leaked,
        r.leaked_worst,
        r.end.chamfer * 1e3,
        r.detail_mean * 1e3,
        r.peak_speed
    );
    r
}

/// Fig. 8 (quick variant), one term at a time: the spring is what stops the leaks; the
/// velocity constraint only lowers the worst of them; the fill-density scaling (eq. 8)
/// fills the target better than Thürey's `a_i`. Each claim compares two runs that differ
/// in that one thing.
#[test]
fn fig8_each_term_does_what_the_ablation_says() {
    let fig8 = |v| ablated("fig8_constraint_quick", v, 0.0, 2.5);
    let full = fig8(Variant::Full);
    let no_spring = fig8(Variant::NoSpring);
    let no_vc = fig8(Variant::NoVelocityConstraint);
    let thuerey_a = fig8(Variant::ThuereyScaling);
    // Measured: 0 against 141 leaked at the end, Chamfer 4.4 against 9.0 mm.
    assert_eq!(full.end.leaked, 0);
    assert!(
        no_spring.end.leaked >= 50,
        "without the spring: {}",
        no_spring.end.leaked
    );
    assert!(full.end.chamfer < 0.7 * no_spring.end.chamfer);
    // Measured: the worst frame 42 against 62 leaked, the end the same (0, 0).
    assert_eq!(no_vc.end.leaked, 0);
    assert!(
        (full.leaked_worst as f64) <= 0.8 * no_vc.leaked_worst as f64,
        "worst leak {} with, {} without the velocity constraint",
        full.leaked_worst,
        no_vc.leaked_worst
    );
    assert!((full.end.fill_ratio - no_vc.end.fill_ratio).abs() < 0.03);
    // Measured: fill 0.908 against 0.689, Chamfer 4.4 against 9.4 mm.
    assert!(full.end.fill_ratio > thuerey_a.end.fill_ratio + 0.1);
    assert!(full.end.chamfer < 0.7 * thuerey_a.end.chamfer);
}

/// Under gravity the default preset reaches the target of the quick scene `name` and stays
/// there until `t` (1.5 s after it reached it): fill at least 0.9, under 1 % of the fluid
/// leaked, Chamfer within 1.5x of the same morph without gravity. Returns the run under
/// gravity and the fluid particle count.
fn holds_under_gravity(name: &str, t: f64) -> (MorphRun, usize) {
    let free = ablated(name, Variant::Full, 0.0, t);
    let full = ablated(name, Variant::Full, 9.81, t);
    let n = app_with(&paper(name))
        .world()
        .resource::<FluidParticles>()
        .len();
    assert!(
        full.reached_at.is_some_and(|r| r < t - 1.4),
        "{name}: reached at {:?}",
        full.reached_at
    );
    assert!(
        full.end.fill_ratio >= 0.9,
        "{name}: fill {}",
        full.end.fill_ratio
    );
    assert!(
        full.end.leaked * 100 < n,
        "{name}: {} of {n} leaked",
        full.end.leaked
    );
    assert!(full.end.chamfer <= 1.5 * free.end.chamfer, "{name}");
    (full, n)
}

/// Fig. 8 (quick variant) holds under gravity ([`holds_under_gravity`]), and the gravity
/// hold and the spring's reach are what make it (each switched off alone).
#[test]
fn fig8_holds_its_shape_under_gravity() {
    let (full, n) = holds_under_gravity("fig8_constraint_quick", 3.5);
    // Measured at 3.5 s: without the hold the shape sags (fill 0.571 against 0.918);
    // with the spring only within 2 H, 554 particles stay on the floor.
    let fig8 = |v| ablated("fig8_constraint_quick", v, 9.81, 3.5);
    let no_hold = fig8(Variant::NoGravityHold);
    assert!(no_hold.end.fill_ratio < full.end.fill_ratio - 0.2);
    let local = fig8(Variant::LocalSpring);
    assert!(
        local.end.leaked * 100 >= n,
        "{} of {n} leaked",
        local.end.leaked
    );
}

/// Fig. 7 (quick variant) holds under gravity ([`holds_under_gravity`]).
#[test]
fn fig7_holds_its_shape_under_gravity() {
    holds_under_gravity("fig7_transfer_quick", 3.5);
}

/// Fig. 7 (quick variant): what the paper's mover and correspondence buy, and the detail
/// the methods keep.
///
/// - The geometric mover starts fast (its peak speed is higher than the constant-speed
///   mover's, its worst leak no lower) and both end in the same place: the overshoot the
///   paper attributes to a constant speed does not show in fill or Chamfer.
/// - Without the transfer (the case eq. 4 is for: only the source control particles
///   act), eq. 4 clusters and one-to-one matching fill the target alike.
/// - FengLiu2018 fills best and keeps the most small-scale motion (the detail energy):
///   more than twice Thürey 2009's, more than Madill & Mould's (preset against preset).
#[test]
fn fig7_mover_correspondence_and_detail() {
    let fig7 = |v| ablated("fig7_transfer_quick", v, 0.0, 2.5);
    let full = fig7(Variant::Full);
    // Measured: peak 3.03 against 2.47 m/s, worst leak 375 against 2, fill 0.977 /
    // 0.983, Chamfer 4.8 / 4.8 mm.
    let constant = fig7(Variant::ConstantSpeedMover);
    assert!(full.peak_speed > 1.15 * constant.peak_speed);
    assert!(full.leaked_worst >= constant.leaked_worst);
    assert!((full.end.fill_ratio - constant.end.fill_ratio).abs() < 0.02);
    assert!((full.end.chamfer / constant.end.chamfer - 1.0).abs() < 0.1);
    // Measured: fill 0.923 (clusters) against 0.947 (one-to-one), Chamfer 8.1 / 8.9 mm.
    let clusters = fig7(Variant::NoTransfer);
    let one_to_one = fig7(Variant::OneToOneNoTransfer);
    assert!((clusters.end.fill_ratio - one_to_one.end.fill_ratio).abs() < 0.05);
    // Measured: fill 0.977 / 0.812 / 0.839, detail 10.9 / 0.78 / 3.3 mJ/kg.
    let thuerey = fig7(Variant::Thuerey2009);
    let madill = fig7(Variant::MadillMould2013);
    assert!(full.end.fill_ratio > thuerey.end.fill_ratio + 0.1);
    assert!(full.end.fill_ratio > madill.end.fill_ratio + 0.1);
    assert!(full.detail_mean > 2.0 * thuerey.detail_mean);
    assert!(full.detail_mean > madill.detail_mean);
}

#[test]
fn sequences_and_run_time_requests_morph_on() {
    let mut s = quick();
    // Back to a ball after the torus.
    let back = ShapeSpec {
        kind: ShapeKind::Sphere { radius: 0.08 },
        translation: Vec3::new(0.15, 0.2, 0.2),
        rotation_degrees: Vec3::ZERO,
        scale: 1.0,
    };
    s.control.as_mut().unwrap().targets.push(back);
    let mut app = app_with(&s);
    run_until(&mut app, 2.5, |_| {});
    let started: Vec<usize> = app
        .world()
        .resource::<Messages<MorphStarted>>()
        .iter_current_update_messages()
        .map(|m| m.target)
        .collect();
    assert!(
        started.contains(&1),
        "second morph did not start: {started:?}"
    );
    // A game asks for a box next.
    app.world_mut().write_message(MorphTo {
        shape: ShapeSpec {
            kind: ShapeKind::Box {
                half_extents: Vec3::splat(0.06),
            },
            translation: Vec3::new(0.3, 0.2, 0.2),
            rotation_degrees: Vec3::ZERO,
            scale: 1.0,
        },
        mesh: None,
    });
    run_until(&mut app, 6.0, |_| {});
    let m = measure(app.world()).unwrap();
    assert_eq!(m.target, 2, "the requested morph did not start");
    assert!(m.fill_ratio > 0.5 && m.progress > 0.9, "{m:?}");
}

/// Under gravity the quick morph holds its torus until `release_after` has passed since it
/// reached it; then the control lets go and the water falls, until a `MorphTo` takes hold
/// of it again (and lets go of it in its turn, 0.3 s after reaching its ball).
#[test]
fn released_water_falls_and_a_new_morph_takes_hold() {
    let mut s = quick();
    s.gravity = Vec3::new(0.0, -9.81, 0.0);
    s.control.as_mut().unwrap().release_after = Some(0.3);
    let mut app = app_with(&s);
    let height = |w: &World| {
        let f = w.resource::<FluidParticles>();
        f.position.iter().map(|p| p.y).sum::<f32>() / f.len() as f32
    };
    let state = |w: &World| {
        let m = w.resource::<bevy_fluid_morph::control::state::MorphState>();
        (m.finished_at, m.released)
    };
    // 2 s of the paper's mover and the default ease-in's delay.
    let t = 2.0 + 0.5 * f64::from(bevy_fluid_morph::morph::mover::DEFAULT_EASE_IN);
    run_until(&mut app, t, |_| {});
    let (reached, released) = state(app.world());
    let reached = reached.expect("the torus is reached within 2 s and the ease-in's delay");
    assert!(!released);
    let held = height(app.world());
    // The torus sits at y = 0.2: held there against gravity.
    assert!((held - 0.2).abs() < 0.02, "held at {held}");
    run_until(&mut app, f64::from(reached) + 0.6, |_| {});
    assert!(state(app.world()).1, "not released 0.6 s after reaching");
    let falling = height(app.world());
    assert!(
        falling < held - 0.05,
        "{held} -> {falling}: the water did not fall"
    );
    app.world_mut().write_message(MorphTo {
        shape: ShapeSpec {
            kind: ShapeKind::Sphere { radius: 0.08 },
            translation: Vec3::new(0.3, 0.2, 0.2),
            rotation_degrees: Vec3::ZERO,
            scale: 1.0,
        },
        mesh: None,
    });
    // The new morph (a ball beside the torus) pulls the dropped water back up: it was
    // the morph's own fluid when the first morph began.
    run_until(&mut app, f64::from(reached) + 2.6, |_| {});
    let m = measure(app.world()).unwrap();
    assert_eq!(m.target, 1);
    let n = app.world().resource::<FluidParticles>().len();
    // Measured: fill 1.0, 22 of 2,109 still on their way up as the ball is reached.
    assert!(m.fill_ratio > 0.8 && m.leaked * 50 < n, "{m:?}");
    assert!(
        (height(app.world()) - 0.2).abs() < 0.02,
        "the water is not back up"
    );
}

#[test]
fn control_errors_name_their_field() {
    let base = std::fs::read_to_string(QUICK).unwrap();
    let cases = [
        ("spacing: 0.02,", "spacing: -0.02,", "control.spacing"),
        (
            "preset: FengLiu2018,",
            "preset: FengLiu2018, attraction: On((weight: 1.0, scaling: FillDensity(mu: 0.0))),",
            "control.attraction.scaling.mu",
        ),
        (
            "translation: (0.42, 0.2, 0.2)",
            "translation: (0.58, 0.2, 0.2)",
            "control.targets[0]",
        ),
        (
            "preset: FengLiu2018,",
            "preset: FengLiu2018, finish_progress: 1.5,",
            "control.finish_progress",
        ),
        (
            "preset: FengLiu2018,",
            "preset: FengLiu2018, gravity_hold: On(-1.0),",
            "control.gravity_hold",
        ),
        (
            "preset: FengLiu2018,",
            "preset: FengLiu2018, release_after: inf,",
            "control.release_after",
        ),
        (
            "preset: FengLiu2018,",
            "preset: FengLiu2018, mover: Geometric(ease_in: -0.1),",
            "control.mover.ease_in",
        ),
    ];
    for (from, to, field) in cases {
        let text = base.replacen(from, to, 1);
        assert_ne!(text, base);
        let e = FluidScene::from_ron_str(&text, "bad.fluid.ron", &SimulationLimits::default())
            .unwrap_err();
        assert!(
            e.to_string().contains(&format!("`{field}`")),
            "`{e}` does not name `{field}`"
        );
    }
    let e = FluidScene::from_ron_str(
        &base.replacen("targets: [", "targets: [], old: [", 1),
        "bad.fluid.ron",
        &SimulationLimits::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("old"), "{e}");
}

/// Same morph scene twice, and on one or two threads: bit-identical fluid and control
/// particles.
#[cfg(feature = "parallel")]
#[test]
fn morph_is_deterministic_across_runs_and_threads() {
    use std::hash::{Hash, Hasher};
    let hash = |threads: usize| {
        on_threads(threads, || {
            let mut app = app_with(&quick());
            run_until(&mut app, 0.3, |_| {});
            let w = app.world();
            let mut h = std::collections::hash_map::DefaultHasher::new();
            let f = w.resource::<FluidParticles>();
            let c = &w.resource::<SourceControlParticles>().0;
            for p in f
                .position
                .iter()
                .chain(&f.velocity)
                .chain(&c.position)
                .chain(&c.velocity)
            {
                for x in p.to_array() {
                    x.to_bits().hash(&mut h);
                }
            }
            f.id.hash(&mut h);
            h.finish()
        })
    };
    let a = hash(2);
    assert_eq!(a, hash(2), "two runs differ");
    assert_eq!(a, hash(1), "one and two threads differ");
}

/// The quick morph with a two-target sequence (ball to torus and back to the ball):
/// measured at every frame of 24 a second, morph starts included, no fluid particle is
/// farther than `H` from every control particle, and both morphs finish.
#[test]
fn a_two_target_quick_morph_leaks_at_no_frame() {
    let mut s = quick();
    let c = s.control.as_mut().unwrap();
    let back = c.source.clone();
    c.targets.push(back);
    let mut app = app_with(&s);
    let n = app.world().resource::<FluidParticles>().len();
    let mut worst = (0, 0.0);
    let mut second_started = false;
    for f in 1..=(24 * 5) {
        let t = f as f64 / 24.0;
        run_until(&mut app, t, |_| {});
        let m = measure(app.world()).unwrap();
        if m.leaked > worst.0 {
            worst = (m.leaked, t);
        }
        second_started |= m.target == 1;
    }
    assert_invariants(app.world(), n);
    let m = measure(app.world()).unwrap();
    assert!(second_started, "the second morph never started");
    assert_eq!(worst.0, 0, "{} leaked at t = {:.3} s", worst.0, worst.1);
    assert!(m.progress > 0.98, "second morph's progress {}", m.progress);
    assert!(
        m.fill_ratio > 0.7,
        "back in the ball: fill ratio {}",
        m.fill_ratio
    );
}

/// The mover's ease-in (issue 19): the paper's mover starts at full speed and a fast morph's
/// control particles outrun the fluid, leaving the back of the body beyond every control
/// particle's reach for the first frames of each morph; ramped in over
/// `DEFAULT_EASE_IN`, the starts keep every particle within reach. The same two-target quick
/// morph with `tau = 0.25 s`, ease-in off against the default, nothing else changed; the
/// frames of the first 0.2 s of each morph are compared.
#[test]
fn the_ease_in_keeps_the_fluid_within_reach_at_each_morph_start() {
    use bevy_fluid_morph::control::state::MorphState;
    use bevy_fluid_morph::morph::mover::{DEFAULT_EASE_IN, MoverSpec};
    let start_leaks = |ease_in: f32| {
        let mut s = quick();
        let c = s.control.as_mut().unwrap();
        let back = c.source.clone();
        c.targets.push(back);
        c.mover = Some(MoverSpec::Geometric {
            time_constant: 0.25,
            match_distance: 0.001,
            ease_in,
        });
        let mut app = app_with(&s);
        let mut worst = 0;
        let mut starts = [false; 2];
        for f in 1..=(24 * 3) {
            run_until(&mut app, f as f64 / 24.0, |_| {});
            let w = app.world();
            let st = w.resource::<MorphState>();
            if st.time < 0.2 {
                starts[st.current.min(1)] = true;
                worst = worst.max(measure(w).unwrap().leaked);
            }
        }
        assert_eq!(starts, [true, true], "frames in both morph starts");
        worst
    };
    let paper = start_leaks(0.0);
    let eased = start_leaks(DEFAULT_EASE_IN);
    // Measured: 46 at the worst start frame without the ease-in, 0 with it.
    assert!(
        paper >= 10,
        "the paper's mover: {paper} leaked at a morph start"
    );
    assert_eq!(
        eased, 0,
        "with the ease-in: {eased} leaked at a morph start"
    );
}
