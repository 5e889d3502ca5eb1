//! PCD (PCL's Point Cloud Data, v0.7; v0.6 / v0.5 headers too) point clouds: read `DATA ascii`,
//! `binary` and `binary_compressed`; write `ascii` and `binary`.
//!
//! Read: fields `x y z` (any TYPE/SIZE, in practice `F 4` or `F 8`), optional packed colour `rgb` or
//! `rgba` (SIZE 4, TYPE F, U or I: the 32 bits hold `0xAARRGGBB`, PCL's convention; alpha is dropped),
//! optional `normal_x normal_y normal_z`; every other field is skipped honouring its SIZE, TYPE and
//! COUNT. Organised clouds (HEIGHT > 1) keep `width`/`height`. In text files an `rgb` of TYPE F may be
//! written either as an integer (PCL since 1.8 writes the bits as `uint32`) or as a float whose bits
//! are the colour (older PCL); an all-digit token is read as the integer.
//!
//! Header rules: lines starting with `#` are comments; VERSION, COUNT (default 1), TYPE (default F),
//! HEIGHT (default 1), VIEWPOINT and POINTS (default WIDTH × HEIGHT) may be missing, WIDTH may be
//! missing when POINTS is given; POINTS must equal WIDTH × HEIGHT; DATA ends the header.
//!
//! VIEWPOINT `tx ty tz qw qx qy qz`: [`PointCloud::viewpoint`] is `Some(translation)` unless the line
//! is PCL's default `0 0 0 1 0 0 0` (or missing). The default means "unknown" and gives `None` for
//! an unorganised cloud, and the frame's origin for an organised one (WIDTH and HEIGHT > 1: a
//! sensor's range image in the sensor's frame; see `PointCloud::sensor_origin`). The
//! orientation is not kept (a point cloud has no field for it; a viewpoint is a position).
//!
//! `binary_compressed`: after the header come the compressed size (u32 LE), the uncompressed size
//! (u32 LE) and LZF data; uncompressed, the fields are stored one after another (all x, then all y,
//! ...); padding fields named `_` are not stored there, as in PCL.
//!
//! The data must hold exactly what the header declares: a line or byte after the last point is an
//! error (trailing data, e.g. more points than POINTS), except zero bytes after the LZF data of
//! `binary_compressed`, which older PCL wrote as padding.
//!
//! Write (header in PCL's order VERSION FIELDS SIZE TYPE COUNT WIDTH HEIGHT VIEWPOINT POINTS DATA):
//! `x y z` as `F 4`; colour as one `rgb` field of SIZE 4 holding the bits `0xFFRRGGBB` (PCL's packing,
//! opaque), declared exactly as PCL 1.13 writes it: TYPE F in binary files (PCL's `PointXYZRGB`
//! layout; PCL's own tools such as `pcl_pcd2ply` mishandle a binary `rgb` of TYPE U), TYPE U in text
//! files, where the bits are written as an unsigned integer (a float's text would not keep them);
//! normals as `normal_x normal_y normal_z` `F 4`. An organised cloud keeps WIDTH/HEIGHT; others are written with
//! HEIGHT 1. A viewpoint is written as `x y z 1 0 0 0`, none as the default `0 0 0 1 0 0 0`.
//!
//! Labels: `parse_pcd_labelled` reads an integer `label` field (PCL's `PointXYZL`,
//! `PointXYZRGBL`) with every point as stored, and `write_labelled` writes `x y z label`
//! (`F F F U`, SIZE 4) in binary: one uint32 per point, as `graspsim plan --labels` writes them.
//!
//! The code, by concern:
//! - this file: the readers' entry points (every point as stored, then [`ReadOptions`]);
//! - `header`: the header's lines, the typed fields and their roles, WIDTH × HEIGHT = POINTS;
//! - `ascii`, `binary`, `compressed`: the point data of `DATA ascii`, `binary` and
//!   `binary_compressed` (its LZF decoder in `lzf`);
//! - `write`: [`write_pcd`];
//! - `labels`: the `label` field, read and written.

mod ascii;
mod binary;
mod compressed;
mod header;
mod labels;
mod lzf;
mod write;

use std::path::Path;

use super::{ReadOptions, finish};
use crate::cloud::PointCloud;
use crate::error::Result;
use ascii::read_ascii;
use binary::read_binary;
use compressed::read_compressed;
use header::{DataKind, parse_header};

pub(crate) use labels::{parse_pcd_labelled, write_labelled};
pub use write::write_pcd;

/// Parses a PCD file's bytes; `path` only names the file in errors. Non-finite coordinates are an
/// error (see [`ReadOptions`]).
pub fn parse_pcd(bytes: &[u8], path: &Path) -> Result<PointCloud> {
    parse_pcd_with(bytes, path, &ReadOptions::default())
}

/// Parses a PCD file's bytes with the given options; `path` only names the file in errors.
pub fn parse_pcd_with(bytes: &[u8], path: &Path, options: &ReadOptions) -> Result<PointCloud> {
    let (cloud, _) = parse_pcd_raw(bytes, path)?;
    finish(cloud, path, options)
}

/// Every point as stored (non-finite coordinates kept, organisation kept) and, when the file has a
/// `label` field, its values.
fn parse_pcd_raw(bytes: &[u8], path: &Path) -> Result<(PointCloud, Option<Vec<f64>>)> {
    let header = parse_header(bytes, path)?;
    let data = &bytes[header.data_start..];
    let (mut cloud, labels) = match header.data {
        DataKind::Ascii => read_ascii(data, &header, path)?,
        DataKind::Binary => read_binary(data, &header, path)?,
        DataKind::BinaryCompressed => read_compressed(data, &header, path)?,
    };
    cloud.viewpoint = header.viewpoint;
    if header.height > 1 {
        cloud.width = header.width;
        cloud.height = header.height;
        // Organised: the sensor's image in its own frame (before non-finite pixels are dropped).
        cloud.viewpoint = cloud.sensor_origin();
    }
    Ok((cloud, labels))
}

/// Parses a PCD file's bytes as stored: every point, non-finite coordinates included (a pixel
/// without depth of an organised cloud stays in its place), so that per-point data of the file
/// lines up with the points. `path` only names the file in errors.
pub(crate) fn parse_pcd_as_stored(bytes: &[u8], path: &Path) -> Result<PointCloud> {
    parse_pcd_raw(bytes, path).map(|(cloud, _)| cloud)
}

#[cfg(test)]
mod tests {
    // The fixtures shared by the tests of every file of `pcd`, then the entry points' tests.

    use super::*;

    pub(super) fn p() -> &'static Path {
        Path::new("test.pcd")
    }

    pub(super) fn err(bytes: &[u8]) -> String {
        parse_pcd(bytes, p()).unwrap_err().to_string()
    }

    pub(super) const HEAD: &str = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n\
                        TYPE F F F\nCOUNT 1 1 1\n";

    /// LZF "compression" with literal runs only: valid LZF that every decoder must accept.
    pub(super) fn lzf_literals(data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        for chunk in data.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
        out
    }

    #[test]
    fn organised_nan_cloud_becomes_unorganised_when_dropping() {
        let text =
            format!("{HEAD}WIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n1 1 1\nnan nan nan\n2 2 2\n3 3 3\n");
        let c = parse_pcd_with(
            text.as_bytes(),
            p(),
            &ReadOptions {
                drop_non_finite: true,
            },
        )
        .unwrap();
        assert_eq!(c.points.len(), 3);
        assert_eq!((c.width, c.height), (3, 1));
        let text = format!("{HEAD}WIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n1 1 1\n0 0 0\n2 2 2\n3 3 3\n");
        let c = parse_pcd_with(
            text.as_bytes(),
            p(),
            &ReadOptions {
                drop_non_finite: true,
            },
        )
        .unwrap();
        assert_eq!((c.width, c.height), (2, 2), "nothing dropped: still organised");
    }
}
