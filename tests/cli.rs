//! The CLI: `fluid-morph run --quality` (the study's settings reach a run) and `--asset-root`
//! (mesh paths stay inside it).

use bevy_fluid_morph::FluidSystems;
use std::path::{Path, PathBuf};
use std::process::Command;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fm_cli_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Mean of a metrics.csv column.
fn mean(csv: &Path, column: &str) -> f64 {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == column).unwrap();
    let v: Vec<f64> = lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect();
    assert!(!v.is_empty());
    v.iter().sum::<f64>() / v.len() as f64
}

fn run(scene: &Path, out: &Path, quality: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fluid-morph"))
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--quality",
            quality,
        ])
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn quality_option_sets_tolerance_and_time_step() {
    let dir = temp("quality");
    let scene = dir.join("collapse.fluid.ron");
    // A small column thrown sideways at 1.5 m/s; dt_max high enough that the CFL factor
    // (not the cap or the acceleration bound) decides the step from the start.
    std::fs::write(
        &scene,
        "(
            fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.4, 0.1), velocity: (1.5, 0, 0))]),
            container: (min: (0, 0, 0), max: (0.8, 0.5, 0.1)),
            solver: Dfsph(max_density_error: 0.05),
            time: (cfl: 0.4, dt_max: 0.05, duration: 0.3, frame_rate: 10.0),
        )",
    )
    .unwrap();
    let (fast, slow) = (dir.join("preview"), dir.join("accurate"));
    for (out, q) in [(&fast, "preview"), (&slow, "Accurate")] {
        let o = run(&scene, out, q);
        assert!(
            o.status.success(),
            "{q}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (m_fast, m_slow) = (fast.join("metrics.csv"), slow.join("metrics.csv"));
    let (dt_fast, dt_slow) = (mean(&m_fast, "dt"), mean(&m_slow, "dt"));
    // CFL 0.8 against 0.3.
    assert!(
        dt_fast > 1.5 * dt_slow,
        "mean dt {dt_fast} (preview) against {dt_slow} (accurate)"
    );
    let err_fast = mean(&m_fast, "density_error_avg_percent");
    let err_slow = mean(&m_slow, "density_error_avg_percent");
    assert!(
        err_slow < err_fast,
        "density error {err_slow} % (accurate) against {err_fast} % (preview)"
    );
    // A misspelt setting: non-zero exit, message names the option and the value.
    let o = run(&scene, &dir.join("bad"), "fast");
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("--quality") && msg.contains("fast"), "{msg}");
    assert!(
        !dir.join("bad").exists(),
        "nothing written for a bad option"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--asset-root`: a scene's meshes must lie inside it; a mesh outside is refused naming
/// the field, with a non-zero exit, before anything runs.
#[test]
fn asset_root_bounds_the_mesh_paths() {
    let check = |root: &str| {
        Command::new(env!("CARGO_BIN_EXE_fluid-morph"))
            .args([
                "check",
                "scenes/water_bunny.fluid.ron",
                "--asset-root",
                root,
            ])
            .output()
            .unwrap()
    };
    let ok = check(".");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(String::from_utf8_lossy(&ok.stdout).contains("fluid particles"));
    // `../assets/meshes/bunny.obj` from scenes/ leaves scenes/.
    let bad = check("scenes");
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("fluid.shapes[0].shape.kind.path"), "{err}");
    assert!(err.contains("outside the asset folder"), "{err}");
    let missing = check("no/such/folder");
    assert_eq!(missing.status.code(), Some(2));
}

/// `check` says what the implicit walls hold: the bundled bunny dam break has the
/// container and one mesh obstacle through a distance field, whose bricks it counts.
#[test]
fn check_reports_the_walls() {
    let o = fluid_morph(&["check", "scenes/dam_break_bunny.fluid.ron"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let walls = out
        .lines()
        .find(|l| l.starts_with("walls: implicit"))
        .unwrap_or_else(|| panic!("no walls line in {out}"));
    assert!(walls.contains("the container"), "{walls}");
    let fields = walls
        .split("1 distance-field obstacle (")
        .nth(1)
        .unwrap_or_else(|| panic!("no field obstacle in {walls}"));
    let bricks: usize = fields.split(' ').next().unwrap().parse().unwrap();
    assert!(bricks > 0, "{walls}");
    assert!(!walls.contains("box obstacle"), "{walls}");
}

fn fluid_morph(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fluid-morph"))
        .args(args)
        .output()
        .unwrap()
}

/// The conventional parts of a command line: `--version`, `--help` on every command, a
/// typo answered with the near name, an unknown option named, exit status 2.
#[test]
fn help_version_and_typos() {
    let v = fluid_morph(&["--version"]);
    assert!(v.status.success());
    assert_eq!(
        String::from_utf8_lossy(&v.stdout).trim(),
        format!("fluid-morph {}", env!("CARGO_PKG_VERSION"))
    );
    for cmd in [
        "run", "check", "voxelize", "validate", "render", "plot", "surface",
    ] {
        let h = fluid_morph(&[cmd, "--help"]);
        assert!(h.status.success(), "{cmd} --help");
        let text = String::from_utf8_lossy(&h.stdout);
        assert!(
            text.contains(&format!("Usage: fluid-morph {cmd}")),
            "{cmd} --help: {text}"
        );
    }
    let typo = fluid_morph(&["rum", "scene.ron"]);
    assert_eq!(typo.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&typo.stderr).contains("'run'"));
    let option = fluid_morph(&["run", "scenes/dam_break.fluid.ron", "--quailty", "preview"]);
    assert_eq!(option.status.code(), Some(2));
    let err = String::from_utf8_lossy(&option.stderr);
    assert!(
        err.contains("--quailty") && err.contains("--quality"),
        "{err}"
    );
}

/// A small block of water dropped in a box for `duration` s at 40 frames a second, written
/// to `dir/drop.fluid.ron`.
fn drop_scene(dir: &Path, duration: f32) -> PathBuf {
    let scene = dir.join("drop.fluid.ron");
    std::fs::write(
        &scene,
        format!(
            "(fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.1, 0.1, 0.1))]),
              container: (min: (0, 0, 0), max: (0.2, 0.2, 0.2)),
              time: (duration: {duration}, frame_rate: 40.0))"
        ),
    )
    .unwrap();
    scene
}

/// Progress where stderr is not a terminal (a log file): a line every few seconds and at
/// the end, not a redraw per update; nothing with `--quiet`.
#[test]
fn progress_in_a_log_is_a_few_lines() {
    let dir = temp("progress");
    let scene = drop_scene(&dir, 0.5);
    let out = dir.join("out");
    let o = fluid_morph(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("frames ")).collect();
    assert!(
        !err.contains('\r'),
        "carriage-return redraws in a log: {err:?}"
    );
    // 20 frames in well under 5 s: the last line only.
    assert!(
        !lines.is_empty() && lines.len() <= 3 && lines.last().unwrap().starts_with("frames 20/20"),
        "{err}"
    );
    let q = fluid_morph(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(q.status.success());
    assert!(
        q.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&q.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `run --timings` prints each stage's ms a step and share in the summary (the stages in
/// schedule order, shares adding up to about 100 %, over every step the run took); without
/// it the summary has no such line.
#[test]
fn run_timings_print_every_stage() {
    let dir = temp("timings");
    let scene = drop_scene(&dir, 0.1);
    let out = dir.join("out");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        args.push("--quiet");
        let o = fluid_morph(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = run(&["--timings"]);
    let line = text
        .lines()
        .find(|l| l.starts_with("stages"))
        .unwrap_or_else(|| panic!("no stages line: {text}"));
    let steps: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("steps "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(line.contains(&format!("over {steps} steps")), "{line}");
    let mut at = 0;
    let mut shares = 0.0;
    for stage in FluidSystems::ALL {
        let name = format!("{stage:?} ");
        let found = line[at..]
            .find(&name)
            .unwrap_or_else(|| panic!("{stage:?}: {line}"));
        at += found + name.len();
        let rest = &line[at..];
        let ms: f64 = rest.split(" ms").next().unwrap().parse().unwrap();
        let share: f64 = rest
            .split('(')
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(ms >= 0.0 && ms.is_finite(), "{line}");
        shares += share;
    }
    // Each share is rounded to a whole per cent.
    assert!((shares - 100.0).abs() <= 3.0, "{line}");
    assert!(!run(&[]).contains("stages"));
    std::fs::remove_dir_all(&dir).unwrap();
}
