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
