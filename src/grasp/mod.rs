//! Grasp points (the paper's convex-hull method, Sec. 4), grasp pose (the rotation sweep, Sec. 5),
//! the gripper model and its collision checks, the planners (built in, or external processes
//! spoken to in JSON lines), and the plan they produce.

pub mod collision;
pub mod external;
pub mod gripper;
pub mod plan;
pub mod planner;
pub mod points;
pub mod pose;

pub use gripper::{GripperSpec, HandPart, HandShape};
pub use plan::{
    BoundingBox, FrontEndReport, Grasp, GraspPlan, InfeasibleReason, ObjectPlan, PlaneRecord, StageTimings,
};
