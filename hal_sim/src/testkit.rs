//! The small kit that hal_sim's tests, its benches and the end-to-end tests (`ehpf-tests`)
//! share: the shipped scenarios and maps, fresh folders, free points of a world, a wall to
//! range against, a simulation core, and the bits of a driven path.
//!
//! Where it sits: beside the simulator, host only, used by no other module. These are
//! panicking conveniences (STYLE.md habit 13): a failure here is a broken fixture, so each
//! panics saying what went wrong instead of returning an error. The paper's world is
//! [`crate::paper::world`]; a whole run is [`crate::sim::run_recorded`].

use core::cell::RefCell;
use std::path::PathBuf;

use firmware::geometry::{Pose, Vec2};

use crate::devices::SimCore;
use crate::robot::DiffDrive;
use crate::sim::RunOutput;
use crate::sonar::SonarModel;
use crate::world::{Rect, World};

/// One cycle's pose as f32 bits: x, y, heading (what "the same path bit for bit" compares).
pub type PoseBits = (u32, u32, u32);

/// The workspace's `scenarios/` folder.
pub fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("scenarios")
}

/// Every shipped scenario file (`scenarios/*.toml`), sorted by name.
///
/// # Panics
/// If the folder cannot be read.
pub fn shipped_scenarios() -> Vec<PathBuf> {
    let dir = scenarios_dir();
    crate::scenario::files_in(&dir).unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
}

/// `scenarios/paper-single-obstacle.toml`, the paper's case as a file.
pub fn paper_file() -> PathBuf {
    scenarios_dir().join("paper-single-obstacle.toml")
}

/// The text of [`paper_file`].
///
/// # Panics
/// If the file cannot be read.
pub fn paper_text() -> String {
    let path = paper_file();
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The paper's scenario text with a world that changes and faults: a door across the gap
/// left of the bar from attempt 2 on, a box dropped in the right-hand gap 200 s into every
/// attempt (after the robot has passed it), a person walking across the lower room, and mild
/// sonar faults (crosstalk, ghosts, one stuck and one dead transducer) and wheel slip.
pub fn changing_world_text() -> String {
    let text = paper_text();
    let extra = "\n[[world.rect]]                 # a door closing the gap left of the bar\n\
                 corner = [0.0, 7.0]\nlength = 4.0\nwidth = 0.5\nfrom_attempt = 2\n\n\
                 [[world.polygon]]              # a box dropped late in every attempt\n\
                 points = [[10.6, 5.0], [11.4, 5.0], [11.4, 5.6], [10.6, 5.6]]\nfrom_s = 200.0\n\n\
                 [[world.mover]]                # a person crossing the lower room\n\
                 radius = 0.25\nspeed = 0.4\npoints = [[1.0, 4.5], [11.0, 4.5]]\n";
    let faults = "\n[faults]\ncrosstalk = 0.05\nghost = 0.01\nstuck = [3]\ndead = [9]\n\
                  wheel_slip = 0.02\n";
    let with_shapes = text.replacen("\n[robot]", &format!("{extra}\n[robot]"), 1);
    format!("{with_shapes}{faults}")
}

/// The real maps the project is tried on (`../shared/maps/` beside the workspace).
pub fn shared_maps_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/maps")
}

/// A fresh, empty folder for one test's files, unique to this process and `name`.
///
/// # Panics
/// If it cannot be created.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ehpf-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// The centres of a `per_side` × `per_side` lattice over `world` (square cells of its larger
/// side / `per_side`) that are more than `margin_m` from every obstacle, row by row from the
/// bottom.
pub fn free_points(world: &World<'_>, per_side: usize, margin_m: f32) -> Vec<Vec2> {
    let (lo, hi) = (world.min(), world.max());
    let step = (hi - lo).max() / per_side.max(1) as f32;
    let mut out = Vec::new();
    for row in 0..per_side {
        for col in 0..per_side {
            let p = lo + Vec2::new(col as f32 + 0.5, row as f32 + 0.5) * step;
            if p.x < hi.x && p.y < hi.y && world.clearance(p) > margin_m {
                out.push(p);
            }
        }
    }
    out
}

/// A scenario file's text on a map alone: `map` as the file will name it (a path relative to
/// the scenario's folder, or absolute), `resolution_m` for a MovingAI `.map`, the robot from
/// `start` (heading 45°) to `goal`, everything else at its default.
pub fn map_scenario_text(
    name: &str,
    map: &str,
    resolution_m: Option<f32>,
    start: Vec2,
    goal: Vec2,
) -> String {
    let resolution = resolution_m.map(|r| format!("map_resolution = {r}\n")).unwrap_or_default();
    format!(
        "name = \"{name}\"\n[world]\nmap = {map:?}\n{resolution}[robot]\nstart = [{}, {}, 45]\n\
         goal = [{}, {}]\n",
        start.x, start.y, goal.x, goal.y
    )
}

/// A 12 m × 12 m room with a wall across it whose face is the line x = `face_x_m` (0.5 m
/// thick, floor to ceiling): what a ranger facing +x from (6, 6) measures.
///
/// # Panics
/// If the wall does not fit the room.
pub fn wall_world(face_x_m: f32) -> World<'static> {
    let mut w = World::new(Vec2::new(12.0, 12.0)).unwrap_or_else(|e| panic!("{e}"));
    let wall =
        Rect { corner: Vec2::new(face_x_m, 0.0), length_m: 0.5, width_m: 12.0, heading_rad: 0.0 };
    w.add_rect(wall).unwrap_or_else(|e| panic!("{e}"));
    w
}

/// The simulated devices' core in `world`: the default robot at `pose` with `sonar`, noise
/// seeded by `seed`, in the `RefCell` the devices share.
pub fn core<'w, 'm>(
    world: &'w World<'m>,
    sonar: SonarModel,
    pose: Pose,
    seed: u64,
) -> RefCell<SimCore<'w, 'm>> {
    RefCell::new(SimCore::new(world, DiffDrive::default(), sonar, pose, seed))
}

/// Every cycle's pose of every attempt of `output`, in order, as f32 bits.
pub fn pose_bits(output: &RunOutput) -> Vec<Vec<PoseBits>> {
    output
        .recorder
        .attempts
        .iter()
        .map(|a| {
            a.cycles
                .iter()
                .map(|c| {
                    let p = c.pose;
                    (p.position.x.to_bits(), p.position.y.to_bits(), p.heading_rad.to_bits())
                })
                .collect()
        })
        .collect()
}
