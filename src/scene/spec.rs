//! The schema's parts below the scene: the fluid, its blocks and shapes, the container,
//! the solver, viscosity, time stepping and performance settings, with their defaults.

use super::{ShapeKind, ShapeSpec};
use crate::io::mesh::TriMesh;
use crate::kernel::KernelKind;
use crate::pressure::dfsph::{PairCache, SolverIteration};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Meshes by the path a scene names them with.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshLibrary(pub std::collections::BTreeMap<String, std::sync::Arc<TriMesh>>);

impl MeshLibrary {
    /// The mesh a shape names, if loaded.
    pub fn get(&self, path: &str) -> Option<&TriMesh> {
        self.0.get(path).map(|m| m.as_ref())
    }

    /// The mesh of a shape (`None` for analytic shapes or meshes not loaded).
    pub fn of(&self, shape: &ShapeSpec) -> Option<&TriMesh> {
        match &shape.kind {
            ShapeKind::Mesh { path, .. } => self.get(path),
            _ => None,
        }
    }
}

/// The fluid material and its initial placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Particle spacing `d` (m): fluid is sampled on a cubic lattice of this spacing.
    pub spacing: f32,
    /// Rest density `rho_0` (kg/m^3, default 1000, water).
    #[serde(default = "default_rest_density")]
    pub rest_density: f32,
    /// Smoothing kernel (default `CubicSpline`).
    #[serde(default)]
    pub kernel: KernelKind,
    /// Support radius as a multiple of the spacing, `h = support_factor * d`
    /// (default 2.0; allowed 1.5 to 4.0).
    #[serde(default = "default_support_factor")]
    pub support_factor: f32,
    /// Boxes filled with fluid at the start (default: none).
    #[serde(default)]
    pub blocks: Vec<FluidBlock>,
    /// Shapes filled with fluid at the start, e.g. a water bunny (default: none). Sites
    /// already filled by a block or an earlier shape are not filled twice.
    #[serde(default)]
    pub shapes: Vec<FluidShape>,
}

impl FluidSpec {
    /// Fluid at spacing `spacing` with every other field at its default and no blocks or
    /// shapes yet, as `(spacing: d)` in a file.
    pub fn new(spacing: f32) -> Self {
        Self {
            spacing,
            rest_density: default_rest_density(),
            kernel: KernelKind::default(),
            support_factor: default_support_factor(),
            blocks: Vec::new(),
            shapes: Vec::new(),
        }
    }
}

/// A shape filled with fluid on the lattice at the fluid spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidShape {
    /// The shape and its placement.
    pub shape: ShapeSpec,
    /// Initial velocity (m/s, default zero).
    #[serde(default)]
    pub velocity: Vec3,
}

/// An axis-aligned box of fluid, filled on the lattice at the fluid spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidBlock {
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
    /// Initial velocity (m/s, default zero).
    #[serde(default)]
    pub velocity: Vec3,
}

impl FluidBlock {
    /// Whether `p` lies in the block, `min <= p < max` (half-open, so blocks that touch
    /// never both claim a site).
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmplt(self.max).all()
    }
}

/// The container box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerSpec {
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
}

/// A static obstacle inside the container: the fluid flows around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ObstacleSpec {
    /// Axis-aligned box.
    Box {
        /// Centre (m).
        center: Vec3,
        /// Half edge lengths (m).
        half_extents: Vec3,
    },
    /// Sphere.
    Sphere {
        /// Centre (m).
        center: Vec3,
        /// Radius (m).
        radius: f32,
    },
    /// Any placed shape: a triangle mesh (`kind: Mesh(path, size)`), or a rotated box, a
    /// torus, a capsule. Its signed distance is sampled near its surface
    /// ([`crate::boundary::SdfField`]) and the kernel integrated over it; implicit walls
    /// (`boundary.method: DensityMap`) only.
    Shape {
        /// The shape and its placement, as a fluid shape is written.
        shape: ShapeSpec,
    },
}

impl ObstacleSpec {
    /// The analytic solid of a box or sphere obstacle (`None` for a shape).
    pub fn analytic(&self) -> Option<crate::boundary::Solid> {
        use crate::boundary::Solid;
        match *self {
            ObstacleSpec::Box {
                center,
                half_extents,
            } => Some(Solid::Box {
                center,
                half_extents,
            }),
            ObstacleSpec::Sphere { center, radius } => Some(Solid::Sphere { center, radius }),
            ObstacleSpec::Shape { .. } => None,
        }
    }

    /// The obstacle as a placed shape: a box or a sphere at its centre, unrotated.
    pub fn shape_spec(&self) -> ShapeSpec {
        let at = |kind, translation| ShapeSpec {
            kind,
            translation,
            rotation_degrees: Vec3::ZERO,
            scale: 1.0,
        };
        match self {
            ObstacleSpec::Box {
                center,
                half_extents,
            } => at(
                ShapeKind::Box {
                    half_extents: *half_extents,
                },
                *center,
            ),
            ObstacleSpec::Sphere { center, radius } => {
                at(ShapeKind::Sphere { radius: *radius }, *center)
            }
            ObstacleSpec::Shape { shape } => shape.clone(),
        }
    }
}

/// The pressure solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SolverSpec {
    /// Weakly compressible SPH (Becker & Teschner 2007) with the Tait equation of state
    /// `p = B ((rho / rho_0)^gamma - 1)`, `B = rho_0 c^2 / gamma`, negative pressure
    /// clamped to zero. Cheap per step, but the time step is limited by the sound speed.
    Wcsph {
        /// Tait exponent `gamma` (default 7).
        #[serde(default = "default_tait_exponent")]
        stiffness_exponent: f32,
        /// Numerical speed of sound `c` (m/s). Default: `10 sqrt(2 |g| H)` with `H` the
        /// height of the initial fluid, which keeps density variation near 1 %.
        #[serde(default)]
        speed_of_sound: Option<f32>,
    },
    /// Divergence-free SPH (Bender & Koschier 2015): a constant-density solve and a
    /// divergence-free solve per step, iterated to the given tolerances.
    Dfsph {
        /// Average density error tolerance of the constant-density solve (%, default 0.05).
        #[serde(default = "default_density_tolerance")]
        max_density_error: f32,
        /// Tolerance of the divergence solve, as average density change per step (%,
        /// default 0.1).
        #[serde(default = "default_divergence_tolerance")]
        max_divergence_error: f32,
        /// Minimum constant-density iterations (default 2).
        #[serde(default = "default_min_iterations")]
        min_iterations: u32,
        /// Iteration cap of both solves (default 100).
        #[serde(default = "default_max_iterations")]
        max_iterations: u32,
        /// Run the divergence-free solve (default true).
        #[serde(default = "default_true")]
        divergence_solve: bool,
    },
}

impl SolverSpec {
    /// WCSPH with its defaults (`gamma` 7, the default sound speed), as `Wcsph()` in a file.
    pub fn wcsph() -> Self {
        SolverSpec::Wcsph {
            stiffness_exponent: default_tait_exponent(),
            speed_of_sound: None,
        }
    }
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec::Dfsph {
            max_density_error: default_density_tolerance(),
            max_divergence_error: default_divergence_tolerance(),
            min_iterations: default_min_iterations(),
            max_iterations: default_max_iterations(),
            divergence_solve: true,
        }
    }
}

/// How the container's walls and the obstacles act on the fluid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// The wall representation (default: [`BoundaryMethod::DensityMap`]).
    #[serde(default)]
    pub method: BoundaryMethod,
    /// Wall friction: the kinematic viscosity of the fluid-wall coupling (m^2/s, default
    /// [`BoundarySpec::DEFAULT_FRICTION`]; 0: free slip). A laminar (Morris 1997) term
    /// against the static wall, `a_i += 10 nu_b sum_b V_b (v_i . x_ib) /
    /// (|x_ib|^2 + 0.01 h^2) grad W_ib`, over the boundary particles, or over four points
    /// of each wall half a support apart around the nearest point (SPlisHSPlasH's samples
    /// of an implicit wall).
    #[serde(default = "default_friction")]
    pub friction: f32,
}

fn default_friction() -> f32 {
    BoundarySpec::DEFAULT_FRICTION
}

impl BoundarySpec {
    /// The default wall friction (m^2/s), chosen against Martin & Moyce's surge front
    /// (README, "Validation").
    pub const DEFAULT_FRICTION: f32 = 5e-5;
}

impl Default for BoundarySpec {
    fn default() -> Self {
        Self {
            method: BoundaryMethod::default(),
            friction: default_friction(),
        }
    }
}

/// The wall representation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BoundaryMethod {
    /// Implicit walls (Koschier & Bender 2017 density maps, exact for boxes and spheres):
    /// the kernel's integral over the solid, per fluid particle. No boundary particle, no
    /// memory per unit of wall, nothing computed where no fluid is within a support of a
    /// wall.
    #[default]
    DensityMap,
    /// One layer of boundary particles with Akinci et al. 2012 volumes, and the fluid-wall
    /// neighbour lists they need: a memory cost per unit of wall area.
    Akinci,
}

/// Viscosity model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ViscositySpec {
    /// No viscosity.
    None,
    /// XSPH velocity smoothing (Monaghan 1989): `a_i += (c / dt) sum_j (m_j / rho_j)
    /// (v_j - v_i) W_ij`, dimensionless strength `c` (typically 0.001 to 0.1).
    Xsph {
        /// Strength `c` (dimensionless).
        strength: f32,
    },
    /// Laminar (Morris 1997) viscosity with a physical kinematic viscosity `nu`:
    /// `a_i += 10 nu sum_j (m_j / rho_j) (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2) grad W_ij`.
    Laminar {
        /// Kinematic viscosity `nu` (m^2/s; water is 1e-6).
        kinematic_viscosity: f32,
    },
}

impl Default for ViscositySpec {
    fn default() -> Self {
        ViscositySpec::Xsph { strength: 0.01 }
    }
}

/// Time stepping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// CFL factor `lambda`: `dt = lambda d / v_max` (DFSPH) or `lambda d / (c + v_max)`
    /// (WCSPH), also bounded by `0.25 sqrt(h / a_max)`, as the file gives it (default: the
    /// scene's `quality`'s, else 0.4; allowed (0, 1]; [`super::FluidScene::cfl_in_force`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f32>,
    /// Smallest time step (s, default 1e-6). A step the CFL condition wants smaller is
    /// taken at `dt_min` and counted in `StepStats::cfl_violations`.
    #[serde(default = "default_dt_min")]
    pub dt_min: f32,
    /// Largest time step (s, default 0.005).
    #[serde(default = "default_dt_max")]
    pub dt_max: f32,
    /// Simulated duration of a CLI run (s, default 2).
    #[serde(default = "default_duration")]
    pub duration: f32,
    /// Output frames per simulated second (default 30).
    #[serde(default = "default_frame_rate")]
    pub frame_rate: f32,
}

impl Default for TimeSpec {
    fn default() -> Self {
        Self {
            cfl: None,
            dt_min: default_dt_min(),
            dt_max: default_dt_max(),
            duration: default_duration(),
            frame_rate: default_frame_rate(),
        }
    }
}

/// Performance knobs; none changes the physics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerformanceSpec {
    /// Reorder particle arrays by grid cell every this many steps (default 1, 0 = never).
    #[serde(default = "default_reorder_interval")]
    pub reorder_interval: u32,
    /// DFSPH only: what the solver keeps per neighbour pair for the step (default
    /// `Vector`). Same physics in all three; the trade is memory against speed.
    #[serde(default)]
    pub pair_cache: PairCache,
    /// DFSPH only: how the solves' stiffness updates follow each other (default
    /// `Chebyshev(spectral_radius: 0.85)`; `Jacobi` is the plain DFSPH update). The same
    /// tolerances either way; the trade is iterations (README, "DFSPH iterations").
    #[serde(default)]
    pub solver_iteration: SolverIteration,
}

impl Default for PerformanceSpec {
    fn default() -> Self {
        Self {
            reorder_interval: default_reorder_interval(),
            pair_cache: PairCache::Vector,
            solver_iteration: SolverIteration::default(),
        }
    }
}

pub(super) fn default_gravity() -> Vec3 {
    Vec3::new(0.0, -9.81, 0.0)
}
pub(super) fn default_rest_density() -> f32 {
    1000.0
}
pub(super) fn default_support_factor() -> f32 {
    2.0
}
pub(super) fn default_tait_exponent() -> f32 {
    7.0
}
pub(super) fn default_density_tolerance() -> f32 {
    0.05
}
pub(super) fn default_divergence_tolerance() -> f32 {
    0.1
}
pub(super) fn default_min_iterations() -> u32 {
    2
}
pub(super) fn default_max_iterations() -> u32 {
    100
}
pub(super) fn default_true() -> bool {
    true
}
pub(super) fn default_cfl() -> f32 {
    0.4
}
pub(super) fn default_dt_min() -> f32 {
    1e-6
}
pub(super) fn default_dt_max() -> f32 {
    0.005
}
pub(super) fn default_duration() -> f32 {
    2.0
}
pub(super) fn default_frame_rate() -> f32 {
    30.0
}
pub(super) fn default_reorder_interval() -> u32 {
    1
}
