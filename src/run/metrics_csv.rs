//! The per-step metrics table, `metrics.csv`.

use crate::resources::{SimulationClock, StepStats};
use std::io::{self, Write};

/// Column names of `metrics.csv`, in order.
pub const HEADER: &str = "time,dt,particles,density_error_avg_percent,density_error_max_percent,\
pressure_iterations,pressure_error_percent,divergence_iterations,kinetic_energy,max_speed,\
cfl_violations,boundary_corrections,coincident_separated";

/// Extra columns of control scenes, filled on the last step of each output frame (the
/// other rows leave them empty): measuring them costs more than a step of small scenes.
pub const MORPH_HEADER: &str =
    "frame,morph_target,morph_progress,fill_ratio,leaked,chamfer,mean_vorticity,detail_energy";

/// Writes the header line (with the morph columns for control scenes).
pub fn write_header<W: Write>(w: &mut W, morph: bool) -> io::Result<()> {
    if morph {
        writeln!(w, "{HEADER},{MORPH_HEADER}")
    } else {
        writeln!(w, "{HEADER}")
    }
}

/// Ends a row of a control scene: the morph columns of frame `frame`, or empty ones.
pub fn write_morph_cells<W: Write>(
    w: &mut W,
    frame: Option<(u32, &crate::metrics::MorphMetrics)>,
) -> io::Result<()> {
    match frame {
        Some((f, m)) => writeln!(
            w,
            ",{f},{},{:.5},{:.5},{},{:.6e},{:.5},{:.6e}",
            m.target,
            m.progress,
            m.fill_ratio,
            m.leaked,
            m.chamfer,
            m.mean_vorticity,
            m.detail_energy
        ),
        None => writeln!(w, ",,,,,,,,"),
    }
}

/// Writes one row for the step that just ended (without the line end when `open`, so that
/// [`write_morph_cells`] can finish it).
pub fn write_row<W: Write>(
    w: &mut W,
    clock: &SimulationClock,
    stats: &StepStats,
    particles: usize,
    open: bool,
) -> io::Result<()> {
    write!(
        w,
        "{:.6},{:.6e},{},{:.5},{:.5},{},{:.5},{},{:.6e},{:.5},{},{},{}",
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
        stats.boundary_corrections,
        stats.coincident_separated
    )?;
    if !open {
        writeln!(w)?;
    }
    Ok(())
}
