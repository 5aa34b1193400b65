//! Dam break against Martin & Moyce (1952): a column of width a and height 2a collapses;
//! the surge front Z = x / a against T = t sqrt(2 g / a) stays within 10 % of the
//! experiment over the tabulated range once the experiment's release delay is fitted (one
//! offset, bounded), within 25 % without the fit (within 10 % from T = 1.4 on for DFSPH,
//! the default), its late speed within 10 % of the experiment's, and the two solvers agree
//! with each other without any fit. See
//! `validation::martin_moyce`.

mod common;
use bevy_fluid_morph::scene::SolverSpec;
use bevy_fluid_morph::validation::martin_moyce::{
    ColumnSetup, MAX_TIME_ORIGIN, SurgeRun, interpolate, run,
};
use common::*;

fn surge(solver: &str) -> SurgeRun {
    let setup = ColumnSetup {
        resolution: 24,
        solver: ron::from_str::<SolverSpec>(solver).unwrap(),
        ..Default::default()
    };
    let n = setup.scene().fluid.blocks.len();
    assert_eq!(n, 1);
    let mut particles = None;
    let r = run(&setup, |w| {
        let f = w.resource::<bevy_fluid_morph::prelude::FluidParticles>();
        let count = *particles.get_or_insert(f.len());
        let steps = w
            .resource::<bevy_fluid_morph::prelude::SimulationClock>()
            .steps;
        if steps % 25 == 0 {
            assert_invariants(w, count);
        }
    });
    for (raw, fit) in r.rows.iter().zip(&r.fitted_rows) {
        eprintln!(
            "{solver}: T {:.2}  Z exp {:.3}  sim {:.3} ({:+.1} %)  delayed by {:.2}: {:.3} ({:+.1} %)",
            raw.t,
            raw.measured,
            raw.simulated,
            raw.relative_error() * 100.0,
            r.time_origin,
            fit.simulated,
            fit.relative_error() * 100.0
        );
    }
    r
}

/// The largest raw error (the simulation's own time origin, no fitted delay) a solver may
/// show over the whole table: the first steps of the collapse run ahead of the
/// experiment, whose gate took time to lift (12.8 % DFSPH, 18.6 % WCSPH at T = 0.84-1.19,
/// measured). A regression of the front speed cannot hide in the fitted delay.
const MAX_RAW_ERROR: f64 = 0.25;

/// Where the raw comparison is held to its bound: from T = 1.4 on (issue 17).
const LATE: f64 = 1.4;

/// `late_bound`: the largest raw error from T = 1.4 on; `speed_bound`: the largest relative
/// error of the established front's speed.
fn check(solver: &str, late_bound: f64, speed_bound: f64) -> SurgeRun {
    let r = surge(solver);
    assert!(
        r.worst() < MAX_RAW_ERROR,
        "{solver}: surge front off by {:.1} % without a fitted delay",
        r.worst() * 100.0
    );
    let late = r.worst_from(LATE);
    assert!(
        late < late_bound,
        "{solver}: surge front off by {:.1} % from T = {LATE} on, without a fitted delay",
        late * 100.0
    );
    assert!(
        r.worst_fitted() < 0.10,
        "{solver}: surge front off by {:.1} % even with the release delay fitted",
        r.worst_fitted() * 100.0
    );
    assert!(
        r.time_origin < MAX_TIME_ORIGIN - 0.05,
        "{solver}: the fit needs the largest allowed delay ({})",
        r.time_origin
    );
    // The established front against the experiment's speed (1.32; 1.45-1.47 without the
    // wall friction), and slower than the inviscid shallow-water limit dZ/dT = 2 (Ritter).
    let (vs, ve) = r.speed(1.98, 3.33);
    eprintln!("{solver}: dZ/dT over T 1.98-3.33: simulated {vs:.3}, experiment {ve:.3}");
    assert!(
        (vs / ve - 1.0).abs() < speed_bound && vs < 2.0,
        "surge speed {vs:.3} against {ve:.3}"
    );
    r
}

#[test]
fn dfsph_surge_front_matches_martin_moyce() {
    // Measured: 9.8 % at T = 1.43, under 10 % after (the front is binned at a / 24, 2.5 %
    // of Z there); speed 1.212 (-8.1 %): issue 17's bar, 10 % for both. (Before the
    // pressure solve took the walls at the moved position and bounded the worst
    // compression: 1.173, -11.1 %.)
    check("Dfsph()", 0.10, 0.10);
}

/// WCSPH meets its bounds, and the two solvers agree with each other within 7 % at every
/// tabulated time without any fitted delay (5.5 % at most, at T = 3.11, measured: the wall
/// friction slows WCSPH's late front more than DFSPH's; within 5 % without it): the
/// remaining gap to the experiment is not a solver artefact.
#[test]
fn wcsph_surge_front_matches_martin_moyce_and_dfsph() {
    // Measured: 7.3 % at most from T = 1.43 on; the late front is slow, 1.111 (-15.8 %;
    // the wall friction default was chosen on DFSPH, the default solver).
    let w = check("Wcsph()", 0.10, 0.18);
    let d = surge("Dfsph()");
    for row in &w.rows {
        let zd = interpolate(&d.series, row.t);
        let rel = (row.simulated - zd) / zd;
        assert!(
            rel.abs() < 0.07,
            "T {:.2}: WCSPH front {:.3}, DFSPH {zd:.3}",
            row.t,
            row.simulated
        );
    }
}
