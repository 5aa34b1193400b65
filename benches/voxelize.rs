//! Voxelizer cost: a torus mesh of about 100k (and 400k) triangles voxelized into about
//! 100k lattice points with the fast winding number, against the bundled bunny.
//!
//! `cargo bench --bench voxelize`

#[path = "common/cpu.rs"]
mod cpu;

use bevy_fluid_morph::io::mesh::TriMesh;
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::morph::voxelize::{lattice_volume, voxelize};
use glam::Vec3;
use std::time::Instant;

fn torus_mesh(n: u32, m: u32) -> TriMesh {
    let (big, small) = (1.0f32, 0.4f32);
    let mut t = TriMesh::default();
    for i in 0..n {
        let u = std::f32::consts::TAU * i as f32 / n as f32;
        for j in 0..m {
            let v = std::f32::consts::TAU * j as f32 / m as f32;
            t.vertices.push(Vec3::new(
                (big + small * v.cos()) * u.cos(),
                small * v.sin(),
                (big + small * v.cos()) * u.sin(),
            ));
        }
    }
    for i in 0..n {
        for j in 0..m {
            let a = i * m + j;
            let b = ((i + 1) % n) * m + j;
            let c = ((i + 1) % n) * m + (j + 1) % m;
            let d = i * m + (j + 1) % m;
            t.triangles.push([a, d, c]);
            t.triangles.push([a, c, b]);
        }
    }
    t
}

fn run(name: &str, mesh: &TriMesh, spacing: f32, exact: Option<f64>) {
    let spec = ShapeSpec {
        kind: ShapeKind::Mesh {
            path: name.into(),
            size: None,
        },
        translation: Vec3::ZERO,
        rotation_degrees: Vec3::ZERO,
        scale: 1.0,
    };
    let t0 = Instant::now();
    let shape = ShapeSpec::mesh_shape(&spec, mesh, None);
    let build = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let pts = voxelize(&shape, spacing, 100_000_000).unwrap();
    let query = t1.elapsed().as_secs_f64();
    let v = lattice_volume(pts.len(), spacing);
    let err = exact
        .map(|e| format!("{:+.2} %", (v - e) / e * 100.0))
        .unwrap_or_else(|| "-".into());
    println!(
        "| {name} | {} | {} | {build:.3} | {query:.2} | {:.0} | {err} |",
        mesh.triangles.len(),
        pts.len(),
        pts.len() as f64 / query
    );
}

fn main() {
    println!("{}", cpu::describe());
    println!(
        "| mesh | triangles | points | hierarchy build (s) | voxelize (s) | points/s | volume error |"
    );
    println!("|---|---|---|---|---|---|---|");
    let exact = 2.0 * std::f64::consts::PI.powi(2) * 1.0 * 0.4f64.powi(2);
    let bunny = TriMesh::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/meshes/bunny.obj"
    ))
    .unwrap();
    let (lo, hi) = bunny.bounds();
    let bunny_spacing = (hi - lo).max_element() / 60.0;
    let bunny_exact = bunny.signed_volume().abs();
    run("bunny", &bunny, bunny_spacing, Some(bunny_exact));
    for (n, m) in [(250u32, 200u32), (500, 400)] {
        run("torus", &torus_mesh(n, m), 0.03, Some(exact));
    }
}
