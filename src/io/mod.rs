//! File formats: binary PLY frames written out, triangle meshes (OBJ, STL) read in.

pub mod mesh;
pub mod ply;

use std::io::{self, Write};
use std::path::Path;

/// Writes a file through a `.partial` file beside it and a rename, so a failed write leaves
/// nothing half-written under `path` (the one atomic writer of the crate's outputs).
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut io::BufWriter<std::fs::File>) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = path.with_extension("partial");
    let result = std::fs::File::create(&tmp).and_then(|f| {
        let mut w = io::BufWriter::new(f);
        write(&mut w)?;
        w.flush()
    });
    match result {
        Ok(()) => std::fs::rename(&tmp, path),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}
