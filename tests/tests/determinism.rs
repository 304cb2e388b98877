//! The same seed gives the same path bit for bit; the seed is what the noise depends on.

use ehpf_tests::{load, run, run_setup};
use hal_sim::sim::SimSetup;
use hal_sim::testkit::{PoseBits, pose_bits};

fn bits(r: &ehpf_tests::Run) -> Vec<Vec<PoseBits>> {
    pose_bits(&r.output)
}

#[test]
fn same_seed_gives_the_same_path_bit_for_bit() {
    let sc = load("paper-single-obstacle");
    let (a, b) = (run(&sc), run(&sc));
    assert!(!bits(&a).is_empty() && bits(&a).iter().all(|p| !p.is_empty()));
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.output.digest, b.output.digest);
    assert_eq!(a.report, b.report);
}

#[test]
fn noisy_run_repeats_for_its_seed_and_changes_with_it() {
    let sc = load("paper-noisy");
    let (a, b) = (run(&sc), run(&sc));
    assert_eq!(bits(&a), bits(&b));
    let setup = SimSetup::from_scenario(&sc).unwrap();
    let other = run_setup(&sc, &SimSetup { seed: setup.seed + 1, ..setup });
    assert_ne!(a.output.digest, other.output.digest, "the noise does not depend on the seed");
}

#[test]
fn the_chip_setup_gives_the_host_path() {
    // What the emulated Cortex-M4F runs (constants, no files) against the scenario file.
    let world = hal_sim::paper::world().unwrap();
    let chip = hal_sim::sim::run_digest(&world, &SimSetup::paper()).unwrap().1;
    let host = run(&load("paper-single-obstacle")).output.digest;
    assert_eq!(chip, host);
}
