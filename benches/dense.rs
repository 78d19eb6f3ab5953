//! One step of the dense scene: 200,000 particles within 0.4 m of the game scene's 64
//! objects, moving in every direction (the method's worst case). Variants: see
//! `game_scenes.rs`.

use criterion::{criterion_group, criterion_main, Criterion};
use pentagrid_std::game;
use std::time::Duration;

#[path = "bvh.rs"]
mod bvh;
#[path = "game_scenes.rs"]
mod game_scenes;
#[path = "timed_step.rs"]
mod timed_step;

/// Particles of the dense scene.
const N: usize = 200_000;

fn bench(c: &mut Criterion) {
    game_scenes::bench_scene(c, "dense", |scene| {
        game::dense(scene, N, game::PARTICLE_SEED)
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = bench
}
criterion_main!(benches);
