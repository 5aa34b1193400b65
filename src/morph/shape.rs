//! Shapes a scene can fill with fluid or control particles: analytic solids and triangle
//! meshes, each placed by translation, rotation and uniform scale.

use crate::check::{FieldError, finite3, positive};
use crate::io::mesh::{MeshError, TriMesh};
use crate::morph::winding::WindingNumber;
use glam::{EulerRot, Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What the shape is, in its own (local) frame. Analytic shapes are centred at the origin;
/// torus and capsule run along the local `y` axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShapeKind {
    /// A ball.
    Sphere {
        /// Radius (m).
        radius: f32,
    },
    /// A box.
    Box {
        /// Half the edge lengths (m).
        half_extents: Vec3,
    },
    /// A ring around the `y` axis.
    Torus {
        /// Distance from the centre to the tube's centre line (m).
        major_radius: f32,
        /// Radius of the tube (m), below `major_radius`.
        minor_radius: f32,
    },
    /// A cylinder with hemispherical caps along `y`.
    Capsule {
        /// Half the length of the cylindrical part (m).
        half_length: f32,
        /// Radius (m).
        radius: f32,
    },
    /// A triangle mesh (`.obj`, `.stl`, `.gltf` or `.glb`: every triangle primitive with its
    /// node transforms). Inside is decided by the generalized winding
    /// number, so holes and flipped faces are tolerated.
    Mesh {
        /// Path of the mesh file, relative to the scene file's folder (CLI) or the asset
        /// folder (plugin).
        path: String,
        /// If set, the mesh is first centred on its bounding box and scaled uniformly so
        /// that its largest extent is this size (m); otherwise its own units are metres.
        #[serde(default)]
        size: Option<f32>,
    },
}

/// A shape placed in the world: `world = translation + rotation * (scale * local)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    /// The shape in its local frame.
    pub kind: ShapeKind,
    /// Translation (m, default zero).
    #[serde(default)]
    pub translation: Vec3,
    /// Rotation as Euler angles in degrees, applied about x, then y, then z (default none).
    #[serde(default)]
    pub rotation_degrees: Vec3,
    /// Uniform scale (default 1).
    #[serde(default = "one")]
    pub scale: f32,
}

fn one() -> f32 {
    1.0
}

/// A shape ready for inside tests (meshes loaded and prepared).
#[derive(Debug, Clone)]
pub struct Shape {
    kind: Prepared,
    rotation: Quat,
    inv_rotation: Quat,
    translation: Vec3,
    scale: f32,
    /// Local bounds.
    local: (Vec3, Vec3),
}

#[derive(Debug, Clone)]
enum Prepared {
    Sphere(f32),
    Box(Vec3),
    Torus(f32, f32),
    Capsule(f32, f32),
    Mesh {
        winding: Box<WindingNumber>,
        /// Mesh-to-local: `local = (mesh - offset) * factor`.
        offset: Vec3,
        factor: f32,
    },
}

impl ShapeSpec {
    /// The rotation of the placement.
    pub fn rotation(&self) -> Quat {
        let r = self.rotation_degrees * (std::f32::consts::PI / 180.0);
        Quat::from_euler(EulerRot::ZYX, r.z, r.y, r.x)
    }

    /// Checks the numbers (positive sizes, finite placement), naming the sub-field.
    pub fn check(&self) -> Result<(), FieldError> {
        let bad = |f: &str, why: String| Err(FieldError::new(f, why));
        let pos = positive;
        let fin3 = finite3;
        match &self.kind {
            ShapeKind::Sphere { radius } => pos("kind.radius", *radius)?,
            ShapeKind::Box { half_extents } => {
                for (a, v) in ["x", "y", "z"].iter().zip(half_extents.to_array()) {
                    pos(&format!("kind.half_extents.{a}"), v)?;
                }
            }
            ShapeKind::Torus {
                major_radius,
                minor_radius,
            } => {
                pos("kind.major_radius", *major_radius)?;
                pos("kind.minor_radius", *minor_radius)?;
                if minor_radius >= major_radius {
                    return bad(
                        "kind.minor_radius",
                        format!("must be below major_radius ({major_radius}), got {minor_radius}"),
                    );
                }
            }
            ShapeKind::Capsule {
                half_length,
                radius,
            } => {
                pos("kind.radius", *radius)?;
                if !(half_length.is_finite() && *half_length >= 0.0) {
                    return bad(
                        "kind.half_length",
                        format!("must be a finite number >= 0, got {half_length}"),
                    );
                }
            }
            ShapeKind::Mesh { path, size } => {
                if path.trim().is_empty() {
                    return bad("kind.path", "must name a mesh file".into());
                }
                if let Some(s) = size {
                    pos("kind.size", *s)?;
                }
            }
        }
        fin3("translation", self.translation)?;
        fin3("rotation_degrees", self.rotation_degrees)?;
        pos("scale", self.scale)
    }

    /// Local bounds of an analytic shape; `None` for meshes (see [`ShapeSpec::world_bounds`]).
    fn analytic_local(&self) -> Option<(Prepared, Vec3)> {
        Some(match &self.kind {
            ShapeKind::Sphere { radius } => (Prepared::Sphere(*radius), Vec3::splat(*radius)),
            ShapeKind::Box { half_extents } => (Prepared::Box(*half_extents), *half_extents),
            ShapeKind::Torus {
                major_radius,
                minor_radius,
            } => (
                Prepared::Torus(*major_radius, *minor_radius),
                Vec3::new(
                    major_radius + minor_radius,
                    *minor_radius,
                    major_radius + minor_radius,
                ),
            ),
            ShapeKind::Capsule {
                half_length,
                radius,
            } => (
                Prepared::Capsule(*half_length, *radius),
                Vec3::new(*radius, half_length + radius, *radius),
            ),
            ShapeKind::Mesh { .. } => return None,
        })
    }

    /// World-space bounds without preparing the shape; meshes need their mesh.
    pub fn world_bounds(&self, mesh: Option<&TriMesh>) -> Option<(Vec3, Vec3)> {
        let local = match (self.analytic_local(), &self.kind, mesh) {
            (Some((_, e)), _, _) => (-e, e),
            (None, ShapeKind::Mesh { size, .. }, Some(m)) => mesh_local_bounds(m, *size).0,
            _ => return None,
        };
        Some(placed_bounds(
            local,
            self.rotation(),
            self.translation,
            self.scale,
        ))
    }

    /// Prepares an analytic shape, or a mesh shape from a mesh already loaded.
    pub fn prepare_with(&self, mesh: Option<&TriMesh>) -> Option<Shape> {
        if let Some((kind, e)) = self.analytic_local() {
            return Some(self.placed(kind, (-e, e)));
        }
        match (&self.kind, mesh) {
            (ShapeKind::Mesh { size, .. }, Some(m)) => Some(Self::mesh_shape(self, m, *size)),
            _ => None,
        }
    }

    /// Prepares the shape; mesh paths are resolved against `base` (a folder).
    pub fn prepare(&self, base: &Path) -> Result<Shape, MeshError> {
        if let ShapeKind::Mesh { path, .. } = &self.kind {
            let mesh = TriMesh::load(base.join(path))?;
            return Ok(self.prepare_with(Some(&mesh)).expect("mesh given"));
        }
        Ok(self.prepare_with(None).expect("analytic shape"))
    }

    /// A mesh shape from an already loaded mesh.
    pub fn mesh_shape(spec: &ShapeSpec, mesh: &TriMesh, size: Option<f32>) -> Shape {
        let (local, offset, factor) = mesh_local_bounds(mesh, size);
        let kind = Prepared::Mesh {
            winding: Box::new(WindingNumber::new(mesh)),
            offset,
            factor,
        };
        spec.placed(kind, local)
    }

    fn placed(&self, kind: Prepared, local: (Vec3, Vec3)) -> Shape {
        let rotation = self.rotation();
        Shape {
            kind,
            rotation,
            inv_rotation: rotation.inverse(),
            translation: self.translation,
            scale: self.scale,
            local,
        }
    }
}

/// How a mesh file is fitted into its shape's local frame: `local = (v - offset) * factor`
/// (`size` fits its largest extent; without it the file's coordinates are kept).
pub(crate) fn mesh_fit(mesh: &TriMesh, size: Option<f32>) -> (Vec3, f32) {
    let (_, offset, factor) = mesh_local_bounds(mesh, size);
    (offset, factor)
}

/// Local bounds of a mesh after the optional `size` fit, and the fit (`offset`, `factor`).
fn mesh_local_bounds(mesh: &TriMesh, size: Option<f32>) -> ((Vec3, Vec3), Vec3, f32) {
    let (lo, hi) = mesh.bounds();
    let (offset, factor) = match size {
        Some(s) => (
            (lo + hi) * 0.5,
            s / (hi - lo).max_element().max(f32::MIN_POSITIVE),
        ),
        None => (Vec3::ZERO, 1.0),
    };
    (
        ((lo - offset) * factor, (hi - offset) * factor),
        offset,
        factor,
    )
}

/// World bounds of local bounds placed by `rotation`, `translation` and `scale`.
fn placed_bounds(
    local: (Vec3, Vec3),
    rotation: Quat,
    translation: Vec3,
    scale: f32,
) -> (Vec3, Vec3) {
    let (lo, hi) = local;
    let mut wlo = Vec3::splat(f32::INFINITY);
    let mut whi = Vec3::splat(f32::NEG_INFINITY);
    for k in 0..8 {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        let w = translation + rotation * (c * scale);
        wlo = wlo.min(w);
        whi = whi.max(w);
    }
    (wlo, whi)
}

impl Shape {
    /// The world point in the shape's local frame.
    #[inline]
    pub fn to_local(&self, p: Vec3) -> Vec3 {
        self.inv_rotation * (p - self.translation) / self.scale
    }

    /// Whether the world point `p` is inside.
    pub fn contains(&self, p: Vec3) -> bool {
        let q = self.to_local(p);
        match &self.kind {
            Prepared::Sphere(r) => q.length_squared() <= r * r,
            Prepared::Box(e) => q.abs().cmple(*e).all(),
            Prepared::Torus(big, small) => {
                let ring = Vec3::new(q.x, 0.0, q.z).length() - big;
                ring * ring + q.y * q.y <= small * small
            }
            Prepared::Capsule(half, r) => {
                let y = q.y.clamp(-half, *half);
                (q - Vec3::new(0.0, y, 0.0)).length_squared() <= r * r
            }
            Prepared::Mesh {
                winding,
                offset,
                factor,
            } => {
                let m = q / *factor + *offset;
                winding.at(m.as_dvec3()).abs() > 0.5
            }
        }
    }

    /// Signed distance from the world point `p` to the surface (m, negative inside):
    /// exact for the analytic shapes; for a mesh the distance to its nearest triangle,
    /// negative where the winding number says inside ([`Shape::contains`]).
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        let q = self.to_local(p);
        let local = match &self.kind {
            Prepared::Sphere(r) => q.length() - r,
            Prepared::Box(e) => {
                let d = q.abs() - *e;
                d.max(Vec3::ZERO).length() + d.max_element().min(0.0)
            }
            Prepared::Torus(big, small) => {
                let ring = Vec3::new(q.x, 0.0, q.z).length() - big;
                (ring * ring + q.y * q.y).sqrt() - small
            }
            Prepared::Capsule(half, r) => {
                let y = q.y.clamp(-half, *half);
                (q - Vec3::new(0.0, y, 0.0)).length() - r
            }
            Prepared::Mesh {
                winding,
                offset,
                factor,
            } => {
                let m = (q / *factor + *offset).as_dvec3();
                let d = (winding.distance(m) * *factor as f64) as f32;
                if winding.at(m).abs() > 0.5 { -d } else { d }
            }
        };
        local * self.scale
    }

    /// World-space axis-aligned bounds (of the rotated local bounds).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        placed_bounds(self.local, self.rotation, self.translation, self.scale)
    }

    /// The exact volume of an analytic shape (m^3); `None` for meshes.
    pub fn analytic_volume(&self) -> Option<f64> {
        use std::f64::consts::PI;
        let s3 = (self.scale as f64).powi(3);
        let v = match &self.kind {
            Prepared::Sphere(r) => 4.0 / 3.0 * PI * (*r as f64).powi(3),
            Prepared::Box(e) => 8.0 * e.x as f64 * e.y as f64 * e.z as f64,
            Prepared::Torus(big, small) => 2.0 * PI * PI * *big as f64 * (*small as f64).powi(2),
            Prepared::Capsule(half, r) => {
                let r = *r as f64;
                PI * r * r * 2.0 * *half as f64 + 4.0 / 3.0 * PI * r.powi(3)
            }
            Prepared::Mesh { .. } => return None,
        };
        Some(v * s3)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `kind` moved, turned about all three axes and scaled: every placement at once.
    pub(crate) fn spec(kind: ShapeKind) -> ShapeSpec {
        ShapeSpec {
            kind,
            translation: Vec3::new(0.3, 0.2, 0.1),
            rotation_degrees: Vec3::new(10.0, 20.0, 30.0),
            scale: 0.5,
        }
    }

    #[test]
    fn signed_distances_agree_with_the_inside_test_and_the_mesh_with_its_solid() {
        let mesh = crate::morph::winding::tests_support::uv_sphere(32, 64);
        let ball = spec(ShapeKind::Sphere { radius: 1.0 })
            .prepare_with(None)
            .unwrap();
        let mesh_ball = ShapeSpec::mesh_shape(
            &spec(ShapeKind::Box {
                half_extents: Vec3::ONE,
            }),
            &mesh,
            None,
        );
        let shapes = [
            ball.clone(),
            spec(ShapeKind::Box {
                half_extents: Vec3::new(0.3, 0.5, 0.2),
            })
            .prepare_with(None)
            .unwrap(),
            spec(ShapeKind::Torus {
                major_radius: 0.6,
                minor_radius: 0.2,
            })
            .prepare_with(None)
            .unwrap(),
            spec(ShapeKind::Capsule {
                half_length: 0.4,
                radius: 0.25,
            })
            .prepare_with(None)
            .unwrap(),
            mesh_ball.clone(),
        ];
        let mut state = 7u32;
        let mut rand = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1 << 24) as f32 - 0.5
        };
        for _ in 0..400 {
            let p = Vec3::new(0.3, 0.2, 0.1) + 1.6 * Vec3::new(rand(), rand(), rand());
            for (i, s) in shapes.iter().enumerate() {
                let d = s.signed_distance(p);
                if d.abs() > 1e-3 {
                    assert_eq!(d < 0.0, s.contains(p), "shape {i} at {p}: {d}");
                }
            }
            // The tessellated ball is within its chord error of the ball (scale 0.5).
            let (exact, meshed) = (ball.signed_distance(p), mesh_ball.signed_distance(p));
            assert!(
                (exact - meshed).abs() < 2e-3,
                "{p}: {exact} against {meshed}"
            );
        }
        // Scale and placement: the ball of radius 0.5 about the translation.
        let c = Vec3::new(0.3, 0.2, 0.1);
        assert!((ball.signed_distance(c + Vec3::new(0.0, 0.8, 0.0)) - 0.3).abs() < 1e-6);
        assert!((ball.signed_distance(c) + 0.5).abs() < 1e-6);
    }
}
