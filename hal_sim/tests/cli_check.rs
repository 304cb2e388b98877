//! `ehpf-sim check` and `render` through the binary: each bad scenario exits 2 with one line
//! naming the file, the field and what is wrong; good scenarios (the paper's, real maps)
//! pass; `render` writes an SVG of the paper world and of a map.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use hal_sim::testkit::{self, paper_text as paper, temp_dir};

const BIN: &str = env!("CARGO_BIN_EXE_ehpf-sim");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).env_remove("RUST_LOG").output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The paper's scenario file, as a command-line argument.
fn paper_file() -> String {
    testkit::paper_file().display().to_string()
}

/// The paper's file with the first `from` replaced by `to` (which must be there).
fn edit(from: &str, to: &str) -> String {
    let text = paper();
    assert!(text.contains(from), "fixture lacks {from:?}");
    text.replacen(from, to, 1)
}

/// The paper's file with `line` added at the end of section `[section]`'s first line.
fn add_to(section: &str, line: &str) -> String {
    let header = format!("[{section}]\n");
    edit(&header, &format!("{header}{line}\n"))
}

fn rects(n: usize) -> String {
    (0..n)
        .map(|i| {
            format!(
                "[[world.rect]]\ncorner = [{}, 0.5]\nlength = 0.05\nwidth = 0.05\n",
                0.5 + 0.1 * i as f64
            )
        })
        .collect()
}

fn polygon(points: &[(f64, f64)]) -> String {
    let pts: Vec<String> = points.iter().map(|(x, y)| format!("[{x}, {y}]")).collect();
    format!("[[world.polygon]]\npoints = [{}]\n", pts.join(", "))
}

/// A room scenario on a map file (named relative to the scenario), start/goal anywhere.
fn on_map(map: &str, extra: &str) -> String {
    format!(
        "name = \"m\"\n[world]\nmap = \"{map}\"\n{extra}\n[robot]\nstart = [1.0, 1.0]\ngoal = [2.0, 2.0]\n"
    )
}

/// (case name, scenario text, expected field, expected message fragment)
fn bad_cases() -> Vec<(&'static str, String, &'static str, &'static str)> {
    let p = |s: &str| s.to_owned();
    vec![
        ("unknown top key", format!("colour = \"red\"\n{}", paper()), "colour", "unknown key"),
        (
            "unknown robot key",
            add_to("robot", "speed = 1.0"),
            "robot.speed",
            "unknown key in [robot]",
        ),
        (
            "unknown rect key",
            edit("length = 6.0", "length = 6.0\nfill = 1"),
            "world.rect[0].fill",
            "unknown key",
        ),
        ("unknown section", format!("{}\n[motors]\nx = 1\n", paper()), "motors", "unknown key"),
        (
            "unknown inline key",
            edit("size = [12.0, 12.0]", "size = [12.0, 12.0]\nextra = { a = 1 }"),
            "world.extra",
            "unknown key",
        ),
        ("missing name", edit("name = \"paper-single-obstacle\"", ""), "name", "missing"),
        (
            "missing world",
            p("name = \"x\"\n[robot]\nstart = [1.0, 1.0]\ngoal = [2.0, 2.0]\n"),
            "world",
            "missing",
        ),
        ("missing robot", p("name = \"x\"\n[world]\nsize = [3.0, 3.0]\n"), "robot", "missing"),
        ("missing start", edit("start = [10.0, 11.0, 0.0]", ""), "robot.start", "missing"),
        ("missing goal", edit("goal = [2.0, 2.0]", ""), "robot.goal", "missing"),
        ("missing rect length", edit("length = 6.0", ""), "world.rect[0].length", "missing"),
        (
            "empty name",
            edit("name = \"paper-single-obstacle\"", "name = \"  \""),
            "name",
            "must not be empty",
        ),
        ("wrong type", edit("radius = 0.2", "radius = \"big\""), "robot.radius", "invalid type"),
        ("wrong type count", edit("count = 16", "count = 2.5"), "sonar.count", "invalid type"),
        (
            "wrong type section",
            p(
                "name = \"x\"\nsonar = 3\n[world]\nsize = [3.0, 3.0]\n[robot]\nstart = [1.0, 1.0]\ngoal = [2.0, 2.0]\n",
            ),
            "sonar",
            "invalid type",
        ),
        ("negative seed", edit("seed = 1", "seed = -1"), "run.seed", "invalid value"),
        (
            "unknown planner mode",
            p(
                "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[robot]\nstart = [1.0, 1.0]\ngoal = [4.0, 3.0]\n[planner]\nmode = \"greedy\"\n",
            ),
            "planner.mode",
            "must be \"guided\" or \"paper\"",
        ),
        (
            "unknown planner key",
            p(
                "name = \"x\"\n[world]\nsize = [5.0, 5.0]\n[robot]\nstart = [1.0, 1.0]\ngoal = [4.0, 3.0]\n[planner]\nspeed = 1\n",
            ),
            "planner.speed",
            "unknown",
        ),
        (
            "start too short",
            edit("start = [10.0, 11.0, 0.0]", "start = [10.0]"),
            "robot.start",
            "expected [x, y] or [x, y, heading_deg]",
        ),
        (
            "goal too long",
            edit("goal = [2.0, 2.0]", "goal = [2.0, 2.0, 0.0]"),
            "robot.goal",
            "expected [x, y]",
        ),
        (
            "size too long",
            edit("size = [12.0, 12.0]", "size = [12.0, 12.0, 1.0]"),
            "world.size",
            "invalid length 3",
        ),
        ("syntax error", edit("[robot]", "[robot"), "line 14, column 7", ""),
        (
            "overflowing number",
            edit("radius = 0.2", "radius = 1e400"),
            "robot.radius",
            "overflowed",
        ),
        (
            "nan radius",
            edit("radius = 0.2", "radius = nan"),
            "robot.radius",
            "must be a finite number, got NaN",
        ),
        (
            "inf start",
            edit("start = [10.0, 11.0, 0.0]", "start = [inf, 11.0, 0.0]"),
            "robot.start[0]",
            "must be a finite number",
        ),
        (
            "nan heading",
            edit("start = [10.0, 11.0, 0.0]", "start = [10.0, 11.0, nan]"),
            "robot.start[2]",
            "finite",
        ),
        (
            "nan rect corner",
            edit("corner = [4.0, 7.0]", "corner = [4.0, -nan]"),
            "world.rect[0].corner[1]",
            "finite",
        ),
        ("beyond f32", edit("range = 3.0", "range = 1e300"), "sonar.range", "out of range"),
        (
            "negative size",
            edit("size = [12.0, 12.0]", "size = [-12.0, 12.0]"),
            "world.size[0]",
            "must be > 0, got -12",
        ),
        (
            "zero size",
            edit("size = [12.0, 12.0]", "size = [12.0, 0.0]"),
            "world.size[1]",
            "must be > 0, got 0",
        ),
        (
            "huge size",
            edit("size = [12.0, 12.0]", "size = [1e9, 12.0]"),
            "world.size[0]",
            "must be ≤",
        ),
        (
            "negative radius",
            edit("radius = 0.2", "radius = -0.1"),
            "robot.radius",
            "must be > 0, got -0.1",
        ),
        ("zero radius", edit("radius = 0.2", "radius = 0"), "robot.radius", "must be > 0, got 0"),
        (
            "zero max speed",
            edit("max_speed = 0.5", "max_speed = 0.0"),
            "robot.max_speed",
            "must be > 0",
        ),
        ("zero range", edit("range = 3.0", "range = 0.0"), "sonar.range", "must be > 0, got 0"),
        (
            "negative range",
            edit("range = 3.0", "range = -3.0"),
            "sonar.range",
            "must be > 0, got -3",
        ),
        ("zero beam", edit("beam = 25.0", "beam = 0.0"), "sonar.beam", "must be > 0"),
        ("wide beam", edit("beam = 25.0", "beam = 200.0"), "sonar.beam", "must be ≤ 180"),
        ("negative noise", edit("noise = 0.0", "noise = -0.1"), "sonar.noise", "must be in [0, 3]"),
        (
            "dropout above one",
            edit("dropout = 0.0", "dropout = 1.5"),
            "sonar.dropout",
            "must be in [0, 1], got 1.5",
        ),
        ("no sonars", edit("count = 16", "count = 0"), "sonar.count", "must be 1..=16"),
        (
            "too many sonars",
            edit("count = 16", "count = 17"),
            "sonar.count",
            "must be 1..=16 (the firmware's largest ring), got 17",
        ),
        (
            "zero attempts",
            edit("attempts = 3", "attempts = 0"),
            "run.attempts",
            "must be 1..=100, got 0",
        ),
        (
            "absurd attempts",
            edit("attempts = 3", "attempts = 100000"),
            "run.attempts",
            "must be 1..=100",
        ),
        ("zero rate", edit("rate_hz = 10", "rate_hz = 0"), "run.rate_hz", "must be > 0"),
        ("absurd rate", edit("rate_hz = 10", "rate_hz = 1e6"), "run.rate_hz", "must be ≤ 1000"),
        (
            "negative max time",
            edit("max_time = 600", "max_time = -1"),
            "run.max_time",
            "must be > 0, got -1",
        ),
        (
            "absurd max time",
            edit("max_time = 600", "max_time = 1e9"),
            "run.max_time",
            "must be ≤ 86400",
        ),
        (
            "zero rect length",
            edit("length = 6.0", "length = 0.0"),
            "world.rect[0].length",
            "must be > 0",
        ),
        (
            "negative rect width",
            edit("width = 0.5", "width = -0.5"),
            "world.rect[0].width",
            "must be > 0",
        ),
        (
            "start outside",
            edit("start = [10.0, 11.0, 0.0]", "start = [13.0, 5.0, 0.0]"),
            "robot.start",
            "(13, 5) is outside the world",
        ),
        (
            "goal outside",
            edit("goal = [2.0, 2.0]", "goal = [2.0, -1.0]"),
            "robot.goal",
            "outside the world",
        ),
        (
            "start in obstacle",
            edit("start = [10.0, 11.0, 0.0]", "start = [5.0, 7.2, 0.0]"),
            "robot.start",
            "inside an obstacle",
        ),
        (
            "start within radius",
            edit("start = [10.0, 11.0, 0.0]", "start = [5.0, 6.9, 0.0]"),
            "robot.start",
            "closer than the robot radius 0.2 m",
        ),
        (
            "goal within radius of wall",
            edit("goal = [2.0, 2.0]", "goal = [0.1, 2.0]"),
            "robot.goal",
            "inside an obstacle",
        ),
        (
            "goal inside polygon",
            format!(
                "{}{}",
                edit("goal = [2.0, 2.0]", "goal = [2.0, 2.5]"),
                polygon(&[(1.0, 1.0), (3.0, 1.0), (2.0, 4.0)])
            ),
            "robot.goal",
            "inside an obstacle",
        ),
        (
            "huge radius",
            edit("radius = 0.2", "radius = 7.0"),
            "robot.start",
            "closer than the robot radius 7 m",
        ),
        (
            "size and map",
            edit("size = [12.0, 12.0]", "size = [12.0, 12.0]\nmap = \"m.yaml\""),
            "world",
            "either `size` or `map`, not both",
        ),
        (
            "neither size nor map",
            edit("size = [12.0, 12.0]", ""),
            "world.size",
            "missing (or give `world.map`)",
        ),
        (
            "resolution without map",
            edit("size = [12.0, 12.0]", "size = [12.0, 12.0]\nmap_resolution = 0.1"),
            "world.map_resolution",
            "only meaningful with a `.map`",
        ),
        (
            "too many rects",
            format!("{}{}", paper(), rects(64)),
            "world.rect",
            "too many rectangles: 65, at most 64",
        ),
        (
            "polygon of two points",
            format!("{}{}", paper(), polygon(&[(1.0, 1.0), (2.0, 1.0)])),
            "world.polygon[0].points",
            "needs 3..=32 points, got 2",
        ),
        (
            "polygon of 33 points",
            format!(
                "{}{}",
                paper(),
                polygon(
                    &(0..33)
                        .map(|k| {
                            let a = k as f64 * std::f64::consts::TAU / 33.0;
                            (6.0 + a.cos(), 3.0 + a.sin())
                        })
                        .collect::<Vec<_>>()
                )
            ),
            "world.polygon[0].points",
            "got 33",
        ),
        (
            "bow-tie polygon",
            format!("{}{}", paper(), polygon(&[(1.0, 1.0), (3.0, 3.0), (3.0, 1.0), (1.0, 3.0)])),
            "world.polygon[0].points",
            "is not simple: edges 0 and 2 cross",
        ),
        (
            "flat polygon",
            format!("{}{}", paper(), polygon(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)])),
            "world.polygon[0].points",
            "has zero area",
        ),
        (
            "nan polygon point",
            format!("{}{}", paper(), "[[world.polygon]]\npoints = [[1, 1], [2, 1], [2, nan]]\n"),
            "world.polygon[0].points[2][1]",
            "finite",
        ),
        (
            "too many polygons",
            format!(
                "{}{}",
                paper(),
                (0..33)
                    .map(|i| polygon(&[
                        (0.5 + 0.3 * f64::from(i), 0.3),
                        (0.6 + 0.3 * f64::from(i), 0.3),
                        (0.55 + 0.3 * f64::from(i), 0.4)
                    ]))
                    .collect::<String>()
            ),
            "world.polygon",
            "too many polygons: 33, at most 32",
        ),
        (
            "second rect bad",
            format!("{}[[world.rect]]\ncorner = [1.0, 1.0]\nlength = 1.0\nwidth = nan\n", paper()),
            "world.rect[1].width",
            "finite",
        ),
        ("map not found", on_map("nowhere.yaml", ""), "world.map", "file not found:"),
        (
            "map is a folder",
            on_map("folder.map", "map_resolution = 0.1"),
            "world.map",
            "not a file:",
        ),
        ("map unknown format", on_map("map.bmp", ""), "world.map", "unknown map format"),
        ("map empty name", on_map("", ""), "world.map", "must not be empty"),
        (
            "map without resolution",
            on_map("ok.map", ""),
            "world.map_resolution",
            "missing: a MovingAI `.map` file needs metres per cell",
        ),
        (
            "map with bad resolution",
            on_map("ok.map", "map_resolution = -1.0"),
            "world.map_resolution",
            "must be > 0",
        ),
        (
            "yaml with resolution",
            on_map("ok.yaml", "map_resolution = 0.1"),
            "world.map_resolution",
            "only for a MovingAI `.map`",
        ),
        (
            "corrupt movingai map",
            on_map("corrupt.map", "map_resolution = 0.1"),
            "world.map",
            "corrupt.map",
        ),
        (
            "oversized movingai map",
            on_map("huge.map", "map_resolution = 0.1"),
            "world.map",
            "too large",
        ),
        ("corrupt ros yaml", on_map("corrupt.yaml", ""), "world.map", "corrupt.yaml"),
        ("ros yaml image missing", on_map("noimage.yaml", ""), "world.map", "not found"),
        ("ros image corrupt", on_map("badimage.yaml", ""), "world.map", ""),
        (
            "start blocked on map",
            on_map("ok.map", "map_resolution = 1.0")
                .replace("start = [1.0, 1.0]", "start = [0.5, 2.5]"),
            "robot.start",
            "inside an obstacle",
        ),
    ]
}

/// Map fixtures for the map cases, written next to the scenarios.
fn write_map_fixtures(dir: &Path) {
    std::fs::create_dir_all(dir.join("folder.map")).unwrap();
    // A 4 × 4 MovingAI map with a free 2 × 2 middle... and a blocked top-left cell.
    std::fs::write(
        dir.join("ok.map"),
        "type octile\nheight 4\nwidth 4\nmap\n@@@@\n@..@\n@..@\n@@@@\n",
    )
    .unwrap();
    std::fs::write(dir.join("corrupt.map"), "type octile\nheight 4\nwidth x\nmap\n....\n").unwrap();
    std::fs::write(dir.join("huge.map"), "type octile\nheight 100000\nwidth 100000\nmap\n")
        .unwrap();
    std::fs::write(dir.join("ok.yaml"), "image: ok.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    std::fs::write(
        dir.join("ok.pgm"),
        b"P5\n4 4\n255\n\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff",
    )
    .unwrap();
    std::fs::write(dir.join("corrupt.yaml"), "image: [this is: not, valid\n\t- yaml\n").unwrap();
    std::fs::write(dir.join("noimage.yaml"), "image: missing.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    std::fs::write(dir.join("badimage.yaml"), "image: bad.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    std::fs::write(dir.join("bad.pgm"), b"P5\n4 4\n255\n\x00").unwrap();
}

#[test]
fn each_bad_scenario_exits_2_with_one_line_naming_file_and_field() {
    let dir = temp_dir("bad");
    write_map_fixtures(&dir);
    let mut failures = Vec::new();
    for (i, (name, text, field, fragment)) in bad_cases().into_iter().enumerate() {
        let file = dir.join(format!("case{i:02}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out = run(&["check", file.to_str().unwrap()]);
        let err = stderr(&out);
        let expected_start = format!("{}: {field}", file.display());
        let ok = out.status.code() == Some(2)
            && err.lines().count() == 1
            && err.starts_with(&expected_start)
            && err.contains(fragment)
            && out.stdout.is_empty()
            && !err.contains("panicked");
        if std::env::var_os("EHPF_SHOW_MESSAGES").is_some() {
            eprintln!(
                "{name:>28} | {}",
                err.trim_end().replace(&format!("{}", dir.display()), "D")
            );
        }
        if !ok {
            failures.push(format!(
                "{name}: status {:?}, stderr {err:?}; wanted `{expected_start}` … `{fragment}`",
                out.status.code()
            ));
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(failures.is_empty(), "{} case(s) failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn missing_or_unreadable_scenario_file_exits_2() {
    let out = run(&["check", "/nonexistent/scenario.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("/nonexistent/scenario.toml: cannot read:"), "{err}");
    let dir = temp_dir("binary");
    let file = dir.join("binary.toml");
    std::fs::write(&file, b"name = \"\xff\xfe\"\n").unwrap();
    let out = run(&["check", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("not UTF-8"), "{}", stderr(&out));
    let big = dir.join("big.toml");
    std::fs::write(&big, format!("name = \"{}\"\n", "x".repeat(2 << 20))).unwrap();
    let out = run(&["check", big.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).ends_with("big.toml: too large: over 1048576 bytes\n"),
        "{}",
        stderr(&out)
    );
    let out = run(&["check", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("cannot read"), "{}", stderr(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_exit_2_with_one_line() {
    let paper = paper_file();
    for args in [
        &["frobnicate"][..],
        &["check"][..],
        &["check", "a.toml", "b.toml"][..],
        &["render", &paper][..],
        &["bench", "nonsense"][..],
        &["check", &paper, "--bogus"][..],
    ] {
        let out = run(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("ehpf-sim: "), "{args:?}: {err}");
    }
    let out = run(&["--help"]);
    assert_eq!(out.status.code(), Some(0));
    let help = String::from_utf8_lossy(&out.stdout);
    for command in ["check", "render"] {
        assert!(help.contains(command), "{help}");
    }
}

#[test]
fn paper_scenario_checks_ok() {
    let out = run(&["check", &paper_file()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let summary = String::from_utf8_lossy(&out.stdout);
    assert_eq!(summary.lines().count(), 1, "{summary}");
    assert!(summary.contains("paper-single-obstacle"), "{summary}");
    assert!(summary.contains("room 12 m × 12 m, 1 rect(s)"), "{summary}");
    assert!(summary.contains("start (10, 11, 0°), goal (2, 2)"), "{summary}");
    assert!(stderr(&out).is_empty());
}

/// Writes a scenario on `map` (absolute) with start and goal at free points of it.
fn map_scenario(dir: &Path, name: &str, map: &Path, resolution: Option<f32>) -> PathBuf {
    let loaded = match resolution {
        Some(r) => hal_sim::map::load_movingai(map, r).unwrap(),
        None => hal_sim::map::load_ros_yaml(map).unwrap(),
    };
    let world = hal_sim::world::World::from_map(loaded.as_map());
    let free = testkit::free_points(&world, 50, 0.3);
    assert!(free.len() >= 2, "{} has free space", map.display());
    let (s, g) = (free[0], free[free.len() - 1]);
    let text = testkit::map_scenario_text(name, &map.display().to_string(), resolution, s, g);
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn map_scenarios_check_ok() {
    let maps = testkit::shared_maps_dir();
    assert!(maps.is_dir(), "the shared maps are expected at {}", maps.display());
    let dir = temp_dir("maps");
    let cases: [(&str, &str, Option<f32>); 3] = [
        ("lse-arena", "ros/roomba_stage/lse_arena.yaml", None),
        ("warehouse", "ros/nav2_bringup/warehouse.yaml", None),
        ("room-64", "movingai/mapf/room-64-64-8.map", Some(0.25)),
    ];
    for (name, map, resolution) in cases {
        let file = map_scenario(&dir, name, &maps.join(map), resolution);
        let out = run(&["check", file.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", stderr(&out));
        let summary = String::from_utf8_lossy(&out.stdout);
        assert!(summary.contains(&format!("{name:?}")) && summary.contains("map "), "{summary}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every tag closed in order; the names of the tags opened.
fn balanced_tags(svg: &str) -> Vec<String> {
    hal_sim::svg::tag_names(svg).unwrap()
}

#[test]
fn render_draws_the_paper_world() {
    let dir = temp_dir("render-paper");
    let svg_path = dir.join("paper.svg");
    let out = run(&["render", &paper_file(), "--svg", svg_path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let tags = balanced_tags(&svg);
    assert_eq!(tags.first().map(String::as_str), Some("svg"));
    assert_eq!(tags.iter().filter(|t| *t == "polygon").count(), 1, "one rectangle");
    assert!(svg.contains("class=\"start\"") && svg.contains("class=\"goal\""));
    assert!(svg.contains(">paper-single-obstacle<"));
    // The rectangle from (4, 7), 6 m × 0.5 m: four corners in canvas pixels, y flipped.
    assert!(svg.contains("<polygon points=\""));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn render_draws_a_map_compactly() {
    let maps = testkit::shared_maps_dir();
    let dir = temp_dir("render-map");
    let file = map_scenario(&dir, "warehouse", &maps.join("ros/nav2_bringup/warehouse.yaml"), None);
    let svg_path = dir.join("warehouse.svg");
    let out = run(&["render", file.to_str().unwrap(), "--svg", svg_path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let tags = balanced_tags(&svg);
    assert_eq!(tags.iter().filter(|t| *t == "image").count(), 1, "the map is one image");
    assert!(svg.contains("data:image/png;base64,"));
    assert!(svg.len() < 2_000_000, "a 1.6 MB map gives a {} byte SVG", svg.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn render_to_an_unwritable_path_exits_2() {
    let out = run(&["render", &paper_file(), "--svg", "/nonexistent/dir/x.svg"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("/nonexistent/dir/x.svg: cannot write:"), "{err}");
}

#[test]
fn render_of_a_bad_scenario_exits_2_without_writing() {
    let dir = temp_dir("render-bad");
    let file = dir.join("bad.toml");
    std::fs::write(&file, edit("radius = 0.2", "radius = -1")).unwrap();
    let svg_path = dir.join("bad.svg");
    let out = run(&["render", file.to_str().unwrap(), "--svg", svg_path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("robot.radius: must be > 0, got -1"), "{}", stderr(&out));
    assert!(!svg_path.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_solver_json_is_an_array_of_one_object_per_problem() {
    let dir = temp_dir("bench-solver");
    let json = dir.join("solver.json");
    let out = run(&["bench", "solver", "--json", json.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = value.as_array().expect("a JSON array, one object per problem");
    let grids: Vec<&str> = rows.iter().map(|r| r["grid"].as_str().unwrap()).collect();
    assert_eq!(grids, ["32x32", "64x64"]);
    for row in rows {
        for key in [
            "sweeps",
            "ns_per_cell_update",
            "solve_us",
            "gauss_seidel_sweeps",
            "gauss_seidel_us",
            "speedup",
        ] {
            assert!(row[key].as_f64().is_some_and(|v| v > 0.0), "{key} in {row}");
        }
        assert!(row["residual"].is_number() && row["converged"].is_boolean(), "{row}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
