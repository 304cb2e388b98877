//! Criterion benchmarks of the closed loop and of the baselines it is compared with, measured
//! in the same run: the whole paper scenario (all attempts, simulator included), its first
//! attempt, every shipped scenario's first attempt, and the whole-map planners on the paper
//! world. `ehpf-sim bench scenarios` reports per-cycle times; this is the statistical view.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hal_sim::baseline::{self, Baseline, BaselineConfig, HarmonicProblem};
use hal_sim::scenario::Scenario;
use hal_sim::sim::{self, SimSetup};
use hal_sim::testkit;

fn paper(c: &mut Criterion) {
    let world = hal_sim::paper::world().unwrap();
    let setup = SimSetup::paper();
    let mut g = c.benchmark_group("paper");
    g.sample_size(10);
    g.bench_function("whole_run_3_attempts", |b| {
        b.iter(|| black_box(sim::run_digest(&world, &setup).unwrap()))
    });
    let first = SimSetup { attempts: 1, ..setup };
    g.bench_function("first_attempt", |b| {
        b.iter(|| black_box(sim::run_digest(&world, &first).unwrap()))
    });
    let cfg = BaselineConfig::default();
    let (s, goal) = (setup.start.position, setup.goal);
    g.bench_function("baseline_theta_star", |b| {
        b.iter(|| black_box(baseline::shortest_path(&world, s, goal, &cfg)))
    });
    g.bench_function("baseline_harmonic_eq1_f32", |b| {
        b.iter(|| {
            black_box(Baseline::Harmonic(HarmonicProblem::Dirichlet).plan(&world, s, goal, &cfg))
        })
    });
    g.bench_function("baseline_attractive_repulsive", |b| {
        b.iter(|| black_box(baseline::attractive_repulsive(&world, s, goal, &cfg)))
    });
    g.finish();
}

fn scenarios(c: &mut Criterion) {
    let mut g = c.benchmark_group("scenario_first_attempt");
    g.sample_size(10);
    for path in testkit::shipped_scenarios() {
        let scenario = Scenario::load(&path).unwrap();
        let world = scenario.world().unwrap();
        let setup = SimSetup { attempts: 1, ..SimSetup::from_scenario(&scenario).unwrap() };
        g.bench_function(&scenario.name, |b| {
            b.iter(|| black_box(sim::run_digest(&world, &setup).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, paper, scenarios);
criterion_main!(benches);
