//! Executing a grasp plan in MuJoCo: IK, motion, approach/close/lift/hold, outcome.

pub mod ik;
pub mod motion;
pub mod outcome;
pub mod reach;
pub mod settle;
pub mod trial;

pub use outcome::Outcome;
