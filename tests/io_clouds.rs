//! Point-cloud files: the real clouds in tests/data/real read correctly, written files read back
//! (proptest over clouds, both formats, both encodings), and damaged files give errors, never panics.

use std::path::{Path, PathBuf};

use graspsim::cloud::PointCloud;
use graspsim::io::{
    CloudFormat, Encoding, ReadOptions, pcd::parse_pcd, pcd::write_pcd, ply::parse_ply, ply::write_ply,
    read_cloud, read_cloud_with, write_cloud,
};
use graspsim::math::{Point3, Vector3};
use graspsim::{Error, Result};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// The real clouds shipped in tests/data/real (see its README); missing data fails the test.
fn real_data() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real");
    assert!(
        dir.is_dir(),
        "real clouds not found at {} (the repository ships them)",
        dir.display()
    );
    dir
}

fn haf(name: &str) -> PathBuf {
    real_data().join("haf_grasping").join(name)
}

/// The value of a PCD header keyword, read independently of the crate's parser.
fn header_value(path: &Path, key: &str) -> String {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(5).position(|w| w == b"DATA ").unwrap();
    let head = String::from_utf8_lossy(&bytes[..end]).into_owned();
    head.lines()
        .find_map(|l| l.strip_prefix(key).map(|v| v.trim().to_string()))
        .unwrap_or_else(|| panic!("{key} not in {}", path.display()))
}

fn bounds(c: &PointCloud) -> (Point3, Point3) {
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in &c.points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

#[test]
fn real_table_scene_reads_as_documented() {
    let path = haf("table1_mult_obj_rcs_1428580506606673.pcd");
    let c = read_cloud(&path).unwrap();
    assert_eq!(c.len(), 102_876);
    assert_eq!((c.width, c.height), (102_876, 1));
    assert_eq!(
        (c.colors.is_some(), c.normals.is_some(), c.viewpoint),
        (false, false, None)
    );
    let (lo, hi) = bounds(&c);
    // README: x -0.20..0.47, y 0.01..0.50, z 0..0.18 (rounded to two decimals).
    for (got, want) in [
        (lo.x, -0.20),
        (hi.x, 0.47),
        (lo.y, 0.01),
        (hi.y, 0.50),
        (lo.z, 0.0),
        (hi.z, 0.18),
    ] {
        assert!(
            (got - want).abs() <= 0.006,
            "bounds {lo:?}..{hi:?}, expected about {want}, got {got}"
        );
    }
    // Reference values from an independent decoder (a throwaway LZF decoder written separately, run
    // once): the first point and the coordinate sums, in file order.
    let first = Point3::new(0.46888789534568787, 0.30405980348587036, 0.0048208534717559814);
    assert_eq!(c.points[0], first);
    let sum = c.points.iter().fold(Vector3::zeros(), |s, p| s + p.coords);
    for (got, want) in [
        (sum.x, 4601.448071628809),
        (sum.y, 25320.86411628127),
        (sum.z, 3377.6099178195),
    ] {
        assert!((got - want).abs() < 1e-6, "coordinate sum {got}, expected {want}");
    }
    // A decoder that lost the structure of arrays would mix x, y and z: the table (z < 2 cm) must
    // hold most points, and consecutive points must be close (they come from a scan).
    let near_table = c.points.iter().filter(|p| p.z < 0.02).count();
    assert!(
        near_table > c.len() / 2,
        "{near_table} of {} points near the table",
        c.len()
    );
    let jumps = c
        .points
        .windows(2)
        .filter(|w| (w[1] - w[0]).norm() > 0.05)
        .count();
    assert!(
        jumps < c.len() / 50,
        "{jumps} large jumps between consecutive points"
    );
}

#[test]
fn real_object_clouds_match_their_headers() {
    for name in ["pcd1.pcd", "pcd2.pcd", "pcd3.pcd", "plastic_mug2.pcd"] {
        let path = haf(name);
        let c = read_cloud(&path).unwrap();
        let points: usize = header_value(&path, "POINTS").parse().unwrap();
        let width: usize = header_value(&path, "WIDTH").parse().unwrap();
        let height: usize = header_value(&path, "HEIGHT").parse().unwrap();
        assert_eq!(c.len(), points, "{name}");
        assert!(c.len() > 1000, "{name}");
        if height > 1 {
            assert_eq!((c.width, c.height), (width, height), "{name}");
        } else {
            assert_eq!((c.width, c.height), (points, 1), "{name}");
        }
        assert!(
            c.points.iter().all(|p| p.coords.iter().all(|v| v.is_finite())),
            "{name}"
        );
        // Single objects a few centimetres to a few decimetres across.
        let (lo, hi) = bounds(&c);
        let extent = (hi - lo).norm();
        assert!((0.02..1.0).contains(&extent), "{name}: extent {extent}");
    }
    // The first point of pcd1.pcd, as written in the file.
    let c = read_cloud(&haf("pcd1.pcd")).unwrap();
    let first = Point3::new(
        f64::from(-0.002637088f32),
        f64::from(0.06446785f32),
        f64::from(0.2131558f32),
    );
    assert_eq!(c.points[0], first);
}

#[test]
fn real_cloud_survives_every_writer() {
    let c = read_cloud(&haf("pcd2.pcd")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (name, enc) in [
        ("a.ply", Encoding::Ascii),
        ("b.ply", Encoding::Binary),
        ("c.pcd", Encoding::Ascii),
        ("d.PCD", Encoding::Binary),
    ] {
        let path = dir.path().join(name);
        write_cloud(&path, &c, enc).unwrap();
        assert_eq!(read_cloud(&path).unwrap(), c, "{name}");
    }
}

#[test]
fn file_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.pcd");
    let e = read_cloud(&missing).unwrap_err();
    assert!(
        matches!(e, Error::Io { .. }) && e.to_string().contains("missing.pcd"),
        "{e}"
    );
    let e = read_cloud(&dir.path().join("cloud.xyz")).unwrap_err().to_string();
    assert!(e.contains("cloud.xyz") && e.contains("file extension"), "{e}");
    let c = PointCloud::from_points(vec![Point3::origin()]);
    let e = write_cloud(&dir.path().join("out.obj"), &c, Encoding::Ascii)
        .unwrap_err()
        .to_string();
    assert!(e.contains("out.obj"), "{e}");
    assert!(!dir.path().join("out.obj").exists());

    let mut bad = c.clone();
    bad.colors = Some(vec![]);
    let e = write_cloud(&dir.path().join("bad.ply"), &bad, Encoding::Binary)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.ply") && e.contains("colors"), "{e}");
    assert!(!dir.path().join("bad.ply").exists());

    let nan = dir.path().join("nan.pcd");
    std::fs::write(
        &nan,
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\n\
         VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n0 0 0\n1 nan 1\n2 2 inf\n",
    )
    .unwrap();
    let e = read_cloud(&nan).unwrap_err().to_string();
    assert!(e.contains("nan.pcd") && e.contains("point 1"), "{e}");
    let c = read_cloud_with(
        &nan,
        &ReadOptions {
            drop_non_finite: true,
        },
    )
    .unwrap();
    assert_eq!(c.points, vec![Point3::origin()]);
}

#[test]
fn format_follows_the_extension() {
    assert_eq!(
        CloudFormat::from_path(Path::new("x/y.Ply")).unwrap().extension(),
        "ply"
    );
    let dir = tempfile::tempdir().unwrap();
    let c = PointCloud::from_points(vec![Point3::new(1.0, 2.0, 3.0)]);
    write_cloud(&dir.path().join("c.ply"), &c, Encoding::Ascii).unwrap();
    write_cloud(&dir.path().join("c.pcd"), &c, Encoding::Ascii).unwrap();
    assert!(
        std::fs::read(dir.path().join("c.ply"))
            .unwrap()
            .starts_with(b"ply\nformat ascii 1.0\n")
    );
    assert!(
        std::fs::read(dir.path().join("c.pcd"))
            .unwrap()
            .starts_with(b"# .PCD v0.7")
    );
}

// ---------------------------------------------------------------- round trips and damaged files

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x10_c10d),
        ..ProptestConfig::default()
    }
}

/// A coordinate: ordinary metres, tiny values, or any finite f32 (extreme magnitudes, subnormals).
fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..10.0,
        1 => -1e-6f64..1e-6,
        1 => (prop::num::f32::NORMAL | prop::num::f32::SUBNORMAL | prop::num::f32::ZERO).prop_map(f64::from),
    ]
}

/// Random clouds: 0..=40 points, organised or not, with or without colour, normals and viewpoint.
fn clouds() -> impl Strategy<Value = PointCloud> {
    (
        0usize..=8,
        1usize..=5,
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_flat_map(|(w, h, organised, colour, normal, vp)| {
            let n = w * h;
            (
                prop::collection::vec((coord(), coord(), coord()), n),
                prop::collection::vec(any::<[u8; 3]>(), n),
                prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), n),
                (-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0),
                Just((w, h, organised, colour, normal, vp)),
            )
        })
        .prop_map(|(pts, cols, nors, v, (w, h, organised, colour, normal, vp))| {
            let mut c =
                PointCloud::from_points(pts.into_iter().map(|(x, y, z)| Point3::new(x, y, z)).collect());
            if organised && h > 1 {
                (c.width, c.height) = (w, h);
            }
            c.colors = colour.then_some(cols);
            c.normals = normal.then(|| nors.into_iter().map(|(x, y, z)| Vector3::new(x, y, z)).collect());
            c.viewpoint = vp.then(|| Point3::new(v.0, v.1, v.2));
            c
        })
}

/// What a file keeps of `c`: f32 coordinates and normals; PLY loses organisation and viewpoint.
fn as_stored(c: &PointCloud, format: CloudFormat) -> PointCloud {
    let r = |v: f64| f64::from(v as f32);
    let mut e = c.clone();
    e.points = c.points.iter().map(|p| p.map(r)).collect();
    e.normals = c.normals.as_ref().map(|v| v.iter().map(|n| n.map(r)).collect());
    if format == CloudFormat::Ply {
        (e.width, e.height, e.viewpoint) = (c.points.len(), 1, None);
    }
    if e.viewpoint == Some(Point3::origin()) {
        e.viewpoint = None; // written as PCL's default VIEWPOINT, which means unknown
    }
    e
}

fn write(c: &PointCloud, format: CloudFormat, enc: Encoding) -> Vec<u8> {
    let mut out = Vec::new();
    match format {
        CloudFormat::Ply => write_ply(&mut out, c, enc).unwrap(),
        CloudFormat::Pcd => write_pcd(&mut out, c, enc).unwrap(),
    }
    out
}

fn parse(bytes: &[u8], format: CloudFormat) -> Result<PointCloud> {
    let path = Path::new("mem");
    match format {
        CloudFormat::Ply => parse_ply(bytes, path),
        CloudFormat::Pcd => parse_pcd(bytes, path),
    }
}

/// Turns a `DATA binary` PCD written by graspsim into `DATA binary_compressed`: fields transposed to
/// structure of arrays, then LZF with literal runs and, for repeated bytes, back-references.
fn compress_pcd(binary: &[u8]) -> Vec<u8> {
    let at = binary.windows(12).position(|w| w == b"DATA binary\n").unwrap();
    let head = String::from_utf8(binary[..at].to_vec()).unwrap();
    let sizes: Vec<usize> = head
        .lines()
        .find_map(|l| l.strip_prefix("SIZE "))
        .unwrap()
        .split(' ')
        .map(|s| s.parse().unwrap())
        .collect();
    let data = &binary[at + 12..];
    let stride: usize = sizes.iter().sum();
    let n = data.len() / stride;
    let mut soa = Vec::with_capacity(data.len());
    let mut off = 0;
    for s in &sizes {
        for i in 0..n {
            soa.extend_from_slice(&data[i * stride + off..i * stride + off + s]);
        }
        off += s;
    }
    let lzf = lzf_simple(&soa);
    let mut out = binary[..at].to_vec();
    out.extend_from_slice(b"DATA binary_compressed\n");
    out.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
    out.extend_from_slice(&(soa.len() as u32).to_le_bytes());
    out.extend_from_slice(&lzf);
    out
}

/// A small LZF encoder: runs of 4 or more equal bytes become a literal byte plus an overlapping
/// back-reference (distance 1), everything else literal runs of up to 32 bytes.
fn lzf_simple(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut lit: Vec<u8> = Vec::new();
    let flush = |lit: &mut Vec<u8>, out: &mut Vec<u8>| {
        for chunk in lit.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
        lit.clear();
    };
    let mut i = 0;
    while i < data.len() {
        let run = data[i..].iter().take(265).take_while(|&&b| b == data[i]).count();
        if run >= 4 {
            lit.push(data[i]);
            flush(&mut lit, &mut out);
            let len = run - 1 - 2; // copies after the literal, minus LZF's implicit 2
            if len < 7 {
                out.extend_from_slice(&[(len as u8) << 5, 0]);
            } else {
                out.extend_from_slice(&[7 << 5, (len - 7) as u8, 0]);
            }
            i += run;
        } else {
            lit.push(data[i]);
            i += 1;
        }
    }
    flush(&mut lit, &mut out);
    out
}

proptest! {
    #![proptest_config(config(200))]

    #[test]
    fn written_clouds_read_back(c in clouds()) {
        for format in [CloudFormat::Ply, CloudFormat::Pcd] {
            let expected = as_stored(&c, format);
            for enc in [Encoding::Ascii, Encoding::Binary] {
                let bytes = write(&c, format, enc);
                let back = parse(&bytes, format).unwrap();
                prop_assert_eq!(&back, &expected, "{:?} {:?}", format, enc);
            }
        }
        let binary = write(&c, CloudFormat::Pcd, Encoding::Binary);
        let back = parse_pcd(&compress_pcd(&binary), Path::new("mem")).unwrap();
        prop_assert_eq!(back, as_stored(&c, CloudFormat::Pcd), "binary_compressed");
    }
}

/// Valid files of every kind for the damage test.
fn sample_files() -> Vec<(CloudFormat, Vec<u8>)> {
    let mut c = PointCloud::from_points(
        (0..6)
            .map(|i| Point3::new(f64::from(i) * 0.1, 0.5 - f64::from(i), 0.25))
            .collect(),
    );
    c.colors = Some((0..6).map(|i| [i * 40, 255 - i, 7]).collect());
    c.normals = Some(vec![Vector3::z(); 6]);
    (c.width, c.height) = (3, 2);
    c.viewpoint = Some(Point3::new(0.0, 0.0, 1.5));
    let mut out = Vec::new();
    for format in [CloudFormat::Ply, CloudFormat::Pcd] {
        for enc in [Encoding::Ascii, Encoding::Binary] {
            out.push((format, write(&c, format, enc)));
        }
    }
    out.push((
        CloudFormat::Pcd,
        compress_pcd(&write(&c, CloudFormat::Pcd, Encoding::Binary)),
    ));
    out
}

/// A parse result that is `Ok` must be a consistent cloud with finite points.
fn check_result(r: &Result<PointCloud>) -> std::result::Result<(), TestCaseError> {
    if let Ok(c) = r {
        let n = c.points.len();
        prop_assert!(c.colors.as_ref().is_none_or(|v| v.len() == n));
        prop_assert!(c.normals.as_ref().is_none_or(|v| v.len() == n));
        prop_assert_eq!(c.width * c.height, n);
        prop_assert!(c.points.iter().all(|p| p.coords.iter().all(|v| v.is_finite())));
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn damaged_files_never_panic(
        which in 0usize..5,
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        digit_edits in prop::collection::vec((any::<prop::sample::Index>(), b'0'..=b'9'), 0..3),
        cut in prop::option::of(any::<prop::sample::Index>()),
    ) {
        let (format, mut bytes) = sample_files().swap_remove(which);
        for (at, b) in edits {
            let i = at.index(bytes.len());
            bytes[i] = b;
        }
        // Digits in the header change declared counts and sizes.
        let digits: Vec<usize> = (0..bytes.len().min(400)).filter(|&i| bytes[i].is_ascii_digit()).collect();
        for (at, d) in digit_edits {
            if !digits.is_empty() {
                bytes[digits[at.index(digits.len())]] = d;
            }
        }
        if let Some(at) = cut {
            bytes.truncate(at.index(bytes.len()));
        }
        check_result(&parse(&bytes, format))?;
        let other = if format == CloudFormat::Ply { CloudFormat::Pcd } else { CloudFormat::Ply };
        check_result(&parse(&bytes, other))?;
    }
}

#[test]
fn every_truncation_of_every_sample_is_an_error() {
    for (format, bytes) in sample_files() {
        let full = parse(&bytes, format).unwrap();
        assert_eq!(full.len(), 6);
        for cut in 0..bytes.len() {
            let r = parse(&bytes[..cut], format);
            // Cutting only the final newline of a text file leaves a complete file.
            let complete_text = cut == bytes.len() - 1 && bytes[cut] == b'\n';
            if complete_text {
                assert_eq!(r.unwrap(), full);
            } else {
                assert!(
                    r.is_err(),
                    "{format:?} cut at {cut} of {} read as {:?}",
                    bytes.len(),
                    r
                );
            }
        }
    }
}
