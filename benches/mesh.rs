//! Scene features at a price: 200,000 rain drops over a 10,082-triangle terrain mesh (with
//! its own BVH) and a ground plane (`pentagrid_scenarios::terrain`) — the accelerated path,
//! brute force (one BVH query per drop), the tight loop a user would write for the scene
//! (the mesh's own BVH and the plane inline, `pentagrid_cli::baseline::tight`) and the
//! floor — then the same scene with one kinematic paddle added, to show what
//! a moving collider costs when it is used.
//!
//! Every timed step starts from a clone of the same seeded state (not timed); the pipelines'
//! cell tables are filled by an untimed step first.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{Quat, Vec3};
use pentagrid::shape::Cuboid;
use pentagrid::{integrate, reference, Conversion, FixedStorage, Kinematic, Pipeline, Settings};
use pentagrid_benches::{leak, State, MAX_BOUNCES};
use pentagrid_cli::baseline::tight::MeshGround;
use pentagrid_scenarios::terrain::{self, Terrain, DT};
use std::hint::black_box;
use std::time::Duration;

#[path = "timed_step.rs"]
mod timed_step;
use timed_step::bench_step;

const N: usize = terrain::PARTICLES;
const CELLS: usize = terrain::CELLS;

fn bench(c: &mut Criterion) {
    let arrays: &'static mut Terrain = Box::leak(Box::new(Terrain::new()));
    let scene = leak(terrain::scene(arrays));
    let response = scene.1[0].response;
    let (position, velocity) = terrain::rain(N, terrain::SEED);
    let state = State { position, velocity };
    let mut group = c.benchmark_group("mesh10k");
    group.throughput(Throughput::Elements(N as u64));

    let storage = || {
        Box::leak(Box::new(FixedStorage::<
            CELLS,
            { terrain::CELL_SLOTS },
            { terrain::POOL_ENTRIES },
            CELLS,
        >::new()))
    };
    let mut pipeline = Pipeline::new(
        terrain::grid(Conversion::Fast),
        scene,
        Settings::conservative(MAX_BOUNCES).expect("valid settings"),
        storage().as_storage(),
    )
    .expect("valid pipeline");
    let stats = pipeline
        .step(&mut state.clone().particles(), DT)
        .expect("valid step");
    eprintln!("mesh10k/accelerated: {stats:?}");
    bench_step(&mut group, "accelerated", &state, |s| {
        black_box(pipeline.step(&mut s.particles(), DT).expect("valid step"));
    });

    // The same scene with one kinematic paddle sweeping through the rain.
    let plate = Cuboid::new(Vec3::ZERO, Vec3::new(0.2, 2.0, 3.0)).expect("valid box");
    let mut paddle = [
        Kinematic::new(plate, response, Vec3::new(0.0, 6.0, 0.0), Quat::IDENTITY)
            .expect("valid paddle"),
    ];
    paddle[0]
        .set_velocity(Vec3::new(15.0, 0.0, 0.0), Vec3::ZERO)
        .expect("finite");
    let table = Vec::leak(vec![0.0f32; CELLS]);
    let mut moving = Pipeline::with_kinematic(
        terrain::grid(Conversion::Fast),
        scene,
        paddle,
        Settings::conservative(MAX_BOUNCES).expect("valid settings"),
        storage().as_storage(),
        table,
    )
    .expect("valid pipeline");
    let stats = moving
        .step(&mut state.clone().particles(), DT)
        .expect("valid step");
    eprintln!("mesh10k/accelerated_kinematic: {stats:?}");
    bench_step(&mut group, "accelerated_kinematic", &state, |s| {
        black_box(moving.step(&mut s.particles(), DT).expect("valid step"));
    });

    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    bench_step(&mut group, "brute_force", &state, |s| {
        black_box(reference::step(scene, &mut s.particles(), DT, &exact).expect("valid step"));
    });
    let tight = MeshGround::new(scene);
    bench_step(&mut group, "tight_loop", &state, |s| {
        black_box(tight.step(&mut s.position, &mut s.velocity, DT, MAX_BOUNCES));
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
