//! Criterion benchmarks of the engine's hot loop: one damped-dynamics step
//! (forces, integration, neighbour-list upkeep) on a synthetic pile, and
//! one neighbour-list rebuild (cell sort and list) on the same piles.
//! `towspread bench` prints the step as particle-steps per second.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use towspread::bench::synthetic_pile;
use towspread::models::tow2d::TowModel;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("damped_step");
    for n in [500usize, 3000, 30000] {
        let (mut sim, mut field, stepper) = synthetic_pile(n);
        sim.list.rebuild(&mut sim.particles);
        field.compute(&mut sim.particles, &sim.list);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                stepper.step::<_, 2>(&mut TowModel::new(
                    &mut field,
                    &mut sim.particles,
                    &mut sim.list,
                ))
            })
        });
    }
    group.finish();
}

fn rebuild(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbour_rebuild");
    for n in [3000usize, 30000] {
        let (mut sim, _, _) = synthetic_pile(n);
        group.throughput(Throughput::Elements(n as u64));
        // Already in cell order: the sort moves nothing.
        group.bench_with_input(BenchmarkId::new("sorted", n), &n, |b, _| {
            b.iter(|| sim.list.rebuild(&mut sim.particles))
        });
        // Every particle moved by up to half a skin since the last build,
        // as when a rebuild is due: about a quarter change places.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let half = 0.5 * sim.list.skin;
        let mut moved = sim.particles.clone();
        for (x, y) in moved.x.iter_mut().zip(&mut moved.y) {
            *x += rng.random_range(-half..half);
            *y += rng.random_range(-half..half);
        }
        group.bench_with_input(BenchmarkId::new("moved", n), &n, |b, _| {
            b.iter_batched_ref(
                || moved.clone(),
                |p| sim.list.rebuild(p),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    // No plots: criterion's plotters backend wants system fonts, which
    // these machines do not have (it panicked drawing the comparison).
    config = Criterion::default().without_plots();
    targets = step, rebuild
}
criterion_main!(benches);
