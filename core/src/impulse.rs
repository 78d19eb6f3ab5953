//! Forces onto colliders: the impulse and its moment that particles gave each object.
//!
//! An engine that moves rigid bodies wants to know how hard the particles pushed them. An
//! [`ImpulseSink`] is an [`EventSink`] over caller storage (`&mut [ColliderImpulse]`, one
//! slot per object, indexed as [`HitEvent::object`]: static objects first, then kinematic
//! ones) that sums, for every hit, the momentum the particle lost and its moment; hand it to
//! any step that reports events ([`crate::Pipeline::step_with`],
//! [`crate::reference::step_with`], the parallel stepper's `step_with`). A
//! step without it pays nothing: it is only an event sink.
//!
//! # What is summed
//! For a hit of a particle of mass `m` (the sink's [`ImpulseSink::with_mass`], 1 by default:
//! the sums are then *per unit particle mass*, in velocity units times a count), the impulse
//! on the object is the momentum the particle lost there:
//!
//! `J = m (velocity_before - velocity_after)`
//!
//! so a bounce gives the object the reflected part (an elastic bounce off a plane with
//! normal speed `v_n`: `2 m v_n` along the inward normal), a stick or a kill the whole
//! momentum the particle had (relative to nothing: the velocities are the world ones, so a
//! particle that sticks to a moving paddle gives it `m (v_before - v_paddle)`). Its moment is
//! taken about the slot's point `c` ([`ColliderImpulse::about`], the world origin by
//! default): `(point - c) × J`, `point` the hit point. For a static object any fixed point
//! will do (a body's centre of mass); for a kinematic one, the point is fixed for the step
//! while the object moves by `w dt`, so set it where the object is at the step's start (its
//! [`crate::Kinematic::position`]) and, if that matters, add `(w t) × J` yourself (the
//! error of a step is at most `|w| dt |J|`). Trigger entries ([`crate::Fate::Passed`]) change
//! no velocity and are not counted.
//!
//! # The same bits in any order
//! Float sums depend on the order of the terms, and the events of a step arrive in an order
//! that depends on the path (the grid defers some particles) and the thread count. The sums
//! here are kept in fixed point instead: each component of each event's `J` and moment is
//! computed in `f64` (from the event's `f32` values; IEEE operations only, no fused
//! multiply-add), scaled by `2^40` and truncated to an `i128`, and the integers are added.
//! Integer addition is associative, so a slot's sums are the same bits whatever the order in
//! which its events arrive — one thread or eight, the grid or the reference, sorted or not —
//! as long as the same events arrive. The price is a quantum of `2^-40` (9.1e-13) per event
//! and component, truncated towards zero, and a range: a sum is exact up to `2^87`
//! (1.5e26) in magnitude (beyond, it wraps; each event's term saturates at `2^127 / 2^40`).
//! [`ColliderImpulse::impulse`] and [`ColliderImpulse::moment`] round the exact sums to
//! `f32` (through `f64`, both conversions rounding to nearest).
//!
//! # Cost
//! Per hit event: two conversions and an `i128` addition per component (six components),
//! one cross product in `f64`. Nothing per particle that does not hit; nothing at all for a
//! step that is not given the sink. No heap.

use crate::events::{EventSink, HitEvent};
use crate::response::Fate;
use glam::Vec3;

/// The fixed-point scale of the sums: `2^40`.
const SCALE: f64 = (1u64 << 40) as f64;

/// `x` in fixed point: `x 2^40` truncated towards zero (saturating; NaN is 0).
#[inline(always)]
fn fixed(x: f64) -> i128 {
    (x * SCALE) as i128
}

/// A fixed-point sum as `f64`: the nearest double to `sum 2^-40`.
#[inline(always)]
fn float(sum: i128) -> f64 {
    sum as f64 / SCALE
}

/// The impulse and moment particles gave one object, summed exactly in fixed point (see the
/// [module docs](self)), with the point the moments are taken about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ColliderImpulse {
    point: [u32; 3],
    impulse: [i128; 3],
    moment: [i128; 3],
    hits: u64,
}

impl ColliderImpulse {
    /// An empty slot whose moments are taken about `point` (world units; the world origin
    /// for [`ColliderImpulse::default`]).
    #[must_use]
    pub fn about(point: Vec3) -> ColliderImpulse {
        ColliderImpulse {
            point: point.to_array().map(f32::to_bits),
            ..ColliderImpulse::default()
        }
    }

    /// The point the moments are taken about.
    #[inline]
    #[must_use]
    pub fn point(&self) -> Vec3 {
        Vec3::from_array(self.point.map(f32::from_bits))
    }

    /// Forget the sums (keep the point).
    #[inline]
    pub fn clear(&mut self) {
        *self = ColliderImpulse {
            point: self.point,
            ..ColliderImpulse::default()
        };
    }

    /// Hits summed.
    #[inline]
    #[must_use]
    pub fn hits(&self) -> u64 {
        self.hits
    }

    /// The impulse (momentum the particles lost on this object), rounded to `f32`: mass
    /// times velocity, per unit particle mass with the default mass of 1.
    #[inline]
    #[must_use]
    pub fn impulse(&self) -> Vec3 {
        let [x, y, z] = self.impulse_f64();
        Vec3::new(x as f32, y as f32, z as f32)
    }

    /// The moment of the impulses about [`ColliderImpulse::point`], rounded to `f32`.
    #[inline]
    #[must_use]
    pub fn moment(&self) -> Vec3 {
        let [x, y, z] = self.moment_f64();
        Vec3::new(x as f32, y as f32, z as f32)
    }

    /// [`ColliderImpulse::impulse`] as the nearest `f64`s to the exact sums.
    #[inline]
    #[must_use]
    pub fn impulse_f64(&self) -> [f64; 3] {
        self.impulse.map(float)
    }

    /// [`ColliderImpulse::moment`] as the nearest `f64`s to the exact sums.
    #[inline]
    #[must_use]
    pub fn moment_f64(&self) -> [f64; 3] {
        self.moment.map(float)
    }

    /// Add one hit: the impulse `j` at `point`, both in `f64` (see the module docs).
    #[inline]
    fn add(&mut self, point: [f64; 3], j: [f64; 3]) {
        let c = self.point.map(|b| f64::from(f32::from_bits(b)));
        let r = [point[0] - c[0], point[1] - c[1], point[2] - c[2]];
        let m = [
            r[1] * j[2] - r[2] * j[1],
            r[2] * j[0] - r[0] * j[2],
            r[0] * j[1] - r[1] * j[0],
        ];
        for k in 0..3 {
            self.impulse[k] = self.impulse[k].wrapping_add(fixed(j[k]));
            self.moment[k] = self.moment[k].wrapping_add(fixed(m[k]));
        }
        self.hits += 1;
    }
}

/// Sums each hit's impulse and moment into the slot of its object: see the
/// [module docs](self).
///
/// ```
/// use pentagrid::{reference, shape::HalfSpace, Collider, ColliderImpulse, ImpulseSink};
/// use pentagrid::{Particles, Response, Settings};
/// use glam::Vec3;
/// // A particle of mass 0.5 bounces elastically off the ground at x = 3.
/// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
///     Response::new(1.0, 0.0).unwrap())];
/// let (mut p, mut v) = ([Vec3::new(3.0, 1.0, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
/// let mut slots = [ColliderImpulse::about(Vec3::new(1.0, 0.0, 0.0))];
/// let mut sink = ImpulseSink::new(&mut slots).with_mass(0.5);
/// reference::step_with(&ground, &(), &mut Particles::new(&mut p, &mut v).unwrap(), 0.2, &Settings::default(),
///     &(), &mut sink).unwrap();
/// // 2 m v_n into the ground, and its moment about (1, 0, 0).
/// assert_eq!(slots[0].impulse(), Vec3::new(0.0, -10.0, 0.0));
/// assert_eq!(slots[0].moment(), Vec3::new(0.0, 0.0, -20.0));
/// ```
#[derive(Debug)]
pub struct ImpulseSink<'a> {
    slots: &'a mut [ColliderImpulse],
    mass: f64,
    unmatched: u64,
}

impl<'a> ImpulseSink<'a> {
    /// A sink into `slots` (slot `k` for object `k`), particles of mass 1. The slots keep
    /// what they hold: clear them ([`ImpulseSink::clear`]) between steps to get one step's
    /// impulses.
    #[must_use]
    pub fn new(slots: &'a mut [ColliderImpulse]) -> Self {
        ImpulseSink {
            slots,
            mass: 1.0,
            unmatched: 0,
        }
    }

    /// The sink with every particle of mass `mass` (a NaN or infinite mass makes the sums
    /// meaningless, not a panic).
    #[must_use]
    pub fn with_mass(mut self, mass: f32) -> Self {
        self.mass = f64::from(mass);
        self
    }

    /// Clear every slot's sums (the points stay) and the unmatched count.
    pub fn clear(&mut self) {
        self.slots.iter_mut().for_each(ColliderImpulse::clear);
        self.unmatched = 0;
    }

    /// The slots.
    #[must_use]
    pub fn slots(&self) -> &[ColliderImpulse] {
        self.slots
    }

    /// Hits of objects beyond the slots, not summed (never a panic).
    #[must_use]
    pub fn unmatched(&self) -> u64 {
        self.unmatched
    }
}

impl EventSink for ImpulseSink<'_> {
    #[inline]
    fn hit(&mut self, e: HitEvent) {
        if e.fate == Fate::Passed {
            return;
        }
        let Some(slot) = self.slots.get_mut(e.object as usize) else {
            self.unmatched += 1;
            return;
        };
        let d = |a: f32, b: f32| self.mass * (f64::from(a) - f64::from(b));
        let (b, a) = (e.velocity_before, e.velocity_after);
        let j = [d(b.x, a.x), d(b.y, a.y), d(b.z, a.z)];
        slot.add(e.point.to_array().map(f64::from), j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    #[test]
    fn any_order_gives_the_same_bits() {
        let mut events = Vec::new();
        let mut s = 0x1234_5678u32;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s as f32 / u32::MAX as f32 - 0.5) * 40.0
        };
        for i in 0..500u32 {
            events.push(HitEvent {
                particle: i,
                object: i % 3,
                point: Vec3::new(next(), next(), next()),
                velocity_before: Vec3::new(next(), next(), next()),
                velocity_after: Vec3::new(next(), next(), next()),
                ..HitEvent::default()
            });
        }
        let sum = |order: &mut dyn Iterator<Item = &HitEvent>| {
            let mut slots = [ColliderImpulse::about(Vec3::new(1.0, 2.0, 3.0)); 3];
            let mut sink = ImpulseSink::new(&mut slots).with_mass(0.25);
            order.for_each(|e| sink.hit(*e));
            slots
        };
        let forward = sum(&mut events.iter());
        assert_eq!(forward, sum(&mut events.iter().rev()));
        assert_eq!(
            forward,
            sum(&mut events
                .iter()
                .step_by(2)
                .chain(events.iter().skip(1).step_by(2)))
        );
        assert_eq!(forward.iter().map(|s| s.hits()).sum::<u64>(), 500);
    }
}
