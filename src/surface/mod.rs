//! Surface meshes of the fluid: the particles' SPH density on a marching-cubes grid and its
//! iso-surface, by `splashsurf_lib` (Löschner et al., the SPlisHSPlasH group's surface
//! reconstruction). [`reconstruct`] turns one frame's positions into a closed, indexed
//! triangle mesh with vertex normals ([`SurfaceMesh`]); `run::surfaces` does it for the
//! frames of a run folder (`fluid-morph surface DIR`, `run --surface`).
//!
//! Pure: positions in, a mesh out; nothing here knows the scene file or the ECS. The
//! settings and the mesh type are always built (the command line's defaults come from
//! them); the reconstruction itself needs the `surface` feature (splashsurf_lib).

#[cfg(feature = "surface")]
mod reconstruct;
#[cfg(feature = "surface")]
pub use reconstruct::{Reconstructor, reconstruct};

use glam::Vec3;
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
