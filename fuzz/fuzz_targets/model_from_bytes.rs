//! pearl-host's model reader (`ModelDump::from_bytes`, what `pearl tree`, `pearl export` and
//! `pearl resume` read `model.bin` and checkpoints with) on arbitrary bytes must return, and a
//! model it accepts must be drawn by `pearl tree`'s walks (`to_dot`, the APT walks) in bounded
//! time without panicking. The input is tried as it is and with a recomputed CRC-32 trailer
//! (model version 4), so that the fuzzer reaches the structure checks behind the checksum; seed
//! the corpus with real `model.bin` files (`pearl train --episodes 200`).
//!
//! ```text
//! cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run model_from_bytes -- -max_total_time=300
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;
use pearl_core::checksum::crc32;
use pearl_host::model::ModelDump;
use pearl_host::tree_dot::{self, DotOptions};

fn exercise(data: &[u8]) {
    if let Ok(m) = ModelDump::from_bytes(data) {
        for opts in [
            DotOptions::default(),
            DotOptions {
                max_leaves: Some(3),
                max_depth: Some(2),
                greedy_tried: Some(0.0),
            },
        ] {
            let dot = tree_dot::to_dot(&m, &opts);
            assert!(dot.shown_leaves <= m.nodes.len());
            assert!(dot.shown_actions <= m.apt.len());
        }
        let _ = tree_dot::state_boxes(&m);
    }
}

fuzz_target!(|data: &[u8]| {
    exercise(data);
    let mut sealed = data.to_vec();
    sealed.extend_from_slice(&crc32(data).to_le_bytes());
    exercise(&sealed);
});
