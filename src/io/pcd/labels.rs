//! The per-point `label` field (PCL's `PointXYZL`): read with every point as stored, written as
//! `x y z label` in binary.

use std::io::{self, Write};
use std::path::Path;

use super::parse_pcd_raw;
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::io::{Text, check_consistent_io};

/// Parses a PCD file with a `label` field (PCL's `PointXYZL` / `PointXYZRGBL` convention: an
/// unsigned or signed integer of any size, COUNT 1): every point as stored (see
/// [`parse_pcd_as_stored`](super::parse_pcd_as_stored)) and one label per point. A missing
/// `label` field, a label of TYPE F or a value that is negative or above `u32::MAX` is an error
/// naming the file and the field or point.
pub(crate) fn parse_pcd_labelled(bytes: &[u8], path: &Path) -> Result<(PointCloud, Vec<u32>)> {
    let (cloud, labels) = parse_pcd_raw(bytes, path)?;
    let labels = labels.ok_or_else(|| {
        Error::invalid(
            path,
            "header (FIELDS)",
            "a `label` field of TYPE U or I with COUNT 1 (PCL's per-point label)",
        )
    })?;
    let labels = labels
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) {
                Ok(v as u32)
            } else {
                Err(Error::invalid(
                    path,
                    format!("point {i} (label)"),
                    format!("a label in 0..=4294967295, found {v}"),
                ))
            }
        })
        .collect::<Result<Vec<u32>>>()?;
    Ok((cloud, labels))
}

/// Writes `cloud` with one label per point as a binary PCD v0.7 (`FIELDS x y z label`,
/// `SIZE 4 4 4 4`, `TYPE F F F U`, `COUNT 1 1 1 1`: PCL's `PointXYZL`, which PCL's and Open3D's
/// readers load). Organisation and viewpoint are written as [`write_pcd`](super::write_pcd)
/// writes them; non-finite coordinates are written as they are (PCL's NaN for a pixel without
/// depth). Colours and normals are not written.
///
/// `labels.len() != cloud.len()` or an inconsistent cloud is an `InvalidInput` error and nothing is
/// written.
pub(crate) fn write_labelled<W: Write>(mut w: W, cloud: &PointCloud, labels: &[u32]) -> io::Result<()> {
    check_consistent_io(cloud)?;
    if labels.len() != cloud.points.len() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "labels: one per point ({} points), found {}",
                cloud.points.len(),
                labels.len()
            ),
        ));
    }
    let n = cloud.points.len();
    let (width, height) = if cloud.is_organised() {
        (cloud.width, cloud.height)
    } else {
        (n, 1)
    };
    let vp = cloud.viewpoint.map_or("0 0 0".to_string(), |v| {
        format!("{} {} {}", Text(v.x), Text(v.y), Text(v.z))
    });
    write!(
        w,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z label\nSIZE 4 4 4 4\n\
         TYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT {vp} 1 0 0 0\n\
         POINTS {n}\nDATA binary\n"
    )?;
    let mut rec = [0u8; 16];
    for (p, &l) in cloud.points.iter().zip(labels) {
        for (k, v) in [p.x, p.y, p.z].into_iter().enumerate() {
            rec[4 * k..4 * k + 4].copy_from_slice(&(v as f32).to_le_bytes());
        }
        rec[12..].copy_from_slice(&l.to_le_bytes());
        w.write_all(&rec)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::tests::p;
    use super::super::{parse_pcd, parse_pcd_with};
    use super::*;
    use crate::io::ReadOptions;
    use crate::math::Point3;

    #[test]
    fn labelled_pcd_has_the_pcl_layout_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("l.pcd");
        let mut cloud =
            PointCloud::from_points(vec![Point3::new(0.5, -0.25, 0.125), Point3::new(1.0, 2.0, 3.0)]);
        cloud.viewpoint = Some(Point3::new(-0.5, 0.0, 0.5));
        crate::io::write_labelled_cloud(&path, &cloud, &[1, 0xdead_beef]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("FIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"));
        assert!(text.contains("POINTS 2\nDATA binary\n"));
        // 16 bytes per point after the header; the label is the last 4, little endian.
        assert_eq!(&bytes[bytes.len() - 4..], &0xdead_beef_u32.to_le_bytes());
        assert_eq!(&bytes[bytes.len() - 20..bytes.len() - 16], &1u32.to_le_bytes());
        // The crate's own reader skips the label and keeps points and viewpoint.
        let back = parse_pcd(&bytes, &path).unwrap();
        assert_eq!(back.points, cloud.points);
        assert_eq!(back.viewpoint, cloud.viewpoint);
        let e = crate::io::write_labelled_cloud(&path, &cloud, &[1])
            .unwrap_err()
            .to_string();
        assert!(e.contains("labels") && e.contains("one label per point"), "{e}");
    }

    #[test]
    fn labels_round_trip_with_organisation_and_nan() {
        let mut cloud = PointCloud::from_points(vec![
            Point3::new(0.1, 0.2, 0.3),
            Point3::new(f64::NAN, f64::NAN, f64::NAN),
            Point3::new(-1.0, 2.0, 0.5),
            Point3::new(0.0, 0.0, 1.0),
        ]);
        cloud.width = 2;
        cloud.height = 2;
        cloud.viewpoint = Some(Point3::new(0.0, 0.0, 1.5));
        let labels = [1u32, 0, 2, 4_000_000_000];
        let mut bytes = Vec::new();
        write_labelled(&mut bytes, &cloud, &labels).unwrap();
        let text = String::from_utf8_lossy(&bytes[..200]).to_string();
        assert!(
            text.contains("FIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F U\n"),
            "{text}"
        );
        let (back, l) = parse_pcd_labelled(&bytes, p()).unwrap();
        assert_eq!(l, labels);
        assert_eq!((back.width, back.height), (2, 2));
        assert_eq!(back.viewpoint, cloud.viewpoint);
        assert!(back.points[1].x.is_nan());
        assert!((back.points[2] - cloud.points[2]).norm() < 1e-6);
        // The ordinary reader skips the label and drops the NaN point when asked.
        let plain = parse_pcd_with(
            &bytes,
            p(),
            &ReadOptions {
                drop_non_finite: true,
            },
        )
        .unwrap();
        assert_eq!(plain.len(), 3);
        assert!(
            parse_pcd(&bytes, p())
                .unwrap_err()
                .to_string()
                .contains("point 1")
        );
    }

    #[test]
    fn labels_in_text_and_compressed_files_and_their_errors() {
        let text =
            b"FIELDS x y z label\nSIZE 4 4 4 2\nTYPE F F F U\nWIDTH 2\nDATA ascii\n1 2 3 7\n4 5 6 21\n";
        let (_, l) = parse_pcd_labelled(text, p()).unwrap();
        assert_eq!(l, [7, 21]);
        let neg = b"FIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F I\nWIDTH 1\nDATA ascii\n1 2 3 -1\n";
        let e = parse_pcd_labelled(neg, p()).unwrap_err().to_string();
        assert!(e.contains("point 0 (label)"), "{e}");
        let none = b"FIELDS x y z\nSIZE 4 4 4\nWIDTH 1\nDATA ascii\n1 2 3\n";
        let e = parse_pcd_labelled(none, p()).unwrap_err().to_string();
        assert!(e.contains("`label` field"), "{e}");
        let float = b"FIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH 1\nDATA ascii\n1 2 3 1.5\n";
        assert!(parse_pcd_labelled(float, p()).is_err());
        let cloud = PointCloud::from_points(vec![Point3::origin()]);
        assert!(write_labelled(Vec::new(), &cloud, &[1, 2]).is_err());
    }
}
