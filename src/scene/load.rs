//! Reading a scene: RON text parsed once, its meshes read under the one mesh-path rule,
//! and validation into a [`ValidatedScene`].

use super::mesh_path::{MeshPathError, resolve_mesh_file};
use super::{FluidScene, SceneCounts, SceneError, SimulationLimits, ValidatedScene};
use crate::io::mesh::TriMesh;
use std::path::Path;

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
}
