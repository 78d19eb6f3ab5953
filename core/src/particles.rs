//! Caller-owned particle state, as structure-of-arrays slices.

use crate::StepError;
use glam::Vec3;

/// Mutable views of the particles' positions and velocities (world units, units per second).
/// Index `i` of each slice is particle `i`. A step updates both in place; it never adds,
/// removes or reorders particles.
#[derive(Debug)]
pub struct Particles<'a> {
    /// Positions.
    pub position: &'a mut [Vec3],
    /// Velocities.
    pub velocity: &'a mut [Vec3],
}

impl<'a> Particles<'a> {
    /// Views of equal length, or [`StepError::LengthMismatch`].
    ///
    /// ```
    /// use pentagrid::Particles;
    /// use glam::Vec3;
    /// let (mut p, mut v) = ([Vec3::ZERO; 4], [Vec3::X; 4]);
    /// assert!(Particles::new(&mut p, &mut v).is_ok());
    /// let mut short = [Vec3::X; 3];
    /// assert!(Particles::new(&mut p, &mut short).is_err());
    /// ```
    pub fn new(position: &'a mut [Vec3], velocity: &'a mut [Vec3]) -> Result<Self, StepError> {
        if position.len() != velocity.len() {
            return Err(StepError::LengthMismatch);
        }
        Ok(Particles { position, velocity })
    }

    /// Number of particles.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.position.len().min(self.velocity.len())
    }

    /// Whether there are no particles.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The bare Euler step `p += v dt` of every particle: the floor any collision step is
/// measured against.
pub fn integrate(particles: &mut Particles<'_>, dt: f32) -> Result<(), StepError> {
    crate::pipeline::check_dt(dt)?;
    if particles.position.len() != particles.velocity.len() {
        return Err(StepError::LengthMismatch);
    }
    for (p, v) in particles.position.iter_mut().zip(particles.velocity.iter()) {
        *p += *v * dt;
    }
    Ok(())
}
