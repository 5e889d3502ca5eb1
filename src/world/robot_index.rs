//! Where the robot lives in a compiled model: the MuJoCo ids and addresses of the arm's joints,
//! actuators and `tcp` site, the fingers, the pads and the robot's geoms, looked up by the names
//! [`crate::world::arm`] writes into the MJCF.
//!
//! MuJoCo's model is constant, so the names are resolved once, when a scene is compiled
//! ([`crate::world::Models::compile`] stores the index in [`crate::world::CompiledScene::robot`]);
//! the settling, IK, motion, reach and trial code take it by reference. The index lives in the
//! world layer because the world owns the names and the compiled scene; the kinematics on it
//! (tcp pose, Jacobian) are `exec::ik`'s, the collision checks `exec::motion`'s.

use mujoco_rs::prelude::{MjData, MjModel, MjtJoint, MjtObjBase};

/// Number of arm joints (`arm_j1` .. `arm_j7`).
pub(crate) const DOF: usize = crate::world::arm::ARM_DOF;

/// Why a model has no robot index: a name the arm, hand or fingers need is missing, or a joint
/// has the wrong kind. A model compiled by [`crate::world::Models::compile`] always has them; a
/// hand-written model must include the arm's MJCF ([`crate::world::arm::arm_mjcf`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RobotIndexError {
    /// No element of that kind and name.
    #[error(
        "no {kind} `{name}` (the model lacks graspsim's arm: build it with world::arm::arm_mjcf or Models::compile)"
    )]
    Missing {
        /// The kind of element (`joint`, `site`, `actuator`, `geom`, `body`).
        kind: &'static str,
        /// Its name.
        name: String,
    },
    /// An arm joint is not a hinge.
    #[error("joint `{joint}` is not a hinge (the arm's joints must be hinges: check models/arm/)")]
    NotAHinge {
        /// The joint's name.
        joint: String,
    },
    /// An arm joint has no limits (lower < upper).
    #[error("joint `{joint}` has no range (give it limits in the arm's URDF under models/arm/)")]
    NoRange {
        /// The joint's name.
        joint: String,
    },
}

impl From<RobotIndexError> for crate::Error {
    fn from(e: RobotIndexError) -> Self {
        crate::Error::simulator(e)
    }
}

impl RobotIndexError {
    /// [`RobotIndexError::Missing`] for an element of MuJoCo type `ty`.
    fn missing(ty: MjtObjBase, name: &str) -> Self {
        let kind = match ty {
            MjtObjBase::mjOBJ_JOINT => "joint",
            MjtObjBase::mjOBJ_SITE => "site",
            MjtObjBase::mjOBJ_ACTUATOR => "actuator",
            MjtObjBase::mjOBJ_GEOM => "geom",
            MjtObjBase::mjOBJ_BODY => "body",
            _ => "element",
        };
        RobotIndexError::Missing {
            kind,
            name: name.to_string(),
        }
    }
}

/// Where the arm lives in a compiled model (resolved once per model).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmIndex {
    /// qpos address of `arm_j1` .. `arm_j7`.
    pub qpos: [usize; DOF],
    /// dof address of `arm_j1` .. `arm_j7`.
    pub dof: [usize; DOF],
    /// Lower joint limits, radians.
    pub lower: [f64; DOF],
    /// Upper joint limits, radians.
    pub upper: [f64; DOF],
    /// Id of the `tcp` site.
    pub tcp_site: usize,
}

impl ArmIndex {
    /// Finds `arm_j1` .. `arm_j7` (hinges with limits) and the `tcp` site.
    ///
    /// # Errors
    /// [`RobotIndexError`] naming the missing or malformed element.
    pub fn resolve(model: &MjModel) -> Result<ArmIndex, RobotIndexError> {
        let mut qpos = [0; DOF];
        let mut dof = [0; DOF];
        let mut lower = [0.0; DOF];
        let mut upper = [0.0; DOF];
        for i in 0..DOF {
            let name = format!("arm_j{}", i + 1);
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &name)
                .ok_or_else(|| RobotIndexError::missing(MjtObjBase::mjOBJ_JOINT, &name))?;
            if model.jnt_type()[id] != MjtJoint::mjJNT_HINGE {
                return Err(RobotIndexError::NotAHinge { joint: name });
            }
            qpos[i] = model.jnt_qposadr()[id] as usize;
            dof[i] = model.jnt_dofadr()[id] as usize;
            let [lo, hi] = model.jnt_range()[id];
            if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
                return Err(RobotIndexError::NoRange { joint: name });
            }
            lower[i] = lo;
            upper[i] = hi;
        }
        let tcp_site = model
            .name_to_id(MjtObjBase::mjOBJ_SITE, "tcp")
            .ok_or_else(|| RobotIndexError::missing(MjtObjBase::mjOBJ_SITE, "tcp"))?;
        Ok(ArmIndex {
            qpos,
            dof,
            lower,
            upper,
            tcp_site,
        })
    }

    /// `q` clamped into the joint limits.
    pub fn clamp(&self, q: &[f64; DOF]) -> [f64; DOF] {
        std::array::from_fn(|i| q[i].clamp(self.lower[i], self.upper[i]))
    }

    /// Writes the arm angles into `data.qpos` (other coordinates untouched).
    pub(crate) fn write_q(&self, data: &mut MjData<&MjModel>, q: &[f64; DOF]) {
        let qpos = data.qpos_mut();
        for i in 0..DOF {
            qpos[self.qpos[i]] = q[i];
        }
    }

    /// Reads the arm angles from `data.qpos`.
    pub(crate) fn read_q(&self, data: &MjData<&MjModel>) -> [f64; DOF] {
        let qpos = data.qpos();
        std::array::from_fn(|i| qpos[self.qpos[i]])
    }
}

/// Where the whole robot (arm, hand, fingers, actuators) lives in a compiled model.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotIndex {
    /// The arm joints and the tcp site.
    pub arm: ArmIndex,
    /// Actuator ids of `arm_a1` .. `arm_a7`.
    pub arm_actuators: [usize; DOF],
    /// qpos addresses of `finger_thumb`, `finger_index`.
    pub finger_qpos: [usize; 2],
    /// dof addresses of `finger_thumb`, `finger_index`.
    pub finger_dof: [usize; 2],
    /// Actuator ids of `grip_thumb`, `grip_index`.
    pub finger_actuators: [usize; 2],
    /// Ranges of `finger_thumb`, `finger_index` (half-openings), metres.
    pub finger_range: [[f64; 2]; 2],
    /// Geom ids of each finger's shapes (the geoms of the body its joint moves: `pad_thumb`,
    /// `pad_thumb_1`, ...): a finger of several shapes (a parallel jaw's base, web and fingertip)
    /// touches with any.
    pub pad_geoms: [Vec<usize>; 2],
    /// Body id of `hand`.
    pub hand_body: usize,
    /// Per geom id: true when the geom belongs to the robot (the `arm_base` subtree).
    pub robot_geom: Vec<bool>,
}

/// Ids of all bodies in the subtree rooted at `root` (including it), as a per-body mask.
pub(crate) fn subtree_mask(model: &MjModel, root: usize) -> Vec<bool> {
    let parent = model.body_parentid();
    (0..parent.len())
        .map(|b| {
            let mut cur = b;
            loop {
                if cur == root {
                    return true;
                }
                if cur == 0 {
                    return false;
                }
                cur = parent[cur] as usize;
            }
        })
        .collect()
}

/// Per geom: true when the geom's body is in `bodies`.
pub(crate) fn geom_mask(model: &MjModel, bodies: &[bool]) -> Vec<bool> {
    model.geom_bodyid().iter().map(|&b| bodies[b as usize]).collect()
}

impl RobotIndex {
    /// Resolves the names of [`crate::world::arm`] in `model`.
    ///
    /// # Errors
    /// [`RobotIndexError`] naming the missing or malformed element.
    pub fn resolve(model: &MjModel) -> Result<RobotIndex, RobotIndexError> {
        let arm = ArmIndex::resolve(model)?;
        let id = |ty: MjtObjBase, name: &str| {
            model
                .name_to_id(ty, name)
                .ok_or_else(|| RobotIndexError::missing(ty, name))
        };
        let mut arm_actuators = [0; DOF];
        for (i, a) in arm_actuators.iter_mut().enumerate() {
            *a = id(MjtObjBase::mjOBJ_ACTUATOR, &format!("arm_a{}", i + 1))?;
        }
        let mut finger_qpos = [0; 2];
        let mut finger_dof = [0; 2];
        let mut finger_actuators = [0; 2];
        let mut finger_range = [[0.0; 2]; 2];
        let mut pad_geoms: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
        for (k, f) in ["thumb", "index"].iter().enumerate() {
            let j = id(MjtObjBase::mjOBJ_JOINT, &format!("finger_{f}"))?;
            finger_qpos[k] = model.jnt_qposadr()[j] as usize;
            finger_dof[k] = model.jnt_dofadr()[j] as usize;
            finger_range[k] = model.jnt_range()[j];
            finger_actuators[k] = id(MjtObjBase::mjOBJ_ACTUATOR, &format!("grip_{f}"))?;
            // Every geom of the body the finger's joint moves (its pad and any further shape).
            id(MjtObjBase::mjOBJ_GEOM, &format!("pad_{f}"))?;
            let finger_body = model.jnt_bodyid()[j];
            let geom_body = model.geom_bodyid();
            pad_geoms[k] = (0..geom_body.len())
                .filter(|&g| geom_body[g] == finger_body)
                .collect();
        }
        let hand_body = id(MjtObjBase::mjOBJ_BODY, "hand")?;
        let base = id(MjtObjBase::mjOBJ_BODY, "arm_base")?;
        let robot_geom = geom_mask(model, &subtree_mask(model, base));
        Ok(RobotIndex {
            arm,
            arm_actuators,
            finger_qpos,
            finger_dof,
            finger_actuators,
            finger_range,
            pad_geoms,
            hand_body,
            robot_geom,
        })
    }

    /// Writes the finger coordinates for a pad opening (metres, split evenly).
    pub(crate) fn write_opening(&self, data: &mut MjData<&MjModel>, opening: f64) {
        let qpos = data.qpos_mut();
        for &a in &self.finger_qpos {
            qpos[a] = 0.5 * opening;
        }
    }

    /// The current pad opening (sum of the finger coordinates), metres.
    pub fn opening(&self, data: &MjData<&MjModel>) -> f64 {
        let qpos = data.qpos();
        qpos[self.finger_qpos[0]] + qpos[self.finger_qpos[1]]
    }

    /// The robot joint furthest beyond its range and by how much (radians for the arm, metres for
    /// the fingers), when any is beyond it by more than `tolerance`.
    pub(crate) fn limit_violation(&self, data: &MjData<&MjModel>, tolerance: f64) -> Option<(String, f64)> {
        let qpos = data.qpos();
        let arm = (0..DOF).map(|i| {
            (
                format!("arm_j{}", i + 1),
                qpos[self.arm.qpos[i]],
                self.arm.lower[i],
                self.arm.upper[i],
            )
        });
        let fingers = ["finger_thumb", "finger_index"].iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                qpos[self.finger_qpos[k]],
                self.finger_range[k][0],
                self.finger_range[k][1],
            )
        });
        arm.chain(fingers)
            .map(|(name, q, lo, hi)| (name, (lo - q).max(q - hi)))
            .filter(|(_, over)| *over > tolerance)
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The first penetrating contact that involves a robot geom in `data`'s contact list.
    pub fn robot_contact(&self, data: &MjData<&MjModel>) -> Option<(usize, usize)> {
        self.robot_contact_ignoring(data, None)
    }

    /// [`RobotIndex::robot_contact`], skipping contacts with a geom marked in `ignore` (per geom id).
    pub(crate) fn robot_contact_ignoring(
        &self,
        data: &MjData<&MjModel>,
        ignore: Option<&[bool]>,
    ) -> Option<(usize, usize)> {
        data.contact().iter().find_map(|c| {
            let (g1, g2) = (c.geom[0], c.geom[1]);
            if g1 < 0 || g2 < 0 || c.exclude != 0 || c.dist >= 0.0 {
                return None;
            }
            let (g1, g2) = (g1 as usize, g2 as usize);
            if ignore
                .is_some_and(|m| m.get(g1).copied().unwrap_or(false) || m.get(g2).copied().unwrap_or(false))
            {
                return None;
            }
            (self.robot_geom[g1] || self.robot_geom[g2]).then_some((g1, g2))
        })
    }

    /// True when both geoms of a contact are the robot's (a self-collision), false when one is the
    /// table or an object.
    pub(crate) fn is_self_contact(&self, pair: (usize, usize)) -> bool {
        self.robot_geom[pair.0] && self.robot_geom[pair.1]
    }
}
