//! Scene features at a price: 200,000 rain drops over a 10,082-triangle terrain mesh (with
//! its own BVH) and a ground plane — the accelerated path, brute force (one BVH query per
//! drop) and the floor — then the same scene with one kinematic paddle added, to show what
//! a moving collider costs when it is used.
//!
//! Every timed step starts from a clone of the same seeded state (not timed); the pipelines'
//! cell tables are filled by an untimed step first.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{Quat, Vec3};
use pentagrid::shape::{BvhNode, Cuboid, HalfSpace, MeshMode, TriMesh};
use pentagrid::{
    integrate, reference, Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Grid,
    Kinematic, Pipeline, Response, Settings,
};
use pentagrid_benches::{leak, State, DT, MAX_BOUNCES};
use pentagrid_scenarios::scenario::Rng;
use std::hint::black_box;
use std::time::Duration;

#[path = "timed_step.rs"]
mod timed_step;
use timed_step::bench_step;

/// Drops in the scene.
const N: usize = 200_000;
/// Terrain resolution: `2 * SIDE^2` triangles.
const SIDE: usize = 71;

type MeshGrid = Grid<32, 16, 32, 32, 16>;
const CELLS: usize = 32 * 16 * 32;

fn terrain() -> TriMesh<'static> {
    let mut vertices = Vec::with_capacity((SIDE + 1) * (SIDE + 1));
    for j in 0..=SIDE {
        for i in 0..=SIDE {
            let (x, z) = (
                -20.0 + 40.0 * i as f32 / SIDE as f32,
                -20.0 + 40.0 * j as f32 / SIDE as f32,
            );
            let y = 1.5 + 1.2 * (x * 0.3).sin() * (z * 0.25).cos();
            vertices.push(Vec3::new(x, y, z));
        }
    }
    let mut indices = Vec::with_capacity(2 * SIDE * SIDE);
    for j in 0..SIDE {
        for i in 0..SIDE {
            let a = (j * (SIDE + 1) + i) as u32;
            let (b, c, d) = (a + 1, a + SIDE as u32 + 1, a + SIDE as u32 + 2);
            indices.push([a, b, d]);
            indices.push([a, d, c]);
        }
    }
    let vertices = Vec::leak(vertices);
    let indices = Vec::leak(indices);
    let nodes = Vec::leak(vec![BvhNode::EMPTY; TriMesh::nodes_needed(indices.len())]);
    TriMesh::new(vertices, indices, nodes, MeshMode::TwoSided).expect("valid mesh")
}

fn grid() -> MeshGrid {
    MeshGrid::new(
        Aabb::new(Vec3::new(-20.0, -1.0, -20.0), Vec3::new(20.0, 19.0, 20.0)),
        DirectionWindow::full(Vec3::NEG_Y).expect("valid window"),
        Conversion::Fast,
    )
    .expect("valid grid")
}

/// Rain: everywhere over the terrain, falling at 8-12 units/s with some wind.
fn rain(seed: u64) -> State {
    let mut rng = Rng::new(seed);
    let mut s = State::default();
    for _ in 0..N {
        s.position.push(Vec3::new(
            rng.range(-19.5, 19.5),
            rng.range(1.0, 18.0),
            rng.range(-19.5, 19.5),
        ));
        s.velocity.push(Vec3::new(
            rng.range(-1.0, 1.0),
            -rng.range(8.0, 12.0),
            rng.range(-1.0, 1.0),
        ));
    }
    s
}

fn bench(c: &mut Criterion) {
    let response = Response::new(0.2, 0.4).expect("valid response");
    let scene = leak((
        [Collider::new(terrain(), response)],
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("valid plane"),
            response,
        )],
    ));
    let state = rain(10_000);
    let mut group = c.benchmark_group("mesh10k");
    group.throughput(Throughput::Elements(N as u64));

    let storage = || {
        Box::leak(Box::new(
            FixedStorage::<CELLS, 65_536, 262_144, CELLS>::new(),
        ))
    };
    let mut pipeline = Pipeline::new(
        grid(),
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
        grid(),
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

    bench_step(&mut group, "brute_force", &state, |s| {
        black_box(reference::step(scene, &mut s.particles(), DT, MAX_BOUNCES).expect("valid step"));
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
