//! Scenes: the RON file format (`*.fluid.ron`), its validation, and its Bevy asset loader.
//!
//! All quantities are SI: metres, seconds, kilograms, pascals. The vertical axis is `+y`
//! (Bevy's convention); gravity is a scene field, so any axis works. Every optional field
//! has a default, unknown fields are rejected, and enums use named variants.
//!
//! ```
//! use bevy_fluid_morph::scene::{FluidScene, SimulationLimits};
//! let scene = FluidScene::from_ron_str(
//!     r#"(
//!         fluid: (spacing: 0.02, blocks: [(min: (0.0, 0.0, 0.0), max: (0.2, 0.2, 0.2))]),
//!         container: (min: (0.0, 0.0, 0.0), max: (0.4, 0.4, 0.4)),
//!         solver: Dfsph(max_density_error: 0.05),
//!     )"#,
//!     "inline.fluid.ron",
//!     &SimulationLimits::default(),
//! )
//! .unwrap();
//! assert_eq!(scene.fluid.rest_density, 1000.0);
//! ```

mod error;
mod loader;
mod validate;

pub use crate::check::FieldError;
pub use error::SceneError;
pub use loader::FluidSceneLoader;
pub use validate::{SceneCounts, SimulationLimits, ValidatedScene};

use crate::io::mesh::TriMesh;
use crate::kernel::KernelKind;
pub use crate::morph::shape::{ShapeKind, ShapeSpec};
pub use crate::pressure::dfsph::{PairCache, SolverIteration};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A fluid scene, as stored in a `*.fluid.ron` file (loaded and validated, it is a
/// [`ValidatedScene`], also the Bevy asset of the file). Bad input is an error that names
/// the file and the field:
///
/// ```
/// use bevy_fluid_morph::prelude::*;
///
/// let err = FluidScene::from_ron_str(
///     "(fluid: (spacing: -0.05, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
///       container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)))",
///     "tank.fluid.ron",
///     &SimulationLimits::default(),
/// )
/// .unwrap_err()
/// .to_string();
/// assert!(err.contains("tank.fluid.ron") && err.contains("fluid.spacing"), "{err}");
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidScene {
    /// Human-readable name (default: empty).
    #[serde(default)]
    pub name: String,
    /// The fluid: material, resolution and initial blocks.
    pub fluid: FluidSpec,
    /// The axis-aligned box that contains everything (m). Its walls are sampled with
    /// boundary particles.
    pub container: ContainerSpec,
    /// Static obstacles inside the container (default: none). A scene without obstacles
    /// allocates no obstacle particles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Speed/accuracy shorthand (default: none): sets the solver and the CFL factor to
    /// one of the measured settings of [`Quality`]. A `solver` or `time.cfl` written in
    /// the same file wins over it.
    #[serde(default)]
    pub quality: Option<Quality>,
    /// Pressure solver: the speed/accuracy dial, as the file gives it (default: the
    /// `quality`'s, else DFSPH; [`FluidScene::solver_in_force`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<SolverSpec>,
    /// Viscosity model (default: XSPH with strength 0.01).
    #[serde(default)]
    pub viscosity: ViscositySpec,
    /// Gravity (m/s^2, default `(0, -9.81, 0)`).
    #[serde(default = "default_gravity")]
    pub gravity: Vec3,
    /// Time stepping and output rate.
    #[serde(default)]
    pub time: TimeSpec,
    /// Performance knobs that do not change the physics.
    #[serde(default)]
    pub performance: PerformanceSpec,
    /// Morph control (default: none). A scene without it allocates no control particles
    /// and runs no control stage.
    #[serde(default)]
    pub control: Option<crate::control::spec::ControlSpec>,
    /// The meshes the scene's shapes name, read when the scene is loaded (not part of the
    /// file).
    #[serde(skip)]
    pub meshes: MeshLibrary,
}

impl FluidScene {
    /// A scene in code: `fluid` in `container`, every other field at its default (as a
    /// file with only those two fields). Check it with [`FluidScene::check`] before use.
    pub fn new(fluid: FluidSpec, container: ContainerSpec) -> Self {
        Self {
            name: String::new(),
            fluid,
            container,
            obstacles: Vec::new(),
            quality: None,
            solver: None,
            viscosity: ViscositySpec::default(),
            gravity: default_gravity(),
            time: TimeSpec::default(),
            performance: PerformanceSpec::default(),
            control: None,
            meshes: MeshLibrary::default(),
        }
    }
}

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

/// A static obstacle, sampled with boundary particles on its surface (the boundary
/// stage's own type: `Box { center, half_extents }` or `Sphere { center, radius }`).
pub type ObstacleSpec = crate::boundary::Solid;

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
    /// scene's `quality`'s, else 0.4; allowed (0, 1]; [`FluidScene::cfl_in_force`]).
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

fn default_gravity() -> Vec3 {
    Vec3::new(0.0, -9.81, 0.0)
}
fn default_rest_density() -> f32 {
    1000.0
}
fn default_support_factor() -> f32 {
    2.0
}
fn default_tait_exponent() -> f32 {
    7.0
}
fn default_density_tolerance() -> f32 {
    0.05
}
fn default_divergence_tolerance() -> f32 {
    0.1
}
fn default_min_iterations() -> u32 {
    2
}
fn default_max_iterations() -> u32 {
    100
}
fn default_true() -> bool {
    true
}
fn default_cfl() -> f32 {
    0.4
}
fn default_dt_min() -> f32 {
    1e-6
}
fn default_dt_max() -> f32 {
    0.005
}
fn default_duration() -> f32 {
    2.0
}
fn default_frame_rate() -> f32 {
    30.0
}
fn default_reorder_interval() -> u32 {
    1
}

/// The one rule for a scene's mesh paths, for files and assets alike: `mesh` is relative,
/// and `dir/mesh` with its `.` and `..` resolved lies inside `root` (`dir` is the scene
/// file's folder; both absolute, or both relative to the asset folder, `root` then
/// empty). Returns that path, or why not.
pub(crate) fn mesh_path_in(root: &Path, dir: &Path, mesh: &str) -> Result<PathBuf, String> {
    use std::path::Component;
    let m = Path::new(mesh);
    if m.has_root() || m.is_absolute() {
        return Err(format!(
            "`{mesh}` is an absolute path: mesh paths are relative to the scene file"
        ));
    }
    let outside = |to: &Path| {
        format!(
            "`{mesh}` resolves to `{}`, outside the asset folder{} (mesh paths are relative to \
             the scene file and stay inside the asset folder)",
            to.display(),
            if root.as_os_str().is_empty() {
                String::new()
            } else {
                format!(" {}", root.display())
            }
        )
    };
    let mut out = PathBuf::new();
    for c in dir.join(m).components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() || !out.starts_with(root) {
                    return Err(outside(&dir.join(m)));
                }
            }
            other => out.push(other),
        }
    }
    if out.starts_with(root) {
        Ok(out)
    } else {
        Err(outside(&out))
    }
}

/// Why a mesh file of a scene was not resolved.
enum MeshPathError {
    /// The file (or the asset folder) does not exist.
    Missing(std::io::Error),
    /// The path breaks [`mesh_path_in`]'s rule, or a link leads outside the asset folder.
    Outside(String),
}

/// The file `dir/mesh` under [`mesh_path_in`]'s rule inside the asset folder `root`, with
/// symbolic links followed (a link may not lead out either).
fn resolve_mesh_file(root: &Path, dir: &Path, mesh: &str) -> Result<PathBuf, MeshPathError> {
    let root = root.canonicalize().map_err(MeshPathError::Missing)?;
    let dir = dir
        .canonicalize()
        .or_else(|_| std::path::absolute(dir))
        .map_err(MeshPathError::Missing)?;
    let lexical = mesh_path_in(&root, &dir, mesh).map_err(|r| {
        MeshPathError::Outside(format!(
            "{r}; the asset folder is the current folder unless another is given, e.g. \
             `--asset-root`"
        ))
    })?;
    let full = lexical.canonicalize().map_err(MeshPathError::Missing)?;
    if !full.starts_with(&root) {
        return Err(MeshPathError::Outside(format!(
            "`{mesh}` is a link to {}, outside the asset folder {}",
            full.display(),
            root.display()
        )));
    }
    Ok(full)
}

impl FluidScene {
    /// Parses and validates RON text. `file` names the source in error messages; mesh
    /// paths are resolved against its folder and must stay inside the current folder (see
    /// [`FluidScene::from_ron_str_in`]).
    pub fn from_ron_str(
        text: &str,
        file: impl AsRef<Path>,
        limits: &SimulationLimits,
    ) -> Result<ValidatedScene, SceneError> {
        Self::from_ron_str_in(text, file, Path::new("."), limits)
    }

    /// Like [`FluidScene::from_ron_str`], with the asset folder `root`: every mesh path is
    /// relative, and the file it names (symbolic links followed) lies inside `root`.
    pub fn from_ron_str_in(
        text: &str,
        file: impl AsRef<Path>,
        root: &Path,
        limits: &SimulationLimits,
    ) -> Result<ValidatedScene, SceneError> {
        let path = file.as_ref();
        let file = path.display().to_string();
        let mut scene = Self::parse(text, &file)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        for (field, mesh) in scene.mesh_paths() {
            let mesh_error = |source| SceneError::Mesh {
                file: file.clone(),
                field: field.clone(),
                source,
            };
            let full = resolve_mesh_file(root, dir, &mesh).map_err(|reason| match reason {
                MeshPathError::Missing(source) => mesh_error(crate::io::mesh::MeshError::Io {
                    file: dir.join(&mesh).display().to_string(),
                    source,
                }),
                MeshPathError::Outside(reason) => SceneError::Invalid {
                    file: file.clone(),
                    field: field.clone(),
                    reason,
                },
            })?;
            let m = TriMesh::load_limited(&full, limits.max_mesh_bytes).map_err(mesh_error)?;
            scene.meshes.0.insert(mesh, std::sync::Arc::new(m));
        }
        scene.validated(&file, limits)
    }

    /// Parses RON text (once) without validating it or loading meshes. A `quality`
    /// shorthand stands for the solver and the CFL factor where the text does not give
    /// them ([`FluidScene::solver_in_force`], [`FluidScene::cfl_in_force`]).
    pub fn parse(text: &str, file: &str) -> Result<Self, SceneError> {
        // `IMPLICIT_SOME`: optional values are written plainly (`size: 0.3`); `Some(0.3)`
        // and `None` are accepted too.
        let options = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let scene: Self = options
            .from_str(text)
            .map_err(|e| SceneError::syntax(file, e))?;
        Ok(scene)
    }

    /// Sets `quality` over the scene's own solver and CFL factor (`--quality` on the
    /// command line; in a file, fields written beside `quality` win).
    pub fn apply_quality(&mut self, quality: Quality) {
        self.quality = Some(quality);
        self.solver = None;
        self.time.cfl = None;
    }

    /// The pressure solver in force: the file's `solver`, else its `quality`'s, else DFSPH
    /// with its defaults.
    pub fn solver_in_force(&self) -> SolverSpec {
        match (&self.solver, self.quality) {
            (Some(s), _) => s.clone(),
            (None, Some(q)) => q.solver(),
            (None, None) => SolverSpec::default(),
        }
    }

    /// The CFL factor in force: the file's `time.cfl`, else its `quality`'s, else 0.4.
    pub fn cfl_in_force(&self) -> f32 {
        match (self.time.cfl, self.quality) {
            (Some(c), _) => c,
            (None, Some(q)) => q.cfl(),
            (None, None) => default_cfl(),
        }
    }

    /// Validates against `limits` into the type a simulation is built from, attaching
    /// `file` to the error.
    pub fn validated(
        self,
        file: &str,
        limits: &SimulationLimits,
    ) -> Result<ValidatedScene, SceneError> {
        ValidatedScene::new(self, limits).map_err(|e| SceneError::invalid(file, e))
    }

    /// Validates against `limits`, attaching `file` to the error.
    pub fn check(&self, file: &str, limits: &SimulationLimits) -> Result<SceneCounts, SceneError> {
        self.validate(limits)
            .map_err(|e| SceneError::invalid(file, e))
    }

    /// The mesh files the scene names, each once, with the field that first names it.
    pub fn mesh_paths(&self) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = Vec::new();
        for (i, s) in self.fluid.shapes.iter().enumerate() {
            if let ShapeKind::Mesh { path, .. } = &s.shape.kind
                && !out.iter().any(|(_, p)| p == path)
            {
                out.push((format!("fluid.shapes[{i}].shape.kind.path"), path.clone()));
            }
        }
        if let Some(c) = &self.control {
            let named = std::iter::once(("control.source".to_string(), &c.source)).chain(
                c.targets
                    .iter()
                    .enumerate()
                    .map(|(i, t)| (format!("control.targets[{i}]"), t)),
            );
            for (field, shape) in named {
                if let ShapeKind::Mesh { path, .. } = &shape.kind
                    && !out.iter().any(|(_, p)| p == path)
                {
                    out.push((format!("{field}.kind.path"), path.clone()));
                }
            }
        }
        out
    }

    /// Reads, parses and validates a scene file from any path; meshes are read relative to
    /// the scene file's folder.
    pub fn load(
        path: impl AsRef<Path>,
        limits: &SimulationLimits,
    ) -> Result<ValidatedScene, SceneError> {
        Self::load_in(path, Path::new("."), limits)
    }

    /// Like [`FluidScene::load`], with the asset folder `root` the scene's meshes must lie
    /// in (see [`FluidScene::from_ron_str_in`]).
    pub fn load_in(
        path: impl AsRef<Path>,
        root: &Path,
        limits: &SimulationLimits,
    ) -> Result<ValidatedScene, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            file: path.display().to_string(),
            source,
        })?;
        Self::from_ron_str_in(&text, path, root, limits)
    }

    /// Serialises the scene as pretty RON.
    pub fn to_ron_string(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .expect("a scene always serialises")
    }

    /// Support radius `h = support_factor * spacing` (m).
    pub fn support_radius(&self) -> f32 {
        self.fluid.support_factor * self.fluid.spacing
    }
}

#[cfg(test)]
mod mesh_path_tests {
    use super::mesh_path_in;
    use std::path::{Path, PathBuf};

    /// The one rule, for both loaders: relative, and inside the asset folder once `.` and
    /// `..` are resolved, whether the folders are absolute (files) or relative (assets).
    #[test]
    fn mesh_paths_stay_inside_the_asset_folder() {
        let rel = |dir: &str, mesh: &str| mesh_path_in(Path::new(""), Path::new(dir), mesh);
        assert_eq!(
            rel("scenes/paper", "../../assets/bunny.obj").unwrap(),
            PathBuf::from("assets/bunny.obj")
        );
        assert_eq!(rel("", "./a/../b.obj").unwrap(), PathBuf::from("b.obj"));
        assert!(
            rel("", "../b.obj")
                .unwrap_err()
                .contains("outside the asset folder")
        );
        assert!(rel("scenes", "../../b.obj").is_err());
        let abs = |dir: &str, mesh: &str| mesh_path_in(Path::new("/p"), Path::new(dir), mesh);
        assert_eq!(
            abs("/p/scenes", "../assets/b.obj").unwrap(),
            PathBuf::from("/p/assets/b.obj")
        );
        assert!(abs("/p/scenes", "../../q/b.obj").is_err());
        // Out and back in is still out: the path may not leave the folder on the way.
        assert!(abs("/p/scenes", "../../p/assets/b.obj").is_err());
        assert!(abs("/p", "/p/b.obj").unwrap_err().contains("absolute path"));
    }
}
