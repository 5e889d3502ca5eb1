//! `graspsim object import` (an object file from a mesh, everything derived written out) and
//! `graspsim object show` (an object's values and a picture of its mesh, parts and optimal grasp).

use anyhow::{Context, Result, bail};
use graspsim::math::Point3;
use graspsim::world::decompose;
use graspsim::world::mesh_file::{MeshUp, load_mesh};
use graspsim::world::objects::ObjectSpec;
use graspsim::world::section::section_grasp;
use graspsim::world::{Models, Shape};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The density an imported mesh's mass is derived from when `--mass-kg` is not given, kg/m³:
/// the paper's Dextro pack, 52 g in 62 × 24 × 88 mm (models/objects/dextro.toml), about 400.
/// A packaged good is mostly air; confirm the mass on a scale.
const DEFAULT_DENSITY_KG_M3: f64 = 400.0;

/// `mesh` relative to `dir` when it lies inside it, else its canonical path.
fn path_from(dir: &Path, mesh: &Path) -> PathBuf {
    let m = mesh.canonicalize().unwrap_or_else(|_| mesh.to_path_buf());
    let d = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    m.strip_prefix(&d).map(Path::to_path_buf).unwrap_or(m)
}

/// The object file text for `mesh`, everything derived (see `object import --help`).
fn import_text(
    mesh_path: &Path,
    file_field: &Path,
    name: &str,
    mass_kg: Option<f64>,
    cache: Option<&Path>,
) -> Result<String> {
    let mesh = load_mesh(mesh_path, 1.0, MeshUp::Z)?;
    let (lo, hi) = mesh.bounds();
    let size = hi - lo;
    let h = (size.z / 2.0 * 1e4).round() / 1e4;
    let g = section_grasp(&mesh.solid.0, &mesh.solid.1, h).with_context(|| {
        format!(
            "{}: the mesh has no cross-section at half its height",
            mesh_path.display()
        )
    })?;
    let parts = decompose::convex_parts(&mesh, cache);
    let mass = mass_kg.unwrap_or(mesh.volume_m3 * DEFAULT_DENSITY_KG_M3);
    let (rgb, red_note) = match &mesh.texture {
        Some(t) => (t.mean_rgb, "the texture's mean red channel (derived)"),
        None => ([0.5; 3], "no texture: a mid-grey 0.5 (an assumption)"),
    };
    let round = g.axis.is_none();
    let face = g.face_extent_m / 4.0;
    let (range_lo, range_hi) = ((h - size.z / 4.0).max(0.0), (h + size.z / 4.0).min(size.z));
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# {name}: imported from {} by `graspsim object import`.",
        file_field.display()
    );
    let _ = writeln!(
        t,
        "# Derived from the mesh (do not edit without re-deriving): size {:.1} x {:.1} x {:.1} mm,",
        size.x * 1e3,
        size.y * 1e3,
        size.z * 1e3
    );
    let _ = writeln!(
        t,
        "# enclosed volume {:.1} cm3, {} convex parts (VHACD), repairs: {} zero-area triangles dropped,",
        mesh.volume_m3 * 1e6,
        parts.len(),
        mesh.repairs.degenerate_faces_dropped
    );
    let _ = writeln!(
        t,
        "# winding reversed: {}, {} edges shared by four or more triangles.",
        mesh.repairs.winding_reversed, mesh.repairs.shared_edges
    );
    let _ = writeln!(
        t,
        "# CONFIRM: description, mass, contact and optics (marked below)."
    );
    let _ = writeln!(t, "name = \"{name}\"");
    let _ = writeln!(
        t,
        "number = 999                   # orders the report's rows; the paper's objects are 1..10"
    );
    let _ = writeln!(t, "description = \"{name}, imported mesh\"   # CONFIRM");
    let _ = writeln!(
        t,
        "mass_kg = {mass:.4}               # {}",
        if mass_kg.is_some() {
            "given (--mass-kg)".to_string()
        } else {
            format!("CONFIRM: volume x {DEFAULT_DENSITY_KG_M3} kg/m3")
        }
    );
    let _ = writeln!(
        t,
        "\n[shape]\nkind = \"mesh\"\nfile = {:?}\nscale = 1.0\nup = \"z\"",
        file_field.display().to_string()
    );
    let _ = writeln!(
        t,
        "\n[contact]                      # CONFIRM: MuJoCo's default softness, as the paper's cartons"
    );
    let _ = writeln!(
        t,
        "friction = 0.5\nsolref = [0.02, 1.0]\nsolimp = [0.9, 0.95, 0.001]"
    );
    let _ = writeln!(
        t,
        "\n[appearance]                   # rgb: the texture's mean colour (derived)"
    );
    let _ = writeln!(
        t,
        "rgb = [{:.4}, {:.4}, {:.4}]\nink_rgb = [{:.4}, {:.4}, {:.4}]",
        rgb[0], rgb[1], rgb[2], rgb[0], rgb[1], rgb[2]
    );
    let _ = writeln!(
        t,
        "texture_contrast = 0.0\ntexture_scale_mm = 5.0\nspecular = 0.1"
    );
    let _ = writeln!(t, "\n[optics]");
    let _ = writeln!(t, "red_reflectance = {:.4}         # {red_note}; CONFIRM", rgb[0]);
    let _ = writeln!(
        t,
        "specularity = 0.1              # CONFIRM (an assumption: a little gloss)"
    );
    let _ = writeln!(
        t,
        "specular_lobe_deg = 8.0        # CONFIRM\ntransparency = 0.0             # CONFIRM"
    );
    let _ = writeln!(
        t,
        "\n[optimal_grasp]                # derived: src/world/section.rs at half the height"
    );
    let _ = writeln!(
        t,
        "# centre ({:.1}, {:.1}) mm, {}, opening {:.1} mm",
        g.centre.x * 1e3,
        g.centre.y * 1e3,
        match g.axis {
            Some(a) => format!("axis ({:.3}, {:.3})", a.x, a.y),
            None => "round: any horizontal axis".into(),
        },
        g.width_m * 1e3
    );
    let _ = writeln!(t, "height_m = {h}");
    let _ = writeln!(
        t,
        "height_range_m = [{range_lo:.6}, {range_hi:.6}]\nface_half_range_m = {face:.6}"
    );
    let _ = writeln!(
        t,
        "centre_tol_mm = {}            # {}",
        if round { "10.0" } else { "15.0" },
        if round {
            "round: as the paper's cylinders"
        } else {
            "a fixed axis: as the paper's boxes"
        }
    );
    let _ = writeln!(t, "axis_tol_deg = 15.0");
    Ok(t)
}

/// `graspsim object import`: writes `out/<name in lower case>.toml`; an existing file only with `force`.
pub fn object_import(mesh: &Path, name: &str, mass_kg: Option<f64>, out: &Path, force: bool) -> Result<()> {
    let target = out.join(format!("{}.toml", name.to_ascii_lowercase()));
    if target.exists() && !force {
        bail!(
            "{}: the object file exists; pass --force to replace it",
            target.display()
        );
    }
    if let Some(m) = mass_kg
        && !(m.is_finite() && m > 0.0)
    {
        bail!("--mass-kg: expected a mass above 0 kg, found {m}");
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let field = path_from(out, mesh);
    let text = import_text(
        mesh,
        &field,
        name,
        mass_kg,
        decompose::default_cache_dir().as_deref(),
    )?;
    // The written file must load as it stands.
    ObjectSpec::from_toml_str(&target, &text)?;
    std::fs::write(&target, &text).with_context(|| format!("writing {}", target.display()))?;
    println!("wrote {}", target.display());
    Ok(())
}

/// `graspsim object show`: the object's values, and with `figure` a top and a side view.
pub fn object_show(models: &Models, name: &str, figure: Option<&Path>) -> Result<()> {
    let spec = models.library.get(name).with_context(|| {
        format!(
            "no object `{name}` in {} (known: {})",
            models.library.dir.display(),
            models.library.names_by_number().join(", ")
        )
    })?;
    let s = &spec.shape;
    let e = s.half_extents() * 2e3;
    println!("{} (number {}): {}", spec.name, spec.number, spec.description);
    println!(
        "  size {:.1} x {:.1} x {:.1} mm, mass {:.3} kg",
        e.x,
        e.y,
        e.z,
        spec.mass_kg()
    );
    let mut parts = Vec::new();
    if let (Shape::Mesh { file, .. }, Some(m)) = (s, s.mesh()) {
        parts = decompose::convex_parts(m, models.mesh_cache.as_deref()).to_vec();
        println!(
            "  mesh {} ({} vertices, {} triangles), volume {:.1} cm3, {} convex parts",
            file.display(),
            m.vertices.len(),
            m.faces.len(),
            m.volume_m3 * 1e6,
            parts.len()
        );
        println!(
            "  repairs: {} zero-area triangles dropped, winding reversed: {}, {} edges shared by 4+ triangles",
            m.repairs.degenerate_faces_dropped, m.repairs.winding_reversed, m.repairs.shared_edges
        );
        if let Some(t) = &m.texture {
            println!(
                "  texture {} (mean RGB {:.3} {:.3} {:.3})",
                t.file.display(),
                t.mean_rgb[0],
                t.mean_rgb[1],
                t.mean_rgb[2]
            );
        }
    }
    let g = spec.optimal_grasp_local();
    let (range, face) = spec.judge_range_rule();
    println!(
        "  optimal grasp: centre ({:.1}, {:.1}, {:.1}) mm, {}, opening {:.1} mm",
        g.centre.x * 1e3,
        g.centre.y * 1e3,
        g.centre.z * 1e3,
        g.axis
            .map_or("any horizontal axis (round)".to_string(), |a| format!(
                "axis ({:.3}, {:.3}, {:.3})",
                a.x, a.y, a.z
            )),
        g.width_m * 1e3
    );
    println!(
        "  judge range (rule): heights {:.1} - {:.1} mm, along the faces ± {:.1} mm, centre tolerance {} mm, axis {}°",
        range[0] * 1e3,
        range[1] * 1e3,
        face * 1e3,
        spec.optimal_grasp.centre_tol_mm,
        spec.optimal_grasp.axis_tol_deg
    );
    println!(
        "  optics: red reflectance {}, specularity {}",
        spec.optics.red_reflectance, spec.optics.specularity
    );
    if let Some(path) = figure {
        draw(spec, &parts, path)?;
        println!("  picture {}", path.display());
    }
    Ok(())
}

/// Top view (left) and side view from −y (right): the mesh's vertices grey, each convex part's
/// outline in a colour of its own, the optimal grasp line black (along x for a round object).
fn draw(spec: &ObjectSpec, parts: &[Vec<Point3>], path: &Path) -> Result<()> {
    use plotters::prelude::*;
    let (w, h) = (1000u32, 500u32);
    let pts: Vec<Point3> = match spec.shape.mesh() {
        Some(m) => m.solid.0.clone(),
        None => {
            let e = spec.shape.half_extents();
            let mut v = Vec::new();
            for i in 0..8 {
                v.push(Point3::new(
                    if i & 1 == 0 { -e.x } else { e.x },
                    if i & 2 == 0 { -e.y } else { e.y },
                    if i & 4 == 0 { 0.0 } else { 2.0 * e.z },
                ));
            }
            v
        }
    };
    let span = spec.shape.half_extents().max() * 2.4 + 1e-3;
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).context("drawing")?;
    let to_px = |panel: u32, a: f64, b: f64| -> (i32, i32) {
        let s = (h as f64 - 40.0) / span;
        let cx = panel as f64 * 500.0 + 250.0;
        let cy = if panel == 0 {
            h as f64 / 2.0
        } else {
            h as f64 - 40.0 - 0.0
        };
        ((cx + a * s) as i32, (cy - b * s) as i32)
    };
    let grey = RGBColor(170, 170, 170);
    for p in pts.iter().step_by((pts.len() / 4000).max(1)) {
        root.draw(&Circle::new(to_px(0, p.x, p.y), 1, grey.filled()))
            .context("drawing")?;
        root.draw(&Circle::new(to_px(1, p.x, p.z), 1, grey.filled()))
            .context("drawing")?;
    }
    for (i, part) in parts.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        for panel in 0..2u32 {
            let flat: Vec<graspsim::math::Point2> = part
                .iter()
                .map(|p| graspsim::math::Point2::new(p.x, if panel == 0 { p.y } else { p.z }))
                .collect();
            let hull = graspsim::geometry::hull::convex_hull_2d(&flat);
            let mut line: Vec<(i32, i32)> =
                hull.iter().map(|&k| to_px(panel, flat[k].x, flat[k].y)).collect();
            if let Some(&first) = line.first() {
                line.push(first);
            }
            root.draw(&PathElement::new(line, colour.stroke_width(2)))
                .context("drawing")?;
        }
    }
    let g = spec.optimal_grasp_local();
    let axis = g.axis.unwrap_or(graspsim::math::Vector3::x());
    let (a, b) = (
        g.centre - axis * g.width_m / 2.0,
        g.centre + axis * g.width_m / 2.0,
    );
    root.draw(&PathElement::new(
        vec![to_px(0, a.x, a.y), to_px(0, b.x, b.y)],
        BLACK.stroke_width(3),
    ))
    .context("drawing")?;
    root.draw(&PathElement::new(
        vec![to_px(1, a.x, a.z), to_px(1, b.x, b.z)],
        BLACK.stroke_width(3),
    ))
    .context("drawing")?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
