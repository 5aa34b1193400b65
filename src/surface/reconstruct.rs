//! [`Reconstructor`]: splashsurf_lib's marching cubes over the particles' SPH density,
//! sorted into a canonical vertex order (feature `surface`).

use super::{SurfaceError, SurfaceMesh, SurfaceSettings};
use glam::Vec3;
use splashsurf_lib::nalgebra::Vector3;

/// A reusable reconstruction: splashsurf's buffers kept from frame to frame.
#[derive(Default)]
pub struct Reconstructor {
    work: splashsurf_lib::SurfaceReconstruction<i64, f32>,
    points: Vec<Vector3<f32>>,
}

impl Reconstructor {
    /// The surface of the fluid particles at `positions` of spacing `spacing` (m) and
    /// `settings` (checked). No particles give an empty mesh.
    pub fn reconstruct(
        &mut self,
        positions: &[Vec3],
        spacing: f32,
        settings: &SurfaceSettings,
    ) -> Result<SurfaceMesh, SurfaceError> {
        settings.check()?;
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(SurfaceError::Setting {
                field: "spacing",
                reason: format!("must be positive, got {spacing}"),
            });
        }
        if positions.is_empty() {
            return Ok(SurfaceMesh::default());
        }
        self.points.clear();
        self.points
            .extend(positions.iter().map(|p| Vector3::new(p.x, p.y, p.z)));
        // A particle of volume d^3 (splashsurf's particle volume is (2 r)^3).
        let mut params = splashsurf_lib::Parameters::new(
            0.5 * spacing,
            settings.smoothing * spacing,
            settings.cube_size * spacing,
        );
        params.iso_surface_threshold = settings.iso_threshold;
        // One thread: splashsurf's threads sum in an order that changes the last bits of
        // the vertices from run to run; frames are meshed in parallel instead
        // (`run::surfaces::reconstruct_run`).
        params.enable_multi_threading = false;
        splashsurf_lib::reconstruct_surface_inplace(&self.points, &params, &mut self.work)
            .map_err(|e| SurfaceError::Reconstruction(e.to_string()))?;
        let mesh = &self.work.mesh;
        let mut out = canonical(
            mesh.vertices.iter().map(|v| Vec3::new(v.x, v.y, v.z)),
            mesh.triangles.iter().map(|t| t.map(|i| i as u32)),
        );
        // Outward winding whatever the library's convention.
        if out.enclosed_volume() < 0.0 {
            for t in &mut out.triangles {
                t.swap(1, 2);
            }
        }
        out.normals = vertex_normals(&out.positions, &out.triangles);
        Ok(out)
    }
}

/// The mesh with its vertices sorted by position and its triangles by their vertices
/// (each rotated to start at its smallest index, the winding kept): splashsurf's vertex
/// order changes from run to run (its hash maps), the sorted mesh does not, so the same
/// frame gives the same file.
fn canonical(
    positions: impl Iterator<Item = Vec3>,
    triangles: impl Iterator<Item = [u32; 3]>,
) -> SurfaceMesh {
    let positions: Vec<Vec3> = positions.collect();
    let key = |p: Vec3| p.to_array().map(f32::to_bits);
    let mut order: Vec<u32> = (0..positions.len() as u32).collect();
    order.sort_unstable_by_key(|&i| key(positions[i as usize]));
    let mut new_index = vec![0u32; positions.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old as usize] = new as u32;
    }
    let mut triangles: Vec<[u32; 3]> = triangles
        .map(|t| {
            let [a, b, c] = t.map(|i| new_index[i as usize]);
            if a <= b && a <= c {
                [a, b, c]
            } else if b <= a && b <= c {
                [b, c, a]
            } else {
                [c, a, b]
            }
        })
        .collect();
    triangles.sort_unstable();
    SurfaceMesh {
        positions: order.iter().map(|&i| positions[i as usize]).collect(),
        normals: Vec::new(),
        triangles,
    }
}

/// Area-weighted vertex normals (unit; zero for a vertex of degenerate triangles only),
/// summed in triangle order.
fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let face = (b - a).cross(c - a);
        for i in t {
            n[*i as usize] += face;
        }
    }
    for v in &mut n {
        *v = v.normalize_or_zero();
    }
    n
}

/// [`Reconstructor::reconstruct`] with fresh buffers.
pub fn reconstruct(
    positions: &[Vec3],
    spacing: f32,
    settings: &SurfaceSettings,
) -> Result<SurfaceMesh, SurfaceError> {
    Reconstructor::default().reconstruct(positions, spacing, settings)
}
