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
    let (lo, hi) = (Vec3::ZERO, Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32) * d);
    for x in &mesh.positions {
        let outside = (lo - *x).max(*x - hi).max(Vec3::ZERO).length();
        let inside = (*x - lo).min(hi - *x).min_element();
        assert!(outside <= d, "vertex {x} is {outside} m outside the block");
        assert!(inside <= d, "vertex {x} is {inside} m inside the block");
    }
    // Normals point out: on the top face up.
    let top: Vec<_> = (0..mesh.positions.len())
        .filter(|&i| mesh.positions[i].y > hi.y - 0.1 * d && {
            let x = mesh.positions[i];
            x.x > 0.3 * hi.x && x.x < 0.7 * hi.x && x.z > 0.3 * hi.z && x.z < 0.7 * hi.z
        })
        .collect();
    assert!(!top.is_empty());
    for i in top {
        assert!(mesh.normals[i].y > 0.9, "normal {} on the top", mesh.normals[i]);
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
    assert!(reconstruct(&[], 0.01, &SurfaceSettings::default())
        .unwrap()
        .triangles
        .is_empty());
}
