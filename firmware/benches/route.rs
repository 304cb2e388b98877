//! Criterion benchmarks of the route field ([`firmware::route`]): one whole wave over the
//! occupancy memory, from the goal until it is done, on an open memory and on one with walls
//! in it (a comb of walls with gaps, so the wave winds), timed per settled cell.
//!
//! `cargo bench -p firmware --bench route`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use firmware::Vec2;
use firmware::occupancy::{EVIDENCE_MAX, MEMORY_SIDE, Occupancy};
use firmware::route::{Passage, RouteField, RouteStatus};
use std::hint::black_box;

/// Memory cell size of the benchmark, metres.
const CELL_M: f32 = 0.3;

/// An unknown memory centred at (`side`/2, `side`/2), with walls across it every 3 m that
/// leave a 1 m gap at alternate ends, when `walls`.
fn memory(walls: bool) -> Occupancy {
    let side = MEMORY_SIDE as f32 * CELL_M;
    let mut mem = Occupancy::new();
    mem.reset(CELL_M, Vec2::new(side / 2.0, side / 2.0)).expect("a valid cell size");
    if walls {
        for (k, row) in (10..MEMORY_SIDE - 10).step_by(10).enumerate() {
            let gap = if k % 2 == 0 { 2..6 } else { MEMORY_SIDE - 6..MEMORY_SIDE - 2 };
            for col in (0..MEMORY_SIDE).filter(|c| !gap.contains(c)) {
                let c = mem.cell(col, row).expect("inside the memory");
                mem.add(c, EVIDENCE_MAX);
            }
        }
    }
    mem
}

/// The whole wave from a goal near one corner toward the far one; returns the work it took.
fn wave(route: &mut RouteField, mem: &Occupancy, passage: Passage) -> u32 {
    let side = MEMORY_SIDE as f32 * CELL_M;
    let (goal, centre) = (Vec2::new(1.0, 1.0), Vec2::new(side - 1.0, side - 1.0));
    route.begin(mem, goal, centre, passage);
    // Bounded: each step does at least one unit of work.
    for _ in 0..1_000_000 {
        if route.step(mem, 10_000) != RouteStatus::Running {
            break;
        }
    }
    route.work()
}

fn benches(c: &mut Criterion) {
    let mut route = Box::new(RouteField::new());
    for (name, walls) in [("open", false), ("walls", true)] {
        let mem = memory(walls);
        let mut group = c.benchmark_group(format!("route/{name}"));
        group.throughput(Throughput::Elements((MEMORY_SIDE * MEMORY_SIDE) as u64));
        group.bench_function("whole wave per memory cell", |b| {
            b.iter(|| black_box(wave(&mut route, &mem, Passage::Believed)))
        });
        group.finish();
    }
}

criterion_group!(route, benches);
criterion_main!(route);
