//! Writes a whole scene — arm, gripper, table, objects, lights, cameras, textures — as MuJoCo XML.
//!
//! Naming (relied on by the sensors, the executor and the tests):
//! * table geoms `table_top`, `table_leg_<i>` (group 2), object bodies `obj_<Instance>` with a
//!   free joint `obj_<Instance>_free` and geoms `obj_<Instance>` or `obj_<Instance>_<i>` (group 0),
//!   where `<Instance>` is the object's instance name in the scene (`Dextro`, `Dextro#2`: see
//!   [`crate::world::scene`]); the assets of an object kind (texture `tex_<Name>` from
//!   `<Name>.png`, material `mat_<Name>`, meshes `mesh_<Name>[_<i>]`) are written once per library
//!   object and shared by all its copies,
//! * robot geoms in group 1 (the laser ignores group 1), names given by [`crate::world::arm`],
//! * cameras `stereo_left`, `stereo_right` (the sensors) and `figure_view` (figures only), site
//!   `laser_origin`.
//!
//! Every name that comes from outside (the scene's name, library and instance names, camera names)
//! goes into the XML through `xml_attribute`, so MuJoCo's loader reads back exactly the name
//! given, whatever characters it holds; asset file names stay unescaped, as the loader looks them
//! up.

use crate::math::{Iso3, Point3, UnitQuat, Vector3};
use crate::world::config::WorldConfig;
use crate::world::mesh::{TriMesh, revolved_frusta, superellipsoid};
use crate::world::mesh_file::MeshGeometry;
use crate::world::objects::{ObjectSpec, Shape};
use crate::world::scene::{PlacedObject, Scene};
use crate::world::texture::{name_seed, print_texture};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Arc;

/// Geom group of a mesh object's convex parts: they collide, the sensors do not see them (the
/// laser casts at groups 0 and 2, the cameras render 0-2); the visual mesh is in
/// [`OBJECT_GROUP`] and does not collide.
pub(crate) const PARTS_GROUP: u8 = 3;

/// The convex parts of each mesh object of a scene, by library name
/// ([`crate::world::decompose::convex_parts`]).
pub type MeshParts = BTreeMap<String, Arc<Vec<Vec<Point3>>>>;

/// What the MJCF writes of one mesh object, derived from its mesh and convex parts once per
/// loaded mesh (kept in [`MeshGeometry::mjcf`], so every scene with the mesh reuses it): the
/// visual mesh's `vertex`/`face`/`texcoord` attributes, each part's `vertex` attribute and the
/// parts' hull volumes (their shares of the mass). The text is the same as written afresh.
#[derive(Debug)]
pub(crate) struct MeshMjcf {
    /// The parts it was made from (a scene given other parts gets its text made afresh).
    parts: Arc<Vec<Vec<Point3>>>,
    /// The visual mesh's attributes, from the space before `vertex=` to the last quote.
    visual: String,
    /// Each part's `vertex` attribute value.
    part_vertices: Vec<String>,
    /// Each part's hull volume, m³.
    volumes: Vec<f64>,
}

impl MeshMjcf {
    fn new(g: &MeshGeometry, parts: &Arc<Vec<Vec<Point3>>>) -> MeshMjcf {
        let visual = TriMesh {
            vertices: g.vertices.clone(),
            faces: g.faces.clone(),
        };
        let texcoord = if g.texcoords.is_empty() || g.texture.is_none() {
            String::new()
        } else {
            // OBJ's v runs up the image, MuJoCo's down (as MuJoCo's own OBJ loader flips it).
            let uv: Vec<String> = g
                .texcoords
                .iter()
                .map(|t| format!("{:.6} {:.6}", t[0], 1.0 - t[1]))
                .collect();
            format!(r#" texcoord="{}""#, uv.join(" "))
        };
        MeshMjcf {
            parts: parts.clone(),
            visual: format!(
                r#" vertex="{}" face="{}"{texcoord}"#,
                visual.vertex_attr(),
                visual.face_attr()
            ),
            part_vertices: parts
                .iter()
                .map(|p| {
                    TriMesh {
                        vertices: p.clone(),
                        faces: Vec::new(),
                    }
                    .vertex_attr()
                })
                .collect(),
            volumes: parts
                .iter()
                .map(|p| crate::world::decompose::hull_volume(p))
                .collect(),
        }
    }

    /// The text of mesh `g` with `parts`: the one kept in `g` when it was made from these parts
    /// (the same `Arc`), else made (and kept, the first time).
    fn of(g: &MeshGeometry, parts: &Arc<Vec<Vec<Point3>>>) -> Arc<MeshMjcf> {
        let kept = g.mjcf.get_or_init(|| Arc::new(MeshMjcf::new(g, parts)));
        if Arc::ptr_eq(&kept.parts, parts) {
            kept.clone()
        } else {
            Arc::new(MeshMjcf::new(g, parts))
        }
    }
}

/// Geom group of scene geoms (objects).
pub(crate) const OBJECT_GROUP: u8 = 0;
/// Geom group of the table.
pub(crate) const TABLE_GROUP: u8 = 2;

/// The robot's part of the MJCF (from [`crate::world::arm`]): pieces placed into the right sections.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotXml {
    /// Bodies inside `<worldbody>`.
    pub worldbody: String,
    /// Entries inside `<actuator>`.
    pub actuators: String,
    /// Entries inside `<contact>`.
    pub contact: String,
    /// Entries inside `<default>`.
    pub defaults: String,
    /// Entries inside `<equality>`.
    pub equality: String,
}

/// A camera to place: name, computer-vision pose (x right, y down, z forward) and vertical fov.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    /// MJCF camera name.
    pub name: String,
    /// Camera frame in the world, computer-vision convention.
    pub cv_pose: Iso3,
    /// Vertical field of view, degrees.
    pub fovy_deg: f64,
}

/// The XML and the asset files that go beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct MjcfScene {
    /// The MJCF document.
    pub xml: String,
    /// (file name, bytes) of assets referenced by relative path.
    pub assets: Vec<(String, Vec<u8>)>,
}

fn v3(v: &Vector3) -> String {
    format!("{:.6} {:.6} {:.6}", v.x, v.y, v.z)
}

fn quat(q: &UnitQuat) -> String {
    format!("{:.9} {:.9} {:.9} {:.9}", q.w, q.i, q.j, q.k)
}

/// Builds the scene's MJCF.
///
/// `physics_option` is the `<option>` element (see [`crate::world::physics`]), `robot` the arm and
/// hand, `cameras` the stereo pair, `parts` the convex parts of the scene's mesh objects (a mesh
/// object without parts collides as its convex hull). Texture PNGs are returned as assets.
pub fn scene_mjcf(
    scene: &Scene,
    world: &WorldConfig,
    robot: &RobotXml,
    cameras: &[CameraSpec],
    physics_option: &str,
    parts: &MeshParts,
) -> MjcfScene {
    let mut assets = Vec::new();
    let mut asset_xml = String::new();
    let mut body_xml = String::new();
    let (img_w, img_h) = cameras
        .first()
        .map(|_| (world.stereo.width, world.stereo.height))
        .unwrap_or((640, 480));

    // Table: blue top with a faint grain, four legs.
    let t = &world.table;
    let table_look = crate::world::objects::Appearance {
        rgb: t.rgb,
        ink_rgb: [t.rgb[0] * 0.6, t.rgb[1] * 0.6, t.rgb[2] * 0.7],
        texture_contrast: t.texture_contrast,
        texture_scale_mm: 3.0,
        specular: t.specular,
    };
    let table_png = print_texture(&table_look, 200.0, 256, name_seed("table")).to_png();
    assets.push(("table.png".to_string(), table_png));
    let _ = writeln!(
        asset_xml,
        r#"    <texture name="tex_table" type="2d" file="table.png"/>"#
    );
    let _ = writeln!(
        asset_xml,
        r#"    <material name="mat_table" texture="tex_table" texrepeat="4 4" texuniform="false" specular="{:.3}" rgba="1 1 1 1"/>"#,
        t.specular
    );
    let (hx, hy, ht) = (t.size_m[0] / 2.0, t.size_m[1] / 2.0, t.thickness_m / 2.0);
    let _ = writeln!(
        body_xml,
        r#"    <geom name="table_top" type="box" group="{TABLE_GROUP}" pos="0 0 {:.6}" size="{hx:.6} {hy:.6} {ht:.6}" material="mat_table" friction="{:.3} 0.005 0.0001"/>"#,
        -ht, t.friction
    );
    for (i, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .enumerate()
    {
        let _ = writeln!(
            body_xml,
            r#"    <geom name="table_leg_{i}" type="box" group="{TABLE_GROUP}" pos="{:.6} {:.6} {:.6}" size="0.025 0.025 {:.6}" rgba="0.3 0.3 0.32 1"/>"#,
            sx * (hx - 0.05),
            sy * (hy - 0.05),
            -t.thickness_m - t.leg_height_m / 2.0,
            t.leg_height_m / 2.0
        );
    }

    // Sensors: a site at the laser origin, the stereo cameras.
    let laser = world.laser_pose();
    let _ = writeln!(
        body_xml,
        r#"    <site name="laser_origin" pos="{}" quat="{}" size="0.01" group="3"/>"#,
        v3(&laser.translation.vector),
        quat(&laser.rotation)
    );
    for cam in cameras {
        let mj = crate::geometry::camera::mujoco_camera_frame(&cam.cv_pose);
        let _ = writeln!(
            body_xml,
            r#"    <camera name="{}" pos="{}" quat="{}" fovy="{:.6}"/>"#,
            xml_attribute(&cam.name),
            v3(&mj.translation.vector),
            quat(&mj.rotation),
            cam.fovy_deg
        );
    }

    // Objects: the assets once per library object, a body per instance.
    let mut kinds_written = std::collections::BTreeSet::new();
    for obj in &scene.objects {
        let mesh = match (obj.spec.shape.mesh(), parts.get(&obj.spec.name)) {
            (Some(g), Some(p)) => Some(MeshMjcf::of(g, p)),
            (Some(g), None) => Some(Arc::new(MeshMjcf::new(g, &Arc::new(Vec::new())))),
            (None, _) => None,
        };
        if kinds_written.insert(obj.spec.name.as_str()) {
            object_assets(&obj.spec, mesh.as_deref(), &mut asset_xml, &mut assets);
        }
        object_body(obj, mesh.as_deref(), &mut body_xml);
    }

    let mut xml = String::new();
    let _ = writeln!(xml, r#"<mujoco model="graspsim_{}">"#, xml_attribute(&scene.name));
    let _ = writeln!(xml, r#"  <compiler angle="radian" autolimits="true"/>"#);
    let _ = writeln!(xml, "  {}", physics_option.trim());
    let _ = writeln!(xml, "  <visual>");
    let _ = writeln!(xml, r#"    <global offwidth="{img_w}" offheight="{img_h}"/>"#);
    let _ = writeln!(xml, r#"    <quality shadowsize="0" offsamples="0"/>"#);
    let _ = writeln!(xml, r#"    <map znear="0.01" zfar="20"/>"#);
    let _ = writeln!(
        xml,
        r#"    <headlight ambient="0.35 0.35 0.35" diffuse="0.25 0.25 0.25" specular="0.1 0.1 0.1"/>"#
    );
    let _ = writeln!(xml, "  </visual>");
    let _ = writeln!(xml, "  <default>\n{}  </default>", robot.defaults);
    let _ = writeln!(xml, "  <asset>\n{asset_xml}  </asset>");
    let _ = writeln!(xml, "  <worldbody>");
    let _ = writeln!(
        xml,
        r#"    <light name="ceiling" directional="true" castshadow="false" pos="0 0 2.5" dir="0.25 0.1 -1" diffuse="0.55 0.55 0.55" specular="0.25 0.25 0.25"/>"#
    );
    let _ = writeln!(
        xml,
        r#"    <light name="front" directional="false" castshadow="false" pos="-1.2 -0.4 1.4" dir="1 0.3 -1" diffuse="0.3 0.3 0.3" specular="0.1 0.1 0.1"/>"#
    );
    xml.push_str(&body_xml);
    xml.push_str(&robot.worldbody);
    let _ = writeln!(xml, "  </worldbody>");
    if !robot.actuators.trim().is_empty() {
        let _ = writeln!(xml, "  <actuator>\n{}  </actuator>", robot.actuators);
    }
    if !robot.contact.trim().is_empty() {
        let _ = writeln!(xml, "  <contact>\n{}  </contact>", robot.contact);
    }
    if !robot.equality.trim().is_empty() {
        let _ = writeln!(xml, "  <equality>\n{}  </equality>", robot.equality);
    }
    let _ = writeln!(xml, "</mujoco>");
    MjcfScene { xml, assets }
}

/// `text` escaped for a double-quoted XML attribute value, so a parser reads `text` back: `&`, `<`,
/// `>`, `"` and `'` as entities; tab, line feed and carriage return as character references (a
/// parser would turn them into spaces as they stand); the characters XML 1.0 cannot carry at all
/// (the other C0 controls, U+FFFE, U+FFFF) as spaces.
pub(crate) fn xml_attribute(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\u{0}'..='\u{1f}' | '\u{fffe}' | '\u{ffff}' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// The texture, material and meshes of one library object (shared by all its copies).
fn object_assets(
    s: &ObjectSpec,
    mesh: Option<&MeshMjcf>,
    asset_xml: &mut String,
    assets: &mut Vec<(String, Vec<u8>)>,
) {
    let name = xml_attribute(&s.name);
    match s.shape.mesh().and_then(|m| m.texture.as_ref()) {
        // A mesh's own texture, mapped by its texture coordinates.
        Some(texture) => {
            assets.push((format!("{}.png", s.name), texture.png.clone()));
            let _ = writeln!(
                asset_xml,
                r#"    <texture name="tex_{name}" type="2d" file="{name}.png"/>"#
            );
        }
        None => {
            let extent_mm = s.shape.half_extents().max() * 2000.0;
            let png = print_texture(&s.appearance, extent_mm, 256, name_seed(&s.name)).to_png();
            // The asset's file name as it is; in the XML, escaped (the loader unescapes it to this).
            assets.push((format!("{}.png", s.name), png));
            let _ = writeln!(
                asset_xml,
                r#"    <texture name="tex_{name}" type="cube" file="{name}.png"/>"#
            );
        }
    }
    let _ = writeln!(
        asset_xml,
        r#"    <material name="mat_{name}" texture="tex_{name}" specular="{:.3}" shininess="{:.3}" rgba="1 1 1 1"/>"#,
        s.appearance.specular,
        0.2 + 0.7 * s.appearance.specular
    );
    match &s.shape {
        Shape::Box { .. } | Shape::Cylinder { .. } => {}
        Shape::Superellipsoid { size_m, exponent } => {
            let mesh = superellipsoid(*size_m, *exponent, 48, 24);
            let _ = writeln!(
                asset_xml,
                r#"    <mesh name="mesh_{name}" vertex="{}" face="{}"/>"#,
                mesh.vertex_attr(),
                mesh.face_attr()
            );
        }
        Shape::Revolved { profile } => {
            for (i, mesh) in revolved_frusta(profile, 40).iter().enumerate() {
                let _ = writeln!(
                    asset_xml,
                    r#"    <mesh name="mesh_{name}_{i}" vertex="{}" face="{}"/>"#,
                    mesh.vertex_attr(),
                    mesh.face_attr()
                );
            }
        }
        Shape::Mesh { .. } => {
            let Some(m) = mesh else { return };
            let _ = writeln!(asset_xml, r#"    <mesh name="mesh_{name}_visual"{}/>"#, m.visual);
            for (i, part) in m.part_vertices.iter().enumerate() {
                let _ = writeln!(asset_xml, r#"    <mesh name="mesh_{name}_{i}" vertex="{part}"/>"#);
            }
        }
    }
}

/// The body of one placed object (its assets written by [`object_assets`]).
fn object_body(obj: &PlacedObject, mesh: Option<&MeshMjcf>, body_xml: &mut String) {
    let s = &obj.spec;
    let name = xml_attribute(&s.name);
    let instance = xml_attribute(&obj.instance);
    let c = &s.contact;
    let common = format!(
        r#"group="{OBJECT_GROUP}" material="mat_{name}" friction="{:.3} 0.005 0.0001" solref="{:.4} {:.3}" solimp="{:.3} {:.3} {:.4}" condim="4""#,
        c.friction, c.solref[0], c.solref[1], c.solimp[0], c.solimp[1], c.solimp[2]
    );
    let t = obj.pose.translation.vector;
    let _ = writeln!(
        body_xml,
        r#"    <body name="obj_{instance}" pos="{:.6} {:.6} 0" quat="{}">"#,
        t.x,
        t.y,
        quat(&obj.pose.rotation)
    );
    let _ = writeln!(body_xml, r#"      <freejoint name="obj_{instance}_free"/>"#);
    // Mass is given for the whole object: with several geoms, shared by volume via density.
    match &s.shape {
        Shape::Box { size_m } => {
            let _ = writeln!(
                body_xml,
                r#"      <geom name="obj_{instance}" type="box" pos="0 0 {:.6}" size="{:.6} {:.6} {:.6}" mass="{:.6}" {common}/>"#,
                size_m[2] / 2.0,
                size_m[0] / 2.0,
                size_m[1] / 2.0,
                size_m[2] / 2.0,
                s.mass_kg()
            );
        }
        Shape::Cylinder { diameter_m, height_m } => {
            let _ = writeln!(
                body_xml,
                r#"      <geom name="obj_{instance}" type="cylinder" pos="0 0 {:.6}" size="{:.6} {:.6}" mass="{:.6}" {common}/>"#,
                height_m / 2.0,
                diameter_m / 2.0,
                height_m / 2.0,
                s.mass_kg()
            );
        }
        Shape::Superellipsoid { .. } => {
            let _ = writeln!(
                body_xml,
                r#"      <geom name="obj_{instance}" type="mesh" mesh="mesh_{name}" mass="{:.6}" {common}/>"#,
                s.mass_kg()
            );
        }
        Shape::Revolved { profile } => {
            let volumes: Vec<f64> = profile
                .windows(2)
                .map(|w| {
                    let (h, r0, r1) = (w[1][0] - w[0][0], w[0][1], w[1][1]);
                    std::f64::consts::PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1)
                })
                .collect();
            let total: f64 = volumes.iter().sum();
            for (i, volume) in volumes.iter().enumerate() {
                let _ = writeln!(
                    body_xml,
                    r#"      <geom name="obj_{instance}_{i}" type="mesh" mesh="mesh_{name}_{i}" mass="{:.6}" {common}/>"#,
                    s.mass_kg() * volume / total
                );
            }
        }
        Shape::Mesh { .. } => {
            // Seen (laser, cameras), not collided: the visual mesh with its texture.
            let _ = writeln!(
                body_xml,
                r#"    <geom name="obj_{instance}_visual" type="mesh" mesh="mesh_{name}_visual" group="{OBJECT_GROUP}" material="mat_{name}" contype="0" conaffinity="0" mass="0"/>"#
            );
            // Collided, not seen: one convex geom per part, the mass shared by volume.
            let volumes = mesh.map_or(&[][..], |m| m.volumes.as_slice());
            let total: f64 = volumes.iter().sum();
            let contact = format!(
                r#"group="{PARTS_GROUP}" rgba="0.5 0.5 0.5 0.3" friction="{:.3} 0.005 0.0001" solref="{:.4} {:.3}" solimp="{:.3} {:.3} {:.4}" condim="4""#,
                c.friction, c.solref[0], c.solref[1], c.solimp[0], c.solimp[1], c.solimp[2]
            );
            for (i, volume) in volumes.iter().enumerate() {
                let _ = writeln!(
                    body_xml,
                    r#"      <geom name="obj_{instance}_{i}" type="mesh" mesh="mesh_{name}_{i}" mass="{:.9}" {contact}/>"#,
                    s.mass_kg() * volume / total
                );
            }
        }
    }
    let _ = writeln!(body_xml, "    </body>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use mujoco_rs::prelude::{MjModel, MjtObjBase};
    use proptest::prelude::*;

    /// The model's name: MuJoCo keeps it first in the names blob.
    fn model_name(model: &MjModel) -> String {
        let names: Vec<u8> = model.names().iter().map(|&c| c as u8).collect();
        let end = names.iter().position(|&c| c == 0).unwrap_or(names.len());
        String::from_utf8(names[..end].to_vec()).unwrap()
    }

    /// A one-body model whose model, body and geom names are `name` (escaped).
    fn named_model(name: &str) -> MjModel {
        let n = xml_attribute(name);
        let xml = format!(
            r#"<mujoco model="{n}"><worldbody><body name="{n}"><geom name="{n}" size="0.1"/></body></worldbody></mujoco>"#
        );
        MjModel::from_xml_string(&xml).unwrap_or_else(|e| panic!("{e:?}\n{xml}"))
    }

    #[test]
    fn xml_attribute_escapes_the_five_markup_characters() {
        assert_eq!(xml_attribute("a&b<c>d\"e'f"), "a&amp;b&lt;c&gt;d&quot;e&apos;f");
        assert_eq!(xml_attribute("&amp;"), "&amp;amp;");
        assert_eq!(xml_attribute("Dextro#2 é"), "Dextro#2 é");
        assert_eq!(xml_attribute("a\tb\nc\rd"), "a&#9;b&#10;c&#13;d");
        assert_eq!(xml_attribute("a\u{1}b\u{0}c\u{ffff}"), "a b c ");
    }

    #[test]
    fn a_name_with_markup_characters_round_trips_through_mujocos_loader() {
        let name = r#"<b>&"it's"</b>"#;
        let model = named_model(name);
        assert_eq!(model_name(&model), name);
        assert_eq!(model.name_to_id(MjtObjBase::mjOBJ_BODY, name), Some(1));
        assert_eq!(model.id_to_name(MjtObjBase::mjOBJ_GEOM, 0), Some(name));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Any name XML can carry reads back from MuJoCo exactly as given.
        #[test]
        fn escaped_names_read_back_unchanged(name in "[a-zA-Z0-9 <>&\"'#;=/é\t\n\r]{1,24}") {
            let model = named_model(&name);
            prop_assert_eq!(model_name(&model), name.clone());
            prop_assert_eq!(model.id_to_name(MjtObjBase::mjOBJ_BODY, 1), Some(name.as_str()));
            prop_assert_eq!(model.name_to_id(MjtObjBase::mjOBJ_GEOM, &name), Some(0));
        }
    }
}
