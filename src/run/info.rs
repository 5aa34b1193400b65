//! What a run folder holds for the tools that read it afterwards (`fluid-morph render`,
//! `surface`): `DIR/run.ron` ([`RunInfo`]) and the frames `DIR/frames/frame_NNNNN.ply`.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What is wrong with a run folder.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is not what the tools read.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field where there is one.
        message: String,
    },
    /// The run folder holds no frame.
    #[error("{0}: no frame_NNNNN.ply files (run `fluid-morph run` first)")]
    NoFrames(PathBuf),
}

/// What the tools need to know about a run, written by `fluid-morph run` as `DIR/run.ron`
/// next to the frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The scene file the run used.
    pub scene: String,
    /// Fluid particle spacing (m): discs are drawn with this diameter, surfaces are
    /// reconstructed at this particle size.
    pub spacing: f32,
    /// Container corners (m).
    pub container: (Vec3, Vec3),
    /// Frames per simulated second.
    pub frame_rate: f32,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunFolderError + '_ {
    move |source| RunFolderError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads and checks `DIR/run.ron`.
pub fn read_run_info(dir: &Path) -> Result<RunInfo, RunFolderError> {
    let path = dir.join("run.ron");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let info: RunInfo = ron::from_str(&text).map_err(|e| RunFolderError::Invalid {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let bad = |field: &str, m: String| RunFolderError::Invalid {
        path: path.clone(),
        message: format!("{field}: {m}"),
    };
    if !(info.spacing.is_finite() && info.spacing > 0.0) {
        return Err(bad(
            "spacing",
            format!("must be positive, got {}", info.spacing),
        ));
    }
    let (lo, hi) = info.container;
    if !(lo.is_finite() && hi.is_finite() && hi.cmpgt(lo).all()) {
        return Err(bad(
            "container",
            format!("must be finite with max > min, got {lo} .. {hi}"),
        ));
    }
    Ok(info)
}

/// Writes `DIR/run.ron` (atomically).
pub fn write_run_info(dir: &Path, info: &RunInfo) -> Result<(), RunFolderError> {
    let path = dir.join("run.ron");
    let text = ron::ser::to_string_pretty(info, Default::default()).map_err(|e| {
        RunFolderError::Invalid {
            path: path.clone(),
            message: e.to_string(),
        }
    })?;
    crate::io::write_atomic(&path, |w| std::io::Write::write_all(w, text.as_bytes()))
        .map_err(io(&path))
}

/// The frame files `DIR/frames/frame_NNNNN.ply`, in frame order.
pub fn frame_files(dir: &Path) -> Result<Vec<PathBuf>, RunFolderError> {
    let frames = dir.join("frames");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&frames)
        .map_err(io(&frames))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("frame_") && n.ends_with(".ply"))
        })
        .collect();
    v.sort();
    if v.is_empty() {
        return Err(RunFolderError::NoFrames(frames));
    }
    Ok(v)
}

/// The positions and velocities of one frame file.
pub fn read_frame(path: &Path) -> Result<(Vec<Vec3>, Vec<Vec3>), RunFolderError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    crate::io::ply::read_points(&bytes).map_err(|e| RunFolderError::Invalid {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
