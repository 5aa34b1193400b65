//! Scene files: loading through the AssetServer, the bundled scenes, and an error that
//! names the file and field for every kind of mistake.

mod common;
use bevy::asset::{AssetServer, LoadState};
use bevy::prelude::*;
use bevy_fluid_morph::prelude::*;
use common::*;
use std::path::PathBuf;

const GOOD: &str = "(
    fluid: (spacing: 0.05, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
    container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)),
)";

fn err(text: &str) -> SceneError {
    FluidScene::from_ron_str(text, "bad.fluid.ron", &SimulationLimits::default()).unwrap_err()
}

fn assert_names(e: &SceneError, field: &str) {
    let msg = e.to_string();
    assert!(msg.starts_with("bad.fluid.ron"), "no file in `{msg}`");
    assert!(msg.contains(field), "`{msg}` does not name `{field}`");
}

#[test]
fn bundled_scenes_load_and_validate() {
    for name in [
        "dam_break",
        "hydrostatic",
        "water_bunny",
        "bunny_morph",
        "morph_quick",
        "pool_rise",
    ] {
        let path = format!("{}/scenes/{name}.fluid.ron", env!("CARGO_MANIFEST_DIR"));
        let s = FluidScene::load(&path, &SimulationLimits::default()).unwrap();
        let c = s.validate(&SimulationLimits::default()).unwrap();
        assert!(c.fluid > 1000, "{name}: {} particles", c.fluid);
        assert_eq!(c.obstacle_boundary, 0);
    }
}

#[test]
fn scene_loads_through_the_asset_server_and_builds_the_simulation() {
    let mut app = create_app(1);
    let handle = load_active_scene(&mut app, "scenes/hydrostatic.fluid.ron");
    let w = app.world();
    assert!(matches!(
        w.resource::<AssetServer>().load_state(&handle),
        LoadState::Loaded
    ));
    let f = w.resource::<FluidParticles>();
    // 20 x 24 x 20 lattice of the bundled tank.
    assert_eq!(f.len(), 9600);
    assert_eq!(w.resource::<SimulationScene>().0.name, "hydrostatic tank");
    // The fixed loop then steps it.
    app.update();
    app.update();
    assert!(app.world().resource::<SimulationClock>().steps >= 1);
}

/// Loads `file` from the asset folder `dir` through the AssetServer and polls until the
/// load fails (panics if it does not within 1 s); the app and the error text.
fn load_failure(dir: &std::path::Path, file: &str) -> (App, String) {
    let mut app = asset_app(dir, FluidMorphPlugin::new());
    let handle: Handle<ValidatedScene> =
        app.world().resource::<AssetServer>().load(file.to_string());
    for _ in 0..500 {
        app.update();
        if let LoadState::Failed(e) = app.world().resource::<AssetServer>().load_state(&handle) {
            let msg = e.to_string();
            return (app, msg);
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    panic!("{file}: the load should fail");
}

#[test]
fn malformed_scene_fails_to_load_without_panicking() {
    let dir = std::env::temp_dir().join(format!("bfm_scene_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("broken.fluid.ron"),
        "(fluid: (spacing: -1.0, blocks: []), container: (min: (0,0,0), max: (1,1,1)))",
    )
    .unwrap();
    let (app, msg) = load_failure(&dir, "broken.fluid.ron");
    assert!(msg.contains("fluid.spacing"), "{msg}");
    assert!(!app.world().contains_resource::<FluidParams>());
}

#[test]
fn syntax_errors_give_line_and_column() {
    let e = err("(\n  fluid: (spacing: 0.05,, blocks: []),\n)");
    match e {
        SceneError::Syntax {
            line,
            column,
            ref file,
            ..
        } => {
            assert_eq!(line, 2);
            assert!(column > 1);
            assert_eq!(file, "bad.fluid.ron");
        }
        other => panic!("expected a syntax error, got {other}"),
    }
    assert!(err("").to_string().starts_with("bad.fluid.ron:"));
}

#[test]
fn unknown_and_missing_fields_are_named() {
    let e = err(&GOOD.replace("spacing: 0.05", "spacing: 0.05, spacng: 0.1"));
    assert_names(&e, "spacng");
    let e = err("(fluid: (spacing: 0.05))");
    assert_names(&e, "container");
    let e = err(&GOOD.replace("(0.4, 0.4, 0.4)),", "(0.4, 0.4, 0.4)), solver: Sph,"));
    assert_names(&e, "Sph");
}

#[test]
fn bad_values_name_their_field() {
    let cases = [
        ("spacing: 0.05", "spacing: -0.05", "fluid.spacing"),
        ("spacing: 0.05", "spacing: 0.0", "fluid.spacing"),
        ("spacing: 0.05", "spacing: NaN", "fluid.spacing"),
        ("spacing: 0.05", "spacing: inf", "fluid.spacing"),
        (
            "spacing: 0.05",
            "spacing: 0.05, rest_density: -1",
            "fluid.rest_density",
        ),
        (
            "spacing: 0.05",
            "spacing: 0.05, support_factor: 9",
            "fluid.support_factor",
        ),
        (
            "max: (0.2, 0.2, 0.2)",
            "max: (0.2, NaN, 0.2)",
            "fluid.blocks[0].max",
        ),
        (
            "max: (0.2, 0.2, 0.2)",
            "max: (-0.2, 0.2, 0.2)",
            "fluid.blocks[0].max",
        ),
        (
            "max: (0.2, 0.2, 0.2)",
            "max: (0.2, 0.2, 0.9)",
            "fluid.blocks[0]",
        ),
        (
            "max: (0.4, 0.4, 0.4)",
            "max: (0.4, 0.4, -1)",
            "container.max",
        ),
    ];
    for (from, to, field) in cases {
        let text = GOOD.replace(from, to);
        assert_ne!(text, GOOD, "case {to} did not apply");
        let e = err(&text);
        assert_eq!(e.field(), Some(field), "{e}");
        assert_names(&e, field);
    }
    let extra = [
        ("solver: Dfsph(max_iterations: 0)", "solver.max_iterations"),
        (
            "solver: Wcsph(speed_of_sound: Some(-3))",
            "solver.speed_of_sound",
        ),
        ("viscosity: Xsph(strength: -1)", "viscosity.strength"),
        ("gravity: (0, inf, 0)", "gravity"),
        ("time: (dt_min: 0.01, dt_max: 0.001)", "time.dt_max"),
        ("time: (cfl: 0)", "time.cfl"),
        (
            "obstacles: [Sphere(center: (0.1, 0.1, 0.1), radius: -1)]",
            "obstacles[0].radius",
        ),
        (
            "performance: (solver_iteration: Chebyshev(spectral_radius: 1.0))",
            "performance.solver_iteration.spectral_radius",
        ),
        (
            "performance: (solver_iteration: Chebyshev(spectral_radius: 0))",
            "performance.solver_iteration.spectral_radius",
        ),
        (
            "performance: (solver_iteration: Chebyshev(spectral_radius: NaN))",
            "performance.solver_iteration.spectral_radius",
        ),
        ("boundary: (friction: -1e-5)", "boundary.friction"),
        ("boundary: (friction: NaN)", "boundary.friction"),
    ];
    for (add, field) in extra {
        let text = GOOD.replace("(0.4, 0.4, 0.4)),", &format!("(0.4, 0.4, 0.4)), {add},"));
        let e = err(&text);
        assert_eq!(e.field(), Some(field), "{e}");
    }
}

#[test]
fn absurd_particle_counts_are_refused_before_allocation() {
    // 1e-6 m spacing in a 0.2 m cube is 8e15 particles: refused with the numbers.
    let e = err(&GOOD.replace("spacing: 0.05", "spacing: 0.000001"));
    let msg = e.to_string();
    assert_eq!(e.field(), Some("fluid.spacing"));
    assert!(msg.contains("budget of 4000000"), "{msg}");
    // A tighter budget refuses a scene that fits the default.
    let limits = SimulationLimits {
        max_particles: 10,
        ..Default::default()
    };
    let e = FluidScene::from_ron_str(GOOD, "bad.fluid.ron", &limits).unwrap_err();
    assert!(e.to_string().contains("need 64 particles"), "{e}");
    let limits = SimulationLimits {
        max_grid_cells: 10,
        ..Default::default()
    };
    let e = FluidScene::from_ron_str(GOOD, "bad.fluid.ron", &limits).unwrap_err();
    assert_eq!(e.field(), Some("container"));
}

#[test]
fn missing_file_names_the_path() {
    let e = FluidScene::load("no/such/scene.fluid.ron", &SimulationLimits::default()).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }));
    assert!(e.to_string().contains("no/such/scene.fluid.ron"));
}

#[test]
fn scenes_round_trip_through_ron() {
    let s = scene(GOOD);
    let again = FluidScene::from_ron_str(
        &s.to_ron_string(),
        "x.fluid.ron",
        &SimulationLimits::default(),
    )
    .unwrap();
    assert_eq!(s, *again);
}

/// `quality` fills the solver and the CFL factor; fields written beside it win; a
/// misspelt setting is an error naming the field.
#[test]
fn quality_shorthand_sets_solver_and_cfl_unless_written() {
    let with = |extra: &str| {
        scene(&format!(
            "(
                fluid: (spacing: 0.05, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
                container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)),
                {extra}
            )"
        ))
    };
    let plain = with("");
    for q in Quality::ALL {
        let s = with(&format!("quality: {q:?},"));
        assert_eq!(s.solver_in_force(), q.solver(), "{q:?}");
        assert_eq!(s.cfl_in_force(), q.cfl(), "{q:?}");
        let mut code = plain.clone();
        code.apply_quality(q);
        assert_eq!(code, s, "in code and in a file, {q:?} is the same scene");
    }
    assert_ne!(
        Quality::Preview.solver(),
        Quality::Accurate.solver(),
        "the settings differ"
    );
    // Written fields win over the shorthand.
    let s = with("quality: Accurate, time: (cfl: 0.5), solver: Wcsph(),");
    assert_eq!(s.cfl_in_force(), 0.5);
    assert!(matches!(
        s.solver_in_force(),
        bevy_fluid_morph::scene::SolverSpec::Wcsph { .. }
    ));
    let s = with("quality: Preview, time: (duration: 1.0),");
    assert_eq!(
        s.cfl_in_force(),
        Quality::Preview.cfl(),
        "a time block without cfl"
    );
    assert_eq!(s.time.duration, 1.0);
    // A saved scene reloads to itself.
    let again = scene(&ron::to_string(&with("quality: Preview,")).unwrap());
    assert_eq!(again, with("quality: Preview,"));
    assert_names(
        &err(&GOOD.replace("container:", "quality: Fast, container:")),
        "`Quality`",
    );
}

/// A scene folder `root/scenes` with one mesh inside the root and one outside it.
fn mesh_tree(name: &str) -> (PathBuf, PathBuf) {
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("paths_{name}"));
    let _ = std::fs::remove_dir_all(&base);
    let root = base.join("project");
    std::fs::create_dir_all(root.join("scenes")).unwrap();
    std::fs::create_dir_all(root.join("assets")).unwrap();
    let bunny = std::fs::read("assets/meshes/bunny.obj").unwrap();
    std::fs::write(root.join("assets/bunny.obj"), &bunny).unwrap();
    std::fs::write(base.join("outside.obj"), &bunny).unwrap();
    (root, base)
}

fn mesh_scene(path: &str) -> String {
    GOOD.replace(
        "blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]",
        &format!(
            "shapes: [(shape: (kind: Mesh(path: \"{path}\", size: 0.2), translation: (0.2, 0.2, 0.2)))]"
        ),
    )
}

#[test]
fn mesh_paths_cannot_leave_the_asset_folder() {
    let (root, base) = mesh_tree("escape");
    let file = root.join("scenes/s.fluid.ron");
    let limits = SimulationLimits::default();
    let load = |mesh: &str| FluidScene::from_ron_str_in(&mesh_scene(mesh), &file, &root, &limits);
    // Inside: fine.
    let ok = load("../assets/bunny.obj").unwrap();
    assert_eq!(ok.meshes.0.len(), 1);
    // `..` past the root, an absolute path, and a link that points outside: refused.
    let outside = base.join("outside.obj");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&outside, root.join("assets/link.obj")).unwrap();
    let mut bad = vec![
        "../../outside.obj".to_string(),
        outside.display().to_string(),
    ];
    if cfg!(unix) {
        bad.push("../assets/link.obj".into());
    }
    for mesh in bad {
        let e = load(&mesh).unwrap_err();
        let msg = e.to_string();
        assert_eq!(e.field(), Some("fluid.shapes[0].shape.kind.path"), "{msg}");
        assert!(
            msg.contains("outside the asset folder") || msg.contains("absolute path"),
            "{msg}"
        );
        assert!(msg.contains("s.fluid.ron"), "{msg}");
    }
    // Through the asset server too: the loader refuses `..` out of its folder.
    let scene_text = mesh_scene("../../outside.obj");
    std::fs::write(root.join("scenes/escape.fluid.ron"), scene_text).unwrap();
    let (_, msg) = load_failure(&root.join("scenes"), "escape.fluid.ron");
    assert!(msg.contains("outside the asset folder"), "{msg}");
}

#[test]
fn mesh_files_over_the_budget_are_refused_before_reading() {
    let (root, _) = mesh_tree("budget");
    let file = root.join("scenes/s.fluid.ron");
    let size = std::fs::metadata(root.join("assets/bunny.obj"))
        .unwrap()
        .len();
    let limits = SimulationLimits {
        max_mesh_bytes: size - 1,
        ..Default::default()
    };
    let e = FluidScene::from_ron_str_in(&mesh_scene("../assets/bunny.obj"), &file, &root, &limits)
        .unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.field(), Some("fluid.shapes[0].shape.kind.path"));
    assert!(msg.contains(&format!("{size} bytes")), "{msg}");
    assert!(msg.contains(&format!("budget of {}", size - 1)), "{msg}");
    // At the budget exactly it loads.
    let limits = SimulationLimits {
        max_mesh_bytes: size,
        ..Default::default()
    };
    FluidScene::from_ron_str_in(&mesh_scene("../assets/bunny.obj"), &file, &root, &limits).unwrap();
}

/// Heap held by a built simulation after a few steps (the parts the estimate counts).
fn held_bytes(app: &App) -> u64 {
    use bevy_fluid_morph::pressure::dfsph::DfsphState;
    use bevy_fluid_morph::resources::FluidNeighbours;
    let w = app.world();
    let b = w.resource::<BoundaryParticles>();
    (w.resource::<FluidParticles>().heap_bytes()
        + w.resource::<FluidNeighbours>().heap_bytes()
        + w.get_resource::<DfsphState>().map_or(0, |d| d.heap_bytes())
        + b.position.capacity() * 16
        + b.grid.heap_bytes()) as u64
}

#[test]
fn the_memory_estimate_bounds_what_is_held_and_the_budget_refuses_before_allocation() {
    use bevy_fluid_morph::scene::{PairCache, SolverSpec};
    let dam = FluidScene::load("scenes/dam_break.fluid.ron", &SimulationLimits::default())
        .unwrap()
        .into_scene();
    for label in [
        "DFSPH, Vector cache",
        "DFSPH, Radial cache",
        "DFSPH, no cache",
        "WCSPH",
    ] {
        let mut s = dam.clone();
        match label {
            "DFSPH, Radial cache" => s.performance.pair_cache = PairCache::Radial,
            "DFSPH, no cache" => s.performance.pair_cache = PairCache::Off,
            "WCSPH" => {
                s.solver = Some(SolverSpec::Wcsph {
                    stiffness_exponent: 7.0,
                    speed_of_sound: None,
                })
            }
            _ => {}
        }
        let estimate = s
            .validate(&SimulationLimits::default())
            .unwrap()
            .estimated_bytes;
        let mut app = app_with(&s);
        for _ in 0..5 {
            app.world_mut().run_schedule(FluidStep);
        }
        let held = held_bytes(&app);
        assert!(
            held <= estimate && estimate <= held * 5 / 2,
            "{label}: estimate {estimate} B against {held} B held"
        );
        // A budget just under the estimate refuses the scene, with the numbers.
        let limits = SimulationLimits {
            max_memory_bytes: estimate - 1,
            ..Default::default()
        };
        let e = s.check("dam.fluid.ron", &limits).unwrap_err();
        let msg = e.to_string();
        assert_eq!(e.field(), Some("fluid.spacing"));
        assert!(msg.contains(&format!("about {estimate} bytes")), "{msg}");
        assert!(
            msg.contains(&format!("budget of {} bytes", estimate - 1)),
            "{msg}"
        );
    }
}
