//! Pictures without a GPU: particles splatted on the CPU as shaded discs with a depth
//! buffer, from a camera fixed by the scene's container. `fluid-morph render` turns the
//! PLY frames of a run into PNG images, a contact sheet and an animated GIF
//! ([`crate::preview::files`]); `fluid-morph plot` draws metrics.csv ([`plot`]). The
//! rasteriser and [`RenderOptions`] are always built; the files and plots need the
//! `pictures` feature (png, gif, plotters).

#[cfg(feature = "pictures")]
pub mod files;
mod options;
#[cfg(feature = "pictures")]
pub mod plot;

pub use options::RenderOptions;

use glam::{Mat3, Vec3};

pub use crate::run::RunInfo;

/// A pinhole camera looking at `target` from `eye`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position (m).
    pub eye: Vec3,
    /// Point looked at (m).
    pub target: Vec3,
    /// Vertical field of view (radians).
    pub fov_y: f32,
}

impl Camera {
    /// A camera that sees the whole box `[min, max]` from the front, a little from above
    /// and from the right (y is up).
    pub fn framing(min: Vec3, max: Vec3, aspect: f32) -> Self {
        let centre = 0.5 * (min + max);
        let radius = 0.5 * (max - min).length();
        let fov_y = 40f32.to_radians();
        let fov = fov_y.min(2.0 * ((fov_y * 0.5).tan() * aspect).atan());
        let dist = radius / (0.5 * fov).sin();
        let dir = Vec3::new(0.35, 0.45, 1.0).normalize();
        Self {
            eye: centre + dist * dir,
            target: centre,
            fov_y,
        }
    }

    /// A camera from the same side as [`Camera::framing`] that fits the box `[min, max]`
    /// tightly: every corner inside the view, with a 6 % margin.
    pub fn fitting(min: Vec3, max: Vec3, aspect: f32) -> Self {
        let mut cam = Self::framing(min, max, aspect);
        let centre = 0.5 * (min + max);
        let b = Self {
            eye: centre + Vec3::new(0.35, 0.45, 1.0).normalize(),
            target: centre,
            fov_y: cam.fov_y,
        }
        .basis();
        let tan_y = (0.5 * cam.fov_y).tan();
        let tan_x = tan_y * aspect;
        let mut dist = 1e-3f32;
        for i in 0..8u32 {
            let c = Vec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            ) - centre;
            let (x, y, z) = (c.dot(b.x_axis), c.dot(b.y_axis), c.dot(b.z_axis));
            dist = dist.max(z + x.abs() / tan_x).max(z + y.abs() / tan_y);
        }
        cam.eye = centre + 1.06 * dist * b.z_axis;
        cam.target = centre;
        cam
    }

    fn basis(&self) -> Mat3 {
        let f = (self.target - self.eye).normalize();
        let up = if f.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
        let r = f.cross(up).normalize();
        let u = r.cross(f);
        Mat3::from_cols(r, u, -f)
    }
}

/// What colours the particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Colouring {
    /// Speed from 0 (blue) to `max` (white) m/s.
    Speed {
        /// Speed drawn fully white (m/s).
        max: f32,
    },
    /// One colour.
    Flat([u8; 3]),
}

/// One set of particles to draw.
pub struct Layer<'a> {
    /// Positions (m).
    pub position: &'a [Vec3],
    /// Velocities (m/s), read by [`Colouring::Speed`].
    pub velocity: &'a [Vec3],
    /// Disc diameter (m).
    pub diameter: f32,
    /// Colour rule.
    pub colouring: Colouring,
}

/// An RGB image with a depth buffer.
#[derive(Debug, Clone)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, rows from the top.
    pub rgb: Vec<u8>,
    depth: Vec<f32>,
}

/// The background colour.
pub const BACKGROUND: [u8; 3] = [24, 26, 32];

impl Image {
    /// A blank image of the background colour.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        let mut rgb = Vec::with_capacity(n * 3);
        for _ in 0..n {
            rgb.extend_from_slice(&BACKGROUND);
        }
        Self {
            width,
            height,
            rgb,
            depth: vec![f32::INFINITY; n],
        }
    }

    /// Number of pixels that are not the background colour.
    pub fn covered_pixels(&self) -> usize {
        self.rgb
            .chunks_exact(3)
            .filter(|p| *p != BACKGROUND)
            .count()
    }

    /// Copies `tile` into this image with its top-left corner at `(x, y)` (clipped).
    pub fn blit(&mut self, tile: &Image, x: u32, y: u32) {
        for ty in 0..tile.height {
            let iy = y + ty;
            if iy >= self.height {
                break;
            }
            let w = tile.width.min(self.width.saturating_sub(x)) as usize;
            let src = (ty * tile.width) as usize * 3;
            let dst = (iy * self.width + x) as usize * 3;
            self.rgb[dst..dst + 3 * w].copy_from_slice(&tile.rgb[src..src + 3 * w]);
        }
    }

    /// Draws the edges of the box `[min, max]` as thin grey lines (behind particles that
    /// are nearer).
    pub fn draw_box(&mut self, cam: &Camera, min: Vec3, max: Vec3) {
        let c = |i: u32| {
            Vec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            )
        };
        for a in 0..8u32 {
            for bit in [1, 2, 4] {
                if a & bit == 0 {
                    self.draw_line(cam, c(a), c(a | bit), [90, 96, 110]);
                }
            }
        }
    }

    fn draw_line(&mut self, cam: &Camera, a: Vec3, b: Vec3, colour: [u8; 3]) {
        let steps = 400;
        for k in 0..=steps {
            let p = a.lerp(b, k as f32 / steps as f32);
            if let Some((x, y, z, _)) = self.project(cam, p) {
                let (xi, yi) = (x as i64, y as i64);
                if xi >= 0 && yi >= 0 && (xi as u32) < self.width && (yi as u32) < self.height {
                    let i = yi as usize * self.width as usize + xi as usize;
                    if z < self.depth[i] {
                        self.rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
                    }
                }
            }
        }
    }

    /// Pixel position, depth and pixels per metre at that depth of `p`, if in front.
    fn project(&self, cam: &Camera, p: Vec3) -> Option<(f32, f32, f32, f32)> {
        let b = cam.basis().transpose();
        let v = b * (p - cam.eye);
        let z = -v.z;
        if z <= 1e-6 {
            return None;
        }
        let focal = 0.5 * self.height as f32 / (0.5 * cam.fov_y).tan();
        let x = 0.5 * self.width as f32 + focal * v.x / z;
        let y = 0.5 * self.height as f32 - focal * v.y / z;
        Some((x, y, z, focal / z))
    }

    /// Splats every particle of `layer` as a shaded disc (a sphere's silhouette lit from
    /// the upper left, darker with distance), nearest in front.
    pub fn splat(&mut self, cam: &Camera, layer: &Layer) {
        let b = cam.basis().transpose();
        let focal = 0.5 * self.height as f32 / (0.5 * cam.fov_y).tan();
        let (w, h) = (self.width as f32, self.height as f32);
        let dist = (cam.target - cam.eye).length();
        let light = Vec3::new(-0.4, 0.6, 0.7).normalize();
        for (i, p) in layer.position.iter().enumerate() {
            if !p.is_finite() {
                continue;
            }
            let v = b * (*p - cam.eye);
            let z = -v.z;
            if z <= 1e-6 {
                continue;
            }
            let cx = 0.5 * w + focal * v.x / z;
            let cy = 0.5 * h - focal * v.y / z;
            let r = (0.5 * layer.diameter * focal / z).max(0.7);
            if cx + r < 0.0 || cy + r < 0.0 || cx - r >= w || cy - r >= h {
                continue;
            }
            let base = match layer.colouring {
                Colouring::Speed { max } => {
                    let s = layer.velocity.get(i).map_or(0.0, |u| u.length());
                    speed_colour((s / max.max(1e-6)).clamp(0.0, 1.0))
                }
                Colouring::Flat(c) => [c[0] as f32, c[1] as f32, c[2] as f32],
            };
            // Farther particles are dimmer (depth cue), relative to the target distance.
            let fog = (1.25 - 0.5 * z / dist).clamp(0.35, 1.0);
            let x0 = (cx - r).floor().max(0.0) as u32;
            let x1 = ((cx + r).ceil() as u32).min(self.width - 1);
            let y0 = (cy - r).floor().max(0.0) as u32;
            let y1 = ((cy + r).ceil() as u32).min(self.height - 1);
            for py in y0..=y1 {
                for px in x0..=x1 {
                    let dx = (px as f32 + 0.5 - cx) / r;
                    let dy = (py as f32 + 0.5 - cy) / r;
                    let q = dx * dx + dy * dy;
                    if q > 1.0 {
                        continue;
                    }
                    let nz = (1.0 - q).sqrt();
                    let depth = z - nz * 0.5 * layer.diameter;
                    let k = py as usize * self.width as usize + px as usize;
                    if depth >= self.depth[k] {
                        continue;
                    }
                    self.depth[k] = depth;
                    let n = Vec3::new(dx, -dy, nz);
                    let shade = fog * (0.35 + 0.65 * n.dot(light).max(0.0));
                    for (out, b) in self.rgb[3 * k..3 * k + 3].iter_mut().zip(base) {
                        *out = (b * shade).clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
    }
}

/// A triangle mesh to draw ([`Image::draw_mesh`]): the fluid's surface or an obstacle.
#[derive(Debug, Clone, Copy)]
pub struct MeshLayer<'a> {
    /// Vertex positions (m).
    pub positions: &'a [Vec3],
    /// Unit vertex normals, outwards.
    pub normals: &'a [Vec3],
    /// Vertex indices per triangle, counter-clockwise seen from outside.
    pub triangles: &'a [[u32; 3]],
    /// Foam per vertex, 0 (clear water) to 1 (white), or empty for none.
    pub foam: &'a [f32],
    /// How the surface looks.
    pub look: MeshLook,
}

/// How [`Image::draw_mesh`] shades a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeshLook {
    /// Glossy water ([`WATER`], the sky reflected at grazing angles, a sharp highlight),
    /// back faces culled.
    Water,
    /// A matt solid of this colour (RGB, 0-255), drawn from both sides (a mesh file's
    /// faces may be wound either way).
    Solid([f32; 3]),
}

/// The water's colour where it is deep and still, and its foam.
pub const WATER: [f32; 3] = [28.0, 96.0, 176.0];
/// The obstacles' colour in `fluid-morph render`.
pub const OBSTACLE: [f32; 3] = [150.0, 140.0, 128.0];
const FOAM: [f32; 3] = [232.0, 242.0, 250.0];
const SKY: [f32; 3] = [150.0, 185.0, 215.0];

impl Image {
    /// Draws `mesh`, nearest in front: as lit water ([`MeshLook::Water`]: a water colour
    /// with a diffuse and a specular light from the upper left, the sky reflected at
    /// grazing angles (Schlick's Fresnel term), foam tinted towards white; back faces
    /// culled) or as a matt solid ([`MeshLook::Solid`], both sides).
    pub fn draw_mesh(&mut self, cam: &Camera, mesh: &MeshLayer) {
        let b = cam.basis().transpose();
        let focal = 0.5 * self.height as f32 / (0.5 * cam.fov_y).tan();
        let (w, h) = (self.width as f32, self.height as f32);
        let light = Vec3::new(-0.4, 0.6, 0.7).normalize();
        let screen: Vec<Option<Vec3>> = mesh
            .positions
            .iter()
            .map(|p| {
                let v = b * (*p - cam.eye);
                let z = -v.z;
                (z > 1e-6 && p.is_finite())
                    .then(|| Vec3::new(0.5 * w + focal * v.x / z, 0.5 * h - focal * v.y / z, z))
            })
            .collect();
        for t in mesh.triangles {
            let [ia, ib, ic] = t.map(|i| i as usize);
            let (Some(a), Some(bb), Some(c)) = (screen[ia], screen[ib], screen[ic]) else {
                continue;
            };
            // Signed area on screen (y down): a counter-clockwise face seen from outside
            // has a negative area here; others face away.
            let area = (bb.x - a.x) * (c.y - a.y) - (bb.y - a.y) * (c.x - a.x);
            if area == 0.0 || (area > 0.0 && mesh.look == MeshLook::Water) {
                continue;
            }
            let x0 = a.x.min(bb.x).min(c.x).floor().max(0.0) as u32;
            let x1 = (a.x.max(bb.x).max(c.x).ceil().min(w - 1.0)).max(0.0) as u32;
            let y0 = a.y.min(bb.y).min(c.y).floor().max(0.0) as u32;
            let y1 = (a.y.max(bb.y).max(c.y).ceil().min(h - 1.0)).max(0.0) as u32;
            if a.x.max(bb.x).max(c.x) < 0.0 || a.y.max(bb.y).max(c.y) < 0.0 {
                continue;
            }
            let foam = |i: usize| mesh.foam.get(i).copied().unwrap_or(0.0);
            for py in y0..=y1 {
                for px in x0..=x1 {
                    let (x, y) = (px as f32 + 0.5, py as f32 + 0.5);
                    // Barycentric weights from the edge functions.
                    let wa = ((bb.x - x) * (c.y - y) - (bb.y - y) * (c.x - x)) / area;
                    let wb = ((c.x - x) * (a.y - y) - (c.y - y) * (a.x - x)) / area;
                    let wc = 1.0 - wa - wb;
                    if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                        continue;
                    }
                    let depth = wa * a.z + wb * bb.z + wc * c.z;
                    let k = py as usize * self.width as usize + px as usize;
                    if depth >= self.depth[k] {
                        continue;
                    }
                    self.depth[k] = depth;
                    let n = (wa * mesh.normals[ia] + wb * mesh.normals[ib] + wc * mesh.normals[ic])
                        .normalize_or_zero();
                    let p =
                        wa * mesh.positions[ia] + wb * mesh.positions[ib] + wc * mesh.positions[ic];
                    let view = (cam.eye - p).normalize_or_zero();
                    if let MeshLook::Solid(colour) = mesh.look {
                        // Lit from whichever side faces the camera.
                        let n = if n.dot(view) < 0.0 { -n } else { n };
                        let diffuse = n.dot(light).max(0.0);
                        for (out, c) in self.rgb[3 * k..3 * k + 3].iter_mut().zip(colour) {
                            *out = (c * (0.35 + 0.65 * diffuse)).clamp(0.0, 255.0) as u8;
                        }
                        continue;
                    }
                    let diffuse = n.dot(light).max(0.0);
                    let half = (light + view).normalize_or_zero();
                    let specular = n.dot(half).max(0.0).powi(48);
                    let fresnel = 0.04 + 0.96 * (1.0 - n.dot(view).clamp(0.0, 1.0)).powi(5);
                    let f = (wa * foam(ia) + wb * foam(ib) + wc * foam(ic)).clamp(0.0, 1.0);
                    for ch in 0..3 {
                        let body = WATER[ch] + (FOAM[ch] - WATER[ch]) * f;
                        let lit = body * (0.45 + 0.55 * diffuse);
                        let v =
                            lit + (SKY[ch] - lit) * fresnel * (1.0 - f) + 255.0 * 0.6 * specular;
                        self.rgb[3 * k + ch] = v.clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
    }
}

/// Blue (slow) through cyan to white (fast), `t` in `[0, 1]`.
fn speed_colour(t: f32) -> [f32; 3] {
    let stops = [
        (0.0, [30.0, 90.0, 200.0]),
        (0.5, [60.0, 200.0, 230.0]),
        (1.0, [250.0, 250.0, 250.0]),
    ];
    let (a, b) = if t < 0.5 {
        (stops[0], stops[1])
    } else {
        (stops[1], stops[2])
    };
    let u = (t - a.0) / (b.0 - a.0);
    [
        a.1[0] + u * (b.1[0] - a.1[0]),
        a.1[1] + u * (b.1[1] - a.1[1]),
        a.1[2] + u * (b.1[2] - a.1[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_particle_lands_where_the_camera_looks_and_nearer_ones_cover_it() {
        let (min, max) = (Vec3::ZERO, Vec3::ONE);
        let cam = Camera::framing(min, max, 1.0);
        let mut img = Image::new(64, 64);
        let centre = [Vec3::splat(0.5)];
        img.splat(
            &cam,
            &Layer {
                position: &centre,
                velocity: &[Vec3::ZERO],
                diameter: 0.1,
                colouring: Colouring::Flat([200, 0, 0]),
            },
        );
        let mid = (32 * 64 + 32) * 3;
        assert!(
            img.rgb[mid] > 60 && img.rgb[mid + 1] == 0,
            "{:?}",
            &img.rgb[mid..mid + 3]
        );
        let red = img.covered_pixels();
        assert!(red > 10 && red < 64 * 64 / 4, "{red} pixels");
        // A green particle between the eye and the red one hides it at the centre.
        let nearer = [Vec3::splat(0.5).lerp(cam.eye, 0.3)];
        img.splat(
            &cam,
            &Layer {
                position: &nearer,
                velocity: &[Vec3::ZERO],
                diameter: 0.1,
                colouring: Colouring::Flat([0, 200, 0]),
            },
        );
        assert!(img.rgb[mid + 1] > 60 && img.rgb[mid] == 0);
        // Behind the camera or NaN: nothing drawn.
        let mut blank = Image::new(16, 16);
        let behind = [cam.eye + (cam.eye - cam.target), Vec3::NAN];
        blank.splat(
            &cam,
            &Layer {
                position: &behind,
                velocity: &[Vec3::ZERO; 2],
                diameter: 0.1,
                colouring: Colouring::Flat([255, 255, 255]),
            },
        );
        assert_eq!(blank.covered_pixels(), 0);
    }

    #[test]
    fn the_framing_camera_sees_every_corner_of_the_box() {
        let (min, max) = (Vec3::ZERO, Vec3::new(1.2, 0.6, 0.6));
        let cam = Camera::framing(min, max, 4.0 / 3.0);
        let img = Image::new(160, 120);
        for i in 0..8u32 {
            let p = Vec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            );
            let (x, y, _, _) = img.project(&cam, p).unwrap();
            assert!(
                (0.0..160.0).contains(&x) && (0.0..120.0).contains(&y),
                "{p}: {x} {y}"
            );
        }
    }
}
