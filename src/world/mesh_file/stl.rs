//! STL meshes (binary or ASCII) through `stl_io`, which welds equal vertices.

use super::RawMesh;
use crate::error::{Error, Result};
use std::path::Path;

/// Parses STL bytes; `path` names the file in errors.
///
/// # Errors
/// [`Error::Invalid`] naming `path` when the bytes are neither binary nor ASCII STL.
pub(super) fn parse_stl(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let mut cursor = std::io::Cursor::new(bytes);
    let mesh = stl_io::read_stl(&mut cursor)
        .map_err(|e| Error::invalid(path, "mesh", format!("binary or ASCII STL: {e}")))?;
    let faces = mesh
        .faces
        .iter()
        .map(|t| {
            let mut f = [0u32; 3];
            for (o, &i) in f.iter_mut().zip(t.vertices.iter()) {
                *o = u32::try_from(i).unwrap_or(u32::MAX);
            }
            f
        })
        .collect();
    Ok(RawMesh {
        positions: mesh.vertices.iter().map(|v| v.0.map(f64::from)).collect(),
        faces,
        texcoords: Vec::new(),
        texture: None,
    })
}
