//! Executing a grasp plan in MuJoCo: IK, motion, approach/close/lift/hold, outcome.

pub mod ik;
pub mod motion;
pub(crate) mod outcome;
pub mod reach;
pub mod robot_trial;
pub mod settle;

pub use outcome::Outcome;
