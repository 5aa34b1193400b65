//! Surface meshes of the fluid: the particles' SPH density on a marching-cubes grid and its
//! iso-surface, by `splashsurf_lib` (Löschner et al., the SPlisHSPlasH group's surface
//! reconstruction). [`reconstruct`] turns one frame's positions into a closed, indexed
//! triangle mesh with vertex normals ([`SurfaceMesh`]); `run::surfaces` does it for the
//! frames of a run folder (`fluid-morph surface DIR`, `run --surface`).
//!
//! Pure: positions in, a mesh out; nothing here knows the scene file or the ECS.

use glam::Vec3;
use splashsurf_lib::nalgebra::Vector3;
use std::io::{self, Write};
use std::path::Path;

/// How a surface is reconstructed, in units of the particle spacing `d` (so one setting
/// fits every resolution).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSettings {
    /// The compact support radius of the reconstruction's kernel over `d` (default 3; the
    /// simulation's own `h = 2 d` shows every particle as a bump): larger is smoother and
    /// rounder, and closes gaps.
    pub smoothing: f32,
    /// The marching-cubes cell size over `d` (default 0.5): smaller gives finer meshes,
    /// about 8x the triangles for half the size.
    pub cube_size: f32,
    /// The iso-value as a fraction of the rest density (default 0.6, splashsurf's).
    pub iso_threshold: f32,
}

impl Default for SurfaceSettings {
    fn default() -> Self {
        Self {
            smoothing: 3.0,
            cube_size: 0.5,
            iso_threshold: 0.6,
        }
    }
}

/// Why a surface could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SurfaceError {
    /// A setting is out of range.
    #[error("{field}: {reason}")]
    Setting {
        /// The setting (its CLI option name).
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// splashsurf_lib refused the particles.
    #[error("surface reconstruction failed: {0}")]
    Reconstruction(String),
}

impl SurfaceSettings {
    /// Checks every setting: finite and in a range that makes a mesh of sensible size.
    pub fn check(&self) -> Result<(), SurfaceError> {
        let range = |field, v: f32, lo: f32, hi: f32| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(SurfaceError::Setting {
                    field,
                    reason: format!("{v} is outside {lo}..={hi}"),
                })
            }
        };
        range("smoothing", self.smoothing, 1.0, 6.0)?;
        range("cube-size", self.cube_size, 0.1, 2.0)?;
        range("iso-threshold", self.iso_threshold, 0.05, 0.95)
    }
}

/// An indexed triangle mesh with one normal per vertex (unit, pointing out of the fluid);
/// triangles wind counter-clockwise seen from outside.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions (m).
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, outwards.
    pub normals: Vec<Vec3>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl SurfaceMesh {
    /// The volume the mesh encloses (m^3, divergence theorem; positive for outward
    /// winding).
    pub fn enclosed_volume(&self) -> f64 {
        crate::io::mesh::signed_volume(&self.positions, &self.triangles)
    }

    /// Edges not shared by exactly two triangles (0 for a closed, manifold mesh).
    pub fn open_edges(&self) -> usize {
        let mut edges: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        edges.sort_unstable();
        let mut open = 0;
        let mut k = 0;
        while k < edges.len() {
            let mut n = 1;
            while k + n < edges.len() && edges[k + n] == edges[k] {
                n += 1;
            }
            if n != 2 {
                open += 1;
            }
            k += n;
        }
        open
    }

    /// Writes binary little-endian PLY: `x y z nx ny nz` per vertex, a list of vertex
    /// indices per face.
    pub fn write_ply<W: Write>(&self, w: &mut W, comment: &str) -> io::Result<()> {
        write!(
            w,
            "ply\nformat binary_little_endian 1.0\ncomment {}\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\n\
             element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
            comment.replace('\n', " "),
            self.positions.len(),
            self.triangles.len()
        )?;
        for (p, n) in self.positions.iter().zip(&self.normals) {
            for v in [p.x, p.y, p.z, n.x, n.y, n.z] {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        for t in &self.triangles {
            w.write_all(&[3u8])?;
            for i in t {
                w.write_all(&i.to_le_bytes())?;
            }
        }
        Ok(())
    }

    /// Writes Wavefront OBJ: `v`, `vn` and `f a//a b//b c//c` lines (1-based).
    pub fn write_obj<W: Write>(&self, w: &mut W, comment: &str) -> io::Result<()> {
        writeln!(w, "# {}", comment.replace('\n', " "))?;
        for p in &self.positions {
            writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
        }
        for n in &self.normals {
            writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
        }
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| i + 1);
            writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
        }
        Ok(())
    }

    /// Writes the mesh to `path` as PLY or OBJ (by its extension), atomically.
    pub fn write_file(&self, path: &Path, comment: &str) -> io::Result<()> {
        let obj = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
        crate::io::write_atomic(path, |w| {
            if obj {
                self.write_obj(w, comment)
            } else {
                self.write_ply(w, comment)
            }
        })
    }
}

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
