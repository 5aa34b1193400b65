//! The Bevy asset loader for `*.fluid.ron` scenes.

use super::{FluidScene, SceneError, SimulationLimits, ValidatedScene};
use bevy::asset::{AssetLoader, LoadContext, io::Reader};
use bevy::reflect::TypePath;

/// Loads [`ValidatedScene`] assets from `*.fluid.ron` files: parses each once, reads its
/// meshes through the asset sources and validates it against the plugin's
/// [`SimulationLimits`]. A load error names the file and field; Bevy logs it and
/// reports it through `AssetServer::load_state`.
#[derive(Debug, Clone, Default, TypePath)]
pub struct FluidSceneLoader {
    /// Budgets every loaded scene must fit.
    pub limits: SimulationLimits,
}

impl AssetLoader for FluidSceneLoader {
    type Asset = ValidatedScene;
    type Settings = ();
    type Error = SceneError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<ValidatedScene, SceneError> {
        let file = load_context.path().to_string();
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .await
            .map_err(|source| SceneError::Io {
                file: file.clone(),
                source,
            })?;
        let text = String::from_utf8(bytes).map_err(|e| SceneError::Io {
            file: file.clone(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })?;
        let mut scene = FluidScene::parse(&text, &file)?;
        // Meshes are read through the asset sources, relative to the scene's folder.
        for (field, mesh) in scene.mesh_paths() {
            let relative =
                bevy::asset::AssetPath::try_parse(&mesh).map_err(|e| SceneError::Invalid {
                    file: file.clone(),
                    field: field.clone(),
                    reason: format!("`{mesh}` is not a valid asset path: {e}"),
                })?;
            let scene_dir = load_context
                .path()
                .path()
                .parent()
                .unwrap_or(std::path::Path::new(""));
            super::mesh_path_in(std::path::Path::new(""), scene_dir, &mesh).map_err(|reason| {
                SceneError::Invalid {
                    file: file.clone(),
                    field: field.clone(),
                    reason,
                }
            })?;
            let asset = load_context.path().resolve_embed(&relative);
            let name = asset.to_string();
            let bytes =
                load_context
                    .read_asset_bytes(asset)
                    .await
                    .map_err(|e| SceneError::Mesh {
                        file: file.clone(),
                        field: field.clone(),
                        source: crate::io::mesh::MeshError::Invalid {
                            file: name.clone(),
                            message: format!("cannot read the mesh: {e}"),
                        },
                    })?;
            crate::io::mesh::check_size(bytes.len() as u64, self.limits.max_mesh_bytes, &name)
                .map_err(|source| SceneError::Mesh {
                    file: file.clone(),
                    field: field.clone(),
                    source,
                })?;
            let m = crate::io::mesh::TriMesh::from_bytes(&bytes, &name).map_err(|source| {
                SceneError::Mesh {
                    file: file.clone(),
                    field: field.clone(),
                    source,
                }
            })?;
            scene.meshes.0.insert(mesh, std::sync::Arc::new(m));
        }
        scene.validated(&file, &self.limits)
    }

    fn extensions(&self) -> &[&str] {
        &["fluid.ron"]
    }
}
