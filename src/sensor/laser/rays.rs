//! Ray casting: which geoms the laser sees ([`RayFilter`]) and the one place graspsim calls
//! MuJoCo's `mj_multiRay`.

use mujoco_rs::prelude::MjData;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use serde::{Deserialize, Serialize};

/// The largest number of rays one scan may cast (2^24, far above any useful grid).
pub(crate) const MAX_RAYS: usize = 1 << 24;

/// Which geoms the laser can see.
///
/// MuJoCo's ray casting skips a geom when its group is switched off here, when it belongs to
/// `body_exclude`, when it is static (on the world body or welded to it) and `include_static`
/// is false, or when it is fully transparent (rgba alpha 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RayFilter {
    /// Per geom group 0..5: non-zero = visible to the laser. Default `[1, 0, 1, 0, 0, 0]`: the
    /// scene (groups 0 and 2) is seen, the robot (group 1) and groups 3..5 are not.
    pub geomgroup: [u8; 6],
    /// Whether static geoms (the table, walls) are seen. Default `true`.
    pub include_static: bool,
    /// A body whose geoms are not seen (for example the scanner's own housing). Default none.
    pub body_exclude: Option<usize>,
}

impl Default for RayFilter {
    fn default() -> Self {
        RayFilter {
            geomgroup: [1, 0, 1, 0, 0, 0],
            include_static: true,
            body_exclude: None,
        }
    }
}

/// What [`multi_ray`] found for each ray: the geom hit (-1 for none), the distance along the unit
/// direction (metres, -1 for none) and the surface normal at the hit (world frame).
pub(crate) struct RayHits {
    pub geom: Vec<i32>,
    pub distance: Vec<f64>,
    pub normals: Vec<[f64; 3]>,
}

/// Casts one ray per unit direction (world frame) from `origin` with MuJoCo's `mj_multiRay`, up
/// to `cutoff_m` metres, seeing what `filter` lets through. The one place graspsim calls
/// `mj_multiRay` (the laser scan and the stereo ground-truth labels).
///
/// # Panics
/// When there are more than [`MAX_RAYS`] directions (callers bound their ray counts first).
pub(crate) fn multi_ray<M: ModelType>(
    data: &mut MjData<M>,
    origin: [f64; 3],
    directions: &[[f64; 3]],
    filter: &RayFilter,
    cutoff_m: f64,
) -> RayHits {
    let n = directions.len();
    assert!(n <= MAX_RAYS, "multi_ray: {n} rays, at most {MAX_RAYS}");
    let mut hits = RayHits {
        geom: vec![-1; n],
        distance: vec![-1.0; n],
        normals: vec![[0.0; 3]; n],
    };
    if n == 0 {
        return hits;
    }
    let model_ptr: *const mujoco_rs::mujoco_c::mjModel = data.model().ffi();
    // SAFETY: `data.ffi_mut()` is only used to hand MuJoCo its own data pointer; mj_multiRay
    // touches nothing but its scratch stack there. The model pointer comes from the same `data`
    // and stays valid while `data` is borrowed. `directions` and `normals` hold `n` rows of 3
    // numbers, `geom` and `distance` `n` entries, as mj_multiRay reads and writes; `n` is at most
    // MAX_RAYS (asserted), far below i32::MAX; `body_exclude` is below nbody (RayFilter's
    // contract); `geomgroup` has mjNGROUP = 6 entries.
    unsafe {
        let data_ptr: *mut mujoco_rs::mujoco_c::mjData = data.ffi_mut();
        mujoco_rs::mujoco_c::mj_multiRay(
            model_ptr,
            data_ptr,
            &origin,
            directions.as_ptr().cast::<f64>(),
            filter.geomgroup.as_ptr(),
            filter.include_static,
            filter.body_exclude.map_or(-1, |b| b as i32),
            hits.geom.as_mut_ptr(),
            hits.distance.as_mut_ptr(),
            hits.normals.as_mut_ptr().cast::<f64>(),
            n as i32,
            cutoff_m,
        );
    }
    hits
}
