//! graspsim: plan grasps on unknown objects from single-view 2.5D point clouds (Richtsfeld &
//! Vincze, "Robotic Grasping of Unknown Objects") and test them in a headless MuJoCo world.
//!
//! Modules in pipeline order: [`world`] (scenes → MuJoCo), [`sensor`] (laser, stereo),
//! [`register`] (ICP), [`cloud`] / [`segment`] / [`grasp`] (the planner, pure Rust),
//! [`exec`] (IK, motion, lift-and-hold trials), [`campaign`] and [`report`]; [`io`] reads and
//! writes point-cloud files. Conventions (frames, units) are in [`math`]; every loader checks its
//! numbers and names through [`validate`].

pub mod campaign;
pub mod cloud;
pub mod error;
pub mod exec;
pub mod grasp;
pub mod heap;
pub mod io;
pub mod math;
pub mod overrides;
pub mod pool;
pub mod register;
pub mod report;
pub mod segment;
pub mod sensor;
pub mod validate;
pub mod world;

pub use error::{Error, Result};
