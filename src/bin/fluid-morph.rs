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
use bevy_fluid_morph::run::{Halted, OutputError, Run, RunEvent, RunFiles};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

const DEFAULT_SCENE: &str = "scenes/bunny_morph.fluid.ron";
const USAGE: &str = "usage:
  fluid-morph                         run the bundled default scene (scenes/bunny_morph.fluid.ron) into
                                      out/default, then render and plot it (as run --preview)
  fluid-morph run SCENE [options]     run a scene headless
  fluid-morph check SCENE [options]   validate a scene and print its particle counts
                                      (--max-particles, --asset-root as for run)
  fluid-morph voxelize SHAPE [options] lattice points inside a mesh (.obj/.stl) or an
                                      analytic shape, e.g. 'Torus(major_radius: 0.2, minor_radius: 0.05)'
  fluid-morph validate [options]      collapse a water column and compare its surge front
                                      with Martin & Moyce (1952)
  fluid-morph render DIR [options]    draw the frames of a run without a GPU: DIR/png/*.png,
                                      DIR/contact_sheet.png and DIR/morph.gif
  fluid-morph plot DIR                line plots of DIR/metrics.csv into DIR/plots/*.png

options for run:
  --out DIR            output folder (default: out/<scene file stem>)
  --frames N           number of frames after frame 0 (default: scene duration x frame rate)
  --threads T          worker threads (default: all cores)
  --max-particles N    particle budget (default: 4000000)
  --asset-root DIR     folder the scene's mesh files must lie in (default: the current
                       folder); an absolute mesh path or one leading outside it is refused
  --quiet              no progress bar
  --preview            afterwards render and plot the run (as `render DIR` and `plot DIR`)
  --quality Q          preview | balanced | accurate: solver tolerance and CFL factor of the
                       trade-off study, instead of the scene's own

options for render:
  --width W, --height H  frame size in pixels (default: 800 x 450)
  --sheet-frames N     frames on the contact sheet, 4 across (default: 8)
  --gif-width W        width of morph.gif (default: 400)
  --control            also draw the source control particles (orange)

options for voxelize:
  --spacing S          lattice spacing (m), required
  --size L             meshes: rescale so the largest extent is L (m)
  --out FILE.ply       write the points (binary PLY)

options for validate:
  --solver dfsph|wcsph (default: dfsph)
  --resolution N       particles across the column width (default: 24)
  --friction NU        wall friction (m^2/s, default: the scene default, 5e-5)
  --boundary B         density-map (default) | akinci

run writes DIR/frames/frame_NNNNN.ply (binary PLY: x y z vx vy vz, in particle id order)
and DIR/metrics.csv (one row per step)";

struct RunArgs {
    scene: PathBuf,
    out: Option<PathBuf>,
    frames: Option<u32>,
    threads: Option<usize>,
    limits: SimulationLimits,
    quiet: bool,
    preview: bool,
    quality: Option<Quality>,
    asset_root: PathBuf,
}

fn parse_value<T: std::str::FromStr>(flag: &str, v: Option<String>) -> Result<T, String> {
    let v = v.ok_or_else(|| format!("{flag} needs a value"))?;
    v.parse()
        .map_err(|_| format!("{flag}: `{v}` is not a valid value"))
}

fn parse_run(mut args: impl Iterator<Item = String>) -> Result<RunArgs, String> {
    let mut r = RunArgs {
        scene: PathBuf::new(),
        out: None,
        frames: None,
        threads: None,
        limits: SimulationLimits::default(),
        quiet: false,
        preview: false,
        quality: None,
        asset_root: PathBuf::from("."),
    };
    let mut scene = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => r.out = Some(PathBuf::from(parse_value::<String>("--out", args.next())?)),
            "--frames" => r.frames = Some(parse_value("--frames", args.next())?),
            "--threads" => {
                let t: usize = parse_value("--threads", args.next())?;
                if t == 0 {
                    return Err("--threads must be at least 1".into());
                }
                r.threads = Some(t);
            }
            "--max-particles" => {
                r.limits.max_particles = parse_value("--max-particles", args.next())?
            }
            "--asset-root" => {
                r.asset_root = PathBuf::from(parse_value::<String>("--asset-root", args.next())?)
            }
            "--quiet" => r.quiet = true,
            "--preview" => r.preview = true,
            "--quality" => {
                let v: String = parse_value("--quality", args.next())?;
                r.quality = Some(match v.to_lowercase().as_str() {
                    "preview" => Quality::Preview,
                    "balanced" => Quality::Balanced,
                    "accurate" => Quality::Accurate,
                    _ => {
                        return Err(format!(
                            "--quality: `{v}` is not preview, balanced or accurate"
                        ));
                    }
                });
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => {
                if scene.replace(PathBuf::from(s)).is_some() {
                    return Err(format!("unexpected argument {s}"));
                }
            }
        }
    }
    r.scene = scene.ok_or("run needs a SCENE file")?;
    Ok(r)
}

fn default_scene_path() -> PathBuf {
    let local = PathBuf::from(DEFAULT_SCENE);
    if local.exists() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_SCENE)
    }
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let result = match args.next().as_deref() {
        None => run(RunArgs {
            scene: default_scene_path(),
            out: Some(PathBuf::from("out/default")),
            frames: None,
            threads: None,
            limits: SimulationLimits::default(),
            quiet: false,
            preview: cfg!(feature = "pictures"),
            quality: None,
            asset_root: PathBuf::from("."),
        }),
        Some("run") => parse_run(args).and_then(run),
        Some("check") => parse_run(args).and_then(|a| check(&a)),
        Some("validate") => validate(args),
        Some("voxelize") => voxelize(args),
        Some("render") => render(args),
        Some("plot") => match (args.next(), args.next()) {
            (Some(d), None) => plot(Path::new(&d)),
            _ => Err("plot needs exactly one run folder DIR".into()),
        },
        Some("-h" | "--help" | "help") => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command `{other}`\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn check(args: &RunArgs) -> Result<(), String> {
    let (path, limits) = (args.scene.as_path(), args.limits);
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
        bevy_fluid_morph::scene::BoundaryMethod::DensityMap => "implicit (density maps)",
        bevy_fluid_morph::scene::BoundaryMethod::Akinci => "Akinci boundary particles",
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

fn voxelize(mut args: impl Iterator<Item = String>) -> Result<(), String> {
    use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
    use bevy_fluid_morph::morph::voxelize::{lattice_volume, voxelize};
    let mut input = None;
    let (mut spacing, mut size, mut out) = (None, None, None);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--spacing" => spacing = Some(parse_value::<f32>("--spacing", args.next())?),
            "--size" => size = Some(parse_value::<f32>("--size", args.next())?),
            "--out" => out = Some(PathBuf::from(parse_value::<String>("--out", args.next())?)),
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => {
                if input.replace(s.to_string()).is_some() {
                    return Err(format!("unexpected argument {s}"));
                }
            }
        }
    }
    let input = input.ok_or("voxelize needs a mesh file or a shape")?;
    let spacing = spacing.ok_or("voxelize needs --spacing")?;
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(format!(
            "--spacing must be a positive number, got {spacing}"
        ));
    }
    let lower = input.to_ascii_lowercase();
    let shape = if lower.ends_with(".obj") || lower.ends_with(".stl") {
        ShapeKind::Mesh {
            path: input.clone(),
            size,
        }
    } else {
        if size.is_some() {
            return Err("--size applies to meshes only".into());
        }
        ron::from_str::<ShapeKind>(&input)
            .map_err(|e| format!("`{input}` is neither a .obj/.stl file nor a shape: {e}"))?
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

fn validate(mut args: impl Iterator<Item = String>) -> Result<(), String> {
    use bevy_fluid_morph::scene::SolverSpec;
    use bevy_fluid_morph::validation::martin_moyce::{ColumnSetup, MAX_TIME_ORIGIN, run};
    let mut setup = ColumnSetup::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--solver" => {
                let v: String = parse_value("--solver", args.next())?;
                setup.solver = match v.as_str() {
                    "dfsph" => SolverSpec::default(),
                    "wcsph" => SolverSpec::wcsph(),
                    _ => return Err(format!("--solver: `{v}` is not dfsph or wcsph")),
                };
            }
            "--resolution" => {
                let n: u32 = parse_value("--resolution", args.next())?;
                if !(4..=200).contains(&n) {
                    return Err(format!("--resolution: {n} is outside 4..=200"));
                }
                setup.resolution = n;
            }
            "--friction" => {
                let nu: f32 = parse_value("--friction", args.next())?;
                if !(nu.is_finite() && nu >= 0.0) {
                    return Err(format!("--friction: {nu} is not a finite value >= 0"));
                }
                setup.boundary.friction = nu;
            }
            "--boundary" => {
                let v: String = parse_value("--boundary", args.next())?;
                setup.boundary.method = match v.as_str() {
                    "density-map" => bevy_fluid_morph::scene::BoundaryMethod::DensityMap,
                    "akinci" => bevy_fluid_morph::scene::BoundaryMethod::Akinci,
                    _ => return Err(format!("--boundary: `{v}` is not density-map or akinci")),
                };
            }
            s => return Err(format!("unexpected argument {s}")),
        }
    }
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
    let mut scene = FluidScene::load_in(&args.scene, &args.asset_root, &args.limits)
        .map_err(|e| e.to_string())?;
    if let Some(q) = args.quality {
        let mut s = scene.into_scene();
        s.apply_quality(q);
        scene = s
            .validated(&args.scene.display().to_string(), &args.limits)
            .map_err(|e| e.to_string())?;
    }
    if let Some(t) = args.threads {
        rayon_threads(t)?;
    }
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .scene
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
        SimulationResources::build(&scene).map_err(|e| format!("{}: {e}", args.scene.display()))?;
    let mut run = Run::new(sim);
    let mut files =
        RunFiles::create(&out, run.world(), &scene, &args.scene).map_err(|e| e.to_string())?;
    let start = Instant::now();
    let mut last_draw = Instant::now();
    let result = run.frames(frames, fps, |w, event| -> Result<(), RunStop> {
        files.record(w, event)?;
        if let RunEvent::Step { frame, .. } = event
            && !args.quiet
            && last_draw.elapsed().as_secs_f32() > 0.2
        {
            last_draw = Instant::now();
            let clock = w.resource::<SimulationClock>();
            progress(
                frame - 1,
                frames,
                clock.time,
                clock.steps,
                start.elapsed().as_secs_f64(),
            );
        }
        Ok(())
    });
    files.flush().map_err(|e| e.to_string())?;
    match result {
        Ok(()) => {}
        Err(RunStop::Halted(h)) => {
            return Err(format!(
                "{}: the simulation halted: {} (frames 0..={} and metrics.csv up to the halt \
                 are in {})",
                args.scene.display(),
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
    if !args.quiet {
        progress(
            frames,
            frames,
            run.world().resource::<SimulationClock>().time,
            steps,
            wall,
        );
        eprintln!();
    }
    let (err_mean, err_max) = run.density_error();
    let last_morph = files.last_morph();
    let w = run.world();
    let clock = w.resource::<SimulationClock>();
    let stats = w.resource::<StepStats>();
    println!("scene          {}", args.scene.display());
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

#[cfg(not(feature = "pictures"))]
const NO_PICTURES: &str = "this fluid-morph was built without the `pictures` feature";

#[cfg(not(feature = "pictures"))]
fn render(_: impl Iterator<Item = String>) -> Result<(), String> {
    Err(NO_PICTURES.into())
}

#[cfg(not(feature = "pictures"))]
fn plot(_: &Path) -> Result<(), String> {
    Err(NO_PICTURES.into())
}

#[cfg(feature = "pictures")]
use bevy_fluid_morph::preview::files::{RenderOptions, render_run};

#[cfg(feature = "pictures")]
fn render(mut args: impl Iterator<Item = String>) -> Result<(), String> {
    let mut dir = None;
    let mut o = RenderOptions::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--width" => o.width = parse_value("--width", args.next())?,
            "--height" => o.height = parse_value("--height", args.next())?,
            "--sheet-frames" => o.sheet_frames = parse_value("--sheet-frames", args.next())?,
            "--gif-width" => o.gif_width = parse_value("--gif-width", args.next())?,
            "--control" => o.control = true,
            f if f.starts_with("--") => return Err(format!("render: unknown option `{f}`")),
            d if dir.is_none() => dir = Some(PathBuf::from(d)),
            extra => return Err(format!("render: unexpected argument `{extra}`")),
        }
    }
    let dir = dir.ok_or("render needs the run folder DIR (from `fluid-morph run`)")?;
    render_dir(&dir, &o)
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

/// Writes the source control particles of a control scene as `DIR/frame_NNNNN.ply`.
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

fn progress(done: u32, total: u32, t: f64, steps: u64, wall: f64) {
    let width = 30;
    let filled = (done as usize * width)
        .checked_div(total as usize)
        .unwrap_or(width);
    eprint!(
        "\r[{}{}] frame {done}/{total}  t = {t:.3} s  {steps} steps  {:.1} steps/s ",
        "#".repeat(filled),
        "-".repeat(width - filled),
        steps as f64 / wall.max(1e-9)
    );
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
