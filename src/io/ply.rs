//! PLY point clouds: read `ascii`, `binary_little_endian` and `binary_big_endian`; write `ascii` and
//! `binary_little_endian`.
//!
//! Read: the `vertex` element's `x y z` (any numeric type, any property order), optional colour
//! `red green blue` (`uchar` as is; floats as a 0..1 fraction; `alpha` is read past and dropped) and
//! normals `nx ny nz`. Other vertex properties, list properties, and other elements (faces, edges,
//! cameras, before or after the vertices) are skipped. A colour or normal is kept only when all three
//! of its properties are present. PLY has no organisation or viewpoint: the cloud is unorganised and
//! `viewpoint` is `None`.
//!
//! Read as a mesh ([`parse_ply_mesh`], the `[shape] kind = "mesh"` reader): the same vertices and the
//! first `face` element's `vertex_indices` (or `vertex_index`) list, an integer list of at least three
//! indices into the vertices per face; a polygon is fanned into triangles from its first corner.
//! Other face properties are skipped.
//!
//! Write: `x y z` as `float` (f32), normals as `float nx ny nz`, colour as `uchar red green blue`,
//! in the order Open3D writes them (x y z nx ny nz red green blue), one `vertex` element, no faces.
//! Text values use the shortest form that reads back to the same f32.

use std::io::{self, Write};
use std::path::Path;

use super::{Encoding, ReadOptions, Scalar, Text, check_consistent_io, colour_channel, finish, next_line};
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::math::{Point3, Vector3};

/// Parses a PLY file's bytes; `path` only names the file in errors. Non-finite coordinates are an
/// error (see [`ReadOptions`]).
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<PointCloud> {
    parse_ply_with(bytes, path, &ReadOptions::default())
}

/// Parses a PLY file's bytes with the given options; `path` only names the file in errors.
pub fn parse_ply_with(bytes: &[u8], path: &Path, options: &ReadOptions) -> Result<PointCloud> {
    finish(parse_ply_as_stored(bytes, path)?, path, options)
}

/// Parses a PLY file's bytes as stored: every vertex, non-finite coordinates included; `path` only
/// names the file in errors.
pub(crate) fn parse_ply_as_stored(bytes: &[u8], path: &Path) -> Result<PointCloud> {
    Ok(parse_elements(bytes, path, false)?.0)
}

/// A PLY mesh as stored: the vertices (file frame and units, non-finite values kept for the
/// mesh checks to name) and the faces fanned into triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyMesh {
    /// Vertex positions `x y z`, in file order.
    pub positions: Vec<[f64; 3]>,
    /// Vertex colours (`red green blue`) when the file has them.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Triangles as indices into `positions` (each checked to be below the vertex count); a face of
    /// n corners gives n - 2 triangles (c0, ck, ck+1).
    pub faces: Vec<[u32; 3]>,
}

/// Parses a PLY mesh's bytes (`ascii`, `binary_little_endian`, `binary_big_endian`): the `vertex`
/// element's `x y z` and optional colour, and the `face` element's `vertex_indices` or
/// `vertex_index` lists; `path` only names the file in errors.
///
/// # Errors
/// [`Error::Invalid`] naming `path` and the element, entry or header line: as [`parse_ply`], and a
/// missing `face` element or index list, a list of a non-integer type, a face with fewer than three
/// corners, or an index that names no vertex.
pub fn parse_ply_mesh(bytes: &[u8], path: &Path) -> Result<PlyMesh> {
    let (cloud, faces) = parse_elements(bytes, path, true)?;
    Ok(PlyMesh {
        positions: cloud.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
        colors: cloud.colors,
        faces: faces.unwrap_or_default(),
    })
}

/// The vertices, and with `want_faces` the faces (an error when the file has none).
fn parse_elements(
    bytes: &[u8],
    path: &Path,
    want_faces: bool,
) -> Result<(PointCloud, Option<Vec<[u32; 3]>>)> {
    let header = parse_header(bytes, path)?;
    let faces = if want_faces {
        Some(face_roles(&header, path)?)
    } else {
        None
    };
    match header.format {
        PlyFormat::Ascii => read_ascii(bytes, &header, faces, path),
        PlyFormat::BinaryLe => read_binary(bytes, &header, faces, false, path),
        PlyFormat::BinaryBe => read_binary(bytes, &header, faces, true, path),
    }
}

/// Writes `cloud` as PLY (`ascii 1.0` or `binary_little_endian 1.0`) to `w`.
///
/// Points and normals are written as f32, colours as uchar. An inconsistent cloud (colours or normals
/// not one per point, or a non-finite viewpoint) is an `InvalidInput` error and nothing is written.
pub fn write_ply<W: Write>(mut w: W, cloud: &PointCloud, encoding: Encoding) -> io::Result<()> {
    check_consistent_io(cloud)?;
    let format = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::Binary => "binary_little_endian",
    };
    let mut header = format!(
        "ply\nformat {format} 1.0\ncomment written by graspsim\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n",
        cloud.points.len()
    );
    if cloud.normals.is_some() {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if cloud.colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    header.push_str("end_header\n");
    w.write_all(header.as_bytes())?;

    let normal = |i: usize| cloud.normals.as_ref().map(|n| n[i]);
    let colour = |i: usize| cloud.colors.as_ref().map(|c| c[i]);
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
                if let Some(n) = normal(i) {
                    write!(
                        w,
                        " {} {} {}",
                        Text(n.x as f32),
                        Text(n.y as f32),
                        Text(n.z as f32)
                    )?;
                }
                if let Some([r, g, b]) = colour(i) {
                    write!(w, " {r} {g} {b}")?;
                }
                w.write_all(b"\n")?;
            }
        }
        Encoding::Binary => {
            let mut rec = Vec::with_capacity(27);
            for (i, p) in cloud.points.iter().enumerate() {
                rec.clear();
                for v in [p.x, p.y, p.z] {
                    rec.extend_from_slice(&(v as f32).to_le_bytes());
                }
                if let Some(n) = normal(i) {
                    for v in [n.x, n.y, n.z] {
                        rec.extend_from_slice(&(v as f32).to_le_bytes());
                    }
                }
                if let Some(c) = colour(i) {
                    rec.extend_from_slice(&c);
                }
                w.write_all(&rec)?;
            }
        }
    }
    Ok(())
}

/// The three PLY encodings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PlyFormat {
    Ascii,
    BinaryLe,
    BinaryBe,
}

/// A property's type: a scalar, or a list (a count, then that many items).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PropType {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

/// One `property` line.
#[derive(Debug, Clone)]
struct Property {
    name: String,
    ty: PropType,
}

/// One `element` line with its properties.
#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

impl Element {
    /// The record size when every property is a scalar (`None` when a list makes it vary).
    fn fixed_size(&self) -> Option<usize> {
        self.props
            .iter()
            .map(|p| match p.ty {
                PropType::Scalar(s) => Some(s.size()),
                PropType::List { .. } => None,
            })
            .sum()
    }

    /// The fewest bytes one binary record can take (a list takes at least its count).
    fn min_size(&self) -> usize {
        self.props
            .iter()
            .map(|p| match p.ty {
                PropType::Scalar(s) => s.size(),
                PropType::List { count, .. } => count.size(),
            })
            .sum()
    }
}

/// The parsed header: encoding, elements in file order, and where the data starts.
#[derive(Debug)]
struct Header {
    format: PlyFormat,
    elements: Vec<Element>,
    data_start: usize,
}

/// Which vertex properties (indices into the element's properties) hold what.
#[derive(Debug, Clone, Copy)]
struct Roles {
    xyz: [usize; 3],
    rgb: Option<[usize; 3]>,
    normal: Option<[usize; 3]>,
}

fn scalar_type(name: &str) -> Option<Scalar> {
    Some(match name {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        _ => return None,
    })
}

fn parse_header(bytes: &[u8], path: &Path) -> Result<Header> {
    let mut pos = 0;
    let mut line_no = 0;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some((raw, next)) = next_line(bytes, pos) else {
            return Err(Error::invalid(
                path,
                format!("header line {}", line_no + 1),
                "`end_header` (the header ended early)",
            ));
        };
        pos = next;
        line_no += 1;
        let at = |key: &str| format!("header line {line_no} ({key})");
        let line = std::str::from_utf8(raw)
            .map_err(|_| Error::invalid(path, format!("header line {line_no}"), "ASCII text"))?;
        let mut toks = line.split_ascii_whitespace();
        let Some(key) = toks.next() else {
            if line_no == 1 {
                return Err(Error::invalid(path, at("magic"), "`ply` on the first line"));
            }
            continue;
        };
        if line_no == 1 {
            if key != "ply" || toks.next().is_some() {
                return Err(Error::invalid(
                    path,
                    at("magic"),
                    "`ply` on the first line (not a PLY file)",
                ));
            }
            continue;
        }
        let rest: Vec<&str> = toks.collect();
        match key {
            "comment" | "obj_info" => {}
            "format" => {
                if format.is_some() {
                    return Err(Error::invalid(path, at("format"), "a single `format` line"));
                }
                let f = match rest.as_slice() {
                    ["ascii", "1.0"] => PlyFormat::Ascii,
                    ["binary_little_endian", "1.0"] => PlyFormat::BinaryLe,
                    ["binary_big_endian", "1.0"] => PlyFormat::BinaryBe,
                    _ => {
                        return Err(Error::invalid(
                            path,
                            at("format"),
                            format!(
                                "`format ascii|binary_little_endian|binary_big_endian 1.0`, found `{line}`"
                            ),
                        ));
                    }
                };
                format = Some(f);
            }
            "element" => {
                let [name, count] = rest.as_slice() else {
                    return Err(Error::invalid(
                        path,
                        at("element"),
                        format!("`element NAME COUNT`, found `{line}`"),
                    ));
                };
                let count: usize = count.parse().map_err(|_| {
                    Error::invalid(
                        path,
                        at("element"),
                        format!("a non-negative element count, found `{count}`"),
                    )
                })?;
                if elements.iter().any(|e| e.name == *name) {
                    return Err(Error::invalid(
                        path,
                        at("element"),
                        format!("one element `{name}`, found two"),
                    ));
                }
                elements.push(Element {
                    name: (*name).to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            "property" => {
                let Some(el) = elements.last_mut() else {
                    return Err(Error::invalid(
                        path,
                        at("property"),
                        "an `element` line before any `property`",
                    ));
                };
                let type_err = |t: &str| {
                    Error::invalid(
                        path,
                        at("property"),
                        format!(
                            "a type char uchar short ushort int uint float double (or int8 ... float64), found `{t}`"
                        ),
                    )
                };
                let (name, ty) = match rest.as_slice() {
                    ["list", count, item, name] => {
                        let count = scalar_type(count).ok_or_else(|| type_err(count))?;
                        let item = scalar_type(item).ok_or_else(|| type_err(item))?;
                        if !count.is_integer() {
                            return Err(Error::invalid(
                                path,
                                at("property"),
                                format!("an integer list count type, found `{line}`"),
                            ));
                        }
                        (name, PropType::List { count, item })
                    }
                    [ty, name] => (
                        name,
                        PropType::Scalar(scalar_type(ty).ok_or_else(|| type_err(ty))?),
                    ),
                    _ => {
                        return Err(Error::invalid(
                            path,
                            at("property"),
                            format!(
                                "`property TYPE NAME` or `property list COUNT_TYPE ITEM_TYPE NAME`, found `{line}`"
                            ),
                        ));
                    }
                };
                if el.props.iter().any(|p| p.name == *name) {
                    return Err(Error::invalid(
                        path,
                        at("property"),
                        format!("one property `{name}` in element `{}`, found two", el.name),
                    ));
                }
                el.props.push(Property {
                    name: (*name).to_string(),
                    ty,
                });
            }
            "end_header" => break,
            other => {
                return Err(Error::invalid(
                    path,
                    format!("header line {line_no}"),
                    format!(
                        "a header keyword (format, comment, obj_info, element, property, end_header), found `{other}`"
                    ),
                ));
            }
        }
    }
    let format = format.ok_or_else(|| Error::invalid(path, "header (format)", "a `format` line"))?;
    if !elements.iter().any(|e| e.name == "vertex") {
        return Err(Error::invalid(path, "element vertex", "a `vertex` element"));
    }
    Ok(Header {
        format,
        elements,
        data_start: pos,
    })
}

/// Finds the vertex properties by name; x, y, z must be scalars, colour and normals are used only when
/// all three of their properties are scalars.
fn vertex_roles(el: &Element, path: &Path) -> Result<Roles> {
    let find = |name: &str| el.props.iter().position(|p| p.name == name);
    let scalar_at = |i: usize| matches!(el.props[i].ty, PropType::Scalar(_));
    let three = |names: [&str; 3]| -> Option<[usize; 3]> {
        let idx = [find(names[0])?, find(names[1])?, find(names[2])?];
        idx.iter().all(|&i| scalar_at(i)).then_some(idx)
    };
    let mut xyz = [0; 3];
    for (k, name) in ["x", "y", "z"].into_iter().enumerate() {
        let i = find(name).ok_or_else(|| {
            Error::invalid(
                path,
                "element vertex",
                format!("properties x, y and z; `{name}` is missing"),
            )
        })?;
        if !scalar_at(i) {
            return Err(Error::invalid(
                path,
                "element vertex",
                format!("property `{name}` as a scalar, found a list"),
            ));
        }
        xyz[k] = i;
    }
    Ok(Roles {
        xyz,
        rgb: three(["red", "green", "blue"]),
        normal: three(["nx", "ny", "nz"]),
    })
}

/// Where the faces are: the first `face` element (its index in the header) and its index list
/// (the property's index), with the number of vertices the indices may name.
#[derive(Debug, Clone, Copy)]
struct FaceRoles {
    element: usize,
    list: usize,
    count: Scalar,
    item: Scalar,
    vertices: usize,
}

/// Finds the face element and its `vertex_indices` / `vertex_index` list of integers.
fn face_roles(header: &Header, path: &Path) -> Result<FaceRoles> {
    let element = header
        .elements
        .iter()
        .position(|e| e.name == "face")
        .ok_or_else(|| {
            Error::invalid(
                path,
                "element face",
                "a `face` element (a mesh; this file holds only points)",
            )
        })?;
    let el = &header.elements[element];
    let list = el
        .props
        .iter()
        .position(|p| p.name == "vertex_indices" || p.name == "vertex_index")
        .ok_or_else(|| {
            Error::invalid(
                path,
                "element face",
                "a `property list COUNT_TYPE INDEX_TYPE vertex_indices` (or `vertex_index`)",
            )
        })?;
    let (count, item) = match el.props[list].ty {
        PropType::List { count, item } if item.is_integer() => (count, item),
        _ => {
            return Err(Error::invalid(
                path,
                format!("element face ({})", el.props[list].name),
                "a list of an integer type (e.g. `property list uchar int vertex_indices`)",
            ));
        }
    };
    let vertices = header
        .elements
        .iter()
        .find(|e| e.name == "vertex")
        .map_or(0, |e| e.count);
    Ok(FaceRoles {
        element,
        list,
        count,
        item,
        vertices,
    })
}

/// Fans one face's corner indices into `out`; `entry` is the face's number in the file.
fn push_face(
    corners: &[f64],
    roles: &FaceRoles,
    entry: usize,
    out: &mut Vec<[u32; 3]>,
    path: &Path,
) -> Result<()> {
    let field = || format!("element face entry {entry}");
    if corners.len() < 3 {
        return Err(Error::invalid(
            path,
            field(),
            format!("at least 3 vertex indices, found {}", corners.len()),
        ));
    }
    let mut idx = Vec::with_capacity(corners.len());
    for &c in corners {
        if !(c >= 0.0 && c < roles.vertices as f64) {
            return Err(Error::invalid(
                path,
                field(),
                format!(
                    "vertex indices 0..{} (the file has {} vertices), found {c}",
                    roles.vertices.saturating_sub(1),
                    roles.vertices
                ),
            ));
        }
        idx.push(c as u32);
    }
    for k in 1..idx.len() - 1 {
        out.push([idx[0], idx[k], idx[k + 1]]);
    }
    Ok(())
}

/// Storage for the vertex attributes being read.
struct Vertices {
    points: Vec<Point3>,
    colors: Option<Vec<[u8; 3]>>,
    normals: Option<Vec<Vector3>>,
}

impl Vertices {
    fn with_capacity(n: usize, roles: &Roles) -> Self {
        Vertices {
            points: Vec::with_capacity(n),
            colors: roles.rgb.map(|_| Vec::with_capacity(n)),
            normals: roles.normal.map(|_| Vec::with_capacity(n)),
        }
    }

    /// Adds one vertex; `value(k)` is the value of property `k` and `ty(k)` its type.
    #[inline]
    fn push(&mut self, roles: &Roles, value: impl Fn(usize) -> f64, ty: impl Fn(usize) -> Scalar) {
        let [x, y, z] = roles.xyz;
        self.points.push(Point3::new(value(x), value(y), value(z)));
        if let (Some(c), Some(idx)) = (self.colors.as_mut(), roles.rgb) {
            c.push(idx.map(|k| colour_channel(ty(k), value(k))));
        }
        if let (Some(n), Some([a, b, c])) = (self.normals.as_mut(), roles.normal) {
            n.push(Vector3::new(value(a), value(b), value(c)));
        }
    }

    fn into_cloud(self) -> PointCloud {
        let n = self.points.len();
        PointCloud {
            points: self.points,
            colors: self.colors,
            normals: self.normals,
            sources: None,
            width: n,
            height: 1,
            viewpoint: None,
        }
    }
}

fn prop_scalar(p: &Property) -> Scalar {
    match p.ty {
        PropType::Scalar(s) => s,
        // Roles only ever point at scalars; a list's item type is the closest answer otherwise.
        PropType::List { item, .. } => item,
    }
}

fn truncated(path: &Path, field: String, need: usize, have: usize) -> Error {
    Error::invalid(
        path,
        field,
        format!("{need} more bytes of binary data, the file has {have} (truncated?)"),
    )
}

/// Walks one binary record of `el` from `pos`, storing each property's start in `starts`; returns the
/// position after the record.
fn walk_record(
    bytes: &[u8],
    mut pos: usize,
    el: &Element,
    big: bool,
    starts: &mut [usize],
    field: &dyn Fn() -> String,
    path: &Path,
) -> Result<usize> {
    for (k, p) in el.props.iter().enumerate() {
        starts[k] = pos;
        let len = match p.ty {
            PropType::Scalar(s) => s.size(),
            PropType::List { count, item } => {
                let have = bytes.len() - pos;
                if have < count.size() {
                    return Err(truncated(path, field(), count.size(), have));
                }
                let n = count.read(&bytes[pos..], big);
                if n < 0.0 {
                    return Err(Error::invalid(
                        path,
                        field(),
                        format!("a non-negative count for list `{}`, found {n}", p.name),
                    ));
                }
                // n is an integer below 2^64; the product saturates rather than wraps.
                count
                    .size()
                    .saturating_add((n as usize).saturating_mul(item.size()))
            }
        };
        let have = bytes.len() - pos;
        if len > have {
            return Err(truncated(path, field(), len, have));
        }
        pos += len;
    }
    Ok(pos)
}

fn read_binary(
    bytes: &[u8],
    header: &Header,
    face_roles: Option<FaceRoles>,
    big: bool,
    path: &Path,
) -> Result<(PointCloud, Option<Vec<[u32; 3]>>)> {
    let mut pos = header.data_start;
    let mut cloud = None;
    let mut faces = None;
    for (e, el) in header.elements.iter().enumerate() {
        let field = || format!("element {}", el.name);
        let have = bytes.len() - pos;
        let min = el.min_size();
        // Every record takes at least `min` bytes, so a count the rest of the file cannot hold is
        // refused before anything is allocated or looped over.
        if min > 0 && el.count > have / min {
            return Err(Error::invalid(
                path,
                field(),
                format!(
                    "{} records of at least {min} bytes, but only {have} bytes of data remain (truncated, or a wrong count?)",
                    el.count
                ),
            ));
        }
        if let Some(roles) = face_roles.filter(|r| r.element == e) {
            let (count, item) = (roles.count, roles.item);
            let mut out = Vec::new();
            let mut starts = vec![0; el.props.len()];
            let mut corners = Vec::new();
            for i in 0..el.count {
                let f = || format!("element face entry {i}");
                pos = walk_record(bytes, pos, el, big, &mut starts, &f, path)?;
                let at = starts[roles.list];
                let n = count.read(&bytes[at..], big) as usize;
                corners.clear();
                corners.extend((0..n).map(|j| item.read(&bytes[at + count.size() + j * item.size()..], big)));
                push_face(&corners, &roles, i, &mut out, path)?;
            }
            faces = Some(out);
            continue;
        }
        // The vertices are the first `vertex` element; every other element, and any `vertex`
        // element after it, is walked over.
        if el.name != "vertex" || cloud.is_some() {
            match el.fixed_size() {
                Some(size) => pos += el.count * size,
                None => {
                    let mut starts = vec![0; el.props.len()];
                    for i in 0..el.count {
                        let f = || format!("element {} entry {i}", el.name);
                        pos = walk_record(bytes, pos, el, big, &mut starts, &f, path)?;
                    }
                }
            }
            continue;
        }
        let roles = vertex_roles(el, path)?;
        let types: Vec<Scalar> = el.props.iter().map(prop_scalar).collect();
        let mut out = Vertices::with_capacity(el.count, &roles);
        match el.fixed_size() {
            Some(size) => {
                let mut offsets = Vec::with_capacity(el.props.len());
                let mut off = 0;
                for &t in &types {
                    offsets.push(off);
                    off += t.size();
                }
                for rec in bytes[pos..pos + el.count * size]
                    .chunks_exact(size.max(1))
                    .take(el.count)
                {
                    out.push(&roles, |k| types[k].read(&rec[offsets[k]..], big), |k| types[k]);
                }
                pos += el.count * size;
            }
            None => {
                let mut starts = vec![0; el.props.len()];
                for i in 0..el.count {
                    let f = || format!("point {i}");
                    pos = walk_record(bytes, pos, el, big, &mut starts, &f, path)?;
                    out.push(&roles, |k| types[k].read(&bytes[starts[k]..], big), |k| types[k]);
                }
            }
        }
        cloud = Some(out.into_cloud());
    }
    let cloud = cloud.ok_or_else(|| Error::invalid(path, "element vertex", "a `vertex` element"))?;
    if pos != bytes.len() {
        return Err(Error::invalid(
            path,
            "data (binary)",
            format!(
                "the elements the header declares, found {} more bytes after them (trailing data: more \
                 records than declared?)",
                bytes.len() - pos
            ),
        ));
    }
    Ok((cloud, faces))
}

fn read_ascii(
    bytes: &[u8],
    header: &Header,
    face_roles: Option<FaceRoles>,
    path: &Path,
) -> Result<(PointCloud, Option<Vec<[u32; 3]>>)> {
    let data = &bytes[header.data_start..];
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
    let mut lines = text.lines().filter(|l| !l.trim_ascii().is_empty());
    let mut cloud = None;
    let mut faces: Option<Vec<[u32; 3]>> = None;
    let mut corners = Vec::new();
    for (e, el) in header.elements.iter().enumerate() {
        let is_vertex = el.name == "vertex" && cloud.is_none();
        let face_list = face_roles.filter(|r| r.element == e);
        if face_list.is_some() {
            faces = Some(Vec::new());
        }
        let roles = if is_vertex {
            Some(vertex_roles(el, path)?)
        } else {
            None
        };
        let field = |i: usize| {
            if is_vertex {
                format!("point {i}")
            } else {
                format!("element {} entry {i}", el.name)
            }
        };
        // A record needs at least one character and one separator per scalar.
        let min_text = 2 * el.props.len().max(1);
        let mut out =
            roles.map(|r| Vertices::with_capacity(super::text_capacity(el.count, text.len(), min_text), &r));
        let mut values = vec![0.0f64; el.props.len()];
        for i in 0..el.count {
            let line = lines.next().ok_or_else(|| {
                Error::invalid(
                    path,
                    format!("element {}", el.name),
                    format!("{} entries, the file ends after {i} (truncated?)", el.count),
                )
            })?;
            let mut toks = line.split_ascii_whitespace();
            let mut used = 0usize;
            for (k, p) in el.props.iter().enumerate() {
                let mut take = || {
                    used += 1;
                    toks.next().ok_or_else(|| {
                        Error::invalid(
                            path,
                            field(i),
                            format!("more values on the line (property `{}` is missing)", p.name),
                        )
                    })
                };
                match p.ty {
                    PropType::Scalar(s) => {
                        let tok = take()?;
                        if is_vertex {
                            values[k] = s.parse_text(tok).ok_or_else(|| {
                                Error::invalid(
                                    path,
                                    field(i),
                                    format!("property `{}` as {s:?}, found `{tok}`", p.name),
                                )
                            })?;
                        }
                    }
                    PropType::List { count, item } => {
                        let tok = take()?;
                        let n = count.parse_text(tok).filter(|n| *n >= 0.0).ok_or_else(|| {
                            Error::invalid(
                                path,
                                field(i),
                                format!("a list count for `{}`, found `{tok}`", p.name),
                            )
                        })?;
                        let is_faces = face_list.is_some_and(|r| r.list == k);
                        corners.clear();
                        for _ in 0..n as usize {
                            let tok = take()?;
                            if is_faces {
                                corners.push(item.parse_text(tok).ok_or_else(|| {
                                    Error::invalid(
                                        path,
                                        field(i),
                                        format!("vertex indices as {item:?}, found `{tok}`"),
                                    )
                                })?);
                            }
                        }
                        if let (true, Some(roles), Some(out)) = (is_faces, face_list.as_ref(), faces.as_mut())
                        {
                            push_face(&corners, roles, i, out, path)?;
                        }
                    }
                }
            }
            if toks.next().is_some() {
                let extra = 1 + toks.count();
                return Err(Error::invalid(
                    path,
                    field(i),
                    format!(
                        "{used} values on the line, found {} (more than the header declares)",
                        used + extra
                    ),
                ));
            }
            if let (Some(out), Some(roles)) = (out.as_mut(), roles.as_ref()) {
                out.push(roles, |k| values[k], |k| prop_scalar(&el.props[k]));
            }
        }
        if let Some(out) = out {
            cloud = Some(out.into_cloud());
        }
    }
    let cloud = cloud.ok_or_else(|| Error::invalid(path, "element vertex", "a `vertex` element"))?;
    if let Some(extra) = lines.next() {
        let more = 1 + lines.count();
        return Err(Error::invalid(
            path,
            "data (ascii)",
            format!(
                "the entries the header declares, found {more} more lines after them (trailing data: \
                 more vertices than declared?), the first `{}`",
                crate::error::short_detail(extra)
            ),
        ));
    }
    Ok((cloud, faces))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("test.ply")
    }

    fn err(bytes: &[u8]) -> String {
        parse_ply(bytes, p()).unwrap_err().to_string()
    }

    #[test]
    fn ascii_with_any_order_colour_alpha_and_faces() {
        let text = "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 2\nproperty uchar red\n\
                    property float z\nproperty uchar green\nproperty double x\nproperty uchar blue\n\
                    property uchar alpha\nproperty float y\nproperty list uchar int extra\n\
                    element face 1\nproperty list uchar int vertex_indices\nend_header\n\
                    10 3.5 20 1.25 30 255 -2 0\n40 0 50 0 60 128 0 2 7 8\n3 0 1 0\n";
        let c = parse_ply(text.as_bytes(), p()).unwrap();
        assert_eq!(
            c.points,
            vec![Point3::new(1.25, -2.0, 3.5), Point3::new(0.0, 0.0, 0.0)]
        );
        assert_eq!(c.colors, Some(vec![[10, 20, 30], [40, 50, 60]]));
        assert_eq!(c.normals, None);
        assert_eq!((c.width, c.height, c.viewpoint), (2, 1, None));
    }

    #[test]
    fn element_before_vertices_is_skipped_in_all_encodings() {
        // A `camera`-like element with a list before the vertices; normals present.
        let mut be = b"ply\nformat binary_big_endian 1.0\nelement cam 2\nproperty short a\n\
                       property list uchar float l\nelement vertex 1\nproperty float nx\nproperty float ny\n\
                       property float nz\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
            .to_vec();
        be.extend_from_slice(&7i16.to_be_bytes());
        be.push(2);
        be.extend_from_slice(&1f32.to_be_bytes());
        be.extend_from_slice(&2f32.to_be_bytes());
        be.extend_from_slice(&8i16.to_be_bytes());
        be.push(0);
        for v in [0f32, 0.0, 1.0] {
            be.extend_from_slice(&v.to_be_bytes());
        }
        for v in [0.5f64, -0.25, 2.0] {
            be.extend_from_slice(&v.to_be_bytes());
        }
        let c = parse_ply(&be, p()).unwrap();
        assert_eq!(c.points, vec![Point3::new(0.5, -0.25, 2.0)]);
        assert_eq!(c.normals, Some(vec![Vector3::new(0.0, 0.0, 1.0)]));

        let ascii = "ply\nformat ascii 1.0\nelement cam 2\nproperty short a\nproperty list uchar float l\n\
                     element vertex 1\nproperty float nx\nproperty float ny\nproperty float nz\n\
                     property double x\nproperty double y\nproperty double z\nend_header\n\
                     7 2 1 2\n8 0\n0 0 1 0.5 -0.25 2\n";
        assert_eq!(parse_ply(ascii.as_bytes(), p()).unwrap(), c);
    }

    #[test]
    fn binary_round_trip_and_vertex_lists() {
        let mut le = b"ply\r\nformat binary_little_endian 1.0\r\nelement vertex 2\r\nproperty float x\r\n\
                       property list uchar uint idx\r\nproperty float y\r\nproperty float z\r\nend_header\r\n"
            .to_vec();
        for (x, list, y, z) in [(1f32, vec![5u32, 6], 2f32, 3f32), (4.0, vec![], 5.0, 6.0)] {
            le.extend_from_slice(&x.to_le_bytes());
            le.push(list.len() as u8);
            for v in list {
                le.extend_from_slice(&v.to_le_bytes());
            }
            le.extend_from_slice(&y.to_le_bytes());
            le.extend_from_slice(&z.to_le_bytes());
        }
        let c = parse_ply(&le, p()).unwrap();
        assert_eq!(
            c.points,
            vec![Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.0)]
        );
        // Truncating by one byte is an error, not a panic.
        let e = err(&le[..le.len() - 1]);
        assert!(e.contains("point 1") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn written_header_is_what_open3d_and_pcl_expect() {
        let mut c = PointCloud::from_points(vec![Point3::new(1.0, 2.0, 3.0)]);
        c.colors = Some(vec![[1, 2, 3]]);
        c.normals = Some(vec![Vector3::z()]);
        let mut out = Vec::new();
        write_ply(&mut out, &c, Encoding::Binary).unwrap();
        let head = "ply\nformat binary_little_endian 1.0\ncomment written by graspsim\nelement vertex 1\n\
                    property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n\
                    property float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
        assert!(out.starts_with(head.as_bytes()));
        assert_eq!(out.len(), head.len() + 6 * 4 + 3);
        let mut text = Vec::new();
        write_ply(&mut text, &c, Encoding::Ascii).unwrap();
        assert!(
            String::from_utf8(text)
                .unwrap()
                .ends_with("end_header\n1 2 3 0 0 1 1 2 3\n")
        );
    }

    #[test]
    fn bad_headers_name_the_line() {
        assert!(err(b"plx\nformat ascii 1.0\n").contains("header line 1 (magic)"));
        assert!(err(b"ply\nformat ascii 2.0\nend_header\n").contains("header line 2 (format)"));
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n");
        assert!(
            e.contains("header line 4 (property)") && e.contains("float128"),
            "{e}"
        );
        let e = err(b"ply\nformat ascii 1.0\nproperty float x\nend_header\n");
        assert!(e.contains("header line 3 (property)"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement vertex -3\nend_header\n");
        assert!(e.contains("header line 3 (element)"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
        assert!(e.contains("end_header"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement face 0\nend_header\n");
        assert!(e.contains("element vertex"), "{e}");
        let e = err(
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
        );
        assert!(
            e.contains("element vertex") && e.contains("`z` is missing"),
            "{e}"
        );
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 0\nmagic 3\nend_header\n");
        assert!(e.contains("header line 4") && e.contains("magic"), "{e}");
    }

    #[test]
    fn ascii_value_count_mismatch_is_an_error() {
        let head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        let e = err(format!("{head}1 2 3\n4 5\n").as_bytes());
        assert!(e.contains("point 1") && e.contains("`z` is missing"), "{e}");
        let e = err(format!("{head}1 2 3 9\n4 5 6\n").as_bytes());
        assert!(e.contains("point 0") && e.contains("found 4"), "{e}");
        let e = err(format!("{head}1 2 3\n").as_bytes());
        assert!(e.contains("element vertex") && e.contains("after 1"), "{e}");
        let e = err(format!("{head}1 2 x\n4 5 6\n").as_bytes());
        assert!(e.contains("point 0") && e.contains("`x`"), "{e}");
        let e = err(format!("{head}1 nan 3\n4 5 6\n").as_bytes());
        assert!(e.contains("point 0") && e.contains("finite"), "{e}");
        let c = parse_ply_with(
            format!("{head}1 nan 3\n4 5 6\n").as_bytes(),
            p(),
            &ReadOptions {
                drop_non_finite: true,
            },
        )
        .unwrap();
        assert_eq!(c.points, vec![Point3::new(4.0, 5.0, 6.0)]);
    }

    #[test]
    fn absurd_counts_fail_before_allocating() {
        let e = err(
            b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000000\n\
                      property float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0",
        );
        assert!(
            e.contains("element vertex") && e.contains("1000000000000000"),
            "{e}"
        );
        // A huge list count inside a record.
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty list uint float l\n\
                      property float x\nproperty float y\nproperty float z\nend_header\n"
            .to_vec();
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        b.extend_from_slice(&[0; 12]);
        assert!(err(&b).contains("truncated"));
        // Text: a huge count with two lines ends in a clean error (and a capped preallocation).
        let e = err(
            b"ply\nformat ascii 1.0\nelement vertex 1000000000000000\nproperty float x\n\
                      property float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n",
        );
        assert!(e.contains("after 2"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 99999999999999999999999\nend_header\n");
        assert!(e.contains("header line 3 (element)"), "{e}");
    }

    #[test]
    fn float_colours_are_fractions() {
        let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                    property float red\nproperty float green\nproperty float blue\nend_header\n0 0 0 1 0.5 0\n";
        assert_eq!(
            parse_ply(text.as_bytes(), p()).unwrap().colors,
            Some(vec![[255, 128, 0]])
        );
    }

    /// A unit square pyramid as a PLY mesh: one quad (the base) and four triangles, in `format`.
    fn pyramid(format: &str, index_name: &str) -> Vec<u8> {
        let pts = [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 0.5, 1.0],
        ];
        let faces: [&[i32]; 5] = [&[0, 3, 2, 1], &[0, 1, 4], &[1, 2, 4], &[2, 3, 4], &[3, 0, 4]];
        let mut b = format!(
            "ply\nformat {format} 1.0\nelement vertex 5\nproperty float x\nproperty float y\n\
             property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
             element face 5\nproperty uchar flags\nproperty list uchar int {index_name}\nend_header\n"
        )
        .into_bytes();
        let big = format == "binary_big_endian";
        for p in pts {
            if format == "ascii" {
                b.extend(format!("{} {} {} 10 20 30\n", p[0], p[1], p[2]).bytes());
            } else {
                for v in p {
                    b.extend(if big { v.to_be_bytes() } else { v.to_le_bytes() });
                }
                b.extend([10, 20, 30]);
            }
        }
        for f in faces {
            if format == "ascii" {
                let idx: Vec<String> = f.iter().map(i32::to_string).collect();
                b.extend(format!("7 {} {}\n", f.len(), idx.join(" ")).bytes());
            } else {
                b.extend([7, f.len() as u8]);
                for &i in f {
                    b.extend(if big { i.to_be_bytes() } else { i.to_le_bytes() });
                }
            }
        }
        b
    }

    #[test]
    fn meshes_read_alike_in_all_encodings_with_polygons_fanned() {
        let want = parse_ply_mesh(&pyramid("ascii", "vertex_indices"), p()).unwrap();
        assert_eq!(want.positions.len(), 5);
        assert_eq!(want.positions[4], [0.5, 0.5, 1.0]);
        assert_eq!(want.colors, Some(vec![[10, 20, 30]; 5]));
        // The quad fanned from its first corner, then the four triangles.
        assert_eq!(
            want.faces,
            vec![[0, 3, 2], [0, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
        );
        for format in ["binary_little_endian", "binary_big_endian"] {
            for name in ["vertex_indices", "vertex_index"] {
                assert_eq!(
                    parse_ply_mesh(&pyramid(format, name), p()).unwrap(),
                    want,
                    "{format} {name}"
                );
            }
        }
        // The cloud reader still reads the same file as its points.
        let cloud = parse_ply(&pyramid("binary_big_endian", "vertex_indices"), p()).unwrap();
        assert_eq!(cloud.points.len(), 5);
    }

    #[test]
    fn bad_mesh_faces_name_the_entry() {
        let merr = |b: &[u8]| parse_ply_mesh(b, p()).unwrap_err().to_string();
        let text = String::from_utf8(pyramid("ascii", "vertex_indices")).unwrap();
        let e = merr(text.replace("7 3 3 0 4", "7 3 3 0 5").as_bytes());
        assert!(
            e.contains("test.ply") && e.contains("face entry 4") && e.contains("found 5"),
            "{e}"
        );
        let e = merr(text.replace("7 3 3 0 4", "7 3 3 0 -1").as_bytes());
        assert!(e.contains("face entry 4") && e.contains("found -1"), "{e}");
        let e = merr(text.replace("7 3 3 0 4", "7 2 3 0").as_bytes());
        assert!(e.contains("face entry 4") && e.contains("at least 3"), "{e}");
        let e = merr(text.replace("list uchar int", "list uchar float").as_bytes());
        assert!(e.contains("element face") && e.contains("integer"), "{e}");
        let e = merr(text.replace("vertex_indices", "corners").as_bytes());
        assert!(e.contains("element face") && e.contains("vertex_indices"), "{e}");
        let head = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                    property float z\nend_header\n0 0 0\n";
        let e = merr(head.as_bytes());
        assert!(e.contains("element face") && e.contains("only points"), "{e}");
        let bin = pyramid("binary_little_endian", "vertex_indices");
        let e = merr(&bin[..bin.len() - 2]);
        assert!(e.contains("face entry 4") && e.contains("truncated"), "{e}");
        let mut big_index = pyramid("binary_little_endian", "vertex_indices");
        let n = big_index.len();
        big_index[n - 4..].copy_from_slice(&i32::MAX.to_le_bytes());
        let e = merr(&big_index);
        assert!(e.contains("face entry 4") && e.contains("2147483647"), "{e}");
        // Non-finite vertices are kept for the mesh checks to name.
        let m = parse_ply_mesh(text.replacen("0 0 0 10", "0 nan 0 10", 1).as_bytes(), p()).unwrap();
        assert!(m.positions[0][1].is_nan());
    }

    #[test]
    fn inconsistent_cloud_is_not_written() {
        let mut c = PointCloud::from_points(vec![Point3::origin()]);
        c.normals = Some(vec![]);
        let mut out = Vec::new();
        let e = write_ply(&mut out, &c, Encoding::Ascii).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert!(out.is_empty());
    }
}
