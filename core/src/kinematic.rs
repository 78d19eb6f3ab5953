//! Kinematic colliders: objects the caller moves every step (paddles, doors, platforms).
//!
//! A [`Kinematic`] is a shape in its own frame, placed by a pose (position and rotation) and
//! moving during the step with a linear velocity and an angular velocity (radians per second
//! about the world axis, through the object's position). The caller sets the pose and the
//! velocities before each step ([`crate::Pipeline::kinematic_mut`]); [`Kinematic::advance`]
//! moves the pose by its velocities, for objects that simply keep moving.
//!
//! # The exact test: relative motion
//! A particle's segment is tested in the object's own frame, from the particle's exact
//! position relative to the object at the segment's start to its exact relative position at
//! the segment's end. For a translating object (`ω = 0`) this is the exact relative motion at
//! any speed: a particle never passes through a moving wall. For a rotating object the true
//! relative path is an arc and the test uses its chord, which is off by at most
//! `|ω|² R dt² / 8` for a point at distance `R` from the object's position — the documented
//! limit: keep that below the object's thickness (and `|ω| dt` small, say below 0.2 rad per
//! step). Because both ends are exact, a particle never *ends* a step inside a kinematic
//! object it did not start in. The response reflects the velocity relative to the surface
//! (`v - (w + ω × (x - c))` at the hit) and adds the surface's velocity back, so a paddle
//! throws particles forward; a particle that stops on it (a stick, a kill, the last allowed
//! bounce) is carried with it to the end of the step.
//!
//! # Culling: nothing cached to invalidate
//! Kinematic objects never enter the pipeline's cached per-cell results (which describe the
//! static scene only and are kept across frames whatever the kinematic objects do). Instead
//! each step starts by computing, for every position cell, a lower bound of the distance to
//! the region each kinematic object sweeps during the step (O(position cells × kinematic
//! objects) per step); a particle whose travel is below it, and below its static bounds,
//! moves without a test. Particles within reach of a kinematic object test it exactly.

use crate::aabb::Aabb;
use crate::response::Response;
use crate::scene::{keep_earliest, Probe};
use crate::shape::{RayHit, Shape, Transformed};
use crate::ShapeError;
use glam::{Quat, Vec3};

/// A shape moved by the caller: see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematic<S> {
    body: Transformed<S>,
    velocity: Vec3,
    angular_velocity: Vec3,
    /// Radius of a ball about the position that contains the shape (for rotating sweeps).
    reach: f32,
    /// What a hit does to a particle.
    pub response: Response,
    /// Collision layers (see [`crate::Collider::layers`]).
    pub layers: u32,
}

impl<S: Shape + Copy> Kinematic<S> {
    /// `shape` (in its own frame) placed at `position`, rotated by `rotation`, at rest, on
    /// every layer. Errors as [`Transformed::new`]; a shape with an unbounded box
    /// (a half-space) is [`ShapeError::NonFinite`]: kinematic objects must be bounded.
    pub fn new(
        shape: S,
        response: Response,
        position: Vec3,
        rotation: Quat,
    ) -> Result<Self, ShapeError> {
        let b = shape.local_aabb();
        if !b.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        let reach = b
            .min
            .abs()
            .max(b.max.abs())
            .length()
            .max(b.center().length() + b.half_extents().length());
        if !reach.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        Ok(Kinematic {
            body: Transformed::new(shape, rotation, position)?,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            reach,
            response,
            layers: u32::MAX,
        })
    }

    /// The object on `layers` only.
    #[must_use]
    pub fn with_layers(mut self, layers: u32) -> Self {
        self.layers = layers;
        self
    }

    /// Place the object (the pose at the start of the next step).
    pub fn set_pose(&mut self, position: Vec3, rotation: Quat) -> Result<(), ShapeError> {
        let shape = *self.body.shape();
        self.body = Transformed::new(shape, rotation, position)?;
        Ok(())
    }

    /// Set the linear (units per second) and angular (radians per second, world axis)
    /// velocities the object has during the next step; both must be finite.
    pub fn set_velocity(&mut self, linear: Vec3, angular: Vec3) -> Result<(), ShapeError> {
        if !linear.is_finite() || !angular.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        self.velocity = linear;
        self.angular_velocity = angular;
        Ok(())
    }

    /// Move the pose by the velocities over `dt` seconds (the pose the step assumed at its
    /// end).
    pub fn advance(&mut self, dt: f32) -> Result<(), ShapeError> {
        let position = self.body.translation() + self.velocity * dt;
        let rotation = Quat::from_scaled_axis(self.angular_velocity * dt) * self.body.rotation();
        self.set_pose(position, rotation)
    }

    /// The shape, in its own frame.
    #[inline]
    pub fn shape(&self) -> &S {
        self.body.shape()
    }

    /// Position at the start of the step.
    #[inline]
    pub fn position(&self) -> Vec3 {
        self.body.translation()
    }

    /// Rotation at the start of the step.
    #[inline]
    pub fn rotation(&self) -> Quat {
        self.body.rotation()
    }

    /// Linear velocity.
    #[inline]
    pub fn velocity(&self) -> Vec3 {
        self.velocity
    }

    /// Angular velocity.
    #[inline]
    pub fn angular_velocity(&self) -> Vec3 {
        self.angular_velocity
    }

    /// A world box containing everything the object covers during a step of `dt` seconds.
    pub fn swept_aabb(&self, dt: f32) -> Aabb {
        let start = if self.angular_velocity == Vec3::ZERO {
            self.body.local_aabb()
        } else {
            Aabb::new(
                self.position() - Vec3::splat(self.reach),
                self.position() + Vec3::splat(self.reach),
            )
        };
        let shift = self.velocity * dt;
        let b = Aabb::new(
            start.min.min(start.min + shift),
            start.max.max(start.max + shift),
        );
        let margin = b.min.abs().max(b.max.abs()).max_element() * 1.0e-6;
        b.padded(margin)
    }

    /// Velocity of the object's material at world point `x`, `elapsed` seconds into the step.
    #[inline]
    pub fn surface_velocity(&self, x: Vec3, elapsed: f32) -> Vec3 {
        let c = self.position() + self.velocity * elapsed;
        self.velocity + self.angular_velocity.cross(x - c)
    }

    /// Where a point attached to the object at `x`, `from` seconds into the step, is `to`
    /// seconds into the step (carried by the object's motion).
    #[inline]
    pub fn carry(&self, x: Vec3, from: f32, to: f32) -> Vec3 {
        let c0 = self.position();
        let (ca, cb) = (c0 + self.velocity * from, c0 + self.velocity * to);
        if self.angular_velocity == Vec3::ZERO {
            return x + (cb - ca);
        }
        cb + Quat::from_scaled_axis(self.angular_velocity * (to - from)) * (x - ca)
    }

    /// The exact test of a probe at `p` moving by `d` over the segment that starts `elapsed`
    /// seconds into the step and lasts `span` seconds: the hit (in the segment's units) and
    /// the relative displacement it was found along (world axes at the segment's start).
    ///
    /// The segment is taken in the object's frame from the particle's exact relative
    /// position at the segment's start to its exact relative position at the end, so a
    /// particle that ends a step outside the object is never reported inside it, and a
    /// translating object is exact; for a rotating one the relative path is this chord of the
    /// true arc (off by at most `|ω|² R span² / 8`).
    pub fn cast(
        &self,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
    ) -> Option<(RayHit, Vec3)> {
        if self.layers & probe.mask == 0 {
            return None;
        }
        let c0 = self.position();
        let end = elapsed + span;
        if self.angular_velocity == Vec3::ZERO {
            let rel = d - self.velocity * span;
            let o = p - self.velocity * elapsed;
            let h = self.body.cast_local_sphere(o, rel, 1.0, probe.radius)?;
            return Some((h, rel));
        }
        // Both ends in the frame-start placement: undo the rotation since the step began.
        let (cs, ce) = (c0 + self.velocity * elapsed, c0 + self.velocity * end);
        let back_s = Quat::from_scaled_axis(self.angular_velocity * -elapsed);
        let back_e = Quat::from_scaled_axis(self.angular_velocity * -end);
        let o = c0 + back_s * (p - cs);
        let o_end = c0 + back_e * (p + d - ce);
        let dir = o_end - o;
        let h = self.body.cast_local_sphere(o, dir, 1.0, probe.radius)?;
        let fwd = back_s.conjugate();
        Some((
            RayHit {
                toi: h.toi,
                normal: fwd * h.normal,
            },
            fwd * dir,
        ))
    }
}

/// An indexed set of kinematic objects (see [`Kinematic`]); `()` is the empty set, which
/// compiles the kinematic code away.
pub trait KinematicSet {
    /// Number of objects.
    fn len(&self) -> usize;

    /// Whether the set is empty.
    #[inline]
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// [`Kinematic::swept_aabb`] of object `k`.
    fn swept_aabb(&self, k: usize, dt: f32) -> Aabb;

    /// [`Kinematic::surface_velocity`] of object `k`.
    fn surface_velocity(&self, k: usize, x: Vec3, elapsed: f32) -> Vec3;

    /// [`Kinematic::carry`] of object `k`.
    fn carry(&self, k: usize, x: Vec3, from: f32, to: f32) -> Vec3;

    /// The response of object `k`.
    fn response(&self, k: usize) -> Response;

    /// Whether object `k` can grow by a particle radius.
    fn supports_radius(&self, k: usize) -> bool;

    /// [`Kinematic::cast`] of object `k` (`None` for an index at or above `len()`).
    fn cast(
        &self,
        k: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
    ) -> Option<(RayHit, Vec3)>;

    /// Test every object ([`Kinematic::cast`]), keeping the earliest hit into a surface in
    /// `best` as object `base + k`. Returns the number of objects tested.
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        base: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32;
}

impl KinematicSet for () {
    #[inline(always)]
    fn len(&self) -> usize {
        0
    }
    #[inline]
    fn swept_aabb(&self, _: usize, _: f32) -> Aabb {
        Aabb::new(Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY))
    }
    #[inline]
    fn surface_velocity(&self, _: usize, _: Vec3, _: f32) -> Vec3 {
        Vec3::ZERO
    }
    #[inline]
    fn carry(&self, _: usize, x: Vec3, _: f32, _: f32) -> Vec3 {
        x
    }
    #[inline]
    fn response(&self, _: usize) -> Response {
        Response::default()
    }
    #[inline]
    fn supports_radius(&self, _: usize) -> bool {
        true
    }
    #[inline(always)]
    fn cast(&self, _: usize, _: Vec3, _: Vec3, _: f32, _: f32, _: Probe) -> Option<(RayHit, Vec3)> {
        None
    }
    #[inline(always)]
    fn sweep(
        &self,
        _: usize,
        _: Vec3,
        _: Vec3,
        _: f32,
        _: f32,
        _: Probe,
        _: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        0
    }
}

impl<S: Shape + Copy> KinematicSet for [Kinematic<S>] {
    #[inline]
    fn len(&self) -> usize {
        <[Kinematic<S>]>::len(self)
    }
    #[inline]
    fn swept_aabb(&self, k: usize, dt: f32) -> Aabb {
        self.get(k)
            .map_or(().swept_aabb(0, dt), |o| o.swept_aabb(dt))
    }
    #[inline]
    fn surface_velocity(&self, k: usize, x: Vec3, elapsed: f32) -> Vec3 {
        self.get(k)
            .map_or(Vec3::ZERO, |o| o.surface_velocity(x, elapsed))
    }
    #[inline]
    fn carry(&self, k: usize, x: Vec3, from: f32, to: f32) -> Vec3 {
        self.get(k).map_or(x, |o| o.carry(x, from, to))
    }
    #[inline]
    fn response(&self, k: usize) -> Response {
        self.get(k).map_or_else(Response::default, |o| o.response)
    }
    #[inline]
    fn supports_radius(&self, k: usize) -> bool {
        self.get(k).is_some_and(|o| o.shape().supports_radius())
    }
    #[inline]
    fn cast(
        &self,
        k: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
    ) -> Option<(RayHit, Vec3)> {
        self.get(k)?.cast(p, d, elapsed, span, probe)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        for (k, o) in self.iter().enumerate() {
            if let Some((h, rel)) = o.cast(p, d, elapsed, span, probe) {
                keep_earliest(best, base + k, h, rel);
            }
        }
        <[Kinematic<S>]>::len(self) as u32
    }
}

impl<S: Shape + Copy, const N: usize> KinematicSet for [Kinematic<S>; N] {
    #[inline]
    fn len(&self) -> usize {
        N
    }
    #[inline]
    fn swept_aabb(&self, k: usize, dt: f32) -> Aabb {
        self.as_slice().swept_aabb(k, dt)
    }
    #[inline]
    fn surface_velocity(&self, k: usize, x: Vec3, elapsed: f32) -> Vec3 {
        self.as_slice().surface_velocity(k, x, elapsed)
    }
    #[inline]
    fn carry(&self, k: usize, x: Vec3, from: f32, to: f32) -> Vec3 {
        self.as_slice().carry(k, x, from, to)
    }
    #[inline]
    fn response(&self, k: usize) -> Response {
        self.as_slice().response(k)
    }
    #[inline]
    fn supports_radius(&self, k: usize) -> bool {
        self.as_slice().supports_radius(k)
    }
    #[inline]
    fn cast(
        &self,
        k: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
    ) -> Option<(RayHit, Vec3)> {
        self.as_slice().cast(k, p, d, elapsed, span, probe)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        self.as_slice()
            .sweep(base, p, d, elapsed, span, probe, best)
    }
}

impl<T: KinematicSet + ?Sized> KinematicSet for &T {
    #[inline]
    fn len(&self) -> usize {
        (**self).len()
    }
    #[inline]
    fn swept_aabb(&self, k: usize, dt: f32) -> Aabb {
        (**self).swept_aabb(k, dt)
    }
    #[inline]
    fn surface_velocity(&self, k: usize, x: Vec3, elapsed: f32) -> Vec3 {
        (**self).surface_velocity(k, x, elapsed)
    }
    #[inline]
    fn carry(&self, k: usize, x: Vec3, from: f32, to: f32) -> Vec3 {
        (**self).carry(k, x, from, to)
    }
    #[inline]
    fn response(&self, k: usize) -> Response {
        (**self).response(k)
    }
    #[inline]
    fn supports_radius(&self, k: usize) -> bool {
        (**self).supports_radius(k)
    }
    #[inline]
    fn cast(
        &self,
        k: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
    ) -> Option<(RayHit, Vec3)> {
        (**self).cast(k, p, d, elapsed, span, probe)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        (**self).sweep(base, p, d, elapsed, span, probe, best)
    }
}

impl<T: KinematicSet + ?Sized> KinematicSet for &mut T {
    #[inline]
    fn len(&self) -> usize {
        (**self).len()
    }
    #[inline]
    fn swept_aabb(&self, k: usize, dt: f32) -> Aabb {
        (**self).swept_aabb(k, dt)
    }
    #[inline]
    fn surface_velocity(&self, k: usize, x: Vec3, elapsed: f32) -> Vec3 {
        (**self).surface_velocity(k, x, elapsed)
    }
    #[inline]
    fn carry(&self, k: usize, x: Vec3, from: f32, to: f32) -> Vec3 {
        (**self).carry(k, x, from, to)
    }
    #[inline]
    fn response(&self, k: usize) -> Response {
        (**self).response(k)
    }
    #[inline]
    fn supports_radius(&self, k: usize) -> bool {
        (**self).supports_radius(k)
    }
    #[inline]
    fn cast(
        &self,
        k: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
    ) -> Option<(RayHit, Vec3)> {
        (**self).cast(k, p, d, elapsed, span, probe)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        p: Vec3,
        d: Vec3,
        elapsed: f32,
        span: f32,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        (**self).sweep(base, p, d, elapsed, span, probe, best)
    }
}
