//! Steps the paper's scene (smoke plume, sphere, ground plane; 5,000 particles per frame for
//! 40 frames) with the accelerated path and with brute force from identical states, and
//! prints per-frame statistics for both.
//!
//! `cargo run --release -p pentagrid-scenarios --example paper_steps [-- conservative|fast]`

use glam::Vec3;
use pentagrid::{reference, Conversion, PaperStorage, Particles, Pipeline, Settings};
use pentagrid_scenarios::scenario::paper;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let conservative = args.iter().any(|a| a == "conservative");
    let conversion = if args.iter().any(|a| a == "fast") {
        Conversion::Fast
    } else {
        Conversion::Precise
    };
    let settings = if conservative {
        Settings::conservative(4).unwrap()
    } else {
        Settings::sampled(16, 0.1, 4).unwrap()
    };
    let scene = paper::scene();
    let mut storage = Box::new(PaperStorage::new());
    let mut pipeline = Pipeline::new(
        paper::grid(conversion),
        &scene,
        settings,
        storage.as_storage(),
    )
    .unwrap();
    let mut plume = paper::plume();
    let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = (Vec::new(), Vec::new());
    println!(
        "{:>6} {:>9} {:>8} {:>8} {:>8} {:>7} {:>7} {:>9} {:>9} {:>7}",
        "frame",
        "particles",
        "far",
        "culled",
        "tested",
        "hits",
        "missed",
        "5d_ms",
        "brute_ms",
        "speedup"
    );
    for frame in 1..=paper::FRAMES {
        plume.perturb(&mut vel);
        plume.emit(&mut pos, &mut vel);
        let (mut rp, mut rv) = (pos.clone(), vel.clone());
        let t0 = Instant::now();
        let s = pipeline
            .step(&mut Particles::new(&mut pos, &mut vel).unwrap(), paper::DT)
            .unwrap();
        let t5 = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let r = reference::step(
            &scene,
            &mut Particles::new(&mut rp, &mut rv).unwrap(),
            paper::DT,
            &Settings::default(),
        )
        .unwrap();
        let tb = t1.elapsed().as_secs_f64() * 1e3;
        let missed = pos
            .iter()
            .zip(&rp)
            .zip(vel.iter().zip(&rv))
            .filter(|((a, b), (c, d))| a != b || c != d)
            .count();
        assert_eq!(s.accounted(), s.particles);
        println!(
            "{:>6} {:>9} {:>8} {:>8} {:>8} {:>7} {:>7} {:>9.3} {:>9.3} {:>7.2}",
            frame,
            s.particles,
            s.far,
            s.culled,
            s.tested(),
            s.collisions,
            missed,
            t5,
            tb,
            tb / t5
        );
        let _ = r;
    }
    println!(
        "cells used {:?} pool {:?}",
        pipeline.cells_used(),
        pipeline.pool_used()
    );
}
