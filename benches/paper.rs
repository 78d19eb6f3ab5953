//! One step of the paper's scene (smoke plume, sphere, ground plane) at 200,000 particles:
//! the accelerated path (sampled and conservative culling, precise and fast direction
//! conversion), brute force, the tight loop a user would write for the scene (the sphere and
//! the plane inline, `pentagrid_cli::baseline::tight`), and the bare Euler step (the floor;
//! the paper's scene has no forces, so it is also the fused floor).
//!
//! The state is the plume after the experiment's 40 frames, stepped by the accelerated
//! path. Every timed step starts from a clone of that state (not timed), with a pipeline
//! whose cell table was filled by the frames before, as in a running effect.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pentagrid::{integrate, reference, Conversion, Settings};
use pentagrid_benches::{
    conservative, leak, paper_pipeline, paper_state, sampled, PaperPipeline, State, MAX_BOUNCES,
};
use pentagrid_cli::baseline::tight::SpherePlane;
use pentagrid_scenarios::scenario::paper;
use std::hint::black_box;
use std::time::Duration;

#[path = "timed_step.rs"]
mod timed_step;
use timed_step::bench_step;

/// One untimed step, printed, so the report shows where the particles went.
fn warm(name: &str, pipeline: &mut PaperPipeline, state: &State) {
    let mut s = state.clone();
    let stats = pipeline
        .step(&mut s.particles(), paper::DT)
        .expect("valid step");
    eprintln!("paper/{name}: {stats:?}");
}

fn bench(c: &mut Criterion) {
    let scene = leak(paper::scene());
    let mut sampled_precise = paper_pipeline(scene, Conversion::Precise, sampled());
    let state = paper_state(&mut sampled_precise);
    eprintln!(
        "paper: {} particles after {} frames",
        state.len(),
        paper::FRAMES
    );

    let mut group = c.benchmark_group("paper");
    group.throughput(Throughput::Elements(state.len() as u64));

    let variants: [(&str, Conversion, Settings); 4] = [
        // What `Pipeline::new` chooses for two objects: the direct strategy.
        ("accelerated_default", Conversion::Fast, Settings::default()),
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
    warm("accelerated_sampled/precise", &mut sampled_precise, &state);
    bench_step(&mut group, "accelerated_sampled/precise", &state, |s| {
        black_box(
            sampled_precise
                .step(&mut s.particles(), paper::DT)
                .expect("valid step"),
        );
    });
    for (name, conversion, settings) in variants {
        let mut pipeline = paper_pipeline(scene, conversion, settings);
        warm(name, &mut pipeline, &state);
        bench_step(&mut group, name, &state, |s| {
            black_box(
                pipeline
                    .step(&mut s.particles(), paper::DT)
                    .expect("valid step"),
            );
        });
    }
    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    bench_step(&mut group, "brute_force", &state, |s| {
        let stats = reference::step(scene, &mut s.particles(), paper::DT, &exact);
        black_box(stats.expect("valid step"));
    });
    let tight = SpherePlane::new(scene);
    bench_step(&mut group, "tight_loop", &state, |s| {
        black_box(tight.step(&mut s.position, &mut s.velocity, paper::DT, MAX_BOUNCES));
    });
    bench_step(&mut group, "floor", &state, |s| {
        integrate(&mut s.particles(), paper::DT).expect("valid step");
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
