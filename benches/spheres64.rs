//! One step of 200,000 particles among 64 spheres spread in a 64 m cube, most particles far
//! from every sphere: the accelerated path (sampled and conservative culling, precise and
//! fast conversion), brute force, and the bare Euler step (the floor).
//!
//! Every timed step starts from a clone of the same seeded state (not timed); the pipelines'
//! cell tables are filled by an untimed step first, as in a running effect.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pentagrid::{integrate, reference, Conversion, Settings};
use pentagrid_benches::{
    conservative, leak, sampled, scattered, sphere_pipeline, spheres, DT, MAX_BOUNCES,
};
use std::hint::black_box;
use std::time::Duration;

/// Particles in the scene.
const N: usize = 200_000;

#[path = "timed_step.rs"]
mod timed_step;
use timed_step::bench_step;

fn bench(c: &mut Criterion) {
    let scene = leak(spheres::<64>(64));
    let state = scattered(N, scene, 200_000);

    let mut group = c.benchmark_group("spheres64");
    group.throughput(Throughput::Elements(N as u64));

    let variants: [(&str, Conversion, Settings); 4] = [
        (
            "accelerated_sampled/precise",
            Conversion::Precise,
            sampled(),
        ),
        ("accelerated_sampled/fast", Conversion::Fast, sampled()),
        (
            "accelerated_conservative/precise",
            Conversion::Precise,
            conservative(),
        ),
        (
            "accelerated_conservative/fast",
            Conversion::Fast,
            conservative(),
        ),
    ];
    for (name, conversion, settings) in variants {
        let mut pipeline = sphere_pipeline(scene, conversion, settings);
        let stats = pipeline
            .step(&mut state.clone().particles(), DT)
            .expect("valid step");
        eprintln!("spheres64/{name}: {stats:?}");
        bench_step(&mut group, name, &state, |s| {
            black_box(pipeline.step(&mut s.particles(), DT).expect("valid step"));
        });
    }
    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    bench_step(&mut group, "brute_force", &state, |s| {
        black_box(reference::step(scene, &mut s.particles(), DT, &exact).expect("valid step"));
    });
    bench_step(&mut group, "floor", &state, |s| {
        integrate(&mut s.particles(), DT).expect("valid step");
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
