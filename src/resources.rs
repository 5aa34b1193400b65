//! The simulation's runtime resources (constants, settings, clock, statistics, neighbour
//! data) and building them from a validated scene.

use crate::boundary::{
    DensityMap, Solid, akinci_scale, akinci_volumes, offset_box_surface, sample_box_surface,
    sample_sphere_surface, wall_offset,
};
use crate::density::lattice_mass;
use crate::grid::{NeighbourGrid, NeighbourLists, permute};
use crate::kernel::KernelKind;
use crate::particles::{
    BoundaryParticles, FluidParticles, SourceControlParticles, TargetControlParticles,
};
use crate::pressure::dfsph::DfsphState;
use crate::sampling::lattice_count;
use crate::scene::{
    BoundaryMethod, FieldError, FluidScene, ObstacleSpec, PerformanceSpec, SceneCounts,
    SimulationLimits, SolverSpec, ValidatedScene, ViscositySpec,
};

use crate::with_kernel;
use bevy::prelude::*;

/// The constants of a simulation, derived once from its scene when it is built (what
/// changes at run time is in [`FluidSettings`]).
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct FluidParams {
    /// Particle spacing `d` (m).
    pub spacing: f32,
    /// Support radius `h` (m).
    pub support_radius: f32,
    /// Rest density `rho_0` (kg/m^3).
    pub rest_density: f32,
    /// Mass per fluid particle (kg), see [`lattice_mass`].
    pub particle_mass: f32,
    /// Kernel.
    pub kernel: KernelKind,
    /// Container corners (m).
    pub container: (Vec3, Vec3),
    /// Obstacles as solids, for the position guard.
    pub solids: Vec<Solid>,
    /// Numerical sound speed for WCSPH (m/s); 0 for DFSPH.
    pub sound_speed: f32,
    /// The Tait stiffness `B` (Pa) and exponent of the implicit walls' contact force
    /// ([`crate::boundary::DensityMap::contact_excess`]): WCSPH's own; for DFSPH those
    /// WCSPH would take by default (`c = 10 sqrt(2 |g| H)`, `gamma = 7`).
    pub contact_eos: (f32, f32),
    /// Neighbour count below which DFSPH's divergence solve leaves a particle alone
    /// (60 % of a full neighbourhood).
    pub min_neighbours_divergence: usize,
    /// The scene's performance knobs (reordering, pair cache, solver iteration).
    pub performance: PerformanceSpec,
}

/// The settings a user may change while the simulation runs, in one place: the step's
/// systems read them every step, and the viewer panel, a host app or a test write them
/// (`ResMut<FluidSettings>`). Built from the scene's values; the morph control's live
/// settings are [`crate::control::state::MorphState::params`].
///
/// The solver's kind (DFSPH or WCSPH) and WCSPH's stiffness are fixed when the simulation
/// is built (they size its state); its tolerances and iteration cap act on the next step.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct FluidSettings {
    /// Pressure solver.
    pub solver: SolverSpec,
    /// Viscosity model.
    pub viscosity: ViscositySpec,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
    /// CFL factor `lambda` (see [`crate::scene::TimeSpec::cfl`]).
    pub cfl: f32,
    /// Smallest time step (s).
    pub dt_min: f32,
    /// Largest time step (s).
    pub dt_max: f32,
    /// Wall friction (m^2/s, [`crate::scene::BoundarySpec::friction`]).
    pub wall_friction: f32,
}

impl FluidSettings {
    /// The run-time settings of `scene`.
    pub fn of(scene: &FluidScene) -> Self {
        Self {
            solver: scene.solver_in_force(),
            viscosity: scene.viscosity.clone(),
            gravity: scene.gravity,
            cfl: scene.cfl_in_force(),
            dt_min: scene.time.dt_min,
            dt_max: scene.time.dt_max,
            wall_friction: scene.boundary.friction,
        }
    }

    /// Writes these settings back into `scene` (to save or rebuild what was edited live).
    pub fn write_into(&self, scene: &mut FluidScene) {
        scene.solver = Some(self.solver.clone());
        scene.viscosity = self.viscosity.clone();
        scene.gravity = self.gravity;
        scene.time.cfl = Some(self.cfl);
        scene.time.dt_min = self.dt_min;
        scene.time.dt_max = self.dt_max;
        scene.boundary.friction = self.wall_friction;
    }
}

/// The scene the running simulation was built from, as it was built (for a viewer's Reset
/// and Save, or a host that wants its name). No system reads it: the live values are
/// [`FluidSettings`], [`FluidParams`] and the control's `MorphState`.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct SimulationScene(pub FluidScene);

/// WCSPH constants (present only in WCSPH scenes).
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct WcsphParams {
    /// Tait stiffness `B = rho_0 c^2 / gamma` (Pa).
    pub stiffness: f32,
    /// Tait exponent `gamma`.
    pub gamma: f32,
}

/// The simulation clock.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct SimulationClock {
    /// Simulated time (s).
    pub time: f64,
    /// Step size of the last step (s); before the first step, the step to try first.
    pub dt: f32,
    /// Steps taken.
    pub steps: u64,
    /// If set, steps are shortened so that the clock lands exactly on this time and stops
    /// advancing past it (used to hit output frame times).
    pub stop_at: Option<f64>,
    /// While true the plugin runs no steps.
    pub paused: bool,
    /// Set when the simulation stopped itself: a step produced a non-finite value (the
    /// positions are then left at the last good step) or panicked. No stage runs while it
    /// is set; applying a scene again starts a fresh clock. The same text is sent as a
    /// [`crate::messages::FluidSimulationHalted`] message and logged as an error.
    pub halted: Option<String>,
}

impl SimulationClock {
    /// Stops the simulation for `reason` (see [`SimulationClock::halted`]): logs it as an
    /// error and returns the message to send.
    pub fn halt(&mut self, reason: String) -> crate::messages::FluidSimulationHalted {
        tracing::error!("simulation halted: {reason}");
        self.halted = Some(reason.clone());
        crate::messages::FluidSimulationHalted {
            step: self.steps,
            time: self.time,
            reason,
        }
    }
}

/// Statistics of the last step, and running counters.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct StepStats {
    /// Step size (s).
    pub dt: f32,
    /// Average density error at the start of the step (% of `rho_0`, compression only).
    pub density_error_avg: f32,
    /// Maximum density error at the start of the step (%).
    pub density_error_max: f32,
    /// Constant-density iterations (DFSPH; 0 for WCSPH).
    pub pressure_iterations: u32,
    /// Predicted density error after the constant-density solve (%).
    pub pressure_error: f32,
    /// Divergence-free iterations (DFSPH).
    pub divergence_iterations: u32,
    /// Remaining divergence error (% per step).
    pub divergence_error: f32,
    /// Kinetic energy after the step (J).
    pub kinetic_energy: f64,
    /// Largest particle speed after the step (m/s).
    pub max_speed: f32,
    /// Steps whose CFL condition wanted less than `dt_min` (cumulative).
    pub cfl_violations: u64,
    /// Particles the position guard had to put back inside the container or outside an
    /// obstacle (cumulative; zero when the particle boundaries hold).
    pub boundary_corrections: u64,
    /// Particles the neighbour stage moved off a coincident partner (cumulative): positions
    /// written through the API onto one point, or sparse particles a morph's control pulled
    /// together. See [`crate::grid::separate_coincident`].
    pub coincident_separated: u64,
}

/// The SPH context of a step over `position` (the fluid's positions, in the order of
/// `nb`'s lists), from the simulation's resources.
pub fn sph_context<'a, K: crate::kernel::SphKernel>(
    kernel: K,
    params: &FluidParams,
    position: &'a [Vec3],
    nb: &'a FluidNeighbours,
    boundary: &'a BoundaryParticles,
) -> crate::sph::SphContext<'a, K> {
    crate::sph::SphContext {
        kernel,
        position,
        fluid_nb: &nb.fluid,
        boundary_nb: &nb.boundary,
        boundary_position: &boundary.position,
        boundary_volume: &boundary.volume,
        walls: &boundary.walls,
        mass: params.particle_mass,
        rest_density: params.rest_density,
    }
}

/// The fluid neighbour grid, neighbour lists and reordering scratch.
#[derive(Resource, Debug, Clone, Default)]
pub struct FluidNeighbours {
    /// Grid over the container (cell size `h`).
    pub grid: NeighbourGrid,
    /// Fluid-fluid lists.
    pub fluid: NeighbourLists,
    /// Fluid-boundary lists.
    pub boundary: NeighbourLists,
    pub(crate) scratch_u32: Vec<u32>,
}

impl FluidNeighbours {
    /// Bytes held (capacity).
    pub fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes()
            + self.fluid.heap_bytes()
            + self.boundary.heap_bytes()
            + self.scratch_u32.capacity() * 4
    }
}

/// All resources of a simulation, built from a scene, ready to insert into a world.
#[derive(Debug, Clone)]
pub struct SimulationResources {
    /// Scene-derived constants.
    pub params: FluidParams,
    /// The run-time settings.
    pub settings: FluidSettings,
    /// The scene it was built from.
    pub scene: FluidScene,
    /// Fluid particles.
    pub fluid: FluidParticles,
    /// Boundary particles.
    pub boundary: BoundaryParticles,
    /// Neighbour data.
    pub neighbours: FluidNeighbours,
    /// DFSPH scratch, for DFSPH scenes.
    pub dfsph: Option<DfsphState>,
    /// WCSPH constants, for WCSPH scenes.
    pub wcsph: Option<WcsphParams>,
    /// Counts the scene validated to.
    pub counts: SceneCounts,
    /// Morph control: state and the two control particle sets (control scenes only).
    pub control: Option<(
        crate::control::state::MorphState,
        SourceControlParticles,
        TargetControlParticles,
    )>,
}

impl SimulationResources {
    /// Validates `scene` against `limits` and builds its resources (for a scene built or
    /// changed in code; a loaded scene is already validated: [`SimulationResources::build`]).
    pub fn from_scene(scene: &FluidScene, limits: &SimulationLimits) -> Result<Self, FieldError> {
        Self::build(&ValidatedScene::new(scene.clone(), limits)?)
    }

    /// Builds the resources of a validated scene. What validation cannot know fails here
    /// with the field named (a mesh shape whose mesh is not loaded, a shape that holds no
    /// control particle at the control spacing).
    pub fn build(validated: &ValidatedScene) -> Result<Self, FieldError> {
        let scene: &FluidScene = validated;
        let limits = validated.limits();
        let counts = *validated.counts();
        let d = scene.fluid.spacing;
        let h = scene.support_radius();
        let rho0 = scene.fluid.rest_density;
        let kernel = scene.fluid.kernel;
        let mass = with_kernel!(kernel, h, |k| lattice_mass(&k, d, rho0));
        let solids = obstacle_solids(scene, h)?;
        let (cmin, cmax) = (scene.container.min, scene.container.max);

        // Fluid lattice, centred in each block, minus sites inside obstacles.
        let mut position = Vec::with_capacity(counts.fluid as usize);
        let mut velocity = Vec::with_capacity(counts.fluid as usize);
        // Blocks fill their union: sites inside an earlier block are skipped, so
        // overlapping blocks never put two particles on one spot.
        for (bi, b) in scene.fluid.blocks.iter().enumerate() {
            let earlier = &scene.fluid.blocks[..bi];
            let e = b.max - b.min;
            let n = [
                lattice_count(e.x, d),
                lattice_count(e.y, d),
                lattice_count(e.z, d),
            ];
            let used = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32) * d;
            let start = b.min + (e - used) * 0.5 + Vec3::splat(0.5 * d);
            for k in 0..n[2] {
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        let p = start + Vec3::new(i as f32, j as f32, k as f32) * d;
                        let covered = earlier.iter().any(|o| o.contains(p));
                        if !covered && solids.iter().all(|s| s.signed_distance(p) > 0.5 * d) {
                            position.push(p);
                            velocity.push(b.velocity);
                        }
                    }
                }
            }
        }
        // Shapes: their lattice sites, minus those of blocks, earlier shapes and obstacles.
        let in_block = |p: Vec3| scene.fluid.blocks.iter().any(|b| b.contains(p));
        let mut placed: Vec<crate::morph::shape::Shape> = Vec::new();
        for (i, fs) in scene.fluid.shapes.iter().enumerate() {
            let field = format!("fluid.shapes[{i}]");
            let shape = fs
                .shape
                .prepare_with(scene.meshes.of(&fs.shape))
                .ok_or_else(|| {
                    FieldError::new(
                        format!("{field}.shape.kind.path"),
                        "the mesh has not been loaded",
                    )
                })?;
            let sites = crate::morph::voxelize::voxelize(&shape, d, limits.max_grid_cells)
                .map_err(|e| FieldError::new(field.clone(), e.to_string()))?;
            if sites.is_empty() {
                return Err(FieldError::new(
                    field,
                    format!(
                        "holds no fluid particle at spacing {d} m (a flat or open mesh, or a \
                         shape smaller than the spacing)"
                    ),
                ));
            }
            let lo = cmin + Vec3::splat(0.5 * d);
            let hi = cmax - Vec3::splat(0.5 * d);
            for p in sites {
                if p.cmpge(lo).all()
                    && p.cmple(hi).all()
                    && !in_block(p)
                    && !placed.iter().any(|s| s.contains(p))
                    && solids.iter().all(|s| s.signed_distance(p) > 0.5 * d)
                {
                    position.push(p);
                    velocity.push(fs.velocity);
                }
            }
            placed.push(shape);
        }
        let fluid = FluidParticles::from_positions(position, velocity);

        let gmin = cmin - Vec3::splat(h);
        let gmax = cmax + Vec3::splat(h);
        let boundary = match scene.boundary.method {
            BoundaryMethod::DensityMap => BoundaryParticles {
                walls: with_kernel!(kernel, h, |k| DensityMap::new(
                    &k,
                    d,
                    mass / rho0,
                    Some((cmin, cmax)),
                    &solids
                )),
                ..default()
            },
            BoundaryMethod::Akinci => akinci_boundary(scene, &counts, mass),
        };

        let neighbours = FluidNeighbours {
            grid: NeighbourGrid::fitted(gmin, gmax, h),
            ..default()
        };
        let g = scene.gravity.length();
        // WCSPH's default sound speed: 10 sqrt(2 |g| H) of the initial fluid height.
        let default_sound_speed = || {
            let dir = if g > 0.0 { scene.gravity / g } else { Vec3::Y };
            let height = scene
                .fluid
                .blocks
                .iter()
                .map(|b| (b.max - b.min).abs().dot(dir.abs()))
                .fold(0.0, f32::max);
            let speed = scene
                .fluid
                .blocks
                .iter()
                .map(|b| b.velocity.length())
                .fold(0.0, f32::max);
            10.0 * (2.0 * g * height).sqrt().max(speed).max(0.1)
        };
        let (dfsph, wcsph, sound_speed) = match &scene.solver_in_force() {
            SolverSpec::Dfsph { .. } => {
                let mut s = DfsphState::default();
                s.resize(fluid.len());
                (Some(s), None, 0.0)
            }
            SolverSpec::Wcsph {
                stiffness_exponent,
                speed_of_sound,
            } => {
                let c = speed_of_sound.unwrap_or_else(default_sound_speed);
                let gamma = *stiffness_exponent;
                (
                    None,
                    Some(WcsphParams {
                        stiffness: rho0 * c * c / gamma,
                        gamma,
                    }),
                    c,
                )
            }
        };
        let full = 4.0 / 3.0 * std::f32::consts::PI * scene.fluid.support_factor.powi(3);
        let params = FluidParams {
            spacing: d,
            support_radius: h,
            rest_density: rho0,
            particle_mass: mass,
            kernel,
            container: (cmin, cmax),
            solids,
            sound_speed,
            contact_eos: match &wcsph {
                Some(w) => (w.stiffness, w.gamma),
                None => {
                    let c = default_sound_speed();
                    (rho0 * c * c / 7.0, 7.0)
                }
            },
            min_neighbours_divergence: (0.6 * full) as usize,
            performance: scene.performance.clone(),
        };
        let control = match &scene.control {
            Some(c) => Some(build_control(scene, c, limits, h, fluid.len())?),
            None => None,
        };
        Ok(Self {
            params,
            settings: FluidSettings::of(scene),
            scene: scene.clone(),
            fluid,
            boundary,
            neighbours,
            dfsph,
            wcsph,
            counts,
            control,
        })
    }

    /// Inserts the resources into `world`, replacing any previous simulation (and removing
    /// solver state the new scene does not use).
    pub fn insert_into(self, world: &mut World) {
        let dt = self.settings.dt_max;
        world.insert_resource(self.params);
        world.insert_resource(self.settings);
        world.insert_resource(SimulationScene(self.scene));
        world.insert_resource(self.fluid);
        world.insert_resource(self.boundary);
        world.insert_resource(self.neighbours);
        match self.dfsph {
            Some(s) => world.insert_resource(s),
            None => {
                world.remove_resource::<DfsphState>();
            }
        }
        match self.wcsph {
            Some(s) => world.insert_resource(s),
            None => {
                world.remove_resource::<WcsphParams>();
            }
        }
        world.insert_resource(SimulationClock { dt, ..default() });
        world.insert_resource(StepStats::default());
        match self.control {
            Some((state, source, target)) => {
                let counts = (source.0.position.len(), target.0.position.len());
                world.insert_resource(state);
                world.insert_resource(source);
                world.insert_resource(target);
                if let Some(mut m) =
                    world.get_resource_mut::<Messages<crate::messages::MorphStarted>>()
                {
                    m.write(crate::messages::MorphStarted { target: 0, counts });
                }
            }
            None => {
                world.remove_resource::<crate::control::state::MorphState>();
                world.insert_resource(SourceControlParticles::default());
                world.insert_resource(TargetControlParticles::default());
            }
        }
    }
}

/// The obstacles as solids: boxes and spheres as they are, shapes by their signed
/// distance sampled near the surface (its exact form, or the mesh's nearest triangle with
/// the winding number's sign).
fn obstacle_solids(scene: &FluidScene, h: f32) -> Result<Vec<Solid>, FieldError> {
    let mut out = Vec::with_capacity(scene.obstacles.len());
    for (i, o) in scene.obstacles.iter().enumerate() {
        if let Some(s) = o.analytic() {
            out.push(s);
            continue;
        }
        let ObstacleSpec::Shape { shape } = o else {
            unreachable!("every other obstacle is analytic")
        };
        let prepared = shape.prepare_with(scene.meshes.of(shape)).ok_or_else(|| {
            FieldError::new(
                format!("obstacles[{i}].shape.kind.path"),
                "the mesh has not been loaded",
            )
        })?;
        let bounds = prepared.bounds();
        let exact: crate::boundary::sdf_field::ExactDistance =
            std::sync::Arc::new(move |p| prepared.signed_distance(p));
        use crate::boundary::sdf_field::{band_for, cell_for};
        out.push(Solid::Field(std::sync::Arc::new(
            crate::boundary::SdfField::new(exact, bounds, cell_for(h), band_for(h)),
        )));
    }
    Ok(out)
}

/// Container walls and obstacle surfaces sampled with boundary particles (Akinci et al.
/// 2012), sorted by cell.
fn akinci_boundary(scene: &FluidScene, counts: &SceneCounts, mass: f32) -> BoundaryParticles {
    let d = scene.fluid.spacing;
    let h = scene.support_radius();
    let rho0 = scene.fluid.rest_density;
    let kernel = scene.fluid.kernel;
    let (cmin, cmax) = (scene.container.min, scene.container.max);
    let gmin = cmin - Vec3::splat(h);
    let gmax = cmax + Vec3::splat(h);
    let mut bpos =
        Vec::with_capacity((counts.container_boundary + counts.obstacle_boundary) as usize);
    // Boundary particles sit half a spacing behind each wall (outside the container,
    // inside obstacles), so fluid resting against a wall is one spacing from them,
    // as it is from its fluid neighbours.
    // They go a little further back (`wall_offset`) so that, with the boundary volumes
    // `WALL_VOLUME_SCALE` times the flat-wall calibration, fluid resting on a wall
    // starts at exactly the rest density (no start-up kick) while a particle pressed
    // towards the wall meets a stiffer boundary.
    let volume_scale = crate::boundary::WALL_VOLUME_SCALE;
    let eps = with_kernel!(kernel, h, |k| wall_offset(&k, d, volume_scale));
    let r = 0.5 * d;
    let (bmin, bmax) = (cmin - Vec3::splat(r), cmax + Vec3::splat(r));
    sample_box_surface(bmin, bmax, d, &mut bpos);
    offset_box_surface(&mut bpos, bmin, bmax, eps);
    let r = r + eps;
    for o in &scene.obstacles {
        match *o {
            ObstacleSpec::Box {
                center,
                half_extents,
            } => {
                let e = (half_extents - Vec3::splat(r)).max(Vec3::splat(0.25 * d));
                sample_box_surface(center - e, center + e, d, &mut bpos)
            }
            ObstacleSpec::Sphere { center, radius } => {
                sample_sphere_surface(center, (radius - r).max(0.25 * d), d, &mut bpos)
            }
            // Validation refuses shape obstacles with Akinci's particles.
            ObstacleSpec::Shape { .. } => {}
        }
    }
    let mut bgrid = NeighbourGrid::new(gmin, gmax, h);
    bgrid.build(&bpos);
    let perm = bgrid.sorted_indices().to_vec();
    let mut scratch = Vec::new();
    permute(&mut bpos, &perm, &mut scratch);
    bgrid.mark_reordered();
    let volume = with_kernel!(kernel, h, |k| {
        let scale = akinci_scale(&k, d, mass / rho0);
        let mut v = akinci_volumes(&k, &bpos, &bgrid);
        let scale = scale * volume_scale;
        v.iter_mut().for_each(|x| *x *= scale);
        v
    });
    BoundaryParticles {
        position: bpos,
        volume,
        grid: bgrid,
        walls: DensityMap::none(),
    }
}

/// Voxelizes the control shapes and matches the source with the first target.
fn build_control(
    scene: &FluidScene,
    c: &crate::control::spec::ControlSpec,
    limits: &SimulationLimits,
    h_fluid: f32,
    fluid_count: usize,
) -> Result<
    (
        crate::control::state::MorphState,
        SourceControlParticles,
        TargetControlParticles,
    ),
    FieldError,
> {
    use crate::control::energy::ControlSet;
    use crate::control::state::MorphState;
    use crate::particles::ControlParticles;
    let params = c.resolve();
    let voxels = |field: String, shape: &crate::morph::shape::ShapeSpec, spacing: f32| {
        let s = shape.prepare_with(scene.meshes.of(shape)).ok_or_else(|| {
            FieldError::new(format!("{field}.kind.path"), "the mesh has not been loaded")
        })?;
        let pts = crate::morph::voxelize::voxelize(&s, spacing, limits.max_grid_cells)
            .map_err(|e| FieldError::new(field.clone(), e.to_string()))?;
        if pts.is_empty() {
            return Err(FieldError::new(
                field,
                format!("holds no control particle at spacing {spacing} m"),
            ));
        }
        Ok(pts)
    };
    let source = voxels("control.source".into(), &c.source, params.source_spacing)?;
    let mut sequence = Vec::with_capacity(c.targets.len());
    for (i, t) in c.targets.iter().enumerate() {
        sequence.push(voxels(format!("control.targets[{i}]"), t, params.spacing)?);
    }
    let (cmin, cmax) = (scene.container.min, scene.container.max);
    let pad = Vec3::splat(params.radius.max(h_fluid));
    let radius = params.radius;
    let grid = |cell: f32| NeighbourGrid::new(cmin - pad, cmax + pad, cell);
    let set_cell = radius / crate::control::energy::SET_REACH as f32;
    let n = source.len();
    let mut state = MorphState {
        params,
        sequence,
        current: 0,
        matching: Default::default(),
        start: Vec::new(),
        time: 0.0,
        progress: 0.0,
        weights: (1.0, 0.0),
        finished: false,
        finished_at: None,
        released: false,
        source_set: ControlSet::new(grid(set_cell)),
        target_set: ControlSet::new(grid(set_cell)),
        source_tiles: Default::default(),
        target_tiles: Default::default(),
        source_density: vec![0.0; n],
        target_density: Vec::new(),
        source_scale: vec![1.0; n],
        target_scale: Vec::new(),
        energy_source: Vec::with_capacity(fluid_count),
        energy_target: Vec::with_capacity(fluid_count),
        members: None,
        member_mask: Vec::with_capacity(fluid_count),
        near_by_id: Vec::with_capacity(fluid_count),
        near_now: Vec::with_capacity(fluid_count),
    };
    let target = state.begin(0, &source);
    Ok((
        state,
        SourceControlParticles(ControlParticles {
            velocity: vec![Vec3::ZERO; source.len()],
            position: source,
        }),
        TargetControlParticles(ControlParticles {
            velocity: vec![Vec3::ZERO; target.len()],
            position: target,
        }),
    ))
}

/// Whether the viscosity model or the wall friction computes anything.
pub(crate) fn has_viscosity(settings: &FluidSettings) -> bool {
    settings.wall_friction > 0.0
        || match settings.viscosity {
            ViscositySpec::None => false,
            ViscositySpec::Xsph { strength } => strength > 0.0,
            ViscositySpec::Laminar {
                kinematic_viscosity,
            } => kinematic_viscosity > 0.0,
        }
}
