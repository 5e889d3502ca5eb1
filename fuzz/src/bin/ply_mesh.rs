//! AFL harness: arbitrary bytes through graspsim's mesh reader as PLY (see `graspsim_fuzz::mesh`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::mesh(data, "fuzz.ply");
    });
}
