//! The Bevy asset loader for `*.fluid.ron` scenes.

use super::{FluidScene, SceneError, SimulationLimits};
use bevy::asset::{AssetLoader, LoadContext, io::Reader};
use bevy::reflect::TypePath;

/// Loads [`FluidScene`] assets from `*.fluid.ron` files, validating them against the
/// plugin's [`SimulationLimits`]. A load error names the file and field; Bevy logs it and
/// reports it through `AssetServer::load_state`.
#[derive(Debug, Clone, Default, TypePath)]
pub struct FluidSceneLoader {
    /// Budgets every loaded scene must fit.
    pub limits: SimulationLimits,
}

impl AssetLoader for FluidSceneLoader {
    type Asset = FluidScene;
    type Settings = ();
    type Error = SceneError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<FluidScene, SceneError> {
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
        FluidScene::from_ron_str(&text, &file, &self.limits)
    }

    fn extensions(&self) -> &[&str] {
        &["fluid.ron"]
    }
}
