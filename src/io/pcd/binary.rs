//! `DATA binary` (one record per point, the fields one after another) and what the binary readers
//! share: columns of field values in a buffer and the points read through them.

use std::path::Path;

use super::header::{DataKind, Field, Header};
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::io::Scalar;
use crate::math::{Point3, Vector3};

/// Where field values lie in a buffer: value `i` starts at `base + i * stride`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Column {
    pub(super) base: usize,
    pub(super) stride: usize,
    pub(super) scalar: Scalar,
}

impl Column {
    #[inline]
    fn get(&self, buf: &[u8], i: usize) -> f64 {
        self.scalar.read(&buf[self.base + i * self.stride..], false)
    }

    #[inline]
    fn bits(&self, buf: &[u8], i: usize) -> u32 {
        let at = self.base + i * self.stride;
        let mut a = [0u8; 4];
        a.copy_from_slice(&buf[at..at + 4]);
        u32::from_le_bytes(a)
    }
}

/// The colour in PCL's packed `0xAARRGGBB`.
pub(super) fn unpack(v: u32) -> [u8; 3] {
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

/// Reads `n` points from `buf` through the role columns; the caller has checked that every value
/// lies inside `buf`.
pub(super) fn extract(
    buf: &[u8],
    n: usize,
    cols: [Column; 3],
    rgb: Option<Column>,
    normal: Option<[Column; 3]>,
) -> PointCloud {
    let points = (0..n)
        .map(|i| Point3::new(cols[0].get(buf, i), cols[1].get(buf, i), cols[2].get(buf, i)))
        .collect();
    let colors = rgb.map(|c| (0..n).map(|i| unpack(c.bits(buf, i))).collect());
    let normals = normal.map(|c| {
        (0..n)
            .map(|i| Vector3::new(c[0].get(buf, i), c[1].get(buf, i), c[2].get(buf, i)))
            .collect()
    });
    PointCloud {
        points,
        colors,
        normals,
        sources: None,
        width: n,
        height: 1,
        viewpoint: None,
    }
}

/// The bytes one point takes in `fields`, `None` on overflow.
pub(super) fn point_size<'a>(fields: impl Iterator<Item = &'a Field>) -> Option<usize> {
    fields
        .map(Field::bytes)
        .try_fold(0usize, |acc, b| acc.checked_add(b?))
}

pub(super) fn size_error(path: &Path, kind: DataKind, expected: String) -> Error {
    Error::invalid(path, format!("data ({})", kind.name()), expected)
}

pub(super) fn read_binary(data: &[u8], h: &Header, path: &Path) -> Result<(PointCloud, Option<Vec<f64>>)> {
    let stride = point_size(h.fields.iter());
    let need = stride.and_then(|s| s.checked_mul(h.points));
    let (Some(stride), Some(need)) = (stride, need) else {
        return Err(size_error(
            path,
            h.data,
            format!("{} points of a size that fits in memory", h.points),
        ));
    };
    if need > data.len() {
        return Err(size_error(
            path,
            h.data,
            format!(
                "POINTS × point size = {} × {stride} = {need} bytes, the file has {} after the header (truncated?)",
                h.points,
                data.len()
            ),
        ));
    }
    if need < data.len() {
        return Err(size_error(
            path,
            h.data,
            format!(
                "POINTS × point size = {} × {stride} = {need} bytes after the header, found {} more \
                 (trailing data: more points than declared?)",
                h.points,
                data.len() - need
            ),
        ));
    }
    let mut offsets = Vec::with_capacity(h.fields.len());
    let mut off = 0;
    for f in &h.fields {
        offsets.push(off);
        off += f.scalar.size() * f.count;
    }
    let col = |k: usize| Column {
        base: offsets[k],
        stride,
        scalar: h.fields[k].scalar,
    };
    let r = h.roles;
    let labels = r.label.map(|k| label_values(data, h.points, col(k)));
    Ok((
        extract(
            data,
            h.points,
            r.xyz.map(col),
            r.rgb.map(col),
            r.normal.map(|n| n.map(col)),
        ),
        labels,
    ))
}

/// The `n` values of a label column.
pub(super) fn label_values(buf: &[u8], n: usize, c: Column) -> Vec<f64> {
    (0..n).map(|i| c.get(buf, i)).collect()
}

#[cfg(test)]
mod tests {
    use super::super::parse_pcd;
    use super::super::tests::{err, p};
    use crate::math::Point3;

    #[test]
    fn binary_organised_with_doubles_and_padding() {
        let mut b = "VERSION 0.7\nFIELDS _ x y z rgba\nSIZE 1 8 8 8 4\nTYPE U F F F U\nCOUNT 3 1 1 1 1\n\
                     WIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n"
            .as_bytes()
            .to_vec();
        for i in 0..4u32 {
            b.extend_from_slice(&[9, 9, 9]);
            for v in [f64::from(i), 0.5, -1.0] {
                b.extend_from_slice(&v.to_le_bytes());
            }
            b.extend_from_slice(&(0x11_00_00_00 | i << 16 | 7).to_le_bytes());
        }
        let c = parse_pcd(&b, p()).unwrap();
        assert_eq!(c.points[3], Point3::new(3.0, 0.5, -1.0));
        assert_eq!(c.colors.as_ref().unwrap()[2], [2, 0, 7]);
        // Organised with the default VIEWPOINT, but too few pixels to show a projection from the
        // origin (PointCloud::sensor_origin): no viewpoint.
        assert_eq!((c.width, c.height, c.viewpoint), (2, 2, None));
        assert!(c.is_organised());
        let e = err(&b[..b.len() - 1]);
        assert!(e.contains("data (binary)") && e.contains("truncated"), "{e}");
    }
}
