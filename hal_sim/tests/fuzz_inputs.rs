//! Fuzzing on a stable toolchain: random bytes and mutations of valid inputs through the
//! fuzz targets' bodies (`hal_sim::fuzzing`): the scenario parser, both map parsers and the
//! SRF08 driver's byte decoding. None may panic; every error is one line.
//!
//! The same bodies run under libFuzzer with cargo-fuzz (`fuzz/`, nightly). `cargo test` runs
//! a few cases per target; `cargo xtask ci` runs this file with `EHPF_FUZZ_CASES` set higher
//! where cargo-fuzz is not available. A crash input either finds goes into `regressions`.

use hal_sim::fuzzing;
use hal_sim::testkit;
use proptest::prelude::*;

/// Cases per property: `EHPF_FUZZ_CASES`, or a few for a plain `cargo test`.
fn cases() -> u32 {
    std::env::var("EHPF_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}

/// Fragments a mutation splices in: what breaks TOML, numbers and the scenario's own keys.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e30",
    "-1e30",
    "1e-45",
    "18446744073709551616",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    "=",
    "\"",
    "'",
    ",",
    "\n",
    "#",
    "\\",
    "\u{0}",
    "\u{feff}",
    "[[world.mover]]\nradius = 0.3\nspeed = 1\npoints = [[1, 1], [5, 5]]\n",
    "[faults]\nstuck = [0]\ndead = [0]\n",
    "[faults]\nspecular_deg = 95\n",
    "from_attempt = 0\n",
    "until_s = -1\n",
    "map = \"/dev/zero.map\"\n",
    "count = 17\n",
    "range = 12\n",
    "max_speed = 1e30\n",
    "type octile\n",
    "height 99999999\n",
    "map\n",
    "@",
    ".",
    "P5\n",
    "\u{89}PNG\r\n\u{1a}\n",
    "origin: [",
    "resolution: -1\n",
    "image: \n",
];

/// One edit of a byte string.
#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, usize),
    Delete(usize, usize),
    Truncate(usize),
    Duplicate(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(i, t)| Edit::Insert(i, t)),
        (any::<usize>(), 1usize..32).prop_map(|(i, n)| Edit::Delete(i, n)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Duplicate(i, n)),
    ]
}

/// `seed` with `edits` applied in order (positions taken modulo the current length).
fn mutate(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for e in edits {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % (len + 1) };
        match *e {
            Edit::Flip(i, b) if !v.is_empty() => {
                let k = i % v.len();
                v[k] ^= b | 1;
            }
            Edit::Flip(..) => {}
            Edit::Insert(i, t) => {
                let k = at(i, v.len());
                let token = TOKENS[t].as_bytes();
                v.splice(k..k, token.iter().copied());
            }
            Edit::Delete(i, n) => {
                let k = at(i, v.len());
                let end = (k + n).min(v.len());
                v.drain(k..end);
            }
            Edit::Truncate(i) => {
                let k = at(i, v.len());
                v.truncate(k);
            }
            Edit::Duplicate(i, n) => {
                let k = at(i, v.len());
                let end = (k + n).min(v.len());
                let piece: Vec<u8> = v[k..end].to_vec();
                v.splice(k..k, piece);
            }
        }
    }
    v
}

/// Valid scenarios to mutate: every shipped one, and one with movers, timed shapes and faults.
fn scenario_seeds() -> Vec<Vec<u8>> {
    let mut seeds: Vec<Vec<u8>> = testkit::shipped_scenarios()
        .iter()
        .map(|p| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .collect();
    seeds.push(testkit::changing_world_text().into_bytes());
    seeds
}

/// A small valid MovingAI map.
const MOVINGAI: &[u8] = b"type octile\nheight 4\nwidth 5\nmap\n.....\n.@@..\n..T..\n.....\n";

/// A small valid ROS YAML, a NUL, then a 3 × 2 binary PGM (what `fuzzing::ros` splits).
fn ros_seed() -> Vec<u8> {
    let mut v = b"image: m.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
                  occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        .to_vec();
    v.push(0);
    v.extend_from_slice(b"P5\n3 2\n255\n");
    v.extend_from_slice(&[255, 0, 255, 254, 254, 0]);
    v
}

/// An SRF08 conversation: 4 groups, then answers that range at 1.23 m.
fn srf08_seed() -> Vec<u8> {
    let mut v = vec![2u8];
    for _ in 0..64 {
        v.extend_from_slice(&[4, 4, 4, 0x06, 4, 0x00, 0x7B]);
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_are_no_scenario_and_no_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        fuzzing::scenario(&bytes);
    }

    #[test]
    fn mutated_scenarios_parse_or_say_one_line(seed in 0usize..16, edits in prop::collection::vec(edit(), 1..6)) {
        let seeds = scenario_seeds();
        let input = mutate(&seeds[seed % seeds.len()], &edits);
        fuzzing::scenario(&input);
    }

    #[test]
    fn mutated_movingai_maps_load_or_say_one_line(edits in prop::collection::vec(edit(), 0..8)) {
        fuzzing::movingai(&mutate(MOVINGAI, &edits));
    }

    #[test]
    fn random_bytes_are_no_map_and_no_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        fuzzing::movingai(&bytes);
        fuzzing::ros(&bytes);
    }

    #[test]
    fn mutated_ros_maps_load_or_say_one_line(edits in prop::collection::vec(edit(), 0..8)) {
        fuzzing::ros(&mutate(&ros_seed(), &edits));
    }

    #[test]
    fn the_srf08_driver_decodes_any_answer_to_a_range_no_echo_or_invalid(
        edits in prop::collection::vec(edit(), 0..12),
        bytes in prop::collection::vec(any::<u8>(), 0..300),
    ) {
        fuzzing::srf08(&mutate(&srf08_seed(), &edits));
        fuzzing::srf08(&bytes);
    }
}

/// Inputs that once broke a promise (or came close), kept as cases.
#[test]
fn regressions() {
    for input in [
        &b""[..],
        b"name = \"x\"\n[world]\nsize = [1e30, 1]\n[robot]\nstart = [0, 0]\ngoal = [0, 0]\n",
        b"name = \"x\"\n[world]\nsize = [12, 12]\n[[world.mover]]\nradius = 0.2\nspeed = 1\n\
           points = []\n[robot]\nstart = [1, 1]\ngoal = [2, 2]\n",
        b"name = \"x\"\n[world]\nsize = [12, 12]\n[robot]\nstart = [1, 1]\ngoal = [2, 2]\n\
           [faults]\nstuck = [-1]\n",
    ] {
        fuzzing::scenario(input);
    }
    fuzzing::movingai(b"type octile\nheight 0\nwidth 0\nmap\n");
    // cargo-fuzz: a header line with a NUL and a carriage return in it was echoed raw.
    fuzzing::movingai(b"type Octilety\0\r\0\0\0\0\0\0\0\0\0\0\0\0ptyp\nheie");
    fuzzing::ros(b"image: a\x1b[31m\rb: c\n");
    fuzzing::scenario(b"name = \"x\"\n\"\x1b[2J\" = 1\n");
    fuzzing::ros(b"\0P5\n0 0\n255\n");
    fuzzing::srf08(&[]);
    fuzzing::srf08(&[3, 255, 255, 255, 255]);
}
