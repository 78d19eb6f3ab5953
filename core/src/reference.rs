//! The reference path: brute force, every particle's segment against every object.
//!
//! It uses the same exact test and response as the accelerated path
//! ([`crate::response`]), so the two differ only where the accelerated path culls: from the
//! same state, every particle the accelerated path does not cull gets identical bits, and a
//! culled particle differs only if the reference finds a hit for it (a *miss*).

use crate::events::{EventSink, NoEvents};
use crate::forces::Forces;
use crate::kinematic::KinematicSet;
use crate::particles::Particles;
use crate::pipeline::check_dt;
use crate::response::{resolve, FirstTest, Plan, Subject};
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::{Settings, StepError};

/// Advance every particle by `dt`, testing every particle against every object.
/// O(particles × objects), allocation-free. Non-finite particles are left unchanged and
/// counted in `invalid`; every other particle is counted in `out_of_bounds` — the category
/// of "exact test against every object" — so that [`StepStats::accounted`] holds.
///
/// The pipeline's [`Settings`] say how many hits are resolved per particle
/// ([`Settings::max_bounces`], at least 1); the reference reads nothing else of them (it is
/// exact, whatever the culling, strategy or cells), so a comparison passes the pipeline's own
/// settings. Errors (nothing is changed):
/// [`StepError::InvalidDt`], [`StepError::LengthMismatch`], [`StepError::RadiusUnsupported`]
/// if a particle has a radius above 0 and an object cannot grow by it.
///
/// ```
/// use pentagrid::{reference, shape::HalfSpace, Collider, Particles, Response, Settings};
/// use glam::Vec3;
/// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
/// let (mut p, mut v) = ([Vec3::new(0.0, 0.5, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
/// let s = reference::step(&ground, &mut Particles::new(&mut p, &mut v).unwrap(), 0.1, &Settings::default()).unwrap();
/// assert_eq!(s.collisions, 1);
/// assert!(p[0].y > 0.0 && v[0].y > 0.0);
/// ```
pub fn step<S: Scene + ?Sized>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    settings: &Settings,
) -> Result<StepStats, StepError> {
    step_all(
        scene,
        &(),
        particles,
        dt,
        settings.max_bounces(),
        &(),
        &mut NoEvents,
    )
}

/// [`step`] with [kinematic](crate::kinematic) objects (`movers`, numbered after the static
/// ones; `&()` for none), `forces` applied to each particle's velocity first, in the same
/// pass ([`crate::forces`]; `&()` for none: the bits of applying them to every particle and
/// then stepping), and every hit reported to `events` ([`crate::events`]; [`NoEvents`] for
/// none). Errors as [`step`]; [`StepError::RadiusUnsupported`] also if a kinematic object
/// cannot grow by a particle's radius.
pub fn step_with<S: Scene + ?Sized, K: KinematicSet + ?Sized, F: Forces, E: EventSink>(
    scene: &S,
    movers: &K,
    particles: &mut Particles<'_>,
    dt: f32,
    settings: &Settings,
    forces: &F,
    events: &mut E,
) -> Result<StepStats, StepError> {
    step_all(
        scene,
        movers,
        particles,
        dt,
        settings.max_bounces(),
        forces,
        events,
    )
}

#[inline]
fn step_all<S: Scene + ?Sized, K: KinematicSet + ?Sized, F: Forces, E: EventSink>(
    scene: &S,
    movers: &K,
    particles: &mut Particles<'_>,
    dt: f32,
    max_bounces: u32,
    forces: &F,
    events: &mut E,
) -> Result<StepStats, StepError> {
    check_dt(dt)?;
    check(scene, movers, particles)?;
    let mut stats = StepStats::default();
    let (mut misses, mut invalid) = (0u64, 0u64);
    let tests_per_miss = scene.len() as u64;
    let mask = particles.mask();
    for i in 0..particles.len() {
        let probe = crate::scene::Probe {
            radius: particles.radius_of(i),
            mask,
        };
        let p = particles.position[i];
        let v = forces.velocity(particles.base() + i, p, particles.velocity[i], dt);
        if !F::NONE {
            particles.velocity[i] = v;
        }
        // The common case inline: a finite first segment that hits nothing.
        let d = v * dt;
        let end = p + d;
        if finite(end) {
            if movers.is_empty() {
                let mut best = None;
                scene.sweep(0, p, d, probe, &mut best);
                if best.is_none() {
                    particles.position[i] = end;
                    misses += 1;
                    continue;
                }
            }
        } else if !(finite(p) & finite(v)) {
            invalid += 1;
            continue;
        }
        exact_all(
            scene,
            movers,
            particles,
            i,
            dt,
            max_bounces,
            &mut stats,
            events,
            |s| s.out_of_bounds += 1,
        );
    }
    stats.particles += misses + invalid;
    stats.invalid += invalid;
    stats.out_of_bounds += misses;
    stats.object_tests += misses * tests_per_miss;
    Ok(stats)
}

/// Check a particle view for the reference step: slice lengths, and
/// [`StepError::RadiusUnsupported`] if a particle has a radius above 0 and an object cannot
/// grow by it (the condition a pipeline refuses when built, [`crate::ConfigError::RadiusUnsupported`]). O(objects), plus O(particles) for per-particle radii.
pub fn check<S: Scene + ?Sized, K: KinematicSet + ?Sized>(
    scene: &S,
    movers: &K,
    particles: &Particles<'_>,
) -> Result<(), StepError> {
    particles.check(f32::INFINITY)?;
    if particles.max_radius() > 0.0
        && !((0..scene.len()).all(|k| scene.supports_radius(k))
            && (0..movers.len()).all(|k| movers.supports_radius(k)))
    {
        return Err(StepError::RadiusUnsupported);
    }
    Ok(())
}

/// Whether every component is finite (branch-free).
#[inline(always)]
pub(crate) fn finite(v: glam::Vec3) -> bool {
    let e = |x: f32| (x.to_bits() & 0x7F80_0000) != 0x7F80_0000;
    e(v.x) & e(v.y) & e(v.z)
}

/// Brute-force step of particle `i` (see [`step`]), with kinematic objects (`&()` for none)
/// and its hits reported to `events` ([`NoEvents`] for none), as [`step_with`] without
/// forces; an index beyond the view does nothing.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn step_one<S: Scene + ?Sized, K: KinematicSet + ?Sized, E: EventSink>(
    scene: &S,
    movers: &K,
    particles: &mut Particles<'_>,
    i: usize,
    dt: f32,
    settings: &Settings,
    stats: &mut StepStats,
    events: &mut E,
) {
    exact_all(
        scene,
        movers,
        particles,
        i,
        dt,
        settings.max_bounces(),
        stats,
        events,
        |s| s.out_of_bounds += 1,
    );
}

/// The exact step of particle `i` against every object, counted in `particles` and, when its
/// state is finite, in the category `count` adds to (else in `invalid`, left unchanged): the
/// brute force's, shared with the direct strategy ([`crate::direct`]). An index beyond the
/// view does nothing.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn exact_all<S: Scene + ?Sized, K: KinematicSet + ?Sized, E: EventSink>(
    scene: &S,
    movers: &K,
    particles: &mut Particles<'_>,
    i: usize,
    dt: f32,
    max_bounces: u32,
    stats: &mut StepStats,
    events: &mut E,
    count: impl FnOnce(&mut StepStats),
) {
    let Some(body) = particles.body(i) else {
        return;
    };
    stats.particles += 1;
    if !body.position.is_finite() || !body.velocity.is_finite() {
        stats.invalid += 1;
        return;
    }
    count(stats);
    let r = resolve(
        scene,
        movers,
        Subject {
            position: *body.position,
            velocity: *body.velocity,
            life: body.life,
            probe: body.probe,
            index: body.index,
        },
        dt,
        Plan {
            first: FirstTest::All,
            movers: true,
            later: |_, _| FirstTest::All,
            movers_later: |_, _| true,
        },
        max_bounces,
        events,
    );
    *body.position = r.position;
    *body.velocity = r.velocity;
    r.record(stats);
}
