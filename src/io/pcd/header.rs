//! The PCD header: its lines (keywords, defaults, duplicates), the typed fields built from FIELDS,
//! SIZE, TYPE and COUNT, the fields that hold x y z, colour, normals and label, and WIDTH × HEIGHT
//! checked against POINTS.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::{Scalar, next_line};
use crate::math::Point3;

/// How the point data is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum DataKind {
    Ascii,
    Binary,
    BinaryCompressed,
}

impl DataKind {
    pub(super) fn name(self) -> &'static str {
        match self {
            DataKind::Ascii => "ascii",
            DataKind::Binary => "binary",
            DataKind::BinaryCompressed => "binary_compressed",
        }
    }
}

/// One field (column) of the file.
#[derive(Debug, Clone)]
pub(super) struct Field {
    pub(super) name: String,
    pub(super) scalar: Scalar,
    pub(super) count: usize,
}

impl Field {
    /// Bytes per point (SIZE × COUNT), `None` on overflow.
    pub(super) fn bytes(&self) -> Option<usize> {
        self.scalar.size().checked_mul(self.count)
    }

    /// PCL's padding fields, absent from `binary_compressed` data.
    pub(super) fn is_padding(&self) -> bool {
        self.name == "_"
    }
}

/// The parsed header.
#[derive(Debug)]
pub(super) struct Header {
    pub(super) fields: Vec<Field>,
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) points: usize,
    pub(super) viewpoint: Option<Point3>,
    pub(super) data: DataKind,
    pub(super) data_start: usize,
    pub(super) roles: Roles,
}

/// Which fields (indices into `fields`) hold what.
#[derive(Debug, Clone, Copy)]
pub(super) struct Roles {
    pub(super) xyz: [usize; 3],
    pub(super) rgb: Option<usize>,
    pub(super) normal: Option<[usize; 3]>,
    /// An integer `label` field of COUNT 1 (read only by
    /// [`parse_pcd_labelled`](super::parse_pcd_labelled)).
    pub(super) label: Option<usize>,
}

/// Header lines seen so far: (line number, values) per keyword.
#[derive(Default)]
struct Lines<'a> {
    fields: Option<(usize, Vec<&'a str>)>,
    size: Option<(usize, Vec<&'a str>)>,
    ty: Option<(usize, Vec<&'a str>)>,
    count: Option<(usize, Vec<&'a str>)>,
    width: Option<(usize, usize)>,
    height: Option<(usize, usize)>,
    points: Option<(usize, usize)>,
    viewpoint: Option<[f64; 7]>,
}

pub(super) fn parse_header(bytes: &[u8], path: &Path) -> Result<Header> {
    let mut pos = 0;
    let mut line_no = 0;
    let mut seen = Lines::default();
    let data = loop {
        let Some((raw, next)) = next_line(bytes, pos) else {
            return Err(Error::invalid(
                path,
                format!("header line {}", line_no + 1),
                "a `DATA ascii|binary|binary_compressed` line (the header ended early)",
            ));
        };
        pos = next;
        line_no += 1;
        let line = std::str::from_utf8(raw).map_err(|_| {
            Error::invalid(
                path,
                format!("header line {line_no}"),
                "ASCII text (not a PCD file?)",
            )
        })?;
        let line = line.trim_ascii();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut toks = line.split_ascii_whitespace();
        let key = toks.next().unwrap_or_default();
        let vals: Vec<&str> = toks.collect();
        let at = |k: &str| format!("header line {line_no} ({k})");
        let dup = |k: &str| Error::invalid(path, at(k), format!("one {k} line, found a second"));
        let one_usize = |k: &str| -> Result<(usize, usize)> {
            match vals.as_slice() {
                [v] => v
                    .parse()
                    .map(|n| (line_no, n))
                    .map_err(|_| Error::invalid(path, at(k), format!("a non-negative integer, found `{v}`"))),
                _ => Err(Error::invalid(
                    path,
                    at(k),
                    format!("one non-negative integer, found `{line}`"),
                )),
            }
        };
        match key {
            "VERSION" => {
                let ok =
                    matches!(vals.as_slice(), [v] if ["0.7", ".7", "0.6", ".6", "0.5", ".5"].contains(v));
                if !ok {
                    return Err(Error::invalid(
                        path,
                        at("VERSION"),
                        format!("0.7, 0.6 or 0.5, found `{line}`"),
                    ));
                }
            }
            "FIELDS" | "COLUMNS" => {
                if seen.fields.is_some() {
                    return Err(dup("FIELDS"));
                }
                if vals.is_empty() {
                    return Err(Error::invalid(path, at("FIELDS"), "at least one field name"));
                }
                seen.fields = Some((line_no, vals));
            }
            "SIZE" if seen.size.is_some() => return Err(dup("SIZE")),
            "SIZE" => seen.size = Some((line_no, vals)),
            "TYPE" if seen.ty.is_some() => return Err(dup("TYPE")),
            "TYPE" => seen.ty = Some((line_no, vals)),
            "COUNT" if seen.count.is_some() => return Err(dup("COUNT")),
            "COUNT" => seen.count = Some((line_no, vals)),
            "WIDTH" if seen.width.is_some() => return Err(dup("WIDTH")),
            "WIDTH" => seen.width = Some(one_usize("WIDTH")?),
            "HEIGHT" if seen.height.is_some() => return Err(dup("HEIGHT")),
            "HEIGHT" => seen.height = Some(one_usize("HEIGHT")?),
            "POINTS" if seen.points.is_some() => return Err(dup("POINTS")),
            "POINTS" => seen.points = Some(one_usize("POINTS")?),
            "VIEWPOINT" if seen.viewpoint.is_some() => return Err(dup("VIEWPOINT")),
            "VIEWPOINT" => {
                let parsed: Option<Vec<f64>> = vals.iter().map(|v| v.parse::<f64>().ok()).collect();
                match parsed {
                    Some(v) if v.len() == 7 && v.iter().all(|x| x.is_finite()) => {
                        seen.viewpoint = Some([v[0], v[1], v[2], v[3], v[4], v[5], v[6]]);
                    }
                    _ => {
                        return Err(Error::invalid(
                            path,
                            at("VIEWPOINT"),
                            format!("7 finite numbers `tx ty tz qw qx qy qz`, found `{line}`"),
                        ));
                    }
                }
            }
            "DATA" => {
                break match vals.as_slice() {
                    ["ascii"] => DataKind::Ascii,
                    ["binary"] => DataKind::Binary,
                    ["binary_compressed"] => DataKind::BinaryCompressed,
                    _ => {
                        return Err(Error::invalid(
                            path,
                            at("DATA"),
                            format!("`DATA ascii|binary|binary_compressed`, found `{line}`"),
                        ));
                    }
                };
            }
            other => {
                return Err(Error::invalid(
                    path,
                    format!("header line {line_no}"),
                    format!(
                        "a PCD header keyword (VERSION FIELDS SIZE TYPE COUNT WIDTH HEIGHT VIEWPOINT POINTS \
                         DATA) or a # comment, found `{other}` (not a PCD file?)"
                    ),
                ));
            }
        }
    };
    let fields = build_fields(&seen, path)?;
    let roles = find_roles(&fields, &seen, path)?;
    let (width, height, points) = organisation(&seen, path)?;
    let viewpoint = seen
        .viewpoint
        .filter(|v| *v != [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        .map(|v| Point3::new(v[0], v[1], v[2]));
    Ok(Header {
        fields,
        width,
        height,
        points,
        viewpoint,
        data,
        data_start: pos,
        roles,
    })
}

/// Combines FIELDS, SIZE, TYPE and COUNT into typed fields.
fn build_fields(seen: &Lines<'_>, path: &Path) -> Result<Vec<Field>> {
    let (_, names) = seen
        .fields
        .as_ref()
        .ok_or_else(|| Error::invalid(path, "header (FIELDS)", "a FIELDS line"))?;
    let n = names.len();
    let (size_line, sizes) = seen
        .size
        .as_ref()
        .ok_or_else(|| Error::invalid(path, "header (SIZE)", "a SIZE line"))?;
    let check_len = |line: usize, key: &str, len: usize| {
        if len == n {
            Ok(())
        } else {
            Err(Error::invalid(
                path,
                format!("header line {line} ({key})"),
                format!("one value per field ({n} fields), found {len}"),
            ))
        }
    };
    check_len(*size_line, "SIZE", sizes.len())?;
    if let Some((line, t)) = &seen.ty {
        check_len(*line, "TYPE", t.len())?;
    }
    if let Some((line, c)) = &seen.count {
        check_len(*line, "COUNT", c.len())?;
    }
    let mut fields = Vec::with_capacity(n);
    for (k, name) in names.iter().enumerate() {
        let size_at = format!("header line {size_line} (SIZE)");
        let size: usize = sizes[k].parse().map_err(|_| {
            Error::invalid(
                path,
                size_at.clone(),
                format!("a byte size for field `{name}`, found `{}`", sizes[k]),
            )
        })?;
        let (type_line, ty) = match &seen.ty {
            Some((line, t)) => (*line, t[k]),
            None => (*size_line, "F"),
        };
        let scalar = match (ty, size) {
            ("F", 4) => Scalar::F32,
            ("F", 8) => Scalar::F64,
            ("I", 1) => Scalar::I8,
            ("I", 2) => Scalar::I16,
            ("I", 4) => Scalar::I32,
            ("I", 8) => Scalar::I64,
            ("U", 1) => Scalar::U8,
            ("U", 2) => Scalar::U16,
            ("U", 4) => Scalar::U32,
            ("U", 8) => Scalar::U64,
            _ => {
                return Err(Error::invalid(
                    path,
                    format!("header line {type_line} (TYPE)"),
                    format!(
                        "field `{name}`: TYPE F with SIZE 4 or 8, or TYPE I or U with SIZE 1, 2, 4 or 8; \
                         found TYPE {ty} with SIZE {size}"
                    ),
                ));
            }
        };
        let count = match &seen.count {
            Some((line, c)) => c[k].parse::<usize>().ok().filter(|&c| c >= 1).ok_or_else(|| {
                Error::invalid(
                    path,
                    format!("header line {line} (COUNT)"),
                    format!("a count of at least 1 for field `{name}`, found `{}`", c[k]),
                )
            })?,
            None => 1,
        };
        fields.push(Field {
            name: (*name).to_string(),
            scalar,
            count,
        });
    }
    Ok(fields)
}

/// Finds x y z, rgb/rgba and the normals among the fields.
fn find_roles(fields: &[Field], seen: &Lines<'_>, path: &Path) -> Result<Roles> {
    let fields_line = seen.fields.as_ref().map_or(0, |f| f.0);
    let find = |name: &str| fields.iter().position(|f| f.name == name);
    let single = |k: usize| -> Result<usize> {
        if fields[k].count == 1 {
            Ok(k)
        } else {
            let line = seen.count.as_ref().map_or(fields_line, |c| c.0);
            Err(Error::invalid(
                path,
                format!("header line {line} (COUNT)"),
                format!(
                    "COUNT 1 for field `{}`, found {}",
                    fields[k].name, fields[k].count
                ),
            ))
        }
    };
    let mut xyz = [0; 3];
    for (j, name) in ["x", "y", "z"].into_iter().enumerate() {
        let k = find(name).ok_or_else(|| {
            Error::invalid(
                path,
                format!("header line {fields_line} (FIELDS)"),
                format!("fields x, y and z; `{name}` is missing"),
            )
        })?;
        xyz[j] = single(k)?;
    }
    let rgb = match find("rgb").or_else(|| find("rgba")) {
        Some(k) => {
            if fields[k].scalar.size() != 4 {
                let line = seen.size.as_ref().map_or(fields_line, |s| s.0);
                return Err(Error::invalid(
                    path,
                    format!("header line {line} (SIZE)"),
                    format!(
                        "SIZE 4 for the packed colour field `{}`, found {}",
                        fields[k].name,
                        fields[k].scalar.size()
                    ),
                ));
            }
            Some(single(k)?)
        }
        None => None,
    };
    let normal = match (find("normal_x"), find("normal_y"), find("normal_z")) {
        (Some(a), Some(b), Some(c)) => Some([single(a)?, single(b)?, single(c)?]),
        _ => None,
    };
    let label = find("label").filter(|&k| fields[k].scalar.is_integer() && fields[k].count == 1);
    Ok(Roles {
        xyz,
        rgb,
        normal,
        label,
    })
}

/// WIDTH, HEIGHT and POINTS, checked against each other.
fn organisation(seen: &Lines<'_>, path: &Path) -> Result<(usize, usize, usize)> {
    let height = seen.height.map_or(1, |h| h.1);
    let width = match (seen.width, seen.points) {
        (Some((_, w)), _) => w,
        (None, Some((_, p))) if height == 1 => p,
        _ => return Err(Error::invalid(path, "header (WIDTH)", "a WIDTH line")),
    };
    let product = width.checked_mul(height).ok_or_else(|| {
        let line = seen.height.map_or(0, |h| h.0);
        Error::invalid(
            path,
            format!("header line {line} (HEIGHT)"),
            format!("WIDTH × HEIGHT that fits, found {width} × {height}"),
        )
    })?;
    if let Some((line, p)) = seen.points
        && p != product
    {
        return Err(Error::invalid(
            path,
            format!("header line {line} (POINTS)"),
            format!("POINTS = WIDTH × HEIGHT = {width} × {height} = {product}, found {p}"),
        ));
    }
    Ok((width, height, product))
}

#[cfg(test)]
mod tests {
    use super::super::parse_pcd;
    use super::super::tests::{HEAD, err, p};
    use crate::math::Point3;

    #[test]
    fn old_headers_without_version_count_or_viewpoint() {
        let text = "FIELDS x y z\nSIZE 8 8 8\nPOINTS 1\nDATA ascii\n0.1 0.2 0.3\n";
        let c = parse_pcd(text.as_bytes(), p()).unwrap();
        assert_eq!(
            c.points,
            vec![Point3::new(0.1, 0.2, 0.3)],
            "TYPE defaults to F; F 8 keeps f64"
        );
        assert_eq!(c.viewpoint, None);
    }

    #[test]
    fn header_errors_name_line_and_keyword() {
        let e = err(format!("{HEAD}WIDTH 3\nHEIGHT 1\nPOINTS 4\nDATA ascii\n").as_bytes());
        assert!(
            e.contains("header line 9 (POINTS)") && e.contains("found 4"),
            "{e}"
        );
        let e = err(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n");
        assert!(e.contains("header line 3 (SIZE)") && e.contains("found 2"), "{e}");
        let e = err(b"FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n");
        assert!(e.contains("header line 3 (TYPE)") && e.contains("SIZE 3"), "{e}");
        let e = err(b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA ascii\n1 2 3\n");
        assert!(e.contains("TYPE Q"), "{e}");
        let e = err(b"FIELDS x y\nSIZE 4 4\nWIDTH 1\nDATA ascii\n1 2\n");
        assert!(
            e.contains("header line 1 (FIELDS)") && e.contains("`z` is missing"),
            "{e}"
        );
        let e = err(b"FIELDS x y z\nSIZE 4 4 4\nCOUNT 1 2 1\nWIDTH 1\nDATA ascii\n1 2 3 4\n");
        assert!(
            e.contains("header line 3 (COUNT)") && e.contains("field `y`"),
            "{e}"
        );
        let e = err(b"FIELDS x y z\nSIZE 4 4 4\nCOUNT 1 0 1\nWIDTH 1\nDATA ascii\n1 2 3\n");
        assert!(
            e.contains("header line 3 (COUNT)") && e.contains("at least 1"),
            "{e}"
        );
        let e = err(format!("{HEAD}WIDTH 1\nVIEWPOINT 0 0 0 1 0 0\nDATA ascii\n1 2 3\n").as_bytes());
        assert!(e.contains("header line 8 (VIEWPOINT)"), "{e}");
        let e = err(format!("{HEAD}WIDTH 1\nDATA hex\n").as_bytes());
        assert!(e.contains("header line 8 (DATA)"), "{e}");
        let e = err(format!("{HEAD}WIDTH 1\n").as_bytes());
        assert!(e.contains("header ended early"), "{e}");
        let e = err(b"\x89PNG\r\n\x1a\n");
        assert!(e.contains("header line 1"), "{e}");
        let e = err(b"VERSION 0.9\n");
        assert!(e.contains("header line 1 (VERSION)"), "{e}");
        let e = err(format!("{HEAD}WIDTH 4294967296\nHEIGHT 4294967296\nDATA binary\n").as_bytes());
        assert!(e.contains("(HEIGHT)") && e.contains("fits"), "{e}");
        let e = err(b"FIELDS x y z rgb\nSIZE 4 4 4 2\nTYPE F F F U\nWIDTH 1\nDATA ascii\n1 2 3 4\n");
        assert!(e.contains("header line 2 (SIZE)") && e.contains("`rgb`"), "{e}");
    }
}
