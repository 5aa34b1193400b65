//! What a run leaves on disk: `frames/frame_NNNNN.ply` (the fluid in particle-id order,
//! whatever order the cell sort left the arrays in), `control/frame_NNNNN.ply` (the source
//! control particles, control scenes only), `metrics.csv` (a row a step), `run.ron` for
//! `fluid-morph render` / `surface`, and where asked for ([`RunFiles::enable_surfaces`],
//! feature `surface`) `surface/frame_NNNNN.{ply,obj}`, the fluid's surface mesh per frame;
//! for a scene with obstacles, `obstacles.{ply,obj}`, their surfaces once
//! ([`FluidScene::obstacle_surface`]), in the frames' coordinates.

use super::driver::RunEvent;
use super::metrics_csv;
use crate::io::ply;
use crate::metrics::MorphMetrics;
use crate::particles::{FluidParticles, SourceControlParticles};
use crate::resources::{SimulationClock, StepStats};
use crate::scene::FluidScene;
use bevy::prelude::World;
use glam::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file of a run's output could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct OutputError {
    /// The file or folder.
    pub path: PathBuf,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

fn at(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError {
        path: path.to_path_buf(),
        source,
    }
}

/// The obstacles' surface files a run writes beside `run.ron` (binary PLY with normals,
/// which `fluid-morph render` draws, and OBJ).
pub const OBSTACLE_FILES: [&str; 2] = ["obstacles.ply", "obstacles.obj"];

/// The output folder of a run, written as the run goes (see the module doc).
pub struct RunFiles {
    dir: PathBuf,
    frames: PathBuf,
    control: Option<PathBuf>,
    metrics_path: PathBuf,
    metrics: std::io::BufWriter<std::fs::File>,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
    last_morph: Option<MorphMetrics>,
    #[cfg(feature = "surface")]
    surfaces: Option<Surfaces>,
}

/// The surface meshes a run writes as it goes.
#[cfg(feature = "surface")]
struct Surfaces {
    dir: PathBuf,
    spacing: f32,
    settings: crate::surface::SurfaceSettings,
    formats: super::surfaces::MeshFormats,
    work: crate::surface::Reconstructor,
    triangles: usize,
}

impl RunFiles {
    /// Creates `out` with its `frames` (and, for a control scene, `control`) folder and
    /// the header of `metrics.csv`, writes `run.ron` for `scene` (read from `scene_file`)
    /// and frame 0 of `world`.
    pub fn create(
        out: &Path,
        world: &World,
        scene: &FluidScene,
        scene_file: &Path,
    ) -> Result<Self, OutputError> {
        let frames = out.join("frames");
        std::fs::create_dir_all(&frames).map_err(at(&frames))?;
        write_run_info(out, scene, scene_file)?;
        let obstacles = scene.obstacle_surface();
        let comment = format!("obstacles of {}", scene_file.display());
        for name in OBSTACLE_FILES {
            let path = out.join(name);
            match &obstacles {
                Some(m) => m.write_file(&path, &comment).map_err(at(&path))?,
                // An earlier run's obstacles in the same folder would be drawn with these
                // frames.
                None => match std::fs::remove_file(&path) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        return Err(at(&path)(e));
                    }
                    _ => {}
                },
            }
        }
        let metrics_path = out.join("metrics.csv");
        let mut metrics = std::io::BufWriter::new(
            std::fs::File::create(&metrics_path).map_err(at(&metrics_path))?,
        );
        let control = scene.control.is_some().then(|| out.join("control"));
        metrics_csv::write_header(&mut metrics, control.is_some()).map_err(at(&metrics_path))?;
        if let Some(c) = &control {
            std::fs::create_dir_all(c).map_err(at(c))?;
        }
        let mut files = Self {
            dir: out.to_path_buf(),
            frames,
            control,
            metrics_path,
            metrics,
            position: Vec::new(),
            velocity: Vec::new(),
            last_morph: None,
            #[cfg(feature = "surface")]
            surfaces: None,
        };
        files.frame(world, 0)?;
        Ok(files)
    }

    /// From now on also writes each frame's surface mesh, `surface/frame_NNNNN.{ply,obj}`
    /// (`formats`), for fluid of spacing `spacing`; frame 0's at once. A bad setting is an
    /// error before anything is written.
    #[cfg(feature = "surface")]
    pub fn enable_surfaces(
        &mut self,
        spacing: f32,
        settings: crate::surface::SurfaceSettings,
        formats: super::surfaces::MeshFormats,
    ) -> Result<(), super::surfaces::SurfaceRunError> {
        settings
            .check()
            .map_err(super::surfaces::SurfaceRunError::Setting)?;
        let dir = self.dir.join("surface");
        std::fs::create_dir_all(&dir).map_err(|source| {
            super::surfaces::SurfaceRunError::Write {
                path: dir.clone(),
                source,
            }
        })?;
        self.surfaces = Some(Surfaces {
            dir,
            spacing,
            settings,
            formats,
            work: Default::default(),
            triangles: 0,
        });
        Ok(self.surface(0)?)
    }

    /// Triangles in the surface meshes written so far (0 without surfaces).
    pub fn surface_triangles(&self) -> usize {
        #[cfg(feature = "surface")]
        if let Some(s) = &self.surfaces {
            return s.triangles;
        }
        0
    }

    /// Writes the surface of the frame just written, where surfaces are on.
    #[cfg(feature = "surface")]
    fn surface(&mut self, frame: u32) -> Result<(), OutputError> {
        let Some(s) = &mut self.surfaces else {
            return Ok(());
        };
        let mesh = s
            .work
            .reconstruct(&self.position, s.spacing, &s.settings)
            .map_err(|e| OutputError {
                path: s.dir.clone(),
                source: std::io::Error::other(e.to_string()),
            })?;
        s.triangles += mesh.triangles.len();
        super::surfaces::write_frame_mesh(&s.dir, frame, &mesh, s.formats)
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes what `event` calls for: a metrics row after a step (a control scene's morph
    /// columns measured on the last step of each frame), the frame files after a frame.
    pub fn record(&mut self, world: &World, event: RunEvent) -> Result<(), OutputError> {
        match event {
            RunEvent::Step { frame, last } => self.step(world, frame, last),
            RunEvent::Frame(f) => self.frame(world, f),
        }
    }

    fn step(&mut self, world: &World, frame: u32, last: bool) -> Result<(), OutputError> {
        let clock = world.resource::<SimulationClock>();
        let stats = world.resource::<StepStats>();
        let n = world.resource::<FluidParticles>().len();
        let morph = self.control.is_some();
        let m = &mut self.metrics;
        metrics_csv::write_row(m, clock, stats, n, morph).map_err(at(&self.metrics_path))?;
        if morph {
            let measured = if last { super::measure(world) } else { None };
            metrics_csv::write_morph_cells(m, measured.as_ref().map(|x| (frame, x)))
                .map_err(at(&self.metrics_path))?;
            if measured.is_some() {
                self.last_morph = measured;
            }
        }
        Ok(())
    }

    fn frame(&mut self, world: &World, frame: u32) -> Result<(), OutputError> {
        let fluid = world.resource::<FluidParticles>();
        let t = world.resource::<SimulationClock>().time;
        self.position.resize(fluid.len(), Vec3::ZERO);
        self.velocity.resize(fluid.len(), Vec3::ZERO);
        for k in 0..fluid.len() {
            let id = fluid.id[k] as usize;
            self.position[id] = fluid.position[k];
            self.velocity[id] = fluid.velocity[k];
        }
        let path = self.frames.join(format!("frame_{frame:05}.ply"));
        ply::write_points_file(
            &path,
            &self.position,
            &self.velocity,
            &format!("bevy_fluid_morph frame {frame} time {t:.6}"),
        )
        .map_err(at(&path))?;
        if let Some(dir) = &self.control {
            let cp = &world.resource::<SourceControlParticles>().0;
            let path = dir.join(format!("frame_{frame:05}.ply"));
            ply::write_points_file(
                &path,
                &cp.position,
                &cp.velocity,
                &format!("bevy_fluid_morph source control particles, frame {frame}"),
            )
            .map_err(at(&path))?;
        }
        #[cfg(feature = "surface")]
        self.surface(frame)?;
        Ok(())
    }

    /// The morph measures of the last frame written (control scenes).
    pub fn last_morph(&self) -> Option<MorphMetrics> {
        self.last_morph
    }

    /// Flushes `metrics.csv` (also when a run stopped early, so its rows up to the stop are
    /// on disk).
    pub fn flush(&mut self) -> Result<(), OutputError> {
        self.metrics.flush().map_err(at(&self.metrics_path))
    }
}

fn write_run_info(out: &Path, scene: &FluidScene, scene_file: &Path) -> Result<(), OutputError> {
    let info = super::RunInfo {
        scene: scene_file.display().to_string(),
        spacing: scene.fluid.spacing,
        container: (scene.container.min, scene.container.max),
        frame_rate: scene.time.frame_rate,
    };
    super::info::write_run_info(out, &info).map_err(|e| OutputError {
        path: out.join("run.ron"),
        source: std::io::Error::other(e.to_string()),
    })
}
