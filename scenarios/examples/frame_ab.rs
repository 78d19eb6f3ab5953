//! The game frame two ways, interleaved: a forces pass then the step, and the forces fused in
//! the step (`Pipeline::step_with`). Prints the median of each, ns per particle.
use pentagrid::{Conversion, GravityOn, NoEvents, Particles, Pipeline, Settings};
use pentagrid_scenarios::game::{self, Rock, GRAVITY};
use std::time::Instant;

fn main() {
    let mut rock = Rock::new();
    let scene = game::scene(&mut rock);
    let (mut ta, mut tb) = (game::tables(), game::tables());
    let settings = Settings::default();
    let mut a = Pipeline::new(
        game::grid(Conversion::Fast),
        &scene,
        settings,
        ta.as_storage(),
    )
    .unwrap();
    let mut b = Pipeline::new(
        game::grid(Conversion::Fast),
        &scene,
        settings,
        tb.as_storage(),
    )
    .unwrap();
    let s = game::particles(&scene, game::PARTICLES, game::PARTICLE_SEED);
    let fountain = s.fountain.clone();
    let state = (s.position, s.velocity);
    let g = GravityOn {
        gravity: GRAVITY,
        range: fountain.clone(),
    };
    let (mut ma, mut mb) = (Vec::new(), Vec::new());
    for k in 0..12 {
        let (mut p, mut v) = state.clone();
        let t = Instant::now();
        for w in &mut v[fountain.clone()] {
            *w += GRAVITY * game::DT;
        }
        a.step(&mut Particles::new(&mut p, &mut v).unwrap(), game::DT)
            .unwrap();
        let ea = t.elapsed().as_secs_f64();
        let (mut p2, mut v2) = state.clone();
        let t = Instant::now();
        b.step_with(
            &mut Particles::new(&mut p2, &mut v2).unwrap(),
            game::DT,
            &g,
            &mut NoEvents,
        )
        .unwrap();
        let eb = t.elapsed().as_secs_f64();
        assert!(p == p2 && v == v2);
        if k >= 2 {
            ma.push(ea);
            mb.push(eb);
        }
    }
    ma.sort_by(f64::total_cmp);
    mb.sort_by(f64::total_cmp);
    let n = state.0.len() as f64;
    println!(
        "two passes {:.2} ns, fused {:.2} ns per particle",
        ma[5] * 1e9 / n,
        mb[5] * 1e9 / n
    );
}
