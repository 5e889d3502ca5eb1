//! The object library: the paper's ten objects and the shipped mesh objects
//! (models/objects/*.toml), validated on load.
//!
//! Object frame: origin at the centre of the object's footprint on the table, z up, metres. A
//! mesh object (`kind = "mesh"`) is read from its file when its object file is loaded
//! ([`crate::world::mesh_file`]) and placed in that frame like the primitives.

use crate::error::{Error, Result};
use crate::math::{Point3, Vector3};
use crate::validate::Check;
use crate::world::optics::SurfaceOptics;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::world::mesh_file::{MeshGeometry, MeshUp};

/// The geometry of an object, in the object frame (bottom at z = 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// A box with full extents `size_m` = (x, y, z).
    Box {
        /// Full extents, metres.
        size_m: [f64; 3],
    },
    /// An upright cylinder.
    Cylinder {
        /// Diameter, metres.
        diameter_m: f64,
        /// Height, metres.
        height_m: f64,
    },
    /// A solid of revolution about z: `profile` lists (height, radius) from bottom to top.
    /// Simulated as a stack of convex frusta (exact for collisions, rays and rendering).
    Revolved {
        /// (height above the bottom, radius), metres, heights strictly increasing.
        profile: Vec<[f64; 2]>,
    },
    /// A superellipsoid |x/a|^e + |y/b|^e + |z/c|^e = 1 with full extents `size_m` (convex for e ≥ 2).
    Superellipsoid {
        /// Full extents, metres.
        size_m: [f64; 3],
        /// Exponent e ≥ 2 (2 = ellipsoid).
        exponent: f64,
    },
    /// A triangle mesh read from `file`: Wavefront OBJ (with its MTL and texture), STL or PLY, closed.
    /// Turned so that its `up` axis is +z, scaled by `scale`, then placed with its lowest point on
    /// the table and its footprint's bounding box centred (as the primitives). Collided as a
    /// convex decomposition ([`crate::world::decompose`]), rendered with its texture.
    Mesh {
        /// The mesh file, relative to the object file's folder.
        file: PathBuf,
        /// File units to metres (default 1: the file is in metres).
        #[serde(default = "unit_scale")]
        scale: f64,
        /// The file's up axis: `z` (default), `y`, `x`, `-z`, `-y`, `-x`.
        #[serde(default)]
        up: MeshUp,
        /// The mesh, read and checked when the object file is loaded.
        #[serde(skip)]
        geometry: Option<Arc<MeshGeometry>>,
    },
}

fn unit_scale() -> f64 {
    1.0
}

impl Shape {
    /// Height of the object, metres (0 for a mesh not yet read).
    pub fn height(&self) -> f64 {
        match self {
            Shape::Box { size_m } | Shape::Superellipsoid { size_m, .. } => size_m[2],
            Shape::Cylinder { height_m, .. } => *height_m,
            Shape::Revolved { profile } => profile.last().map(|p| p[0]).unwrap_or(0.0),
            Shape::Mesh { geometry, .. } => geometry.as_ref().map_or(0.0, |g| g.bounds().1.z),
        }
    }

    /// Volume of the solid as simulated, m³: exact for a box, a cylinder and a revolved profile
    /// (its frusta), the simulated tessellation's for a superellipsoid ([`crate::world::mesh`]),
    /// and for a mesh the enclosed volume by parry's mass properties of its closed surface (0 for
    /// a mesh not yet read).
    pub fn volume_m3(&self) -> f64 {
        match self {
            Shape::Box { size_m } => size_m.iter().product(),
            Shape::Cylinder { diameter_m, height_m } => {
                std::f64::consts::PI * diameter_m * diameter_m / 4.0 * height_m
            }
            Shape::Revolved { profile } => profile
                .windows(2)
                .map(|w| {
                    let (h, r0, r1) = (w[1][0] - w[0][0], w[0][1], w[1][1]);
                    std::f64::consts::PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1)
                })
                .sum(),
            Shape::Superellipsoid { size_m, exponent } => {
                let m = crate::world::mesh::superellipsoid(*size_m, *exponent, 48, 24);
                crate::world::mesh_file::check::signed_volume(&m.vertices, &m.faces).abs()
            }
            Shape::Mesh { geometry, .. } => geometry.as_ref().map_or(0.0, |g| {
                use parry3d_f64::math::Vector as PVec;
                let v: Vec<PVec> = g.solid.0.iter().map(|p| PVec::new(p.x, p.y, p.z)).collect();
                parry3d_f64::mass_properties::MassProperties::from_trimesh(1.0, &v, &g.solid.1).mass()
            }),
        }
    }

    /// The mesh of a `kind = "mesh"` shape, once read (`None` for the primitives).
    pub fn mesh(&self) -> Option<&Arc<MeshGeometry>> {
        match self {
            Shape::Mesh { geometry, .. } => geometry.as_ref(),
            _ => None,
        }
    }

    /// Reads the mesh file of a `kind = "mesh"` shape (relative to `object_file`'s folder) if it is
    /// not read yet; nothing for the primitives.
    ///
    /// # Errors
    /// The mesh reader's [`Error`], naming the mesh, MTL or texture file.
    pub fn resolve(&mut self, object_file: &Path) -> Result<()> {
        if let Shape::Mesh {
            file,
            scale,
            up,
            geometry,
        } = self
            && geometry.is_none()
        {
            let path = object_file.parent().unwrap_or(Path::new(".")).join(&*file);
            *geometry = Some(Arc::new(crate::world::mesh_file::load_mesh(&path, *scale, *up)?));
        }
        Ok(())
    }

    /// Half extents of the axis-aligned bounding box in the object frame, metres.
    pub fn half_extents(&self) -> Vector3 {
        match self {
            Shape::Box { size_m } | Shape::Superellipsoid { size_m, .. } => Vector3::from(*size_m) / 2.0,
            Shape::Cylinder { diameter_m, height_m } => {
                Vector3::new(diameter_m / 2.0, diameter_m / 2.0, height_m / 2.0)
            }
            Shape::Revolved { profile } => {
                let r = profile.iter().map(|p| p[1]).fold(0.0, f64::max);
                Vector3::new(r, r, self.height() / 2.0)
            }
            Shape::Mesh { geometry, .. } => geometry.as_ref().map_or(Vector3::zeros(), |g| {
                let (lo, hi) = g.bounds();
                (hi - lo) / 2.0
            }),
        }
    }

    /// The top-view footprint as a convex polygon in the object frame (counter-clockwise, metres).
    pub fn footprint(&self) -> Vec<[f64; 2]> {
        match self {
            Shape::Box { size_m } | Shape::Superellipsoid { size_m, .. } => {
                let (a, b) = (size_m[0] / 2.0, size_m[1] / 2.0);
                vec![[-a, -b], [a, -b], [a, b], [-a, b]]
            }
            Shape::Cylinder { .. } | Shape::Revolved { .. } => {
                let r = self.half_extents().x;
                // A circumscribed 24-gon, so the polygon contains the circle.
                let n = 24;
                let rc = r / (std::f64::consts::PI / n as f64).cos();
                (0..n)
                    .map(|i| {
                        let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                        [rc * t.cos(), rc * t.sin()]
                    })
                    .collect()
            }
            Shape::Mesh { geometry, .. } => geometry.as_ref().map_or_else(Vec::new, |g| {
                let pts: Vec<crate::math::Point2> = g
                    .solid
                    .0
                    .iter()
                    .map(|p| crate::math::Point2::new(p.x, p.y))
                    .collect();
                crate::geometry::hull::convex_hull_2d(&pts)
                    .into_iter()
                    .map(|i| [pts[i].x, pts[i].y])
                    .collect()
            }),
        }
    }

    /// The optimal grasp of a read mesh at `height` ([`crate::world::section`]).
    fn mesh_section(&self, height: f64) -> Option<crate::world::section::SectionGrasp> {
        let g = self.mesh()?;
        crate::world::section::section_grasp(&g.solid.0, &g.solid.1, height)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let c = Check::new(path).at("shape");
        match self {
            Shape::Box { size_m } => c.positive_all("size_m", size_m)?,
            Shape::Superellipsoid { size_m, exponent } => {
                c.positive_all("size_m", size_m)?;
                // 2 = an ellipsoid; below 2 the solid is not convex, above 10 it is a box.
                c.in_range("exponent", *exponent, 2.0, 10.0)?;
            }
            Shape::Cylinder { diameter_m, height_m } => {
                c.positive("diameter_m", *diameter_m)?;
                c.positive("height_m", *height_m)?;
            }
            Shape::Revolved { profile } => {
                if profile.len() < 2 {
                    return Err(c.fail("profile", "at least two [height, radius] pairs"));
                }
                for (i, p) in profile.iter().enumerate() {
                    c.non_negative(&format!("profile[{i}][0]"), p[0])?;
                    c.positive(&format!("profile[{i}][1]"), p[1])?;
                    if i > 0 && p[0] <= profile[i - 1][0] {
                        return Err(c.fail(
                            &format!("profile[{i}][0]"),
                            "heights strictly increasing from bottom to top",
                        ));
                    }
                }
                if profile[0][0] != 0.0 {
                    return Err(c.fail("profile[0][0]", "the profile starts at height 0"));
                }
            }
            Shape::Mesh { scale, geometry, .. } => {
                c.positive("scale", *scale)?;
                if geometry.is_none() {
                    return Err(c.fail("file", "a mesh read with the object file (Shape::resolve)"));
                }
            }
        }
        let h = self.half_extents();
        if h.max() > 0.5 {
            return Err(Error::invalid(path, "shape", "an object smaller than 1 m"));
        }
        Ok(())
    }
}

/// Contact parameters of the object's surface (MuJoCo friction, solref, solimp).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// Sliding friction coefficient.
    pub friction: f64,
    /// MuJoCo solref (time constant s, damping ratio): larger time constant = softer.
    pub solref: [f64; 2],
    /// MuJoCo solimp (dmin, dmax, width m).
    pub solimp: [f64; 3],
}

/// How the object looks to the camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Appearance {
    /// Main colour of the package, linear RGB 0..1.
    pub rgb: [f64; 3],
    /// Colour of the print, RGB 0..1.
    pub ink_rgb: [f64; 3],
    /// Contrast of the printed texture, 0 (uniform) .. 1 (full-strength print).
    pub texture_contrast: f64,
    /// Typical size of printed features, millimetres.
    pub texture_scale_mm: f64,
    /// Rendered gloss (MuJoCo material specular), 0..1.
    pub specular: f64,
}

/// The optimal grasp of Fig. 11 (blue lines): the pair of parallel surfaces near the centre, with
/// the paper's "pre-defined range" in which the grasp may lie.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimalGraspSpec {
    /// Height of the grasp line above the table, metres.
    pub height_m: f64,
    /// The range of heights (object frame, above the table, metres) in which the grasp midpoint
    /// may lie at no cost. Absent: the rule of [`ObjectSpec::judge_range_rule`].
    #[serde(default)]
    pub height_range_m: Option<[f64; 2]>,
    /// Half the range along the faces (horizontal, perpendicular to the optimal axis) in which the
    /// midpoint may lie at no cost, metres; 0 for bodies of revolution. Absent: the rule of
    /// [`ObjectSpec::judge_range_rule`].
    #[serde(default)]
    pub face_half_range_m: Option<f64>,
    /// Allowed distance of the grasp midpoint from the optimal line's midpoint, millimetres.
    pub centre_tol_mm: f64,
    /// Allowed angle between the grasp axis and the optimal axis, degrees.
    pub axis_tol_deg: f64,
}

/// One object of the library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// The paper's name (Dextro, Yippi, ...).
    pub name: String,
    /// The paper's number (1..10).
    pub number: u32,
    /// What the object is.
    pub description: String,
    /// Mass, kg: given here or derived from `[physics] density_kg_m3` (exactly one of the two;
    /// [`ObjectSpec::mass_kg`] is the mass either way).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_kg: Option<f64>,
    /// Geometry.
    pub shape: Shape,
    /// Contact parameters.
    pub contact: ContactSpec,
    /// Camera appearance.
    pub appearance: Appearance,
    /// Laser optics (with an optional label band, `[optics.label]`, heights in the object frame).
    pub optics: SurfaceOptics,
    /// Ground-truth optimal grasp.
    pub optimal_grasp: OptimalGraspSpec,
    /// The body's density, when the mass derives from it (`[physics]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<ObjectPhysics>,
}

/// An object's `[physics]`: the density its mass derives from instead of a given `mass_kg`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectPhysics {
    /// Mean density of the whole object (package and contents), kg/m³; the mass is this times
    /// the shape's volume ([`Shape::volume_m3`]), spread uniformly as with a given mass.
    pub density_kg_m3: f64,
}

/// The densest an object may be, kg/m³: osmium's 22 590 kg/m³, the densest element (CRC
/// Handbook of Chemistry and Physics); anything above it is a unit error (g/cm³ read as kg/m³ is
/// 1000 times too small and is caught by the mass range instead).
pub const MAX_DENSITY_KG_M3: f64 = 22_590.0;

/// How much wider (as a fraction of the narrowest pair's separation) a box's other pair of
/// parallel faces may be and still be an optimal grasp: 5 %, a few millimetres on a package
/// (1.2 mm on Dextro's 24 mm, 3 mm on Cafemio's 60 mm), about what a package's nominal size
/// says about its real one; the paper's ten objects have no second pair within 40 %.
pub const EQUAL_FACES_TOLERANCE: f64 = 0.05;

/// The optimal grasp in the object frame: a midpoint and the set of optimal axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimalGraspLocal {
    /// Midpoint of the optimal grasp line, object frame, metres.
    pub centre: Point3,
    /// The optimal axis (object frame, unit) for boxes; `None` for round objects (any horizontal
    /// axis through the vertical centre line).
    pub axis: Option<Vector3>,
    /// Needed opening along that axis, metres.
    pub width_m: f64,
}

impl ObjectSpec {
    /// Reads and validates one object file.
    ///
    /// # Errors
    /// [`Error::Io`] or [`Error::Invalid`] naming the file and the field.
    pub fn load(path: &Path) -> Result<ObjectSpec> {
        let text = crate::error::read_text(path)?;
        Self::from_toml_str(path, &text)
    }

    /// Parses and validates the file's text; `path` only names the file in errors. [`Self::load`] is this
    /// on the file's contents.
    ///
    /// # Errors
    /// As [`Self::load`], less the I/O errors.
    pub fn from_toml_str(path: &Path, text: &str) -> Result<ObjectSpec> {
        let mut spec: ObjectSpec = crate::error::parse_toml(path, text)?;
        spec.shape.resolve(path)?;
        spec.validate(path)?;
        Ok(spec)
    }

    /// Checks every value through [`Check`]: a name usable as a file name and an MJCF name, sizes
    /// positive, fractions and colours in [0, 1], contact parameters MuJoCo accepts, the grasp
    /// height and the judge's range inside the object.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` and the dotted field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if matches!(self.shape, Shape::Mesh { geometry: None, .. }) {
            let mut read = self.clone();
            read.shape.resolve(path)?;
            return read.validate(path);
        }
        let c = Check::new(path);
        check_object_name(&c, "name", &self.name)?;
        self.shape.validate(path)?;
        self.validate_mass(&c)?;
        let contact = c.at("contact");
        let k = &self.contact;
        contact.in_range("friction", k.friction, 0.0, 3.0)?;
        if k.friction == 0.0 {
            return Err(contact.fail("friction", "expected a coefficient in (0, 3], found 0"));
        }
        contact.positive_all("solref", &k.solref)?;
        contact.positive_all("solimp", &k.solimp)?;
        if !(k.solimp[0] <= k.solimp[1] && k.solimp[1] < 1.0) {
            return Err(contact.fail(
                "solimp",
                format!("0 < dmin <= dmax < 1 and width > 0, found {:?}", k.solimp),
            ));
        }
        let a = &self.appearance;
        let look = c.at("appearance");
        look.colour("rgb", &a.rgb)?;
        look.colour("ink_rgb", &a.ink_rgb)?;
        look.fraction("texture_contrast", a.texture_contrast)?;
        look.positive("texture_scale_mm", a.texture_scale_mm)?;
        look.fraction("specular", a.specular)?;
        if let Err((field, expected)) = self.optics.check() {
            return Err(Error::invalid(path, format!("optics.{field}"), expected));
        }
        if let Some(band) = &self.optics.label {
            let h = self.shape.height();
            if !(band.z_range_m[0] >= 0.0 && band.z_range_m[1] <= h) {
                return Err(Error::invalid(
                    path,
                    "optics.label.z_range_m",
                    format!(
                        "heights within the object (0..{h} m above its bottom), found {:?}",
                        band.z_range_m
                    ),
                ));
            }
        }
        let g = &self.optimal_grasp;
        if let Some(range) = &g.height_range_m {
            c.at("optimal_grasp").finite_all("height_range_m", range)?;
        }
        if !(g.height_m.is_finite() && g.height_m > 0.0 && g.height_m < self.shape.height()) {
            return Err(Error::invalid(
                path,
                "optimal_grasp.height_m",
                format!(
                    "a height inside the object (0, {}) m, found {}",
                    self.shape.height(),
                    g.height_m
                ),
            ));
        }
        let (range, face_half) = self.judge_range();
        if !(range[0].is_finite()
            && range[1].is_finite()
            && 0.0 <= range[0]
            && range[0] <= g.height_m
            && g.height_m <= range[1]
            && range[1] <= self.shape.height())
        {
            return Err(Error::invalid(
                path,
                "optimal_grasp.height_range_m",
                format!(
                    "[low, high] with 0 <= low <= height_m ({}) <= high <= the object's height ({}), found {:?}",
                    g.height_m,
                    self.shape.height(),
                    range
                ),
            ));
        }
        if !(face_half.is_finite() && face_half >= 0.0) {
            return Err(Error::invalid(
                path,
                "optimal_grasp.face_half_range_m",
                format!("a non-negative length in metres, found {face_half}"),
            ));
        }
        if matches!(self.shape, Shape::Mesh { .. }) && self.shape.mesh_section(g.height_m).is_none() {
            return Err(Error::invalid(
                path,
                "optimal_grasp.height_m",
                format!(
                    "a height where the mesh has a cross-section, found {}",
                    g.height_m
                ),
            ));
        }
        let grasp = c.at("optimal_grasp");
        grasp.positive("centre_tol_mm", g.centre_tol_mm)?;
        grasp.inside("axis_tol_deg", g.axis_tol_deg, 0.0, 180.0)?;
        Ok(())
    }

    /// The object's mass, kg: `mass_kg` when given, else `physics.density_kg_m3` times the
    /// shape's volume ([`Shape::volume_m3`]).
    pub fn mass_kg(&self) -> f64 {
        match (self.mass_kg, &self.physics) {
            (Some(m), _) => m,
            (None, Some(p)) => p.density_kg_m3 * self.shape.volume_m3(),
            (None, None) => f64::NAN,
        }
    }

    /// Exactly one of `mass_kg` and `physics.density_kg_m3`, and a mass in (0, 20) kg either way.
    fn validate_mass(&self, c: &Check) -> Result<()> {
        let m = self.mass_kg();
        let in_range = m.is_finite() && m > 0.0 && m < 20.0;
        match (self.mass_kg, &self.physics) {
            (Some(_), Some(_)) => Err(c.fail(
                "mass_kg, physics.density_kg_m3",
                "exactly one of `mass_kg` and `[physics] density_kg_m3`, found both",
            )),
            (None, None) => Err(c.fail(
                "mass_kg, physics.density_kg_m3",
                "exactly one of `mass_kg` and `[physics] density_kg_m3`, found neither",
            )),
            (Some(_), None) if !in_range => {
                Err(c.fail("mass_kg", format!("expected a mass in (0, 20) kg, found {m}")))
            }
            (None, Some(p)) => {
                c.at("physics")
                    .inside("density_kg_m3", p.density_kg_m3, 0.0, MAX_DENSITY_KG_M3)?;
                if !in_range {
                    return Err(c.fail(
                        "physics.density_kg_m3",
                        format!(
                            "a density giving a mass in (0, 20) kg for the shape's volume of {:e} m³, found {} kg/m³ ({m} kg)",
                            self.shape.volume_m3(),
                            p.density_kg_m3
                        ),
                    ));
                }
                Ok(())
            }
            (Some(_), None) => Ok(()),
        }
    }

    /// The judge's range by the one rule used for every shipped object, from its geometry (for a
    /// mesh, from its cross-section at the optimal height, [`crate::world::section`]): the
    /// central half of the object's height about the optimal grasp height (`height_m` ± H/4,
    /// clipped to the object), and along the faces the central half of the face (± W/4, W the
    /// horizontal extent perpendicular to the optimal axis; 0 for a body of revolution, whose
    /// every azimuth is optimal already). Returns ([low, high] heights, face half range), metres.
    ///
    /// Why halves: the paper asks for points "near the centre of the objects" within a
    /// "pre-defined range" (Fig. 11's blue lines, drawn along the middle of each object); the
    /// middle half is the plainest reading of "near the centre" that holds for every object.
    pub fn judge_range_rule(&self) -> ([f64; 2], f64) {
        let h = self.shape.height();
        let c = self.optimal_grasp.height_m;
        let range = [(c - h / 4.0).max(0.0), (c + h / 4.0).min(h)];
        let face = match &self.shape {
            Shape::Box { size_m } | Shape::Superellipsoid { size_m, .. } => size_m[0].max(size_m[1]) / 4.0,
            Shape::Cylinder { .. } | Shape::Revolved { .. } => 0.0,
            // The central half of the cross-section's faces ([`crate::world::section`]).
            Shape::Mesh { .. } => self.shape.mesh_section(c).map_or(0.0, |s| s.face_extent_m / 4.0),
        };
        (range, face)
    }

    /// The judge's range: the file's `height_range_m` and `face_half_range_m` where given, else
    /// [`ObjectSpec::judge_range_rule`]. ([low, high] heights in the object frame, face half), m.
    pub(crate) fn judge_range(&self) -> ([f64; 2], f64) {
        let (rule_range, rule_face) = self.judge_range_rule();
        (
            self.optimal_grasp.height_range_m.unwrap_or(rule_range),
            self.optimal_grasp.face_half_range_m.unwrap_or(rule_face),
        )
    }

    /// Every optimal grasp axis in the object frame (unit): for boxes and superellipsoids each
    /// horizontal face-pair normal (x, y) whose separation is within [`EQUAL_FACES_TOLERANCE`]
    /// of the narrowest pair's, narrowest first (a square box has two, the paper's ten objects
    /// one each: their two widths differ by 40 % or more); for a mesh the axis of its
    /// cross-section rule; empty for round objects, whose every horizontal axis through the
    /// centre line is optimal.
    pub fn optimal_axes_local(&self) -> Vec<Vector3> {
        match &self.shape {
            Shape::Box { size_m } | Shape::Superellipsoid { size_m, .. } => {
                let best = self.optimal_grasp_local();
                let narrowest = best.width_m;
                let mut axes: Vec<Vector3> = best.axis.into_iter().collect();
                for (axis, width) in [(Vector3::y(), size_m[1]), (Vector3::x(), size_m[0])] {
                    if Some(axis) != best.axis && width <= narrowest * (1.0 + EQUAL_FACES_TOLERANCE) {
                        axes.push(axis);
                    }
                }
                axes
            }
            Shape::Cylinder { .. } | Shape::Revolved { .. } => Vec::new(),
            // The section rule's one axis ([`crate::world::section`]); none when it finds the
            // cross-section round.
            Shape::Mesh { .. } => self.optimal_grasp_local().axis.into_iter().collect(),
        }
    }

    /// The optimal grasp in the object frame, derived from the geometry: for boxes and
    /// superellipsoids the axis across the narrower horizontal extent, for round objects any
    /// horizontal axis through the centre line; for a mesh the rule of [`crate::world::section`]
    /// on its cross-section; always at `optimal_grasp.height_m`.
    pub fn optimal_grasp_local(&self) -> OptimalGraspLocal {
        let centre = Point3::new(0.0, 0.0, self.optimal_grasp.height_m);
        match &self.shape {
            Shape::Box { size_m } | Shape::Superellipsoid { size_m, .. } => {
                let (axis, width) = if size_m[1] <= size_m[0] {
                    (Vector3::y(), size_m[1])
                } else {
                    (Vector3::x(), size_m[0])
                };
                OptimalGraspLocal {
                    centre,
                    axis: Some(axis),
                    width_m: width,
                }
            }
            Shape::Cylinder { diameter_m, .. } => OptimalGraspLocal {
                centre,
                axis: None,
                width_m: *diameter_m,
            },
            Shape::Revolved { profile } => {
                let h = self.optimal_grasp.height_m;
                let r = radius_at(profile, h);
                OptimalGraspLocal {
                    centre,
                    axis: None,
                    width_m: 2.0 * r,
                }
            }
            Shape::Mesh { .. } => match self.shape.mesh_section(self.optimal_grasp.height_m) {
                Some(s) => OptimalGraspLocal {
                    centre: s.centre,
                    axis: s.axis,
                    width_m: s.width_m,
                },
                // Refused by `validate`; a mesh not yet read has no section.
                None => OptimalGraspLocal {
                    centre,
                    axis: None,
                    width_m: 0.0,
                },
            },
        }
    }
}

/// The rule for an object's name: it names the MJCF bodies, geoms and texture files of the object
/// and is written into `trials.csv`, so it is ASCII letters, digits, `_` and `-`, starting with a
/// letter, at most 64 characters (every name of the paper's objects is one such word).
///
/// # Errors
/// [`Error::Invalid`] naming the file and `field`.
pub(crate) fn check_object_name(c: &Check<'_>, field: &str, name: &str) -> Result<()> {
    let ok = name.len() <= 64
        && name.chars().next().is_some_and(|f| f.is_ascii_alphabetic())
        && name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-');
    if ok {
        Ok(())
    } else {
        Err(c.fail(
            field,
            format!(
                "expected an object name of ASCII letters, digits, `_` and `-` starting with a letter \
                 (at most 64), found {name:?}"
            ),
        ))
    }
}

/// Radius of a revolved profile at height `h` (linear between profile points).
pub(crate) fn radius_at(profile: &[[f64; 2]], h: f64) -> f64 {
    for w in profile.windows(2) {
        if h >= w[0][0] && h <= w[1][0] {
            let t = (h - w[0][0]) / (w[1][0] - w[0][0]);
            return w[0][1] + t * (w[1][1] - w[0][1]);
        }
    }
    profile.last().map(|p| p[1]).unwrap_or(0.0)
}

/// All objects, by name.
#[derive(Debug, Clone, Default)]
pub struct ObjectLibrary {
    /// Objects by their name.
    pub objects: BTreeMap<String, ObjectSpec>,
    /// Where they were read from.
    pub dir: PathBuf,
}

impl ObjectLibrary {
    /// Reads every `*.toml` in `dir`; names must be unique.
    ///
    /// # Errors
    /// The first file that does not load, or a duplicate name.
    pub fn load_dir(dir: &Path) -> Result<ObjectLibrary> {
        ObjectLibrary::load_dir_with(dir, &ObjectSpec::load)
    }

    /// As [`ObjectLibrary::load_dir`], reading each file with `load` (e.g. with `--set`
    /// overrides applied, see [`crate::world::Models::load_with`]).
    ///
    /// # Errors
    /// The first file that `load` rejects, or a duplicate name.
    pub(crate) fn load_dir_with(
        dir: &Path,
        load: &dyn Fn(&Path) -> Result<ObjectSpec>,
    ) -> Result<ObjectLibrary> {
        let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        paths.sort();
        let mut objects = BTreeMap::new();
        for path in paths {
            let mut spec = load(&path)?;
            spec.shape.resolve(&path)?;
            if objects.contains_key(&spec.name) {
                return Err(Error::invalid(
                    &path,
                    "name",
                    format!("a unique name; `{}` is defined twice", spec.name),
                ));
            }
            objects.insert(spec.name.clone(), spec);
        }
        if objects.is_empty() {
            return Err(Error::invalid(dir, "*.toml", "at least one object file"));
        }
        Ok(ObjectLibrary {
            objects,
            dir: dir.to_path_buf(),
        })
    }

    /// Looks an object up by name (case-sensitive).
    pub fn get(&self, name: &str) -> Option<&ObjectSpec> {
        self.objects.get(name)
    }

    /// The names, sorted by the paper's number.
    pub fn names_by_number(&self) -> Vec<String> {
        let mut v: Vec<&ObjectSpec> = self.objects.values().collect();
        v.sort_by_key(|o| o.number);
        v.into_iter().map(|o| o.name.clone()).collect()
    }
}
