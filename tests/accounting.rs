//! Every particle in is a particle out: the step statistics account for each particle exactly
//! once, across many random configurations.
//!
//! Guards, for random scenes (empty ones included), grids, direction windows, conversions,
//! settings, table sizes (down to empty cell tables and pools), time steps and particle sets
//! (at rest, slow, very fast, outside the bounds, non-finite):
//! - `stats.particles` is the number of particles and equals the sum of the exclusive
//!   categories (`accounted()`), for the pipeline and for the reference;
//! - `invalid` and `out_of_bounds` equal independent counts of the non-finite particles and of
//!   the finite ones outside the bounds;
//! - the derived counters are consistent (collisions within the tested particles, hits
//!   between collisions and collisions x bounces, new cells within the table, ...), and in
//!   conservative mode collisions and hits equal the reference's;
//! - driving the pipeline one particle at a time (`step_one`, `insert_cell`) counts each
//!   particle exactly once, reproduces `step`'s statistics and bits, and leaves a deferred
//!   particle untouched and uncounted.

use glam::Vec3;
use pentagrid::{
    reference, Aabb, Conversion, Culling, DirectionWindow, Grid, OnMiss, Outcome, PaperGrid,
    Particles, Pipeline, Scene, Settings, StepStats, Strategy,
};
use pentagrid_tests::{
    first_difference, log_uniform, random_particles, same_bits, unit_vector, Counts, HeapStorage,
    MixedScene, Rng,
};
use std::marker::PhantomData;

const CONFIGS: u64 = 400;
const STEPS: usize = 4;

/// One random configuration.
struct Config {
    scene: MixedScene,
    window: DirectionWindow,
    conversion: Conversion,
    settings: Settings,
    cells: usize,
    pool: usize,
    pos: Vec<Vec3>,
    vel: Vec<Vec3>,
    dts: Vec<f32>,
}

fn pick<T: Copy>(rng: &mut Rng, items: &[T]) -> T {
    items[(rng.next_u64() % items.len() as u64) as usize]
}

fn random_config(seed: u64, bounds: &Aabb) -> Config {
    let mut rng = Rng::new(seed);
    let mut counts = || (rng.next_u64() % 4) as usize;
    let counts = Counts {
        spheres: counts(),
        cuboids: counts(),
        obbs: counts(),
        planes: counts(),
    };
    let scene = MixedScene::random(&mut rng, bounds, counts);
    let base = unit_vector(&mut rng);
    let window = if rng.unit() < 0.5 {
        DirectionWindow::full(base).unwrap()
    } else {
        let a = rng.range(0.05, std::f32::consts::PI);
        let e = rng.range(0.05, std::f32::consts::FRAC_PI_2);
        DirectionWindow::around(base, a, e).unwrap()
    };
    let conversion = pick(&mut rng, &[Conversion::Precise, Conversion::Fast]);
    let bounces = 1 + (rng.next_u64() % 5) as u32;
    let settings = if rng.unit() < 0.5 {
        Settings::conservative(bounces).unwrap()
    } else {
        let rays = 1 + (rng.next_u64() % 64) as u32;
        Settings::sampled(rays, rng.range(0.0, 0.5), bounces).unwrap()
    }
    .with_nearest_shortcut(rng.unit() < 0.5)
    // Every strategy, without a draw (the rest of the configuration stays as it was).
    .with_strategy([Strategy::Auto, Strategy::Grid, Strategy::Direct][(seed % 3) as usize])
    // The 5-D cells off in a third of the configurations, also without a draw.
    .with_cells(!(seed / 3).is_multiple_of(3));
    let cells = pick(&mut rng, &[0, 1, 4, 64, 4096]);
    let pool = pick(&mut rng, &[0, 1, 16, 1 << 16]);
    let n = pick(&mut rng, &[0, 1, 7, 300, 3000]);
    let region = bounds.padded(0.1 * (bounds.max - bounds.min).min_element());
    let (mut pos, mut vel) = random_particles(&mut rng, n, &region, (0.01, 100.0));
    for i in 0..n {
        match rng.next_u64() % 40 {
            0 => pos[i].x = f32::NAN,
            1 => vel[i].z = f32::INFINITY,
            2 => vel[i] = Vec3::ZERO,
            3 => vel[i] *= 1e30,
            4 => pos[i] = Vec3::splat(1e30),
            _ => {}
        }
    }
    let dts = (0..STEPS)
        .map(|_| log_uniform(&mut rng, 1e-4, 1.0))
        .collect();
    Config {
        scene,
        window,
        conversion,
        settings,
        cells,
        pool,
        pos,
        vel,
        dts,
    }
}

fn check_stats(what: &str, s: &StepStats, n: usize, bounces: u32, capacity: usize) {
    assert_eq!(s.particles, n as u64, "{what}: {s:?}");
    assert_eq!(s.accounted(), s.particles, "{what}: {s:?}");
    assert_eq!(
        s.fallbacks(),
        s.out_of_bounds + s.out_of_window + s.over_capacity,
        "{what}: {s:?}"
    );
    assert!(s.plane_culled <= s.nearest_only, "{what}: {s:?}");
    assert_eq!(
        s.tested(),
        s.nearest_only - s.plane_culled + s.candidates + s.exhaustive + s.fallbacks(),
        "{what}: {s:?}"
    );
    assert!(
        s.collisions <= s.tested(),
        "{what}: more collisions than tested particles: {s:?}"
    );
    assert!(s.collisions <= s.hits, "{what}: {s:?}");
    assert!(s.hits <= s.collisions * u64::from(bounces), "{what}: {s:?}");
    assert!(s.occupied_cells <= s.culled + s.candidates, "{what}: {s:?}");
    assert!(s.new_cells <= capacity as u64, "{what}: {s:?}");
    assert!(s.pool_overflows <= s.new_cells, "{what}: {s:?}");
}

fn run<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    _grid: PhantomData<Grid<NX, NY, NZ, NU, NV>>,
    seed: u64,
    bounds: Aabb,
) -> StepStats {
    let cfg = random_config(seed, &bounds);
    let grid = Grid::<NX, NY, NZ, NU, NV>::new(bounds, cfg.window, cfg.conversion).unwrap();
    let scene = cfg.scene.scene();
    let positions = Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS;
    let mut st_a = HeapStorage::new(positions, cfg.cells, cfg.pool);
    let mut st_b = HeapStorage::new(positions, cfg.cells, cfg.pool);
    let mut whole = Pipeline::new(grid, &scene, cfg.settings, st_a.as_storage()).unwrap();
    let mut split = Pipeline::new(grid, &scene, cfg.settings, st_b.as_storage()).unwrap();
    let (mut pos, mut vel) = (cfg.pos.clone(), cfg.vel.clone());
    let n = pos.len();
    let bounces = cfg.settings.max_bounces();
    let what = format!(
        "config {seed} ({} objects, {:?}, {} cells, pool {}, {n} particles)",
        scene.len(),
        cfg.settings,
        cfg.cells,
        cfg.pool
    );
    let mut total = StepStats::default();
    for (step, &dt) in cfg.dts.iter().enumerate() {
        let what = format!("{what}, step {step}, dt {dt}");
        let invalid = pos
            .iter()
            .zip(&vel)
            .filter(|(p, v)| !(p.is_finite() && v.is_finite()))
            .count();
        let outside = pos
            .iter()
            .zip(&vel)
            .filter(|(p, v)| p.is_finite() && v.is_finite() && grid.position_cell(**p).is_none())
            .count();
        let (p0, v0) = (pos.clone(), vel.clone());

        // The whole step.
        let s = whole
            .step(&mut Particles::new(&mut pos, &mut vel).unwrap(), dt)
            .unwrap();
        check_stats(&what, &s, n, bounces, cfg.cells);
        assert_eq!(s.invalid, invalid as u64, "{what}: {s:?}");
        if whole.strategy() == Strategy::Grid {
            assert_eq!(s.out_of_bounds, outside as u64, "{what}: {s:?}");
            assert_eq!(s.screened + s.exhaustive, 0, "{what}: {s:?}");
        } else {
            // No grid: nothing is outside it, every valid particle is screened.
            assert_eq!(
                s.screened + s.exhaustive + s.invalid,
                n as u64,
                "{what}: {s:?}"
            );
        }

        // The same step one particle at a time.
        let (mut sp, mut sv) = (p0.clone(), v0.clone());
        let frame = split.begin_frame(dt).unwrap();
        let mut merged = StepStats::default();
        for i in 0..n {
            let mut one = StepStats::default();
            let (pi, vi) = (&mut sp[i..=i], &mut sv[i..=i]);
            let mut single = Particles::new(pi, vi).unwrap();
            if let Outcome::Missing(key) = split.step_one(
                &frame,
                &mut single,
                0,
                OnMiss::Defer,
                &mut one,
                &mut pentagrid::NoEvents,
            ) {
                assert_eq!(
                    one,
                    StepStats::default(),
                    "{what}: a deferred particle was counted"
                );
                assert!(
                    same_bits(single.position[0], p0[i]) && same_bits(single.velocity[0], v0[i]),
                    "{what}: a deferred particle was changed"
                );
                split.insert_cell(key, &mut merged);
                assert_eq!(
                    split.step_one(
                        &frame,
                        &mut single,
                        0,
                        OnMiss::Exact,
                        &mut one,
                        &mut pentagrid::NoEvents
                    ),
                    Outcome::Done
                );
            }
            assert_eq!(
                one.particles, 1,
                "{what}: particle #{i} counted {} times",
                one.particles
            );
            assert_eq!(
                one.accounted(),
                1,
                "{what}: particle #{i} in {} categories: {one:?}",
                one.accounted()
            );
            merged.merge(&one);
        }
        split.end_frame(&frame, &mut merged);
        assert_eq!(merged, s, "{what}: one at a time vs the whole step");
        assert_eq!(
            first_difference(&pos, &vel, &sp, &sv),
            None,
            "{what}: one at a time vs the whole step"
        );

        // The reference from the same state.
        let (mut rp, mut rv) = (p0, v0);
        let r = reference::step(
            &scene,
            &mut Particles::new(&mut rp, &mut rv).unwrap(),
            dt,
            &Settings::default().with_max_bounces(bounces),
        )
        .unwrap();
        check_stats(&format!("{what} (reference)"), &r, n, bounces, 0);
        assert_eq!(r.invalid, invalid as u64, "{what}: {r:?}");
        assert_eq!(r.out_of_bounds, (n - invalid) as u64, "{what}: {r:?}");
        if cfg.settings.culling() == Culling::Conservative {
            assert_eq!((s.collisions, s.hits), (r.collisions, r.hits), "{what}");
            assert_eq!(
                first_difference(&pos, &vel, &rp, &rv),
                None,
                "{what}: conservative vs reference"
            );
        }
        total.merge(&s);
    }
    total
}

#[test]
fn every_particle_is_accounted_for() {
    let mut total = StepStats::default();
    let b1 = Aabb::new(Vec3::new(-10.0, -1.0, -10.0), Vec3::new(10.0, 19.0, 10.0));
    let b2 = Aabb::new(Vec3::new(-3.0, 0.0, 40.0), Vec3::new(5.0, 2.0, 60.0));
    for seed in 0..CONFIGS {
        let s = match seed % 3 {
            0 => run(PhantomData::<Grid<8, 8, 8, 16, 8>>, seed, b1),
            1 => run(PhantomData::<Grid<4, 6, 5, 12, 7>>, seed, b2),
            _ => run(PhantomData::<PaperGrid>, seed, b1),
        };
        total.merge(&s);
    }
    println!("{CONFIGS} configurations x {STEPS} steps: {total:?}");
    assert_eq!(total.accounted(), total.particles);
    // Every category must have been exercised.
    for (name, v) in [
        ("invalid", total.invalid),
        ("far", total.far),
        ("nearest_only", total.nearest_only),
        ("culled", total.culled),
        ("candidates", total.candidates),
        ("out_of_bounds", total.out_of_bounds),
        ("out_of_window", total.out_of_window),
        ("over_capacity", total.over_capacity),
        ("pool_overflows", total.pool_overflows),
        ("collisions", total.collisions),
    ] {
        assert!(v > 0, "no particle in {name}: {total:?}");
    }
}
