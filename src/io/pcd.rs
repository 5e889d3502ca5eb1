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

use std::io::{self, Write};
use std::path::Path;

use super::{Encoding, ReadOptions, Scalar, Text, check_consistent_io, finish, next_line};
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::math::{Point3, Vector3};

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

/// Parses a PCD file with a `label` field (PCL's `PointXYZL` / `PointXYZRGBL` convention: an
/// unsigned or signed integer of any size, COUNT 1): every point as stored (see
/// [`parse_pcd_as_stored`]) and one label per point. A missing `label` field, a label of TYPE F
/// or a value that is negative or above `u32::MAX` is an error naming the file and the field or
/// point.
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
/// readers load). Organisation and viewpoint are written as [`write_pcd`] writes them; non-finite
/// coordinates are written as they are (PCL's NaN for a pixel without depth). Colours and normals
/// are not written.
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

/// How the point data is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DataKind {
    Ascii,
    Binary,
    BinaryCompressed,
}

impl DataKind {
    fn name(self) -> &'static str {
        match self {
            DataKind::Ascii => "ascii",
            DataKind::Binary => "binary",
            DataKind::BinaryCompressed => "binary_compressed",
        }
    }
}

/// One field (column) of the file.
#[derive(Debug, Clone)]
struct Field {
    name: String,
    scalar: Scalar,
    count: usize,
}

impl Field {
    /// Bytes per point (SIZE × COUNT), `None` on overflow.
    fn bytes(&self) -> Option<usize> {
        self.scalar.size().checked_mul(self.count)
    }

    /// PCL's padding fields, absent from `binary_compressed` data.
    fn is_padding(&self) -> bool {
        self.name == "_"
    }
}

/// The parsed header.
#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    width: usize,
    height: usize,
    points: usize,
    viewpoint: Option<Point3>,
    data: DataKind,
    data_start: usize,
    roles: Roles,
}

/// Which fields (indices into `fields`) hold what.
#[derive(Debug, Clone, Copy)]
struct Roles {
    xyz: [usize; 3],
    rgb: Option<usize>,
    normal: Option<[usize; 3]>,
    /// An integer `label` field of COUNT 1 (read only by [`parse_pcd_labelled`]).
    label: Option<usize>,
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

fn parse_header(bytes: &[u8], path: &Path) -> Result<Header> {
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

/// Where field values lie in a buffer: value `i` starts at `base + i * stride`.
#[derive(Debug, Clone, Copy)]
struct Column {
    base: usize,
    stride: usize,
    scalar: Scalar,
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
fn unpack(v: u32) -> [u8; 3] {
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

/// Reads `n` points from `buf` through the role columns; the caller has checked that every value
/// lies inside `buf`.
fn extract(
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
fn point_size<'a>(fields: impl Iterator<Item = &'a Field>) -> Option<usize> {
    fields
        .map(Field::bytes)
        .try_fold(0usize, |acc, b| acc.checked_add(b?))
}

fn size_error(path: &Path, kind: DataKind, expected: String) -> Error {
    Error::invalid(path, format!("data ({})", kind.name()), expected)
}

fn read_binary(data: &[u8], h: &Header, path: &Path) -> Result<(PointCloud, Option<Vec<f64>>)> {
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
fn label_values(buf: &[u8], n: usize, c: Column) -> Vec<f64> {
    (0..n).map(|i| c.get(buf, i)).collect()
}

/// The most bytes one LZF input byte can turn into: a 3-byte back-reference copies up to 264 bytes.
const LZF_MAX_EXPANSION: usize = 88;

fn read_compressed(data: &[u8], h: &Header, path: &Path) -> Result<(PointCloud, Option<Vec<f64>>)> {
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

/// Decompresses LZF data (liblzf's raw format, which PCL's `binary_compressed` uses) into exactly
/// `out_len` bytes, or says why the data is corrupt.
///
/// Written by hand: LZF decoding is a few lines, the format is fixed, and no LZF crate is among the
/// project's dependencies. Each control byte is either a literal run (`000LLLLL`: copy L+1 bytes) or a
/// back-reference (`LLLooooo`, then an extra length byte when LLL = 7, then the low offset byte: copy
/// length+2 bytes from offset+1 bytes back in the output, possibly overlapping).
fn lzf_decompress(input: &[u8], out_len: usize) -> std::result::Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(out_len);
    let mut ip = 0;
    let past_end =
        |at: usize| format!("LZF data ends inside the instruction at compressed byte {at} (truncated?)");
    let too_long = || format!("LZF data decompresses to more than the declared {out_len} bytes");
    while ip < input.len() {
        let at = ip;
        let ctrl = usize::from(input[ip]);
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let lit = input.get(ip..ip + len).ok_or_else(|| past_end(at))?;
            if out.len() + len > out_len {
                return Err(too_long());
            }
            out.extend_from_slice(lit);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += usize::from(*input.get(ip).ok_or_else(|| past_end(at))?);
                ip += 1;
            }
            let low = usize::from(*input.get(ip).ok_or_else(|| past_end(at))?);
            ip += 1;
            let back = ((ctrl & 0x1f) << 8) + low + 1;
            len += 2;
            if back > out.len() {
                return Err(format!(
                    "LZF back-reference at compressed byte {at} points {back} bytes back, before the start"
                ));
            }
            if out.len() + len > out_len {
                return Err(too_long());
            }
            let start = out.len() - back;
            if back >= len {
                out.extend_from_within(start..start + len);
            } else {
                // Overlapping copy: the run repeats the last `back` bytes.
                for k in 0..len {
                    out.push(out[start + k]);
                }
            }
        }
    }
    if out.len() != out_len {
        return Err(format!(
            "LZF data decompresses to {} bytes, the header declares {out_len}",
            out.len()
        ));
    }
    Ok(out)
}

/// What a text token of field `k` contributes.
#[derive(Debug, Clone, Copy)]
enum Role {
    Coord(usize),
    Rgb,
    Normal(usize),
    Label,
}

/// Parses a packed colour written as text (see the module docs for the TYPE F cases).
fn parse_rgb_text(scalar: Scalar, tok: &str) -> Option<u32> {
    match scalar {
        Scalar::F32 if tok.bytes().all(|b| b.is_ascii_digit()) => tok.parse::<u32>().ok(),
        Scalar::F32 => tok.parse::<f32>().ok().map(f32::to_bits),
        Scalar::U32 => tok.parse::<u32>().ok(),
        Scalar::I32 => tok.parse::<i32>().ok().map(|v| v as u32),
        _ => None,
    }
}

fn read_ascii(data: &[u8], h: &Header, path: &Path) -> Result<(PointCloud, Option<Vec<f64>>)> {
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
    let cap = super::text_capacity(h.points, text.len(), total.saturating_mul(2));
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
    use super::*;

    fn p() -> &'static Path {
        Path::new("test.pcd")
    }

    fn err(bytes: &[u8]) -> String {
        parse_pcd(bytes, p()).unwrap_err().to_string()
    }

    const HEAD: &str = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n\
                        TYPE F F F\nCOUNT 1 1 1\n";

    /// LZF "compression" with literal runs only: valid LZF that every decoder must accept.
    fn lzf_literals(data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        for chunk in data.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
        out
    }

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
    fn lzf_literals_and_back_references() {
        assert_eq!(lzf_decompress(&[2, b'a', b'b', b'c'], 3).unwrap(), b"abc");
        // Short back-reference, overlapping: 6 bytes from 3 back.
        assert_eq!(
            lzf_decompress(&[2, b'a', b'b', b'c', 0b100_00000, 2], 9).unwrap(),
            b"abcabcabc"
        );
        // Long back-reference: LLL = 7, extra 11 → 20 bytes from 1 back.
        assert_eq!(
            lzf_decompress(&[0, b'a', 0b111_00000, 11, 0], 21).unwrap(),
            vec![b'a'; 21]
        );
        // Offset with high bits: 300 bytes back.
        let mut input = lzf_literals(&(0..=255u8).chain(0..44).collect::<Vec<_>>());
        input.extend_from_slice(&[0b001_00001, 43]); // len 1+2 = 3, back = (1 << 8) + 43 + 1 = 300
        let out = lzf_decompress(&input, 303).unwrap();
        assert_eq!(&out[300..], &[0, 1, 2]);
    }

    #[test]
    fn lzf_corruption_is_reported() {
        assert!(lzf_decompress(&[5, 1, 2], 6).unwrap_err().contains("ends inside"));
        assert!(
            lzf_decompress(&[0b100_00000, 0], 6)
                .unwrap_err()
                .contains("before the start")
        );
        assert!(
            lzf_decompress(&[0, 1, 0b111_00000], 30)
                .unwrap_err()
                .contains("ends inside")
        );
        assert!(lzf_decompress(&[1, 1, 2], 1).unwrap_err().contains("more than"));
        assert!(
            lzf_decompress(&[1, 1, 2], 3)
                .unwrap_err()
                .contains("decompresses to 2")
        );
    }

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
