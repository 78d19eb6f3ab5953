//! A burst of hits into a full event buffer: 1,048,576 particles land on the ground in one
//! step and report into a 4,096-slot [`EventBuffer`], which keeps 4,096 events and drops the
//! other 1,044,480. The step's time with the buffer stays within [`MAX_RATIO`] of the same
//! step with [`NoEvents`] when the hits arrive as [`Pipeline::step_with`] reports them,
//! and within [`MAX_RATIO_REVERSED`] when every one of them is kept on arrival.
//!
//! Each particle starts a few centimetres above a ground plane, falling fast enough to reach
//! it within the step, so every particle is tested exactly against the plane and hits it once:
//! the step does the same work with either sink, and the difference is what the buffer costs.
//! Two arrival orders are timed:
//!
//! - [`Pipeline::step_with`], which reports hits in particle order, or nearly (see
//!   [`pentagrid::events`]): once the buffer is full, few later events are kept;
//! - the split API stepping 256-particle runs from the last to the first, the order in which
//!   a parallel driver's runs may come in: every event then has a smaller key than any held,
//!   so every one of them replaces the largest held event and sinks to the bottom of the
//!   buffer's heap: 6 levels for 4,096 slots (288 KB of events, whose lower levels the 25 MB
//!   of particles streaming through the cache meanwhile can push out of it). It is the
//!   buffer's most expensive case, measured at 1.56x to 1.58x; its bound leaves room for a
//!   noisy machine.
//!
//! The figure compared is the ratio of two medians, measured in the same run: [`REPS`] steps
//! with each sink, alternating, each from the same start state, timed by the thread's CPU
//! clock (on a machine shared with other jobs the wall clock measures them too; it is printed
//! beside). A ratio over the bound is measured again, up to [`ATTEMPTS`] times in all, and the
//! best is the one asserted. Timing a debug build says nothing: there the tests print why and
//! return. Both tests share one lock, so they never run at once.

use glam::Vec3;
use pentagrid::events::{EventSink, NoEvents};
use pentagrid::shape::HalfSpace;
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, EventBuffer, Grid, HitEvent, OnMiss, Particles,
    Pipeline, Response, Settings, StepStats,
};
use pentagrid_tests::{HeapStorage, Rng};
use std::sync::Mutex;
use std::time::Instant;

type G = Grid<16, 16, 16, 32, 16>;

/// Particles, each of which hits the ground once in the step.
const PARTICLES: usize = 1 << 20;
/// Events the buffer holds.
const CAPACITY: usize = 4096;
/// The bound on the step time with the buffer over the step time with [`NoEvents`].
const MAX_RATIO: f64 = 1.5;
/// The same bound when the runs are stepped from the last to the first.
const MAX_RATIO_REVERSED: f64 = 2.0;
/// Timed steps with each sink per measurement.
const REPS: usize = 7;
/// Measurements at most.
const ATTEMPTS: usize = 3;
/// Step length, seconds.
const DT: f32 = 1.0 / 60.0;
/// Particles per run of the split API.
const RUN: usize = 256;

/// One timing test at a time.
static MACHINE: Mutex<()> = Mutex::new(());

fn skip_in_debug(name: &str) -> bool {
    if cfg!(debug_assertions) {
        eprintln!("{name}: skipped: a debug build is not timed (run with --release)");
        return true;
    }
    false
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU time of the calling thread so far, seconds.
fn thread_cpu_seconds() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1.0e-9
}

/// One step's figures, milliseconds.
#[derive(Clone, Copy)]
struct StepTime {
    cpu: f64,
    wall: f64,
}

fn timed(step: impl FnOnce()) -> StepTime {
    let (cpu, wall) = (thread_cpu_seconds(), Instant::now());
    step();
    StepTime {
        wall: wall.elapsed().as_secs_f64() * 1.0e3,
        cpu: (thread_cpu_seconds() - cpu) * 1.0e3,
    }
}

/// The ground, and a grid over the region the particles fall in.
struct Ground {
    scene: [Collider<HalfSpace>; 1],
    grid: G,
}

impl Ground {
    fn new() -> Ground {
        Ground {
            scene: [Collider::new(
                HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("plane"),
                Response::new(0.5, 0.1).expect("response"),
            )],
            grid: G::new(
                Aabb::new(Vec3::new(-64.0, -1.0, -64.0), Vec3::new(64.0, 15.0, 64.0)),
                DirectionWindow::full(Vec3::Y).expect("window"),
                Conversion::Precise,
            )
            .expect("grid"),
        }
    }
}

/// [`PARTICLES`] particles 2 to 10 cm above the ground, falling at 10 to 12 m/s (16.7 to 20
/// cm in a step): each reaches the ground, bounces once and stays above it.
fn falling() -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(0xB0257);
    let pos = (0..PARTICLES)
        .map(|_| {
            Vec3::new(
                rng.range(-60.0, 60.0),
                rng.range(0.02, 0.1),
                rng.range(-60.0, 60.0),
            )
        })
        .collect();
    let vel = (0..PARTICLES)
        .map(|_| {
            Vec3::new(
                rng.range(-2.0, 2.0),
                -rng.range(10.0, 12.0),
                rng.range(-2.0, 2.0),
            )
        })
        .collect();
    (pos, vel)
}

/// One step of every particle into `events`, as [`Pipeline::step_with`] or as the
/// split API over [`RUN`]-particle runs from the last run to the first.
fn step<E: EventSink>(
    pipeline: &mut Pipeline<'_, &[Collider<HalfSpace>; 1], 16, 16, 16, 32, 16>,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    reversed: bool,
    events: &mut E,
) -> StepStats {
    let mut particles = Particles::new(pos, vel).expect("equal lengths");
    if !reversed {
        return pipeline
            .step_with(&mut particles, DT, &(), events)
            .expect("valid step");
    }
    pipeline.check(&particles).expect("valid particles");
    let frame = pipeline.begin_frame(DT).expect("valid dt");
    let mut stats = StepStats::default();
    let mut missing = Vec::new();
    for r in (0..PARTICLES.div_ceil(RUN)).rev() {
        let mut run = particles.range_mut(r * RUN, (r + 1) * RUN);
        missing.clear();
        pipeline.step_slice(
            &frame,
            &mut run,
            &(),
            &mut stats,
            |i, key| missing.push((i, key)),
            events,
        );
        for &(i, key) in &missing {
            pipeline.insert_cell(key, &mut stats);
            pipeline.step_one(&frame, &mut run, i, OnMiss::Exact, &mut stats, events);
        }
    }
    stats
}

/// Best ratio over up to [`ATTEMPTS`] measurements, stopping at the first within `bound`.
fn burst(name: &str, reversed: bool, bound: f64) -> f64 {
    let ground = Ground::new();
    let mut storage = HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 16);
    let mut pipeline = Pipeline::new(
        ground.grid,
        &ground.scene,
        Settings::default(),
        storage.as_storage(),
    )
    .expect("valid pipeline");
    let (start_pos, start_vel) = falling();
    let (mut pos, mut vel) = (start_pos.clone(), start_vel.clone());
    let mut slots = vec![HitEvent::default(); CAPACITY];

    // Untimed: every particle hits, the buffer keeps the lowest particles' events.
    let mut events = EventBuffer::new(&mut slots);
    let s = step(&mut pipeline, &mut pos, &mut vel, reversed, &mut events);
    assert_eq!(s.particles, PARTICLES as u64, "{s:?}");
    assert_eq!(s.collisions, PARTICLES as u64, "{s:?}");
    assert_eq!(s.hits, PARTICLES as u64, "{s:?}");
    assert_eq!(events.dropped(), (PARTICLES - CAPACITY) as u64);
    let kept: Vec<(u32, u32)> = events.sorted().iter().map(HitEvent::key).collect();
    let lowest: Vec<(u32, u32)> = (0..CAPACITY as u32).map(|p| (p, 0)).collect();
    assert_eq!(kept, lowest);
    let mut none_pos = start_pos.clone();
    let mut none_vel = start_vel.clone();
    step(
        &mut pipeline,
        &mut none_pos,
        &mut none_vel,
        reversed,
        &mut NoEvents,
    );
    assert_eq!(
        (&none_pos, &none_vel),
        (&pos, &vel),
        "the sink changes no bit"
    );

    let mut best = f64::INFINITY;
    for attempt in 1..=ATTEMPTS {
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for _ in 0..REPS {
            pos.copy_from_slice(&start_pos);
            vel.copy_from_slice(&start_vel);
            without.push(timed(|| {
                step(&mut pipeline, &mut pos, &mut vel, reversed, &mut NoEvents);
            }));
            pos.copy_from_slice(&start_pos);
            vel.copy_from_slice(&start_vel);
            let mut events = EventBuffer::new(&mut slots);
            with.push(timed(|| {
                step(&mut pipeline, &mut pos, &mut vel, reversed, &mut events);
            }));
            assert_eq!(events.len(), CAPACITY);
        }
        let cpu = |t: &[StepTime]| median(t.iter().map(|t| t.cpu).collect());
        let wall = |t: &[StepTime]| median(t.iter().map(|t| t.wall).collect());
        let ratio = cpu(&with) / cpu(&without);
        eprintln!(
            "{name}: attempt {attempt}: median step {:.2} ms with a {CAPACITY}-slot buffer, \
             {:.2} ms with NoEvents (CPU time; wall clock {:.2} / {:.2} ms): ratio {ratio:.3} \
             (bound {bound})",
            cpu(&with),
            cpu(&without),
            wall(&with),
            wall(&without),
        );
        best = best.min(ratio);
        if best <= bound {
            break;
        }
    }
    best
}

#[test]
fn a_burst_in_particle_order_costs_little_over_no_events() {
    const NAME: &str = "burst, particle order";
    if skip_in_debug(NAME) {
        return;
    }
    let _machine = MACHINE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let ratio = burst(NAME, false, MAX_RATIO);
    assert!(
        ratio <= MAX_RATIO,
        "{NAME}: the buffer's step takes {ratio:.3}x the NoEvents step"
    );
}

#[test]
fn a_burst_in_reverse_run_order_costs_little_over_no_events() {
    const NAME: &str = "burst, runs in reverse";
    if skip_in_debug(NAME) {
        return;
    }
    let _machine = MACHINE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let ratio = burst(NAME, true, MAX_RATIO_REVERSED);
    assert!(
        ratio <= MAX_RATIO_REVERSED,
        "{NAME}: the buffer's step takes {ratio:.3}x the NoEvents step"
    );
}
