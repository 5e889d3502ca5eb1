//! AFL harness: arbitrary bytes through graspsim's scene reader (see `graspsim_fuzz::scene`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::scene(data);
    });
}
