//! Fuzz target: the line decoder (see `rowpilot_roboteq::fuzz_checks::decode_line`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rowpilot_roboteq::fuzz_checks::decode_line(data));
