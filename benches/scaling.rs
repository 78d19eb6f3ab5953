//! How the accelerated step (sampled culling, precise conversion) scales: with the number of
//! particles (25k to 1M, among 64 spheres) and with the number of objects (1 to 256 spheres,
//! 200k particles, on the paper's 16³ grid and on a 32³ one). Particles are scattered
//! uniformly, so most are far from every object.
//! Throughput is in particles, so the report gives the time per particle. The particle series
//! also times the bare Euler step at each count, to separate the memory traffic of larger
//! states from the collision work.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use glam::Vec3;
use pentagrid::shape::Sphere;
use pentagrid::{integrate, Collider, Conversion, DirectionWindow, FixedStorage, Grid, Pipeline};
use pentagrid_benches::{
    leak, leaked_storage, sampled, scattered, sphere_pipeline, spheres, State, DT, WORLD,
};
use std::hint::black_box;
use std::time::Duration;

/// Particle counts of the first series.
const COUNTS: [usize; 6] = [25_000, 50_000, 100_000, 200_000, 400_000, 1_000_000];

/// Particles of the second series.
const N: usize = 200_000;

fn particles(c: &mut Criterion) {
    let scene = leak(spheres::<64>(64));
    let mut pipeline = sphere_pipeline(scene, Conversion::Precise, sampled());
    let mut group = c.benchmark_group("scaling_particles");
    for n in COUNTS {
        let state = scattered(n, scene, n as u64);
        let stats = pipeline
            .step(&mut state.clone().particles(), DT)
            .expect("valid step");
        eprintln!("scaling_particles/{n}: {stats:?}");
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(
            BenchmarkId::new("accelerated_sampled", n),
            &state,
            |b, state| {
                b.iter_batched(
                    || state.clone(),
                    |mut s| {
                        black_box(pipeline.step(&mut s.particles(), DT).expect("valid step"));
                        s
                    },
                    BatchSize::LargeInput,
                );
            },
        );
        group.bench_with_input(BenchmarkId::new("floor", n), &state, |b, state| {
            b.iter_batched(
                || state.clone(),
                |mut s| {
                    integrate(&mut black_box(&mut s).particles(), DT).expect("valid step");
                    s
                },
                BatchSize::LargeInput,
            );
        });
    }
    group.finish();
}

/// One point of the object series: `K` spheres.
/// Time one step of `state` through `pipeline` as `accelerated_sampled/K` in `group`.
fn time_objects<
    const K: usize,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    pipeline: &mut Pipeline<'_, &'static [Collider<Sphere>; K], NX, NY, NZ, NU, NV>,
    state: &State,
) {
    let stats = pipeline
        .step(&mut state.clone().particles(), DT)
        .expect("valid step");
    eprintln!("{name}/{K}: {stats:?}");
    group.bench_with_input(
        BenchmarkId::new("accelerated_sampled", K),
        state,
        |b, state| {
            b.iter_batched(
                || state.clone(),
                |mut s| {
                    black_box(pipeline.step(&mut s.particles(), DT).expect("valid step"));
                    s
                },
                BatchSize::LargeInput,
            );
        },
    );
}

fn objects_case<const K: usize>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
) {
    let scene = leak(spheres::<K>(K as u64));
    let state = scattered(N, scene, 200_000);
    let mut pipeline = sphere_pipeline(scene, Conversion::Precise, sampled());
    time_objects(group, "scaling_objects", &mut pipeline, &state);
}

/// [`objects_case`] on a 32 × 32 × 32 × 32 × 16 grid (2 m cells): a finer position grid keeps
/// more particles far as the objects multiply.
fn objects_fine_case<const K: usize>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
) {
    let scene = leak(spheres::<K>(K as u64));
    let state = scattered(N, scene, 200_000);
    let storage: &'static mut FixedStorage<32_768, 131_072, 262_144, 32_768> = leaked_storage();
    let window = DirectionWindow::full(Vec3::Y).expect("valid window");
    let grid =
        Grid::<32, 32, 32, 32, 16>::new(WORLD, window, Conversion::Precise).expect("valid grid");
    let mut pipeline =
        Pipeline::new(grid, scene, sampled(), storage.as_storage()).expect("valid pipeline");
    time_objects(group, "scaling_objects_fine", &mut pipeline, &state);
}

fn objects_fine(c: &mut Criterion) {
    let mut group = c.benchmark_group("scaling_objects_fine");
    group.throughput(Throughput::Elements(N as u64));
    objects_fine_case::<1>(&mut group);
    objects_fine_case::<16>(&mut group);
    objects_fine_case::<64>(&mut group);
    objects_fine_case::<256>(&mut group);
    group.finish();
}

fn objects(c: &mut Criterion) {
    let mut group = c.benchmark_group("scaling_objects");
    group.throughput(Throughput::Elements(N as u64));
    objects_case::<1>(&mut group);
    objects_case::<4>(&mut group);
    objects_case::<16>(&mut group);
    objects_case::<64>(&mut group);
    objects_case::<256>(&mut group);
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(15)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2));
    targets = particles, objects, objects_fine
}
criterion_main!(benches);
