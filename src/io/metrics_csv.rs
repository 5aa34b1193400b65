//! The per-step metrics table, `metrics.csv`.

use crate::setup::{SimulationClock, StepStats};
use std::io::{self, Write};

/// Column names of `metrics.csv`, in order.
pub const HEADER: &str = "time,dt,particles,density_error_avg_percent,density_error_max_percent,\
pressure_iterations,pressure_error_percent,divergence_iterations,kinetic_energy,max_speed,\
cfl_violations,boundary_corrections";

/// Writes the header line.
pub fn write_header<W: Write>(w: &mut W) -> io::Result<()> {
    writeln!(w, "{HEADER}")
}

/// Writes one row for the step that just ended.
pub fn write_row<W: Write>(
    w: &mut W,
    clock: &SimulationClock,
    stats: &StepStats,
    particles: usize,
) -> io::Result<()> {
    writeln!(
        w,
        "{:.6},{:.6e},{},{:.5},{:.5},{},{:.5},{},{:.6e},{:.5},{},{}",
        clock.time,
        stats.dt,
        particles,
        stats.density_error_avg,
        stats.density_error_max,
        stats.pressure_iterations,
        stats.pressure_error,
        stats.divergence_iterations,
        stats.kinetic_energy,
        stats.max_speed,
        stats.cfl_violations,
        stats.boundary_corrections
    )
}
