//! [`FluidSurfacePlugin`]: the fluid's surface ([`crate::surface`]) as a Bevy [`Mesh`] asset,
//! rebuilt every few frames, for a game's own material (feature `surface_mesh`).

use crate::particles::FluidParticles;
use crate::resources::FluidParams;
use crate::surface::{Reconstructor, SurfaceError, SurfaceMesh, SurfaceSettings};
use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, Mesh, PrimitiveTopology};
use bevy::prelude::*;
use bevy::tasks::{AsyncComputeTaskPool, Task, futures::check_ready};
use std::time::Instant;

/// Keeps [`FluidSurface::mesh`] (a `Handle<Mesh>`) the surface of the fluid, rebuilt every
/// `every_frames` app updates (in `PostUpdate`). Add it beside
/// [`crate::FluidMorphPlugin`]; spawn a `Mesh3d(surface.mesh.clone())` with any material.
#[derive(Debug, Clone, Copy)]
pub struct FluidSurfacePlugin {
    /// App updates between rebuilds (1: every update).
    pub every_frames: u32,
    /// The reconstruction's settings, in particle spacings.
    pub settings: SurfaceSettings,
    /// Reconstruct on Bevy's `AsyncComputeTaskPool` (default): the update that starts a
    /// rebuild copies the positions and goes on; the mesh is swapped in by the first
    /// update after the task finished, so a slow rebuild never stalls a frame (the mesh
    /// lags the fluid by the rebuild's time; a rebuild due while one runs is skipped).
    /// `false`: the update that is due rebuilds the mesh itself, before it ends.
    pub background: bool,
}

impl Default for FluidSurfacePlugin {
    fn default() -> Self {
        Self {
            every_frames: 4,
            settings: SurfaceSettings::default(),
            background: true,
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
    /// Rebuilds run on the `AsyncComputeTaskPool` ([`FluidSurfacePlugin::background`]).
    pub background: bool,
    /// Triangles of the last rebuild.
    pub triangles: usize,
    /// Milliseconds the last rebuild took (the reconstruction itself, on whichever thread
    /// ran it).
    pub last_ms: f32,
    /// Rebuilds so far (meshes swapped in).
    pub rebuilds: u64,
    /// The last rebuild's error, if it failed (the plugin then stops: `enabled` is
    /// cleared).
    pub error: Option<String>,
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
            background: self.background,
            triangles: 0,
            last_ms: 0.0,
            rebuilds: 0,
            error: None,
            countdown: 0,
        })
        .insert_resource(SurfaceWork::default())
        .add_systems(PostUpdate, rebuild_surface);
    }
}

/// What a rebuild hands back: the reconstructor (its buffers), the positions buffer, the
/// mesh and the milliseconds it took.
type Rebuilt = (
    Reconstructor,
    Vec<Vec3>,
    Result<SurfaceMesh, SurfaceError>,
    f32,
);

/// splashsurf's buffers and the positions' copy, kept between rebuilds; while a background
/// rebuild runs, its task holds them.
#[derive(Resource, Default)]
struct SurfaceWork {
    idle: Option<(Reconstructor, Vec<Vec3>)>,
    task: Option<Task<Rebuilt>>,
}

fn empty_mesh() -> Mesh {
    to_mesh(&SurfaceMesh::default())
}

/// A [`SurfaceMesh`] as a Bevy triangle-list [`Mesh`] (positions, normals, `u32` indices).
/// An empty surface (no fluid yet) becomes one zero-area triangle at the origin, which draws
/// nothing: Bevy 0.19's renderer logs "Use-after-free" errors for a mesh without vertices
/// (bevyengine/bevy#24874).
pub fn to_mesh(m: &SurfaceMesh) -> Mesh {
    if m.triangles.is_empty() {
        let mut mesh = Mesh::new(
            PrimitiveTopology::TriangleList,
            RenderAssetUsages::default(),
        );
        mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, vec![[0.0f32; 3]; 3]);
        mesh.insert_attribute(Mesh::ATTRIBUTE_NORMAL, vec![[0.0f32, 1.0, 0.0]; 3]);
        mesh.insert_indices(Indices::U32(vec![0, 1, 2]));
        return mesh;
    }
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

/// One reconstruction, timed.
fn rebuild(
    mut rec: Reconstructor,
    points: Vec<Vec3>,
    spacing: f32,
    settings: SurfaceSettings,
) -> Rebuilt {
    let start = Instant::now();
    let out = rec.reconstruct(&points, spacing, &settings);
    (rec, points, out, start.elapsed().as_secs_f32() * 1000.0)
}

/// Installs a finished rebuild's mesh (or its error) and keeps its buffers.
fn install(
    (rec, points, out, ms): Rebuilt,
    surface: &mut FluidSurface,
    work: &mut SurfaceWork,
    meshes: &mut Assets<Mesh>,
) {
    work.idle = Some((rec, points));
    match out {
        Ok(m) => {
            surface.triangles = m.triangles.len();
            if let Some(mut mesh) = meshes.get_mut(&surface.mesh) {
                *mesh = to_mesh(&m);
            }
            surface.last_ms = ms;
            surface.rebuilds += 1;
        }
        Err(e) => {
            tracing::warn!("fluid surface not rebuilt: {e}");
            surface.error = Some(e.to_string());
            surface.enabled = false;
        }
    }
}

fn rebuild_surface(
    mut surface: ResMut<FluidSurface>,
    mut work: ResMut<SurfaceWork>,
    mut meshes: ResMut<Assets<Mesh>>,
    fluid: Option<Res<FluidParticles>>,
    params: Option<Res<FluidParams>>,
) {
    let work = &mut *work;
    if let Some(task) = work.task.as_mut()
        && let Some(done) = check_ready(task)
    {
        work.task = None;
        install(done, &mut surface, work, &mut meshes);
    }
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
    // A background rebuild still running: this one is skipped (tried again next update).
    let Some((rec, mut points)) = work.idle.take().or_else(|| {
        work.task
            .is_none()
            .then(|| (Reconstructor::default(), Vec::new()))
    }) else {
        return;
    };
    surface.countdown = surface.every_frames.max(1) - 1;
    points.clear();
    points.extend_from_slice(&fluid.position);
    let (spacing, settings) = (params.spacing, surface.settings);
    // Without Bevy's task pools (no `TaskPoolPlugin`) the rebuild runs here.
    if let Some(pool) = AsyncComputeTaskPool::try_get().filter(|_| surface.background) {
        work.task = Some(pool.spawn(async move { rebuild(rec, points, spacing, settings) }));
    } else {
        install(
            rebuild(rec, points, spacing, settings),
            &mut surface,
            work,
            &mut meshes,
        );
    }
}
