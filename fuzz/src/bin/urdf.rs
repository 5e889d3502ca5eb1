//! AFL harness: arbitrary bytes through graspsim's urdf reader (see `graspsim_fuzz::urdf`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::urdf(data);
    });
}
