//! Scenario files through the library: the paper's file equals the built-in, defaults and
//! unit conversion, relative map paths, and no panic on any input.

use std::f32::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

use firmware::geometry::{Pose, Vec2};
use hal_sim::scenario::{RunSpec, Scenario, SonarSpec};
use hal_sim::testkit::{self, free_points, paper_text, temp_dir};
use proptest::prelude::*;

fn parse(text: &str) -> Result<Scenario, hal_sim::scenario::ScenarioError> {
    Scenario::from_toml_str(text, Path::new("t.toml"), Path::new("."))
}

const MINIMAL: &str = r#"
name = "minimal"
[world]
size = [5.0, 4.0]
[robot]
start = [1.0, 1.0]
goal = [4.0, 3.0]
"#;

#[test]
fn paper_file_equals_the_built_in() {
    let file = Scenario::load(&testkit::paper_file()).unwrap();
    let built_in = Scenario::paper_single_obstacle();
    assert_eq!(file.name, built_in.name);
    assert_eq!(file.world.size_m, built_in.world.size_m);
    assert_eq!(file.world.rects, built_in.world.rects);
    assert_eq!(file.world.polygons, built_in.world.polygons);
    assert!(file.world.map.is_none() && built_in.world.map.is_none());
    assert_eq!(file.robot, built_in.robot);
    assert_eq!(file.sonar, built_in.sonar);
    assert_eq!(file.run, built_in.run);
    assert!(file.source.ends_with("paper-single-obstacle.toml"));
    assert_eq!(built_in.source, "<built-in>");
}

#[test]
fn built_in_matches_the_paper_and_builds() {
    let s = Scenario::paper_single_obstacle();
    assert_eq!(s.robot.start, Pose::new(10.0, 11.0, 0.0));
    assert_eq!(s.robot.goal, Vec2::new(2.0, 2.0));
    assert_eq!(s.sonar.count, 16);
    assert_eq!(s.sonar.range_m, 3.0);
    assert!((s.sonar.beam_rad - 25.0_f32.to_radians()).abs() < 1e-7);
    let world = s.world().unwrap();
    assert_eq!(world.rects().len(), 1);
    assert_eq!(world.max(), Vec2::new(12.0, 12.0));
    assert!(world.is_occupied(Vec2::new(7.0, 7.25)), "inside the 6 m × 0.5 m rectangle");
    assert!(!world.disk_collides(s.robot.start.position, s.robot.radius_m));
}

#[test]
fn the_planner_is_guided_unless_the_file_says_paper() {
    use firmware::config::PlannerMode;
    assert_eq!(parse(MINIMAL).unwrap().planner.mode, PlannerMode::Guided);
    let paper = format!("{MINIMAL}[planner]\nmode = \"paper\"\n");
    assert_eq!(parse(&paper).unwrap().planner.mode, PlannerMode::Paper);
    let guided = format!("{MINIMAL}[planner]\nmode = \"guided\"\n");
    assert_eq!(parse(&guided).unwrap().planner.mode, PlannerMode::Guided);
    let setup = hal_sim::sim::SimSetup::from_scenario(&parse(&paper).unwrap()).unwrap();
    assert_eq!(setup.config.mode, PlannerMode::Paper);
}

#[test]
fn omitted_fields_take_their_documented_defaults() {
    let s = parse(MINIMAL).unwrap();
    assert_eq!(s.robot.radius_m, 0.2);
    assert_eq!(s.robot.max_speed_m_s, 0.5);
    assert_eq!(s.robot.start.heading_rad, 0.0);
    assert_eq!(s.sonar, SonarSpec::default());
    assert_eq!(s.run, RunSpec::default());
    assert_eq!(s.run.attempts, 3);
    assert_eq!(s.run.rate_hz, 10.0);
    assert_eq!(s.run.max_time_s, 600.0);
    assert_eq!(s.run.seed, 1);
    assert!(s.world.rects.is_empty() && s.world.polygons.is_empty());
}

#[test]
fn degrees_in_the_file_are_radians_inside() {
    let text = r#"
name = "angles"
[world]
size = [10.0, 10.0]
[[world.rect]]
corner = [5.0, 1.0]
length = 2.0
width = 0.5
heading = 90
[robot]
start = [1.0, 1.0, 90]
goal = [8.0, 8.0]
[sonar]
beam = 30
"#;
    let s = parse(text).unwrap();
    assert!((s.robot.start.heading_rad - FRAC_PI_2).abs() < 1e-6);
    assert!((s.world.rects[0].heading_rad - FRAC_PI_2).abs() < 1e-6);
    assert!((s.sonar.beam_rad - 30.0_f32.to_radians()).abs() < 1e-6);
    // Headings wrap: 270° is -90°.
    let s = parse(&MINIMAL.replace("start = [1.0, 1.0]", "start = [1.0, 1.0, 270.0]")).unwrap();
    assert!((s.robot.start.heading_rad + FRAC_PI_2).abs() < 1e-5);
}

#[test]
fn integers_are_accepted_where_numbers_are_expected() {
    let s = parse(&MINIMAL.replace("[5.0, 4.0]", "[5, 4]")).unwrap();
    assert_eq!(s.world.size_m, Some(Vec2::new(5.0, 4.0)));
}

#[test]
fn errors_are_one_line_naming_file_and_field() {
    let err = parse(&MINIMAL.replace("goal = [4.0, 3.0]", "goal = [4.0, 3.0]\nradius = -0.1"))
        .unwrap_err();
    assert_eq!(err.to_string(), "t.toml: robot.radius: must be > 0, got -0.1");
    assert_eq!(err.file, "t.toml");
    assert_eq!(err.field, "robot.radius");
    let err = Scenario::load(Path::new("/nonexistent/dir/x.toml")).unwrap_err();
    assert!(err.to_string().starts_with("/nonexistent/dir/x.toml: cannot read:"), "{err}");
}

#[test]
fn map_path_is_relative_to_the_scenario_folder() {
    let maps = testkit::shared_maps_dir();
    assert!(maps.is_dir(), "the shared maps are expected at {}", maps.display());
    // Place the scenario in a folder next to the map via a relative path with `..`.
    let dir = temp_dir("relative");
    let map = maps.join("movingai/mapf/room-32-32-4.map");
    let loaded = hal_sim::map::load_movingai(&map, 0.5).unwrap();
    let world = hal_sim::world::World::from_map(loaded.as_map());
    let free = free_points(&world, 40, 0.4);
    let (start, goal) = (free[0], free[free.len() - 1]);
    let relative = pathdiff(&map, &dir);
    let text =
        testkit::map_scenario_text("room", &relative.display().to_string(), Some(0.5), start, goal);
    let file = dir.join("room.toml");
    std::fs::write(&file, text).unwrap();
    let s = Scenario::load(&file).unwrap();
    let spec = s.world.map.as_ref().unwrap();
    assert_eq!(spec.resolution_m, Some(0.5));
    let world = s.world().unwrap();
    assert!(world.map().is_some());
    assert!((world.max().x - world.min().x - 16.0).abs() < 1e-4, "32 cells of 0.5 m");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `target` relative to `base` (both absolute), with as many `..` as needed.
fn pathdiff(target: &Path, base: &Path) -> PathBuf {
    let t: Vec<_> = target.components().collect();
    let b: Vec<_> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    out
}

#[test]
fn on_map_builds_a_scenario_from_command_line_values() {
    let map = testkit::shared_maps_dir().join("ros/roomba_stage/lse_arena.yaml");
    let loaded = hal_sim::map::load_ros_yaml(&map).unwrap();
    let world = hal_sim::world::World::from_map(loaded.as_map());
    let free = free_points(&world, 40, 0.4);
    let (start, goal) = (free[0], free[free.len() - 1]);
    let s = Scenario::on_map(&map, None, Pose::new(start.x, start.y, 0.5), goal).unwrap();
    assert_eq!(s.source, "<command line>");
    assert!((s.robot.start.heading_rad - 0.5).abs() < 1e-6);
    assert_eq!(s.robot.goal, goal);
    let err = Scenario::on_map(&map, None, Pose::new(-100.0, 0.0, 0.0), goal).unwrap_err();
    assert!(err.to_string().starts_with("<command line>: robot.start:"), "{err}");
}

/// Bits of TOML that stress the parser and the validator.
fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_owned()),
        Just("-inf".to_owned()),
        Just("1e400".to_owned()),
        Just("-0.0".to_owned()),
        Just("0".to_owned()),
        Just("99999999999999999999".to_owned()),
        Just("[".to_owned()),
        Just("]".to_owned()),
        Just("\"".to_owned()),
        Just("[[world.polygon]]\npoints = [[0,0],[1,1],[1,0],[0,1]]\n".to_owned()),
        Just("[[world.rect]]\n".to_owned()),
        Just("\nmap = \"nowhere.yaml\"\n".to_owned()),
        Just("{ a = 1 }".to_owned()),
        Just("\n[robot]\n".to_owned()),
        Just("=".to_owned()),
        "[ -~]{0,12}",
        (-1.0e6f64..1.0e6).prop_map(|v| v.to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]

    /// Random edits of the paper's file give a scenario or a one-line error, never a panic.
    #[test]
    fn mutated_scenarios_never_panic(
        edits in prop::collection::vec((0.0f64..1.0, 0usize..4, fragment()), 1..4)
    ) {
        let mut text = paper_text();
        for (at, len, insert) in edits {
            let mut i = (at * text.len() as f64) as usize;
            while !text.is_char_boundary(i) { i -= 1; }
            let mut j = (i + len).min(text.len());
            while !text.is_char_boundary(j) { j -= 1; }
            text.replace_range(i..j, &insert);
        }
        match parse(&text) {
            Ok(s) => { prop_assert!(s.world().is_ok()); }
            Err(e) => {
                let line = e.to_string();
                prop_assert!(line.starts_with("t.toml: "), "{}", line);
                prop_assert!(!line.contains('\n'), "{}", line);
            }
        }
    }

    /// Arbitrary text never panics the parser.
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        if let Err(e) = parse(&text) {
            prop_assert!(!e.to_string().contains('\n'));
        }
    }
}
