//! Running a simulation to its end: the one run driver ([`Run`], [`run_until`]), measuring
//! a running world ([`measure`]), and the files a run writes ([`RunFiles`]).

mod driver;
mod files;
pub mod info;
pub mod metrics_csv;
#[cfg(feature = "surface")]
pub mod surfaces;

pub use driver::{Halted, Run, RunEvent, run_until, step};
pub use files::{OBSTACLE_FILES, OutputError, RunFiles};
pub use info::{RunFolderError, RunInfo};

/// The morph measures ([`crate::metrics::MorphMetrics`]) of a world that holds a control
/// scene (`None` without control).
pub fn measure(world: &bevy::prelude::World) -> Option<crate::metrics::MorphMetrics> {
    use crate::control::state::MorphState;
    use crate::particles::{
        BoundaryParticles, FluidParticles, SourceControlParticles, TargetControlParticles,
    };
    use crate::resources::{FluidNeighbours, FluidParams};
    let state = world.get_resource::<MorphState>()?;
    let params = world.resource::<FluidParams>();
    let fluid = world.resource::<FluidParticles>();
    let source = &world.resource::<SourceControlParticles>().0.position;
    let target = &world.resource::<TargetControlParticles>().0.position;
    let h = state.params.radius;
    let fluid_grid = crate::grid::NeighbourGrid::over(&fluid.position, h);
    let fill = crate::with_kernel!(params.kernel, h, |k| {
        crate::metrics::fill_ratio(
            &k,
            target,
            &fluid.position,
            &fluid_grid,
            params.particle_mass,
            params.rest_density,
            0.5,
        )
    });
    let mut all = source.clone();
    all.extend_from_slice(target);
    let leaked = crate::metrics::leaked(
        &fluid.position,
        &all,
        &crate::grid::NeighbourGrid::over(&all, h),
        h,
    );
    let nb = world.resource::<FluidNeighbours>();
    let b = world.resource::<BoundaryParticles>();
    let vort = crate::with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = crate::resources::sph_context(k, params, &fluid.position, nb, b);
        if nb.fluid.len() == fluid.len() {
            crate::metrics::mean_vorticity(&ctx, &fluid.velocity, &fluid.density)
        } else {
            0.0
        }
    });
    Some(crate::metrics::MorphMetrics {
        target: state.current,
        progress: state.progress,
        fill_ratio: fill,
        leaked,
        chamfer: crate::metrics::chamfer(&fluid.position, target, h),
        mean_vorticity: vort,
        detail_energy: crate::metrics::detail_energy(
            &fluid.position,
            &fluid.velocity,
            &fluid_grid,
            h,
        ),
    })
}
