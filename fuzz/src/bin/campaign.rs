//! AFL harness: arbitrary bytes through graspsim's campaign reader (see `graspsim_fuzz::campaign`).

fn main() {
    afl::fuzz!(|data: &[u8]| {
        graspsim_fuzz::campaign(data);
    });
}
