//! graspsim: plan grasps on unknown objects from single-view 2.5D point clouds (Richtsfeld &
//! Vincze, "Robotic Grasping of Unknown Objects") and test them in a headless MuJoCo world.
//!
//! As a library, the planner takes any cloud (`examples/plan_file.rs`; it builds with
//! `--no-default-features`, i.e. without MuJoCo):
//!
//! ```no_run
#![doc = include_str!("../examples/plan_file.rs")]
//! ```
//!
//! # Examples
//!
//! Plan grasps on a real table-top scan (the haf_grasping repository's, shipped in
//! `tests/data/real/`: robot frame, z up, metres, the table near z = 0) with the paper's planner
//! and the shipped hand:
//!
//! ```
//! use graspsim::grasp::GripperSpec;
//! use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = Path::new(env!("CARGO_MANIFEST_DIR"))
//!     .join("tests/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd");
//! let cloud = graspsim::io::read_cloud(&path)?;
//! let gripper = GripperSpec::default_hand();
//! let plan = PaperPlanner::default().plan(&cloud, &gripper)?;
//!
//! // The table was found (normal up) and several objects stand on it, each with two contact
//! // points in the cloud's frame and the opening they need.
//! assert!(plan.table.expect("a table").normal.z > 0.99);
//! assert!(plan.objects.len() >= 6, "{} objects", plan.objects.len());
//! for object in plan.objects.iter().filter(|o| o.grasp.feasible) {
//!     let g = &object.grasp;
//!     assert!(g.width_m <= gripper.max_opening_m);
//!     assert!(g.p1.z > 0.0 && g.p2.z > 0.0); // above the table
//! }
//! assert!(plan.objects.iter().any(|o| o.grasp.feasible));
//! # Ok(())
//! # }
//! ```
//!
//! The modules hold more, each with its own examples: reading and writing clouds ([`io`]),
//! building clouds and synthetic scenes ([`cloud`]), the planners and their segmentation
//! ([`grasp`]), segmentation labels and their scores ([`segment::labels`],
//! [`report::segscore`]), the plan figure ([`plan_figure`]), `--set` overrides ([`overrides`]),
//! ICP ([`register`]) and, with the `sim` feature, the scene's MuJoCo model (`world`), the
//! sensors (`sensor`), one trial and a whole campaign (`campaign`), and their summary
//! (`report::summary`).
//!
//! Modules from the bottom layer up (each imports only the ones before it; `docs/DESIGN.md` has
//! the order and `tests/layers.rs` checks it): [`math`] (frames, units), [`error`],
//! [`validate`] (every loader's checks), `overrides`, `heap`, `pool`, [`geometry`] (planar hull,
//! camera models), [`cloud`], [`io`] (PLY/PCD), [`segment`], [`register`] (ICP), [`grasp`] (the
//! planner) and [`plan_figure`]: the planner, pure Rust. With the `sim` feature (the default)
//! above them: `world` (scenes → MuJoCo), `sensor` (laser, stereo), `exec` (IK, motion,
//! lift-and-hold trials), `campaign` and [`report`] (whose [`report::segscore`] and
//! [`report::paper`] need no simulator).

#![warn(missing_docs, unreachable_pub)]

pub mod math;

pub mod error;
pub mod validate;

pub mod overrides;

pub mod heap;
pub(crate) mod pool;

pub mod geometry;

pub mod cloud;
pub mod io;

pub mod segment;

pub mod register;

pub mod grasp;
pub mod plan_figure;

#[cfg(feature = "sim")]
pub mod world;

#[cfg(feature = "sim")]
pub mod sensor;

#[cfg(feature = "sim")]
pub mod exec;

#[cfg(feature = "sim")]
pub mod campaign;

pub mod report;

pub use error::{Error, Result};
