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
mod load;
mod loader;
mod mesh_path;
mod quality;
mod spec;
mod validate;

pub use crate::check::FieldError;
pub use error::SceneError;
pub use loader::FluidSceneLoader;
pub(crate) use mesh_path::mesh_path_in;
pub use quality::Quality;
pub use spec::*;
pub use validate::{SceneCounts, SimulationLimits, ValidatedScene};

pub use crate::morph::shape::{ShapeKind, ShapeSpec};
pub use crate::pressure::dfsph::{PairCache, SolverIteration};
use glam::Vec3;
use serde::{Deserialize, Serialize};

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
    /// The axis-aligned box that contains everything (m). Its walls act as `boundary`
    /// says.
    pub container: ContainerSpec,
    /// Static obstacles inside the container (default: none): boxes, spheres and placed
    /// shapes (meshes). A scene without obstacles allocates nothing for them.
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
    /// Wall representation and wall friction (default: implicit walls,
    /// [`BoundarySpec::DEFAULT_FRICTION`]).
    #[serde(default)]
    pub boundary: BoundarySpec,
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
            boundary: BoundarySpec::default(),
            gravity: default_gravity(),
            time: TimeSpec::default(),
            performance: PerformanceSpec::default(),
            control: None,
            meshes: MeshLibrary::default(),
        }
    }
}

impl FluidScene {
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

    /// The obstacles' surfaces as one triangle mesh in the simulation's coordinates, for
    /// drawing them ([`crate::morph::tessellate`]); `None` for a scene without obstacles.
    /// A mesh obstacle whose file is not in [`FluidScene::meshes`] is left out (a loaded
    /// or validated scene has every one).
    pub fn obstacle_surface(&self) -> Option<crate::surface::SurfaceMesh> {
        if self.obstacles.is_empty() {
            return None;
        }
        Some(crate::morph::tessellate::merge(
            self.obstacles.iter().filter_map(|o| {
                let spec = o.shape_spec();
                crate::morph::tessellate::shape_surface(&spec, self.meshes.of(&spec))
            }),
        ))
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
        for (i, o) in self.obstacles.iter().enumerate() {
            if let ObstacleSpec::Shape { shape } = o
                && let ShapeKind::Mesh { path, .. } = &shape.kind
                && !out.iter().any(|(_, p)| p == path)
            {
                out.push((format!("obstacles[{i}].shape.kind.path"), path.clone()));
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
