//! Dam break against Martin & Moyce (1952): a column of width a and height 2a collapses;
//! the surge front Z = x / a against T = t sqrt(2 g / a) stays within 10 % of the
//! experiment over the tabulated range once the experiment's release delay is fitted (one
//! offset, bounded), within 25 % without the fit, and the two solvers agree with each
//! other without any fit. See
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
/// show: about 20 % today (the front runs ahead of the experiment, whose floor has
/// friction; issue 17). A regression of the front speed cannot hide in the fitted delay.
const MAX_RAW_ERROR: f64 = 0.25;

fn check(solver: &str) -> SurgeRun {
    let r = surge(solver);
    assert!(
        r.worst() < MAX_RAW_ERROR,
        "{solver}: surge front off by {:.1} % without a fitted delay",
        r.worst() * 100.0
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
    // The established front is slower than the inviscid shallow-water limit dZ/dT = 2
    // (Ritter) and faster than the experiment's (1.32), whose floor has friction.
    let (vs, ve) = r.speed(1.98, 3.33);
    eprintln!("{solver}: dZ/dT over T 1.98-3.33: simulated {vs:.3}, experiment {ve:.3}");
    assert!(vs > ve && vs < 2.0, "surge speed {vs:.3} against {ve:.3}");
    r
}

#[test]
fn dfsph_surge_front_matches_martin_moyce() {
    check("Dfsph()");
}

/// WCSPH meets the same bounds, and the two solvers agree with each other within 5 % at
/// every tabulated time without any fitted delay: the remaining gap to the experiment is
/// not a solver artefact.
#[test]
fn wcsph_surge_front_matches_martin_moyce_and_dfsph() {
    let w = check("Wcsph()");
    let d = surge("Dfsph()");
    for row in &w.rows {
        let zd = interpolate(&d.series, row.t);
        let rel = (row.simulated - zd) / zd;
        assert!(
            rel.abs() < 0.05,
            "T {:.2}: WCSPH front {:.3}, DFSPH {zd:.3}",
            row.t,
            row.simulated
        );
    }
}
