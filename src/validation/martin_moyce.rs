//! Martin & Moyce (1952): a water column of width `a` and height `2a` collapses along +x
//! onto a dry floor. The surge front `Z = x / a` is measured against the dimensionless time
//! `T = t sqrt(2 g / a)` (case `n^2 = 2`). Data: `assets/validation/`.
//!
//! The experiment's time origin is not the simulation's: the column was released by
//! removing a restraint, which takes time, and over the first tabulated points the measured
//! front creeps (`dZ/dT` about 0.4 up to `T = 1.2`) where an instantly released inviscid
//! column accelerates at once. Both solvers here agree with each other there and converge
//! under refinement (a/24 and a/32 within 1 %) to a front about 19 % ahead at `T = 1.19`.
//! The comparison therefore reports two things: the raw error, and the error after fitting
//! one time offset `T0` in `[0, MAX_TIME_ORIGIN]` (the release delay), which is how the
//! curve's shape and speed are judged.

use crate::particles::FluidParticles;
use crate::resources::{FluidParams, SimulationClock};
use crate::scene::{FluidScene, SolverSpec};
use glam::Vec3;

const CSV: &str = include_str!("../../assets/validation/martin_moyce_1952_surge_front.csv");

/// The experiment: `(T, Z)` pairs in increasing `T`.
pub fn experiment() -> Vec<(f64, f64)> {
    CSV.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('T') && !l.trim().is_empty())
        .filter_map(|l| {
            let (t, z) = l.split_once(',')?;
            Some((t.trim().parse().ok()?, z.trim().parse().ok()?))
        })
        .collect()
}

/// How the column is simulated.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnSetup {
    /// Column width `a` (m).
    pub width: f32,
    /// Particles across the width: spacing `d = a / resolution`.
    pub resolution: u32,
    /// Particle layers across the tank (z): a slice of the 2-D experiment.
    pub depth_layers: u32,
    /// Pressure solver.
    pub solver: SolverSpec,
    /// Walls and wall friction (default: the scene default).
    pub boundary: crate::scene::BoundarySpec,
}

impl Default for ColumnSetup {
    fn default() -> Self {
        Self {
            width: 0.1,
            resolution: 24,
            depth_layers: 4,
            solver: SolverSpec::default(),
            boundary: crate::scene::BoundarySpec::default(),
        }
    }
}

impl ColumnSetup {
    /// The scene: column in the corner of a tank `6a` long and `2.5a` tall.
    pub fn scene(&self) -> FluidScene {
        let a = self.width;
        let d = a / self.resolution as f32;
        let depth = self.depth_layers as f32 * d;
        let mut scene = super::corner_block(
            "Martin & Moyce column",
            d,
            Vec3::new(a, 2.0 * a, depth),
            Vec3::new(6.0 * a, 2.5 * a, depth),
            &self.solver,
            0.01,
            0.002,
        );
        scene.time.duration = self.duration() as f32;
        scene.boundary = self.boundary.clone();
        scene
    }

    /// `T = t sqrt(2 g / a)` per second.
    pub fn time_scale(&self) -> f64 {
        (2.0 * 9.81 / self.width as f64).sqrt()
    }

    /// Simulated time that covers the tabulated range (s).
    pub fn duration(&self) -> f64 {
        3.4 / self.time_scale()
    }
}

/// Surge front (m): where the fluid touching the floor ends. The floor layer (centres below
/// `2 d`) is binned in `x` at the spacing; the front is the end of the first run of
/// occupied bins from the wall that has no gap wider than one bin, so droplets shot ahead
/// of the surge do not count.
pub fn surge_front(fluid: &FluidParticles, spacing: f32, bins: &mut Vec<u32>) -> f32 {
    bins.clear();
    for p in &fluid.position {
        if p.y < 2.0 * spacing && p.x >= 0.0 {
            let b = (p.x / spacing) as usize;
            if b >= bins.len() {
                bins.resize(b + 1, 0);
            }
            bins[b] += 1;
        }
    }
    let mut end = 0;
    for (b, &c) in bins.iter().enumerate() {
        if c > 0 {
            if b > end + 1 {
                break; // a gap of two or more bins
            }
            end = b + 1;
        }
    }
    end as f32 * spacing
}

/// One row of the comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Dimensionless time `T`.
    pub t: f64,
    /// Simulated front `Z`.
    pub simulated: f64,
    /// Measured front `Z`.
    pub measured: f64,
}

impl Comparison {
    /// `(simulated - measured) / measured`.
    pub fn relative_error(&self) -> f64 {
        (self.simulated - self.measured) / self.measured
    }
}

/// Linear interpolation in a `(T, Z)` series sorted by `T`.
pub fn interpolate(series: &[(f64, f64)], t: f64) -> f64 {
    let k = series
        .partition_point(|(ts, _)| *ts < t)
        .min(series.len() - 1);
    let (t0, z0) = series[k.saturating_sub(1)];
    let (t1, z1) = series[k];
    if t1 > t0 {
        z0 + (z1 - z0) * (t - t0) / (t1 - t0)
    } else {
        z1
    }
}

/// Largest release delay the fit may use (dimensionless; 0.5 is 27 ms at Martin & Moyce's
/// `a = 2.25 in`).
pub const MAX_TIME_ORIGIN: f64 = 0.5;

/// Compares `series` with the experiment after delaying the simulation by `t0`: the
/// simulated `Z` at experiment time `T` is the series at `T - t0`.
pub fn compare(series: &[(f64, f64)], t0: f64) -> Vec<Comparison> {
    experiment()
        .into_iter()
        .map(|(t, measured)| Comparison {
            t,
            simulated: interpolate(series, t - t0),
            measured,
        })
        .collect()
}

/// Largest `|relative error|` of a comparison.
pub fn worst(rows: &[Comparison]) -> f64 {
    rows.iter()
        .map(|r| r.relative_error().abs())
        .fold(0.0, f64::max)
}

/// The time offset in `[0, MAX_TIME_ORIGIN]` (steps of 0.01) that minimises the worst
/// relative error, and that error.
pub fn fit_time_origin(series: &[(f64, f64)]) -> (f64, f64) {
    let mut best = (0.0, f64::INFINITY);
    let steps = (MAX_TIME_ORIGIN * 100.0).round() as u32;
    for k in 0..=steps {
        let t0 = k as f64 * 0.01;
        let w = worst(&compare(series, t0));
        if w < best.1 {
            best = (t0, w);
        }
    }
    best
}

/// Result of a validation run.
#[derive(Debug, Clone)]
pub struct SurgeRun {
    /// `(T, Z)` after every step.
    pub series: Vec<(f64, f64)>,
    /// Simulated against measured at the experiment's times, same time origin.
    pub rows: Vec<Comparison>,
    /// The fitted release delay `T0` (see [`fit_time_origin`]).
    pub time_origin: f64,
    /// Simulated (delayed by `time_origin`) against measured.
    pub fitted_rows: Vec<Comparison>,
    /// Fluid particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Particles the position guard put back (0: the walls held by themselves).
    pub corrections: u64,
    /// The closest any particle came to a container wall, in spacings.
    pub closest_wall: f32,
}

impl SurgeRun {
    /// Largest `|relative error|` over the tabulated range, same time origin.
    pub fn worst(&self) -> f64 {
        worst(&self.rows)
    }

    /// Largest `|relative error|` from `T = t0` on, same time origin.
    pub fn worst_from(&self, t0: f64) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.t >= t0)
            .map(|r| r.relative_error().abs())
            .fold(0.0, f64::max)
    }

    /// Largest `|relative error|` over the tabulated range after the fitted delay.
    pub fn worst_fitted(&self) -> f64 {
        worst(&self.fitted_rows)
    }

    /// Front speed `dZ/dT` between `T = t0` and `T = t1`: `(simulated, measured)`.
    pub fn speed(&self, t0: f64, t1: f64) -> (f64, f64) {
        let e = experiment();
        let s = |f: &dyn Fn(f64) -> f64| (f(t1) - f(t0)) / (t1 - t0);
        (
            s(&|t| interpolate(&self.series, t)),
            s(&|t| interpolate(&e, t)),
        )
    }
}

/// Runs the column and compares its surge front with the experiment. `each` sees the world
/// after every step (for invariant checks).
pub fn run(setup: &ColumnSetup, each: impl FnMut(&bevy::prelude::World)) -> SurgeRun {
    run_scene(setup, &setup.scene(), each)
}

/// Like [`run`], on `scene`: the column of `setup` with other dials changed (time step,
/// kernel, ...). The width and the time scale come from `setup`.
pub fn run_scene(
    setup: &ColumnSetup,
    scene: &FluidScene,
    mut each: impl FnMut(&bevy::prelude::World),
) -> SurgeRun {
    let (mut app, particles) = super::app_for(scene);
    let scale = setup.time_scale();
    let mut series = Vec::new();
    let mut bins = Vec::new();
    let (min, max) = (scene.container.min, scene.container.max);
    let mut closest = f32::MAX;
    super::run_until(&mut app, setup.duration(), |w| {
        let d = w.resource::<FluidParams>().spacing;
        let t = w.resource::<SimulationClock>().time;
        let fluid = w.resource::<FluidParticles>();
        for x in &fluid.position {
            closest = closest.min((*x - min).min_element().min((max - *x).min_element()) / d);
        }
        let z = surge_front(fluid, d, &mut bins) / setup.width;
        series.push((t * scale, z as f64));
        each(w);
    });
    let rows = compare(&series, 0.0);
    let (time_origin, _) = fit_time_origin(&series);
    let fitted_rows = compare(&series, time_origin);
    SurgeRun {
        series,
        rows,
        time_origin,
        fitted_rows,
        particles,
        steps: app.world().resource::<SimulationClock>().steps,
        corrections: app
            .world()
            .resource::<crate::resources::StepStats>()
            .boundary_corrections,
        closest_wall: closest,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn experiment_table_is_complete_and_increasing() {
        let e = experiment();
        assert_eq!(e.len(), 15);
        assert!(e.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1));
    }

    #[test]
    fn time_origin_fit_recovers_a_known_delay() {
        // The experiment itself, advanced by 0.2: the fit must find 0.2 and no error.
        let series: Vec<(f64, f64)> = experiment()
            .iter()
            .map(|&(t, z)| (t - 0.2, z))
            .chain([(10.0, 10.0)])
            .collect();
        let (t0, w) = fit_time_origin(&series);
        assert!((t0 - 0.2).abs() < 1e-9, "{t0}");
        assert!(w < 1e-9, "{w}");
        assert!(worst(&compare(&series, 0.0)) > 0.05);
    }

    #[test]
    fn front_ignores_droplets_ahead_of_the_surge() {
        let d = 0.01;
        let mut xs: Vec<Vec3> = (0..10)
            .map(|i| Vec3::new((i as f32 + 0.5) * d, 0.5 * d, 0.0))
            .collect();
        xs.push(Vec3::new(0.5, 0.5 * d, 0.0)); // a droplet far ahead
        xs.push(Vec3::new(0.8, 0.3, 0.0)); // spray above the floor
        let f = FluidParticles::from_positions(xs.clone(), vec![Vec3::ZERO; xs.len()]);
        let front = surge_front(&f, d, &mut Vec::new());
        assert!((front - 0.1).abs() < 1e-6, "{front}");
    }
}
