//! Every map in shared/maps loads with the right size, frame and number of free cells; bad
//! map inputs give errors, never panics.

use std::path::Path;

use firmware::geometry::Vec2;
use hal_sim::map::{
    LoadedMap, MAX_MAP_CELLS, MapLoadError, load_movingai, load_ros_yaml, parse_movingai,
    parse_ros_yaml,
};
use hal_sim::testkit::{shared_maps_dir, temp_dir};
use hal_sim::world::World;

fn free_cells(m: &LoadedMap) -> usize {
    m.as_map().cells().iter().filter(|&&c| c == 0).count()
}

/// (yaml, width, height, resolution, origin x, origin y, free cells). Free counts are the
/// "free" column of shared/maps/SOURCES.md §2.1 (unknown counts as obstacle).
const ROS_MAPS: &[(&str, usize, usize, f32, f32, f32, usize)] = &[
    ("ros/nav2_bringup/depot.yaml", 604, 307, 0.05, 0.0, 0.0, 179_481),
    ("ros/nav2_bringup/warehouse.yaml", 1006, 1674, 0.03, -15.1, -25.0, 1_422_292),
    ("ros/nav2_bringup/tb3_sandbox.yaml", 384, 384, 0.05, -10.0, -10.0, 7903),
    ("ros/turtlebot3_navigation2/map.yaml", 384, 384, 0.05, -10.0, -10.0, 7939),
    ("ros/turtlebot_navigation/willow-2010-02-18-0.10.yaml", 0, 0, 0.1, 0.0, 0.0, 109_207),
    ("ros/roomba_stage/lse_arena.yaml", 80, 60, 0.05, 0.0, 0.0, 4455),
    ("ros/nav2_map_server_test/testmap.yaml", 10, 10, 0.1, 2.0, 3.0, 71),
];

#[test]
fn every_ros_map_loads_with_its_size_origin_and_free_cells() {
    for &(file, w, h, res, ox, oy, free) in ROS_MAPS {
        let m =
            load_ros_yaml(&shared_maps_dir().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let g = m.as_map();
        if w > 0 {
            assert_eq!((g.width(), g.height()), (w, h), "{file}");
        }
        assert_eq!(g.resolution_m(), res, "{file}");
        assert_eq!(g.origin(), Vec2::new(ox, oy), "{file}");
        assert_eq!(free_cells(&m), free, "{file}");
        let f = g.free_fraction();
        assert!(f > 0.02 && f < 0.99, "{file}: free fraction {f}");
        // The world is the map's extent.
        let world = World::from_map(g);
        assert_eq!(world.min(), g.origin());
        assert!((world.max() - g.far_corner()).norm() < 1e-4);
    }
}

#[test]
fn willow_has_the_size_of_its_pgm_header() {
    let m = load_ros_yaml(&shared_maps_dir().join(ROS_MAPS[4].0)).unwrap();
    let g = m.as_map();
    let cells = g.width() * g.height();
    // 544 occupied + 109207 free + 234377 unknown pixels (SOURCES.md).
    assert_eq!(cells, 544 + 109_207 + 234_377);
}

/// Nav2's own loader test expects this occupancy for testmap, row 0 = bottom.
const TESTMAP: [&str; 10] = [
    "..........",
    "####..###.",
    "####..###.",
    "#.........",
    "#.........",
    "#.....##..",
    "#.....##..",
    "#.....##..",
    "#.....##..",
    "#.........",
];

#[test]
fn testmap_png_and_pgm_match_the_nav2_fixture() {
    let dir = shared_maps_dir().join("ros/nav2_map_server_test");
    let png = load_ros_yaml(&dir.join("testmap.yaml")).unwrap();
    assert!((png.origin_yaw_rad() - 1.0).abs() < 1e-6);
    // The same YAML pointing at the PGM copy.
    let yaml = std::fs::read_to_string(dir.join("testmap.yaml")).unwrap();
    let tmp = temp_dir("maps-testmap_pgm");
    std::fs::copy(dir.join("testmap.pgm"), tmp.join("testmap.pgm")).unwrap();
    std::fs::write(tmp.join("t.yaml"), yaml.replace("testmap.png", "testmap.pgm")).unwrap();
    let pgm = load_ros_yaml(&tmp.join("t.yaml")).unwrap();
    for m in [&png, &pgm] {
        let g = m.as_map();
        for (row, pattern) in TESTMAP.iter().enumerate() {
            let got: String =
                (0..10).map(|col| if g.is_occupied_cell(col, row) { '#' } else { '.' }).collect();
            assert_eq!(&got, pattern, "row {row}");
        }
    }
}

/// (file, width, height, free cells): free = '.' counts of SOURCES.md §3 and §4.3.
const MOVINGAI_MAPS: &[(&str, usize, usize, usize)] = &[
    ("movingai/gppc/arena.map", 49, 49, 2054),
    ("movingai/gppc/den312d.map", 65, 81, 2445),
    ("movingai/gppc/Berlin_0_256.map", 256, 256, 48_147),
    ("movingai/mapf/room-32-32-4.map", 32, 32, 682),
    ("movingai/mapf/room-64-64-8.map", 64, 64, 3232),
    ("movingai/mapf/maze-32-32-2.map", 32, 32, 666),
    ("movingai/mapf/maze-128-128-2.map", 128, 128, 10_858),
    ("movingai/mapf/random-32-32-10.map", 32, 32, 922),
    ("movingai/mapf/random-64-64-20.map", 64, 64, 3270),
    ("movingai/mapf/warehouse-10-20-10-2-1.map", 161, 63, 5699),
    ("barn/derived/grid_0.map", 30, 30, 900 - 113),
    ("barn/derived/grid_33.map", 30, 30, 900 - 139),
    ("barn/derived/grid_66.map", 30, 30, 900 - 164),
    ("barn/derived/grid_100.map", 30, 30, 900 - 163),
    ("barn/derived/grid_133.map", 30, 30, 900 - 178),
    ("barn/derived/grid_166.map", 30, 30, 900 - 267),
    ("barn/derived/grid_200.map", 30, 30, 900 - 326),
    ("barn/derived/grid_233.map", 30, 30, 900 - 99),
    ("barn/derived/grid_266.map", 30, 30, 900 - 148),
    ("barn/derived/grid_299.map", 30, 30, 900 - 189),
];

#[test]
fn every_movingai_and_barn_map_loads_with_its_size_and_free_cells() {
    for &(file, w, h, free) in MOVINGAI_MAPS {
        let m = load_movingai(&shared_maps_dir().join(file), 0.15)
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        let g = m.as_map();
        assert_eq!((g.width(), g.height()), (w, h), "{file}");
        assert_eq!(free_cells(&m), free, "{file}");
        assert_eq!(g.origin(), Vec2::zeros());
        let f = g.free_fraction();
        assert!(f > 0.3 && f < 0.99, "{file}: free fraction {f}");
    }
}

/// Every start and goal of a `.scen` file is a free cell at the DESIGN.md frame's centre.
#[test]
fn scen_starts_and_goals_are_free_in_the_design_frame() {
    for (map, scen) in [
        ("movingai/gppc/arena.map", "movingai/gppc/arena.map.scen"),
        ("movingai/gppc/den312d.map", "movingai/gppc/den312d.map.scen"),
        (
            "movingai/mapf/warehouse-10-20-10-2-1.map",
            "movingai/mapf/warehouse-10-20-10-2-1-random-1.scen",
        ),
    ] {
        let r = 0.1;
        let m = load_movingai(&shared_maps_dir().join(map), r).unwrap();
        let g = m.as_map();
        let world = World::from_map(g);
        let text = std::fs::read_to_string(shared_maps_dir().join(scen)).unwrap();
        let mut checked = 0;
        for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
            let f: Vec<&str> = line.split('\t').collect();
            let h = g.height() as f32;
            for (xs, ys) in [(f[4], f[5]), (f[6], f[7])] {
                let (x, y): (f32, f32) = (xs.parse().unwrap(), ys.parse().unwrap());
                let p = Vec2::new((x + 0.5) * r, (h - y - 0.5) * r);
                assert!(!world.is_occupied(p), "{scen}: {line}");
                checked += 1;
            }
        }
        assert!(checked > 100);
    }
}

fn load_yaml_text(
    name: &str,
    yaml: &str,
    image: Option<(&str, &[u8])>,
) -> Result<LoadedMap, MapLoadError> {
    let d = temp_dir(&format!("maps-{name}"));
    if let Some((file, bytes)) = image {
        std::fs::write(d.join(file), bytes).unwrap();
    }
    std::fs::write(d.join("m.yaml"), yaml).unwrap();
    load_ros_yaml(&d.join("m.yaml"))
}

const PGM_2X2: &[u8] = b"P5\n# comment\n2 2\n255\n\x00\xfe\xcd\xfe";

/// (case, yaml, image bytes, expected message fragment).
#[test]
fn bad_ros_inputs_are_errors_that_say_what_is_wrong() {
    let ok = "image: a.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
    type Case<'a> = (&'a str, String, Option<(&'a str, &'a [u8])>, &'a str);
    let cases: &[Case<'_>] = &[
        ("missing_image_file", ok.to_string(), None, "file not found"),
        (
            "no_image_key",
            ok.replace("image: a.pgm\n", ""),
            Some(("a.pgm", PGM_2X2)),
            "lacks `image`",
        ),
        (
            "no_resolution",
            ok.replace("resolution: 0.05\n", ""),
            Some(("a.pgm", PGM_2X2)),
            "lacks `resolution`",
        ),
        (
            "zero_resolution",
            ok.replace("0.05", "0"),
            Some(("a.pgm", PGM_2X2)),
            "`resolution` must be above zero",
        ),
        (
            "nan_resolution",
            ok.replace("0.05", ".nan"),
            Some(("a.pgm", PGM_2X2)),
            "`resolution` must be a finite number",
        ),
        (
            "origin_short",
            ok.replace("[0, 0, 0]", "[0]"),
            Some(("a.pgm", PGM_2X2)),
            "`origin` must be a list",
        ),
        (
            "origin_text",
            ok.replace("[0, 0, 0]", "[a, 0, 0]"),
            Some(("a.pgm", PGM_2X2)),
            "`origin` must hold finite numbers",
        ),
        ("bad_negate", ok.replace("negate: 0", "negate: 2"), Some(("a.pgm", PGM_2X2)), "`negate`"),
        (
            "bad_thresh",
            ok.replace("0.65", "1.5"),
            Some(("a.pgm", PGM_2X2)),
            "`occupied_thresh` must be in [0, 1]",
        ),
        (
            "bad_mode",
            format!("{ok}mode: fancy\n"),
            Some(("a.pgm", PGM_2X2)),
            "`mode` must be trinary",
        ),
        ("dup_key", format!("{ok}negate: 1\n"), Some(("a.pgm", PGM_2X2)), "duplicate key `negate`"),
        ("not_yaml", "this is not yaml\n".to_string(), None, "expected `key: value`"),
        (
            "truncated_pgm",
            ok.to_string(),
            Some(("a.pgm", &PGM_2X2[..PGM_2X2.len() - 2])),
            "corrupt map: image",
        ),
        (
            "garbage_image",
            ok.to_string(),
            Some(("a.pgm", b"\x00\x01garbage")),
            "corrupt map: image",
        ),
        (
            "huge_pgm_header",
            ok.to_string(),
            Some(("a.pgm", b"P5\n100000 100000\n255\n\x00")),
            "map too large",
        ),
        ("empty_pgm", ok.to_string(), Some(("a.pgm", b"P5\n0 0\n255\n")), "corrupt map"),
    ];
    for (name, yaml, image, want) in cases {
        let err = load_yaml_text(name, yaml, *image).expect_err(name);
        let msg = err.to_string();
        assert!(msg.contains(want), "{name}: got `{msg}`, want `{want}`");
    }
    let missing = load_ros_yaml(Path::new("/nonexistent/x.yaml")).unwrap_err();
    assert_eq!(missing.to_string(), "file not found: /nonexistent/x.yaml");
}

#[test]
fn good_ros_yaml_variants_parse() {
    // Block list origin, quoted strings, comments, negate and mode spelled differently.
    let yaml = b"# a map\nimage: 'a.pgm'  # the picture\nresolution: 0.5\norigin:\n  - 1.0\n  - -2.0\n  - 0.0\nnegate: true\nmode: \"trinary\"\n";
    let meta = parse_ros_yaml(yaml).unwrap();
    assert_eq!(meta.origin, [1.0, -2.0, 0.0]);
    assert!(meta.negate);
    let m =
        load_yaml_text("variants", std::str::from_utf8(yaml).unwrap(), Some(("a.pgm", PGM_2X2)))
            .unwrap();
    let g = m.as_map();
    // Negated: black (0) is free; 254 is occupied; 205 → p = 0.80 is occupied.
    // Image rows: top [0, 254], bottom [205, 254]; grid row 0 = bottom.
    assert!(g.is_occupied_cell(0, 0) && g.is_occupied_cell(1, 0));
    assert!(!g.is_occupied_cell(0, 1) && g.is_occupied_cell(1, 1));
    assert_eq!(g.origin(), Vec2::new(1.0, -2.0));
}

#[test]
fn bad_movingai_inputs_are_errors_that_say_what_is_wrong() {
    let cases: &[(&str, &[u8], &str)] = &[
        ("empty", b"", "header ends"),
        ("no_map_line", b"type octile\nheight 1\nwidth 1\n", "header ends"),
        ("no_width", b"type octile\nheight 1\nmap\n.\n", "lacks `height` or `width`"),
        ("zero_height", b"type octile\nheight 0\nwidth 1\nmap\n", "`height` needs a whole number"),
        (
            "bad_number",
            b"type octile\nheight x\nwidth 1\nmap\n.\n",
            "`height` needs a whole number",
        ),
        ("unknown_header", b"type octile\ncolour red\nmap\n", "unexpected header"),
        (
            "short_row",
            b"type octile\nheight 2\nwidth 3\nmap\n...\n..\n",
            "line 6: row has 2 characters",
        ),
        ("missing_row", b"type octile\nheight 2\nwidth 1\nmap\n.\n", "expected 2 rows, found 1"),
        ("bad_char", b"type octile\nheight 1\nwidth 2\nmap\n.x\n", "unexpected character 'x'"),
        ("trailing", b"type octile\nheight 1\nwidth 1\nmap\n.\n@@\n", "data after the last row"),
        (
            "too_large",
            b"type octile\nheight 100000\nwidth 100000\nmap\n",
            "map too large: 100000 x 100000",
        ),
        (
            "overflow",
            b"type octile\nheight 18446744073709551615\nwidth 18446744073709551615\nmap\n",
            "map too large",
        ),
        ("binary", b"\xff\xfe\x00", "not text"),
    ];
    for (name, bytes, want) in cases {
        let msg = parse_movingai(bytes, 0.1).expect_err(name).to_string();
        assert!(msg.contains(want), "{name}: got `{msg}`, want `{want}`");
    }
    assert_eq!(
        parse_movingai(b"type octile\nheight 1\nwidth 1\nmap\n.\n", 0.0),
        Err(MapLoadError::BadResolution)
    );
    let e = load_movingai(Path::new("/nonexistent/a.map"), 0.1).unwrap_err();
    assert!(matches!(e, MapLoadError::NotFound(_)), "{e}");
    const { assert!(MAX_MAP_CELLS >= 4096 * 4096) };
}

#[test]
fn movingai_frame_puts_row_zero_at_the_top() {
    // Top row blocked at x = 0, bottom row free; CRLF endings.
    let m = parse_movingai(b"type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n@..\r\n..T\r\n", 0.5)
        .unwrap();
    let g = m.as_map();
    assert_eq!((g.width(), g.height()), (3, 2));
    // File (0, 0) centre = (0.25, 0.75): blocked. File (2, 1) centre = (1.25, 0.25): blocked.
    assert!(g.is_occupied_at(Vec2::new(0.25, 0.75)));
    assert!(g.is_occupied_at(Vec2::new(1.25, 0.25)));
    assert!(!g.is_occupied_at(Vec2::new(0.25, 0.25)));
    assert!(!g.is_occupied_at(Vec2::new(1.25, 0.75)));
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        #[test]
        fn movingai_parser_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse_movingai(&bytes, 0.1);
        }

        #[test]
        fn movingai_parser_never_panics_on_near_valid_maps(
            h in 0usize..6, w in 0usize..6,
            body in proptest::collection::vec(prop::sample::select(vec![b'.', b'@', b'T', b'\n', b'\r', b'x']), 0..60),
        ) {
            let mut bytes = format!("type octile\nheight {h}\nwidth {w}\nmap\n").into_bytes();
            bytes.extend(body);
            if let Ok(m) = parse_movingai(&bytes, 0.1) {
                prop_assert_eq!(m.as_map().cells().len(), w * h);
            }
        }

        #[test]
        fn ros_yaml_parser_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = parse_ros_yaml(&bytes);
        }

        #[test]
        fn ros_yaml_parser_never_panics_on_yaml_like_text(s in "[a-z_:\\[\\], .0-9#'\"\\n-]{0,200}") {
            let _ = parse_ros_yaml(s.as_bytes());
        }

        #[test]
        fn image_decoding_never_panics(
            mut bytes in proptest::collection::vec(any::<u8>(), 0..300),
            header in prop::sample::select(vec![&b"P5\n4 4\n255\n"[..], b"P2\n3 3\n255\n", b"\x89PNG\r\n\x1a\n", b""]),
        ) {
            let meta = parse_ros_yaml(b"image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n").unwrap();
            let mut all = header.to_vec();
            all.append(&mut bytes);
            let _ = hal_sim::map::ros_map_from_image_bytes(&meta, &all);
        }
    }
}
