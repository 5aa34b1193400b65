//! The `quality` shorthand: the measured settings of the trade-off study.

use super::SolverSpec;
use super::spec::{
    default_cfl, default_density_tolerance, default_divergence_tolerance, default_max_iterations,
    default_min_iterations,
};
use serde::{Deserialize, Serialize};

/// The recommended settings of the trade-off study (`cargo bench --bench tradeoff`; the
/// README lists their measured cost and error). Each sets the pressure solver (DFSPH in
/// all three: in the study WCSPH costs 7 to 8 times more per simulated second for a
/// larger density error) and the CFL factor; resolution stays the scene's
/// (`fluid.spacing`), since it decides what a scene can show.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Quality {
    /// DFSPH at 1 % density / 2 % divergence error, CFL 0.8.
    Preview,
    /// The defaults: DFSPH at 0.05 % / 0.1 %, CFL 0.4.
    Balanced,
    /// DFSPH at 0.01 % / 0.02 %, at most 200 iterations, CFL 0.3.
    Accurate,
}

impl Quality {
    /// All settings, fastest first.
    pub const ALL: [Quality; 3] = [Quality::Preview, Quality::Balanced, Quality::Accurate];

    /// The pressure solver this setting uses.
    pub fn solver(self) -> SolverSpec {
        let (density, divergence, max_iterations) = match self {
            Quality::Preview => (1.0, 2.0, default_max_iterations()),
            Quality::Balanced => (
                default_density_tolerance(),
                default_divergence_tolerance(),
                default_max_iterations(),
            ),
            Quality::Accurate => (0.01, 0.02, 200),
        };
        SolverSpec::Dfsph {
            max_density_error: density,
            max_divergence_error: divergence,
            min_iterations: default_min_iterations(),
            max_iterations,
            divergence_solve: true,
        }
    }

    /// The CFL factor this setting uses.
    pub fn cfl(self) -> f32 {
        match self {
            Quality::Preview => 0.8,
            Quality::Balanced => default_cfl(),
            Quality::Accurate => 0.3,
        }
    }
}
