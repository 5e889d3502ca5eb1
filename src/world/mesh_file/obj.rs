//! Wavefront OBJ meshes with their MTL through `tobj`: triangles (polygons fanned), one index per
//! vertex (a position repeats where its texture coordinate changes), the first material's
//! diffuse texture (`map_Kd`).

use super::RawMesh;
use crate::error::{Error, Result};
use std::cell::RefCell;
use std::path::{Path, PathBuf};

/// Parses OBJ bytes; `path` names the file and locates its MTL files, which `read` reads.
///
/// # Errors
/// [`Error::Invalid`] naming `path` (or the MTL) when the OBJ or MTL does not parse, a face names
/// a missing vertex, or a named MTL cannot be read.
pub(super) fn parse_obj(
    bytes: &[u8],
    path: &Path,
    read: &dyn Fn(&Path) -> Result<Vec<u8>>,
) -> Result<RawMesh> {
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mtl_error: RefCell<Option<Error>> = RefCell::new(None);
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::Cursor::new(bytes);
    let loaded = tobj::load_obj_buf(&mut reader, &options, |mtl: &Path| {
        let file = dir.join(mtl);
        match read(&file) {
            Ok(b) => tobj::load_mtl_buf(&mut std::io::Cursor::new(b)).inspect_err(|e| {
                mtl_error.borrow_mut().get_or_insert(Error::invalid(
                    &file,
                    "material",
                    format!("a Wavefront MTL file: {e}"),
                ));
            }),
            Err(e) => {
                mtl_error.borrow_mut().get_or_insert(e);
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    });
    if let Some(e) = mtl_error.into_inner() {
        return Err(e);
    }
    let (models, materials) =
        loaded.map_err(|e| Error::invalid(path, "mesh", format!("a Wavefront OBJ mesh: {e}")))?;
    let materials =
        materials.map_err(|e| Error::invalid(path, "mtllib", format!("readable materials: {e}")))?;
    let mut raw = RawMesh::default();
    let mut with_uv = true;
    for m in &models {
        let mesh = &m.mesh;
        let base = raw.positions.len();
        let n = mesh.positions.len() / 3;
        raw.positions.extend(
            mesh.positions
                .chunks_exact(3)
                .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]),
        );
        if mesh.texcoords.len() == 2 * n {
            raw.texcoords
                .extend(mesh.texcoords.chunks_exact(2).map(|t| [t[0], t[1]]));
        } else {
            with_uv = false;
        }
        for f in mesh.indices.chunks_exact(3) {
            let at = |i: u32| u32::try_from(base + i as usize).unwrap_or(u32::MAX);
            raw.faces.push([at(f[0]), at(f[1]), at(f[2])]);
        }
    }
    if !with_uv || raw.texcoords.len() != raw.positions.len() {
        raw.texcoords.clear();
    }
    raw.texture = materials
        .iter()
        .find_map(|m| m.diffuse_texture.as_ref())
        .map(|t| dir.join(PathBuf::from(t.trim())));
    if raw.texture.is_some() && raw.texcoords.is_empty() {
        return Err(Error::invalid(
            path,
            "vt",
            "texture coordinates (`vt` and `f v/vt`) for every face, as the material names a texture",
        ));
    }
    Ok(raw)
}
