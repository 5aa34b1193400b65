//! Binary little-endian PLY point clouds (Blender, ParaView, Houdini, MeshLab read them).

use glam::Vec3;
use std::io::{self, Write};
use std::path::Path;

/// Writes points with velocities as a binary PLY: properties `x y z vx vy vz` (float32).
/// Points are written in the order given.
pub fn write_points<W: Write>(
    mut w: W,
    position: &[Vec3],
    velocity: &[Vec3],
    comment: &str,
) -> io::Result<()> {
    assert_eq!(position.len(), velocity.len());
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment {}\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n\
         property float vx\nproperty float vy\nproperty float vz\nend_header\n",
        comment.replace('\n', " "),
        position.len()
    )?;
    let mut buf = Vec::with_capacity(24 * 4096);
    for (p, v) in position.iter().zip(velocity) {
        for c in [p.x, p.y, p.z, v.x, v.y, v.z] {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if buf.len() >= 24 * 4096 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)?;
    w.flush()
}

/// Writes a PLY file atomically: to `path.tmp`, then renamed, so a reader never sees a
/// half-written frame.
pub fn write_points_file(
    path: &Path,
    position: &[Vec3],
    velocity: &[Vec3],
    comment: &str,
) -> io::Result<()> {
    super::write_atomic(path, |w| write_points(w, position, velocity, comment))
}

fn bad(m: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, m.into())
}

/// The header of a binary little-endian PLY file (through `end_header`) and its body.
fn split_header(bytes: &[u8]) -> io::Result<(&str, &[u8])> {
    let end = b"end_header\n";
    let hdr_end = bytes
        .windows(end.len())
        .position(|w| w == end)
        .ok_or_else(|| bad("no end_header"))?
        + end.len();
    let header = std::str::from_utf8(&bytes[..hdr_end]).map_err(|_| bad("header is not UTF-8"))?;
    if !header.starts_with("ply\nformat binary_little_endian 1.0\n") {
        return Err(bad("not a binary little-endian PLY"));
    }
    Ok((header, &bytes[hdr_end..]))
}

/// The count of `element NAME N` in `header`.
fn element_count(header: &str, name: &str) -> io::Result<usize> {
    header
        .lines()
        .find_map(|l| {
            l.strip_prefix("element ")?
                .strip_prefix(name)?
                .strip_prefix(' ')
        })
        .ok_or_else(|| bad(format!("no {name} element")))?
        .trim()
        .parse()
        .map_err(|_| bad(format!("bad {name} count")))
}

/// Reads back a file written by [`write_points`]: positions and velocities.
pub fn read_points(bytes: &[u8]) -> io::Result<(Vec<Vec3>, Vec<Vec3>)> {
    let (header, body) = split_header(bytes)?;
    let n = element_count(header, "vertex")?;
    if body.len() != n * 24 {
        return Err(bad("body length does not match the vertex count"));
    }
    let f = |k: usize| f32::from_le_bytes(body[k * 4..k * 4 + 4].try_into().unwrap());
    let mut p = Vec::with_capacity(n);
    let mut v = Vec::with_capacity(n);
    for i in 0..n {
        let b = i * 6;
        p.push(Vec3::new(f(b), f(b + 1), f(b + 2)));
        v.push(Vec3::new(f(b + 3), f(b + 4), f(b + 5)));
    }
    Ok((p, v))
}

/// A triangle mesh read back by [`read_mesh`]: positions, unit normals, triangles.
pub type MeshParts = (Vec<Vec3>, Vec<Vec3>, Vec<[u32; 3]>);

/// Reads back a surface mesh as `fluid-morph surface` writes it (binary little-endian;
/// `x y z nx ny nz` floats per vertex, faces as a `uchar` count of 3 and `uint` indices).
pub fn read_mesh(bytes: &[u8]) -> io::Result<MeshParts> {
    let (header, body) = split_header(bytes)?;
    let (n, m) = (
        element_count(header, "vertex")?,
        element_count(header, "face")?,
    );
    if body.len() != n * 24 + m * 13 {
        return Err(bad(format!(
            "body length {} does not match {n} vertices and {m} faces",
            body.len()
        )));
    }
    let f = |k: usize| f32::from_le_bytes(body[k * 4..k * 4 + 4].try_into().unwrap());
    let (mut p, mut nrm) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let b = i * 6;
        p.push(Vec3::new(f(b), f(b + 1), f(b + 2)));
        nrm.push(Vec3::new(f(b + 3), f(b + 4), f(b + 5)));
    }
    let faces = &body[n * 24..];
    let mut t = Vec::with_capacity(m);
    for k in 0..m {
        let r = &faces[k * 13..k * 13 + 13];
        if r[0] != 3 {
            return Err(bad(format!("face {k} has {} vertices, not 3", r[0])));
        }
        let ix = |j: usize| u32::from_le_bytes(r[1 + 4 * j..5 + 4 * j].try_into().unwrap());
        let tri = [ix(0), ix(1), ix(2)];
        if tri.iter().any(|&i| i as usize >= n) {
            return Err(bad(format!("face {k} indexes past the {n} vertices")));
        }
        t.push(tri);
    }
    Ok((p, nrm, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let p = vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(-0.5, 0.25, 1e-3)];
        let v = vec![Vec3::new(0.1, 0.2, 0.3), Vec3::ZERO];
        let mut buf = Vec::new();
        write_points(&mut buf, &p, &v, "frame 1").unwrap();
        let text = String::from_utf8_lossy(&buf[..200.min(buf.len())]).to_string();
        assert!(text.contains("element vertex 2"));
        let (p2, v2) = read_points(&buf).unwrap();
        assert_eq!(p, p2);
        assert_eq!(v, v2);
        assert!(read_points(&buf[..buf.len() - 1]).is_err());
    }
}
