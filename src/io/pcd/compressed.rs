//! `DATA binary_compressed`: the two sizes, the LZF data and PCL's zero padding after it, and the
//! fields stored one after another (structure of arrays).

use std::path::Path;

use super::binary::{Column, extract, label_values, point_size, size_error};
use super::header::Header;
use super::lzf::lzf_decompress;
use crate::cloud::PointCloud;
use crate::error::Result;

/// The most bytes one LZF input byte can turn into: a 3-byte back-reference copies up to 264 bytes.
const LZF_MAX_EXPANSION: usize = 88;

pub(super) fn read_compressed(
    data: &[u8],
    h: &Header,
    path: &Path,
) -> Result<(PointCloud, Option<Vec<f64>>)> {
    let kind = h.data;
    if data.len() < 8 {
        return Err(size_error(
            path,
            kind,
            format!(
                "8 bytes of sizes (compressed, uncompressed), found {} (truncated?)",
                data.len()
            ),
        ));
    }
    let word = |at: usize| u32::from_le_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]) as usize;
    let (compressed, uncompressed) = (word(0), word(4));
    if compressed > data.len() - 8 {
        return Err(size_error(
            path,
            kind,
            format!(
                "{compressed} bytes of LZF data, the file has {} after the sizes (truncated?)",
                data.len() - 8
            ),
        ));
    }
    // PCL before 1.8 sized a `binary_compressed` file for the worst case and left the rest zero
    // (the haf_grasping scans in shared/data end in 3911 zero bytes); zeros after the LZF data
    // are that padding, anything else is trailing data.
    if compressed < data.len() - 8 && data[8 + compressed..].iter().any(|&b| b != 0) {
        return Err(size_error(
            path,
            kind,
            format!(
                "{compressed} bytes of LZF data after the sizes (and at most zero padding), found {} \
                 more, not all zero (trailing data)",
                data.len() - 8 - compressed
            ),
        ));
    }
    let stored: Vec<usize> = (0..h.fields.len())
        .filter(|&k| !h.fields[k].is_padding())
        .collect();
    let expected = point_size(stored.iter().map(|&k| &h.fields[k])).and_then(|s| s.checked_mul(h.points));
    if expected != Some(uncompressed) {
        return Err(size_error(
            path,
            kind,
            format!(
                "an uncompressed size of POINTS × point size = {}, found {uncompressed}",
                expected.map_or("(too large)".to_string(), |e| e.to_string())
            ),
        ));
    }
    if uncompressed > compressed.saturating_mul(LZF_MAX_EXPANSION) {
        return Err(size_error(
            path,
            kind,
            format!("{compressed} bytes of LZF data cannot hold {uncompressed} bytes (corrupt sizes?)"),
        ));
    }
    let buf =
        lzf_decompress(&data[8..8 + compressed], uncompressed).map_err(|e| size_error(path, kind, e))?;
    // Structure of arrays: field k's values form one block of POINTS × SIZE × COUNT bytes.
    let mut bases = vec![usize::MAX; h.fields.len()];
    let mut base = 0;
    for &k in &stored {
        bases[k] = base;
        base += h.fields[k].scalar.size() * h.fields[k].count * h.points;
    }
    let col = |k: usize| {
        let f = &h.fields[k];
        Column {
            base: bases[k],
            stride: f.scalar.size() * f.count,
            scalar: f.scalar,
        }
    };
    let r = h.roles;
    let labels = r.label.map(|k| label_values(&buf, h.points, col(k)));
    Ok((
        extract(
            &buf,
            h.points,
            r.xyz.map(col),
            r.rgb.map(col),
            r.normal.map(|n| n.map(col)),
        ),
        labels,
    ))
}

#[cfg(test)]
mod tests {
    use super::super::parse_pcd;
    use super::super::tests::{HEAD, err, lzf_literals, p};
    use crate::math::Point3;

    #[test]
    fn compressed_structure_of_arrays() {
        let mut soa = Vec::new();
        for col in [[1f32, 2.0], [3.0, 4.0], [5.0, 6.0]] {
            for v in col {
                soa.extend_from_slice(&v.to_le_bytes());
            }
        }
        let lzf = lzf_literals(&soa);
        let mut b = format!("{HEAD}WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary_compressed\n").into_bytes();
        b.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
        b.extend_from_slice(&(soa.len() as u32).to_le_bytes());
        b.extend_from_slice(&lzf);
        let c = parse_pcd(&b, p()).unwrap();
        assert_eq!(
            c.points,
            vec![Point3::new(1.0, 3.0, 5.0), Point3::new(2.0, 4.0, 6.0)]
        );
        // Bytes after the LZF data are trailing data, not ignored.
        let mut trailing = b.clone();
        trailing.extend_from_slice(&[0, 0, 0, 0]);
        assert_eq!(parse_pcd(&trailing, p()).unwrap(), c, "PCL's zero padding");
        trailing.push(1);
        let e = err(&trailing);
        assert!(
            e.contains("data (binary_compressed)") && e.contains("5 more, not all zero (trailing data)"),
            "{e}"
        );

        // A 4 GB uncompressed size from a few bytes is refused before allocating.
        let mut big = format!("{HEAD}WIDTH 357913941\nHEIGHT 1\nPOINTS 357913941\nDATA binary_compressed\n")
            .into_bytes();
        big.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
        big.extend_from_slice(&4_294_967_292u32.to_le_bytes());
        big.extend_from_slice(&lzf);
        let e = err(&big);
        assert!(
            e.contains("data (binary_compressed)") && e.contains("cannot hold"),
            "{e}"
        );
        // Uncompressed size that disagrees with POINTS.
        let mut bad = b.clone();
        let at = bad.len() - lzf.len() - 4;
        bad[at..at + 4].copy_from_slice(&28u32.to_le_bytes());
        let e = err(&bad);
        assert!(e.contains("POINTS × point size = 24, found 28"), "{e}");
        // Compressed size past the end.
        let e = err(&b[..b.len() - 3]);
        assert!(e.contains("truncated"), "{e}");
    }
}
