//! End-to-end tests of ehpf across the firmware and the simulator live in `tests/tests/`;
//! this library holds the helpers they share: loading the shipped scenarios, running one
//! through the closed loop ([`hal_sim::sim`]) and measuring it ([`hal_sim::report`]). What
//! hal_sim's own tests share too (folders, fixtures, pose bits) is [`hal_sim::testkit`].

use hal_sim::report::RunReport;
use hal_sim::scenario::Scenario;
use hal_sim::sim::{self, RunOutput, SimSetup};
pub use hal_sim::testkit::{scenarios_dir, shipped_scenarios};

/// Loads `scenarios/<name>.toml`, panicking with the scenario error if it is bad.
pub fn load(name: &str) -> Scenario {
    let path = scenarios_dir().join(format!("{name}.toml"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A finished closed-loop run and its report.
#[derive(Debug)]
pub struct Run {
    /// Everything the simulation recorded.
    pub output: RunOutput,
    /// The JSON run report, measured in the scenario's world.
    pub report: RunReport,
}

impl Run {
    /// One line per attempt, for assertion messages.
    pub fn describe(&self) -> String {
        let r = &self.report.metrics;
        let mut s = format!(
            "status {} len {:.2} m, {} collisions, clearance {:.3} m, {:.1} s, {} cycles",
            r.status, r.path_length_m, r.collisions, r.min_clearance_m, r.sim_time_s, r.cycles
        );
        for (i, a) in self.report.attempts.iter().enumerate() {
            let (m, last) = (&a.metrics, a.path.last().copied().unwrap_or_default());
            s.push_str(&format!(
                "\n  attempt {}: {} len {:.2} m, {:.1} s, {} cycles, {} collisions, clearance \
                 {:.3} m, sharp turns {}, ends at ({:.2}, {:.2})",
                i + 1,
                m.status,
                m.path_length_m,
                m.sim_time_s,
                m.cycles,
                m.collisions,
                m.min_clearance_m,
                m.sharp_turns,
                last.x,
                last.y
            ));
        }
        s
    }
}

/// Runs `scenario` through the closed loop and measures it.
pub fn run(scenario: &Scenario) -> Run {
    let setup = SimSetup::from_scenario(scenario).unwrap_or_else(|e| panic!("{e}"));
    run_setup(scenario, &setup)
}

/// Runs `scenario`'s world with a setup of the caller's (e.g. fewer attempts).
pub fn run_setup(scenario: &Scenario, setup: &SimSetup) -> Run {
    let world = scenario.world().unwrap_or_else(|e| panic!("{e}"));
    let output = sim::run_recorded(&world, setup).unwrap_or_else(|e| panic!("{e}"));
    let report = output.report(&world);
    Run { output, report }
}

/// Loads and runs `scenarios/<name>.toml`.
pub fn run_named(name: &str) -> Run {
    run(&load(name))
}
