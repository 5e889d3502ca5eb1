//! Helpers shared by integration tests (each test binary that needs them declares `mod common;`).

use graspsim::cloud::PointCloud;
use std::path::{Path, PathBuf};

/// The real haf_grasping table scene with several objects (robot frame, table near z = 0), read
/// with its non-finite points dropped. `shared/` lies beside the crate in the work tree and in CI's
/// clone; a scratch crate that builds these tests from elsewhere falls back to `/work/shared`.
pub fn real_table_cloud() -> PointCloud {
    let name = "data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd";
    let beside = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(name);
    let path = if beside.exists() {
        beside
    } else {
        PathBuf::from("/work/shared").join(name)
    };
    graspsim::io::read_cloud_with(
        &path,
        &graspsim::io::ReadOptions {
            drop_non_finite: true,
        },
    )
    .expect("the real haf_grasping cloud in ../shared/data")
}
