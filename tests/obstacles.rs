//! Obstacles of any shape: a placed shape or a triangle mesh as an implicit wall
//! (`obstacles: [Shape(shape: ...)]`, `boundary::SdfField`), against its analytic twin and
//! in the bundled dam break against the Stanford bunny.

mod common;
use bevy::prelude::Vec3;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::resources::FluidParams;
use common::*;

/// A small dam break against a ball on the floor, written as `obstacle`.
fn ball_scene(obstacle: &str) -> FluidScene {
    scene(&format!(
        "(
            fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.3, 0.2))]),
            container: (min: (0, 0, 0), max: (0.8, 0.4, 0.2)),
            obstacles: [{obstacle}],
        )"
    ))
}

/// Centre of mass, the front, the guard's corrections and the particle-steps after `t`
/// seconds.
fn run_ball(s: &FluidScene, t: f64) -> (Vec3, f32, u64, u64) {
    let mut app = app_with(s);
    let n = app.world().resource::<FluidParticles>().len();
    let mut particle_steps = 0u64;
    run_until(&mut app, t, |_| particle_steps += n as u64);
    assert_invariants(app.world(), n);
    let f = app.world().resource::<FluidParticles>();
    let mean = f.position.iter().copied().sum::<Vec3>() / n as f32;
    let front = f.position.iter().map(|p| p.x).fold(f32::MIN, f32::max);
    let corrections = app.world().resource::<StepStats>().boundary_corrections;
    (mean, front, corrections, particle_steps)
}

#[test]
fn a_shape_obstacle_holds_the_fluid_as_its_analytic_twin_does() {
    // One change: the ball as the sphere's exact table, then as a placed shape whose
    // signed distance is sampled on the field's grid and whose kernel integral is
    // the half-space table plus the quadrature's correction.
    let analytic = ball_scene("Sphere(center: (0.45, 0.0, 0.1), radius: 0.08)");
    let shape =
        ball_scene("Shape(shape: (kind: Sphere(radius: 0.08), translation: (0.45, 0.0, 0.1)))");
    let t = 0.6;
    let (ma, fa, ca, na) = run_ball(&analytic, t);
    let (ms, fs, cs, ns) = run_ball(&shape, t);
    eprintln!(
        "analytic: mean {ma}, front {fa}, guard {ca} of {na}; shape: mean {ms}, front {fs}, guard {cs} of {ns}"
    );
    // The surge went over the ball (it reaches the far wall within 0.6 s).
    assert!(fa > 0.7 && fs > 0.7, "fronts {fa} / {fs}");
    // The walls hold the fluid alone, with their contact force: no guard correction in
    // about 295,000 particle-steps (6 and 28 before the contact force, splashes thrown
    // over the ball's top).
    assert_eq!(
        (ca, cs),
        (0, 0),
        "guard corrections of {na} / {ns} particle-steps"
    );
    // The same flow: centres of mass within 3 mm (0.15 spacing; measured 0.9 mm) and the
    // fronts within a spacing.
    assert!((ma - ms).length() < 0.003, "{ma} against {ms}");
    assert!((fa - fs).abs() < 0.02, "{fa} against {fs}");
}

#[test]
fn the_bunny_dam_break_flows_around_the_mesh() {
    let s = FluidScene::load(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/dam_break_bunny.fluid.ron"
        ),
        &SimulationLimits::default(),
    )
    .unwrap()
    .into_scene();
    let built = std::time::Instant::now();
    let mut app = app_with(&s);
    eprintln!(
        "built in {:.2} s, walls {} B",
        built.elapsed().as_secs_f64(),
        app.world()
            .resource::<bevy_fluid_morph::particles::BoundaryParticles>()
            .walls
            .heap_bytes()
    );
    let n = app.world().resource::<FluidParticles>().len();
    let solid = app.world().resource::<FluidParams>().solids[0].clone();
    if let bevy_fluid_morph::boundary::Solid::Field(f) = &solid {
        eprintln!("{} bricks stored, band {} m", f.stored_bricks(), f.band());
    }
    let mut steps = 0u64;
    let mut worst_error = 0.0f32;
    run_until(&mut app, 0.5, |w| {
        steps += 1;
        worst_error = worst_error.max(w.resource::<StepStats>().density_error_avg);
    });
    assert_invariants(app.world(), n);
    let f = app.world().resource::<FluidParticles>();
    // The wave has passed the bunny (its far side is at x = 0.75) and none of the fluid is
    // inside it.
    let beyond = f.position.iter().filter(|p| p.x > 0.8).count();
    assert!(beyond > n / 50, "{beyond} particles past the bunny");
    let inside = f
        .position
        .iter()
        .filter(|p| solid.signed_distance(**p) < -1e-4)
        .count();
    assert_eq!(inside, 0, "fluid inside the bunny");
    // The walls hold the fluid without the guard (before DFSPH's contact force: 486 put
    // back in the first 0.5 s, most where the mesh is thinner than a support, the ears,
    // 0.018 m against h = 0.025 m).
    let corrections = app.world().resource::<StepStats>().boundary_corrections;
    eprintln!(
        "{corrections} guard corrections in {steps} steps, worst average density error {worst_error} %"
    );
    assert_eq!(corrections, 0, "guard corrections");
    // Measured 0.084 % at worst (the solve's tolerance is 0.05 %).
    assert!(worst_error < 0.15, "average density error {worst_error} %");
}

#[test]
fn shape_obstacles_need_the_implicit_walls_and_their_mesh() {
    let text = |method: &str, path: &str| {
        format!(
            "(
                fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.3, 0.2))]),
                container: (min: (0, 0, 0), max: (0.8, 0.4, 0.2)),
                obstacles: [
                    Sphere(center: (0.6, 0.1, 0.1), radius: 0.05),
                    Shape(shape: (kind: Mesh(path: \"{path}\", size: 0.1), translation: (0.45, 0.1, 0.1))),
                ],
                boundary: (method: {method}),
            )"
        )
    };
    let limits = SimulationLimits::default();
    let refusal = |method: &str, path: &str| {
        FluidScene::from_ron_str_in(
            &text(method, path),
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/x.fluid.ron"),
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")),
            &limits,
        )
        .unwrap_err()
        .to_string()
    };
    let err = refusal("Akinci", "../assets/meshes/bunny.obj");
    assert!(
        err.contains("x.fluid.ron") && err.contains("obstacles[1]") && err.contains("DensityMap"),
        "{err}"
    );
    let err = refusal("DensityMap", "../assets/meshes/no_such.obj");
    assert!(
        err.contains("obstacles[1].shape.kind.path") && err.contains("no_such.obj"),
        "{err}"
    );
    // A bad placement is named at the shape's field.
    let err = FluidScene::from_ron_str(
        "(
            fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.3, 0.2))]),
            container: (min: (0, 0, 0), max: (0.8, 0.4, 0.2)),
            obstacles: [Shape(shape: (kind: Torus(major_radius: 0.1, minor_radius: -0.02)))],
        )",
        "t.fluid.ron",
        &limits,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("obstacles[0].shape.kind.minor_radius"),
        "{err}"
    );
}

#[test]
fn the_plugin_loads_a_mesh_obstacle_through_the_asset_server() {
    let mut app = create_app(1);
    load_active_scene(&mut app, "scenes/dam_break_bunny.fluid.ron");
    let params = app.world().resource::<FluidParams>();
    let bevy_fluid_morph::boundary::Solid::Field(field) = &params.solids[0] else {
        panic!("the bunny is not a distance field: {:?}", params.solids[0]);
    };
    // The bunny stands on the floor at x = 0.65 m: inside at its body's centre, outside
    // next to it, with the container's floor beneath.
    assert!(field.signed_distance(Vec3::new(0.65, 0.08, 0.2)) < 0.0);
    assert!(field.signed_distance(Vec3::new(0.4, 0.08, 0.2)) > 0.1);
    assert!(field.stored_bricks() > 0);
}
