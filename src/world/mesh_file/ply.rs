//! PLY meshes (ASCII, binary little or big endian) through the project's own PLY reader
//! ([`crate::io::ply::parse_ply_mesh`], the one that reads clouds): the `vertex` element's `x y z`
//! and the `face` element's index lists, polygons fanned. Vertex colours are read and not used:
//! MuJoCo renders a mesh with its material, so a PLY mesh is coloured by the object file's
//! `[appearance]` like an STL.

use super::RawMesh;
use crate::error::Result;
use std::path::Path;

/// Parses PLY bytes; `path` names the file in errors.
///
/// # Errors
/// [`crate::Error::Invalid`] naming `path` and the header line, element or entry when the bytes
/// are not a PLY mesh (see [`crate::io::ply::parse_ply_mesh`]).
pub(super) fn parse_ply(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let mesh = crate::io::ply::parse_ply_mesh(bytes, path)?;
    Ok(RawMesh {
        positions: mesh.positions,
        faces: mesh.faces,
        texcoords: Vec::new(),
        texture: None,
    })
}
