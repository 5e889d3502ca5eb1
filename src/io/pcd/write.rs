//! The PCD writer: header in PCL's order, then the points as text or little-endian binary.

use std::io::{self, Write};

use crate::cloud::PointCloud;
use crate::io::{Encoding, Text, check_consistent_io};

/// Writes `cloud` as PCD v0.7 (`DATA ascii` or `DATA binary`) to `w`.
///
/// An inconsistent cloud (colours or normals not one per point, or a non-finite viewpoint) is an
/// `InvalidInput` error and nothing is written.
pub fn write_pcd<W: Write>(mut w: W, cloud: &PointCloud, encoding: Encoding) -> io::Result<()> {
    check_consistent_io(cloud)?;
    if let Some(v) = cloud.viewpoint
        && !v.coords.iter().all(|c| c.is_finite())
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "cloud field `viewpoint`: finite x y z",
        ));
    }
    let n = cloud.points.len();
    let (width, height) = if cloud.is_organised() {
        (cloud.width, cloud.height)
    } else {
        (n, 1)
    };
    let (mut fields, mut sizes, mut types) = (vec!["x", "y", "z"], vec![4; 3], vec!["F"; 3]);
    if cloud.colors.is_some() {
        fields.push("rgb");
        sizes.push(4);
        types.push(match encoding {
            Encoding::Ascii => "U",
            Encoding::Binary => "F",
        });
    }
    if cloud.normals.is_some() {
        fields.extend(["normal_x", "normal_y", "normal_z"]);
        sizes.extend([4; 3]);
        types.extend(["F"; 3]);
    }
    let sizes: Vec<String> = sizes.iter().map(|s: &usize| s.to_string()).collect();
    let vp = cloud.viewpoint.map_or("0 0 0".to_string(), |v| {
        format!("{} {} {}", Text(v.x), Text(v.y), Text(v.z))
    });
    let data = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::Binary => "binary",
    };
    write!(
        w,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {}\nSIZE {}\nTYPE {}\nCOUNT {}\n\
         WIDTH {width}\nHEIGHT {height}\nVIEWPOINT {vp} 1 0 0 0\nPOINTS {n}\nDATA {data}\n",
        fields.join(" "),
        sizes.join(" "),
        types.join(" "),
        vec!["1"; fields.len()].join(" "),
    )?;
    let packed = |c: [u8; 3]| 0xff00_0000u32 | u32::from(c[0]) << 16 | u32::from(c[1]) << 8 | u32::from(c[2]);
    let normal = |i: usize| cloud.normals.as_ref().map(|v| v[i]);
    let colour = |i: usize| cloud.colors.as_ref().map(|c| packed(c[i]));
    match encoding {
        Encoding::Ascii => {
            for (i, p) in cloud.points.iter().enumerate() {
                write!(
                    w,
                    "{} {} {}",
                    Text(p.x as f32),
                    Text(p.y as f32),
                    Text(p.z as f32)
                )?;
                if let Some(c) = colour(i) {
                    write!(w, " {c}")?;
                }
                if let Some(v) = normal(i) {
                    write!(
                        w,
                        " {} {} {}",
                        Text(v.x as f32),
                        Text(v.y as f32),
                        Text(v.z as f32)
                    )?;
                }
                w.write_all(b"\n")?;
            }
        }
        Encoding::Binary => {
            let mut rec = Vec::with_capacity(28);
            for (i, p) in cloud.points.iter().enumerate() {
                rec.clear();
                for v in [p.x, p.y, p.z] {
                    rec.extend_from_slice(&(v as f32).to_le_bytes());
                }
                if let Some(c) = colour(i) {
                    rec.extend_from_slice(&c.to_le_bytes());
                }
                if let Some(v) = normal(i) {
                    for c in [v.x, v.y, v.z] {
                        rec.extend_from_slice(&(c as f32).to_le_bytes());
                    }
                }
                w.write_all(&rec)?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::parse_pcd;
    use super::super::tests::p;
    use super::*;
    use crate::math::{Point3, Vector3};

    #[test]
    fn written_header_follows_pcl_order() {
        let mut c = PointCloud::from_points(vec![Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.0)]);
        c.colors = Some(vec![[255, 0, 1], [0, 0, 0]]);
        c.normals = Some(vec![Vector3::x(), Vector3::y()]);
        c.viewpoint = Some(Point3::new(0.5, 0.0, -1.0));
        let mut out = Vec::new();
        write_pcd(&mut out, &c, Encoding::Ascii).unwrap();
        let text = String::from_utf8(out).unwrap();
        let expected = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n\
                        FIELDS x y z rgb normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4 4\nTYPE F F F U F F F\n\
                        COUNT 1 1 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0.5 0 -1 1 0 0 0\nPOINTS 2\nDATA ascii\n\
                        1 2 3 4294901761 1 0 0\n4 5 6 4278190080 0 1 0\n";
        assert_eq!(text, expected);
        let mut bin = Vec::new();
        write_pcd(&mut bin, &c, Encoding::Binary).unwrap();
        let head_len = bin.windows(12).position(|w| w == b"DATA binary\n").unwrap() + 12;
        let head = String::from_utf8(bin[..head_len].to_vec()).unwrap();
        assert!(
            head.contains("\nTYPE F F F F F F F\n"),
            "binary rgb is TYPE F, as PCL writes it: {head}"
        );
        assert_eq!(bin.len() - head_len, 2 * 28);
        assert_eq!(
            &bin[head_len + 12..head_len + 16],
            &[1, 0, 255, 255],
            "b g r a, little-endian"
        );
        assert_eq!(
            parse_pcd(&bin, p()).unwrap(),
            parse_pcd(text.as_bytes(), p()).unwrap()
        );
    }

    #[test]
    fn non_finite_viewpoint_is_not_written() {
        let mut c = PointCloud::from_points(vec![Point3::origin()]);
        c.viewpoint = Some(Point3::new(f64::NAN, 0.0, 0.0));
        let mut out = Vec::new();
        assert_eq!(
            write_pcd(&mut out, &c, Encoding::Binary).unwrap_err().kind(),
            io::ErrorKind::InvalidInput
        );
        assert!(out.is_empty());
    }
}
