//! AFL harness: arbitrary bytes through graspsim's mesh reader as OBJ (see `graspsim_fuzz::mesh`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::mesh(data, "fuzz.obj");
    });
}
