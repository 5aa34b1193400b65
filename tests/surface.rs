//! Surface meshes (`surface`, splashsurf_lib): a resting block's mesh encloses the fluid's
//! volume, is closed and hugs the particles; the meshes of a run folder parse back in
//! third-party readers (tobj, ply-rs) with the counts written.
#![cfg(feature = "surface")]

use bevy::math::Vec3;
use bevy_fluid_morph::surface::{SurfaceSettings, reconstruct};

/// A block of `nx * ny * nz` particles on the lattice of spacing `d` (cell centres).
fn block(n: [u32; 3], d: f32) -> Vec<Vec3> {
    let mut v = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                v.push((Vec3::new(i as f32, j as f32, k as f32) + 0.5) * d);
            }
        }
    }
    v
}

#[test]
fn a_resting_block_is_closed_holds_its_volume_and_hugs_the_particles() {
    let d = 0.01;
    let n = [20, 12, 16];
    let p = block(n, d);
    let mesh = reconstruct(&p, d, &SurfaceSettings::default()).unwrap();
    assert!(!mesh.triangles.is_empty());
    assert_eq!(mesh.positions.len(), mesh.normals.len());
    assert_eq!(mesh.open_edges(), 0, "open or non-manifold edges");
    let fluid = p.len() as f64 * (d as f64).powi(3);
    let v = mesh.enclosed_volume();
    assert!(
        (v / fluid - 1.0).abs() < 0.10,
        "encloses {v:.3e} m^3 against N d^3 = {fluid:.3e}"
    );
    // Within a spacing of the hull (the lattice's box, faces half a spacing out from the
    // outer particles): no vertex further out than d, none deeper inside than d.
    let (lo, hi) = (
        Vec3::ZERO,
        Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32) * d,
    );
    for x in &mesh.positions {
        let outside = (lo - *x).max(*x - hi).max(Vec3::ZERO).length();
        let inside = (*x - lo).min(hi - *x).min_element();
        assert!(outside <= d, "vertex {x} is {outside} m outside the block");
        assert!(inside <= d, "vertex {x} is {inside} m inside the block");
    }
    // Normals point out: on the top face up.
    let top: Vec<_> = (0..mesh.positions.len())
        .filter(|&i| {
            mesh.positions[i].y > hi.y - 0.1 * d && {
                let x = mesh.positions[i];
                x.x > 0.3 * hi.x && x.x < 0.7 * hi.x && x.z > 0.3 * hi.z && x.z < 0.7 * hi.z
            }
        })
        .collect();
    assert!(!top.is_empty());
    for i in top {
        assert!(
            mesh.normals[i].y > 0.9,
            "normal {} on the top",
            mesh.normals[i]
        );
    }
}

#[test]
fn the_settings_are_checked_by_name() {
    let p = block([4, 4, 4], 0.01);
    let bad = SurfaceSettings {
        cube_size: 0.0,
        ..Default::default()
    };
    let e = reconstruct(&p, 0.01, &bad).unwrap_err().to_string();
    assert!(e.contains("cube-size"), "{e}");
    assert!(
        reconstruct(&[], 0.01, &SurfaceSettings::default())
            .unwrap()
            .triangles
            .is_empty()
    );
}

/// `fluid-morph run --surface` and `fluid-morph surface DIR`: a mesh per frame, which
/// tobj (OBJ) and ply-rs (PLY) read back with the vertex and triangle counts of each
/// other; frame 0 (the resting block) closed and within 10 % of N d^3.
#[test]
fn the_meshes_of_a_run_open_in_other_readers() {
    use std::process::Command;
    let dir = std::env::temp_dir().join(format!("fm_surface_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("drop.fluid.ron");
    std::fs::write(
        &scene,
        "(fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
          container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)),
          time: (duration: 0.1, frame_rate: 20.0))",
    )
    .unwrap();
    let out = dir.join("out");
    let bin = env!("CARGO_BIN_EXE_fluid-morph");
    let o = Command::new(bin)
        .args(["run", scene.to_str().unwrap(), "--quiet", "--surface"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("triangles per frame"));
    let surface = out.join("surface");
    let read = |frame: u32| {
        let obj = surface.join(format!("frame_{frame:05}.obj"));
        let (models, _) = tobj::load_obj(
            &obj,
            &tobj::LoadOptions {
                single_index: true,
                ..Default::default()
            },
        )
        .unwrap();
        let m = &models[0].mesh;
        let ply = surface.join(format!("frame_{frame:05}.ply"));
        let parser = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new();
        let p = parser
            .read_ply(&mut std::io::BufReader::new(
                std::fs::File::open(&ply).unwrap(),
            ))
            .unwrap();
        let (pv, pf) = (p.payload["vertex"].len(), p.payload["face"].len());
        assert_eq!(m.positions.len() / 3, pv, "frame {frame}: vertices");
        assert_eq!(m.indices.len() / 3, pf, "frame {frame}: triangles");
        assert_eq!(m.normals.len(), m.positions.len(), "frame {frame}: normals");
        assert!(pf > 100);
        (m.positions.clone(), m.indices.clone())
    };
    for f in 0..=2 {
        read(f);
    }
    // Frame 0 from the OBJ alone: closed, and the block's volume.
    let (pos, idx) = read(0);
    let mesh = bevy_fluid_morph::surface::SurfaceMesh {
        positions: pos.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
        normals: Vec::new(),
        triangles: idx.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
    };
    assert_eq!(mesh.open_edges(), 0);
    let v = mesh.enclosed_volume() / (1000.0 * 0.02f64.powi(3));
    assert!((v - 1.0).abs() < 0.10, "frame 0 encloses {v:.3} N d^3");
    // `surface DIR` writes the same bytes from the frames afterwards (the meshes are sorted:
    // splashsurf's own vertex order changes from run to run).
    let before = std::fs::read(surface.join("frame_00002.ply")).unwrap();
    std::fs::remove_dir_all(&surface).unwrap();
    let s = Command::new(bin)
        .args(["surface", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    assert!(String::from_utf8_lossy(&s.stdout).contains("3 frames"));
    let after = std::fs::read(surface.join("frame_00002.ply")).unwrap();
    assert!(before == after, "run --surface and surface DIR differ");
    // A bad setting names its option; nothing is written.
    std::fs::remove_dir_all(&surface).unwrap();
    let bad = Command::new(bin)
        .args(["surface", out.to_str().unwrap(), "--cube-size", "0"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--cube-size"));
    assert!(!surface.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(feature = "surface_mesh")]
mod common;

/// `FluidSurfacePlugin` (feature `surface_mesh`): a headless app's `Assets<Mesh>` holds the
/// fluid's surface, rebuilt every `every_frames` updates, as a triangle list whose
/// counts match the reconstruction and that encloses the resting block's volume.
#[cfg(feature = "surface_mesh")]
#[test]
fn the_surface_plugin_keeps_a_bevy_mesh_of_the_fluid() {
    use bevy::mesh::{Indices, Mesh, VertexAttributeValues};
    use bevy::prelude::*;
    use bevy_fluid_morph::{FluidSurface, FluidSurfacePlugin};
    let s = common::scene(
        "(fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
          container: (min: (0, 0, 0), max: (0.2, 0.4, 0.2)), gravity: (0, 0, 0))",
    );
    let mut app = common::app_with(&s);
    app.add_plugins(FluidSurfacePlugin {
        every_frames: 2,
        background: false,
        ..Default::default()
    });
    app.update();
    let first = app.world().resource::<FluidSurface>().triangles;
    assert!(first > 100, "{first} triangles");
    let w = app.world();
    let surface = w.resource::<FluidSurface>();
    let mesh = w.resource::<Assets<Mesh>>().get(&surface.mesh).unwrap();
    let Some(Indices::U32(idx)) = mesh.indices() else {
        panic!("no u32 indices")
    };
    assert_eq!(idx.len(), 3 * first);
    let Some(VertexAttributeValues::Float32x3(pos)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("no positions")
    };
    assert!(mesh.attribute(Mesh::ATTRIBUTE_NORMAL).is_some());
    let m = bevy_fluid_morph::surface::SurfaceMesh {
        positions: pos.iter().map(|p| Vec3::from_array(*p)).collect(),
        normals: Vec::new(),
        triangles: idx.chunks(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };
    let v = m.enclosed_volume() / (1000.0 * 0.02f64.powi(3));
    assert!((v - 1.0).abs() < 0.10, "encloses {v:.3} N d^3");
    // Every second update: the next update keeps the mesh, the one after rebuilds it.
    assert_eq!(w.resource::<FluidSurface>().rebuilds, 1);
    app.update();
    assert_eq!(app.world().resource::<FluidSurface>().rebuilds, 1);
    app.update();
    assert_eq!(app.world().resource::<FluidSurface>().rebuilds, 2);
    // Switched off, it stops rebuilding.
    app.world_mut().resource_mut::<FluidSurface>().enabled = false;
    for _ in 0..4 {
        app.update();
    }
    assert_eq!(app.world().resource::<FluidSurface>().rebuilds, 2);
}

/// In the background (the default), the rebuild runs on Bevy's `AsyncComputeTaskPool` and
/// is swapped in by a later update: with the simulation paused, the mesh it installs is the
/// one the foreground reconstruction of the same particles gives, vertex for vertex.
#[cfg(feature = "surface_mesh")]
#[test]
fn a_background_rebuild_installs_the_same_mesh_as_a_foreground_one() {
    use bevy::mesh::{Indices, Mesh, VertexAttributeValues};
    use bevy::prelude::*;
    use bevy_fluid_morph::prelude::*;
    use bevy_fluid_morph::{FluidSurface, FluidSurfacePlugin};
    let s = common::scene(
        "(fluid: (spacing: 0.02, blocks: [(min: (0, 0, 0), max: (0.2, 0.16, 0.12))]),
          container: (min: (0, 0, 0), max: (0.2, 0.4, 0.2)))",
    );
    let mut app = common::app_with(&s);
    app.add_plugins(FluidSurfacePlugin::default());
    // A few steps so the particles are not on their lattice, then paused.
    for _ in 0..3 {
        app.update();
    }
    app.world_mut().resource_mut::<SimulationClock>().paused = true;
    let rebuilds = app.world().resource::<FluidSurface>().rebuilds;
    let mut updates = 0;
    while app.world().resource::<FluidSurface>().rebuilds < rebuilds + 2 {
        app.update();
        updates += 1;
        assert!(updates < 10_000, "no background rebuild finished");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let w = app.world();
    let spacing = w.resource::<FluidParams>().spacing;
    let want = bevy_fluid_morph::surface::reconstruct(
        &w.resource::<FluidParticles>().position,
        spacing,
        &Default::default(),
    )
    .unwrap();
    let surface = w.resource::<FluidSurface>();
    assert_eq!(surface.error, None);
    assert_eq!(surface.triangles, want.triangles.len());
    let mesh = w.resource::<Assets<Mesh>>().get(&surface.mesh).unwrap();
    let Some(Indices::U32(idx)) = mesh.indices() else {
        panic!("no u32 indices")
    };
    let Some(VertexAttributeValues::Float32x3(pos)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("no positions")
    };
    assert_eq!(idx.as_slice(), want.triangles.as_flattened());
    let want_pos: Vec<[f32; 3]> = want.positions.iter().map(|p| p.to_array()).collect();
    assert_eq!(pos, &want_pos);
}
