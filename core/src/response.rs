//! Exact collision test and response, shared by the accelerated and the reference paths.
//!
//! A particle at `p` with velocity `v` sweeps the segment `p + t d`, `d = v dt`, `t ∈ [0, 1]`.
//! The first hit (smallest time of impact over the objects tested, ties to the lowest object
//! index) among those where the particle moves *into* the surface (`d · n < 0`, relative to
//! the surface for a [kinematic](crate::kinematic) object) or that are *end-point hits*
//! (below) is resolved ([`crate::scene::resolves`]):
//!
//! - the particle moves to the hit point, then `skin` along the normal, where
//!   `skin = 8 ε max(1, |x|∞)` (ε = `f32::EPSILON`): a few ulps of the coordinate, so the
//!   point is outside the solid despite rounding;
//! - the object's [`Response`] decides the velocity (below) and the particle's *fate*
//!   ([`Fate`]): it bounces on, sticks (moves with the surface) or is killed (stops, its
//!   lifetime set to 0);
//! - after a bounce the rest of the step, `(1 - t) dt`, is swept again against **every**
//!   object that segment can reach, up to `max_bounces` hits in one step. After the last
//!   allowed hit, a stick or a kill the particle stays at the pushed-out hit point with its
//!   new velocity, so it never ends inside a solid it hit (on a kinematic object it is
//!   carried with the object to the end of the step).
//!
//! # Responses
//! With `v_n`, `v_t` the normal and tangential parts of the velocity relative to the surface:
//!
//! | contact | velocity after (relative to the surface) |
//! |---|---|
//! | [`Contact::Bounce`] | `-e v_n + v_t max(0, 1 - μ (1 + e) |v_n| / |v_t|)`: restitution `e`, Coulomb-like friction `μ` that can stop but never reverse the sliding |
//! | [`Contact::Slide`] | the same with `e = 0`: the particle keeps sliding along the surface |
//! | [`Contact::Stick`] | 0: the particle stays on the surface (moves with a kinematic one) |
//! | [`Contact::Kill`] | 0, and the particle's fate is [`Fate::Killed`] |
//!
//! Then, for bounces and slides, the speed is reduced by the *dampen* fraction. A particle
//! whose relative speed at the hit is below the *minimum kill speed* or above the *maximum
//! kill speed* is killed whatever the contact; each contact removes the *lifetime loss*
//! (seconds) from the particle's lifetime ([`crate::Particles::with_life`]) and kills it when
//! that reaches 0.
//!
//! A finite particle never becomes NaN at a hit: when a hit cannot be represented in `f32`
//! (a travel `v dt`, a speed or a push-out that overflows, near `f32::MAX`), the particle
//! stops at the start of that segment — the last finite point of its path — with velocity 0,
//! and is reported as [`Fate::Stuck`].
//!
//! A segment with no hit ends at exactly `p + v dt`: the same expression the culled path uses,
//! so a particle the accelerated path does not cull gets the reference's bits.
//!
//! # End-point hits: nothing ends behind a surface
//! Far from the origin `p + v dt` rounds by up to half an ulp per coordinate (0.0039 units at
//! 1e5), so a segment that passes just outside a surface can *end* just inside it, or just
//! behind a two-sided face. Every shape therefore decides on that rounded end point too (the
//! [ray semantics](crate::shape#ray-semantics-solid-shapes)): when it is inside, or behind a
//! face as seen from where the segment's exact end lies, the shape reports a hit at
//! `toi = max_toi` (1 for a sweep) with the normal there, even if the exact segment touches
//! nothing. Such a hit is resolved whatever its normal says — for a grazing segment past its
//! closest approach the normal at the end point points along the motion — and the particle
//! is pushed out by the skin along it as after any hit. The response then sees a particle
//! that may already move out of the surface (`v · n > 0`): [`Response::reflect`] treats that
//! outward part as zero, so a bounce or slide leaves the velocity as it was instead of turning
//! the particle back in (a stick, a kill and the kill speeds apply as at any hit).

//!
//! # Triggers
//! A [trigger](Response::trigger) is an object with no response: particles pass through it
//! and the step reports each entry. Nothing changes in the sweep for it: a trigger is an
//! object like any other to the culling (so a particle that may enter one is never culled,
//! and the no-miss guarantee covers entries as it covers hits) and to the first-hit search.
//! Only when the earliest hit of a segment is a trigger's — decided at the response, once
//! per hit — does the step take the trigger path: it tests the segment's candidate objects
//! again, finds the earliest hit over the objects that are not triggers (the hit the same
//! scene without its triggers gives, to the bit), reports every trigger the segment enters
//! before that hit, in the order of entry (ties by object index), and resolves that hit as
//! usual, or ends the segment at `p + v dt` if there is none. So:
//!
//! - a particle that crosses a trigger keeps its motion exactly: its position, velocity and
//!   lifetime have the bits of the same step without the trigger objects, and a wall behind
//!   a trigger is hit in the same step;
//! - an **entry** is a hit the step would resolve ([`crate::scene::resolves`]) at a time
//!   above 0: the particle was outside (a segment that starts inside a trigger, or on its
//!   surface, does not enter it). A particle that goes in and stays reports one entry; one
//!   that starts inside and leaves reports nothing (exits are not reported); one that passes
//!   through reports its entry only. An end-point hit (the rounded end of the segment inside
//!   the trigger) is an entry at `toi = 1`;
//! - an entry is reported as a [`HitEvent`] of fate [`Fate::Passed`] with the entry point,
//!   the trigger's outward normal there, the time since the step's start and the velocity
//!   (before and after alike); the event's `bounce` numbers it among the particle's events
//!   of the step (entries and hits alike, in path order), so the keys stay unique;
//! - an entry does not consume a bounce (`max_bounces` counts hits of solid objects only),
//!   is not counted in [`crate::StepStats::hits`] or `collisions`, but in
//!   [`crate::StepStats::trigger_hits`]; lifetime loss and kill speeds do not apply;
//! - kinematic objects may be triggers too (the entry is judged on the relative motion).
//!
//! The cost: for a scene without triggers, one test of the winning hit's contact per hit
//! (callgrind counted 0.1% to 0.9% more instructions a step on the game, paper and
//! containment scenes, 2.8% on containment's brute force: docs/features.md); for a
//! segment whose earliest hit is a trigger's, one more pass over the
//! segment's candidate objects per entry plus one. A particle inside a trigger that moves
//! deeper in (away from the nearest face) takes that path every step, as its hit at `t = 0`
//! is the earliest: large trigger volumes that hold many particles cost in proportion.

use crate::events::{EventSink, HitEvent};
use crate::kinematic::KinematicSet;
use crate::reference::finite;
use crate::scene::{keep_earliest, Probe, Scene};
use crate::shape::RayHit;
use crate::ShapeError;
use glam::Vec3;

/// What a contact does to a particle (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Contact {
    /// Reflect with restitution and friction.
    #[default]
    Bounce,
    /// Lose the normal velocity, keep sliding (with friction).
    Slide,
    /// Stop on the surface.
    Stick,
    /// Stop and die.
    Kill,
    /// No response: the particle passes through untouched and each entry is reported (a
    /// *trigger*, see [`Response::trigger`] and the [module docs](self#triggers)).
    Trigger,
}

/// What became of a particle at a hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum Fate {
    /// It bounced or slid and moves on.
    #[default]
    Bounced,
    /// It stuck to the surface.
    Stuck,
    /// It was killed (its lifetime, if any, set to 0; its velocity to 0).
    Killed,
    /// It entered a trigger and passed on, its motion untouched (reported in a
    /// [`HitEvent`] only, never as a particle's fate at the end of a step).
    Passed,
}

/// How a surface responds to a hit: see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    contact: Contact,
    restitution: f32,
    friction: f32,
    dampen: f32,
    lifetime_loss: f32,
    min_kill_speed: f32,
    max_kill_speed: f32,
}

impl Default for Response {
    /// Bounce, restitution 0.5, no friction, no dampen, no lifetime loss, never kills.
    fn default() -> Self {
        Response {
            contact: Contact::Bounce,
            restitution: 0.5,
            friction: 0.0,
            dampen: 0.0,
            lifetime_loss: 0.0,
            min_kill_speed: 0.0,
            max_kill_speed: f32::INFINITY,
        }
    }
}

impl Response {
    /// Bounce with restitution in `[0, 1]` (0: no bounce, 1: elastic) and friction `>= 0`,
    /// or [`ShapeError::InvalidRestitution`] / [`ShapeError::InvalidFriction`] (NaN and
    /// infinities included).
    ///
    /// ```
    /// use pentagrid::{Response, ShapeError};
    /// assert!(Response::new(0.8, 0.1).is_ok());
    /// assert_eq!(Response::new(1.5, 0.0), Err(ShapeError::InvalidRestitution));
    /// assert_eq!(Response::new(0.8, -0.1), Err(ShapeError::InvalidFriction));
    /// ```
    pub fn new(restitution: f32, friction: f32) -> Result<Response, ShapeError> {
        if !(restitution.is_finite() && (0.0..=1.0).contains(&restitution)) {
            return Err(ShapeError::InvalidRestitution);
        }
        if !(friction.is_finite() && friction >= 0.0) {
            return Err(ShapeError::InvalidFriction);
        }
        Ok(Response {
            restitution,
            friction,
            ..Response::default()
        })
    }

    /// Slide along the surface with friction `>= 0`, or [`ShapeError::InvalidFriction`].
    pub fn slide(friction: f32) -> Result<Response, ShapeError> {
        let mut r = Response::new(0.0, friction)?;
        r.contact = Contact::Slide;
        Ok(r)
    }

    /// Stick to the surface.
    #[must_use]
    pub fn stick() -> Response {
        Response {
            contact: Contact::Stick,
            restitution: 0.0,
            ..Response::default()
        }
    }

    /// Kill every particle that touches the surface.
    ///
    /// ```
    /// use pentagrid::{reference, shape::HalfSpace, Collider, Particles, Response, Settings};
    /// use glam::Vec3;
    /// let lava = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::kill())];
    /// let (mut p, mut v, mut life) = ([Vec3::new(0.0, 0.5, 0.0)], [Vec3::new(0.0, -10.0, 0.0)], [3.0]);
    /// let mut parts = Particles::new(&mut p, &mut v).unwrap().with_life(&mut life).unwrap();
    /// let s = reference::step(&lava, &mut parts, 0.1, &Settings::default()).unwrap();
    /// assert_eq!((s.collisions, s.killed), (1, 1));
    /// assert_eq!((life[0], v[0]), (0.0, Vec3::ZERO));
    /// ```
    #[must_use]
    pub fn kill() -> Response {
        Response {
            contact: Contact::Kill,
            restitution: 0.0,
            ..Response::default()
        }
    }

    /// A trigger: no response, the particle passes through with its motion untouched, and
    /// each time it enters the solid from outside the step reports a [`HitEvent`] of fate
    /// [`Fate::Passed`] (see the [module docs](self#triggers)). The other settings of a
    /// response (restitution, dampen, lifetime loss, kill speeds) do not apply to a trigger.
    ///
    /// ```
    /// use pentagrid::{events::EventBuffer, reference, shape::{Cuboid, HalfSpace}, Collider};
    /// use pentagrid::{events::HitEvent, Fate, Particles, Response, Settings};
    /// use glam::Vec3;
    /// let zone = Collider::new(Cuboid::new(Vec3::new(0.0, 1.5, 0.0), Vec3::splat(0.25)).unwrap(),
    ///     Response::trigger());
    /// let ground = Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default());
    /// let scene = ([zone], [ground]);
    /// let (mut p, mut v) = ([Vec3::new(0.0, 2.0, 0.0)], [Vec3::new(0.0, -30.0, 0.0)]);
    /// let mut slots = [HitEvent::default(); 4];
    /// let mut events = EventBuffer::new(&mut slots);
    /// let mut parts = Particles::new(&mut p, &mut v).unwrap();
    /// let s = reference::step_with(&scene, &(), &mut parts, 0.1, &Settings::default(), &(), &mut events).unwrap();
    /// // It crossed the zone and bounced on the ground behind it in the same step.
    /// assert_eq!((s.trigger_hits, s.hits), (1, 1));
    /// let e = events.sorted();
    /// assert_eq!((e[0].object, e[0].fate, e[0].normal), (0, Fate::Passed, Vec3::Y));
    /// assert_eq!((e[1].object, e[1].fate, e[1].bounce), (1, Fate::Bounced, 1));
    /// assert!(v[0].y > 0.0);
    /// ```
    #[must_use]
    pub fn trigger() -> Response {
        Response {
            contact: Contact::Trigger,
            restitution: 0.0,
            ..Response::default()
        }
    }

    /// Whether this is a [trigger](Response::trigger).
    #[inline]
    #[must_use]
    pub fn is_trigger(&self) -> bool {
        self.contact == Contact::Trigger
    }

    /// The response with its speed reduced by `dampen` (in `[0, 1]`) after each bounce or
    /// slide, or [`ShapeError::InvalidDampen`].
    pub fn with_dampen(mut self, dampen: f32) -> Result<Response, ShapeError> {
        if !(dampen.is_finite() && (0.0..=1.0).contains(&dampen)) {
            return Err(ShapeError::InvalidDampen);
        }
        self.dampen = dampen;
        Ok(self)
    }

    /// The response removing `seconds` (finite, `>= 0`) of lifetime at each contact, or
    /// [`ShapeError::InvalidLifetimeLoss`].
    pub fn with_lifetime_loss(mut self, seconds: f32) -> Result<Response, ShapeError> {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(ShapeError::InvalidLifetimeLoss);
        }
        self.lifetime_loss = seconds;
        Ok(self)
    }

    /// The response killing particles that hit slower than `min` or faster than `max`
    /// (relative speed, units per second; `0 <= min <= max`, `max` may be infinite), or [`ShapeError::InvalidKillSpeeds`].
    pub fn with_kill_speeds(mut self, min: f32, max: f32) -> Result<Response, ShapeError> {
        if !(min.is_finite() && min >= 0.0 && max >= min) {
            return Err(ShapeError::InvalidKillSpeeds);
        }
        self.min_kill_speed = min;
        self.max_kill_speed = max;
        Ok(self)
    }

    /// The kind of contact.
    #[inline]
    #[must_use]
    pub fn contact(&self) -> Contact {
        self.contact
    }

    /// Restitution, in `[0, 1]`.
    #[inline]
    #[must_use]
    pub fn restitution(&self) -> f32 {
        self.restitution
    }

    /// Friction coefficient, `>= 0`.
    #[inline]
    #[must_use]
    pub fn friction(&self) -> f32 {
        self.friction
    }

    /// Fraction of speed lost after a bounce or slide.
    #[inline]
    #[must_use]
    pub fn dampen(&self) -> f32 {
        self.dampen
    }

    /// Seconds of lifetime lost per contact.
    #[inline]
    #[must_use]
    pub fn lifetime_loss(&self) -> f32 {
        self.lifetime_loss
    }

    /// The speeds below and above which a hit kills: `(min, max)`.
    #[inline]
    #[must_use]
    pub fn kill_speeds(&self) -> (f32, f32) {
        (self.min_kill_speed, self.max_kill_speed)
    }

    /// The velocity after a bounce on a surface of unit normal `n` (restitution and
    /// friction only). The normal part is `v · n` clamped to `<= 0`: a particle that already
    /// moves out of the surface (an end-point hit, see the [module docs](self)) keeps its
    /// velocity rather than be turned back in; every `v · n <= 0` gives the same bits as
    /// without the clamp.
    #[inline]
    #[must_use]
    pub fn reflect(&self, v: Vec3, n: Vec3) -> Vec3 {
        let into = v.dot(n);
        let vn = n * if into > 0.0 { 0.0 } else { into };
        let vt = v - vn;
        let vt_len = vt.length();
        let keep = if vt_len > 0.0 {
            (1.0 - self.friction * (1.0 + self.restitution) * vn.length() / vt_len).max(0.0)
        } else {
            0.0
        };
        vt * keep - vn * self.restitution
    }

    /// The velocity (relative to the surface) and fate after a hit with relative velocity `v`
    /// on a surface of unit normal `n`, before any lifetime loss.
    #[inline(always)]
    #[must_use]
    pub fn respond(&self, v: Vec3, n: Vec3) -> (Vec3, Fate) {
        if self.min_kill_speed > 0.0 || self.max_kill_speed < f32::INFINITY {
            let speed = v.length();
            if speed < self.min_kill_speed || speed > self.max_kill_speed {
                return (Vec3::ZERO, Fate::Killed);
            }
        }
        let after = match self.contact {
            Contact::Bounce | Contact::Slide => self.reflect(v, n),
            // The step never asks a trigger to respond (it passes the particle on before):
            // the velocity as it was, should a caller ask.
            Contact::Trigger => return (v, Fate::Passed),
            Contact::Stick => return (Vec3::ZERO, Fate::Stuck),
            Contact::Kill => return (Vec3::ZERO, Fate::Killed),
        };
        if self.dampen > 0.0 {
            (after * (1.0 - self.dampen), Fate::Bounced)
        } else {
            (after, Fate::Bounced)
        }
    }
}

/// Which objects the first segment of a step is tested against.
#[derive(Clone, Copy)]
pub(crate) enum FirstTest<'a> {
    /// Every object of the scene.
    All,
    /// Every object whose distance lower bound to the segment's (padded) box does not rule
    /// it out: the same hits as `All`, cheaper when most objects are far.
    Near,
    /// Only this object (the only one within reach).
    One(usize),
    /// Only this object, whose exact test of the first segment was already run and gave
    /// this hit (with the arguments [`FirstTest::One`] passes: the same bits, one test
    /// fewer run, the same count).
    Hit(usize, RayHit),
    /// No object is within reach.
    Nothing,
    /// Only the listed objects that the particle's travel may reach
    /// ([`crate::storage::PoolEntry::reaches`], with this `pad`).
    Listed {
        list: &'a [crate::storage::PoolEntry],
        travel: f32,
        pad: f32,
    },
}

/// Result of resolving one particle.
pub(crate) struct Resolved {
    pub position: Vec3,
    pub velocity: Vec3,
    pub hits: u32,
    /// Trigger entries reported ([`Response::trigger`]).
    pub crossings: u32,
    pub tests: u32,
    pub fate: Fate,
}

impl Resolved {
    /// Count this particle's exact tests, hits and fate in `stats`.
    #[inline]
    pub(crate) fn record(&self, stats: &mut crate::stats::StepStats) {
        stats.object_tests += u64::from(self.tests);
        stats.hits += u64::from(self.hits);
        stats.collisions += u64::from(self.hits > 0);
        stats.killed += u64::from(self.fate == Fate::Killed);
        stats.stuck += u64::from(self.fate == Fate::Stuck);
        stats.trigger_hits += u64::from(self.crossings);
    }
}

/// The push-out distance at `x`: see the module docs.
#[inline]
#[must_use]
pub fn skin(x: Vec3) -> f32 {
    x.abs().max_element().max(1.0) * (8.0 * f32::EPSILON)
}

/// First hit of the segment `p + t d` over the static objects chosen by `first`.
#[inline(always)]
fn first_hit<S: Scene + ?Sized>(
    scene: &S,
    p: Vec3,
    d: Vec3,
    probe: Probe,
    first: FirstTest<'_>,
    tests: &mut u32,
) -> Option<(usize, RayHit)> {
    let mut best: Option<(usize, RayHit)> = None;
    match first {
        FirstTest::All => {
            *tests += scene.sweep(0, p, d, probe, &mut best);
        }
        FirstTest::Near => {
            let region = segment_region(p, d, probe.radius);
            *tests += scene.sweep_within(0, p, d, probe, &region, &mut best);
        }
        FirstTest::Nothing => {}
        FirstTest::One(k) => {
            *tests += 1;
            if let Some(h) = scene.cast(k, p, d, 1.0, probe) {
                keep_earliest(&mut best, k, h, d);
            }
        }
        FirstTest::Hit(k, h) => {
            *tests += 1;
            keep_earliest(&mut best, k, h, d);
        }
        FirstTest::Listed { list, travel, pad } => {
            for e in list {
                if e.reaches(scene, p, travel, pad) {
                    *tests += 1;
                    let k = e.object as usize;
                    if let Some(h) = scene.cast(k, p, d, 1.0, probe) {
                        keep_earliest(&mut best, k, h, d);
                    }
                }
            }
        }
    }
    best
}

/// The box of the segment from `p` along `d`, grown by the probe's `radius` and by a margin
/// of `1e-5 · (|p| + |d|)` (plus the smallest normal float) that covers any rounding of the
/// exact tests, so that an object whose distance bound to it is positive cannot be hit.
#[inline]
pub(crate) fn segment_region(p: Vec3, d: Vec3, radius: f32) -> crate::Aabb {
    let e = p + d;
    let pad = radius.max(0.0)
        + 1.0e-5 * (p.abs().max_element() + d.abs().max_element())
        + f32::MIN_POSITIVE;
    let pad = Vec3::splat(pad);
    crate::Aabb::new(p.min(e) - pad, p.max(e) + pad)
}

/// The particle being resolved: state, lifetime and probe.
pub(crate) struct Subject<'b> {
    pub position: Vec3,
    pub velocity: Vec3,
    pub life: Option<&'b mut f32>,
    pub probe: Probe,
    pub index: usize,
}

/// Which objects each segment of a step is tested against: `first` (static) and `movers`
/// (kinematic) for the first segment; after a bounce, from `p` along `d`, `later(p, d)` and,
/// if `movers_later(p, d)`, the kinematic objects. Each must include every object the segment
/// can reach (the reference passes "all").
pub(crate) struct Plan<'a, L, M> {
    pub first: FirstTest<'a>,
    pub movers: bool,
    pub later: L,
    pub movers_later: M,
}

/// Sweep one particle through the step, with up to `max_bounces` hits, reporting each hit to
/// `events`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn resolve<
    S: Scene + ?Sized,
    K: KinematicSet + ?Sized,
    E: EventSink,
    L: Fn(Vec3, Vec3) -> FirstTest<'static>,
    M: Fn(Vec3, Vec3) -> bool,
>(
    scene: &S,
    movers: &K,
    subject: Subject<'_>,
    dt: f32,
    plan: Plan<'_, L, M>,
    max_bounces: u32,
    events: &mut E,
) -> Resolved {
    let Subject {
        position: mut p,
        velocity: mut v,
        mut life,
        probe,
        index,
    } = subject;
    let statics = scene.len();
    let mut remaining = dt;
    let mut hits = 0;
    // Events of this particle so far: hits and trigger entries, the events' `bounce` (the
    // entries are `reported - hits`).
    let mut reported = 0;
    let mut tests = 0;
    let mut which = plan.first;
    let mut with_movers = plan.movers;
    loop {
        let d = v * remaining;
        let mut best = first_hit(scene, p, d, probe, which, &mut tests);
        if with_movers {
            tests += movers.sweep(statics, p, d, dt - remaining, remaining, probe, &mut best);
        }
        if let Some((k, _)) = best {
            if is_trigger(scene, movers, k) {
                // Only scenes with triggers get here (a hit of one was the earliest): the
                // entries before the first solid hit, then that hit as without the triggers.
                let segment = Segment {
                    p,
                    d,
                    v,
                    probe,
                    which,
                    with_movers,
                    elapsed: dt - remaining,
                    span: remaining,
                    dt,
                    index,
                };
                best = through_triggers(scene, movers, &segment, &mut tests, &mut reported, events);
            }
        }
        match best {
            None => {
                return Resolved {
                    position: p + d,
                    velocity: v,
                    hits,
                    crossings: reported - hits,
                    tests,
                    fate: Fate::Bounced,
                };
            }
            Some((k, h)) => {
                let start = p;
                let x = p + d * h.toi;
                let n = h.normal;
                let before = v;
                let time = dt - remaining * (1.0 - h.toi);
                p = x + n * skin(x);
                let (response, mut fate);
                // The surface's velocity at the hit (zero for a static object).
                let mut surface = None;
                if k < statics {
                    response = scene.response(k);
                    (v, fate) = response.respond(v, n);
                } else {
                    let j = k - statics;
                    response = movers.response(j);
                    let u = movers.surface_velocity(j, x, time);
                    let (rel, f) = response.respond(v - u, n);
                    fate = f;
                    v = if fate == Fate::Killed { rel } else { rel + u };
                    surface = Some(j);
                }
                if let Some(l) = life.as_deref_mut() {
                    if response.lifetime_loss() > 0.0 {
                        *l -= response.lifetime_loss();
                        if !(*l > 0.0) {
                            fate = Fate::Killed;
                            v = Vec3::ZERO;
                        }
                    }
                    if fate == Fate::Killed {
                        *l = 0.0;
                    }
                }
                if !(finite(p) & finite(v)) {
                    // The hit cannot be represented in f32 (the travel, the speed or the
                    // push-out overflows): stop at the segment's start, the last finite
                    // point of the path, rather than let a NaN or an infinity in.
                    p = start;
                    v = Vec3::ZERO;
                    fate = Fate::Stuck;
                }
                events.hit(HitEvent {
                    particle: index as u32,
                    object: k as u32,
                    bounce: reported,
                    point: if finite(x) { x } else { p },
                    normal: n,
                    velocity_before: before,
                    velocity_after: v,
                    time,
                    fate,
                });
                hits += 1;
                reported += 1;
                remaining *= 1.0 - h.toi;
                if hits >= max_bounces || !(remaining > 0.0) || fate != Fate::Bounced {
                    if let Some(j) = surface {
                        // Ride the moving object for the rest of the step rather than be
                        // left where it was (it would sweep over the particle).
                        p = movers.carry(j, p, time, dt);
                    }
                    return Resolved {
                        position: p,
                        velocity: v,
                        hits,
                        crossings: reported - hits,
                        tests,
                        fate,
                    };
                }
                let d = v * remaining;
                which = (plan.later)(p, d);
                with_movers = (plan.movers_later)(p, d);
            }
        }
    }
}

/// Whether object `k` (static objects first, then kinematic ones) is a trigger.
#[inline(always)]
fn is_trigger<S: Scene + ?Sized, K: KinematicSet + ?Sized>(
    scene: &S,
    movers: &K,
    k: usize,
) -> bool {
    let statics = scene.len();
    if k < statics {
        scene.response(k).is_trigger()
    } else {
        movers.response(k - statics).is_trigger()
    }
}

/// One segment of a particle's step, as [`through_triggers`] needs it.
struct Segment<'a> {
    p: Vec3,
    d: Vec3,
    v: Vec3,
    probe: Probe,
    which: FirstTest<'a>,
    with_movers: bool,
    /// Time of the segment's start since the step's start, and its length (seconds).
    elapsed: f32,
    span: f32,
    dt: f32,
    index: usize,
}

/// Call `f(k, hit, dir)` for every hit of the segment's candidate objects (those `which`
/// names, then the kinematic ones if `with_movers`), in the order [`first_hit`] and the
/// kinematic sweep visit them, `dir` being the motion the hit is judged against (relative to
/// a kinematic object). Counts the exact tests in `tests`.
#[inline(never)]
fn each_hit<S: Scene + ?Sized, K: KinematicSet + ?Sized>(
    scene: &S,
    movers: &K,
    s: &Segment<'_>,
    tests: &mut u32,
    mut f: impl FnMut(usize, RayHit, Vec3),
) {
    let (p, d, probe) = (s.p, s.d, s.probe);
    let mut one = |k: usize, tests: &mut u32| {
        *tests += 1;
        if let Some(h) = scene.cast(k, p, d, 1.0, probe) {
            f(k, h, d);
        }
    };
    match s.which {
        FirstTest::All => (0..scene.len()).for_each(|k| one(k, tests)),
        FirstTest::Near => {
            let region = segment_region(p, d, probe.radius);
            for k in 0..scene.len() {
                if !(scene.distance_lower_bound(k, &region) > 0.0) {
                    one(k, tests);
                }
            }
        }
        FirstTest::Nothing => {}
        FirstTest::One(k) | FirstTest::Hit(k, _) => one(k, tests),
        FirstTest::Listed { list, travel, pad } => {
            for e in list {
                if e.reaches(scene, p, travel, pad) {
                    one(e.object as usize, tests);
                }
            }
        }
    }
    if s.with_movers {
        let statics = scene.len();
        for j in 0..movers.len() {
            *tests += 1;
            if let Some((h, rel)) = movers.cast(j, p, d, s.elapsed, s.span, probe) {
                f(statics + j, h, rel);
            }
        }
    }
}

/// The segment's first hit once a trigger's hit came first: every trigger the segment
/// enters before its first hit of a solid object (the earliest hit over the other objects,
/// ties to the lowest index: what the step finds without the triggers, to the bit) is
/// reported, in the order of entry (then of object index), as an event of fate
/// [`Fate::Passed`] numbered from `*reported` on; then that solid hit, or `None`. An entry is
/// a hit the step would resolve ([`crate::scene::resolves`]) at a time above 0: a segment
/// that starts inside or on a trigger does not enter it. O(candidates × (entries + 1)).
/// Cold: a scene without triggers never calls it, and the hot loop keeps its layout.
#[cold]
#[inline(never)]
fn through_triggers<S: Scene + ?Sized, K: KinematicSet + ?Sized, E: EventSink>(
    scene: &S,
    movers: &K,
    s: &Segment<'_>,
    tests: &mut u32,
    reported: &mut u32,
    events: &mut E,
) -> Option<(usize, RayHit)> {
    let mut solid: Option<(usize, RayHit)> = None;
    // The entry reported last, as (time, object): the next is the least one after it.
    let mut last: Option<(f32, usize)> = None;
    loop {
        let mut next: Option<(usize, RayHit)> = None;
        let first_pass = last.is_none();
        each_hit(scene, movers, s, tests, |k, h, dir| {
            if !crate::scene::resolves(&h, dir) {
                return;
            }
            if !is_trigger(scene, movers, k) {
                if first_pass && solid.is_none_or(|(_, b)| h.toi < b.toi) {
                    solid = Some((k, h));
                }
                return;
            }
            let after_last = last.is_none_or(|(t, j)| h.toi > t || (h.toi == t && k > j));
            let before_next = next.is_none_or(|(j, b)| h.toi < b.toi || (h.toi == b.toi && k < j));
            if h.toi > 0.0 && after_last && before_next {
                next = Some((k, h));
            }
        });
        let Some((k, h)) = next else {
            return solid;
        };
        if solid.is_some_and(|(_, b)| !(h.toi < b.toi)) {
            return solid;
        }
        let x = s.p + s.d * h.toi;
        events.hit(HitEvent {
            particle: s.index as u32,
            object: k as u32,
            bounce: *reported,
            point: if finite(x) { x } else { s.p },
            normal: h.normal,
            velocity_before: s.v,
            velocity_after: s.v,
            time: s.dt - s.span * (1.0 - h.toi),
            fate: Fate::Passed,
        });
        *reported += 1;
        last = Some((h.toi, k));
    }
}
