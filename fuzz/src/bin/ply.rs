//! AFL harness: arbitrary bytes through graspsim's ply reader (see `graspsim_fuzz::ply`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::ply(data);
    });
}
