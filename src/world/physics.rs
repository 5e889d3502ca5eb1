//! Physics settings for grasp trials: the MJCF `<option>` of the scene and the contact softness
//! of the fingertip pads and of the objects.
//!
//! Why these values (all chosen for stable, repeatable tip grasps, and checked by the tests in
//! `tests/arm_and_trial.rs`):
//! * **timestep 2 ms**: the stiffest element is the pad contact (time constant 5 ms, MuJoCo
//!   wants at least two steps per time constant) and the wrist position servo (ω ≈ 60 rad/s,
//!   ω·dt ≈ 0.12); 2 ms keeps a trial (≈ 12 s simulated) at about 6000 steps.
//! * **integrator implicitfast**: the joint damping, the actuators' `kv` and the finger slide
//!   damping (100 N s/m on a 50 g finger, b·dt/m = 4) are integrated implicitly; explicit Euler
//!   would blow up on the finger damping at this step.
//! * **solver Newton, cone elliptic, impratio 10**: the elliptic cone models Coulomb friction
//!   exactly (the pyramidal one is anisotropic); an impratio of 10 makes friction constraints
//!   ten times stiffer than normal ones, which removes the slow creep of a held object that soft
//!   friction otherwise shows over a 5 s hold. Newton converges in a few iterations on these small
//!   models; `iterations` 100 and `tolerance` 1e-10 are upper bounds, rarely reached.
//! * **noslip_iterations 0**: with impratio 10 and condim 4 pads the held objects do not creep
//!   measurably in 5 s (the hold test checks the final height), so the noslip post-processor,
//!   which costs time and can inject energy, is left off; raise it only when objects creep.
//! * **pads** (`PadContact`): condim 4 (sliding plus torsional friction, so an object pinched
//!   between two pads does not spin about the grasp axis), priority 1 so the pad's friction
//!   (`GripperSpec::finger_friction`) and softness govern pad contacts, solref 5 ms / damping
//!   ratio 1 and solimp 0.95..0.99 over 1 mm: a rubber-like pad that yields about 0.1 mm under
//!   the 40 N grip. MuJoCo's steady-state penetration is force / (effective mass · stiffness),
//!   stiffness ∝ 1/timeconst², independent of solimp; the effective mass includes the finger's
//!   reflected drive inertia (`ArmDrive::finger_armature`, 0.1 kg). With 10 ms and no armature the
//!   pads sank 3.6 mm into a 0.2 kg box and the held box crept 1 cm in 5 s; with these values the
//!   pad separation is within 0.2 mm of the box width.
//! * **objects** ([`ObjectContact`]): cardboard/PET on the table — condim 3, friction 0.6, the
//!   MuJoCo default softness (solref 20 ms) so that resting objects settle without jitter.

use serde::{Deserialize, Serialize};

/// Numerical integrator (MJCF `integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Semi-implicit Euler.
    Euler,
    /// Fourth-order Runge-Kutta.
    Rk4,
    /// Implicit in velocity (full).
    Implicit,
    /// Implicit in velocity without the Coriolis derivatives (recommended by MuJoCo).
    Implicitfast,
}

/// Constraint solver (MJCF `solver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// Projected Gauss-Seidel.
    Pgs,
    /// Conjugate gradient.
    Cg,
    /// Newton.
    Newton,
}

/// Friction cone (MJCF `cone`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cone {
    /// Pyramidal approximation.
    Pyramidal,
    /// Exact elliptic cone.
    Elliptic,
}

/// The scene-wide physics options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PhysicsSettings {
    /// Simulation step, seconds. Default 0.002.
    pub timestep_s: f64,
    /// Integrator. Default `implicitfast`.
    pub integrator: Integrator,
    /// Solver. Default `newton`.
    pub solver: Solver,
    /// Friction cone. Default `elliptic`.
    pub cone: Cone,
    /// Ratio of frictional to normal constraint impedance. Default 10.
    pub impratio: f64,
    /// Maximum solver iterations. Default 100.
    pub iterations: u32,
    /// Maximum line-search iterations (Newton, CG). Default 50.
    pub ls_iterations: u32,
    /// Solver tolerance. Default 1e-10.
    pub tolerance: f64,
    /// Noslip post-processor iterations (0 = off). Default 0.
    pub noslip_iterations: u32,
    /// Gravity, m/s², world frame. Default (0, 0, -9.81).
    pub gravity: [f64; 3],
}

impl Default for PhysicsSettings {
    fn default() -> Self {
        PhysicsSettings {
            timestep_s: 0.002,
            integrator: Integrator::Implicitfast,
            solver: Solver::Newton,
            cone: Cone::Elliptic,
            impratio: 10.0,
            iterations: 100,
            ls_iterations: 50,
            tolerance: 1e-10,
            noslip_iterations: 0,
            gravity: [0.0, 0.0, -9.81],
        }
    }
}

impl PhysicsSettings {
    /// The MJCF `<option .../>` element.
    pub fn option_mjcf(&self) -> String {
        let integrator = match self.integrator {
            Integrator::Euler => "Euler",
            Integrator::Rk4 => "RK4",
            Integrator::Implicit => "implicit",
            Integrator::Implicitfast => "implicitfast",
        };
        let solver = match self.solver {
            Solver::Pgs => "PGS",
            Solver::Cg => "CG",
            Solver::Newton => "Newton",
        };
        let cone = match self.cone {
            Cone::Pyramidal => "pyramidal",
            Cone::Elliptic => "elliptic",
        };
        format!(
            "<option timestep=\"{}\" integrator=\"{integrator}\" solver=\"{solver}\" cone=\"{cone}\" \
             impratio=\"{}\" iterations=\"{}\" ls_iterations=\"{}\" tolerance=\"{}\" \
             noslip_iterations=\"{}\" gravity=\"{} {} {}\"/>",
            self.timestep_s,
            self.impratio,
            self.iterations,
            self.ls_iterations,
            self.tolerance,
            self.noslip_iterations,
            self.gravity[0],
            self.gravity[1],
            self.gravity[2]
        )
    }
}

/// Contact parameters of the fingertip pads (used by [`crate::world::arm::arm_mjcf`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub(crate) struct PadContact {
    /// Contact dimensionality (3: sliding friction, 4: plus torsional). Default 4.
    pub condim: u32,
    /// Torsional friction coefficient, metres (lever arm). Default 0.005.
    pub torsional_friction_m: f64,
    /// Rolling friction coefficient, metres. Default 0.0001.
    pub rolling_friction_m: f64,
    /// MuJoCo solref (time constant s, damping ratio). Default (0.005, 1).
    pub solref: [f64; 2],
    /// MuJoCo solimp (dmin, dmax, width m, midpoint, power). Default (0.95, 0.99, 0.001, 0.5, 2).
    pub solimp: [f64; 5],
}

impl Default for PadContact {
    fn default() -> Self {
        PadContact {
            condim: 4,
            torsional_friction_m: 0.005,
            rolling_friction_m: 0.0001,
            solref: [0.005, 1.0],
            solimp: [0.95, 0.99, 0.001, 0.5, 2.0],
        }
    }
}

/// Recommended contact parameters for the objects on the table (for the scene writer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ObjectContact {
    /// Contact dimensionality. Default 3.
    pub condim: u32,
    /// Sliding friction against the table. Default 0.6 (cardboard/PET on wood/laminate).
    pub friction: f64,
    /// MuJoCo solref. Default (0.02, 1), the MuJoCo default.
    pub solref: [f64; 2],
    /// MuJoCo solimp. Default (0.9, 0.95, 0.001, 0.5, 2), the MuJoCo default.
    pub solimp: [f64; 5],
}

impl Default for ObjectContact {
    fn default() -> Self {
        ObjectContact {
            condim: 3,
            friction: 0.6,
            solref: [0.02, 1.0],
            solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
        }
    }
}

impl ObjectContact {
    /// The attributes for an object's `<geom>` (without the leading space).
    pub fn geom_attrs(&self) -> String {
        format!(
            "condim=\"{}\" friction=\"{} 0.005 0.0001\" solref=\"{} {}\" solimp=\"{} {} {} {} {}\"",
            self.condim,
            self.friction,
            self.solref[0],
            self.solref[1],
            self.solimp[0],
            self.solimp[1],
            self.solimp[2],
            self.solimp[3],
            self.solimp[4]
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn option_string_has_the_documented_values() {
        let s = PhysicsSettings::default().option_mjcf();
        for part in [
            "timestep=\"0.002\"",
            "integrator=\"implicitfast\"",
            "solver=\"Newton\"",
            "cone=\"elliptic\"",
            "impratio=\"10\"",
        ] {
            assert!(s.contains(part), "{s} lacks {part}");
        }
    }

    #[test]
    fn partial_settings_load_with_defaults() {
        let s: PhysicsSettings = toml::from_str("timestep_s = 0.001\ncone = \"pyramidal\"").unwrap();
        assert_eq!(s.timestep_s, 0.001);
        assert_eq!(s.cone, Cone::Pyramidal);
        assert_eq!(s.solver, Solver::Newton);
    }
}
