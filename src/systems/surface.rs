//! [`FluidSurfacePlugin`]: the fluid's surface ([`crate::surface`]) as a Bevy [`Mesh`] asset,
//! rebuilt every few frames, for a game's own material (feature `surface_mesh`).

use crate::particles::FluidParticles;
use crate::resources::FluidParams;
use crate::surface::{Reconstructor, SurfaceMesh, SurfaceSettings};
use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, Mesh, PrimitiveTopology};
use bevy::prelude::*;

/// Keeps [`FluidSurface::mesh`] (a `Handle<Mesh>`) the surface of the fluid, rebuilt every
/// `every_frames` app updates (in `PostUpdate`). Add it beside
/// [`crate::FluidMorphPlugin`]; spawn a `Mesh3d(surface.mesh.clone())` with any material.
#[derive(Debug, Clone, Copy)]
pub struct FluidSurfacePlugin {
    /// App updates between rebuilds (1: every update).
    pub every_frames: u32,
    /// The reconstruction's settings, in particle spacings.
    pub settings: SurfaceSettings,
}

impl Default for FluidSurfacePlugin {
    fn default() -> Self {
        Self {
            every_frames: 4,
            settings: SurfaceSettings::default(),
        }
    }
}

/// The surface mesh the plugin maintains, and what its last rebuild cost.
#[derive(Resource, Debug, Clone)]
pub struct FluidSurface {
    /// The mesh asset (positions, normals, `u32` triangle indices).
    pub mesh: Handle<Mesh>,
    /// Updates between rebuilds.
    pub every_frames: u32,
    /// The reconstruction's settings (may be changed at run time; checked at each rebuild).
    pub settings: SurfaceSettings,
    /// Whether the plugin rebuilds it (a viewer toggle, a game's quality setting).
    pub enabled: bool,
    /// Triangles of the last rebuild.
    pub triangles: usize,
    /// Milliseconds the last rebuild took.
    pub last_ms: f32,
    /// Rebuilds so far.
    pub rebuilds: u64,
    countdown: u32,
}

impl Plugin for FluidSurfacePlugin {
    fn build(&self, app: &mut App) {
        if !app.world().contains_resource::<Assets<Mesh>>() {
            app.init_asset::<Mesh>();
        }
        let mesh = app
            .world_mut()
            .resource_mut::<Assets<Mesh>>()
            .add(empty_mesh());
        app.insert_resource(FluidSurface {
            mesh,
            every_frames: self.every_frames.max(1),
            settings: self.settings,
            enabled: true,
            triangles: 0,
            last_ms: 0.0,
            rebuilds: 0,
            countdown: 0,
        })
        .insert_resource(SurfaceWork::default())
        .add_systems(PostUpdate, rebuild_surface);
    }
}

/// splashsurf's buffers, kept between rebuilds.
#[derive(Resource, Default)]
struct SurfaceWork(Reconstructor);

fn empty_mesh() -> Mesh {
    to_mesh(&SurfaceMesh::default())
}

/// A [`SurfaceMesh`] as a Bevy triangle-list [`Mesh`] (positions, normals, `u32` indices).
pub fn to_mesh(m: &SurfaceMesh) -> Mesh {
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    );
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_POSITION,
        m.positions.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
    );
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_NORMAL,
        m.normals.iter().map(|n| n.to_array()).collect::<Vec<_>>(),
    );
    mesh.insert_indices(Indices::U32(
        m.triangles.iter().flatten().copied().collect(),
    ));
    mesh
}

fn rebuild_surface(
    mut surface: ResMut<FluidSurface>,
    mut work: ResMut<SurfaceWork>,
    mut meshes: ResMut<Assets<Mesh>>,
    fluid: Option<Res<FluidParticles>>,
    params: Option<Res<FluidParams>>,
) {
    let (Some(fluid), Some(params)) = (fluid, params) else {
        return;
    };
    if !surface.enabled {
        return;
    }
    if surface.countdown > 0 {
        surface.countdown -= 1;
        return;
    }
    surface.countdown = surface.every_frames.max(1) - 1;
    let start = std::time::Instant::now();
    match work
        .0
        .reconstruct(&fluid.position, params.spacing, &surface.settings)
    {
        Ok(m) => {
            surface.triangles = m.triangles.len();
            if let Some(mut mesh) = meshes.get_mut(&surface.mesh) {
                *mesh = to_mesh(&m);
            }
        }
        Err(e) => {
            tracing::warn!("fluid surface not rebuilt: {e}");
            surface.enabled = false;
        }
    }
    surface.last_ms = start.elapsed().as_secs_f32() * 1000.0;
    surface.rebuilds += 1;
}
