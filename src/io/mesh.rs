//! Triangle meshes from OBJ, STL (ASCII and binary) and glTF (`.gltf` / `.glb`) files,
//! with errors that name the file and the line (or the glTF mesh and primitive).

use glam::Vec3;
use std::path::Path;

/// A triangle soup: vertex positions and index triples. Orientation and closedness are not
/// assumed (the voxelizer's inside test tolerates holes and flipped faces).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// Largest mesh accepted (triangles), so that a corrupt header cannot ask for gigabytes.
pub const MAX_TRIANGLES: usize = 20_000_000;

/// Why a mesh could not be read.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("{file}: cannot read the mesh: {source}")]
    Io {
        /// The mesh file.
        file: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A line of an OBJ or ASCII STL file is malformed.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The mesh file.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The file as a whole is unusable (no triangles, truncated binary STL, ...).
    #[error("{file}: {message}")]
    Invalid {
        /// The mesh file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// Refuses a mesh file of `size` bytes when it is over `max_bytes`.
pub fn check_size(size: u64, max_bytes: u64, file: &str) -> Result<(), MeshError> {
    if size > max_bytes {
        return Err(MeshError::Invalid {
            file: file.to_string(),
            message: format!(
                "the file has {size} bytes, over the mesh budget of {max_bytes} \
                 (SimulationLimits::max_mesh_bytes)"
            ),
        });
    }
    Ok(())
}

/// Signed volume of the triangles over `vertices` by the divergence theorem (positive for
/// a closed mesh wound counter-clockwise seen from outside).
pub fn signed_volume(vertices: &[Vec3], triangles: &[[u32; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

impl TriMesh {
    /// Reads an `.obj` or `.stl` file (by extension, case-insensitive), of any size.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, MeshError> {
        Self::load_limited(path, u64::MAX)
    }

    /// Like [`TriMesh::load`], but refuses a file larger than `max_bytes` before reading it.
    pub fn load_limited(path: impl AsRef<Path>, max_bytes: u64) -> Result<Self, MeshError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let io = |source| MeshError::Io {
            file: file.clone(),
            source,
        };
        let size = std::fs::metadata(path).map_err(io)?.len();
        check_size(size, max_bytes, &file)?;
        let bytes = std::fs::read(path).map_err(io)?;
        Self::from_bytes_limited(&bytes, &file, max_bytes)
    }

    /// Parses the bytes of a mesh file; the format comes from `file`'s extension (a
    /// `.gltf` file's external buffers are read from beside `file`).
    pub fn from_bytes(bytes: &[u8], file: &str) -> Result<Self, MeshError> {
        Self::from_bytes_limited(bytes, file, u64::MAX)
    }

    /// [`TriMesh::from_bytes`] with a budget for the file and a glTF's external buffers
    /// together.
    pub fn from_bytes_limited(bytes: &[u8], file: &str, max_bytes: u64) -> Result<Self, MeshError> {
        let file = file.to_string();
        let ext = Path::new(&file)
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("obj") => {
                let text = std::str::from_utf8(bytes).map_err(|e| MeshError::Invalid {
                    file: file.clone(),
                    message: format!("not UTF-8 text: {e}"),
                })?;
                Self::from_obj(text, &file)
            }
            Some("stl") => Self::from_stl(bytes, &file),
            Some("gltf" | "glb") => Self::from_gltf(bytes, &file, max_bytes),
            _ => Err(MeshError::Invalid {
                file,
                message: "unknown mesh format: expected a .obj, .stl, .gltf or .glb file".into(),
            }),
        }
    }

    /// Parses glTF 2.0 (JSON `.gltf` or binary `.glb`): every triangle primitive of every
    /// mesh a node of the default scene (else every scene) places, with the node's
    /// transform down the hierarchy; a file without scenes gives its meshes as they are.
    /// Buffers: the `.glb` binary chunk, base64 `data:` URIs, or files beside `file`
    /// (a relative path that stays in that folder; `bytes.len()` plus them within
    /// `max_bytes`). Points and lines are skipped; a file with no triangle is an error.
    pub fn from_gltf(bytes: &[u8], file: &str, max_bytes: u64) -> Result<Self, MeshError> {
        use base64::Engine;
        let invalid = |message: String| MeshError::Invalid {
            file: file.to_string(),
            message,
        };
        let g = gltf::Gltf::from_slice(bytes).map_err(|e| invalid(format!("not glTF: {e}")))?;
        let folder = Path::new(file).parent().unwrap_or(Path::new(""));
        let mut used = bytes.len() as u64;
        let mut buffers: Vec<Vec<u8>> = Vec::new();
        for b in g.document.buffers() {
            let field = format!("buffers[{}].uri", b.index());
            let data = match b.source() {
                gltf::buffer::Source::Bin => g
                    .blob
                    .clone()
                    .ok_or_else(|| invalid(format!("buffers[{}]: no binary chunk", b.index())))?,
                gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                    let (_, payload) = uri
                        .split_once(";base64,")
                        .ok_or_else(|| invalid(format!("{field}: only base64 data URIs")))?;
                    base64::engine::general_purpose::STANDARD
                        .decode(payload)
                        .map_err(|e| invalid(format!("{field}: {e}")))?
                }
                gltf::buffer::Source::Uri(uri) => {
                    let rel = Path::new(uri);
                    let escapes = rel.is_absolute()
                        || uri.contains("://")
                        || rel
                            .components()
                            .any(|c| !matches!(c, std::path::Component::Normal(_)));
                    if escapes {
                        return Err(invalid(format!(
                            "{field}: `{uri}` must be a relative path inside the glTF file's folder"
                        )));
                    }
                    let path = folder.join(rel);
                    let size = std::fs::metadata(&path)
                        .map_err(|e| invalid(format!("{field}: {}: {e}", path.display())))?
                        .len();
                    used = used.saturating_add(size);
                    check_size(used, max_bytes, file)?;
                    std::fs::read(&path)
                        .map_err(|e| invalid(format!("{field}: {}: {e}", path.display())))?
                }
            };
            if (data.len() as u64) < b.length() as u64 {
                return Err(invalid(format!(
                    "buffers[{}]: {} bytes, the file says {}",
                    b.index(),
                    data.len(),
                    b.length()
                )));
            }
            buffers.push(data);
        }
        let mut m = TriMesh::default();
        let mut add = |mesh: gltf::Mesh, transform: glam::Mat4| -> Result<(), MeshError> {
            for p in mesh.primitives() {
                let at = format!("meshes[{}].primitives[{}]", mesh.index(), p.index());
                if p.mode() != gltf::mesh::Mode::Triangles {
                    continue;
                }
                let r = p.reader(|b| buffers.get(b.index()).map(|v| v.as_slice()));
                let positions: Vec<Vec3> = r
                    .read_positions()
                    .ok_or_else(|| invalid(format!("{at}: no POSITION")))?
                    .map(|q| transform.transform_point3(Vec3::from(q)))
                    .collect();
                let base = m.vertices.len() as u32;
                let n = positions.len() as u32;
                let indices: Vec<u32> = match r.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..n).collect(),
                };
                if !indices.len().is_multiple_of(3) {
                    return Err(invalid(format!(
                        "{at}: {} indices, not a multiple of 3",
                        indices.len()
                    )));
                }
                if let Some(&bad) = indices.iter().find(|&&i| i >= n) {
                    return Err(invalid(format!("{at}: index {bad} past its {n} vertices")));
                }
                if m.triangles.len() + indices.len() / 3 > MAX_TRIANGLES {
                    return Err(invalid(format!("over {MAX_TRIANGLES} triangles")));
                }
                if let Some(bad) = positions.iter().find(|v| !v.is_finite()) {
                    return Err(invalid(format!("{at}: a vertex is not finite ({bad})")));
                }
                m.vertices.extend(positions);
                m.triangles.extend(
                    indices
                        .chunks(3)
                        .map(|t| [base + t[0], base + t[1], base + t[2]]),
                );
            }
            Ok(())
        };
        fn walk(
            node: gltf::Node,
            parent: glam::Mat4,
            add: &mut dyn FnMut(gltf::Mesh, glam::Mat4) -> Result<(), MeshError>,
        ) -> Result<(), MeshError> {
            let t = parent * glam::Mat4::from_cols_array_2d(&node.transform().matrix());
            if let Some(mesh) = node.mesh() {
                add(mesh, t)?;
            }
            for c in node.children() {
                walk(c, t, add)?;
            }
            Ok(())
        }
        let doc = &g.document;
        let scenes: Vec<gltf::Scene> = match doc.default_scene() {
            Some(s) => vec![s],
            None => doc.scenes().collect(),
        };
        if scenes.is_empty() {
            for mesh in doc.meshes() {
                add(mesh, glam::Mat4::IDENTITY)?;
            }
        } else {
            for s in scenes {
                for node in s.nodes() {
                    walk(node, glam::Mat4::IDENTITY, &mut add)?;
                }
            }
        }
        if m.triangles.is_empty() {
            return Err(invalid("no triangles in any mesh the scene places".into()));
        }
        Ok(m)
    }

    /// Parses Wavefront OBJ text: `v x y z` and `f a b c ...` (1-based or negative
    /// indices, `a/t/n` forms, polygons fanned into triangles); other records are ignored.
    pub fn from_obj(text: &str, file: &str) -> Result<Self, MeshError> {
        let mut m = TriMesh::default();
        let err = |line: usize, message: String| MeshError::Parse {
            file: file.to_string(),
            line,
            message,
        };
        for (n, raw) in text.lines().enumerate() {
            let line = n + 1;
            let l = raw.split('#').next().unwrap_or("").trim();
            let mut it = l.split_whitespace();
            match it.next() {
                Some("v") => {
                    let mut c = [0.0f32; 3];
                    for (k, slot) in c.iter_mut().enumerate() {
                        let s = it.next().ok_or_else(|| {
                            err(line, format!("vertex needs 3 coordinates, got {k}"))
                        })?;
                        *slot = s
                            .parse()
                            .map_err(|_| err(line, format!("`{s}` is not a number")))?;
                        if !slot.is_finite() {
                            return Err(err(
                                line,
                                format!("vertex coordinate `{s}` is not finite"),
                            ));
                        }
                    }
                    m.vertices.push(Vec3::from_array(c));
                }
                Some("f") => {
                    let mut idx = Vec::with_capacity(4);
                    for s in it {
                        let v = s.split('/').next().unwrap_or("");
                        let i: i64 = v
                            .parse()
                            .map_err(|_| err(line, format!("`{s}` is not a vertex index")))?;
                        let count = m.vertices.len() as i64;
                        let k = if i > 0 { i - 1 } else { count + i };
                        if i == 0 || k < 0 || k >= count {
                            return Err(err(
                                line,
                                format!("vertex index {i} is out of range (1..={count} so far)"),
                            ));
                        }
                        idx.push(k as u32);
                    }
                    if idx.len() < 3 {
                        return Err(err(
                            line,
                            format!("face needs 3 vertices, got {}", idx.len()),
                        ));
                    }
                    for k in 1..idx.len() - 1 {
                        m.triangles.push([idx[0], idx[k], idx[k + 1]]);
                    }
                    if m.triangles.len() > MAX_TRIANGLES {
                        return Err(err(line, format!("more than {MAX_TRIANGLES} triangles")));
                    }
                }
                _ => {}
            }
        }
        m.check(file)?;
        Ok(m)
    }

    /// Parses binary or ASCII STL. Binary is recognised by its size (84 + 50 n bytes);
    /// vertices are not merged.
    pub fn from_stl(bytes: &[u8], file: &str) -> Result<Self, MeshError> {
        let invalid = |message: String| MeshError::Invalid {
            file: file.to_string(),
            message,
        };
        if bytes.len() >= 84 {
            let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
            if bytes.len() as u64 == 84 + 50 * n as u64 {
                if n > MAX_TRIANGLES {
                    return Err(invalid(format!("{n} triangles, more than {MAX_TRIANGLES}")));
                }
                let mut m = TriMesh {
                    vertices: Vec::with_capacity(3 * n),
                    triangles: Vec::with_capacity(n),
                };
                for t in 0..n {
                    let rec = &bytes[84 + 50 * t..84 + 50 * (t + 1)];
                    for v in 0..3 {
                        let mut c = [0.0f32; 3];
                        for (a, slot) in c.iter_mut().enumerate() {
                            let o = 12 + 12 * v + 4 * a;
                            *slot =
                                f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
                        }
                        let p = Vec3::from_array(c);
                        if !p.is_finite() {
                            return Err(invalid(format!("triangle {t} has a non-finite vertex")));
                        }
                        m.vertices.push(p);
                    }
                    let b = 3 * t as u32;
                    m.triangles.push([b, b + 1, b + 2]);
                }
                m.check(file)?;
                return Ok(m);
            }
        }
        let text = std::str::from_utf8(bytes).map_err(|_| {
            invalid(
                "neither a binary STL (size does not match its triangle count) nor ASCII text"
                    .into(),
            )
        })?;
        if !text.trim_start().starts_with("solid") {
            return Err(invalid(
                "neither a binary STL (size does not match its triangle count) nor ASCII STL (`solid ...`)".into(),
            ));
        }
        let mut m = TriMesh::default();
        let mut pending = 0;
        for (n, raw) in text.lines().enumerate() {
            let mut it = raw.split_whitespace();
            if it.next() != Some("vertex") {
                continue;
            }
            let mut c = [0.0f32; 3];
            for slot in &mut c {
                let s = it.next().unwrap_or("");
                *slot = s
                    .parse()
                    .ok()
                    .filter(|v: &f32| v.is_finite())
                    .ok_or_else(|| MeshError::Parse {
                        file: file.to_string(),
                        line: n + 1,
                        message: format!("`{s}` is not a finite coordinate"),
                    })?;
            }
            m.vertices.push(Vec3::from_array(c));
            pending += 1;
            if pending == 3 {
                let b = m.vertices.len() as u32 - 3;
                m.triangles.push([b, b + 1, b + 2]);
                pending = 0;
                if m.triangles.len() > MAX_TRIANGLES {
                    return Err(invalid(format!("more than {MAX_TRIANGLES} triangles")));
                }
            }
        }
        if pending != 0 {
            return Err(invalid("the last facet has fewer than 3 vertices".into()));
        }
        m.check(file)?;
        Ok(m)
    }

    fn check(&self, file: &str) -> Result<(), MeshError> {
        if self.triangles.is_empty() {
            return Err(MeshError::Invalid {
                file: file.to_string(),
                message: "the mesh has no triangles".into(),
            });
        }
        Ok(())
    }

    /// Axis-aligned bounds of the vertices used by triangles.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for t in &self.triangles {
            for &i in t {
                let p = self.vertices[i as usize];
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        (lo, hi)
    }

    /// Signed volume by the divergence theorem (positive for outward-facing closed meshes).
    pub fn signed_volume(&self) -> f64 {
        signed_volume(&self.vertices, &self.triangles)
    }

    /// Binary STL bytes of this mesh (for tests and for users converting shapes).
    pub fn to_binary_stl(&self) -> Vec<u8> {
        let mut out = vec![0u8; 80];
        out.extend_from_slice(&(self.triangles.len() as u32).to_le_bytes());
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            let n = (b - a).cross(c - a).normalize_or_zero();
            for v in [n, a, b, c] {
                for x in v.to_array() {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUBE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
        f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

    #[test]
    fn obj_cube_has_unit_volume_and_quads_are_fanned() {
        let m = TriMesh::from_obj(CUBE, "cube.obj").unwrap();
        assert_eq!(m.triangles.len(), 12);
        assert!((m.signed_volume() - 1.0).abs() < 1e-6);
        // Same cube through binary STL, and negative / slashed indices.
        let s = TriMesh::from_stl(&m.to_binary_stl(), "cube.stl").unwrap();
        assert!((s.signed_volume() - 1.0).abs() < 1e-6);
        let neg =
            TriMesh::from_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3/1/1 -2//2 -1\n", "t.obj").unwrap();
        assert_eq!(neg.triangles, vec![[0, 1, 2]]);
        // Objects and groups: every face counts, a quad fans into two triangles.
        let groups = TriMesh::from_obj(
            "o a\ng left\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\no b\ng right\nusemtl m\nf 1 3 4\n",
            "g.obj",
        )
        .unwrap();
        assert_eq!(groups.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    }

    #[test]
    fn ascii_stl_parses() {
        let text = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let m = TriMesh::from_stl(text.as_bytes(), "t.stl").unwrap();
        assert_eq!(m.triangles.len(), 1);
        assert_eq!(m.vertices[1], Vec3::X);
    }

    #[test]
    fn bad_meshes_name_the_file_and_line() {
        let e = TriMesh::from_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "bad.obj").unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad.obj:3: vertex index 3 is out of range (1..=2 so far)"
        );
        let e = TriMesh::from_obj("v 0 nan 0\n", "nan.obj").unwrap_err();
        assert!(e.to_string().starts_with("nan.obj:1: "), "{e}");
        let e = TriMesh::from_obj("v 0 0 0\n", "empty.obj").unwrap_err();
        assert_eq!(e.to_string(), "empty.obj: the mesh has no triangles");
        let e = TriMesh::from_stl(&[0u8; 90], "trunc.stl").unwrap_err();
        assert!(e.to_string().starts_with("trunc.stl: neither"), "{e}");
        let e = TriMesh::load("no/such/mesh.obj").unwrap_err();
        assert!(
            e.to_string().starts_with("no/such/mesh.obj: cannot read"),
            "{e}"
        );
        let e = TriMesh::load("Cargo.toml").unwrap_err();
        assert!(e.to_string().contains("unknown mesh format"), "{e}");
    }
}
