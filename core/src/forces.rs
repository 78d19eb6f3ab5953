//! Forces applied in the same pass as the collision step.
//!
//! A frame of a particle effect usually changes the velocities (gravity, drag, wind) and then
//! moves and collides the particles: two passes over the particles' memory. A [`Forces`]
//! value handed to [`crate::Pipeline::step_with`] or [`crate::reference::step_with`] is
//! applied to each particle's velocity in the pass that moves it, so a frame reads and writes
//! the particles once.
//!
//! # Bits
//! The result is defined as applying the forces to every particle first,
//! `v[i] = forces.velocity(i, p[i], v[i], dt)` in particle order, and then stepping: the
//! fused step gives exactly those bits (tested), on every path and thread count. A force
//! sees the particle's position and velocity at the start of the step, and its index
//! (`particles.base() + i` for particle `i` of the view stepped, see
//! [`crate::Particles::base`]: the index in the whole buffer when a parallel driver steps
//! sub-views), so that groups of particles can feel different forces. It is applied to every particle, non-finite ones
//! included (a NaN stays a NaN; such particles are then counted `invalid` and not moved).
//!
//! # Cost
//! Measured on the game scene (1,000,000 particles, gravity on the fountain's 10%,
//! `cargo run --release -p pentagrid-scenarios --example frame_ab`), the fused step is not
//! yet faster than a separate forces loop over the fountain's range followed by the step:
//! 10.06, 12.77 and 12.75 against 9.18, 11.53 and 11.42 ns per particle in three runs on one
//! host. The one pass saves a read of the fountain's velocities, but it writes every
//! particle's velocity back from the first pass's lanes; the bits are the same either way.
//!
//! The provided forces use only additions and multiplications, in a fixed order, and no fused
//! multiply-add, like the rest of the core.

use glam::Vec3;

/// A velocity change applied to each particle before its collision step (see the
/// [module docs](self)). Implementations must be deterministic functions of their inputs.
pub trait Forces {
    /// Whether the forces never change a velocity: the step then writes no velocity back.
    const NONE: bool = false;

    /// The velocity of particle `index` (at `position`, moving at `velocity`) after this
    /// step's forces over `dt` seconds.
    fn velocity(&self, index: usize, position: Vec3, velocity: Vec3, dt: f32) -> Vec3;
}

/// No forces.
impl Forces for () {
    const NONE: bool = true;
    #[inline(always)]
    fn velocity(&self, _: usize, _: Vec3, velocity: Vec3, _: f32) -> Vec3 {
        velocity
    }
}

/// A uniform acceleration (units per second squared): `v + g dt`.
///
/// ```
/// use pentagrid::{reference, shape::HalfSpace, Collider, Gravity, NoEvents, Particles, Response, Settings};
/// use glam::Vec3;
/// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
/// let (mut p, mut v) = ([Vec3::new(0.0, 5.0, 0.0)], [Vec3::ZERO]);
/// let g = Gravity(Vec3::new(0.0, -10.0, 0.0));
/// let mut parts = Particles::new(&mut p, &mut v).unwrap();
/// reference::step_with(&ground, &(), &mut parts, 0.1, &Settings::default(), &g, &mut NoEvents).unwrap();
/// assert_eq!(v[0], Vec3::new(0.0, -1.0, 0.0));
/// assert_eq!(p[0], Vec3::new(0.0, 4.9, 0.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gravity(pub Vec3);

impl Forces for Gravity {
    #[inline(always)]
    fn velocity(&self, _: usize, _: Vec3, velocity: Vec3, dt: f32) -> Vec3 {
        velocity + self.0 * dt
    }
}

/// Gravity on the particles whose index is in `range` only (the others keep their velocity):
/// for a buffer holding several effects, one of which falls.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityOn {
    /// The acceleration, units per second squared.
    pub gravity: Vec3,
    /// The indices it applies to.
    pub range: core::ops::Range<usize>,
}

impl Forces for GravityOn {
    #[inline(always)]
    fn velocity(&self, index: usize, _: Vec3, velocity: Vec3, dt: f32) -> Vec3 {
        // `range.contains(&index)` in one comparison (an empty or reversed range holds
        // nothing either way).
        let span = self.range.end.saturating_sub(self.range.start);
        if index.wrapping_sub(self.range.start) < span {
            velocity + self.gravity * dt
        } else {
            velocity
        }
    }
}

/// Any closure `(index, position, velocity, dt) -> velocity`, inlined into the step.
impl<F: Fn(usize, Vec3, Vec3, f32) -> Vec3> Forces for F {
    #[inline(always)]
    fn velocity(&self, index: usize, position: Vec3, velocity: Vec3, dt: f32) -> Vec3 {
        self(index, position, velocity, dt)
    }
}
