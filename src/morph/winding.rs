//! Generalized winding number of a triangle soup (Jacobson et al. 2013), accelerated with a
//! bounding-volume hierarchy and the first-order far-field (dipole) expansion of Barill et
//! al. 2018, "Fast winding numbers for soups and clouds".
//!
//! `w(q) = sum_t Omega_t(q) / 4 pi` is 1 inside a closed, outward-oriented mesh and 0
//! outside; holes and flipped faces only perturb it locally, so `w > 1/2` is an inside test
//! that survives them. A cluster of triangles far from `q` (distance above [`BETA`] times
//! its radius) contributes `N . (p - q) / (4 pi |p - q|^3)`, with `N` the cluster's vector
//! area and `p` its area-weighted centre.

use crate::io::mesh::TriMesh;
use glam::DVec3;

/// Far-field acceptance ratio: a node is expanded exactly unless the query is more than
/// `BETA` node radii from its centre.
pub const BETA: f64 = 2.5;
const LEAF: usize = 8;

#[derive(Debug, Clone)]
struct Node {
    /// Area-weighted centre of the node's triangles.
    center: DVec3,
    /// Sum of the triangles' vector areas `(b - a) x (c - a) / 2`.
    area: DVec3,
    /// Largest distance from `center` to a vertex of the node's triangles.
    radius: f64,
    /// Children (`left`, `left + 1`... stored as explicit indices), or a leaf range.
    kind: NodeKind,
}

#[derive(Debug, Clone)]
enum NodeKind {
    Inner(u32, u32),
    Leaf(u32, u32),
}

/// A mesh prepared for fast winding-number queries.
#[derive(Debug, Clone)]
pub struct WindingNumber {
    tris: Vec<[DVec3; 3]>,
    nodes: Vec<Node>,
}

impl WindingNumber {
    /// Builds the hierarchy (median splits along the longest axis of the centroids).
    pub fn new(mesh: &TriMesh) -> Self {
        let mut tris: Vec<[DVec3; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| mesh.vertices[i as usize].as_dvec3()))
            .collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF + 1);
        build(&mut tris, 0, &mut nodes);
        Self { tris, nodes }
    }

    /// Winding number at `q`.
    pub fn at(&self, q: DVec3) -> f64 {
        let mut sum = 0.0;
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            let d = node.center - q;
            let dist = d.length();
            if dist > BETA * node.radius {
                sum += node.area.dot(d) / (dist * dist * dist);
                continue;
            }
            match node.kind {
                NodeKind::Leaf(a, b) => {
                    for t in &self.tris[a as usize..b as usize] {
                        sum += 2.0 * solid_angle(t, q);
                    }
                }
                NodeKind::Inner(l, r) => {
                    stack[top] = l;
                    stack[top + 1] = r;
                    top += 2;
                }
            }
        }
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Distance from `q` to the nearest triangle (branch and bound over the hierarchy:
    /// a node is opened only if its bounding sphere can hold a triangle nearer than the
    /// nearest found so far). Infinite for a mesh without triangles.
    pub fn distance(&self, q: DVec3) -> f64 {
        let mut best = f64::INFINITY;
        if self.nodes.is_empty() {
            return best;
        }
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if (node.center - q).length() - node.radius >= best {
                continue;
            }
            match node.kind {
                NodeKind::Leaf(a, b) => {
                    for t in &self.tris[a as usize..b as usize] {
                        best = best.min((closest_on_triangle(t, q) - q).length());
                    }
                }
                NodeKind::Inner(l, r) => {
                    // The nearer child last, so that it is opened first.
                    let dl = (self.nodes[l as usize].center - q).length_squared();
                    let dr = (self.nodes[r as usize].center - q).length_squared();
                    let (near, far) = if dl <= dr { (l, r) } else { (r, l) };
                    stack[top] = far;
                    stack[top + 1] = near;
                    top += 2;
                }
            }
        }
        best
    }

    /// Exact winding number by summing every triangle (for tests and checks).
    pub fn exact(&self, q: DVec3) -> f64 {
        self.tris.iter().map(|t| solid_angle(t, q)).sum::<f64>() / (2.0 * std::f64::consts::PI)
    }
}

/// The point of triangle `t` nearest to `q` (Ericson, "Real-Time Collision Detection",
/// 5.1.5: the Voronoi regions of the vertices, edges and face).
fn closest_on_triangle(t: &[DVec3; 3], q: DVec3) -> DVec3 {
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, q - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = q - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = q - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let den = va + vb + vc;
    if den.abs() < 1e-300 {
        // A degenerate (zero-area) triangle: its nearest vertex.
        return [a, b, c]
            .into_iter()
            .min_by(|x, y| {
                (*x - q)
                    .length_squared()
                    .total_cmp(&(*y - q).length_squared())
            })
            .expect("three vertices");
    }
    let (v, w) = (vb / den, vc / den);
    a + ab * v + ac * w
}

/// Half the solid angle of triangle `t` seen from `q` (Van Oosterom & Strackee 1983), signed
/// by orientation.
fn solid_angle(t: &[DVec3; 3], q: DVec3) -> f64 {
    let (a, b, c) = (t[0] - q, t[1] - q, t[2] - q);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    num.atan2(den)
}

/// Builds the subtree over `tris` (whose first triangle has global index `offset`) and
/// returns its node index.
fn build(tris: &mut [[DVec3; 3]], offset: usize, nodes: &mut Vec<Node>) -> u32 {
    let mut area = DVec3::ZERO;
    let mut weighted = DVec3::ZERO;
    let mut total = 0.0;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for t in tris.iter() {
        let n = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]);
        let a = n.length();
        let c = (t[0] + t[1] + t[2]) / 3.0;
        area += n;
        weighted += a * c;
        total += a;
        lo = lo.min(c);
        hi = hi.max(c);
    }
    let center = if total > 0.0 {
        weighted / total
    } else {
        (lo + hi) * 0.5
    };
    let radius = tris
        .iter()
        .flat_map(|t| t.iter())
        .map(|v| (*v - center).length())
        .fold(0.0, f64::max);
    let index = nodes.len() as u32;
    nodes.push(Node {
        center,
        area,
        radius,
        kind: NodeKind::Leaf(offset as u32, (offset + tris.len()) as u32),
    });
    if tris.len() > LEAF {
        let e = hi - lo;
        let axis = if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        };
        let mid = tris.len() / 2;
        let key = |t: &[DVec3; 3]| t[0][axis] + t[1][axis] + t[2][axis];
        tris.select_nth_unstable_by(mid, |a, b| key(a).total_cmp(&key(b)));
        let (left, right) = tris.split_at_mut(mid);
        let l = build(left, offset, nodes);
        let r = build(right, offset + mid, nodes);
        nodes[index as usize].kind = NodeKind::Inner(l, r);
    }
    index
}

#[cfg(test)]
pub(crate) mod tests_support {
    use crate::io::mesh::TriMesh;
    use glam::Vec3;

    /// A UV sphere of radius 1.
    pub(crate) fn uv_sphere(stacks: u32, slices: u32) -> TriMesh {
        let mut m = TriMesh::default();
        for i in 0..=stacks {
            let th = std::f32::consts::PI * i as f32 / stacks as f32;
            for j in 0..slices {
                let ph = 2.0 * std::f32::consts::PI * j as f32 / slices as f32;
                m.vertices.push(Vec3::new(
                    th.sin() * ph.cos(),
                    th.cos(),
                    th.sin() * ph.sin(),
                ));
            }
        }
        for i in 0..stacks {
            for j in 0..slices {
                let a = i * slices + j;
                let b = i * slices + (j + 1) % slices;
                let c = a + slices;
                let d = b + slices;
                m.triangles.push([a, b, c]);
                m.triangles.push([b, d, c]);
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::uv_sphere;
    use super::*;

    #[test]
    fn inside_is_one_outside_is_zero_and_fast_matches_exact() {
        let m = uv_sphere(24, 48);
        let w = WindingNumber::new(&m);
        // Orientation: flip if our quad order came out inward.
        let sign = w.exact(DVec3::ZERO).signum();
        assert!((w.exact(DVec3::ZERO).abs() - 1.0).abs() < 1e-9);
        for q in [
            DVec3::ZERO,
            DVec3::new(0.5, 0.2, -0.3),
            DVec3::new(0.9, 0.0, 0.0),
            DVec3::new(1.2, 0.0, 0.0),
            DVec3::new(3.0, -2.0, 1.0),
        ] {
            let (fast, exact) = (w.at(q) * sign, w.exact(q) * sign);
            assert!(
                (fast - exact).abs() < 0.02,
                "{q}: fast {fast}, exact {exact}"
            );
            let inside = q.length() < 0.99;
            assert_eq!(exact > 0.5, inside, "{q}: {exact}");
        }
    }

    #[test]
    fn the_distance_is_the_nearest_triangle_s() {
        let m = uv_sphere(24, 48);
        let w = WindingNumber::new(&m);
        let brute = |q: DVec3| {
            w.tris
                .iter()
                .map(|t| (closest_on_triangle(t, q) - q).length())
                .fold(f64::INFINITY, f64::min)
        };
        for q in [
            DVec3::ZERO,
            DVec3::new(0.5, 0.2, -0.3),
            DVec3::new(0.99, 0.0, 0.01),
            DVec3::new(1.2, 0.3, 0.0),
            DVec3::new(3.0, -2.0, 1.0),
        ] {
            let (fast, slow) = (w.distance(q), brute(q));
            assert_eq!(fast, slow, "{q}");
            // A fine UV sphere: within its chord error of | |q| - 1 |.
            assert!(
                (fast - (q.length() - 1.0).abs()).abs() < 0.01,
                "{q}: {fast}"
            );
        }
        // Vertex, edge and face regions of one triangle.
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        assert_eq!(closest_on_triangle(&t, DVec3::new(-1.0, -1.0, 0.5)), t[0]);
        assert_eq!(
            closest_on_triangle(&t, DVec3::new(0.5, -1.0, 0.0)),
            DVec3::new(0.5, 0.0, 0.0)
        );
        assert_eq!(
            closest_on_triangle(&t, DVec3::new(0.25, 0.25, 2.0)),
            DVec3::new(0.25, 0.25, 0.0)
        );
    }

    #[test]
    fn holes_and_flipped_faces_only_perturb_it() {
        let mut m = uv_sphere(24, 48);
        let w0 = WindingNumber::new(&m);
        let sign = w0.exact(DVec3::ZERO).signum();
        // Remove every 10th triangle and flip every 11th.
        let mut k = 0;
        m.triangles.retain(|_| {
            k += 1;
            k % 10 != 0
        });
        for (i, t) in m.triangles.iter_mut().enumerate() {
            if i % 11 == 0 {
                t.swap(1, 2);
            }
        }
        let w = WindingNumber::new(&m);
        let inside = w.at(DVec3::new(0.1, 0.2, 0.0)) * sign;
        let outside = w.at(DVec3::new(1.5, 0.0, 0.0)) * sign;
        assert!(inside > 0.5 && inside < 1.0, "{inside}");
        assert!(outside.abs() < 0.5, "{outside}");
    }
}
