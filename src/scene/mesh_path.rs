//! Where a scene's mesh files may be: one rule for the file loader and the asset loader.

use std::path::{Path, PathBuf};

/// The one rule for a scene's mesh paths, for files and assets alike: `mesh` is relative,
/// and `dir/mesh` with its `.` and `..` resolved lies inside `root` (`dir` is the scene
/// file's folder; both absolute, or both relative to the asset folder, `root` then
/// empty). Returns that path, or why not.
pub(crate) fn mesh_path_in(root: &Path, dir: &Path, mesh: &str) -> Result<PathBuf, String> {
    use std::path::Component;
    let m = Path::new(mesh);
    if m.has_root() || m.is_absolute() {
        return Err(format!(
            "`{mesh}` is an absolute path: mesh paths are relative to the scene file"
        ));
    }
    let outside = |to: &Path| {
        format!(
            "`{mesh}` resolves to `{}`, outside the asset folder{} (mesh paths are relative to \
             the scene file and stay inside the asset folder)",
            to.display(),
            if root.as_os_str().is_empty() {
                String::new()
            } else {
                format!(" {}", root.display())
            }
        )
    };
    let mut out = PathBuf::new();
    for c in dir.join(m).components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() || !out.starts_with(root) {
                    return Err(outside(&dir.join(m)));
                }
            }
            other => out.push(other),
        }
    }
    if out.starts_with(root) {
        Ok(out)
    } else {
        Err(outside(&out))
    }
}

/// Why a mesh file of a scene was not resolved.
pub(super) enum MeshPathError {
    /// The file (or the asset folder) does not exist.
    Missing(std::io::Error),
    /// The path breaks [`mesh_path_in`]'s rule, or a link leads outside the asset folder.
    Outside(String),
}

/// The file `dir/mesh` under [`mesh_path_in`]'s rule inside the asset folder `root`, with
/// symbolic links followed (a link may not lead out either).
pub(super) fn resolve_mesh_file(
    root: &Path,
    dir: &Path,
    mesh: &str,
) -> Result<PathBuf, MeshPathError> {
    let root = root.canonicalize().map_err(MeshPathError::Missing)?;
    let dir = dir
        .canonicalize()
        .or_else(|_| std::path::absolute(dir))
        .map_err(MeshPathError::Missing)?;
    let lexical = mesh_path_in(&root, &dir, mesh).map_err(|r| {
        MeshPathError::Outside(format!(
            "{r}; the asset folder is the current folder unless another is given, e.g. \
             `--asset-root`"
        ))
    })?;
    let full = lexical.canonicalize().map_err(MeshPathError::Missing)?;
    if !full.starts_with(&root) {
        return Err(MeshPathError::Outside(format!(
            "`{mesh}` is a link to {}, outside the asset folder {}",
            full.display(),
            root.display()
        )));
    }
    Ok(full)
}

#[cfg(test)]
mod tests {
    use super::mesh_path_in;
    use std::path::{Path, PathBuf};

    /// The one rule, for both loaders: relative, and inside the asset folder once `.` and
    /// `..` are resolved, whether the folders are absolute (files) or relative (assets).
    #[test]
    fn mesh_paths_stay_inside_the_asset_folder() {
        let rel = |dir: &str, mesh: &str| mesh_path_in(Path::new(""), Path::new(dir), mesh);
        assert_eq!(
            rel("scenes/paper", "../../assets/bunny.obj").unwrap(),
            PathBuf::from("assets/bunny.obj")
        );
        assert_eq!(rel("", "./a/../b.obj").unwrap(), PathBuf::from("b.obj"));
        assert!(
            rel("", "../b.obj")
                .unwrap_err()
                .contains("outside the asset folder")
        );
        assert!(rel("scenes", "../../b.obj").is_err());
        let abs = |dir: &str, mesh: &str| mesh_path_in(Path::new("/p"), Path::new(dir), mesh);
        assert_eq!(
            abs("/p/scenes", "../assets/b.obj").unwrap(),
            PathBuf::from("/p/assets/b.obj")
        );
        assert!(abs("/p/scenes", "../../q/b.obj").is_err());
        // Out and back in is still out: the path may not leave the folder on the way.
        assert!(abs("/p/scenes", "../../p/assets/b.obj").is_err());
        assert!(abs("/p", "/p/b.obj").unwrap_err().contains("absolute path"));
    }
}
