//! libFuzzer target: `hal_sim::fuzzing::scenario` (see that module for the promise it checks).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| hal_sim::fuzzing::scenario(data));
