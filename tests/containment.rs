//! Containment: 100,000 fast particles inside a closed box — six `HalfSpace`s whose free
//! sides face inward — for 1,000 steps with conservative culling: none ever escapes (a
//! particle has escaped if it is outside the box at the end of a step).
//!
//! The box is 10 units wide; the grid (16³ × 32×16) covers it with half a unit to spare, so
//! position cells are 0.69 units; speeds are 1 to 120 units/s with dt = 1/60 (up to 2 units,
//! about three cells, a step), walls are elastic (restitution 1, no friction) so the particles
//! stay fast, and up to 4 bounces are resolved per step (corners take three). Steps run on a
//! 2-thread rayon pool through `ParallelStepper`, which gives `Pipeline::step`'s bits.
//!
//! A run of 50 steps with the paper's sampled culling is measured, not asserted (printed with
//! `--nocapture`): a sampled cone can miss a wall, and a particle that misses one keeps
//! flying outside.

use glam::Vec3;
use pentagrid::shape::HalfSpace;
use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, Grid, Particles, Pipeline, Response};
use pentagrid::{Settings, StepStats};
use pentagrid_std::parallel::ParallelStepper;
use pentagrid_tests::{assert_accounted, log_uniform, unit_vector, HeapStorage, Rng};
use std::time::Instant;

type G = Grid<16, 16, 16, 32, 16>;

const SIZE: f32 = 10.0;
const PARTICLES: usize = 100_000;
const DT: f32 = 1.0 / 60.0;

/// The six walls of the box `[0, SIZE]³`, each solid outside the box.
fn walls() -> [Collider<HalfSpace>; 6] {
    let elastic = Response::new(1.0, 0.0).unwrap();
    let wall = |p: Vec3, n: Vec3| Collider::new(HalfSpace::new(p, n).unwrap(), elastic);
    let far = Vec3::splat(SIZE);
    [
        wall(Vec3::ZERO, Vec3::X),
        wall(far, Vec3::NEG_X),
        wall(Vec3::ZERO, Vec3::Y),
        wall(far, Vec3::NEG_Y),
        wall(Vec3::ZERO, Vec3::Z),
        wall(far, Vec3::NEG_Z),
    ]
}

fn inside(p: Vec3) -> bool {
    p.cmpge(Vec3::ZERO).all() && p.cmple(Vec3::splat(SIZE)).all()
}

fn particles(seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(seed);
    (0..PARTICLES)
        .map(|_| {
            let p = Vec3::new(
                rng.range(0.0, SIZE),
                rng.range(0.0, SIZE),
                rng.range(0.0, SIZE),
            );
            (p, unit_vector(&mut rng) * log_uniform(&mut rng, 1.0, 120.0))
        })
        .unzip()
}

/// Escapes over a run: particle-steps that ended outside, distinct particles that did.
struct Run {
    escapes: u64,
    escaped: usize,
    stats: StepStats,
    seconds: f64,
}

fn run(settings: Settings, steps: usize, pool: &rayon::ThreadPool) -> Run {
    let scene = walls();
    let bounds = Aabb::new(Vec3::splat(-0.5), Vec3::splat(SIZE + 0.5));
    let grid = G::new(
        bounds,
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Fast,
    )
    .unwrap();
    let mut storage = HeapStorage::new(G::POSITION_CELLS, 1 << 18, 1 << 20);
    let mut pipeline = Pipeline::new(grid, &scene, settings, storage.as_storage()).unwrap();
    let mut stepper = ParallelStepper::new();
    let (mut pos, mut vel) = particles(7);
    assert!(pos.iter().all(|p| inside(*p)));
    let mut escaped = vec![false; PARTICLES];
    let mut escapes = 0;
    let mut stats = StepStats::default();
    let start = Instant::now();
    for step in 0..steps {
        let report = pool
            .install(|| stepper.step(&mut pipeline, &mut Particles::new(&mut pos, &mut vel)?, DT))
            .unwrap();
        assert_accounted(
            &format!("{settings:?}, step {step}"),
            PARTICLES,
            &report.stats,
        );
        stats.merge(&report.stats);
        for (i, p) in pos.iter().enumerate() {
            if !inside(*p) {
                escapes += 1;
                escaped[i] = true;
            }
        }
    }
    Run {
        escapes,
        escaped: escaped.iter().filter(|e| **e).count(),
        stats,
        seconds: start.elapsed().as_secs_f64(),
    }
}

fn pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
}

#[test]
fn conservative_box_never_leaks() {
    let pool = pool();
    let r = run(Settings::conservative(4).unwrap(), 1000, &pool);
    eprintln!(
        "conservative: {} particle-steps, {} hits, {} particle-steps ended outside the box \
         ({} particles); culled {}, nearest only {}, candidates {}; {:.1} s",
        r.stats.particles,
        r.stats.hits,
        r.escapes,
        r.escaped,
        r.stats.culled + r.stats.far,
        r.stats.nearest_only,
        r.stats.candidates,
        r.seconds
    );
    assert_eq!(r.stats.particles, (PARTICLES * 1000) as u64);
    // The walls are really hit: about one particle in sixty per step, or more.
    assert!(r.stats.hits > r.stats.particles / 100, "{:?}", r.stats);
    assert_eq!(r.escapes, 0, "{} particles escaped", r.escaped);
}

#[test]
fn sampled_box_escapes_measured() {
    let pool = pool();
    for (rays, e) in [(16, 0.1), (4, 0.1), (1, 0.0)] {
        let settings = Settings::sampled(rays, e, 4)
            .unwrap()
            .with_nearest_shortcut(false);
        let r = run(settings, 50, &pool);
        eprintln!(
            "sampled {rays} rays, error factor {e}, no nearest shortcut: {} of {} particle-steps \
             ended outside the box ({} of {PARTICLES} particles); {:.1} s",
            r.escapes, r.stats.particles, r.escaped, r.seconds
        );
    }
}
