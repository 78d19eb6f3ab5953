//! One step of the game scene: 1,000,000 particles (rain, a fountain, a smoke plume) among
//! 64 objects of five kinds, most particles far from every object. Variants: see
//! `game_scenes.rs`.

use criterion::{criterion_group, criterion_main, Criterion};
use pentagrid_scenarios::game;
use std::time::Duration;

#[path = "game_scenes.rs"]
mod game_scenes;
#[path = "timed_step.rs"]
mod timed_step;

fn bench(c: &mut Criterion) {
    game_scenes::bench_scene(
        c,
        "game",
        |scene| game::particles(scene, game::PARTICLES, game::PARTICLE_SEED),
        game::tables,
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
