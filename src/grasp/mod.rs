//! Grasp points (the paper's convex-hull method, Sec. 4), grasp pose (the rotation sweep, Sec. 5),
//! the gripper model and its collision checks, the planners (built in, or external processes
//! spoken to in JSON lines), and the plan they produce.
//!
//! # Examples
//!
//! Plan a grasp with the paper's planner ([`planner::PaperPlanner`], through the
//! [`planner::GraspPlanner`] trait) on a synthetic scan of one box standing on a table. The cloud
//! is in the world frame (metres, z up, the table top at z = 0); so is the plan.
//!
//! ```
//! use graspsim::cloud::synthetic::{SyntheticObject, SyntheticSettings, SyntheticShape, synthetic_scene};
//! use graspsim::grasp::GripperSpec;
//! use graspsim::grasp::planner::{GraspPlanner, PaperPlanner, PlannerSettings};
//! use graspsim::math::Vector3;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A box 6 cm along x, 4 cm along y, 10 cm tall at the table's centre, scanned from
//! // (0, -0.6, 0.7) m (the default viewpoint): 20 000 points with 1 mm range noise.
//! let shape = SyntheticShape::Box { half_extents: Vector3::new(0.03, 0.02, 0.05) };
//! let objects = [SyntheticObject::standing("box", shape, 0.0, 0.0, 0.0)];
//! let cloud = synthetic_scene(20_000, &objects, &SyntheticSettings::default(), 7);
//!
//! // The default is the paper's Equ. 2 over every hull line, which on a 2.5D view may take the
//! // chord across the unseen back (docs/fidelity.md); here the edge rule before issue 23, its
//! // three departures switched on: only seen edges, inner edges first, distance to the segment.
//! let mut settings = PlannerSettings::default();
//! settings.points.require_supported_edges = true;
//! settings.points.prefer_inner_edges = true;
//! settings.points.edge_distance_to_segment = true;
//! let plan = PaperPlanner::new(settings).plan(&cloud, &GripperSpec::default_hand())?;
//! assert_eq!(plan.objects.len(), 1);
//! let grasp = &plan.objects[0].grasp;
//! // The hand closes across the box's 4 cm side (along y), within a few millimetres.
//! assert!(grasp.feasible);
//! assert!((grasp.width_m - 0.04).abs() < 0.005, "width {} m", grasp.width_m);
//! assert!(grasp.axis.y.abs() > 0.95, "axis {:?}", grasp.axis);
//! // The table was found by RANSAC: its normal is the world's +z.
//! assert!(plan.table.expect("a table").normal.z > 0.99);
//! # Ok(())
//! # }
//! ```
//!
//! The simple baseline ([`planner::CentroidAxisPlanner`]) runs on the same front end; any shipped
//! planner can also be made by name ([`planner::planner_by_name`]), as campaign files name them.
//!
//! ```
//! use graspsim::cloud::synthetic::synthetic_table_scene;
//! use graspsim::grasp::GripperSpec;
//! use graspsim::grasp::planner::{CentroidAxisPlanner, GraspPlanner, PlannerSettings, planner_by_name};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // Five objects (three boxes, two cylinders) on a table, world frame, metres.
//! let (cloud, truth) = synthetic_table_scene(30_000, 1);
//! let gripper = GripperSpec::default_hand();
//! let plan = CentroidAxisPlanner::default().plan(&cloud, &gripper)?;
//! assert_eq!(plan.objects.len(), truth.len());
//! for object in &plan.objects {
//!     // Every grasp closes horizontally, within the hand's 10 cm opening.
//!     let g = &object.grasp;
//!     assert!(g.axis.z.abs() < 0.1 && g.width_m < gripper.max_opening_m);
//! }
//! let by_name = planner_by_name("centroid_axis", PlannerSettings::default()).expect("shipped");
//! assert_eq!(by_name.name(), "centroid_axis");
//! assert_eq!(by_name.plan(&cloud, &gripper)?.objects, plan.objects);
//! # Ok(())
//! # }
//! ```
//!
//! What the planner segmented: [`planner::GraspPlanner::plan_with_segments`] also returns the
//! points of each object ([`planner::PlanSegments`]), and [`planner::PlanSegments::labels`]
//! turns them into one label per input point (0 removed, 1 table, 2 + k the plan's object k;
//! see [`crate::segment::labels`]), as `graspsim plan --labels` writes them.
//!
//! ```
//! use graspsim::cloud::synthetic::synthetic_table_scene;
//! use graspsim::grasp::GripperSpec;
//! use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let (cloud, _) = synthetic_table_scene(30_000, 3);
//! let planner = PaperPlanner::default();
//! let (plan, segments) = planner.plan_with_segments(&cloud, &GripperSpec::default_hand())?;
//! let labels = segments.expect("a built-in planner knows its segments").labels(&cloud);
//! assert_eq!(labels.len(), cloud.len());
//! // Every object of the plan labels its points 2 + k; most of the rest is table (1).
//! for k in 0..plan.objects.len() as u32 {
//!     assert!(labels.iter().any(|&l| l == 2 + k));
//! }
//! let table = labels.iter().filter(|&&l| l == 1).count();
//! assert!(table > cloud.len() / 2, "{table} table points of {}", cloud.len());
//! # Ok(())
//! # }
//! ```

pub mod collision;
pub mod external;
pub mod gripper;
pub mod plan;
pub mod planner;
pub mod points;
pub mod pose;
pub mod process_group;

pub use gripper::{GripperFile, GripperSpec, HandPart, HandShape};
pub use plan::{
    BoundingBox, FrontEndReport, Grasp, GraspPlan, InfeasibleReason, ObjectPlan, PlaneRecord, StageTimings,
};
