//! Triangle meshes of placed shapes, for drawing them: a scene's obstacles in the viewer,
//! in `fluid-morph render` and as `obstacles.{ply,obj}` beside a run's frames, in the
//! simulation's coordinates (an artist renders them with the fluid's surface).
//!
//! Analytic kinds are revolved profiles (sphere, capsule, torus: exact normals) or six
//! quads (box: flat faces); a mesh kind is the file's own triangles, fitted and placed
//! as the simulation places them, wound outwards where its signed volume says it was
//! wound inwards, with area-weighted vertex normals. Pure: no scene file, no ECS.

use super::shape::{ShapeKind, ShapeSpec, mesh_fit};
use crate::io::mesh::TriMesh;
use crate::surface::SurfaceMesh;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_PI_2, PI, TAU};

/// Segments around the axis of a revolved shape.
pub const AROUND: u32 = 64;
/// Segments along a half circle of a revolved profile (a sphere's pole to pole, a
/// capsule's cap, half a torus's tube).
pub const ALONG: u32 = 24;

/// The surface of `spec` in world space: its own triangles for a mesh kind (`mesh` the
/// loaded file; `None` when it is not given), a tessellation of [`AROUND`] by [`ALONG`]
/// segments for the revolved kinds. Triangles wind counter-clockwise seen from outside.
pub fn shape_surface(spec: &ShapeSpec, mesh: Option<&TriMesh>) -> Option<SurfaceMesh> {
    let local = match &spec.kind {
        ShapeKind::Sphere { radius } => revolve(&arc(*radius, 0.0, 0.0, PI, 2 * ALONG), AROUND),
        ShapeKind::Capsule {
            half_length,
            radius,
        } => {
            let mut p = arc(*radius, *half_length, 0.0, FRAC_PI_2, ALONG);
            p.extend(arc(*radius, -*half_length, FRAC_PI_2, PI, ALONG));
            revolve(&p, AROUND)
        }
        ShapeKind::Torus {
            major_radius,
            minor_radius,
        } => {
            // The tube's circle from its outer equator downwards (so the revolved quads
            // face out), closed.
            let n = 2 * ALONG;
            let p: Vec<Profile> = (0..=n)
                .map(|k| {
                    let v = -TAU * k as f32 / n as f32;
                    let nrm = Vec2::new(v.cos(), v.sin());
                    Profile {
                        rho: major_radius + minor_radius * nrm.x,
                        y: minor_radius * nrm.y,
                        normal: nrm,
                    }
                })
                .collect();
            revolve(&p, AROUND)
        }
        ShapeKind::Box { half_extents } => cuboid(*half_extents),
        ShapeKind::Mesh { size, .. } => fitted_mesh(mesh?, *size),
    };
    Some(place(local, spec))
}

/// Several surfaces as one mesh (indices offset).
pub fn merge(parts: impl IntoIterator<Item = SurfaceMesh>) -> SurfaceMesh {
    let mut out = SurfaceMesh::default();
    for m in parts {
        let base = out.positions.len() as u32;
        out.positions.extend(m.positions);
        out.normals.extend(m.normals);
        out.triangles
            .extend(m.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    out
}

/// One point of a profile revolved about the y axis: distance from the axis, height and
/// the outward normal in the (rho, y) plane.
#[derive(Debug, Clone, Copy)]
struct Profile {
    rho: f32,
    y: f32,
    normal: Vec2,
}

/// `segments + 1` points of a circle of radius `r` centred on the axis at height `y0`,
/// from polar angle `from` to `to` (0 is the top).
fn arc(r: f32, y0: f32, from: f32, to: f32, segments: u32) -> Vec<Profile> {
    (0..=segments)
        .map(|k| {
            let phi = from + (to - from) * k as f32 / segments as f32;
            let normal = Vec2::new(phi.sin().max(0.0), phi.cos());
            Profile {
                rho: r * normal.x,
                y: y0 + r * normal.y,
                normal,
            }
        })
        .collect()
}

/// The profile (top to bottom on its outer side) revolved in `around` segments; quads
/// between two points on the axis are left out.
fn revolve(profile: &[Profile], around: u32) -> SurfaceMesh {
    let mut m = SurfaceMesh::default();
    let ring = around + 1;
    for p in profile {
        for j in 0..=around {
            let u = TAU * j as f32 / around as f32;
            let (s, c) = u.sin_cos();
            m.positions.push(Vec3::new(p.rho * c, p.y, p.rho * s));
            m.normals
                .push(Vec3::new(p.normal.x * c, p.normal.y, p.normal.x * s).normalize_or_zero());
        }
    }
    for i in 0..profile.len().saturating_sub(1) as u32 {
        for j in 0..around {
            let a = i * ring + j;
            let (b, c, d) = (a + ring, a + ring + 1, a + 1);
            if profile[i as usize + 1].rho > 0.0 {
                m.triangles.push([a, c, b]);
            }
            if profile[i as usize].rho > 0.0 {
                m.triangles.push([a, d, c]);
            }
        }
    }
    m
}

/// A box of half extents `e`: six quads of their own four vertices (flat normals).
fn cuboid(e: Vec3) -> SurfaceMesh {
    let mut m = SurfaceMesh::default();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two in-face directions with (u x v) = n.
            let (mut u, mut v) = (Vec3::ZERO, Vec3::ZERO);
            u[(axis + 1) % 3] = 1.0;
            v[(axis + 2) % 3] = sign;
            let base = m.positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                m.positions.push((n + a * u + b * v) * e);
                m.normals.push(n);
            }
            m.triangles.push([base, base + 1, base + 2]);
            m.triangles.push([base, base + 2, base + 3]);
        }
    }
    m
}

/// A mesh file fitted as the simulation fits it (`size`), wound outwards where its signed
/// volume is negative, with area-weighted vertex normals.
fn fitted_mesh(mesh: &TriMesh, size: Option<f32>) -> SurfaceMesh {
    let (offset, factor) = mesh_fit(mesh, size);
    let positions: Vec<Vec3> = mesh
        .vertices
        .iter()
        .map(|v| (*v - offset) * factor)
        .collect();
    let mut triangles = mesh.triangles.clone();
    if crate::io::mesh::signed_volume(&positions, &triangles) < 0.0 {
        triangles.iter_mut().for_each(|t| t.swap(1, 2));
    }
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in &triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        // Twice the area times the unit normal.
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += n;
        }
    }
    normals
        .iter_mut()
        .for_each(|n| *n = n.normalize_or(Vec3::Y));
    SurfaceMesh {
        positions,
        normals,
        triangles,
    }
}

/// Local coordinates to world: scaled, rotated, translated as [`ShapeSpec`] places them.
fn place(mut m: SurfaceMesh, spec: &ShapeSpec) -> SurfaceMesh {
    let r = spec.rotation();
    m.positions
        .iter_mut()
        .for_each(|p| *p = spec.translation + r * (*p * spec.scale));
    m.normals.iter_mut().for_each(|n| *n = r * *n);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::morph::shape::tests::spec;

    /// Closed, wound outwards (volume within `tol` of the exact one), every vertex on the
    /// surface, every normal the distance's gradient there.
    fn check(s: &ShapeSpec, mesh: Option<&TriMesh>, tol: f64) {
        let m = shape_surface(s, mesh).unwrap();
        let shape = s.prepare_with(mesh).unwrap();
        let exact = match shape.analytic_volume() {
            Some(v) => v,
            None => {
                let m0 = mesh.unwrap();
                crate::io::mesh::signed_volume(&m0.vertices, &m0.triangles).abs()
                    * f64::from(s.scale).powi(3)
            }
        };
        let v = m.enclosed_volume();
        assert!(
            (v - exact).abs() < tol * exact,
            "{:?}: volume {v} against {exact}",
            s.kind
        );
        let scale = s.scale;
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!(
                shape.signed_distance(*p).abs() < 1e-5,
                "{:?}: a vertex {} off the surface",
                s.kind,
                shape.signed_distance(*p)
            );
            let e = 1e-3 * scale;
            let g = Vec3::new(
                shape.signed_distance(*p + e * Vec3::X) - shape.signed_distance(*p - e * Vec3::X),
                shape.signed_distance(*p + e * Vec3::Y) - shape.signed_distance(*p - e * Vec3::Y),
                shape.signed_distance(*p + e * Vec3::Z) - shape.signed_distance(*p - e * Vec3::Z),
            );
            // Box corners and edges have no gradient; the faces' normals are checked there.
            if !matches!(s.kind, ShapeKind::Box { .. } | ShapeKind::Mesh { .. }) {
                assert!(
                    g.normalize().dot(*n) > 0.999,
                    "{:?}: normal {n} against the gradient {g}",
                    s.kind
                );
            }
        }
        assert_eq!(m.normals.len(), m.positions.len());
    }

    #[test]
    fn analytic_surfaces_enclose_their_volume_with_exact_normals() {
        // The revolved shapes are inscribed polyhedra: their volume falls short by about
        // (2 pi / AROUND)^2 / 6 of the exact one (0.16 % at 64 segments), the torus by
        // that plus its tube's polygon, (2 pi / (2 ALONG))^2 / 6 (0.29 %).
        check(&spec(ShapeKind::Sphere { radius: 1.0 }), None, 4e-3);
        check(
            &spec(ShapeKind::Capsule {
                half_length: 0.4,
                radius: 0.25,
            }),
            None,
            4e-3,
        );
        check(
            &spec(ShapeKind::Torus {
                major_radius: 0.6,
                minor_radius: 0.2,
            }),
            None,
            6e-3,
        );
        check(
            &spec(ShapeKind::Box {
                half_extents: Vec3::new(0.3, 0.5, 0.2),
            }),
            None,
            1e-6,
        );
    }

    #[test]
    fn a_mesh_is_its_own_triangles_fitted_placed_and_wound_outwards() {
        let ball = crate::morph::winding::tests_support::uv_sphere(24, 48);
        let mut inward = ball.clone();
        inward.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        for m in [&ball, &inward] {
            let s = spec(ShapeKind::Mesh {
                path: "ball.obj".into(),
                size: Some(2.0),
            });
            // The same triangles, moved in f32.
            check(&s, Some(m), 1e-6);
            let out = shape_surface(&s, Some(m)).unwrap();
            assert_eq!(out.triangles.len(), m.triangles.len());
            assert!(out.enclosed_volume() > 0.0);
        }
        assert!(
            shape_surface(
                &spec(ShapeKind::Mesh {
                    path: "ball.obj".into(),
                    size: None
                }),
                None
            )
            .is_none()
        );
    }

    #[test]
    fn merged_surfaces_keep_each_ones_triangles() {
        let a = shape_surface(&spec(ShapeKind::Sphere { radius: 1.0 }), None).unwrap();
        let b = shape_surface(
            &spec(ShapeKind::Box {
                half_extents: Vec3::ONE,
            }),
            None,
        )
        .unwrap();
        let (va, vb) = (a.enclosed_volume(), b.enclosed_volume());
        let m = merge([a.clone(), b.clone()]);
        assert_eq!(m.triangles.len(), a.triangles.len() + b.triangles.len());
        assert!((m.enclosed_volume() - va - vb).abs() < 1e-9 * (va + vb));
    }
}
