//! Mesh objects (issue 24): the judge rule on meshes of the primitives, the checks of bad meshes
//! (library errors and the CLI's exit 2), the convex decomposition (deterministic, cached, and
//! needed: a probe rests in the drill's concavity only with the parts), the shipped YCB objects.
#![cfg(feature = "sim")]

mod common;

use common::root;
use graspsim::math::{Point3, Vector3};
use graspsim::world::decompose::{self, DecompositionSettings};
use graspsim::world::objects::ObjectSpec;
use graspsim::world::{Models, Shape};
use mujoco_rs::prelude::{MjData, MjModel};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

fn models_dir() -> PathBuf {
    root().join("models")
}

/// A closed box mesh (extents `s`, bottom at z = 0) as OBJ text.
fn box_obj(s: [f64; 3]) -> String {
    let mut t = String::new();
    for i in 0..8 {
        let x = if i & 1 == 0 { -s[0] / 2.0 } else { s[0] / 2.0 };
        let y = if i & 2 == 0 { -s[1] / 2.0 } else { s[1] / 2.0 };
        let z = if i & 4 == 0 { 0.0 } else { s[2] };
        let _ = writeln!(t, "v {x} {y} {z}");
    }
    for f in [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ] {
        let _ = writeln!(t, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    t
}

/// A closed cylinder (diameter `d`, height `h`, `n` sides) as ASCII STL, lifted by `lift` so the
/// placement has something to do.
fn cylinder_stl(d: f64, h: f64, n: usize, lift: f64) -> String {
    let r = d / 2.0;
    let p = |i: usize, z: f64| {
        let t = 2.0 * std::f64::consts::PI * (i % n) as f64 / n as f64;
        [r * t.cos(), r * t.sin(), z + lift]
    };
    let (c0, c1) = ([0.0, 0.0, lift], [0.0, 0.0, h + lift]);
    let mut tris = Vec::new();
    for i in 0..n {
        tris.push([p(i, 0.0), p(i + 1, 0.0), p(i + 1, h)]);
        tris.push([p(i, 0.0), p(i + 1, h), p(i, h)]);
        tris.push([c0, p(i + 1, 0.0), p(i, 0.0)]);
        tris.push([c1, p(i, h), p(i + 1, h)]);
    }
    let mut t = String::from("solid cyl\n");
    for tri in tris {
        t.push_str("facet normal 0 0 0\nouter loop\n");
        for v in tri {
            let _ = writeln!(t, "vertex {} {} {}", v[0], v[1], v[2]);
        }
        t.push_str("endloop\nendfacet\n");
    }
    t.push_str("endsolid cyl\n");
    t
}

/// The object file `name` of the shipped library with its `[shape]` replaced by `shape`.
fn with_shape(name: &str, shape: &str) -> String {
    let text = std::fs::read_to_string(models_dir().join("objects").join(name)).unwrap();
    let start = text.find("[shape]").unwrap();
    let end = start + text[start..].find("\n[contact]").unwrap();
    format!("{}{shape}\n{}", &text[..start], &text[end..])
}

fn assert_same_rule(primitive: &ObjectSpec, mesh: &ObjectSpec) {
    let (a, b) = (primitive.optimal_grasp_local(), mesh.optimal_grasp_local());
    assert!(
        (a.centre - b.centre).norm() < 1e-3,
        "{:?} vs {:?}",
        a.centre,
        b.centre
    );
    assert!(
        (a.width_m - b.width_m).abs() < 1e-3,
        "{} vs {}",
        a.width_m,
        b.width_m
    );
    match (a.axis, b.axis) {
        (None, None) => {}
        (Some(x), Some(y)) => assert!(x.dot(&y).abs() > 1f64.to_radians().cos(), "{x:?} vs {y:?}"),
        other => panic!("axis kinds differ: {other:?}"),
    }
    let ((ra, fa), (rb, fb)) = (primitive.judge_range_rule(), mesh.judge_range_rule());
    assert!(
        (ra[0] - rb[0]).abs() < 1e-3 && (ra[1] - rb[1]).abs() < 1e-3,
        "{ra:?} vs {rb:?}"
    );
    assert!((fa - fb).abs() < 1e-3, "{fa} vs {fb}");
    assert!((primitive.shape.height() - mesh.shape.height()).abs() < 1e-3);
}

/// The rule of src/world/section.rs on a box and a cylinder exported as meshes gives the
/// primitives' optimal grasp and judge range within 1 mm and 1°.
#[test]
fn meshes_of_the_primitives_reproduce_their_judge_ranges() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("box.obj"), box_obj([0.062, 0.024, 0.088])).unwrap();
    std::fs::write(dir.path().join("cyl.stl"), cylinder_stl(0.066, 0.165, 64, 0.5)).unwrap();
    for (file, primitive, shape) in [
        (
            "dextro.toml",
            "Dextro",
            "[shape]\nkind = \"mesh\"\nfile = \"box.obj\"\n",
        ),
        (
            "cappy.toml",
            "Cappy",
            "[shape]\nkind = \"mesh\"\nfile = \"cyl.stl\"\n",
        ),
    ] {
        let path = dir.path().join(file);
        std::fs::write(&path, with_shape(file, shape)).unwrap();
        let mesh = ObjectSpec::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let models = Models::load_default().unwrap();
        let prim = models.library.get(primitive).unwrap();
        assert_same_rule(prim, &mesh);
        assert!(matches!(mesh.shape, Shape::Mesh { .. }));
    }
    // A box turned on its side in the file (y up) and in millimetres: the same object.
    let mm: String = box_obj([62.0, 88.0, 24.0]);
    let mm = mm
        .lines()
        .map(|l| match l.strip_prefix("v ") {
            Some(v) => {
                let c: Vec<f64> = v.split(' ').map(|x| x.parse().unwrap()).collect();
                format!("v {} {} {}", c[0], c[1] - 44.0, -c[2] + 12.0)
            }
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.path().join("box_mm.obj"), mm).unwrap();
    let path = dir.path().join("dextro_mm.toml");
    std::fs::write(
        &path,
        with_shape(
            "dextro.toml",
            "[shape]\nkind = \"mesh\"\nfile = \"box_mm.obj\"\nscale = 0.001\nup = \"y\"\n",
        ),
    )
    .unwrap();
    let mesh = ObjectSpec::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let models = Models::load_default().unwrap();
    assert_same_rule(models.library.get("Dextro").unwrap(), &mesh);
}

/// The error of loading an object file whose mesh is `mesh` (written as `file`), with `extra`
/// files beside it.
fn load_error(file: &str, mesh: &[u8], extra: &[(&str, &[u8])]) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(file), mesh).unwrap();
    for (name, bytes) in extra {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let path = dir.path().join("obj.toml");
    std::fs::write(
        &path,
        with_shape(
            "dextro.toml",
            &format!("[shape]\nkind = \"mesh\"\nfile = \"{file}\"\n"),
        ),
    )
    .unwrap();
    ObjectSpec::load(&path).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn bad_meshes_are_errors_naming_the_file() {
    let good = box_obj([0.05, 0.05, 0.05]);
    let e = load_error("empty.obj", b"", &[]);
    assert!(
        e.contains("empty.obj") && e.contains("closed triangle mesh"),
        "{e}"
    );
    let nan = good.replacen("v -0.025 -0.025 0", "v -0.025 NaN 0", 1);
    let e = load_error("nan.obj", nan.as_bytes(), &[]);
    assert!(e.contains("nan.obj") && e.contains("finite"), "{e}");
    let missing = format!("{good}f 1 2 99\n");
    let e = load_error("missing.obj", missing.as_bytes(), &[]);
    assert!(e.contains("missing.obj"), "{e}");
    let open: String = good
        .lines()
        .filter(|l| *l != "f 4 8 6")
        .map(|l| format!("{l}\n"))
        .collect();
    let e = load_error("open.obj", open.as_bytes(), &[]);
    assert!(e.contains("open.obj") && e.contains("closed surface"), "{e}");
    let stl = load_error("junk.stl", b"solid x\nfacet nonsense\n", &[]);
    assert!(stl.contains("junk.stl"), "{stl}");
    // A texture that is not an image, and one that is missing.
    let textured = format!("mtllib t.mtl\nusemtl t\n{}vt 0 0\n", good.replace("f ", "f_"))
        .lines()
        .map(|l| match l.strip_prefix("f_") {
            Some(f) => format!(
                "f {}\n",
                f.split(' ')
                    .map(|i| format!("{i}/1"))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            None => format!("{l}\n"),
        })
        .collect::<String>();
    let mtl: &[u8] = b"newmtl t\nmap_Kd t.png\n";
    let e = load_error(
        "tex.obj",
        textured.as_bytes(),
        &[("t.mtl", mtl), ("t.png", b"not a png")],
    );
    assert!(e.contains("t.png") && e.contains("PNG"), "{e}");
    let e = load_error("tex.obj", textured.as_bytes(), &[("t.mtl", mtl)]);
    assert!(e.contains("t.png"), "{e}");
    let e = load_error("tex.obj", textured.as_bytes(), &[]);
    assert!(e.contains("t.mtl"), "{e}");
    let e = load_error("model.ply", b"ply\n", &[]);
    assert!(e.contains("model.ply") && e.contains(".obj or .stl"), "{e}");
}

/// A models folder whose only object is `object` with mesh `mesh` beside it, for the CLI.
fn models_with(dir: &Path, mesh_name: &str, mesh: &[u8]) -> PathBuf {
    let m = dir.join("models");
    std::fs::create_dir_all(m.join("objects")).unwrap();
    for f in ["world.toml", "gripper.toml", "arm.urdf"] {
        std::fs::copy(models_dir().join(f), m.join(f)).unwrap();
    }
    std::fs::write(m.join("objects").join(mesh_name), mesh).unwrap();
    std::fs::write(
        m.join("objects/dextro.toml"),
        with_shape(
            "dextro.toml",
            &format!("[shape]\nkind = \"mesh\"\nfile = \"{mesh_name}\"\n"),
        ),
    )
    .unwrap();
    m
}

/// The CLI exits 2 naming the mesh file, for a NaN vertex and for a file over the size limit
/// (the limit lowered through GRASPSIM_MAX_INPUT_BYTES rather than writing 2 GB).
#[test]
fn the_cli_exits_2_naming_a_bad_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let good = box_obj([0.05, 0.05, 0.05]);
    let scene = root().join("scenes/paper/s01.toml");
    for (name, bytes, limit) in [
        (
            "nan.obj",
            good.replacen("v -0.025 -0.025 0", "v -0.025 nan 0", 1),
            None,
        ),
        ("huge.obj", good.clone(), Some("200")),
    ] {
        let sub = dir.path().join(name);
        let m = models_with(&sub, name, bytes.as_bytes());
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_graspsim"));
        cmd.arg("--models")
            .arg(&m)
            .arg("scene")
            .arg(&scene)
            .arg("--mjcf")
            .arg(sub.join("s.xml"));
        if let Some(l) = limit {
            cmd.env("GRASPSIM_MAX_INPUT_BYTES", l);
        }
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(name), "{name}: {err}");
    }
}

fn shipped(name: &str) -> (Models, ObjectSpec) {
    let models = Models::load_default().unwrap();
    let spec = models.library.get(name).unwrap().clone();
    (models, spec)
}

/// A digest of parts, bit for bit.
fn digest(parts: &[Vec<Point3>]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for p in parts {
        p.len().hash(&mut h);
        for q in p {
            for c in q.coords.iter() {
                c.to_bits().hash(&mut h);
            }
        }
    }
    h.finish()
}

/// The same parts from two threads at once and in sequence, and from the disk cache, bit for bit.
#[test]
fn decomposition_is_deterministic_and_cached() {
    let (_, spec) = shipped("YcbMustardBottle");
    let mesh = spec.shape.mesh().unwrap();
    let settings = DecompositionSettings::default();
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| decompose::decompose(mesh, &settings));
        let b = s.spawn(|| decompose::decompose(mesh, &settings));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(digest(&a), digest(&b));
    assert!(
        a.len() > 1,
        "a non-convex bottle has several parts, found {}",
        a.len()
    );
    let cache = tempfile::tempdir().unwrap();
    let first = decompose::convex_parts(mesh, Some(cache.path()));
    assert_eq!(digest(&first), digest(&a));
    let file = decompose::cache_file(cache.path(), mesh, &settings);
    assert!(file.is_file(), "{}", file.display());
    // A fresh load (no parts in memory) reads them back from the cache.
    let (_, again) = shipped("YcbMustardBottle");
    let fresh = again.shape.mesh().unwrap();
    let t = std::time::Instant::now();
    let cached = decompose::convex_parts(fresh, Some(cache.path()));
    assert_eq!(digest(&cached), digest(&a));
    assert!(t.elapsed().as_secs_f64() < 5.0);
    // Nothing is written beside the mesh.
    let beside: Vec<_> = std::fs::read_dir(mesh.source.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
        .collect();
    assert!(beside.is_empty());
}

/// Ray from above at (x, y) against triangles: the highest hit's z.
fn top_hit(v: &[Point3], faces: &[[u32; 3]], x: f64, y: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    for f in faces {
        let (a, b, c) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
        // Barycentric test in the xy projection.
        let d = (b.y - c.y) * (a.x - c.x) + (c.x - b.x) * (a.y - c.y);
        if d.abs() < 1e-18 {
            continue;
        }
        let l1 = ((b.y - c.y) * (x - c.x) + (c.x - b.x) * (y - c.y)) / d;
        let l2 = ((c.y - a.y) * (x - c.x) + (a.x - c.x) * (y - c.y)) / d;
        let l3 = 1.0 - l1 - l2;
        if l1 >= 0.0 && l2 >= 0.0 && l3 >= 0.0 {
            let z = l1 * a.z + l2 * b.z + l3 * c.z;
            best = Some(best.map_or(z, |w: f64| w.max(z)));
        }
    }
    best
}

fn mesh_xml(name: &str, points: &[Point3]) -> String {
    let v: Vec<String> = points
        .iter()
        .map(|p| format!("{} {} {}", p.x, p.y, p.z))
        .collect();
    format!(r#"<mesh name="{name}" vertex="{}"/>"#, v.join(" "))
}

/// The contacts (penetrating) of a ball of radius `r` centred at `p` with the fixed drill made of
/// `parts` (each collided as its convex hull, as MuJoCo does).
fn ball_contacts(parts: &[Vec<Point3>], p: Point3, r: f64) -> usize {
    let assets: String = parts
        .iter()
        .enumerate()
        .map(|(i, q)| mesh_xml(&format!("p{i}"), q))
        .collect();
    let geoms: String = (0..parts.len())
        .map(|i| format!(r#"<geom type="mesh" mesh="p{i}"/>"#))
        .collect();
    let xml = format!(
        r#"<mujoco><asset>{assets}</asset><worldbody>{geoms}
        <body pos="{} {} {}"><freejoint/><geom type="sphere" size="{r}" mass="0.01"/></body></worldbody></mujoco>"#,
        p.x, p.y, p.z
    );
    let model = MjModel::from_xml_string(&xml).unwrap();
    let mut data = MjData::new(&model);
    data.forward();
    data.contact().iter().filter(|c| c.dist < 0.0).count()
}

/// The decomposition matters: over the drill (lying on its side) there are places where the
/// top of its convex hull lies well above its surface (between the handle and the body). A ball
/// held in that concavity, clear of the surface, touches nothing with the convex parts and is
/// deep inside the drill when the drill is collided as one convex hull (MuJoCo's default for a
/// mesh); where the drill is solid the parts do collide.
#[test]
fn a_ball_in_the_drills_concavity_touches_the_parts_only_where_the_drill_is() {
    let (models, spec) = shipped("YcbPowerDrill");
    let mesh = spec.shape.mesh().unwrap();
    let (v, f) = &mesh.solid;
    let hull_pts: Vec<parry3d_f64::math::Vector> = v
        .iter()
        .map(|p| parry3d_f64::math::Vector::new(p.x, p.y, p.z))
        .collect();
    let (hv, hf) = parry3d_f64::transformation::try_convex_hull(&hull_pts).unwrap();
    let hv: Vec<Point3> = hv.iter().map(|p| Point3::new(p.x, p.y, p.z)).collect();
    // The deepest place on a 4 mm grid where the surface stays low for the ball's width around,
    // and the highest place of the surface.
    let r = 0.003;
    let (lo, hi) = mesh.bounds();
    let (mut best, mut top) = ((0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, f64::MIN));
    let mut x = lo.x + 0.01;
    while x < hi.x - 0.01 {
        let mut y = lo.y + 0.01;
        while y < hi.y - 0.01 {
            if let (Some(surface), Some(hull)) = (top_hit(v, f, x, y), top_hit(&hv, &hf, x, y)) {
                let around = [
                    (r, 0.0),
                    (-r, 0.0),
                    (0.0, r),
                    (0.0, -r),
                    (r, r),
                    (-r, -r),
                    (r, -r),
                    (-r, r),
                ]
                .iter()
                .map(|(dx, dy)| top_hit(v, f, x + dx, y + dy).unwrap_or(f64::MAX))
                .fold(surface, f64::max);
                if hull - around > best.0 {
                    best = (hull - around, x, y, around, hull);
                }
                if surface > top.2 {
                    top = (x, y, surface);
                }
            }
            y += 0.004;
        }
        x += 0.004;
    }
    let (gap, x, y, surface, hull_top) = best;
    assert!(
        gap > 0.012,
        "the drill has a concavity deeper than 12 mm seen from above, found {gap}"
    );
    let parts = decompose::convex_parts(mesh, models.mesh_cache.as_deref());
    let ball = Point3::new(x, y, (surface + hull_top) / 2.0);
    let with_parts = ball_contacts(&parts, ball, r);
    let as_hull = ball_contacts(std::slice::from_ref(&hv), ball, r);
    assert!(
        with_parts == 0 && as_hull > 0,
        "a ball at {ball:?} (surface {surface:.4}, hull top {hull_top:.4}): {with_parts} contacts with \
         the parts, {as_hull} with the hull"
    );
    let inside = ball_contacts(&parts, Point3::new(top.0, top.1, top.2 - 0.002), r);
    assert!(inside > 0, "the parts collide where the drill is solid ({top:?})");
}

/// The shipped YCB objects state what the rules derive from their meshes: the judge range of
/// the section rule, the red albedo as the texture's mean red, the tolerance of their axis kind.
#[test]
fn shipped_mesh_objects_state_the_derived_values() {
    let models = Models::load_default().unwrap();
    let mut report = String::new();
    let mut failures = Vec::new();
    for spec in models.library.objects.values() {
        let Some(mesh) = spec.shape.mesh() else { continue };
        let g = spec.optimal_grasp_local();
        let (range, face) = spec.judge_range_rule();
        let red = mesh.texture.as_ref().map(|t| t.mean_rgb[0]).unwrap_or(f64::NAN);
        let _ = writeln!(
            report,
            "{}: height {:.6} volume {:.3e} m3 repairs {:?} centre {:.4?} axis {:?} width {:.4} range {:.6?} face {:.6} red {:.4}",
            spec.name,
            spec.shape.height(),
            mesh.volume_m3,
            mesh.repairs,
            g.centre.coords.as_slice(),
            g.axis.map(|a: Vector3| [a.x, a.y]),
            g.width_m,
            range,
            face,
            red
        );
        let stated = &spec.optimal_grasp;
        if (stated.face_half_range_m.unwrap_or(-1.0) - face).abs() > 1e-6
            || stated
                .height_range_m
                .is_none_or(|r| (r[0] - range[0]).abs() > 1e-6 || (r[1] - range[1]).abs() > 1e-6)
            || (spec.optics.red_reflectance - red).abs() > 1e-3
            || stated.centre_tol_mm != if g.axis.is_some() { 15.0 } else { 10.0 }
        {
            failures.push(spec.name.clone());
        }
    }
    println!("{report}");
    assert!(
        failures.is_empty(),
        "{failures:?} state other values than derived:\n{report}"
    );
}

/// `object import` writes a file that loads, the same bytes every time; an existing file is
/// replaced only with --force; `object show` prints the imported object and draws its picture.
#[test]
fn object_import_is_deterministic_and_show_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let m = models_with(dir.path(), "box.obj", box_obj([0.05, 0.03, 0.08]).as_bytes());
    let objects = m.join("objects");
    let graspsim = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_graspsim"))
            .env("GRASPSIM_CACHE_DIR", dir.path().join("cache"))
            .arg("--models")
            .arg(&m)
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let mesh = objects.join("box.obj");
    let mesh = mesh.to_str().unwrap();
    let (code, text) = graspsim(&["object", "import", mesh, "--name", "Brick", "--mass-kg", "0.2"]);
    assert_eq!(code, Some(0), "{text}");
    let file = objects.join("brick.toml");
    let first = std::fs::read(&file).unwrap();
    let (code, text) = graspsim(&["object", "import", mesh, "--name", "Brick", "--mass-kg", "0.2"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--force"), "{text}");
    let (code, text) = graspsim(&[
        "object",
        "import",
        mesh,
        "--name",
        "Brick",
        "--mass-kg",
        "0.2",
        "--force",
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(
        std::fs::read(&file).unwrap(),
        first,
        "the same mesh gives the same file"
    );
    let spec = ObjectSpec::load(&file).unwrap();
    assert_eq!(spec.mass_kg, 0.2);
    assert!((spec.optimal_grasp_local().width_m - 0.03).abs() < 1e-9);
    let picture = dir.path().join("brick.png");
    let (code, text) = graspsim(&["object", "show", "Brick", "--figure", picture.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("convex parts") && text.contains("opening 30.0 mm"),
        "{text}"
    );
    assert!(std::fs::metadata(&picture).unwrap().len() > 1000);
    let (code, text) = graspsim(&["object", "show", "NoSuchThing"]);
    assert_eq!(code, Some(2), "{text}");
}
