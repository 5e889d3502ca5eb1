//! The simulated world: the object library, the fixed lab, scene files, and their MuJoCo model.
//!
//! [`Models`] is everything under `models/` (read once); [`CompiledScene`] is one scene as a
//! MuJoCo model (constant, shared by all trials of that scene) plus what the sensors need to know
//! about each geom. Trials make their own `MjData` from it.
//!
//! # Examples
//!
//! Load the shipped models, read a scene of the paper, compile it into a MuJoCo model and let
//! its objects settle on the table with the arm at home (headless: no renderer needed).
//!
//! ```
//! use graspsim::exec::robot_trial::TrialSettings;
//! use graspsim::exec::settle::settled_data;
//! use graspsim::world::{Models, Scene};
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let models = Models::load_default()?; // models/: objects, world.toml, grippers/, the arm
//! let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s01.toml");
//! let scene = Scene::load(&path, &models.library, &models.world)?;
//! assert_eq!(scene.instance_names(), ["Dextro", "Yippi"]);
//! // World frame, metres, z up: Dextro's footprint centre at (-0.02, -0.06) on the table (z = 0).
//! let placed = scene.objects[0].pose.translation.vector;
//! assert_eq!((placed.x, placed.y, placed.z), (-0.02, -0.06, 0.0));
//!
//! let compiled = models.compile(&scene)?;
//! assert_eq!(compiled.objects.len(), 2); // one MuJoCo body per placed object
//! let data = settled_data(&compiled, &TrialSettings::default().home_q, 0.3)?;
//! let settled = compiled.body_pose(&data, compiled.objects[0].body).translation.vector;
//! assert!((settled.xy() - placed.xy()).norm() < 0.001, "Dextro stays where it was put");
//! # Ok(())
//! # }
//! ```

pub mod arm;
pub mod config;
pub mod decompose;
pub(crate) mod mesh;
pub mod mesh_file;
pub mod mjcf;
pub mod mjlog;
pub mod objects;
pub mod optics;
pub mod physics;
pub mod robot_index;
pub mod scene;
pub mod section;
pub mod shipped;
pub(crate) mod texture;

use crate::error::{Error, Result};
use crate::geometry::camera::StereoRig;
use crate::grasp::gripper::GripperSpec;
use crate::math::{Iso3, Point3, Vector3};
use crate::overrides::Overrides;
use mujoco_rs::prelude::*;
use std::path::{Path, PathBuf};

/// Name of the MJCF camera that only the figures use ([`config::FigureCameraConfig`]).
pub(crate) const FIGURE_CAMERA: &str = "figure_view";

pub use config::{CalibrationComponent, CalibrationError, CalibrationErrorModel, WorldConfig};
pub use objects::{ObjectLibrary, ObjectSpec, Shape};
pub use optics::SurfaceOptics;
pub use robot_index::{ArmIndex, RobotIndex, RobotIndexError};
pub use scene::{PlacedObject, Scene};

/// The directory of the shipped models (`models/` beside Cargo.toml).
pub fn default_models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// Everything under `models/`: objects, lab, hand, arm.
#[derive(Debug, Clone)]
pub struct Models {
    /// The ten objects.
    pub library: ObjectLibrary,
    /// Table, arm base, sensor rig.
    pub world: WorldConfig,
    /// The calliper hand.
    pub gripper: GripperSpec,
    /// The 7-DOF arm (from its URDF).
    pub arm: arm::ArmModel,
    /// The MJCF `<option>` of every compiled scene ([`physics::PhysicsSettings::default`] when
    /// loaded; a caller may change it before compiling).
    pub physics: physics::PhysicsSettings,
    /// Where they were read from.
    pub dir: PathBuf,
    /// The folder of the convex-decomposition cache ([`decompose::default_cache_dir`] when
    /// loaded; `None`: decompositions are computed, kept in memory, never written).
    pub mesh_cache: Option<PathBuf>,
}

impl Models {
    /// Reads and validates `dir/objects/*.toml`, `dir/world.toml`, the gripper it names
    /// (`dir/grippers/NAME.toml` and its URDF) and the arm URDF.
    ///
    /// # Errors
    /// The first file that does not load, naming the file and the field.
    pub fn load(dir: &Path) -> Result<Models> {
        let library = ObjectLibrary::load_dir(&dir.join("objects"))?;
        let world = WorldConfig::load(&dir.join("world.toml"))?;
        let gripper = GripperSpec::load_named(dir, &world.arm.gripper)?;
        let arm = arm::ArmModel::load(&dir.join(&world.arm.urdf))?;
        Ok(Models {
            library,
            world,
            gripper,
            arm,
            physics: physics::PhysicsSettings::default(),
            dir: dir.to_path_buf(),
            mesh_cache: decompose::default_cache_dir(),
        })
    }

    /// As [`Models::load`], with `--set` overrides applied to the TOML documents before they are
    /// deserialised and validated (see [`crate::overrides`]): `gripper.` keys to the gripper's
    /// `grippers/NAME.toml`,
    /// `world.` keys to `world.toml`, `objects.<Name>.` keys to the object file of that `name`
    /// (`objects.*.`: every object file). `campaign.` keys are ignored here.
    ///
    /// # Errors
    /// As [`Models::load`]; an override that does not fit its file, or an `objects.<Name>.` key
    /// naming no object, is an [`Error::Invalid`] naming the file and the key.
    pub fn load_with(dir: &Path, overrides: &Overrides) -> Result<Models> {
        use crate::overrides::{Target, object_file_name};
        if overrides.is_empty() {
            return Models::load(dir);
        }
        let objects_dir = dir.join("objects");
        let load_object = |path: &Path| -> Result<ObjectSpec> {
            let name = object_file_name(path);
            let applies = |t: &Target| match (t, &name) {
                (Target::Objects(sel), Some(n)) => sel.matches(n),
                _ => false,
            };
            overrides.load(path, applies, ObjectSpec::validate)
        };
        let library = ObjectLibrary::load_dir_with(&objects_dir, &load_object)?;
        overrides.check_object_names(&objects_dir, library.objects.keys())?;
        let world = overrides.load(
            &dir.join("world.toml"),
            |t| *t == Target::World,
            WorldConfig::validate,
        )?;
        let gripper_path = GripperSpec::named_path(dir, &world.arm.gripper)?;
        let gripper_file: crate::grasp::gripper::GripperFile = overrides.load(
            &gripper_path,
            |t| *t == Target::Gripper,
            crate::grasp::gripper::GripperFile::validate,
        )?;
        let gripper = GripperSpec::compile(&gripper_path, &gripper_file)?;
        let arm = arm::ArmModel::load(&dir.join(&world.arm.urdf))?;
        Ok(Models {
            library,
            world,
            gripper,
            arm,
            physics: physics::PhysicsSettings::default(),
            dir: dir.to_path_buf(),
            mesh_cache: decompose::default_cache_dir(),
        })
    }

    /// The shipped models.
    pub fn load_default() -> Result<Models> {
        Models::load(&default_models_dir())
    }

    /// The stereo rig at its true pose.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `world.toml` when the image size or field of view is unusable.
    pub fn stereo_rig(&self) -> Result<StereoRig> {
        let s = &self.world.stereo;
        let path = self.dir.join("world.toml");
        let intrinsics = crate::geometry::camera::PinholeIntrinsics::from_fovy(s.width, s.height, s.fovy_deg)
            .map_err(|e| Error::invalid(&path, "stereo", e.to_string()))?;
        let rig = StereoRig {
            intrinsics,
            baseline_m: s.baseline_m,
            toe_in_deg: s.toe_in_deg,
            pose: self.world.stereo_rig_pose(),
        };
        rig.validate()
            .map_err(|e| Error::invalid(&path, "stereo", e.to_string()))?;
        Ok(rig)
    }

    /// The scene's MJCF: the arm and hand from the URDF and the gripper file, the lab, the objects.
    ///
    /// # Errors
    /// An unusable stereo rig in `world.toml`.
    ///
    /// # Examples
    ///
    /// What `graspsim scene FILE --mjcf OUT.xml` does: the XML with its assets (texture PNGs)
    /// beside it, which MuJoCo's own tools open.
    ///
    /// ```
    /// use graspsim::world::{Models, Scene};
    /// use mujoco_rs::prelude::{MjModel, MjtObjBase};
    /// use std::path::Path;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let models = Models::load_default()?;
    /// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s02.toml");
    /// let scene = Scene::load(&path, &models.library, &models.world)?;
    /// let mjcf = models.scene_mjcf(&scene)?;
    ///
    /// let dir = tempfile::tempdir()?;
    /// std::fs::write(dir.path().join("scene.xml"), &mjcf.xml)?;
    /// for (name, bytes) in &mjcf.assets {
    ///     std::fs::write(dir.path().join(name), bytes)?;
    /// }
    /// let model = MjModel::from_xml(dir.path().join("scene.xml"))?;
    /// for object in &scene.objects {
    ///     let body = format!("obj_{}", object.instance); // each object's body
    ///     assert!(model.name_to_id(MjtObjBase::mjOBJ_BODY, &body).is_some(), "{body}");
    /// }
    /// for camera in ["stereo_left", "stereo_right"] {
    ///     assert!(model.name_to_id(MjtObjBase::mjOBJ_CAMERA, camera).is_some());
    /// }
    /// # Ok(())
    /// # }
    /// ```
    pub fn scene_mjcf(&self, scene: &Scene) -> Result<mjcf::MjcfScene> {
        let robot = arm::arm_mjcf(&self.arm, &self.gripper, &self.world.arm_base_pose());
        let robot_xml = mjcf::RobotXml {
            worldbody: robot.worldbody,
            actuators: robot.actuators,
            contact: robot.contact_excludes,
            defaults: robot.defaults,
            equality: robot.equality,
        };
        let rig = self.stereo_rig()?;
        let fovy = self.world.stereo.fovy_deg;
        let cameras = [
            mjcf::CameraSpec {
                name: "stereo_left".into(),
                cv_pose: rig.left_camera_pose(),
                fovy_deg: fovy,
            },
            mjcf::CameraSpec {
                name: "stereo_right".into(),
                cv_pose: rig.right_camera_pose(),
                fovy_deg: fovy,
            },
            // Not a sensor: the figures' view of the gripper at the object.
            mjcf::CameraSpec {
                name: FIGURE_CAMERA.into(),
                cv_pose: self.world.figure_camera.cv_pose().ok_or_else(|| {
                    Error::invalid(
                        self.dir.join("world.toml"),
                        "figure_camera.look_at_m",
                        "a point away from figure_camera.position_m and not straight above or below it"
                            .to_string(),
                    )
                })?,
                fovy_deg: self.world.figure_camera.fovy_deg,
            },
        ];
        let option = self.physics.option_mjcf();
        let mut parts = mjcf::MeshParts::new();
        for obj in &scene.objects {
            if let Some(mesh) = obj.spec.shape.mesh()
                && !parts.contains_key(&obj.spec.name)
            {
                let p = decompose::convex_parts(mesh, self.mesh_cache.as_deref());
                parts.insert(obj.spec.name.clone(), p);
            }
        }
        Ok(mjcf::scene_mjcf(
            scene,
            &self.world,
            &robot_xml,
            &cameras,
            &option,
            &parts,
        ))
    }

    /// Compiles a scene into a MuJoCo model.
    ///
    /// # Errors
    /// [`Error::Mujoco`] when MuJoCo rejects the generated model (a bug, or a bad model file);
    /// [`Error::Simulator`] with a [`RobotIndexError`] when the model lacks a name of the robot.
    pub fn compile(&self, scene: &Scene) -> Result<CompiledScene> {
        let mjcf = self.scene_mjcf(scene)?;
        let model = load_mjcf(&mjcf)?;
        let mut objects = Vec::new();
        for obj in &scene.objects {
            let name = format!("obj_{}", obj.instance);
            let body = model
                .name_to_id(MjtObjBase::mjOBJ_BODY, &name)
                .ok_or_else(|| Error::Mujoco(format!("compiled scene lacks body {name}")))?;
            objects.push(ObjectBody {
                name: obj.instance.clone(),
                body,
            });
        }
        let optics = geom_optics(&model, scene, &objects);
        let robot = RobotIndex::resolve(&model)?;
        Ok(CompiledScene {
            scene: scene.clone(),
            robot,
            model,
            optics,
            objects,
            mjcf,
        })
    }
}

/// Loads generated MJCF (with its assets) through a MuJoCo virtual file system.
pub fn load_mjcf(mjcf: &mjcf::MjcfScene) -> Result<MjModel> {
    mjlog::install();
    let mut vfs = mujoco_rs::wrappers::mj_auxiliary::MjVfs::new();
    vfs.add_from_buffer("scene.xml", mjcf.xml.as_bytes())
        .map_err(|e| Error::Mujoco(format!("vfs: {e:?}")))?;
    for (name, bytes) in &mjcf.assets {
        vfs.add_from_buffer(name, bytes)
            .map_err(|e| Error::Mujoco(format!("vfs {name}: {e:?}")))?;
    }
    MjModel::from_xml_vfs("scene.xml", &vfs).map_err(|e| Error::Mujoco(format!("scene.xml: {e}")))
}

/// An object's body in the compiled model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectBody {
    /// Instance name in the scene (`Dextro`, `Dextro#2`; see [`scene`]).
    pub name: String,
    /// MuJoCo body id.
    pub body: usize,
}

/// One scene as a MuJoCo model plus the sensors' view of each geom.
#[derive(Debug)]
pub struct CompiledScene {
    /// The scene.
    pub scene: Scene,
    /// The compiled model (constant; make one `MjData` per trial).
    pub model: MjModel,
    /// Where the robot lives in `model`, resolved once at compile time.
    pub robot: RobotIndex,
    /// Optics per geom id.
    pub optics: Vec<SurfaceOptics>,
    /// Object bodies, in scene order.
    pub objects: Vec<ObjectBody>,
    /// The MJCF it was compiled from.
    pub mjcf: mjcf::MjcfScene,
}

impl CompiledScene {
    /// The optimal grasp of the object of that instance name in the world at its placed pose:
    /// centre, its optimal axes (empty for a round object: every horizontal axis through its
    /// centre line), the needed opening (metres).
    pub(crate) fn optimal_grasp_world(&self, name: &str) -> Option<(Point3, Vec<Vector3>, f64)> {
        let obj = self.scene.object(name)?;
        let local = obj.spec.optimal_grasp_local();
        Some((
            obj.pose * local.centre,
            obj.spec
                .optimal_axes_local()
                .iter()
                .map(|a| obj.pose.rotation * a)
                .collect(),
            local.width_m,
        ))
    }

    /// The role of every geom id (table, object `i`, other).
    pub fn geom_roles(&self) -> Vec<GeomRole> {
        geom_roles(&self.model, &self.objects)
    }

    /// The point label of every geom id (see [`GeomRole::label`]): 0 robot and other, 1 table,
    /// 2.. the scene's objects in scene order.
    pub(crate) fn geom_labels(&self) -> Vec<u32> {
        self.geom_roles().into_iter().map(GeomRole::label).collect()
    }

    /// The body pose of an object in `data` (after stepping).
    pub fn body_pose(&self, data: &MjData<&MjModel>, body: usize) -> Iso3 {
        let p = data.xpos()[body];
        let q = data.xquat()[body];
        Iso3::from_parts(
            Vector3::new(p[0], p[1], p[2]).into(),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }
}

/// What a geom of a compiled scene is, for the sensors' ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomRole {
    /// The table (top and legs).
    Table,
    /// The scene's object of this index (scene order).
    Object(usize),
    /// Anything else: the robot, sensor sites.
    Other,
}

/// The point labels of a scan's ground truth: the same convention as the planner's labels.
pub(crate) use crate::segment::labels::{LABEL_FIRST_OBJECT, LABEL_NONE, LABEL_TABLE};

impl GeomRole {
    /// The point label of a geom of this role: `LABEL_NONE`, `LABEL_TABLE` or
    /// `LABEL_FIRST_OBJECT` + the object's index in the scene.
    pub fn label(self) -> u32 {
        match self {
            GeomRole::Table => LABEL_TABLE,
            GeomRole::Object(i) => LABEL_FIRST_OBJECT + u32::try_from(i).unwrap_or(u32::MAX - 2),
            GeomRole::Other => LABEL_NONE,
        }
    }
}

/// The role of every geom id: table geoms by name (`table_*`), object geoms by their body (one
/// body per placed object), the rest [`GeomRole::Other`].
fn geom_roles(model: &MjModel, objects: &[ObjectBody]) -> Vec<GeomRole> {
    let body_of = model.geom_bodyid();
    (0..model.ngeom() as usize)
        .map(|id| {
            let body = body_of[id] as usize;
            if let Some(i) = objects.iter().position(|o| o.body == body) {
                GeomRole::Object(i)
            } else if geom_name(model, id).is_some_and(|n| n.starts_with("table")) {
                GeomRole::Table
            } else {
                GeomRole::Other
            }
        })
        .collect()
}

/// Optics of every geom: objects from their library entry, the table blue (invisible to the red
/// laser), robot parts grey.
fn geom_optics(model: &MjModel, scene: &Scene, objects: &[ObjectBody]) -> Vec<SurfaceOptics> {
    geom_roles(model, objects)
        .into_iter()
        .map(|role| match role {
            GeomRole::Table => SurfaceOptics::INVISIBLE_TO_LASER,
            GeomRole::Object(i) => scene.objects[i].spec.optics,
            GeomRole::Other => SurfaceOptics::ROBOT,
        })
        .collect()
}

/// The name of a geom, if it has one.
pub(crate) fn geom_name(model: &MjModel, id: usize) -> Option<String> {
    model
        .id_to_name(MjtObjBase::mjOBJ_GEOM, id)
        .filter(|s| !s.is_empty())
        .map(str::to_string)
}
