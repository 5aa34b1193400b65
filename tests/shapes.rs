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

/// A unit cube (12 triangles, outward) as glTF buffers: 8 positions (f32) then 36 u16
/// indices.
fn cube_buffer() -> Vec<u8> {
    let mut b = Vec::new();
    for i in 0..8u32 {
        for a in 0..3 {
            b.extend_from_slice(&(((i >> a) & 1) as f32).to_le_bytes());
        }
    }
    // Faces by their corners (bit 0 = x, 1 = y, 2 = z), counter-clockwise seen from out.
    let quads = [
        [0, 2, 3, 1], // z = 0
        [4, 5, 7, 6], // z = 1
        [0, 1, 5, 4], // y = 0
        [2, 6, 7, 3], // y = 1
        [0, 4, 6, 2], // x = 0
        [1, 3, 7, 5], // x = 1
    ];
    for [a, b2, c, d] in quads {
        for i in [a, b2, c, a, c, d] {
            b.extend_from_slice(&(i as u16).to_le_bytes());
        }
    }
    b
}

/// glTF JSON placing the cube under a parent node (translation 0.1) and a child (scale
/// 0.1), its buffer at `uri` (`None`: the GLB binary chunk).
fn cube_json(uri: Option<&str>) -> String {
    let uri = uri.map(|u| format!(r#","uri":"{u}""#)).unwrap_or_default();
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"translation":[0.1,0.1,0.1],"children":[1]}},{{"scale":[0.1,0.1,0.1],"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "accessors":[
          {{"bufferView":0,"componentType":5126,"count":8,"type":"VEC3","min":[0,0,0],"max":[1,1,1]}},
          {{"bufferView":1,"componentType":5123,"count":36,"type":"SCALAR"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":96}},{{"buffer":0,"byteOffset":96,"byteLength":72}}],
        "buffers":[{{"byteLength":168{uri}}}]}}"#
    )
}

fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&b);
    out
}

/// glTF shapes: `.glb`, `.gltf` with an external buffer and with a base64 one give the same
/// mesh with the node transforms applied, and fill a scene shape like an OBJ would; a
/// buffer path leaving the file's folder, or over the mesh budget, is refused by field.
#[test]
fn gltf_meshes_load_with_their_node_transforms() {
    use base64::Engine;
    let dir = std::env::temp_dir().join(format!("fm_gltf_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bin = cube_buffer();
    std::fs::write(dir.join("cube.bin"), &bin).unwrap();
    std::fs::write(dir.join("cube.gltf"), cube_json(Some("cube.bin"))).unwrap();
    std::fs::write(dir.join("cube.glb"), glb(&cube_json(None), &bin)).unwrap();
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bin);
    let data_uri = format!("data:application/octet-stream;base64,{b64}");
    std::fs::write(dir.join("embedded.gltf"), cube_json(Some(&data_uri))).unwrap();
    for name in ["cube.gltf", "cube.glb", "embedded.gltf"] {
        let m = TriMesh::load(dir.join(name)).unwrap();
        assert_eq!(m.triangles.len(), 12, "{name}");
        let (lo, hi) = m.bounds();
        assert!(
            (lo - Vec3::splat(0.1)).abs().max_element() < 1e-6,
            "{name}: {lo}"
        );
        assert!(
            (hi - Vec3::splat(0.2)).abs().max_element() < 1e-6,
            "{name}: {hi}"
        );
        assert!(
            (m.signed_volume() - 1e-3).abs() < 1e-9,
            "{name}: {}",
            m.signed_volume()
        );
    }
    // As a scene shape: the cube of 0.1 m at spacing 0.01 holds 1,000 particles.
    std::fs::write(
        dir.join("cube.fluid.ron"),
        "(fluid: (spacing: 0.01, shapes: [(shape: (kind: Mesh(path: \"cube.glb\")))]),
          container: (min: (0, 0, 0), max: (0.3, 0.3, 0.3)))",
    )
    .unwrap();
    let limits = SimulationLimits::default();
    let s = FluidScene::load_in(dir.join("cube.fluid.ron"), &dir, &limits).unwrap();
    let sim = SimulationResources::from_scene(&s, &limits).unwrap();
    assert_eq!(sim.fluid.len(), 1000);
    // A buffer outside the file's folder, and the budget (file plus buffers).
    std::fs::write(dir.join("escape.gltf"), cube_json(Some("../cube.bin"))).unwrap();
    let e = TriMesh::load(dir.join("escape.gltf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("buffers[0].uri") && e.contains("escape.gltf"),
        "{e}"
    );
    let e = TriMesh::load_limited(dir.join("cube.gltf"), 700)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mesh budget"), "{e}");
    let e = TriMesh::load(dir.join("cube.bin")).unwrap_err().to_string();
    assert!(e.contains(".gltf or .glb"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
