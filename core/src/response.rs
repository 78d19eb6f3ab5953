//! Exact collision test and response, shared by the accelerated and the reference paths.
//!
//! A particle at `p` with velocity `v` sweeps the segment `p + t d`, `d = v dt`, `t ∈ [0, 1]`.
//! The first hit (smallest time of impact over the objects tested, ties to the lowest object
//! index) among those where the particle moves *into* the surface (`d · n < 0`) is resolved:
//!
//! - the particle moves to the hit point, then `skin` along the normal, where
//!   `skin = 8 ε max(1, |x|∞)` (ε = `f32::EPSILON`): a few ulps of the coordinate, so the
//!   point is outside the solid despite rounding;
//! - the velocity is split into normal `v_n` and tangential `v_t` parts and becomes
//!   `v' = -e v_n + v_t max(0, 1 - μ (1 + e) |v_n| / |v_t|)`: restitution `e`, Coulomb-like
//!   friction `μ` that can stop but never reverse the sliding;
//! - the rest of the step, `(1 - t) dt`, is swept again against **every** object, up to
//!   `max_bounces` hits in one step. After the last allowed hit the particle stays at the
//!   pushed-out hit point with its new velocity, so it never ends inside a solid it hit.
//!
//! A segment with no hit ends at exactly `p + v dt`: the same expression the culled path uses,
//! so a particle the accelerated path does not cull gets the reference's bits.

use crate::events::{EventSink, HitEvent};
use crate::scene::{keep_earliest, Scene};
use crate::shape::RayHit;
use crate::ShapeError;
use glam::Vec3;

/// How a surface responds to a hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    restitution: f32,
    friction: f32,
}

impl Default for Response {
    /// Restitution 0.5, no friction.
    fn default() -> Self {
        Response {
            restitution: 0.5,
            friction: 0.0,
        }
    }
}

impl Response {
    /// Restitution in `[0, 1]` (0: no bounce, 1: elastic), friction `>= 0`.
    ///
    /// ```
    /// use pentagrid::Response;
    /// assert!(Response::new(0.8, 0.1).is_ok());
    /// assert!(Response::new(1.5, 0.0).is_err());
    /// ```
    pub fn new(restitution: f32, friction: f32) -> Result<Response, ShapeError> {
        let ok = restitution.is_finite()
            && friction.is_finite()
            && (0.0..=1.0).contains(&restitution)
            && friction >= 0.0;
        if ok {
            Ok(Response {
                restitution,
                friction,
            })
        } else {
            Err(ShapeError::InvalidMaterial)
        }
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

    /// The velocity after a hit on a surface of unit normal `n`.
    #[inline]
    #[must_use]
    pub fn reflect(&self, v: Vec3, n: Vec3) -> Vec3 {
        let vn = n * v.dot(n);
        let vt = v - vn;
        let vt_len = vt.length();
        let keep = if vt_len > 0.0 {
            (1.0 - self.friction * (1.0 + self.restitution) * vn.length() / vt_len).max(0.0)
        } else {
            0.0
        };
        vt * keep - vn * self.restitution
    }
}

/// Which objects the first segment of a step is tested against.
#[derive(Clone, Copy)]
pub(crate) enum FirstTest<'a> {
    /// Every object of the scene.
    All,
    /// Only this object (the only one within reach).
    One(usize),
    /// No object is within reach.
    Nothing,
    /// Only the listed objects whose threshold is at most the particle's travel.
    Listed {
        list: &'a [crate::storage::PoolEntry],
        travel: f32,
    },
}

/// Result of resolving one particle.
pub(crate) struct Resolved {
    pub position: Vec3,
    pub velocity: Vec3,
    pub hits: u32,
    pub tests: u32,
}

/// The push-out distance at `x`: see the module docs.
#[inline]
#[must_use]
pub fn skin(x: Vec3) -> f32 {
    x.abs().max_element().max(1.0) * (8.0 * f32::EPSILON)
}

/// First hit of the segment `p + t d` over the objects chosen by `first`.
#[inline(always)]
fn first_hit<S: Scene + ?Sized>(
    scene: &S,
    p: Vec3,
    d: Vec3,
    first: FirstTest<'_>,
    tests: &mut u32,
) -> Option<(usize, RayHit)> {
    let mut best: Option<(usize, RayHit)> = None;
    match first {
        FirstTest::All => {
            *tests += scene.sweep(0, p, d, &mut best);
        }
        FirstTest::Nothing => {}
        FirstTest::One(k) => {
            *tests += 1;
            if let Some(h) = scene.cast_ray(k, p, d, 1.0) {
                keep_earliest(&mut best, k, h, d);
            }
        }
        FirstTest::Listed { list, travel } => {
            for e in list {
                if e.threshold <= travel {
                    *tests += 1;
                    let k = e.object as usize;
                    if let Some(h) = scene.cast_ray(k, p, d, 1.0) {
                        keep_earliest(&mut best, k, h, d);
                    }
                }
            }
        }
    }
    best
}

/// Sweep one particle (index `index`) through the step, with up to `max_bounces` hits,
/// reporting each hit to `events`. The first segment is tested against `first`; each segment
/// after a bounce, from `p` along `d`, against `later(p, d)` — which must include every object
/// the segment can reach (the reference passes "all").
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn resolve<S: Scene + ?Sized, E: EventSink, L: Fn(Vec3, Vec3) -> FirstTest<'static>>(
    scene: &S,
    mut p: Vec3,
    mut v: Vec3,
    dt: f32,
    first: FirstTest<'_>,
    later: L,
    max_bounces: u32,
    index: usize,
    events: &mut E,
) -> Resolved {
    let mut remaining = dt;
    let mut hits = 0;
    let mut tests = 0;
    let mut which = first;
    loop {
        let d = v * remaining;
        match first_hit(scene, p, d, which, &mut tests) {
            None => {
                return Resolved {
                    position: p + d,
                    velocity: v,
                    hits,
                    tests,
                };
            }
            Some((k, h)) => {
                let x = p + d * h.toi;
                let n = h.normal;
                let before = v;
                p = x + n * skin(x);
                v = scene.response(k).reflect(v, n);
                events.hit(HitEvent {
                    particle: index as u32,
                    object: k as u32,
                    bounce: hits,
                    point: x,
                    normal: n,
                    velocity_before: before,
                    velocity_after: v,
                    time: dt - remaining * (1.0 - h.toi),
                });
                hits += 1;
                remaining *= 1.0 - h.toi;
                which = later(p, v * remaining);
                if hits >= max_bounces || !(remaining > 0.0) {
                    return Resolved {
                        position: p,
                        velocity: v,
                        hits,
                        tests,
                    };
                }
            }
        }
    }
}
