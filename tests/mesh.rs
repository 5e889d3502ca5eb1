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
    let mut t = String::from("solid cyl\n");
    for tri in cylinder_triangles(d, h, n, lift) {
        t.push_str("facet normal 0 0 0\nouter loop\n");
        for v in tri {
            let _ = writeln!(t, "vertex {} {} {}", v[0], v[1], v[2]);
        }
        t.push_str("endloop\nendfacet\n");
    }
    t.push_str("endsolid cyl\n");
    t
}

/// Triangles as a PLY mesh in `format` (`ascii`, `binary_little_endian`, `binary_big_endian`):
/// three float vertices per triangle (the checks weld them), one `vertex_indices` list each.
fn ply_mesh(tris: &[[[f64; 3]; 3]], format: &str) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat {format} 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        3 * tris.len(),
        tris.len()
    )
    .into_bytes();
    let big = format == "binary_big_endian";
    for v in tris.iter().flatten() {
        if format == "ascii" {
            b.extend(format!("{} {} {}\n", v[0] as f32, v[1] as f32, v[2] as f32).bytes());
        } else {
            for c in v {
                let c = *c as f32;
                b.extend(if big { c.to_be_bytes() } else { c.to_le_bytes() });
            }
        }
    }
    for i in 0..tris.len() as u32 {
        if format == "ascii" {
            b.extend(format!("3 {} {} {}\n", 3 * i, 3 * i + 1, 3 * i + 2).bytes());
        } else {
            b.push(3);
            for k in 0..3 {
                let k = 3 * i + k;
                b.extend(if big { k.to_be_bytes() } else { k.to_le_bytes() });
            }
        }
    }
    b
}

/// The triangles of [`box_obj`].
fn box_triangles(s: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let text = box_obj(s);
    let v: Vec<[f64; 3]> = text
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let c: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [c[0], c[1], c[2]]
        })
        .collect();
    text.lines()
        .filter_map(|l| l.strip_prefix("f "))
        .map(|l| {
            let i: Vec<usize> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [v[i[0] - 1], v[i[1] - 1], v[i[2] - 1]]
        })
        .collect()
}

/// A closed cylinder's outward triangles (diameter `d`, height `h`, `n` sides, bottom at `lift`).
fn cylinder_triangles(d: f64, h: f64, n: usize, lift: f64) -> Vec<[[f64; 3]; 3]> {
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
    tris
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

/// PLY meshes (the three encodings) of the box and the cylinder give the primitives' optimal
/// grasp and judge range as the OBJ and STL meshes do.
#[test]
fn ply_meshes_of_the_primitives_reproduce_their_judge_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let models = Models::load_default().unwrap();
    for format in ["ascii", "binary_little_endian", "binary_big_endian"] {
        for (file, primitive, tris) in [
            ("dextro.toml", "Dextro", box_triangles([0.062, 0.024, 0.088])),
            ("cappy.toml", "Cappy", cylinder_triangles(0.066, 0.165, 64, 0.5)),
        ] {
            let mesh_name = format!("{primitive}_{format}.ply");
            std::fs::write(dir.path().join(&mesh_name), ply_mesh(&tris, format)).unwrap();
            let path = dir.path().join(format!("{primitive}_{format}.toml"));
            let shape = format!("[shape]\nkind = \"mesh\"\nfile = \"{mesh_name}\"\n");
            std::fs::write(&path, with_shape(file, &shape)).unwrap();
            let mesh = ObjectSpec::load(&path).unwrap_or_else(|e| panic!("{format}: {e}"));
            assert_same_rule(models.library.get(primitive).unwrap(), &mesh);
            let g = mesh.shape.mesh().unwrap();
            assert_eq!(g.solid.1.len(), tris.len(), "{format}: every triangle kept");
        }
    }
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
    let e = load_error("model.3ds", b"3ds\n", &[]);
    assert!(e.contains("model.3ds") && e.contains(".obj, .stl or .ply"), "{e}");
}

/// The cases of issue 24's "bad meshes" for STL and PLY, each an error naming the file: empty, a
/// NaN vertex, a face naming a missing vertex (PLY; an STL has no indices, so a truncated one
/// stands in), a 2 GB file (refused by its size before it is read: a sparse file). Textures are
/// OBJ's only (an STL or PLY names none); the OBJ cases are `bad_meshes_are_errors_naming_the_file`.
#[test]
fn bad_stl_and_ply_meshes_are_errors_naming_the_file() {
    // Dextro's box, so the good files load with dextro.toml's judge range.
    let tris = box_triangles([0.062, 0.024, 0.088]);
    let stl_good = {
        let mut t = String::from("solid b\n");
        for tri in &tris {
            t.push_str("facet normal 0 0 0\nouter loop\n");
            for v in tri {
                let _ = writeln!(t, "vertex {} {} {}", v[0], v[1], v[2]);
            }
            t.push_str("endloop\nendfacet\n");
        }
        t + "endsolid b\n"
    };
    let ply_good = String::from_utf8(ply_mesh(&tris, "ascii")).unwrap();
    let stl_nan = stl_good.replacen("vertex -0.031 -0.012 0", "vertex -0.031 nan 0", 1);
    assert_ne!(stl_nan, stl_good);
    let ply_nan = ply_good.replacen("-0.031 -0.012 0\n", "-0.031 nan 0\n", 1);
    assert_ne!(ply_nan, ply_good);
    let ply_missing = ply_good.replacen("3 0 1 2\n", "3 0 1 99\n", 1);
    assert_ne!(ply_missing, ply_good);
    let mut stl_truncated = vec![0u8; 80];
    stl_truncated.extend(100u32.to_le_bytes());
    stl_truncated.extend([0u8; 50]);
    for (file, bytes, want) in [
        ("empty.stl", Vec::new(), "STL"),
        ("empty.ply", Vec::new(), "header line 1"),
        ("nan.stl", stl_nan.into_bytes(), "finite"),
        ("nan.ply", ply_nan.into_bytes(), "finite"),
        ("missing.ply", ply_missing.into_bytes(), "found 99"),
        ("truncated.stl", stl_truncated, "STL"),
    ] {
        let e = load_error(file, &bytes, &[]);
        assert!(e.contains(file) && e.contains(want), "{file}: {e}");
    }
    // A good STL and PLY load (the cases above fail for their one defect).
    assert!(load_ok("good.stl", stl_good.as_bytes()));
    assert!(load_ok("good.ply", ply_good.as_bytes()));
    for file in ["huge.obj", "huge.stl", "huge.ply"] {
        let e = load_error_with(file, |path| {
            std::fs::File::create(path)
                .unwrap()
                .set_len(2_000_000_000)
                .unwrap();
        });
        assert!(
            e.contains(file) && e.contains("file size") && e.contains("at most 268435456 bytes"),
            "{file}: {e}"
        );
    }
}

/// Whether an object file whose mesh is `mesh` (written as `file`) loads.
fn load_ok(file: &str, mesh: &[u8]) -> bool {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(file), mesh).unwrap();
    let path = dir.path().join("obj.toml");
    let shape = format!("[shape]\nkind = \"mesh\"\nfile = \"{file}\"\n");
    std::fs::write(&path, with_shape("dextro.toml", &shape)).unwrap();
    ObjectSpec::load(&path)
        .map_err(|e| eprintln!("{file}: {e}"))
        .is_ok()
}

/// The error of loading an object file whose mesh `file` is made by `make` (given its path).
fn load_error_with(file: &str, make: impl Fn(&Path)) -> String {
    let dir = tempfile::tempdir().unwrap();
    make(&dir.path().join(file));
    let path = dir.path().join("obj.toml");
    let shape = format!("[shape]\nkind = \"mesh\"\nfile = \"{file}\"\n");
    std::fs::write(&path, with_shape("dextro.toml", &shape)).unwrap();
    ObjectSpec::load(&path).map(|_| ()).unwrap_err().to_string()
}

/// A models folder whose only object is `object` with mesh `mesh` beside it, for the CLI.
fn models_with(dir: &Path, mesh_name: &str, mesh: &[u8]) -> PathBuf {
    let m = dir.join("models");
    std::fs::create_dir_all(m.join("objects")).unwrap();
    std::fs::create_dir_all(m.join("grippers")).unwrap();
    for f in [
        "world.toml",
        "grippers/ottobock_calliper.toml",
        "grippers/ottobock_calliper.urdf",
        "arm.urdf",
    ] {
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
    // A 2 GB PLY (a sparse file) under the default limits: refused by its size, exit 2.
    let sub = dir.path().join("huge");
    let m = models_with(&sub, "huge.ply", b"");
    std::fs::File::options()
        .write(true)
        .open(m.join("objects/huge.ply"))
        .unwrap()
        .set_len(2_000_000_000)
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .env_remove("GRASPSIM_MAX_INPUT_BYTES")
        .arg("--models")
        .arg(&m)
        .arg("scene")
        .arg(&scene)
        .arg("--mjcf")
        .arg(sub.join("s.xml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("huge.ply") && err.contains("268435456"), "{err}");
}

/// An object file `file` of the library with `mass_kg` replaced by `[physics] density_kg_m3`
/// and its shape by `shape`.
fn with_density(file: &str, shape: &str, density: f64) -> String {
    let text = with_shape(file, shape);
    let start = text.find("\nmass_kg").unwrap() + 1;
    let end = start + text[start..].find('\n').unwrap();
    format!(
        "{}{}\n[physics]\ndensity_kg_m3 = {density}\n",
        &text[..start],
        &text[end + 1..]
    )
}

/// The compiled body of the object `spec` standing alone: (mass, principal inertia sorted).
fn body_mass_inertia(spec: ObjectSpec, dir: &Path) -> (f64, [f64; 3]) {
    let mut models = Models::load_default().unwrap();
    models.mesh_cache = Some(dir.join("cache"));
    let name = spec.name.clone();
    models.library.objects.insert(name.clone(), spec);
    let scene = dir.join("alone.toml");
    std::fs::write(
        &scene,
        format!("name = \"alone\"\n[[objects]]\nname = \"{name}\"\nx_m = 0.0\ny_m = 0.0\nyaw_deg = 0.0\n"),
    )
    .unwrap();
    let scene = graspsim::world::Scene::load(&scene, &models.library, &models.world).unwrap();
    let compiled = models.compile(&scene).unwrap();
    let m = &compiled.model;
    let id = m
        .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, &format!("obj_{name}"))
        .unwrap();
    let i = m.body_inertia()[id];
    let mut i = [i[0], i[1], i[2]];
    i.sort_by(f64::total_cmp);
    (m.body_mass()[id], i)
}

/// `[physics] density_kg_m3` instead of `mass_kg`: the mass is the density times the volume
/// (parry's mass properties of the mesh), and the compiled body's mass and inertia are a solid
/// box's and cylinder's, analytically, for the primitives and for their meshes.
#[test]
fn density_gives_the_analytic_mass_and_inertia_of_a_box_and_a_cylinder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("box.obj"), box_obj([0.062, 0.024, 0.088])).unwrap();
    std::fs::write(dir.path().join("cyl.stl"), cylinder_stl(0.066, 0.165, 256, 0.0)).unwrap();
    let rho = 400.0;
    let (a, b, c) = (0.062, 0.024, 0.088);
    let box_m = rho * a * b * c;
    let box_i = {
        let mut i = [
            box_m * (b * b + c * c) / 12.0,
            box_m * (a * a + c * c) / 12.0,
            box_m * (a * a + b * b) / 12.0,
        ];
        i.sort_by(f64::total_cmp);
        i
    };
    let (r, h) = (0.033, 0.165);
    let cyl_m = rho * std::f64::consts::PI * r * r * h;
    let cyl_i = {
        let side = cyl_m * (3.0 * r * r + h * h) / 12.0;
        let mut i = [side, side, cyl_m * r * r / 2.0];
        i.sort_by(f64::total_cmp);
        i
    };
    // A 256-gon holds 1 - sin(2π/256) / (2π/256) = 0.01 % less area than its circle.
    for (file, shape, mass, inertia, tol) in [
        // MuJoCo computes a mesh's inertia from its parts' float32 vertices.
        (
            "dextro.toml",
            "[shape]\nkind = \"mesh\"\nfile = \"box.obj\"\n",
            box_m,
            box_i,
            1e-4,
        ),
        (
            "dextro.toml",
            "[shape]\nkind = \"box\"\nsize_m = [0.062, 0.024, 0.088]\n",
            box_m,
            box_i,
            1e-9,
        ),
        (
            "cappy.toml",
            "[shape]\nkind = \"mesh\"\nfile = \"cyl.stl\"\n",
            cyl_m,
            cyl_i,
            1e-3,
        ),
        (
            "cappy.toml",
            "[shape]\nkind = \"cylinder\"\ndiameter_m = 0.066\nheight_m = 0.165\n",
            cyl_m,
            cyl_i,
            1e-9,
        ),
    ] {
        let path = dir.path().join(format!("d_{file}"));
        std::fs::write(&path, with_density(file, shape, rho)).unwrap();
        let spec = ObjectSpec::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(spec.mass_kg.is_none());
        assert!(
            (spec.mass_kg() - mass).abs() <= tol * mass,
            "{shape}: {} vs {mass}",
            spec.mass_kg()
        );
        let (m, i) = body_mass_inertia(spec, dir.path());
        // The MJCF writes a primitive's mass in whole milligrams ({:.6} kg).
        assert!(
            (m - mass).abs() <= tol * mass + 5e-7,
            "{shape}: body mass {m} vs {mass}"
        );
        for k in 0..3 {
            // The inertia MuJoCo derives from the body's mass as written.
            let want = inertia[k] * m / mass;
            assert!(
                (i[k] - want).abs() <= 2.0 * tol * want + 1e-12,
                "{shape}: inertia {i:?} vs {inertia:?} (times {m} / {mass})"
            );
        }
    }
}

/// Exactly one of `mass_kg` and `[physics] density_kg_m3`: both, neither, or a density out of
/// range is an error naming the file and the fields.
#[test]
fn mass_and_density_exactly_one_of_them() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(models_dir().join("objects/dextro.toml")).unwrap();
    let both = format!("{base}\n[physics]\ndensity_kg_m3 = 400\n");
    let start = base.find("\nmass_kg").unwrap() + 1;
    let end = start + base[start..].find('\n').unwrap();
    let neither = format!("{}{}", &base[..start], &base[end + 1..]);
    let too_dense = format!("{neither}\n[physics]\ndensity_kg_m3 = 1e6\n");
    let zero = format!("{neither}\n[physics]\ndensity_kg_m3 = 0\n");
    for (name, text, want) in [
        ("both.toml", both, "found both"),
        ("neither.toml", neither, "found neither"),
        ("dense.toml", too_dense, "physics.density_kg_m3"),
        ("zero.toml", zero, "found 0"),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let e = ObjectSpec::load(&path).unwrap_err().to_string();
        assert!(
            e.contains(name) && e.contains(want) && e.contains("density_kg_m3"),
            "{name}: {e}"
        );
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

/// A mesh's MJCF text is written once per loaded mesh and reused: the same scene's MJCF written
/// again, and from freshly loaded models with the parts from the disk cache, is the same text.
#[test]
fn a_mesh_scenes_mjcf_is_the_same_reused_and_from_the_cache() {
    let cache = tempfile::tempdir().unwrap();
    let path = root().join("scenes/ycb/alone_5.toml");
    let mjcf = || {
        let mut models = Models::load_default().unwrap();
        models.mesh_cache = Some(cache.path().to_path_buf());
        let scene = graspsim::world::Scene::load(&path, &models.library, &models.world).unwrap();
        let first = models.scene_mjcf(&scene).unwrap();
        let again = models.scene_mjcf(&scene).unwrap();
        assert_eq!(first.xml, again.xml);
        assert_eq!(first.assets, again.assets);
        first
    };
    let (cold, warm) = (mjcf(), mjcf());
    assert_eq!(cold.xml, warm.xml);
    assert!(cold.xml.contains("mesh_YcbPowerDrill_visual") && cold.xml.contains("mesh_YcbPowerDrill_1"));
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
    assert_eq!(spec.mass_kg(), 0.2);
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

/// The laser's noise-free cloud of a one-object scene (the object at the origin, as placed, not
/// settled).
fn laser_cloud(spec: ObjectSpec, dir: &Path) -> graspsim::sensor::LaserScan {
    let mut models = Models::load_default().unwrap();
    models.mesh_cache = Some(dir.join("cache"));
    let name = spec.name.clone();
    models.library.objects.insert(name.clone(), spec);
    let scene = dir.join("alone.toml");
    std::fs::write(
        &scene,
        format!("name = \"alone\"\n[[objects]]\nname = \"{name}\"\nx_m = 0.0\ny_m = 0.0\nyaw_deg = 90.0\n"),
    )
    .unwrap();
    let scene = graspsim::world::Scene::load(&scene, &models.library, &models.world).unwrap();
    let compiled = models.compile(&scene).unwrap();
    let mut data = MjData::new(&compiled.model);
    data.forward();
    let settings = graspsim::sensor::SensorSettings::default();
    let mut scanner = graspsim::sensor::acquire::lab_laser(&models, &settings).unwrap();
    // Without range noise: the geometry the rays meet, which the noise would hide.
    scanner.range_noise_sigma_m = 0.0;
    scanner.range_noise_per_m = 0.0;
    graspsim::sensor::scan(
        &mut data,
        &compiled.optics,
        &scanner,
        &graspsim::sensor::RayFilter::default(),
        7,
    )
    .unwrap()
}

/// The smaller part of the mesh-swap benchmark (benches/mesh_swap.py) that the suite can afford:
/// the laser sees a box's exact mesh and a cylinder's 256-gon (at most 2.5 µm inside the circle,
/// 0.5 % of the laser's 0.5 mm range noise) as it sees the primitives: without the range noise the
/// same rays return, each at the same point within 0.1 mm but for the few that graze an edge
/// (measured: the box within 1 nm, the cylinder's median 3 µm).
#[test]
fn the_laser_sees_meshes_of_the_primitives_as_the_primitives() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("box.obj"), box_obj([0.062, 0.024, 0.088])).unwrap();
    std::fs::write(dir.path().join("cyl.stl"), cylinder_stl(0.066, 0.165, 256, 0.0)).unwrap();
    let models = Models::load_default().unwrap();
    for (file, primitive, mesh) in [
        ("dextro.toml", "Dextro", "box.obj"),
        ("cappy.toml", "Cappy", "cyl.stl"),
    ] {
        let path = dir.path().join(format!("m_{file}"));
        std::fs::write(
            &path,
            with_shape(file, &format!("[shape]\nkind = \"mesh\"\nfile = \"{mesh}\"\n")),
        )
        .unwrap();
        let as_mesh = laser_cloud(ObjectSpec::load(&path).unwrap(), dir.path());
        let as_primitive = laser_cloud(models.library.get(primitive).unwrap().clone(), dir.path());
        let by_ray: std::collections::HashMap<_, _> = as_primitive
            .ray_index
            .iter()
            .zip(&as_primitive.cloud.points)
            .collect();
        let (mut common, mut near) = (0usize, 0usize);
        for (r, p) in as_mesh.ray_index.iter().zip(&as_mesh.cloud.points) {
            if let Some(q) = by_ray.get(r) {
                common += 1;
                near += usize::from((p - *q).norm() < 1e-4);
            }
        }
        let (a, b) = (as_primitive.cloud.len(), as_mesh.cloud.len());
        assert!(a > 1000, "{primitive}: {a} returns");
        assert!(
            common as f64 >= 0.99 * a.max(b) as f64,
            "{primitive}: {common} common of {a} / {b}"
        );
        assert!(
            near as f64 >= 0.99 * common as f64,
            "{primitive}: {near} of {common} within 0.1 mm"
        );
    }
}
