//! On every shipped scenario no control cycle exceeds its work bounds: SOR sweeps per cycle
//! and per plan, the schedule (no overruns at simulated time), cycles per attempt, plans per
//! attempt, and wheel commands within the robot's limits.

use ehpf_tests::{load, run, shipped_scenarios};

/// `name`'s `what` number `index` used at most `bound` SOR sweeps.
fn assert_sweeps(name: &str, what: &str, index: u32, used: u32, bound: u32) {
    assert!(used <= bound, "{name}: {what} {index} used {used} sweeps (bound {bound})");
}

#[test]
fn no_cycle_exceeds_its_sweep_and_step_bounds_on_any_shipped_scenario() {
    let paths = shipped_scenarios();
    assert!(paths.len() >= 8, "scenarios missing: {paths:?}");
    for path in paths {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let r = run(&load(&name));
        let cfg = r.output.setup.config;
        let max_cycles = r.output.setup.max_time_us / cfg.period_us();
        for (i, log) in r.output.recorder.attempts.iter().enumerate() {
            let s = log.summary.unwrap_or_else(|| panic!("{name}: attempt {} never ended", i + 1));
            assert!(u64::from(s.cycles) <= max_cycles, "{name}: {} cycles", s.cycles);
            assert_eq!(s.overruns, 0, "{name}: overruns at simulated time");
            assert!(s.plans <= cfg.max_plans, "{name}: {} plans", s.plans);
            for c in &log.cycles {
                let rep = c.report;
                assert_sweeps(&name, "cycle", c.cycle, rep.sweeps, cfg.max_sweeps_per_cycle);
                let wheel = cfg.max_wheel_speed_mps + 1e-4;
                assert!(
                    rep.left_mps.abs() <= wheel && rep.right_mps.abs() <= wheel,
                    "{name}: cycle {} wheels ({}, {})",
                    c.cycle,
                    rep.left_mps,
                    rep.right_mps
                );
            }
            for p in &log.plans {
                assert_sweeps(&name, "plan", p.index, p.sweeps, cfg.max_sweeps_per_plan);
            }
        }
    }
}
