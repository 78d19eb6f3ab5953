//! One step of the dense scene: 200,000 particles within 0.4 m of the game scene's 64
//! objects, moving in every direction (the method's worst case). Variants: see
//! `game_scenes.rs`.

use criterion::{criterion_group, criterion_main, Criterion};
use pentagrid_scenarios::game;
use std::time::Duration;

#[path = "game_scenes.rs"]
mod game_scenes;
#[path = "timed_step.rs"]
mod timed_step;

/// Particles of the dense scene.
const N: usize = 200_000;

fn bench(c: &mut Criterion) {
    // Near objects its particles occupy more cells than the game's tables hold (16,384
    // slots fill at 14,336): these hold 57,344 cells and 262,144 pairs.
    game_scenes::bench_scene(
        c,
        "dense",
        |scene| game::dense(scene, N, game::PARTICLE_SEED),
        || game::Tables::new(game::POSITION_CELLS, 1 << 16, 1 << 18),
    );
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
