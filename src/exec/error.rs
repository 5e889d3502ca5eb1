//! The robot layer's error: what keeps the world from reaching the state a trial starts from.
//!
//! What happens *inside* a trial (IK failed, collision, slipped, unstable simulation while the
//! robot moves) is not an error but an [`crate::exec::Outcome`]; [`crate::exec::ik::IkFailure`]
//! and [`crate::exec::motion::MotionFailure`] say why a motion could not be planned.

/// Why the scene could not be brought to the state the sensors and the trials start from, or a
/// reachability map could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExecError {
    /// The simulation produced non-finite positions or velocities while the objects settled.
    #[error(
        "scene `{scene}`: simulation unstable while settling (non-finite state): check that no two \
         objects overlap (graspsim scene FILE --mjcf shows them) and that the physics timestep in \
         models/ is not too large"
    )]
    SettleNonFinite {
        /// The scene's name.
        scene: String,
    },
    /// MuJoCo warned (contact buffer full, bad inertia, instability) while the objects settled.
    #[error(
        "scene `{scene}`: simulation unstable while settling ({warnings} MuJoCo warnings, printed \
         above): check that no two objects overlap and that the physics settings in models/ hold \
         the scene"
    )]
    SettleWarnings {
        /// The scene's name.
        scene: String,
        /// How many warnings MuJoCo counted.
        warnings: i32,
    },
}

impl From<ExecError> for crate::Error {
    fn from(e: ExecError) -> Self {
        crate::Error::simulator(e)
    }
}
