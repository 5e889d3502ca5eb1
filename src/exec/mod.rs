//! Executing a grasp plan in MuJoCo: IK, motion, approach/close/lift/hold, outcome.

pub(crate) mod error;
pub mod ik;
pub mod motion;
pub(crate) mod outcome;
pub mod reach;
pub mod robot_trial;
pub mod settle;

pub use error::ExecError;
pub use outcome::Outcome;
