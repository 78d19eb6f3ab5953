//! The benches of the game scenes, shared by `game.rs` and `dense.rs` (included with
//! `#[path]`): one step of a seeded particle state through the accelerated path (the default
//! settings, which cull conservatively, and the paper's sampled culling), the accelerated
//! frame (the game's forces, then the step: `pentagrid bench`'s `game_frame`), brute force,
//! the parry3d BVH baseline, the bare Euler step (the floor) and the fused floor (the forces
//! and the Euler step in one pass).
//!
//! Every timed step starts from a clone of the same state (not timed); the pipelines' cell
//! tables are filled by an untimed step first, as in a running effect; the BVH is built once,
//! outside the timed loop.

use crate::timed_step::bench_step;
use criterion::{Criterion, Throughput};
use pentagrid::{integrate, reference, Conversion, Pipeline, Settings};
use pentagrid_benches::{sampled, State, MAX_BOUNCES};
use pentagrid_cli::baseline::bvh::BvhScene;
use pentagrid_cli::baseline::floor::fused_floor;
use pentagrid_cli::bench::game_frame;
use pentagrid_scenarios::game::{self, GameScene, GameState, Rock, Tables};
use pentagrid_std::parallel::ParallelStepper;
use std::hint::black_box;

/// Bench group `name` over the game scene and the particles `make` returns, the pipelines
/// over tables from `tables`.
pub fn bench_scene(
    c: &mut Criterion,
    name: &str,
    make: impl FnOnce(&GameScene<'_>) -> GameState,
    tables: impl Fn() -> Tables,
) {
    let mut rock = Rock::new();
    let twin_rock = rock.clone();
    let scene = game::scene(&mut rock);
    let GameState {
        position,
        velocity,
        fountain,
        ..
    } = make(&scene);
    let state = State { position, velocity };
    let n = state.len();
    let bvh = BvhScene::new(&scene, &twin_rock);

    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);

    // How far the baseline is from the reference (different ray-cast code, same response).
    let (mut a, mut b) = (state.clone(), state.clone());
    let collisions = bvh.step(&mut a.position, &mut a.velocity, game::DT, MAX_BOUNCES);
    let stats = reference::step(&scene, &mut b.particles(), game::DT, &exact).expect("valid step");
    let close = a
        .position
        .iter()
        .zip(&b.position)
        .filter(|(p, q)| (**p - **q).length() <= 1.0e-3)
        .count();
    eprintln!(
        "{name}: {n} particles; brute force: {} collisions; BVH baseline: {collisions} \
         collisions, {close} particles within 1 mm of brute force",
        stats.collisions
    );

    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(n as u64));
    let settings: [(&str, Settings); 2] = [
        ("accelerated_default", Settings::default()),
        ("accelerated_sampled", sampled()),
    ];
    let mut all_tables: Vec<Tables> = settings.iter().map(|_| tables()).collect();
    for ((id, settings), tables) in settings.into_iter().zip(all_tables.iter_mut()) {
        let mut pipeline = Pipeline::new(
            game::grid(Conversion::Fast),
            &scene,
            settings,
            tables.as_storage(),
        )
        .expect("valid pipeline");
        let stats = pipeline
            .step(&mut state.clone().particles(), game::DT)
            .expect("valid step");
        eprintln!("{name}/{id}: {stats:?}, cells {:?}", pipeline.cells_used());
        bench_step(&mut group, id, &state, |s| {
            black_box(
                pipeline
                    .step(&mut s.particles(), game::DT)
                    .expect("valid step"),
            );
        });
    }
    let mut frame_tables = tables();
    let mut frame_pipeline = Pipeline::new(
        game::grid(Conversion::Fast),
        &scene,
        Settings::default(),
        frame_tables.as_storage(),
    )
    .expect("valid pipeline");
    let mut stepper = ParallelStepper::new();
    let _ = game_frame(
        &mut frame_pipeline,
        &mut stepper,
        &mut state.clone().particles(),
        &fountain,
        game::DT,
        false,
    );
    bench_step(&mut group, "accelerated_frame", &state, |s| {
        black_box(game_frame(
            &mut frame_pipeline,
            &mut stepper,
            &mut s.particles(),
            &fountain,
            game::DT,
            false,
        ));
    });
    bench_step(&mut group, "brute_force", &state, |s| {
        black_box(
            reference::step(&scene, &mut s.particles(), game::DT, &exact).expect("valid step"),
        );
    });
    bench_step(&mut group, "bvh_parry", &state, |s| {
        black_box(bvh.step(&mut s.position, &mut s.velocity, game::DT, MAX_BOUNCES));
    });
    bench_step(&mut group, "floor", &state, |s| {
        integrate(&mut s.particles(), game::DT).expect("valid step");
    });
    bench_step(&mut group, "fused_floor", &state, |s| {
        fused_floor(&mut s.position, &mut s.velocity, 0, &fountain, game::DT);
    });
    group.finish();
}
