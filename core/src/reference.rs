//! The reference path: brute force, every particle's segment against every object.
//!
//! It uses the same exact test and response as the accelerated path
//! ([`crate::response`]), so the two differ only where the accelerated path culls: from the
//! same state, every particle the accelerated path does not cull gets identical bits, and a
//! culled particle differs only if the reference finds a hit for it (a *miss*).

use crate::events::{EventSink, NoEvents};
use crate::particles::Particles;
use crate::pipeline::check_dt;
use crate::response::{resolve, FirstTest};
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::StepError;

/// Advance every particle by `dt`, testing every particle against every object.
/// O(particles × objects), allocation-free. Non-finite particles are left unchanged and
/// counted in `invalid`; every other particle is counted in `out_of_bounds` — the category
/// of "exact test against every object" — so that [`StepStats::accounted`] holds.
///
/// ```
/// use pentagrid::{reference, shape::HalfSpace, Collider, Particles, Response};
/// use glam::Vec3;
/// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
/// let (mut p, mut v) = ([Vec3::new(0.0, 0.5, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
/// let s = reference::step(&ground, &mut Particles::new(&mut p, &mut v).unwrap(), 0.1, 4).unwrap();
/// assert_eq!(s.collisions, 1);
/// assert!(p[0].y > 0.0 && v[0].y > 0.0);
/// ```
pub fn step<S: Scene + ?Sized>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    max_bounces: u32,
) -> Result<StepStats, StepError> {
    step_with_events(scene, particles, dt, max_bounces, &mut NoEvents)
}

/// [`step`], reporting every hit to `events` (see [`crate::events`]).
pub fn step_with_events<S: Scene + ?Sized, E: EventSink>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    max_bounces: u32,
    events: &mut E,
) -> Result<StepStats, StepError> {
    check_dt(dt)?;
    if particles.position.len() != particles.velocity.len() {
        return Err(StepError::LengthMismatch);
    }
    let max_bounces = max_bounces.max(1);
    let mut stats = StepStats::default();
    let (mut misses, mut invalid) = (0u64, 0u64);
    let tests_per_miss = scene.len() as u64;
    for (i, (p, v)) in particles
        .position
        .iter_mut()
        .zip(particles.velocity.iter_mut())
        .enumerate()
    {
        // The common case inline: a finite first segment that hits nothing.
        let d = *v * dt;
        let end = *p + d;
        if finite(end) {
            let mut best = None;
            scene.sweep(0, *p, d, &mut best);
            if best.is_none() {
                *p = end;
                misses += 1;
                continue;
            }
        } else if !(finite(*p) & finite(*v)) {
            invalid += 1;
            continue;
        }
        step_one_with(scene, i, p, v, dt, max_bounces, &mut stats, events);
    }
    stats.particles += misses + invalid;
    stats.invalid += invalid;
    stats.out_of_bounds += misses;
    stats.object_tests += misses * tests_per_miss;
    Ok(stats)
}

/// Whether every component is finite (branch-free).
#[inline(always)]
pub(crate) fn finite(v: glam::Vec3) -> bool {
    let e = |x: f32| (x.to_bits() & 0x7F80_0000) != 0x7F80_0000;
    e(v.x) & e(v.y) & e(v.z)
}

/// Brute-force step of one particle (see [`step`]).
#[inline]
pub fn step_one<S: Scene + ?Sized>(
    scene: &S,
    position: &mut glam::Vec3,
    velocity: &mut glam::Vec3,
    dt: f32,
    max_bounces: u32,
    stats: &mut StepStats,
) {
    step_one_with(
        scene,
        0,
        position,
        velocity,
        dt,
        max_bounces,
        stats,
        &mut NoEvents,
    );
}

/// [`step_one`] for particle `index`, reporting its hits to `events`.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn step_one_with<S: Scene + ?Sized, E: EventSink>(
    scene: &S,
    index: usize,
    position: &mut glam::Vec3,
    velocity: &mut glam::Vec3,
    dt: f32,
    max_bounces: u32,
    stats: &mut StepStats,
    events: &mut E,
) {
    stats.particles += 1;
    if !position.is_finite() || !velocity.is_finite() {
        stats.invalid += 1;
        return;
    }
    stats.out_of_bounds += 1;
    let all = |_, _| FirstTest::All;
    let r = resolve(
        scene,
        *position,
        *velocity,
        dt,
        FirstTest::All,
        all,
        max_bounces,
        index,
        events,
    );
    *position = r.position;
    *velocity = r.velocity;
    stats.object_tests += u64::from(r.tests);
    stats.hits += u64::from(r.hits);
    stats.collisions += u64::from(r.hits > 0);
}
