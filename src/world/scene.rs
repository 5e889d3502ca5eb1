//! Scene files (TOML): which objects stand where on the table.
//!
//! ```toml
//! name = "s01"
//! description = "Dextro beside Yippi"
//! [[objects]]
//! name = "Dextro"      # an object of the library (models/objects)
//! x_m = 0.02           # footprint centre, world frame, metres
//! y_m = -0.10
//! yaw_deg = 15.0       # rotation about z, degrees
//! [[objects]]
//! name = "Yippi"
//! x_m = 0.05
//! y_m = 0.08
//! ```
//! or, instead of `[[objects]]`, seeded random placement in the placement region:
//! ```toml
//! [random]
//! objects = ["Dextro", "Yippi"]
//! seed = 7
//! yaw_deg = [-90.0, 90.0]   # optional: the yaw range drawn from (this is the default here)
//! x_m = [-0.1, 0.1]         # optional: a part of models/world.toml's [placement] x_m
//! y_m = [-0.1, 0.1]         # optional: likewise y_m
//! ```
//! (see [`PlacementDistribution`]).
//!
//! # Several copies of one object
//!
//! A scene may hold any number of copies of a library object. Each placed object has an
//! *instance name*, unique in the scene, that names it in the MJCF (`obj_<instance>`), in trials
//! (`trials.csv`'s `object`, and so in the seeds derived from it) and in labels: the first copy of
//! an object (in file order) is named as the library object (`Dextro`), the k-th copy `Dextro#k`
//! (`Dextro#2`, `Dextro#3`, ...). A scene with one copy of each object therefore names its objects
//! exactly as before. `#` cannot occur in a library name (see
//! [`crate::world::objects::ObjectSpec::validate`]), so instance names never collide;
//! [`object_kind`] maps an instance name back to its library name.

use crate::error::{Error, Result};
use crate::math::{Iso3, Vector3};
use crate::validate::Check;
use crate::world::config::WorldConfig;
use crate::world::objects::{ObjectLibrary, ObjectSpec};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One object placed by hand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ObjectPlacement {
    /// Library name.
    pub name: String,
    /// Footprint centre x, world, metres.
    pub x_m: f64,
    /// Footprint centre y, world, metres.
    pub y_m: f64,
    /// Rotation about z, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
}

/// Seeded random placement of the named objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RandomPlacement {
    /// Library names.
    pub objects: Vec<String>,
    /// Seed of the placement.
    pub seed: u64,
    /// The yaw range drawn from, degrees (default `[-90, 90]`: every direction of a symmetric
    /// box; see [`PlacementDistribution::yaw_deg`]).
    #[serde(default = "PlacementDistribution::any_yaw")]
    pub yaw_deg: [f64; 2],
    /// The x range of the footprint centres drawn from (default: the world's placement region).
    #[serde(default)]
    pub x_m: Option<[f64; 2]>,
    /// The y range likewise.
    #[serde(default)]
    pub y_m: Option<[f64; 2]>,
}

/// The distribution random placements are drawn from: each object's footprint centre uniform in
/// `x_m` x `y_m` (by default the world's `[placement]` region, models/world.toml), its yaw uniform
/// in `yaw_deg`, redrawn (up to 2000 times per object, in scene order) until it lies inside the
/// world's placement region and keeps `min_gap_m` from the objects already placed.
///
/// Yaw is the rotation about the table normal in the scene frame, the frame of scenes/paper/: at
/// yaw 90 an object's x axis points along +y (its broad face, for the boxes of the library, faces
/// the sensors). The draws are, in this order per attempt: x, y, yaw (yaw is not drawn when
/// `yaw_deg` is a single value, `lo == hi`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementDistribution {
    /// `[lo, hi]`, degrees: yaw uniform in `[lo, hi)`; finite, `lo <= hi`, both within ±180.
    pub yaw_deg: [f64; 2],
    /// `[lo, hi]`, metres: footprint centre x uniform in `[lo, hi)`; `None`: the world's
    /// `[placement] x_m`. Finite, `lo < hi`, inside the world's range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_m: Option<[f64; 2]>,
    /// As `x_m`, for y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_m: Option<[f64; 2]>,
}

// The values are checked finite before use (`PlacementDistribution::check`), so equality is one.
impl Eq for PlacementDistribution {}

impl PlacementDistribution {
    /// Every direction: `[-90, 90]` (what scene files with `[random]` draw by default).
    pub fn any_yaw() -> [f64; 2] {
        [-90.0, 90.0]
    }

    /// Checks the fields under `c` (`yaw_deg`, `x_m`, `y_m`): see the fields; with `world`, the
    /// ranges must also lie inside the world's placement region.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the file and the field.
    pub fn check(&self, c: &Check, world: Option<&WorldConfig>) -> Result<()> {
        let [lo, hi] = self.yaw_deg;
        c.in_range("yaw_deg", lo, -180.0, 180.0)?;
        c.in_range("yaw_deg", hi, -180.0, 180.0)?;
        if lo > hi {
            return Err(c.fail("yaw_deg", format!("[lo, hi] with lo <= hi, found [{lo}, {hi}]")));
        }
        for (field, range, region) in [
            ("x_m", self.x_m, world.map(|w| w.placement.x_m)),
            ("y_m", self.y_m, world.map(|w| w.placement.y_m)),
        ] {
            let Some([lo, hi]) = range else { continue };
            c.finite_all(field, &[lo, hi])?;
            if lo >= hi {
                return Err(c.fail(field, format!("[lo, hi] with lo < hi, found [{lo}, {hi}]")));
            }
            if let Some([rlo, rhi]) = region
                && (lo < rlo || hi > rhi)
            {
                return Err(c.fail(
                    field,
                    format!(
                        "a range inside the world's placement region [{rlo}, {rhi}] (models/world.toml \
                         [placement] {field}), found [{lo}, {hi}]"
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A scene file as written.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SceneFile {
    /// Scene name (defaults to the file stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Objects placed by hand.
    #[serde(default)]
    pub objects: Vec<ObjectPlacement>,
    /// Or objects placed at random.
    #[serde(default)]
    pub random: Option<RandomPlacement>,
}

/// The separator between a library name and the copy number in an instance name (`Dextro#2`).
pub(crate) const INSTANCE_SEPARATOR: char = '#';

/// The instance name of the `copy`-th copy (1-based, in scene order) of library object `name`:
/// `name` for the first, `name#<copy>` for the others (see the module docs).
pub(crate) fn instance_name(name: &str, copy: usize) -> String {
    if copy <= 1 {
        name.to_string()
    } else {
        format!("{name}{INSTANCE_SEPARATOR}{copy}")
    }
}

/// The library name of an instance name: the text before the first `#` (the whole name when there
/// is none), so `object_kind("Dextro#2") == "Dextro"` and `object_kind("Dextro") == "Dextro"`.
pub fn object_kind(instance: &str) -> &str {
    instance
        .split_once(INSTANCE_SEPARATOR)
        .map_or(instance, |(kind, _)| kind)
}

/// Instance names for library names in scene order (see `instance_name`).
pub fn instance_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut seen: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    names
        .into_iter()
        .map(|n| {
            let copy = seen.entry(n).or_insert(0);
            *copy += 1;
            instance_name(n, *copy)
        })
        .collect()
}

/// An object standing on the table.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedObject {
    /// Instance name, unique in the scene (`Dextro`, `Dextro#2`; see the module docs).
    pub instance: String,
    /// Library entry.
    pub spec: ObjectSpec,
    /// Object frame (bottom centre, z up) in the world.
    pub pose: Iso3,
    /// Yaw about z, radians.
    pub yaw: f64,
}

/// A validated scene: objects on the table, in reach and view, not touching.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Name.
    pub name: String,
    /// The objects, in file order.
    pub objects: Vec<PlacedObject>,
}

impl Scene {
    /// Reads, resolves and validates a scene file.
    ///
    /// # Errors
    /// Unknown objects or fields, sizes, objects off the table or outside the placement region,
    /// overlapping objects: an [`Error::Invalid`] naming the file and the field.
    pub fn load(path: &Path, library: &ObjectLibrary, world: &WorldConfig) -> Result<Scene> {
        let text = crate::error::read_text(path)?;
        Scene::from_toml_str(path, &text, library, world)
    }

    /// Parses, resolves and validates a scene file's text; `path` names the file in errors and
    /// gives the default scene name (its stem). [`Scene::load`] is this on the file's contents.
    ///
    /// # Errors
    /// As [`Scene::load`], less the I/O errors.
    ///
    /// # Examples
    ///
    /// Two copies of one object (instance names `Smoothie` and `Smoothie#2`), then the two
    /// placed in one spot, which is refused:
    ///
    /// ```
    /// use graspsim::world::{Models, Scene};
    /// use std::path::Path;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let models = Models::load_default()?;
    /// let (library, world) = (&models.library, &models.world);
    /// let text = r#"
    ///     [[objects]]
    ///     name = "Smoothie"
    ///     x_m = -0.05          # world frame, metres
    ///     y_m = -0.08
    ///     [[objects]]
    ///     name = "Smoothie"
    ///     x_m = 0.05
    ///     y_m = 0.08
    ///     yaw_deg = 30.0       # about z
    /// "#;
    /// let scene = Scene::from_toml_str(Path::new("two_smoothies.toml"), text, library, world)?;
    /// assert_eq!(scene.name, "two_smoothies"); // the file's stem
    /// assert_eq!(scene.instance_names(), ["Smoothie", "Smoothie#2"]);
    /// assert!((scene.objects[1].yaw - 30f64.to_radians()).abs() < 1e-12); // radians in the API
    ///
    /// // The second copy moved onto the first: refused, naming the file, the entry and the gap.
    /// let overlapping = text.replace("x_m = 0.05", "x_m = -0.05").replace("y_m = 0.08", "y_m = -0.08");
    /// let err = Scene::from_toml_str(Path::new("bad.toml"), &overlapping, library, world).unwrap_err();
    /// let message = err.to_string();
    /// assert!(message.contains("bad.toml") && message.contains("objects[1]"), "{message}");
    /// assert!(message.contains("must not touch"), "{message}");
    /// # Ok(())
    /// # }
    /// ```
    pub fn from_toml_str(
        path: &Path,
        text: &str,
        library: &ObjectLibrary,
        world: &WorldConfig,
    ) -> Result<Scene> {
        let file: SceneFile = crate::error::parse_toml(path, text)?;
        let default_name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        // The name names the MJCF model and, in `scan`, seeds the calibration error: a plain name.
        if let Some(name) = &file.name {
            Check::new(path).plain_name("name", name)?;
        }
        Scene::from_file(&file, &default_name, path, library, world)
    }

    /// Resolves a parsed scene file (`path` is used in error messages).
    pub(crate) fn from_file(
        file: &SceneFile,
        default_name: &str,
        path: &Path,
        library: &ObjectLibrary,
        world: &WorldConfig,
    ) -> Result<Scene> {
        let c = Check::new(path);
        let name = file.name.clone().unwrap_or_else(|| default_name.to_string());
        let placements = match (&file.random, file.objects.is_empty()) {
            (Some(_), false) => {
                return Err(Error::invalid(
                    path,
                    "random",
                    "either [[objects]] or [random], not both",
                ));
            }
            (None, true) => {
                return Err(Error::invalid(
                    path,
                    "objects",
                    "at least one [[objects]] entry or [random]",
                ));
            }
            (Some(r), true) => random_placements(r, path, library, world)?,
            (None, false) => file.objects.clone(),
        };
        let mut objects = Vec::with_capacity(placements.len());
        let instances = instance_names(placements.iter().map(|p| p.name.as_str()));
        for ((i, p), instance) in placements.iter().enumerate().zip(instances) {
            let spec = library.get(&p.name).ok_or_else(|| {
                Error::invalid(
                    path,
                    format!("objects[{i}].name"),
                    format!(
                        "one of the library's objects ({}), found `{}`",
                        library.names_by_number().join(", "),
                        p.name
                    ),
                )
            })?;
            let at = c.at(&format!("objects[{i}]"));
            at.finite("x_m", p.x_m)?;
            at.finite("y_m", p.y_m)?;
            at.in_range("yaw_deg", p.yaw_deg, -3600.0, 3600.0)?;
            let yaw = p.yaw_deg.to_radians();
            objects.push(PlacedObject {
                instance,
                spec: spec.clone(),
                pose: Iso3::new(Vector3::new(p.x_m, p.y_m, 0.0), Vector3::z() * yaw),
                yaw,
            });
        }
        validate_layout(&objects, path, world)?;
        Ok(Scene { name, objects })
    }

    /// Builds a scene in memory (random placement of `names` with `seed`, drawn from
    /// `distribution`).
    pub fn random(
        name: &str,
        names: &[String],
        seed: u64,
        distribution: &PlacementDistribution,
        library: &ObjectLibrary,
        world: &WorldConfig,
    ) -> Result<Scene> {
        let file = SceneFile {
            name: Some(name.to_string()),
            random: Some(RandomPlacement {
                objects: names.to_vec(),
                seed,
                yaw_deg: distribution.yaw_deg,
                x_m: distribution.x_m,
                y_m: distribution.y_m,
            }),
            ..Default::default()
        };
        Scene::from_file(&file, name, Path::new(name), library, world)
    }

    /// The object of that instance name (`Dextro`, `Dextro#2`), if present.
    pub fn object(&self, instance: &str) -> Option<&PlacedObject> {
        self.objects.iter().find(|o| o.instance == instance)
    }

    /// The instance names, in scene order.
    pub fn instance_names(&self) -> Vec<String> {
        self.objects.iter().map(|o| o.instance.clone()).collect()
    }
}

/// The footprint polygon of a placed object in world x/y.
pub fn world_footprint(obj: &PlacedObject) -> Vec<[f64; 2]> {
    let (s, c) = obj.yaw.sin_cos();
    let t = obj.pose.translation.vector;
    obj.spec
        .shape
        .footprint()
        .into_iter()
        .map(|[x, y]| [t.x + c * x - s * y, t.y + s * x + c * y])
        .collect()
}

/// Smallest distance between two convex polygons (0 when they overlap), by the separating axis
/// theorem for overlap and vertex-edge distances otherwise. Written by hand: it is ten lines and
/// no 2D geometry crate is among the dependencies.
pub fn polygon_gap(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if polygons_overlap(a, b) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for (p, poly) in [(a, b), (b, a)] {
        for v in p {
            for i in 0..poly.len() {
                let (s, e) = (poly[i], poly[(i + 1) % poly.len()]);
                best = best.min(point_segment_distance(*v, s, e));
            }
        }
    }
    best
}

fn polygons_overlap(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    for poly in [a, b] {
        for i in 0..poly.len() {
            let (s, e) = (poly[i], poly[(i + 1) % poly.len()]);
            let n = [-(e[1] - s[1]), e[0] - s[0]];
            let proj = |p: &[f64; 2]| p[0] * n[0] + p[1] * n[1];
            let (amin, amax) = a
                .iter()
                .map(proj)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                });
            let (bmin, bmax) = b
                .iter()
                .map(proj)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                });
            if amax < bmin || bmax < amin {
                return false;
            }
        }
    }
    true
}

fn point_segment_distance(p: [f64; 2], s: [f64; 2], e: [f64; 2]) -> f64 {
    let d = [e[0] - s[0], e[1] - s[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 {
        (((p[0] - s[0]) * d[0] + (p[1] - s[1]) * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [s[0] + t * d[0], s[1] + t * d[1]];
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
}

fn validate_layout(objects: &[PlacedObject], path: &Path, world: &WorldConfig) -> Result<()> {
    let (hx, hy) = (world.table.size_m[0] / 2.0, world.table.size_m[1] / 2.0);
    let region = &world.placement;
    let footprints: Vec<Vec<[f64; 2]>> = objects.iter().map(world_footprint).collect();
    for (i, fp) in footprints.iter().enumerate() {
        let name = &objects[i].instance;
        if fp.iter().any(|p| p[0].abs() > hx || p[1].abs() > hy) {
            return Err(Error::invalid(
                path,
                format!("objects[{i}]"),
                format!(
                    "`{name}` standing on the table (|x| <= {hx} m, |y| <= {hy} m); its footprint reaches off the table"
                ),
            ));
        }
        if fp.iter().any(|p| {
            p[0] < region.x_m[0] || p[0] > region.x_m[1] || p[1] < region.y_m[0] || p[1] > region.y_m[1]
        }) {
            return Err(Error::invalid(
                path,
                format!("objects[{i}]"),
                format!(
                    "`{name}` inside the placement region in reach and view (x in {:?}, y in {:?} m)",
                    region.x_m, region.y_m
                ),
            ));
        }
    }
    for i in 0..objects.len() {
        for j in i + 1..objects.len() {
            let gap = polygon_gap(&footprints[i], &footprints[j]);
            if gap < region.min_gap_m {
                return Err(Error::invalid(
                    path,
                    format!("objects[{j}]"),
                    format!(
                        "`{}` at least {} m away from `{}` (objects must not touch), found a gap of {:.4} m",
                        objects[j].instance, region.min_gap_m, objects[i].instance, gap
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Rejection sampling of poses in the placement region (uniform x, y and yaw, see
/// [`PlacementDistribution`]), seeded.
fn random_placements(
    r: &RandomPlacement,
    path: &Path,
    library: &ObjectLibrary,
    world: &WorldConfig,
) -> Result<Vec<ObjectPlacement>> {
    if r.objects.is_empty() {
        return Err(Error::invalid(path, "random.objects", "at least one object name"));
    }
    let distribution = PlacementDistribution {
        yaw_deg: r.yaw_deg,
        x_m: r.x_m,
        y_m: r.y_m,
    };
    distribution.check(&Check::new(path).at("random"), Some(world))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(r.seed);
    let x_m = r.x_m.unwrap_or(world.placement.x_m);
    let y_m = r.y_m.unwrap_or(world.placement.y_m);
    let [yaw_lo, yaw_hi] = r.yaw_deg;
    let mut placed: Vec<PlacedObject> = Vec::new();
    let mut out = Vec::new();
    let instances = instance_names(r.objects.iter().map(String::as_str));
    for ((i, name), instance) in r.objects.iter().enumerate().zip(instances) {
        let spec = library.get(name).ok_or_else(|| {
            Error::invalid(
                path,
                format!("random.objects[{i}]"),
                format!(
                    "one of the library's objects ({}), found `{name}`",
                    library.names_by_number().join(", ")
                ),
            )
        })?;
        let mut found = None;
        for _ in 0..2000 {
            let p = ObjectPlacement {
                name: name.clone(),
                x_m: rng.random_range(x_m[0]..x_m[1]),
                y_m: rng.random_range(y_m[0]..y_m[1]),
                yaw_deg: if yaw_lo < yaw_hi {
                    rng.random_range(yaw_lo..yaw_hi)
                } else {
                    yaw_lo
                },
            };
            let yaw = p.yaw_deg.to_radians();
            let cand = PlacedObject {
                instance: instance.clone(),
                spec: spec.clone(),
                pose: Iso3::new(Vector3::new(p.x_m, p.y_m, 0.0), Vector3::z() * yaw),
                yaw,
            };
            let mut trial = placed.clone();
            trial.push(cand.clone());
            if validate_layout(&trial, path, world).is_ok() {
                found = Some((p, cand));
                break;
            }
        }
        let (p, cand) = found.ok_or_else(|| {
            Error::invalid(
                path,
                format!("random.objects[{i}]"),
                format!("room for `{name}` in the placement region"),
            )
        })?;
        placed.push(cand);
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_gap_of_unit_squares() {
        let sq = |x: f64| vec![[x, 0.0], [x + 1.0, 0.0], [x + 1.0, 1.0], [x, 1.0]];
        assert_eq!(polygon_gap(&sq(0.0), &sq(0.5)), 0.0);
        assert!((polygon_gap(&sq(0.0), &sq(1.25)) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn instance_names_number_the_copies_in_scene_order() {
        let names = instance_names(["Dextro", "Yippi", "Dextro", "Dextro", "Yippi"]);
        assert_eq!(names, ["Dextro", "Yippi", "Dextro#2", "Dextro#3", "Yippi#2"]);
        for n in &names {
            assert_eq!(object_kind(n), n.split('#').next().unwrap());
        }
        assert_eq!(object_kind("Dextro#12"), "Dextro");
        // One copy of each object: the library names themselves.
        assert_eq!(instance_names(["A", "B", "C"]), ["A", "B", "C"]);
    }
}
