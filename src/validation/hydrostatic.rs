//! Hydrostatic tank: a block of fluid settles in a closed box; afterwards the density error
//! is small and the pressure grows linearly with depth, `p = rho_0 g (H - y)`.
//!
//! Measured after settling (`settle_time`) over a further `average_time`: the step-averaged
//! density error, the least-squares slope of layer-averaged pressure against depth (as a
//! multiple of `rho_0 g`), the rms deviation from `rho_0 g depth` (as a fraction of
//! `rho_0 g H`), the kinetic energy left and the wall corrections counted.

use crate::particles::FluidParticles;
use crate::resources::{FluidParams, FluidSettings, SimulationClock, StepStats};
use crate::scene::{FluidScene, SolverSpec};
use glam::Vec3;

/// The tank: `0.25 x 0.3 x 0.25` m of fluid in a `0.25 x 0.45 x 0.25` m box.
#[derive(Debug, Clone, PartialEq)]
pub struct TankSetup {
    /// Particle spacing (m).
    pub spacing: f32,
    /// Pressure solver.
    pub solver: SolverSpec,
    /// Settling time before measuring (s).
    pub settle_time: f64,
    /// Time averaged over after settling (s).
    pub average_time: f64,
}

impl Default for TankSetup {
    fn default() -> Self {
        Self {
            spacing: 0.025,
            solver: SolverSpec::default(),
            settle_time: 2.0,
            average_time: 0.25,
        }
    }
}

/// Footprint of the tank (m): `x` and `z` extent.
const WIDTH: f32 = 0.25;
/// Initial height of the fluid block (m).
const FILL: f32 = 0.3;

impl TankSetup {
    /// The scene (XSPH 0.05, CFL 0.4, `dt_max` 4 ms).
    pub fn scene(&self) -> FluidScene {
        super::corner_block(
            "hydrostatic tank",
            self.spacing,
            Vec3::new(WIDTH, FILL, WIDTH),
            Vec3::new(WIDTH, 0.45, WIDTH),
            &self.solver,
            0.05,
            0.004,
        )
    }
}

/// What a settled tank measures.
#[derive(Debug, Clone, PartialEq)]
pub struct Settled {
    /// Step-averaged density error over the averaging window (%).
    pub density_error: f32,
    /// `dp / d depth` of the bulk layers, in units of `rho_0 g`.
    pub pressure_slope_ratio: f32,
    /// Rms deviation of the bulk layer pressures from `rho_0 g depth`, in units of
    /// `rho_0 g H`.
    pub pressure_rms_error: f32,
    /// Layer-averaged `(depth, pressure)` of the bulk (more than `2 h` below the surface,
    /// more than `h` above the floor), deepest first.
    pub bulk_layers: Vec<(f32, f32)>,
    /// Kinetic energy at the end (J).
    pub kinetic_energy: f64,
    /// Wall corrections counted at the end.
    pub corrections: u64,
    /// Fluid particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
}

/// Settles `scene` (a tank built by [`TankSetup::scene`], possibly with other dials) and
/// measures it. `each` sees the world after every step (for invariant checks).
pub fn settle(
    setup: &TankSetup,
    scene: &FluidScene,
    mut each: impl FnMut(&bevy::prelude::World),
) -> Settled {
    let (mut app, n) = super::app_for(scene);
    super::run_until(&mut app, setup.settle_time, &mut each);
    let d = scene.fluid.spacing;
    // Free-surface height from the volume the particles stand for.
    let height = n as f32 * d * d * d / (WIDTH * WIDTH);
    let layers = (height / d).floor() as usize;
    let mut errs = Vec::new();
    let mut sum = vec![(0.0f32, 0.0f32, 0usize); layers];
    super::run_until(&mut app, setup.settle_time + setup.average_time, |w| {
        each(w);
        errs.push(w.resource::<StepStats>().density_error_avg);
        let f = w.resource::<FluidParticles>();
        for (x, pr) in f.position.iter().zip(&f.pressure) {
            let l = (x.y / d).floor() as usize;
            if l < layers {
                sum[l].0 += height - x.y;
                sum[l].1 += *pr;
                sum[l].2 += 1;
            }
        }
    });
    let w = app.world();
    let p = w.resource::<FluidParams>();
    let h = p.support_radius;
    let bulk: Vec<(f32, f32)> = sum
        .iter()
        .filter(|s| s.2 > 0)
        .map(|s| (s.0 / s.2 as f32, s.1 / s.2 as f32))
        .filter(|(depth, _)| *depth > 2.0 * h && *depth < height - h)
        .collect();
    let rho_g = p.rest_density * w.resource::<FluidSettings>().gravity.length();
    let (slope, rms) = if bulk.len() >= 2 {
        // Least-squares slope of p against depth, through the data's centroid.
        let m = bulk.len() as f32;
        let (sx, sy) = bulk.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        let (mx, my) = (sx / m, sy / m);
        let (sxy, sxx) = bulk.iter().fold((0.0, 0.0), |a, b| {
            (a.0 + (b.0 - mx) * (b.1 - my), a.1 + (b.0 - mx) * (b.0 - mx))
        });
        let rms = (bulk
            .iter()
            .map(|(depth, pr)| (pr - rho_g * depth).powi(2))
            .sum::<f32>()
            / m)
            .sqrt();
        (sxy / sxx / rho_g, rms / (rho_g * height))
    } else {
        (f32::NAN, f32::NAN)
    };
    let stats = w.resource::<StepStats>();
    Settled {
        density_error: errs.iter().sum::<f32>() / errs.len().max(1) as f32,
        pressure_slope_ratio: slope,
        pressure_rms_error: rms,
        bulk_layers: bulk,
        kinetic_energy: stats.kinetic_energy,
        corrections: stats.boundary_corrections,
        particles: n,
        steps: w.resource::<SimulationClock>().steps,
    }
}
