//! `DATA ascii`: one line of text per point, each value a token, packed colours as integers or as
//! the bits of a float.

use std::path::Path;

use super::binary::unpack;
use super::header::Header;
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::io::Scalar;
use crate::math::{Point3, Vector3};

/// What a text token of field `k` contributes.
#[derive(Debug, Clone, Copy)]
enum Role {
    Coord(usize),
    Rgb,
    Normal(usize),
    Label,
}

/// Parses a packed colour written as text (see the [`pcd`](super) module docs for the TYPE F cases).
fn parse_rgb_text(scalar: Scalar, tok: &str) -> Option<u32> {
    match scalar {
        Scalar::F32 if tok.bytes().all(|b| b.is_ascii_digit()) => tok.parse::<u32>().ok(),
        Scalar::F32 => tok.parse::<f32>().ok().map(f32::to_bits),
        Scalar::U32 => tok.parse::<u32>().ok(),
        Scalar::I32 => tok.parse::<i32>().ok().map(|v| v as u32),
        _ => None,
    }
}

pub(super) fn read_ascii(data: &[u8], h: &Header, path: &Path) -> Result<(PointCloud, Option<Vec<f64>>)> {
    let text = std::str::from_utf8(data).map_err(|e| {
        Error::invalid(
            path,
            "data (ascii)",
            format!(
                "UTF-8 text, found a non-text byte at data byte {}",
                e.valid_up_to()
            ),
        )
    })?;
    // Token position of each field's first value; a total past usize is refused.
    let mut first = Vec::with_capacity(h.fields.len());
    let mut total = 0usize;
    for f in &h.fields {
        first.push(total);
        total = total
            .checked_add(f.count)
            .ok_or_else(|| Error::invalid(path, "data (ascii)", "a number of values per point that fits"))?;
    }
    let r = h.roles;
    let mut roles: Vec<(usize, Role, Scalar)> = Vec::new();
    for (j, &k) in r.xyz.iter().enumerate() {
        roles.push((first[k], Role::Coord(j), h.fields[k].scalar));
    }
    if let Some(k) = r.rgb {
        roles.push((first[k], Role::Rgb, h.fields[k].scalar));
    }
    if let Some(ns) = r.normal {
        for (j, &k) in ns.iter().enumerate() {
            roles.push((first[k], Role::Normal(j), h.fields[k].scalar));
        }
    }
    if let Some(k) = r.label {
        roles.push((first[k], Role::Label, h.fields[k].scalar));
    }
    // A point needs at least one character and one separator per value.
    let cap = crate::io::text_capacity(h.points, text.len(), total.saturating_mul(2));
    let mut points = Vec::with_capacity(cap);
    let mut colors = r.rgb.map(|_| Vec::with_capacity(cap));
    let mut normals = r.normal.map(|_| Vec::with_capacity(cap));
    let mut labels = r.label.map(|_| Vec::with_capacity(cap));
    let mut toks: Vec<&str> = Vec::new();
    let mut lines = text.lines().filter(|l| !l.trim_ascii().is_empty());
    for i in 0..h.points {
        let line = lines.next().ok_or_else(|| {
            Error::invalid(
                path,
                "data (ascii)",
                format!("{} points, the file ends after {i} (truncated?)", h.points),
            )
        })?;
        toks.clear();
        toks.extend(line.split_ascii_whitespace());
        if toks.len() != total {
            return Err(Error::invalid(
                path,
                format!("point {i}"),
                format!("{total} values (one per field and COUNT), found {}", toks.len()),
            ));
        }
        let (mut xyz, mut n, mut rgb, mut label) = ([0.0; 3], [0.0; 3], 0u32, 0.0);
        for &(t, role, scalar) in &roles {
            let tok = toks[t];
            let bad = || {
                Error::invalid(
                    path,
                    format!("point {i}"),
                    format!("value {} as {scalar:?}, found `{tok}`", t + 1),
                )
            };
            match role {
                Role::Coord(j) => xyz[j] = scalar.parse_text(tok).ok_or_else(bad)?,
                Role::Normal(j) => n[j] = scalar.parse_text(tok).ok_or_else(bad)?,
                Role::Rgb => rgb = parse_rgb_text(scalar, tok).ok_or_else(bad)?,
                Role::Label => label = scalar.parse_text(tok).ok_or_else(bad)?,
            }
        }
        points.push(Point3::from(xyz));
        if let Some(c) = colors.as_mut() {
            c.push(unpack(rgb));
        }
        if let Some(v) = normals.as_mut() {
            v.push(Vector3::from(n));
        }
        if let Some(v) = labels.as_mut() {
            v.push(label);
        }
    }
    if lines.next().is_some() {
        return Err(Error::invalid(
            path,
            "data (ascii)",
            format!("{} points (POINTS), found more lines of data", h.points),
        ));
    }
    let n = points.len();
    let cloud = PointCloud {
        points,
        colors,
        normals,
        sources: None,
        width: n,
        height: 1,
        viewpoint: None,
    };
    Ok((cloud, labels))
}

#[cfg(test)]
mod tests {
    use super::super::parse_pcd;
    use super::super::tests::{HEAD, err, p};
    use crate::math::{Point3, Vector3};

    #[test]
    fn ascii_with_colour_normals_skipped_fields_and_viewpoint() {
        let text = "VERSION .7\nFIELDS x y z rgb intensity normal_x normal_y normal_z curvature _\n\
                    SIZE 4 4 4 4 2 4 4 4 8 1\nTYPE F F F F U F F F F U\nCOUNT 1 1 1 1 3 1 1 1 1 2\n\
                    WIDTH 2\nHEIGHT 1\nVIEWPOINT 1 2 3 0 1 0 0\nPOINTS 2\nDATA ascii\n\
                    0.5 1 -2 4286611584 1 2 3 0 0 1 0.1 0 0\n\
                    \n1 2 3 2.35098856e-38 4 5 6 0 1 0 0.2 0 0\n";
        let c = parse_pcd(text.as_bytes(), p()).unwrap();
        assert_eq!(
            c.points,
            vec![Point3::new(0.5, 1.0, -2.0), Point3::new(1.0, 2.0, 3.0)]
        );
        // 4286611584 = 0xFF808080; 2.35098856e-38 has bits 0x00FFFFFF (older PCL's float text).
        assert_eq!(c.colors, Some(vec![[128, 128, 128], [255, 255, 255]]));
        assert_eq!(c.normals, Some(vec![Vector3::z(), Vector3::y()]));
        assert_eq!(c.viewpoint, Some(Point3::new(1.0, 2.0, 3.0)));
        assert_eq!((c.width, c.height), (2, 1));
    }

    #[test]
    fn data_errors_name_the_point() {
        let head = format!("{HEAD}WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n");
        let e = err(format!("{head}1 2 3\n4 5\n").as_bytes());
        assert!(
            e.contains("point 1") && e.contains("3 values") && e.contains("found 2"),
            "{e}"
        );
        let e = err(format!("{head}1 2 3\n").as_bytes());
        assert!(e.contains("data (ascii)") && e.contains("after 1"), "{e}");
        let e = err(format!("{head}1 2 3\n4 5 6\n7 8 9\n").as_bytes());
        assert!(e.contains("more lines"), "{e}");
        let e = err(format!("{head}1 2 3\n4 five 6\n").as_bytes());
        assert!(e.contains("point 1") && e.contains("`five`"), "{e}");
        let e = err(format!("{head}1 2 3\nnan nan nan\n").as_bytes());
        assert!(e.contains("point 1") && e.contains("drop_non_finite"), "{e}");
        let e = err(format!("{HEAD}WIDTH 1000000000000000\nHEIGHT 1\nDATA binary\n\0\0\0\0").as_bytes());
        assert!(
            e.contains("data (binary)") && e.contains("12000000000000000 bytes"),
            "{e}"
        );
        let e = err(format!("{HEAD}WIDTH 1000000000000000\nDATA ascii\n1 2 3\n").as_bytes());
        assert!(e.contains("after 1"), "{e}");
    }
}
