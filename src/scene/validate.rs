//! Scene validation: every value checked, every count estimated before allocation.

use super::*;
use crate::check::{FieldError, finite, finite3, non_negative, positive};
use crate::grid::NeighbourGrid;
use crate::sampling::{box_surface_count, lattice_count, sphere_surface_count, surface_intervals};

/// Budgets a scene must fit in. A scene over budget is refused before anything is
/// allocated. Hosts set them with [`crate::FluidMorphPlugin::with_limits`], the CLI with
/// `--max-particles`.
#[derive(Debug, Clone, Copy, PartialEq, bevy::prelude::Resource)]
pub struct SimulationLimits {
    /// Most fluid particles, and separately most boundary particles (default 4,000,000).
    pub max_particles: u64,
    /// Most cells of the neighbour grid (default 50,000,000, about 200 MB of cell table).
    pub max_grid_cells: u64,
    /// Largest mesh file a scene may name (bytes, default 512 MiB); a larger one is
    /// refused before it is read.
    pub max_mesh_bytes: u64,
    /// Most heap a simulation may hold, as estimated from the scene before anything is
    /// allocated ([`SceneCounts::estimated_bytes`]; default 8 GiB).
    pub max_memory_bytes: u64,
}

impl Default for SimulationLimits {
    fn default() -> Self {
        Self {
            max_particles: 4_000_000,
            max_grid_cells: 50_000_000,
            max_mesh_bytes: 512 << 20,
            max_memory_bytes: 8 << 30,
        }
    }
}

/// A scene that passed validation against a budget ([`FluidScene::validate`]), with the
/// counts it was validated to and the budget: what a simulation is built from
/// ([`crate::resources::SimulationResources::build`], which does not check again). It is made
/// only by validating, and it gives the scene out read only (`Deref`); to change it, take
/// it back with [`ValidatedScene::into_scene`] and validate again.
///
/// It is also the Bevy asset of a `*.fluid.ron` file ([`super::FluidSceneLoader`]): load
/// it with the `AssetServer` and insert [`crate::ActiveFluidScene`].
#[derive(bevy::asset::Asset, bevy::reflect::TypePath, Debug, Clone, PartialEq)]
pub struct ValidatedScene {
    scene: FluidScene,
    counts: SceneCounts,
    limits: SimulationLimits,
}

impl ValidatedScene {
    /// Validates `scene` against `limits`.
    pub fn new(scene: FluidScene, limits: &SimulationLimits) -> Result<Self, FieldError> {
        let counts = scene.validate(limits)?;
        Ok(Self {
            scene,
            counts,
            limits: *limits,
        })
    }

    /// What the scene will allocate.
    pub fn counts(&self) -> &SceneCounts {
        &self.counts
    }

    /// The budget it was validated against.
    pub fn limits(&self) -> &SimulationLimits {
        &self.limits
    }

    /// The scene, to change (it must be validated again to be built).
    pub fn into_scene(self) -> FluidScene {
        self.scene
    }
}

impl std::ops::Deref for ValidatedScene {
    type Target = FluidScene;
    fn deref(&self) -> &FluidScene {
        &self.scene
    }
}

/// Particle and cell counts a scene will allocate, computed from the scene alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneCounts {
    /// Fluid lattice sites over all blocks and shape bounding boxes (an upper bound: sites
    /// inside obstacles or outside a shape are dropped at setup).
    pub fluid: u64,
    /// Boundary particles of the container walls (0 with implicit walls).
    pub container_boundary: u64,
    /// Boundary particles of all obstacles (0 with implicit walls).
    pub obstacle_boundary: u64,
    /// Cells of the fluid neighbour grid.
    pub grid_cells: u64,
    /// Upper bound on the control particles of all control shapes (0 without control).
    pub control: u64,
    /// Heap the simulation will hold, estimated from the counts above (bytes; per particle
    /// and per expected neighbour pair of each solver and pair cache, 1.15-1.20x of what
    /// the dam break holds, `tests/scenes.rs`).
    pub estimated_bytes: u64,
}

/// Heap bytes a simulation holds, estimated before anything is allocated, per fluid
/// particle from its neighbour count in a full support ball (`P = 4/3 pi (h / d)^3`, 33.5
/// at `h = 2 d`): 48 for the particle arrays, 24 for the grid (its indices and its
/// cell-ordered x / y / z copy), `5 P + 8` for the fluid lists (with the buffers' growth),
/// 20 for the boundary lists, and for DFSPH 52 (with the per-particle sums of the pass
/// that fills the cache) plus the pair cache, each pair once (`Vector` 6.75 P, `Radial`
/// 2.25 P; and with `Vector` 2.25 P more for the kernel values kept for XSPH); 36 per
/// fluid particle and 76 per control particle for control; 32 per boundary particle; 8
/// per grid cell. The memory bench
/// (`cargo bench --bench dam_break -- memory`) measures the same parts; the test in
/// `tests/scenes.rs` holds the estimate between 1x and 2.5x of what is held.
pub fn estimate_bytes(
    scene: &FluidScene,
    fluid: u64,
    boundary: u64,
    control: u64,
    grid_cells: u64,
) -> u64 {
    let p = 4.0 / 3.0 * std::f64::consts::PI * (scene.fluid.support_factor as f64).powi(3);
    let mut per = 48.0 + 24.0 + 5.0 * p + 8.0 + 20.0;
    if let SolverSpec::Dfsph { .. } = scene.solver_in_force() {
        let cache = scene.performance.pair_cache;
        per += 53.0
            + match cache {
                crate::scene::PairCache::Vector => 6.75 * p,
                crate::scene::PairCache::Radial => 2.25 * p,
                crate::scene::PairCache::Off => 0.0,
            };
        // The kernel values kept for XSPH, 4 bytes a pair taken once.
        if matches!(scene.viscosity, crate::scene::ViscositySpec::Xsph { .. })
            && cache.keeps_kernel_values()
        {
            per += 2.25 * p;
        }
    }
    if control > 0 {
        per += 36.0;
    }
    let total = fluid as f64 * per
        + control as f64 * 76.0
        + boundary as f64 * 32.0
        + grid_cells as f64 * 8.0;
    total.min(u64::MAX as f64 / 2.0) as u64
}

fn ordered_box(field: &str, min: Vec3, max: Vec3) -> Result<(), FieldError> {
    finite3(&format!("{field}.min"), min)?;
    finite3(&format!("{field}.max"), max)?;
    if min.cmplt(max).all() {
        Ok(())
    } else {
        Err(FieldError::new(
            format!("{field}.max"),
            format!(
                "must be greater than `{field}.min` on every axis, got min ({}, {}, {}) and max ({}, {}, {})",
                min.x, min.y, min.z, max.x, max.y, max.z
            ),
        ))
    }
}

/// World bounds of a scene shape (its mesh must be loaded).
fn loaded_bounds(
    field: &str,
    shape: &ShapeSpec,
    meshes: &MeshLibrary,
) -> Result<(Vec3, Vec3), FieldError> {
    shape.world_bounds(meshes.of(shape)).ok_or_else(|| {
        FieldError::new(
            format!("{field}.kind.path"),
            "the mesh has not been loaded (build scenes with `FluidScene::load`, `from_ron_str` or the asset loader)",
        )
    })
}

/// World bounds of a scene shape, which must lie inside the container.
fn shape_bounds(
    field: &str,
    shape: &ShapeSpec,
    meshes: &MeshLibrary,
    (cmin, cmax): (Vec3, Vec3),
) -> Result<(Vec3, Vec3), FieldError> {
    let (lo, hi) = loaded_bounds(field, shape, meshes)?;
    if !(lo.cmpge(cmin).all() && hi.cmple(cmax).all()) {
        return Err(FieldError::new(
            field,
            format!(
                "must lie inside the container: its bounds are ({}, {}, {}) .. ({}, {}, {})",
                lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
            ),
        ));
    }
    Ok((lo, hi))
}

impl FluidScene {
    /// Checks every field and the budgets. Allocates nothing proportional to the scene.
    pub fn validate(&self, limits: &SimulationLimits) -> Result<SceneCounts, FieldError> {
        let f = &self.fluid;
        positive("fluid.spacing", f.spacing)?;
        positive("fluid.rest_density", f.rest_density)?;
        finite("fluid.support_factor", f.support_factor)?;
        if !(1.5..=4.0).contains(&f.support_factor) {
            return Err(FieldError::new(
                "fluid.support_factor",
                format!("must be between 1.5 and 4.0, got {}", f.support_factor),
            ));
        }
        let d = f.spacing;
        let h = self.support_radius();
        ordered_box("container", self.container.min, self.container.max)?;
        let cmin = self.container.min;
        let cmax = self.container.max;
        let mut fluid = 0u64;
        for (i, b) in f.blocks.iter().enumerate() {
            let field = format!("fluid.blocks[{i}]");
            ordered_box(&field, b.min, b.max)?;
            finite3(&format!("{field}.velocity"), b.velocity)?;
            if !(b.min.cmpge(cmin).all() && b.max.cmple(cmax).all()) {
                return Err(FieldError::new(
                    field,
                    "must lie inside the container".to_string(),
                ));
            }
            let e = b.max - b.min;
            let n = [
                lattice_count(e.x, d),
                lattice_count(e.y, d),
                lattice_count(e.z, d),
            ];
            if n.contains(&0) {
                return Err(FieldError::new(
                    field,
                    format!(
                        "is thinner than one particle spacing ({d} m) on some axis and would hold no particle"
                    ),
                ));
            }
            let c = (n[0] as f64) * (n[1] as f64) * (n[2] as f64);
            fluid = fluid.saturating_add(c.min(u64::MAX as f64 / 4.0) as u64);
        }
        for (i, fs) in f.shapes.iter().enumerate() {
            let field = format!("fluid.shapes[{i}]");
            finite3(&format!("{field}.velocity"), fs.velocity)?;
            fs.shape
                .check()
                .map_err(|e| e.within(&format!("{field}.shape")))?;
            let (lo, hi) = shape_bounds(
                &format!("{field}.shape"),
                &fs.shape,
                &self.meshes,
                (cmin, cmax),
            )
            .map_err(|e| {
                // A misplaced shape is reported at the shape entry itself.
                if e.field == format!("{field}.shape") {
                    FieldError::new(field.clone(), e.reason)
                } else {
                    e
                }
            })?;
            // Upper bound: the lattice sites of the bounding box.
            let e = hi - lo;
            let c = (lattice_count(e.x, d) as f64 + 1.0)
                * (lattice_count(e.y, d) as f64 + 1.0)
                * (lattice_count(e.z, d) as f64 + 1.0);
            fluid = fluid.saturating_add(c.min(u64::MAX as f64 / 4.0) as u64);
        }
        if fluid > limits.max_particles {
            return Err(FieldError::new(
                "fluid.spacing",
                format!(
                    "the fluid blocks and shapes at spacing {d} m need {fluid} particles, over the budget of {} (raise the spacing or the limit)",
                    limits.max_particles
                ),
            ));
        }
        let mut control = 0u64;
        if let Some(c) = &self.control {
            c.check().map_err(|e| e.within("control"))?;
            // The spacings and radius in force (the preset's defaults where the file is
            // silent): `ControlSpec::resolve` is their one source.
            let p = c.resolve();
            let named = std::iter::once(("control.source".to_string(), &c.source)).chain(
                c.targets
                    .iter()
                    .enumerate()
                    .map(|(i, t)| (format!("control.targets[{i}]"), t)),
            );
            for (field, shape) in named {
                let (lo, hi) = shape_bounds(&field, shape, &self.meshes, (cmin, cmax))?;
                let e = (hi - lo) / p.spacing.min(p.source_spacing);
                let sites = (e.x as f64 + 2.0) * (e.y as f64 + 2.0) * (e.z as f64 + 2.0);
                control = control.saturating_add(sites.min(u64::MAX as f64 / 4.0) as u64);
            }
            let radius = p.radius;
            let pad = Vec3::splat(radius.max(h));
            let cells = NeighbourGrid::cell_count(
                cmin - pad,
                cmax + pad,
                radius / crate::control::energy::SET_REACH as f32,
            );
            if cells > limits.max_grid_cells {
                return Err(FieldError::new(
                    "control.radius",
                    format!(
                        "a control grid over the container at radius {radius} m needs {cells} cells, over the budget of {}",
                        limits.max_grid_cells
                    ),
                ));
            }
            if control > limits.max_particles {
                return Err(FieldError::new(
                    "control.spacing",
                    format!(
                        "the control shapes at spacing {} m need up to {control} control particles, over the budget of {}",
                        c.spacing, limits.max_particles
                    ),
                ));
            }
        }
        let ce = cmax - cmin + Vec3::splat(d);
        let mut container_boundary = box_surface_count([
            surface_intervals(ce.x, d),
            surface_intervals(ce.y, d),
            surface_intervals(ce.z, d),
        ]);
        let mut obstacle_boundary = 0u64;
        let mut field_bytes = 0u64;
        for (i, o) in self.obstacles.iter().enumerate() {
            let field = format!("obstacles[{i}]");
            let c = match o {
                ObstacleSpec::Box {
                    center,
                    half_extents,
                } => {
                    finite3(&format!("{field}.center"), *center)?;
                    finite3(&format!("{field}.half_extents"), *half_extents)?;
                    if !half_extents.cmpgt(Vec3::ZERO).all() {
                        return Err(FieldError::new(
                            format!("{field}.half_extents"),
                            "must be positive on every axis",
                        ));
                    }
                    let e = *half_extents * 2.0;
                    box_surface_count([
                        surface_intervals(e.x, d),
                        surface_intervals(e.y, d),
                        surface_intervals(e.z, d),
                    ])
                }
                ObstacleSpec::Sphere { center, radius } => {
                    finite3(&format!("{field}.center"), *center)?;
                    positive(&format!("{field}.radius"), *radius)?;
                    sphere_surface_count(*radius, d)
                }
                ObstacleSpec::Shape { shape } => {
                    let shape_field = format!("{field}.shape");
                    shape.check().map_err(|e| e.within(&shape_field))?;
                    if self.boundary.method == crate::scene::BoundaryMethod::Akinci {
                        return Err(FieldError::new(
                            field,
                            "a shape obstacle needs the implicit walls (`boundary: (method: \
                             DensityMap)`); Akinci's boundary particles sample boxes and \
                             spheres only",
                        ));
                    }
                    let (lo, hi) = loaded_bounds(&shape_field, shape, &self.meshes)?;
                    let (cells, bytes) = crate::boundary::sdf_field::budget(
                        (lo, hi),
                        crate::boundary::sdf_field::cell_for(h),
                        crate::boundary::sdf_field::band_for(h),
                    );
                    if cells > limits.max_grid_cells {
                        return Err(FieldError::new(
                            field,
                            format!(
                                "its distance field at support radius {h} m spans {cells} cells, over the grid budget of {}",
                                limits.max_grid_cells
                            ),
                        ));
                    }
                    field_bytes = field_bytes.saturating_add(bytes);
                    0
                }
            };
            obstacle_boundary = obstacle_boundary.saturating_add(c);
        }
        non_negative("boundary.friction", self.boundary.friction)?;
        if self.boundary.method != crate::scene::BoundaryMethod::Akinci {
            // Implicit walls: no boundary particle.
            container_boundary = 0;
            obstacle_boundary = 0;
        }
        let boundary = container_boundary.saturating_add(obstacle_boundary);
        if boundary > limits.max_particles {
            return Err(FieldError::new(
                "fluid.spacing",
                format!(
                    "the container and obstacle walls at spacing {d} m need {boundary} boundary particles, over the budget of {}",
                    limits.max_particles
                ),
            ));
        }
        let grid_cells = NeighbourGrid::cell_count(cmin - Vec3::splat(h), cmax + Vec3::splat(h), h);
        if grid_cells > limits.max_grid_cells {
            return Err(FieldError::new(
                "container",
                format!(
                    "a neighbour grid over the container at support radius {h} m needs {grid_cells} cells, over the budget of {}",
                    limits.max_grid_cells
                ),
            ));
        }
        match &self.solver_in_force() {
            SolverSpec::Wcsph {
                stiffness_exponent,
                speed_of_sound,
            } => {
                positive("solver.stiffness_exponent", *stiffness_exponent)?;
                if let Some(c) = speed_of_sound {
                    positive("solver.speed_of_sound", *c)?;
                }
            }
            SolverSpec::Dfsph {
                max_density_error,
                max_divergence_error,
                min_iterations,
                max_iterations,
                ..
            } => {
                positive("solver.max_density_error", *max_density_error)?;
                positive("solver.max_divergence_error", *max_divergence_error)?;
                if *max_iterations == 0 {
                    return Err(FieldError::new(
                        "solver.max_iterations",
                        "must be at least 1",
                    ));
                }
                if min_iterations > max_iterations {
                    return Err(FieldError::new(
                        "solver.min_iterations",
                        format!(
                            "must not exceed `solver.max_iterations` ({max_iterations}), got {min_iterations}"
                        ),
                    ));
                }
            }
        }
        if let crate::scene::SolverIteration::Chebyshev { spectral_radius } =
            self.performance.solver_iteration
        {
            // NaN fails both comparisons, so it is rejected too.
            if !(spectral_radius > 0.0 && spectral_radius < 1.0) {
                return Err(FieldError::new(
                    "performance.solver_iteration.spectral_radius",
                    format!(
                        "must lie strictly between 0 and 1 (a spectral radius of a convergent \
                         iteration), got {spectral_radius}"
                    ),
                ));
            }
        }
        match &self.viscosity {
            ViscositySpec::None => {}
            ViscositySpec::Xsph { strength } => {
                non_negative("viscosity.strength", *strength)?;
                if *strength > 1.0 {
                    return Err(FieldError::new(
                        "viscosity.strength",
                        format!("must be at most 1 (XSPH averages velocities), got {strength}"),
                    ));
                }
            }
            ViscositySpec::Laminar {
                kinematic_viscosity,
            } => non_negative("viscosity.kinematic_viscosity", *kinematic_viscosity)?,
        }
        finite3("gravity", self.gravity)?;
        let t = &self.time;
        let cfl = self.cfl_in_force();
        positive("time.cfl", cfl)?;
        if cfl > 1.0 {
            return Err(FieldError::new(
                "time.cfl",
                format!("must be at most 1, got {cfl}"),
            ));
        }
        positive("time.dt_min", t.dt_min)?;
        positive("time.dt_max", t.dt_max)?;
        if t.dt_max < t.dt_min {
            return Err(FieldError::new(
                "time.dt_max",
                format!(
                    "must not be below `time.dt_min` ({}), got {}",
                    t.dt_min, t.dt_max
                ),
            ));
        }
        positive("time.duration", t.duration)?;
        positive("time.frame_rate", t.frame_rate)?;
        let estimated_bytes =
            estimate_bytes(self, fluid, boundary, control, grid_cells).saturating_add(field_bytes);
        if estimated_bytes > limits.max_memory_bytes {
            return Err(FieldError::new(
                "fluid.spacing",
                format!(
                    "the simulation would hold about {estimated_bytes} bytes ({fluid} fluid, \
                     {boundary} boundary and {control} control particles, {grid_cells} grid \
                     cells), over the memory budget of {} bytes (raise the spacing or \
                     SimulationLimits::max_memory_bytes)",
                    limits.max_memory_bytes
                ),
            ));
        }
        Ok(SceneCounts {
            fluid,
            container_boundary,
            obstacle_boundary,
            grid_cells,
            control,
            estimated_bytes,
        })
    }
}
