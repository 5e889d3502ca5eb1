//! AFL harness: arbitrary bytes through graspsim's models reader (see `graspsim_fuzz::models`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::models(data);
    });
}
