//! Fuzz target: the stateful stream decoder (see `rowpilot_roboteq::fuzz_checks::stream_decoder`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rowpilot_roboteq::fuzz_checks::stream_decoder(data));
