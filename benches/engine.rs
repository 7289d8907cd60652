//! Criterion benchmarks of the engine's hot loop: one damped-dynamics step
//! (forces, integration, neighbour-list upkeep) on a synthetic pile, and
//! one neighbour-list rebuild (cell sort and list) on the same piles.
//! `towspread bench` prints the step as particle-steps per second.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use towspread::bench::synthetic_pile;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("damped_step");
    for n in [500usize, 3000, 30000] {
        let (mut sim, mut field, stepper) = synthetic_pile(n);
        sim.list.rebuild(&mut sim.particles);
        field.compute(&mut sim.particles, &sim.list);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| stepper.step(&mut field, &mut sim.particles, &mut sim.list))
        });
    }
    group.finish();
}

fn rebuild(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbour_rebuild");
    for n in [3000usize, 30000] {
        let (mut sim, _, _) = synthetic_pile(n);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| sim.list.rebuild(&mut sim.particles))
        });
    }
    group.finish();
}

criterion_group!(benches, step, rebuild);
criterion_main!(benches);
