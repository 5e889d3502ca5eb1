//! Point-cloud files: PLY and PCD, read and written without loss beyond `f32` coordinates.
//!
//! * [`read_cloud`] / [`read_cloud_with`] pick the format from the file extension
//!   (`.ply`, `.pcd`, any case) and return a [`PointCloud`] in the file's own frame, metres.
//! * [`write_cloud`] writes `x y z` as `f32` (what Open3D, PCL and CloudCompare expect by default),
//!   colour as three `uchar` (PLY) or one packed `rgb` (PCD), normals as `f32`.
//! * [`ply`] and [`pcd`] hold the same operations on byte slices and writers, so they can be tested
//!   in memory; [`ply::parse_ply_mesh`] reads a PLY file's faces too (the mesh objects' reader).
//!
//! What survives a write/read round trip: points (rounded to `f32`), colours, normals (rounded to
//! `f32`); for PCD also the organisation (`width`/`height`) and the viewpoint translation. PLY has no
//! organisation or viewpoint, so a PLY file always reads back unorganised with `viewpoint == None`.
//! Per-point [`crate::cloud::PointSource`]s are never written (no format has a field for them).
//!
//! Malformed files give an [`Error::Invalid`] naming the file, the place (`header line 3 (FIELDS)`,
//! `element vertex`, `point 17`, `data (binary_compressed)`) and what was expected; declared sizes are
//! checked against the file length before anything is allocated, so a lying header cannot make the
//! reader allocate more than a small multiple of the file size.
//!
//! # Examples
//!
//! The in-memory forms: a PCD text parsed from bytes with [`pcd::parse_pcd`] (the path only names
//! it in errors), written again as PLY with [`ply::write_ply`] into a buffer.
//!
//! ```
//! use graspsim::io::{Encoding, pcd, ply};
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let text = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n\
//!             VIEWPOINT 0 0 0.5 1 0 0 0\nPOINTS 2\nDATA ascii\n0.1 0.2 0.3\n-0.1 0 0.25\n";
//! let cloud = pcd::parse_pcd(text.as_bytes(), Path::new("two.pcd"))?;
//! assert_eq!(cloud.len(), 2);
//! assert_eq!(cloud.viewpoint.map(|v| v.z), Some(0.5)); // metres, the file's own frame
//!
//! let mut bytes = Vec::new();
//! ply::write_ply(&mut bytes, &cloud, Encoding::Ascii)?;
//! let back = ply::parse_ply(&bytes, Path::new("two.ply"))?;
//! assert_eq!(back.len(), 2);
//! assert!((back.points[1].z - 0.25).abs() < 1e-7);
//!
//! // A header that promises more points than the data holds is refused, naming the place.
//! let lying = text.replace("POINTS 2", "POINTS 3").replace("WIDTH 2", "WIDTH 3");
//! assert!(pcd::parse_pcd(lying.as_bytes(), Path::new("lying.pcd")).is_err());
//! # Ok(())
//! # }
//! ```

pub mod pcd;
pub mod ply;

use std::fmt;
use std::io::Write;
use std::path::Path;

use crate::cloud::PointCloud;
use crate::error::{Error, Result};

/// A point-cloud file format, chosen from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CloudFormat {
    /// Stanford PLY (`.ply`): one `vertex` element with `x y z` and optional colour and normals.
    Ply,
    /// PCL's Point Cloud Data (`.pcd`), version 0.7 (0.6 and 0.5 headers are read too).
    Pcd,
}

impl CloudFormat {
    /// The format for `path`'s extension (`ply` or `pcd`, any case); an error naming the file otherwise.
    pub fn from_path(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("ply") => Ok(CloudFormat::Ply),
            Some("pcd") => Ok(CloudFormat::Pcd),
            Some(other) => Err(Error::invalid(
                path,
                "file extension",
                format!("`.ply` or `.pcd` (a point-cloud format), found `.{other}`"),
            )),
            None => Err(Error::invalid(
                path,
                "file extension",
                "`.ply` or `.pcd` (a point-cloud format), found none",
            )),
        }
    }

    /// The usual file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            CloudFormat::Ply => "ply",
            CloudFormat::Pcd => "pcd",
        }
    }
}

/// How the point data of a written file is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Text (PLY `format ascii 1.0`, PCD `DATA ascii`): large but readable.
    Ascii,
    /// Little-endian binary (PLY `format binary_little_endian 1.0`, PCD `DATA binary`).
    Binary,
}

/// Options for reading a cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ReadOptions {
    /// What to do with a point whose x, y or z is NaN or infinite (common in organised clouds, where
    /// PCL marks pixels without a depth that way). `false` (the default): such a point is an error
    /// naming the file and the point's 0-based index in the file. `true`: such points are dropped
    /// (with their colour and normal), and when any is dropped the cloud becomes unorganised.
    /// Non-finite normals are kept either way.
    pub drop_non_finite: bool,
}

/// Reads a PLY or PCD cloud (format from the extension), refusing non-finite coordinates.
///
/// # Examples
///
/// ```
/// use std::path::Path;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // A real scan of one object from the haf_grasping repository (ASCII PCD, robot frame, metres).
/// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/haf_grasping/pcd1.pcd");
/// let cloud = graspsim::io::read_cloud(&path)?;
/// assert_eq!(cloud.len(), 2935);
/// assert_eq!((cloud.width, cloud.height), (2935, 1)); // unorganised
/// assert!(cloud.points.iter().all(|p| p.coords.norm() < 2.0)); // metres, not millimetres
///
/// // A path without a cloud format's extension is an error naming the file.
/// let err = graspsim::io::read_cloud(Path::new("notes.txt")).unwrap_err();
/// assert!(err.to_string().contains("notes.txt"), "{err}");
/// # Ok(())
/// # }
/// ```
pub fn read_cloud(path: &Path) -> Result<PointCloud> {
    read_cloud_with(path, &ReadOptions::default())
}

/// Reads a PLY or PCD cloud (format from the extension) with the given options.
///
/// # Examples
///
/// An organised Kinect cloud (640 × 480, camera frame, metres) marks the pixels without depth
/// with NaN: [`read_cloud`] refuses it, `drop_non_finite` reads what remains.
///
/// ```
/// use graspsim::io::{ReadOptions, read_cloud, read_cloud_with};
/// use std::path::Path;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/osd/learn0.pcd");
/// let refused = read_cloud(&path).unwrap_err().to_string(); // names the first NaN point
/// assert!(refused.contains("drop_non_finite"), "{refused}");
/// let cloud = read_cloud_with(&path, &ReadOptions { drop_non_finite: true })?;
/// assert_eq!(cloud.len(), 182_292); // of 640 × 480 = 307 200 pixels
/// assert_eq!(cloud.height, 1); // unorganised once points are dropped
/// assert!(cloud.points.iter().all(|p| p.z > 0.0)); // in front of the camera (optical z forward)
/// # Ok(())
/// # }
/// ```
pub fn read_cloud_with(path: &Path, options: &ReadOptions) -> Result<PointCloud> {
    let format = CloudFormat::from_path(path)?;
    let bytes = crate::error::read_bytes(path)?;
    match format {
        CloudFormat::Ply => ply::parse_ply_with(&bytes, path, options),
        CloudFormat::Pcd => pcd::parse_pcd_with(&bytes, path, options),
    }
}

/// Reads a PLY or PCD cloud (format from the extension) as stored: every point, non-finite
/// coordinates included and in their place (an organised cloud keeps its pixels), so that per-point
/// results can be written back one per point of the file. [`PointCloud::drop_non_finite`] then
/// gives what [`read_cloud_with`] gives with `drop_non_finite: true`.
///
/// # Examples
///
/// ```
/// use graspsim::io::{ReadOptions, read_cloud_as_stored, read_cloud_with};
/// use std::path::Path;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // An organised Kinect cloud, camera frame, metres; NaN where a pixel has no depth.
/// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/osd/learn0.pcd");
/// let mut stored = read_cloud_as_stored(&path)?;
/// assert_eq!((stored.width, stored.height, stored.len()), (640, 480, 640 * 480));
/// let row = 240 * stored.width; // pixel (u, v) is point v * width + u
/// assert!(stored.points[row..row + stored.width].iter().any(|p| p.z.is_finite()));
///
/// let dropped = stored.drop_non_finite();
/// assert_eq!(stored.len() + dropped, 640 * 480);
/// assert_eq!(stored, read_cloud_with(&path, &ReadOptions { drop_non_finite: true })?);
/// # Ok(())
/// # }
/// ```
pub fn read_cloud_as_stored(path: &Path) -> Result<PointCloud> {
    let format = CloudFormat::from_path(path)?;
    let bytes = crate::error::read_bytes(path)?;
    match format {
        CloudFormat::Ply => ply::parse_ply_as_stored(&bytes, path),
        CloudFormat::Pcd => pcd::parse_pcd_as_stored(&bytes, path),
    }
}

/// Reads a PCD cloud with a per-point `label` field (see `pcd::parse_pcd_labelled`): every point
/// as stored and one label per point. Any other extension is an error naming the file.
///
/// # Examples
///
/// ```
/// use std::path::Path;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // An Object Segmentation Database scene: every pixel labelled (0 no depth, 1-9 table, 20.. objects).
/// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/osd/learn0.pcd");
/// let (cloud, labels) = graspsim::io::read_labelled_cloud(&path)?;
/// assert_eq!((cloud.width, cloud.height, labels.len()), (640, 480, 640 * 480));
/// // Points without depth are kept in their pixel (NaN) and labelled 0.
/// let invalid = cloud.points.iter().zip(&labels).filter(|(p, _)| p.z.is_nan());
/// assert!(invalid.clone().count() > 0 && invalid.clone().all(|(_, &l)| l == 0));
/// # Ok(())
/// # }
/// ```
pub fn read_labelled_cloud(path: &Path) -> Result<(PointCloud, Vec<u32>)> {
    if CloudFormat::from_path(path)? != CloudFormat::Pcd {
        return Err(Error::invalid(
            path,
            "file extension",
            "`.pcd` (labels are read from a PCD `label` field)",
        ));
    }
    let bytes = crate::error::read_bytes(path)?;
    pcd::parse_pcd_labelled(&bytes, path)
}

/// Writes `cloud` with one label per point as a binary PCD (see `pcd::write_labelled`),
/// replacing any existing file. A path not ending in `.pcd`, a label count other than the point
/// count or an inconsistent cloud is an error and no file is created.
///
/// # Examples
///
/// ```
/// use graspsim::cloud::PointCloud;
/// use graspsim::io::{read_labelled_cloud, write_labelled_cloud};
/// use graspsim::math::Point3;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // Two table points (label 1) and one point of the first object (label 2), metres.
/// let cloud = PointCloud::from_points(vec![
///     Point3::new(0.0, 0.0, 0.0),
///     Point3::new(0.1, 0.0, 0.0),
///     Point3::new(0.05, 0.0, 0.04),
/// ]);
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("labels.pcd");
/// write_labelled_cloud(&path, &cloud, &[1, 1, 2])?;
/// let (back, labels) = read_labelled_cloud(&path)?;
/// assert_eq!(labels, [1, 1, 2]);
/// assert_eq!(back.len(), 3);
/// // One label per point, or nothing is written.
/// assert!(write_labelled_cloud(&dir.path().join("short.pcd"), &cloud, &[1]).is_err());
/// assert!(!dir.path().join("short.pcd").exists());
/// # Ok(())
/// # }
/// ```
pub fn write_labelled_cloud(path: &Path, cloud: &PointCloud, labels: &[u32]) -> Result<()> {
    if CloudFormat::from_path(path)? != CloudFormat::Pcd {
        return Err(Error::invalid(
            path,
            "file extension",
            "`.pcd` (labels are written as a PCD `label` field)",
        ));
    }
    check_consistent(cloud).map_err(|(field, expected)| Error::invalid(path, field, expected))?;
    if labels.len() != cloud.len() {
        return Err(Error::invalid(
            path,
            "labels",
            format!(
                "one label per point ({} points), found {}",
                cloud.len(),
                labels.len()
            ),
        ));
    }
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    pcd::write_labelled(&mut w, cloud, labels)
        .and_then(|()| w.flush())
        .map_err(|e| Error::io(path, e))
}

/// Writes `cloud` as PLY or PCD (format from the extension), replacing any existing file.
///
/// The cloud must be consistent (colours and normals, when present, one per point; the viewpoint,
/// when present, finite); an inconsistent cloud is an error and no file is created.
///
/// # Examples
///
/// A round trip through both formats: coordinates come back rounded to `f32`, colours exactly;
/// PCD also keeps the viewpoint (the sensor's position), PLY has no field for it.
///
/// ```
/// use graspsim::cloud::PointCloud;
/// use graspsim::io::{Encoding, read_cloud, write_cloud};
/// use graspsim::math::Point3;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let mut cloud = PointCloud::from_points(vec![Point3::new(0.1, -0.2, 0.3), Point3::new(0.0, 0.05, 0.01)]);
/// cloud.colors = Some(vec![[255, 0, 0], [0, 0, 255]]);
/// cloud.viewpoint = Some(Point3::new(0.0, -0.6, 0.7));
/// let dir = tempfile::tempdir()?;
/// for (name, encoding) in [("c.ply", Encoding::Binary), ("c.pcd", Encoding::Ascii)] {
///     let path = dir.path().join(name);
///     write_cloud(&path, &cloud, encoding)?;
///     let back = read_cloud(&path)?;
///     assert_eq!(back.colors, cloud.colors);
///     for (a, b) in back.points.iter().zip(&cloud.points) {
///         assert!((a - b).norm() < 1e-7); // f32 coordinates
///     }
///     assert_eq!(back.viewpoint.is_some(), name.ends_with(".pcd"));
/// }
/// # Ok(())
/// # }
/// ```
pub fn write_cloud(path: &Path, cloud: &PointCloud, encoding: Encoding) -> Result<()> {
    let format = CloudFormat::from_path(path)?;
    check_consistent(cloud).map_err(|(field, expected)| Error::invalid(path, field, expected))?;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    match format {
        CloudFormat::Ply => ply::write_ply(&mut w, cloud, encoding),
        CloudFormat::Pcd => pcd::write_pcd(&mut w, cloud, encoding),
    }
    .and_then(|()| w.flush())
    .map_err(|e| Error::io(path, e))
}

/// Writes `bytes` to `path` through a temporary file and a rename.
///
/// # Errors
/// [`Error::Io`] naming the file.
#[cfg(feature = "sim")]
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    let mut file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    file.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    file.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(file);
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// `<path>.<pid>.tmp`: the process id keeps two processes writing the same file from sharing a
/// temporary file.
#[cfg(feature = "sim")]
fn temp_path(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}

/// Checks that per-point attributes have one entry per point and that a viewpoint is finite; on
/// failure gives (field, expectation).
pub(crate) fn check_consistent(cloud: &PointCloud) -> std::result::Result<(), (&'static str, String)> {
    let n = cloud.points.len();
    let mismatch =
        |what: &'static str, len: usize| (what, format!("one entry per point ({n} points), found {len}"));
    if let Some(c) = &cloud.colors
        && c.len() != n
    {
        return Err(mismatch("colors", c.len()));
    }
    if let Some(v) = &cloud.normals
        && v.len() != n
    {
        return Err(mismatch("normals", v.len()));
    }
    if let Some(v) = cloud.viewpoint
        && !v.coords.iter().all(|c| c.is_finite())
    {
        return Err((
            "viewpoint",
            format!("finite x y z, found ({}, {}, {})", v.x, v.y, v.z),
        ));
    }
    Ok(())
}

/// [`check_consistent`] as an I/O error, for the writers that take any `Write`.
pub(crate) fn check_consistent_io(cloud: &PointCloud) -> std::io::Result<()> {
    check_consistent(cloud).map_err(|(field, expected)| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("cloud field `{field}`: {expected}"),
        )
    })
}

/// Applies [`ReadOptions`] to a freshly parsed cloud: rejects or drops non-finite points.
pub(crate) fn finish(mut cloud: PointCloud, path: &Path, options: &ReadOptions) -> Result<PointCloud> {
    if options.drop_non_finite {
        cloud.drop_non_finite();
        return Ok(cloud);
    }
    if let Some(i) = cloud
        .points
        .iter()
        .position(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        let p = cloud.points[i];
        return Err(Error::invalid(
            path,
            format!("point {i}"),
            format!(
                "finite x y z, found ({}, {}, {}) (read with ReadOptions {{ drop_non_finite: true }} \
                 to drop such points)",
                p.x, p.y, p.z
            ),
        ));
    }
    Ok(cloud)
}

/// A numeric type of a file field (PLY property type, or PCD TYPE + SIZE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    /// Bytes per value.
    pub(crate) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// True for the integer types.
    pub(crate) fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Reads one value from the start of `b`, which the caller has checked holds at least
    /// [`Scalar::size`] bytes.
    #[inline]
    pub(crate) fn read(self, b: &[u8], big_endian: bool) -> f64 {
        macro_rules! get {
            ($t:ty) => {{
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(&b[..std::mem::size_of::<$t>()]);
                if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        match self {
            Scalar::I8 => f64::from(get!(i8)),
            Scalar::U8 => f64::from(get!(u8)),
            Scalar::I16 => f64::from(get!(i16)),
            Scalar::U16 => f64::from(get!(u16)),
            Scalar::I32 => f64::from(get!(i32)),
            Scalar::U32 => f64::from(get!(u32)),
            Scalar::I64 => get!(i64) as f64,
            Scalar::U64 => get!(u64) as f64,
            Scalar::F32 => f64::from(get!(f32)),
            Scalar::F64 => get!(f64),
        }
    }

    /// Parses one text value of this type (integers must be in range; `f32` values are rounded to
    /// `f32` first, so text and binary files of the same cloud read the same numbers).
    pub(crate) fn parse_text(self, tok: &str) -> Option<f64> {
        fn int<T: std::str::FromStr + Into<f64>>(tok: &str) -> Option<f64> {
            tok.parse::<T>().ok().map(Into::into)
        }
        match self {
            Scalar::I8 => int::<i8>(tok),
            Scalar::U8 => int::<u8>(tok),
            Scalar::I16 => int::<i16>(tok),
            Scalar::U16 => int::<u16>(tok),
            Scalar::I32 => int::<i32>(tok),
            Scalar::U32 => int::<u32>(tok),
            Scalar::I64 => tok.parse::<i64>().ok().map(|v| v as f64),
            Scalar::U64 => tok.parse::<u64>().ok().map(|v| v as f64),
            Scalar::F32 => tok.parse::<f32>().ok().map(f64::from),
            Scalar::F64 => tok.parse::<f64>().ok(),
        }
    }
}

/// A colour channel read as `ty` mapped to `0..=255`: `uchar` as is, floats as a `0..1` fraction,
/// `ushort` scaled by 1/257, other integers clamped.
pub(crate) fn colour_channel(ty: Scalar, v: f64) -> u8 {
    let c = match ty {
        Scalar::F32 | Scalar::F64 => v.clamp(0.0, 1.0) * 255.0,
        Scalar::U16 => v / 257.0,
        _ => v,
    };
    // NaN maps to 0; the clamp makes the cast exact.
    if c.is_nan() {
        0
    } else {
        c.round().clamp(0.0, 255.0) as u8
    }
}

/// The next header line starting at `pos`: the line without its `\n` / `\r\n`, and the position after
/// it. `None` at the end of the bytes. A last line without a newline is returned with `next == len`.
pub(crate) fn next_line(bytes: &[u8], pos: usize) -> Option<(&[u8], usize)> {
    if pos >= bytes.len() {
        return None;
    }
    let rest = &bytes[pos..];
    let (line, next) = match rest.iter().position(|&b| b == b'\n') {
        Some(i) => (&rest[..i], pos + i + 1),
        None => (rest, bytes.len()),
    };
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    Some((line, next))
}

/// An upper bound for preallocating `declared` records of text from `remaining` bytes when each record
/// takes at least `min_bytes` bytes: never more than the text can hold, so a lying count cannot make
/// the reader allocate more than the file justifies.
pub(crate) fn text_capacity(declared: usize, remaining: usize, min_bytes: usize) -> usize {
    declared.min(remaining / min_bytes.max(1) + 1)
}

/// Formats an `f32` or `f64` for a text file: the shortest text that reads back to the same value,
/// exponent form for very large or small magnitudes, and `nan` / `inf` / `-inf` as C's `strtod` and
/// PCL read them.
pub(crate) struct Text<T>(pub T);

impl<T: Copy + Into<f64> + fmt::Display + fmt::LowerExp> fmt::Display for Text<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v: f64 = self.0.into();
        if v.is_nan() {
            f.write_str("nan")
        } else if v.is_infinite() {
            f.write_str(if v > 0.0 { "inf" } else { "-inf" })
        } else if v == 0.0 || (1e-5..1e9).contains(&v.abs()) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point3;

    #[test]
    fn format_from_extension() {
        assert_eq!(
            CloudFormat::from_path(Path::new("a/b.PLY")).unwrap(),
            CloudFormat::Ply
        );
        assert_eq!(
            CloudFormat::from_path(Path::new("b.pcd")).unwrap(),
            CloudFormat::Pcd
        );
        let e = CloudFormat::from_path(Path::new("dir/cloud.xyz"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("dir/cloud.xyz") && e.contains(".xyz"), "{e}");
        let e = CloudFormat::from_path(Path::new("dir/cloud"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("dir/cloud") && e.contains("found none"), "{e}");
    }

    #[test]
    fn text_floats_read_back_exactly() {
        for v in [
            0.0f32,
            -0.0,
            0.1,
            -1.5e-7,
            3.4e38,
            1e-40,
            123456.79,
            1e9,
            9.999e8,
            f32::MIN_POSITIVE,
        ] {
            let s = Text(v).to_string();
            assert_eq!(s.parse::<f32>().unwrap().to_bits(), v.to_bits(), "{s}");
        }
        assert_eq!(Text(f32::NAN).to_string(), "nan");
        assert_eq!(Text(f32::NEG_INFINITY).to_string(), "-inf");
        for v in [0.0f64, 0.1, -2.5e-300, 1.0e300, 0.123456789012345] {
            let s = Text(v).to_string();
            assert_eq!(s.parse::<f64>().unwrap(), v, "{s}");
        }
    }

    #[test]
    fn scalars_read_both_byte_orders_and_text() {
        assert_eq!(Scalar::I16.read(&[0xff, 0xfe], false), -257.0);
        assert_eq!(Scalar::I16.read(&[0xfe, 0xff], true), -257.0);
        assert_eq!(Scalar::F32.read(&1.5f32.to_be_bytes(), true), 1.5);
        assert_eq!(Scalar::F64.read(&(-2.25f64).to_le_bytes(), false), -2.25);
        assert_eq!(Scalar::U8.parse_text("255"), Some(255.0));
        assert_eq!(Scalar::U8.parse_text("256"), None, "out of range");
        assert_eq!(Scalar::F32.parse_text("0.1"), Some(f64::from(0.1f32)));
        assert!(Scalar::F32.parse_text("nan").unwrap().is_nan());
        assert_eq!(Scalar::F64.parse_text("x"), None);
    }

    #[test]
    fn colour_channels_map_to_bytes() {
        assert_eq!(colour_channel(Scalar::U8, 200.0), 200);
        assert_eq!(colour_channel(Scalar::F32, 1.0), 255);
        assert_eq!(colour_channel(Scalar::F32, 0.5), 128);
        assert_eq!(colour_channel(Scalar::F64, f64::NAN), 0);
        assert_eq!(colour_channel(Scalar::U16, 65535.0), 255);
        assert_eq!(colour_channel(Scalar::I32, -4.0), 0);
    }

    #[test]
    fn lines_strip_crlf() {
        let b = b"ply\r\nformat\nlast";
        let (l, p) = next_line(b, 0).unwrap();
        assert_eq!((l, p), (&b"ply"[..], 5));
        let (l, p) = next_line(b, p).unwrap();
        assert_eq!((l, p), (&b"format"[..], 12));
        let (l, p) = next_line(b, p).unwrap();
        assert_eq!((l, p), (&b"last"[..], b.len()));
        assert!(next_line(b, p).is_none());
    }

    #[test]
    fn non_finite_points_error_or_drop() {
        let mut c = PointCloud::from_points(vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, f64::NAN, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ]);
        c.width = 3;
        let e = finish(c.clone(), Path::new("f.pcd"), &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("f.pcd") && e.contains("point 1"), "{e}");
        let d = finish(
            c,
            Path::new("f.pcd"),
            &ReadOptions {
                drop_non_finite: true,
            },
        )
        .unwrap();
        assert_eq!(d.points.len(), 2);
        assert_eq!((d.width, d.height), (2, 1));
    }

    #[test]
    fn read_options_load_from_partial_toml() {
        let o: ReadOptions = toml::from_str("").unwrap();
        assert_eq!(o, ReadOptions::default());
        let o: ReadOptions = toml::from_str("drop_non_finite = true").unwrap();
        assert!(o.drop_non_finite);
    }

    #[test]
    fn inconsistent_cloud_is_refused() {
        let mut c = PointCloud::from_points(vec![Point3::origin(); 2]);
        c.colors = Some(vec![[1, 2, 3]]);
        let (field, msg) = check_consistent(&c).unwrap_err();
        assert_eq!(field, "colors");
        assert!(msg.contains("2 points") && msg.contains("found 1"), "{msg}");
    }
}
