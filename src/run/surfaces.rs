//! Surfaces for the frames of a run folder: `DIR/frames/frame_NNNNN.ply` in,
//! `DIR/surface/frame_NNNNN.{ply,obj}` out (`fluid-morph surface DIR`).

use super::{OutputError, RunFolderError};
use crate::surface::{Reconstructor, SurfaceError, SurfaceMesh, SurfaceSettings};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which mesh files to write per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeshFormats {
    /// `frame_NNNNN.ply` (binary, with normals).
    pub ply: bool,
    /// `frame_NNNNN.obj` (text, with normals).
    pub obj: bool,
}

impl Default for MeshFormats {
    fn default() -> Self {
        Self {
            ply: true,
            obj: true,
        }
    }
}

/// Why the surfaces of a run could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SurfaceRunError {
    /// The run folder is missing a file or holds a bad one.
    #[error(transparent)]
    Folder(#[from] RunFolderError),
    /// A frame's surface could not be reconstructed.
    #[error("{path}: {source}")]
    Surface {
        /// The frame file.
        path: PathBuf,
        /// The cause.
        source: SurfaceError,
    },
    /// A setting is out of range.
    #[error(transparent)]
    Setting(SurfaceError),
    /// A mesh file could not be written.
    #[error("{path}: {source}")]
    Write {
        /// The mesh file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// What [`reconstruct_run`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSummary {
    /// Frames meshed.
    pub frames: usize,
    /// The folder the meshes are in (`DIR/surface`).
    pub dir: PathBuf,
    /// Triangles in all frames together, and in the largest one.
    pub triangles: (usize, usize),
    /// Wall seconds spent.
    pub seconds: f64,
}

impl From<OutputError> for SurfaceRunError {
    fn from(e: OutputError) -> Self {
        SurfaceRunError::Write {
            path: e.path,
            source: e.source,
        }
    }
}

/// Writes one frame's mesh as `dir/frame_NNNNN.{ply,obj}` (the formats asked for), with
/// the same comment from `run --surface` and from `surface DIR`, so the two write the same
/// bytes.
pub fn write_frame_mesh(
    dir: &Path,
    frame: u32,
    mesh: &SurfaceMesh,
    formats: MeshFormats,
) -> Result<(), OutputError> {
    let comment = format!("bevy_fluid_morph surface, frame {frame}");
    for (on, ext) in [(formats.ply, "ply"), (formats.obj, "obj")] {
        if on {
            let path = dir.join(format!("frame_{frame:05}.{ext}"));
            mesh.write_file(&path, &comment)
                .map_err(|source| OutputError { path, source })?;
        }
    }
    Ok(())
}

/// Meshes every frame of the run in `dir` into `dir/surface`, calling `progress(done,
/// total)` after each.
pub fn reconstruct_run(
    dir: &Path,
    settings: &SurfaceSettings,
    formats: MeshFormats,
    mut progress: impl FnMut(usize, usize),
) -> Result<SurfaceSummary, SurfaceRunError> {
    settings.check().map_err(SurfaceRunError::Setting)?;
    let start = Instant::now();
    let info = crate::run::info::read_run_info(dir)?;
    let frames = crate::run::info::frame_files(dir)?;
    let out = dir.join("surface");
    std::fs::create_dir_all(&out).map_err(|source| SurfaceRunError::Write {
        path: out.clone(),
        source,
    })?;
    // Each frame on one thread (a deterministic mesh), several frames at once, each thread
    // slot keeping its reconstructor's buffers from frame to frame.
    let mesh_one =
        |rec: &mut Reconstructor, k: usize, path: &PathBuf| -> Result<usize, SurfaceRunError> {
            let (positions, _) = crate::run::info::read_frame(path)?;
            let mesh = rec
                .reconstruct(&positions, info.spacing, settings)
                .map_err(|source| SurfaceRunError::Surface {
                    path: path.clone(),
                    source,
                })?;
            let frame = frame_number(path).unwrap_or(k as u32);
            write_frame_mesh(&out, frame, &mesh, formats)?;
            Ok(mesh.triangles.len())
        };
    let batch = crate::parallel::threads().max(1);
    let (mut total, mut largest, mut done) = (0, 0, 0);
    type Slot = (Reconstructor, Option<Result<usize, SurfaceRunError>>);
    let mut slots: Vec<Slot> = (0..batch).map(|_| Default::default()).collect();
    for (c, chunk) in frames.chunks(batch).enumerate() {
        crate::parallel::for_each_task_mut(&mut slots[..chunk.len()], |i, (rec, n)| {
            *n = Some(mesh_one(rec, c * batch + i, &chunk[i]));
        });
        for n in slots.iter_mut().filter_map(|(_, n)| n.take()) {
            let n = n?;
            total += n;
            largest = largest.max(n);
        }
        done += chunk.len();
        progress(done, frames.len());
    }
    Ok(SurfaceSummary {
        frames: frames.len(),
        dir: out,
        triangles: (total, largest),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// `NNNNN` of `.../frame_NNNNN.ply`.
fn frame_number(path: &Path) -> Option<u32> {
    path.file_stem()?
        .to_str()?
        .strip_prefix("frame_")?
        .parse()
        .ok()
}
