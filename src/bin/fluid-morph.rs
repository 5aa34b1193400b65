//! `fluid-morph`: run fluid scenes headless and write frames and metrics.
//!
//! ```text
//! fluid-morph                      run the bundled default scene into out/default, with pictures
//! fluid-morph run SCENE [--out DIR] [--frames N] [--threads T] [--max-particles N]
//! fluid-morph check SCENE          validate a scene and print what it would allocate
//! fluid-morph voxelize MESH_OR_SHAPE --spacing S [--size L] [--out POINTS.ply]
//!                                  control-particle lattice of a mesh or analytic shape
//! fluid-morph validate [--solver dfsph|wcsph] [--resolution N] [--friction NU] [--boundary B]
//!                                  dam break against Martin & Moyce (1952)
//! fluid-morph render DIR [--width W] [--height H] [--sheet-frames N] [--gif-width W] [--control]
//!                                  PNG frames, contact sheet and GIF of a run (CPU)
//! fluid-morph plot DIR             PNG line plots of DIR/metrics.csv
//! ```

use bevy::prelude::*;
use bevy_fluid_morph::io::ply;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::preview::RenderOptions;
use bevy_fluid_morph::run::{Halted, OutputError, Run, RunEvent, RunFiles};
use bevy_fluid_morph::surface::SurfaceSettings;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

const DEFAULT_SCENE: &str = "scenes/bunny_morph.fluid.ron";

/// Run SPH fluid-morph scenes headless: frames, metrics, surfaces and pictures.
///
/// Without a command, runs the bundled default scene (scenes/bunny_morph.fluid.ron) into
/// out/default, then renders and plots it (as `run --preview`).
#[derive(Parser)]
#[command(name = "fluid-morph", version, about, long_about = None, after_help = AFTER_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

const AFTER_HELP: &str = "run writes DIR/frames/frame_NNNNN.ply (binary PLY: x y z vx vy vz, in \
particle id order), DIR/metrics.csv (one row per step) and DIR/run.ron; with --surface also \
DIR/surface/frame_NNNNN.{ply,obj}. Exit status 0 on success, 2 on any error.";

#[derive(Subcommand)]
enum Command {
    /// Run a scene headless.
    Run(RunArgs),
    /// Validate a scene and print its particle counts.
    Check(CheckArgs),
    /// Lattice points inside a mesh (.obj/.stl/.gltf/.glb) or an analytic shape, e.g.
    /// 'Torus(major_radius: 0.2, minor_radius: 0.05)'.
    Voxelize(VoxelizeArgs),
    /// Collapse a water column and compare its surge front with Martin & Moyce (1952).
    Validate(ValidateArgs),
    /// Draw the frames of a run without a GPU: DIR/png/*.png, DIR/contact_sheet.png and
    /// DIR/morph.gif.
    Render(RenderArgs),
    /// Line plots of DIR/metrics.csv into DIR/plots/*.png.
    Plot {
        /// The run folder (from `fluid-morph run`).
        dir: PathBuf,
    },
    /// Surface meshes of the frames of a run: DIR/surface/frame_NNNNN.{ply,obj}.
    Surface(SurfaceArgs),
}

#[derive(Args, Clone)]
struct SceneArgs {
    /// The scene file (.fluid.ron).
    scene: PathBuf,
    /// Particle budget.
    #[arg(long, value_name = "N", default_value_t = SimulationLimits::default().max_particles)]
    max_particles: u64,
    /// Folder the scene's mesh files must lie in; an absolute mesh path or one leading
    /// outside it is refused.
    #[arg(long, value_name = "DIR", default_value = ".")]
    asset_root: PathBuf,
}

impl SceneArgs {
    fn limits(&self) -> SimulationLimits {
        SimulationLimits {
            max_particles: self.max_particles,
            ..SimulationLimits::default()
        }
    }
}

#[derive(Args, Clone)]
struct CheckArgs {
    #[command(flatten)]
    scene: SceneArgs,
}

#[derive(Args, Clone)]
struct RunArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Output folder (default: out/ and the scene file's stem, e.g. out/dam_break).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Number of frames after frame 0 (default: scene duration x frame rate).
    #[arg(long, value_name = "N")]
    frames: Option<u32>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u32).range(1..))]
    threads: Option<u32>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Afterwards render and plot the run (as `render DIR` and `plot DIR`).
    #[arg(long)]
    preview: bool,
    /// Solver tolerance and CFL factor of the trade-off study, instead of the scene's own.
    #[arg(long, value_enum, value_name = "Q", ignore_case = true)]
    quality: Option<QualityArg>,
    /// Also write each frame's surface mesh (DIR/surface), as `surface DIR` would.
    #[arg(long)]
    surface: bool,
    #[command(flatten)]
    surface_settings: SurfaceOptions,
    /// Time each stage of the step and print its ms a step and share in the summary.
    #[arg(long)]
    timings: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum QualityArg {
    Preview,
    Balanced,
    Accurate,
}

impl From<QualityArg> for Quality {
    fn from(q: QualityArg) -> Self {
        match q {
            QualityArg::Preview => Quality::Preview,
            QualityArg::Balanced => Quality::Balanced,
            QualityArg::Accurate => Quality::Accurate,
        }
    }
}

/// The surface reconstruction's settings, in particle spacings.
#[derive(Args, Clone, Copy)]
struct SurfaceOptions {
    /// Surface kernel support over the particle spacing (larger: smoother, rounder).
    #[arg(long, value_name = "S", default_value_t = SurfaceSettings::default().smoothing)]
    smoothing: f32,
    /// Marching-cubes cell size over the particle spacing (smaller: finer, more triangles).
    #[arg(long = "cube-size", value_name = "C", default_value_t = SurfaceSettings::default().cube_size)]
    cube_size: f32,
    /// Iso-surface density as a fraction of the rest density.
    #[arg(long = "iso-threshold", value_name = "F", default_value_t = SurfaceSettings::default().iso_threshold)]
    iso_threshold: f32,
}

#[cfg(feature = "surface")]
impl SurfaceOptions {
    fn settings(&self) -> SurfaceSettings {
        SurfaceSettings {
            smoothing: self.smoothing,
            cube_size: self.cube_size,
            iso_threshold: self.iso_threshold,
        }
    }
}

#[derive(Args)]
struct SurfaceArgs {
    /// The run folder (from `fluid-morph run`).
    dir: PathBuf,
    #[command(flatten)]
    settings: SurfaceOptions,
    /// Mesh files to write per frame.
    #[arg(long, value_enum, default_value = "both")]
    format: MeshFormatArg,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum MeshFormatArg {
    Ply,
    Obj,
    Both,
}

#[derive(Args)]
struct VoxelizeArgs {
    /// A mesh file (.obj/.stl/.gltf/.glb) or an analytic shape in RON.
    shape: String,
    /// Lattice spacing (m).
    #[arg(long, value_name = "S")]
    spacing: f32,
    /// Meshes: rescale so the largest extent is L (m).
    #[arg(long, value_name = "L")]
    size: Option<f32>,
    /// Write the points (binary PLY).
    #[arg(long, value_name = "FILE.ply")]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct ValidateArgs {
    /// Solver.
    #[arg(long, value_enum, default_value = "dfsph")]
    solver: SolverArg,
    /// Particles across the column width.
    #[arg(long, value_name = "N", default_value_t = 24,
          value_parser = clap::value_parser!(u32).range(4..=200))]
    resolution: u32,
    /// Wall friction (m^2/s; default: the scene default, 5e-5).
    #[arg(long, value_name = "NU")]
    friction: Option<f32>,
    /// Wall representation.
    #[arg(long, value_enum, default_value = "density-map")]
    boundary: BoundaryArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum SolverArg {
    Dfsph,
    Wcsph,
}

#[derive(Clone, Copy, ValueEnum)]
enum BoundaryArg {
    DensityMap,
    Akinci,
}

#[derive(Args)]
struct RenderArgs {
    /// The run folder (from `fluid-morph run`).
    dir: PathBuf,
    /// Frame width in pixels.
    #[arg(long, value_name = "W", default_value_t = RenderOptions::default().width)]
    width: u32,
    /// Frame height in pixels.
    #[arg(long, value_name = "H", default_value_t = RenderOptions::default().height)]
    height: u32,
    /// Frames on the contact sheet, 4 across.
    #[arg(long, value_name = "N", default_value_t = RenderOptions::default().sheet_frames)]
    sheet_frames: u32,
    /// Width of morph.gif.
    #[arg(long, value_name = "W", default_value_t = RenderOptions::default().gif_width)]
    gif_width: u32,
    /// Also draw the source control particles (orange).
    #[arg(long)]
    control: bool,
}

fn default_scene_path() -> PathBuf {
    let local = PathBuf::from(DEFAULT_SCENE);
    if local.exists() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_SCENE)
    }
}

/// `run` of the bundled default scene into out/default with surfaces (where built) and
/// pictures (where built), every other option at its command-line default: the defaults
/// live in the clap attributes above only.
fn default_run() -> RunArgs {
    let scene = default_scene_path().into_os_string();
    let mut args: Vec<std::ffi::OsString> = vec!["fluid-morph".into(), "run".into(), scene];
    args.extend(["--out", "out/default"].map(Into::into));
    let Some(Command::Run(mut a)) = Cli::parse_from(args).command else {
        unreachable!("the arguments above are a `run` command")
    };
    a.preview = cfg!(feature = "pictures");
    a.surface = cfg!(feature = "surface");
    a
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(default_run()),
        Some(Command::Run(a)) => run(a),
        Some(Command::Check(a)) => check(&a.scene),
        Some(Command::Validate(a)) => validate(a),
        Some(Command::Voxelize(a)) => voxelize(a),
        Some(Command::Render(a)) => render(a),
        Some(Command::Plot { dir }) => plot(&dir),
        Some(Command::Surface(a)) => surface(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn check(args: &SceneArgs) -> Result<(), String> {
    let (path, limits) = (args.scene.as_path(), args.limits());
    let scene = FluidScene::load_in(path, &args.asset_root, &limits).map_err(|e| e.to_string())?;
    let sim = SimulationResources::build(&scene).map_err(|e| format!("{}: {e}", path.display()))?;
    println!(
        "{}: ok: {} fluid particles, {} boundary particles ({} of them on obstacles), {} grid cells, about {:.1} MiB of heap (estimate; budget {:.0} MiB)",
        path.display(),
        sim.fluid.len(),
        sim.boundary.position.len(),
        sim.counts.obstacle_boundary,
        sim.counts.grid_cells,
        sim.counts.estimated_bytes as f64 / (1 << 20) as f64,
        limits.max_memory_bytes as f64 / (1 << 20) as f64
    );
    let walls = match scene.boundary.method {
        bevy_fluid_morph::scene::BoundaryMethod::DensityMap => {
            format!(
                "implicit (density maps: {})",
                wall_summary(&sim.boundary.walls.counts())
            )
        }
        bevy_fluid_morph::scene::BoundaryMethod::Akinci => "Akinci boundary particles".into(),
    };
    println!(
        "walls: {walls}, wall friction {} m^2/s",
        scene.boundary.friction
    );
    if let Some((state, source, target)) = &sim.control {
        let (mean, max) = state.matching.travel(&source.0.position);
        println!(
            "control: {} source and {} target control particles (r = {:.2}), {} targets in sequence, travel mean {mean:.4} m, max {max:.4} m",
            source.0.position.len(),
            target.0.position.len(),
            target.0.position.len() as f64 / source.0.position.len() as f64,
            state.sequence.len()
        );
    }
    Ok(())
}

/// `check`'s line on the implicit walls: what the map holds and its bytes.
fn wall_summary(c: &bevy_fluid_morph::boundary::WallCounts) -> String {
    let plural = |n: usize, one: &str| format!("{n} {one}{}", if n == 1 { "" } else { "s" });
    let mut parts = Vec::new();
    if c.container {
        parts.push("the container".to_string());
    }
    if c.boxes > 0 {
        parts.push(plural(c.boxes, "box obstacle"));
    }
    if c.spheres > 0 {
        parts.push(plural(c.spheres, "sphere obstacle"));
    }
    if c.fields > 0 {
        parts.push(format!(
            "{} ({} bricks, {} nodes)",
            plural(c.fields, "distance-field obstacle"),
            c.field_bricks,
            c.field_nodes
        ));
    }
    if parts.is_empty() {
        parts.push("no wall".into());
    }
    format!(
        "{}; {:.2} MiB",
        parts.join(", "),
        c.heap_bytes as f64 / (1 << 20) as f64
    )
}

fn voxelize(a: VoxelizeArgs) -> Result<(), String> {
    use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
    use bevy_fluid_morph::morph::voxelize::{lattice_volume, voxelize};
    let VoxelizeArgs {
        shape: input,
        spacing,
        size,
        out,
    } = a;
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(format!(
            "--spacing must be a positive number, got {spacing}"
        ));
    }
    let lower = input.to_ascii_lowercase();
    let shape = if [".obj", ".stl", ".gltf", ".glb"]
        .iter()
        .any(|e| lower.ends_with(e))
    {
        ShapeKind::Mesh {
            path: input.clone(),
            size,
        }
    } else {
        if size.is_some() {
            return Err("--size applies to meshes only".into());
        }
        ron::from_str::<ShapeKind>(&input).map_err(|e| {
            format!("`{input}` is neither a mesh file (.obj/.stl/.gltf/.glb) nor a shape: {e}")
        })?
    };
    let spec = ShapeSpec {
        kind: shape,
        translation: Vec3::ZERO,
        rotation_degrees: Vec3::ZERO,
        scale: 1.0,
    };
    spec.check()
        .map_err(|e| format!("{input}: {}: {}", e.field, e.reason))?;
    let start = Instant::now();
    let prepared = spec.prepare(Path::new("")).map_err(|e| e.to_string())?;
    let limits = SimulationLimits::default();
    let points =
        voxelize(&prepared, spacing, limits.max_grid_cells).map_err(|e| format!("{input}: {e}"))?;
    let secs = start.elapsed().as_secs_f64();
    let (lo, hi) = prepared.bounds();
    println!("shape          {input}");
    println!("bounds         {lo} .. {hi} (m)");
    println!("points         {} at spacing {spacing} m", points.len());
    println!(
        "volume         {:.6} m^3 (points x spacing^3)",
        lattice_volume(points.len(), spacing)
    );
    if let Some(v) = prepared.analytic_volume() {
        println!("exact volume   {v:.6} m^3");
    }
    println!("time           {secs:.2} s");
    if let Some(path) = out {
        ply::write_points_file(
            &path,
            &points,
            &vec![Vec3::ZERO; points.len()],
            &format!("voxelized {input} at spacing {spacing}"),
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
        println!("written        {}", path.display());
    }
    Ok(())
}

fn validate(a: ValidateArgs) -> Result<(), String> {
    use bevy_fluid_morph::scene::{BoundaryMethod, SolverSpec};
    use bevy_fluid_morph::validation::martin_moyce::{ColumnSetup, MAX_TIME_ORIGIN, run};
    let mut setup = ColumnSetup {
        solver: match a.solver {
            SolverArg::Dfsph => SolverSpec::default(),
            SolverArg::Wcsph => SolverSpec::wcsph(),
        },
        resolution: a.resolution,
        ..ColumnSetup::default()
    };
    if let Some(nu) = a.friction {
        if !(nu.is_finite() && nu >= 0.0) {
            return Err(format!("--friction: {nu} is not a finite value >= 0"));
        }
        setup.boundary.friction = nu;
    }
    setup.boundary.method = match a.boundary {
        BoundaryArg::DensityMap => BoundaryMethod::DensityMap,
        BoundaryArg::Akinci => BoundaryMethod::Akinci,
    };
    let start = Instant::now();
    let r = run(&setup, |_| {});
    println!(
        "Martin & Moyce (1952), n^2 = 2: {} particles, a / {}, {} steps in {:.1} s",
        r.particles,
        setup.resolution,
        r.steps,
        start.elapsed().as_secs_f64()
    );
    println!(
        "    T   Z exp   Z sim   error   Z sim (T - {:.2})   error",
        r.time_origin
    );
    for (raw, fit) in r.rows.iter().zip(&r.fitted_rows) {
        println!(
            "{:5.2}  {:6.3}  {:6.3}  {:+5.1} %  {:17.3}  {:+5.1} %",
            raw.t,
            raw.measured,
            raw.simulated,
            raw.relative_error() * 100.0,
            fit.simulated,
            fit.relative_error() * 100.0
        );
    }
    let (vs, ve) = r.speed(1.98, 3.33);
    println!(
        "worst error {:.1} %; with the release delay T0 = {:.2} fitted (0..{MAX_TIME_ORIGIN}) {:.1} %",
        r.worst() * 100.0,
        r.time_origin,
        r.worst_fitted() * 100.0
    );
    println!(
        "from T = 1.4 on, same time origin: worst error {:.1} %",
        r.worst_from(1.4) * 100.0
    );
    println!("front speed dZ/dT over T 1.98-3.33: simulated {vs:.3}, experiment {ve:.3}");
    println!(
        "walls: {} position guard corrections, closest approach {:.2} spacings",
        r.corrections, r.closest_wall
    );
    if r.worst_fitted() < 0.10 {
        println!("PASS: within 10 % of the experiment");
        Ok(())
    } else {
        Err(format!(
            "FAIL: {:.1} % off the experiment",
            r.worst_fitted() * 100.0
        ))
    }
}

fn run(args: RunArgs) -> Result<(), String> {
    let limits = args.scene.limits();
    let scene_path = args.scene.scene.clone();
    let mut scene = FluidScene::load_in(&scene_path, &args.scene.asset_root, &limits)
        .map_err(|e| e.to_string())?;
    if let Some(q) = args.quality {
        let mut s = scene.into_scene();
        s.apply_quality(q.into());
        scene = s
            .validated(&scene_path.display().to_string(), &limits)
            .map_err(|e| e.to_string())?;
    }
    #[cfg(feature = "surface")]
    let surface_settings = args.surface_settings.settings();
    #[cfg(feature = "surface")]
    if args.surface {
        surface_settings.check().map_err(|e| format!("--{e}"))?;
    }
    #[cfg(not(feature = "surface"))]
    if args.surface {
        return Err(NO_SURFACE.into());
    }
    if let Some(t) = args.threads {
        rayon_threads(t as usize)?;
    }
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = scene_path
            .file_name()
            .and_then(|s| s.to_str())
            .map(|s| {
                s.trim_end_matches(".fluid.ron")
                    .trim_end_matches(".ron")
                    .to_string()
            })
            .unwrap_or_else(|| "scene".into());
        PathBuf::from("out").join(stem)
    });
    let fps = scene.time.frame_rate as f64;
    let frames = match args.frames {
        Some(f) => f,
        None => (scene.time.duration as f64 * fps).round().max(1.0) as u32,
    };
    let sim =
        SimulationResources::build(&scene).map_err(|e| format!("{}: {e}", scene_path.display()))?;
    let mut run = Run::new(sim);
    if args.timings {
        bevy_fluid_morph::enable_stage_timings(run.world_mut());
    }
    let mut files =
        RunFiles::create(&out, run.world(), &scene, &scene_path).map_err(|e| e.to_string())?;
    #[cfg(feature = "surface")]
    if args.surface {
        files
            .enable_surfaces(
                scene.fluid.spacing,
                surface_settings,
                bevy_fluid_morph::run::surfaces::MeshFormats::default(),
            )
            .map_err(|e| e.to_string())?;
    }
    let start = Instant::now();
    let bar = Progress::new(frames as u64, "frames", args.quiet);
    let result = run.frames(frames, fps, |w, event| -> Result<(), RunStop> {
        files.record(w, event)?;
        if let RunEvent::Frame(frame) = event {
            let clock = w.resource::<SimulationClock>();
            bar.set(
                frame as u64,
                format!(
                    "t = {:.3} s, {} steps, {:.1} steps/s",
                    clock.time,
                    clock.steps,
                    clock.steps as f64 / start.elapsed().as_secs_f64().max(1e-9)
                ),
            );
        }
        Ok(())
    });
    bar.finish();
    files.flush().map_err(|e| e.to_string())?;
    match result {
        Ok(()) => {}
        Err(RunStop::Halted(h)) => {
            return Err(format!(
                "{}: the simulation halted: {} (frames 0..={} and metrics.csv up to the halt \
                 are in {})",
                scene_path.display(),
                h.reason,
                run.frames_done(),
                out.display()
            ));
        }
        Err(RunStop::Output(e)) => return Err(e.to_string()),
    }
    let steps = run.steps();
    let (n, boundary) = (run.fluid_count(), run.boundary_count());
    let wall = start.elapsed().as_secs_f64();
    let (err_mean, err_max) = run.density_error();
    let last_morph = files.last_morph();
    let w = run.world();
    let clock = w.resource::<SimulationClock>();
    let stats = w.resource::<StepStats>();
    println!("scene          {}", scene_path.display());
    println!("particles      {n} fluid, {boundary} boundary");
    println!("steps          {steps}");
    println!("simulated      {:.4} s in {frames} frames", clock.time);
    println!("wall time      {wall:.2} s");
    println!("steps/s        {:.1}", steps as f64 / wall.max(1e-9));
    println!("sim s / wall s {:.4}", clock.time / wall.max(1e-9));
    println!("density error  {err_mean:.3} % average over steps, {err_max:.3} % max");
    println!(
        "guard          {} CFL violations, {} boundary corrections, {} coincident particles separated",
        stats.cfl_violations, stats.boundary_corrections, stats.coincident_separated
    );
    if let Some(t) = w.get_resource::<bevy_fluid_morph::StageTimings>() {
        println!(
            "stages         a step over {} steps: {}",
            t.steps,
            t.summary()
        );
    }
    if let Some(m) = last_morph {
        println!(
            "morph          target {} at progress {:.3}: fill ratio {:.3}, {} leaked, Chamfer {:.4} m, detail {:.3e} J/kg, mean vorticity {:.2} 1/s",
            m.target,
            m.progress,
            m.fill_ratio,
            m.leaked,
            m.chamfer,
            m.detail_energy,
            m.mean_vorticity
        );
    }
    if args.surface {
        println!(
            "surface        {} triangles per frame on average in {}",
            files.surface_triangles() / (frames as usize + 1),
            out.join("surface").display()
        );
    }
    println!("output         {}", out.display());
    if args.preview {
        #[cfg(feature = "pictures")]
        render_dir(&out, &RenderOptions::default())?;
        #[cfg(not(feature = "pictures"))]
        return Err(NO_PICTURES.into());
        #[cfg(feature = "pictures")]
        plot(&out)?;
    }
    Ok(())
}

#[cfg(not(feature = "surface"))]
const NO_SURFACE: &str = "this fluid-morph was built without the `surface` feature";

#[cfg(not(feature = "surface"))]
fn surface(_: SurfaceArgs) -> Result<(), String> {
    Err(NO_SURFACE.into())
}

#[cfg(feature = "surface")]
fn surface(a: SurfaceArgs) -> Result<(), String> {
    use bevy_fluid_morph::run::surfaces::{MeshFormats, reconstruct_run};
    let formats = match a.format {
        MeshFormatArg::Ply => MeshFormats {
            ply: true,
            obj: false,
        },
        MeshFormatArg::Obj => MeshFormats {
            ply: false,
            obj: true,
        },
        MeshFormatArg::Both => MeshFormats::default(),
    };
    let settings = a.settings.settings();
    settings.check().map_err(|e| format!("--{e}"))?;
    let bar = std::cell::OnceCell::new();
    let s = reconstruct_run(&a.dir, &settings, formats, |done, total| {
        bar.get_or_init(|| Progress::new(total as u64, "surface", a.quiet))
            .set(done as u64, String::new());
    })
    .map_err(|e| e.to_string())?;
    if let Some(b) = bar.get() {
        b.finish();
    }
    println!(
        "surface        {} frames into {} in {:.1} s",
        s.frames,
        s.dir.display(),
        s.seconds
    );
    println!(
        "triangles      {} per frame on average, {} in the largest",
        s.triangles.0 / s.frames.max(1),
        s.triangles.1
    );
    Ok(())
}

#[cfg(not(feature = "pictures"))]
const NO_PICTURES: &str = "this fluid-morph was built without the `pictures` feature";

#[cfg(not(feature = "pictures"))]
fn render(_: RenderArgs) -> Result<(), String> {
    Err(NO_PICTURES.into())
}

#[cfg(not(feature = "pictures"))]
fn plot(_: &Path) -> Result<(), String> {
    Err(NO_PICTURES.into())
}

#[cfg(feature = "pictures")]
use bevy_fluid_morph::preview::files::render_run;

#[cfg(feature = "pictures")]
fn render(a: RenderArgs) -> Result<(), String> {
    let o = RenderOptions {
        width: a.width,
        height: a.height,
        sheet_frames: a.sheet_frames,
        gif_width: a.gif_width,
        control: a.control,
    };
    render_dir(&a.dir, &o)
}

#[cfg(feature = "pictures")]
fn render_dir(dir: &Path, o: &RenderOptions) -> Result<(), String> {
    let t0 = Instant::now();
    let s = render_run(dir, o).map_err(|e| e.to_string())?;
    println!(
        "rendered       {} frames into {} in {:.1} s",
        s.frames,
        dir.join("png").display(),
        t0.elapsed().as_secs_f64()
    );
    println!("contact sheet  {}", s.sheet.display());
    println!("animation      {}", s.gif.display());
    Ok(())
}

#[cfg(feature = "pictures")]
fn plot(dir: &Path) -> Result<(), String> {
    let files = bevy_fluid_morph::preview::plot::plot_run(dir).map_err(|e| e.to_string())?;
    for f in files {
        println!("plot           {}", f.display());
    }
    Ok(())
}

#[cfg(feature = "parallel")]
fn rayon_threads(t: usize) -> Result<(), String> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(t)
        .build_global()
        .map_err(|e| format!("--threads: {e}"))
}

#[cfg(not(feature = "parallel"))]
fn rayon_threads(t: usize) -> Result<(), String> {
    if t == 1 {
        Ok(())
    } else {
        Err("--threads: built without the `parallel` feature, only 1 thread".into())
    }
}

/// Progress of a long command: a bar on a terminal, a line every few seconds otherwise
/// (a log file gets a few lines, not thousands of redraws), nothing when quiet.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    what: &'static str,
    log: Option<std::cell::Cell<Instant>>,
}

impl Progress {
    /// Seconds between the lines written where stderr is not a terminal.
    const LOG_EVERY: f32 = 5.0;

    fn new(total: u64, what: &'static str, quiet: bool) -> Self {
        use std::io::IsTerminal;
        let terminal = std::io::stderr().is_terminal();
        let bar = (!quiet && terminal).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "[{bar:30}] {pos}/{len} {msg} ({elapsed}, about {eta} left)",
                )
                .expect("a valid progress template")
                .progress_chars("#>-"),
            );
            b
        });
        let log = (!quiet && !terminal).then(|| std::cell::Cell::new(Instant::now()));
        Self {
            bar,
            total,
            what,
            log,
        }
    }

    fn set(&self, done: u64, message: String) {
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(message);
        } else if let Some(last) = &self.log
            && (last.get().elapsed().as_secs_f32() >= Self::LOG_EVERY || done == self.total)
        {
            last.set(Instant::now());
            let sep = if message.is_empty() { "" } else { ": " };
            eprintln!("{} {done}/{}{sep}{message}", self.what, self.total);
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

/// Why `fluid-morph run` stopped before its last frame.
enum RunStop {
    Halted(Halted),
    Output(OutputError),
}

impl From<Halted> for RunStop {
    fn from(h: Halted) -> Self {
        RunStop::Halted(h)
    }
}

impl From<OutputError> for RunStop {
    fn from(e: OutputError) -> Self {
        RunStop::Output(e)
    }
}
