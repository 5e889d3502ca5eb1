//! AFL harness: arbitrary bytes through graspsim's pcd reader (see `graspsim_fuzz::pcd`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::pcd(data);
    });
}
