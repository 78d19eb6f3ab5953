//! The cell table on a long run: a swarm of fast rain drops travels the length of a world full
//! of small objects and back, for 100,000 steps, so the 5-D cells it needs keep changing. The
//! table holds a few times the swarm's working set but a small part of the world's cells:
//! without ageing it would fill within the first pass and every new cell would overflow for
//! the rest of the run (each of its particles tested against every object).
//!
//! Checked: the median step time over the run's last stretch stays within 1.5x of the median
//! over a stretch at its start, on a table that is still filling (measured in the same run;
//! retried up to three times, as timing on a shared machine can be disturbed); no cell
//! overflows over the last stretch; the table is aged, and stays below its 7/8 limit.
//! Separately: with conservative culling the particles' bits do not depend on the ageing (a
//! run on a table that never ages gives the same digest).

use glam::Vec3;
use pentagrid::shape::{Cuboid, Sphere};
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, Grid, Particles, Pipeline, Response, Settings,
    StepStats,
};
use pentagrid_tests::{HeapStorage, Rng};
use std::time::Instant;

/// The world: 240 x 16 x 16 units, a lattice of small spheres and plates.
const LENGTH: f32 = 240.0;
const WIDTH: f32 = 16.0;
type SoakGrid = Grid<96, 8, 8, 16, 8>;
const PARTICLES: usize = 400;
const STEPS: usize = 100_000;
const DT: f32 = 1.0 / 60.0;
/// The swarm's box: this long, centred on a point that goes from one end to the other and
/// back over the run.
const SWARM: f32 = 12.0;
/// Steps in each timed stretch.
const STRETCH: usize = 5_000;
/// Where the first stretch starts (after the first few hundred steps, whose cells are new).
const FIRST: usize = 1_000;
const ATTEMPTS: usize = 3;

fn world() -> (Vec<Collider<Sphere>>, Vec<Collider<Cuboid>>) {
    let mut spheres = Vec::new();
    let mut plates = Vec::new();
    let bounce = Response::new(0.8, 0.0).expect("valid response");
    let mut rng = Rng::new(7);
    let mut x = 2.0;
    while x < LENGTH - 2.0 {
        for j in 0..3 {
            for k in 0..3 {
                let c = Vec3::new(
                    x + rng.symmetric(0.5),
                    -5.0 + 5.0 * j as f32 + rng.symmetric(0.5),
                    -5.0 + 5.0 * k as f32 + rng.symmetric(0.5),
                );
                if (j + k) % 2 == 0 {
                    let s = Sphere::new(c, rng.range(0.3, 0.6)).expect("valid sphere");
                    spheres.push(Collider::new(s, bounce));
                } else {
                    let h = Vec3::new(0.05, rng.range(0.4, 0.8), rng.range(0.4, 0.8));
                    let b = Cuboid::new(c, h).expect("valid plate");
                    plates.push(Collider::new(b, bounce));
                }
            }
        }
        x += 6.0;
    }
    (spheres, plates)
}

fn grid() -> SoakGrid {
    let half = WIDTH / 2.0;
    let bounds = Aabb::new(Vec3::new(0.0, -half, -half), Vec3::new(LENGTH, half, half));
    Grid::new(
        bounds,
        DirectionWindow::full(Vec3::X).expect("valid window"),
        Conversion::Precise,
    )
    .expect("valid grid")
}

/// The swarm's centre along x at `step`: from one end to the other and back.
fn centre(step: usize) -> f32 {
    let margin = SWARM;
    let span = LENGTH - 2.0 * margin;
    let phase = (step as f32 / STEPS as f32) * 2.0;
    let along = if phase <= 1.0 { phase } else { 2.0 - phase };
    margin + span * along
}

/// A particle somewhere in the swarm's box at `step`, falling like fast rain: 50-200 units
/// per second, within about 15 degrees of straight down.
fn spawn(rng: &mut Rng, step: usize) -> (Vec3, Vec3) {
    let c = centre(step);
    let p = Vec3::new(
        c + rng.symmetric(SWARM / 2.0),
        rng.symmetric(WIDTH / 2.0 - 0.5),
        rng.symmetric(WIDTH / 2.0 - 0.5),
    );
    let dir = Vec3::new(rng.symmetric(0.27), -1.0, rng.symmetric(0.27)).normalize();
    (p, dir * rng.range(50.0, 200.0))
}

/// Particles that left the swarm's box start again inside it (deterministically).
fn recycle(rng: &mut Rng, step: usize, position: &mut [Vec3], velocity: &mut [Vec3]) {
    let c = centre(step);
    for (p, v) in position.iter_mut().zip(velocity.iter_mut()) {
        let away = (p.x - c).abs() > SWARM / 2.0 + 2.0
            || p.y.abs() > WIDTH / 2.0
            || p.z.abs() > WIDTH / 2.0
            || !p.is_finite();
        if away {
            (*p, *v) = spawn(rng, step);
        }
    }
}

/// What one run printed and measured.
struct Run {
    /// Seconds per step over each step (wall clock).
    times: Vec<f64>,
    /// Per-step statistics.
    stats: Vec<StepStats>,
    digest: u64,
}

fn run(cell_slots: usize, pool: usize, steps: usize, timed: bool) -> Run {
    let (spheres, plates) = world();
    let scene = (spheres.as_slice(), plates.as_slice());
    let mut storage = HeapStorage::new(SoakGrid::POSITION_CELLS, cell_slots, pool);
    // The 5-D cells: their entries are what the table ages.
    let settings = Settings::default().with_cells(true);
    let mut pipeline =
        Pipeline::new(grid(), scene, settings, storage.as_storage()).expect("valid pipeline");
    let mut rng = Rng::new(11);
    let (mut position, mut velocity): (Vec<Vec3>, Vec<Vec3>) =
        (0..PARTICLES).map(|_| spawn(&mut rng, 0)).unzip();
    let mut out = Run {
        times: Vec::with_capacity(if timed { steps } else { 0 }),
        stats: Vec::with_capacity(steps),
        digest: 0xcbf2_9ce4_8422_2325,
    };
    for step in 0..steps {
        recycle(&mut rng, step, &mut position, &mut velocity);
        let t = Instant::now();
        let s = pipeline
            .step(
                &mut Particles::new(&mut position, &mut velocity).expect("equal lengths"),
                DT,
            )
            .expect("valid step");
        if timed {
            out.times.push(t.elapsed().as_secs_f64());
        }
        assert_eq!(s.accounted(), s.particles, "step {step}: {s:?}");
        out.stats.push(s);
    }
    for (p, v) in position.iter().zip(&velocity) {
        for x in [p.x, p.y, p.z, v.x, v.y, v.z] {
            out.digest = (out.digest ^ u64::from(x.to_bits())).wrapping_mul(0x100_0000_01b3);
        }
    }
    out
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn sum(stats: &[StepStats], f: impl Fn(&StepStats) -> u64) -> u64 {
    stats.iter().map(f).sum()
}

/// Cell slots and pool entries of the soak's table: a few times the swarm's working set, a
/// small part of what the whole world's cells need.
const SLOTS: usize = 16_384;
const POOL: usize = 262_144;

#[test]
fn a_long_run_through_the_world_keeps_its_step_time() {
    if cfg!(debug_assertions) {
        eprintln!("soak: skipped: a debug build is not timed (run with --release)");
        return;
    }
    let mut best = f64::INFINITY;
    for attempt in 1..=ATTEMPTS {
        let r = run(SLOTS, POOL, STEPS, true);
        let first = &r.times[FIRST..FIRST + STRETCH];
        let last = &r.times[STEPS - STRETCH..];
        let (t0, t1) = (median(first), median(last));
        let s0 = &r.stats[FIRST..FIRST + STRETCH];
        let s1 = &r.stats[STEPS - STRETCH..];
        let new_cells = sum(&r.stats, |s| s.new_cells);
        let evicted = sum(&r.stats, |s| s.cells_evicted);
        let ageings = r.stats.iter().filter(|s| s.cells_evicted > 0).count();
        let peak = r.stats.iter().map(|s| s.cells_held).max().unwrap_or(0);
        let peak_pool = r.stats.iter().map(|s| s.pool_held).max().unwrap_or(0);
        let ratio = t1 / t0;
        eprintln!(
            "soak attempt {attempt}: {STEPS} steps of {PARTICLES} particles; first stretch \
             (steps {FIRST}..{}) median {:.2} us per step, {} over capacity, cells held {}; \
             last stretch median {:.2} us per step, {} over capacity, cells held {}; ratio \
             {ratio:.3}; {new_cells} cells computed, {evicted} evicted in {ageings} ageing \
             passes; peak occupancy {peak} of {SLOTS} slots, {peak_pool} of {POOL} pool entries",
            FIRST + STRETCH,
            t0 * 1e6,
            sum(s0, |s| s.over_capacity),
            s0.last().map_or(0, |s| s.cells_held),
            t1 * 1e6,
            sum(s1, |s| s.over_capacity),
            s1.last().map_or(0, |s| s.cells_held),
        );
        // Correctness, whatever the timing.
        assert_eq!(
            sum(s1, |s| s.over_capacity),
            0,
            "cells overflowed over the last stretch"
        );
        assert!(ageings > 0 && evicted > 0, "the table was never aged");
        assert!(
            peak as usize * 8 <= SLOTS * 7,
            "the table went past its limit"
        );
        assert!(
            new_cells > SLOTS as u64,
            "the run needed fewer cells than the table holds ({new_cells}): it tests nothing"
        );
        best = best.min(ratio);
        if ratio <= 1.5 {
            return;
        }
    }
    panic!("the last stretch's step time is {best:.2}x the first's (limit 1.5x)");
}

#[test]
fn ageing_leaves_conservative_bits_unchanged() {
    let steps = if cfg!(debug_assertions) {
        1_000
    } else {
        10_000
    };
    let aged = run(SLOTS / 2, POOL / 2, steps, false);
    let roomy = run(1 << 21, 1 << 23, steps, false);
    let evicted = sum(&aged.stats, |s| s.cells_evicted);
    let overflowed = sum(&aged.stats, |s| s.over_capacity);
    eprintln!(
        "ageing bits: {steps} steps; small table {evicted} evicted, {overflowed} over capacity; \
         large table {} evicted; digests {:#018x} and {:#018x}",
        sum(&roomy.stats, |s| s.cells_evicted),
        aged.digest,
        roomy.digest
    );
    assert!(evicted > 0, "the small table was never aged");
    assert_eq!(sum(&roomy.stats, |s| s.cells_evicted), 0);
    assert_eq!(
        aged.digest, roomy.digest,
        "ageing changed the particles' bits"
    );
}
