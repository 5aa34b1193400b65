//! Fluid that starts as a shape: the bundled water bunny (a mesh scene) through the file
//! loader and the AssetServer, analytic shapes, overlap with blocks, and the errors.

mod common;
use bevy::prelude::*;
use bevy_fluid_morph::io::mesh::TriMesh;
use bevy_fluid_morph::prelude::*;
use common::*;

const BUNNY_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/water_bunny.fluid.ron");

fn bunny_volume(size: f32) -> f64 {
    let m = TriMesh::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/meshes/bunny.obj"
    ))
    .unwrap();
    let (lo, hi) = m.bounds();
    m.signed_volume().abs() * (size as f64 / (hi - lo).max_element() as f64).powi(3)
}

#[test]
fn water_bunny_fills_the_mesh_volume() {
    let s = FluidScene::load(BUNNY_SCENE, &SimulationLimits::default()).unwrap();
    let sim = SimulationResources::from_scene(&s, &SimulationLimits::default()).unwrap();
    let d = s.fluid.spacing as f64;
    let pool = (0.72 / d).round() * (0.06 / d).round() * (0.48 / d).round();
    let bunny = sim.fluid.len() as f64 - pool;
    let expected = bunny_volume(0.3) / (d * d * d);
    let rel = (bunny - expected) / expected;
    eprintln!(
        "water bunny: {bunny} particles in the bunny, expected {expected:.0} ({:+.2} %)",
        rel * 100.0
    );
    assert!(
        rel.abs() < 0.05,
        "bunny holds {bunny} particles, expected {expected:.0}"
    );
    // It falls with its initial velocity and nothing overlaps: no two particles closer
    // than half a spacing.
    let n = sim.fluid.len();
    let falling = sim.fluid.velocity.iter().filter(|v| v.y == -0.5).count();
    assert!((falling as f64 - bunny).abs() < 1.0);
    let grid_min = sim
        .fluid
        .position
        .iter()
        .fold(Vec3::INFINITY, |a, p| a.min(*p));
    let mut keys: Vec<[i64; 3]> = sim
        .fluid
        .position
        .iter()
        .map(|p| {
            ((*p - grid_min) / (0.5 * s.fluid.spacing))
                .floor()
                .as_i64vec3()
                .to_array()
        })
        .collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), n, "particles closer than half a spacing");
}

#[test]
fn water_bunny_loads_through_the_asset_server() {
    let mut app = create_app(1);
    load_active_scene(&mut app, "scenes/water_bunny.fluid.ron");
    let direct = FluidScene::load(BUNNY_SCENE, &SimulationLimits::default()).unwrap();
    let expected = SimulationResources::from_scene(&direct, &SimulationLimits::default())
        .unwrap()
        .fluid
        .len();
    assert_eq!(app.world().resource::<FluidParticles>().len(), expected);
}

fn with_shape(shape: &str) -> Result<ValidatedScene, SceneError> {
    FluidScene::from_ron_str(
        &format!(
            "(
                fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.4, 0.1, 0.4))],
                        shapes: [(shape: {shape})]),
                container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)),
            )"
        ),
        "shapes.fluid.ron",
        &SimulationLimits::default(),
    )
}

#[test]
fn a_sphere_overlapping_the_pool_is_not_filled_twice() {
    // Sphere of radius 0.1 centred on the pool's surface: its lower half is already water.
    let s = with_shape("(kind: Sphere(radius: 0.1), translation: (0.2, 0.1, 0.2))").unwrap();
    let sim = SimulationResources::from_scene(&s, &SimulationLimits::default()).unwrap();
    let pool = 20 * 5 * 20;
    let added = sim.fluid.len() - pool;
    let half_ball = 0.5 * 4.0 / 3.0 * std::f64::consts::PI * 0.001 / 0.02f64.powi(3);
    let rel = (added as f64 - half_ball) / half_ball;
    assert!(
        rel.abs() < 0.08,
        "added {added}, half a ball is {half_ball:.0}"
    );
}

#[test]
fn shape_errors_name_the_field_and_file() {
    let cases = [
        (
            "(kind: Sphere(radius: -0.1), translation: (0.2, 0.2, 0.2))",
            "fluid.shapes[0].shape.kind.radius",
        ),
        (
            "(kind: Sphere(radius: 0.1), translation: (0.35, 0.2, 0.2))",
            "fluid.shapes[0]",
        ),
        (
            "(kind: Torus(major_radius: 0.05, minor_radius: 0.06), translation: (0.2, 0.2, 0.2))",
            "fluid.shapes[0].shape.kind.minor_radius",
        ),
        (
            "(kind: Box(half_extents: (0.1, 0.1, 0.1)), translation: (0.2, 0.2, 0.2), scale: 0.0)",
            "fluid.shapes[0].shape.scale",
        ),
        (
            "(kind: Sphere(radius: 0.1), translation: (0.2, inf, 0.2))",
            "fluid.shapes[0].shape.translation",
        ),
        (
            "(kind: Mesh(path: \"no_such_mesh.obj\"), translation: (0.2, 0.2, 0.2))",
            "fluid.shapes[0].shape.kind.path",
        ),
    ];
    for (shape, field) in cases {
        let e = with_shape(shape).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("shapes.fluid.ron"), "no file in `{msg}`");
        assert!(
            msg.contains(&format!("`{field}`")),
            "`{msg}` does not name `{field}`"
        );
    }
    // The missing mesh also names the mesh file it looked for.
    let e = with_shape("(kind: Mesh(path: \"no_such_mesh.obj\"))").unwrap_err();
    assert!(
        e.to_string()
            .contains("no_such_mesh.obj: cannot read the mesh"),
        "{e}"
    );
}
