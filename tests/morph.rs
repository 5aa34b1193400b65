//! The paper's method end to end on the quick morph (a ball of water becomes a torus):
//! the fluid ends in the target, the paper's Fig. 7 and Fig. 8 claims hold, sequences and
//! run-time requests work, and control errors name their field.

mod common;
use bevy::prelude::*;
use bevy_fluid_morph::control::systems::{MorphFinished, MorphStarted, MorphTo};
use bevy_fluid_morph::metrics::{MorphMetrics, measure};
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::prelude::*;
use common::*;

const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/morph_quick.fluid.ron");

fn quick() -> FluidScene {
    FluidScene::load(QUICK, &SimulationLimits::default()).unwrap()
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
    let (m, app) = run(&s, 2.0);
    eprintln!("FengLiu2018 after 2 s: {m:?}");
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
    FluidScene::load(&path, &SimulationLimits::default()).unwrap()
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

/// Fig. 8 (quick variant): with the deforming constraint (spring, velocity constraint)
/// far fewer particles leak than under Thürey 2009's plain control.
#[test]
fn deforming_constraint_leaks_less_than_thuerey() {
    let ours = run(&paper("fig8_constraint_quick"), 2.5).0;
    let thuerey = run(&paper("fig8_thuerey_quick"), 2.5).0;
    eprintln!(
        "Fig. 8 quick: leaked FengLiu2018 {}, Thuerey2009 {}; fill {:.3} / {:.3}",
        ours.leaked, thuerey.leaked, ours.fill_ratio, thuerey.fill_ratio
    );
    assert!(
        thuerey.leaked >= 50,
        "the baseline should splash: {}",
        thuerey.leaked
    );
    assert!(
        ours.leaked * 10 < thuerey.leaked,
        "{} against {}",
        ours.leaked,
        thuerey.leaked
    );
    assert!(ours.fill_ratio > thuerey.fill_ratio);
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
