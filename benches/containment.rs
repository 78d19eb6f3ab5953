//! One step of containment: 200,000 fast particles in a box of six inward walls
//! (`pentagrid_scenarios::containment`, the scene of `tests/containment.rs`) — the accelerated
//! path (default settings), brute force, the tight loop a user would write for the box (six
//! axis planes inline, `pentagrid_cli::baseline::tight`) and the floor; and the same box as
//! one container (`containment::container`, an `Inverted<Cuboid>`): its accelerated step
//! (default settings: `Strategy::Auto`) and its brute force.
//!
//! Every timed step starts from a clone of the same seeded state (not timed); the pipeline's
//! cell table is filled by an untimed step first.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use pentagrid::{integrate, reference, Conversion, Pipeline, Settings};
use pentagrid_benches::{leak, State, MAX_BOUNCES};
use pentagrid_cli::baseline::tight::AxisBox;
use pentagrid_scenarios::containment::{self, ContainmentGrid, DT};
use pentagrid_scenarios::game::Tables;
use std::hint::black_box;
use std::time::Duration;

#[path = "timed_step.rs"]
mod timed_step;
use timed_step::bench_step;

fn bench(c: &mut Criterion) {
    let scene = leak(containment::walls());
    let (position, velocity) = containment::particles(containment::PARTICLES, containment::SEED);
    let state = State { position, velocity };
    let mut group = c.benchmark_group("containment");
    group.throughput(Throughput::Elements(state.len() as u64));

    let tables = Box::leak(Box::new(Tables::new(
        ContainmentGrid::POSITION_CELLS,
        1 << 18,
        1 << 20,
    )));
    let mut pipeline = Pipeline::new(
        containment::grid(Conversion::Fast),
        scene,
        Settings::default(),
        tables.as_storage(),
    )
    .expect("valid pipeline");
    let stats = pipeline
        .step(&mut state.clone().particles(), DT)
        .expect("valid step");
    eprintln!("containment/accelerated: {stats:?}");
    bench_step(&mut group, "accelerated", &state, |s| {
        black_box(pipeline.step(&mut s.particles(), DT).expect("valid step"));
    });
    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    bench_step(&mut group, "brute_force", &state, |s| {
        black_box(reference::step(scene, &mut s.particles(), DT, &exact).expect("valid step"));
    });
    let tight = AxisBox::new(
        Vec3::ZERO,
        Vec3::splat(containment::SIZE),
        scene[0].response,
    );
    bench_step(&mut group, "tight_loop", &state, |s| {
        black_box(tight.step(&mut s.position, &mut s.velocity, DT, MAX_BOUNCES));
    });
    let container = leak(containment::container());
    let tables = Box::leak(Box::new(Tables::new(
        ContainmentGrid::POSITION_CELLS,
        1 << 18,
        1 << 20,
    )));
    let mut pipeline = Pipeline::new(
        containment::grid(Conversion::Fast),
        container,
        Settings::default(),
        tables.as_storage(),
    )
    .expect("valid pipeline");
    let stats = pipeline
        .step(&mut state.clone().particles(), DT)
        .expect("valid step");
    eprintln!(
        "containment/container_accelerated ({:?}): {stats:?}",
        pipeline.strategy()
    );
    bench_step(&mut group, "container_accelerated", &state, |s| {
        black_box(pipeline.step(&mut s.particles(), DT).expect("valid step"));
    });
    bench_step(&mut group, "container_brute_force", &state, |s| {
        black_box(reference::step(container, &mut s.particles(), DT, &exact).expect("valid step"));
    });
    bench_step(&mut group, "floor", &state, |s| {
        integrate(&mut s.particles(), DT).expect("valid step");
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(15)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
