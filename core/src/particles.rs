//! Caller-owned particle state, as structure-of-arrays slices.
//!
//! A [`Particles`] view always has positions and velocities. A particle *group* (one effect,
//! one emitter) adds what it needs and pays for nothing else:
//!
//! - a radius, uniform ([`Particles::with_radius`]) or per particle ([`Particles::with_radii`]):
//!   the particle is a ball that touches a surface when its centre comes within the radius
//!   (the pipeline must be built for the largest radius, [`crate::Settings::with_max_radius`]);
//! - a collision mask ([`Particles::with_mask`]): the group collides only with objects whose
//!   layers share a bit with it ([`crate::Collider::with_layers`]);
//! - a remaining lifetime per particle, in seconds ([`Particles::with_life`]), which contacts
//!   shorten and kills set to zero ([`crate::Response`]);
//! - each particle's direction as spherical angles in the grid's window frame
//!   ([`Particles::with_angles`]): an effect that perturbs directions in angles anyway hands
//!   them over, and the 5-D cells bin the particle from them, with no trigonometry, after a
//!   check that its velocity is inside the chosen cell's cone (so stale or wrong angles cost
//!   time, never a hit).

use crate::clearance::{Balls, ClearanceKey, FreeBall};
use crate::direction::Spherical;
use crate::StepError;
use glam::Vec3;

/// The radius of every particle of a view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Radius<'a> {
    /// The same radius for every particle (0: points).
    Uniform(f32),
    /// One radius per particle.
    PerParticle(&'a [f32]),
}

/// Mutable views of the particles' positions and velocities (world units, units per second),
/// with the group's optional radius, mask and lifetimes. Index `i` of each slice is particle
/// `i`. A step updates positions, velocities and lifetimes in place; it never adds, removes or
/// reorders particles.
#[derive(Debug)]
pub struct Particles<'a> {
    /// Positions.
    pub position: &'a mut [Vec3],
    /// Velocities.
    pub velocity: &'a mut [Vec3],
    radius: Radius<'a>,
    mask: u32,
    life: Option<&'a mut [f32]>,
    balls: Balls<'a>,
    angles: Option<&'a [Spherical]>,
    base: usize,
}

impl<'a> Particles<'a> {
    /// Views of equal length, or [`StepError::LengthMismatch`]. Points (radius 0), mask
    /// `u32::MAX` (every layer), no lifetimes.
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
        Ok(Particles {
            position,
            velocity,
            radius: Radius::Uniform(0.0),
            mask: u32::MAX,
            life: None,
            balls: Balls::None,
            angles: None,
            base: 0,
        })
    }

    /// [`Particles::new`] over `[f32; 3]` slices (`x, y, z`), cast in place to [`Vec3`]
    /// (`#[repr(C)]`, three `f32`s, the same size and alignment; the cast is checked at
    /// compile time, so it cannot fail): how a caller on another glam version, or on no
    /// glam, passes its particles without a copy. Its own `Vec3` slices become `[f32; 3]`
    /// ones with `bytemuck::must_cast_slice_mut` (its glam's `bytemuck` feature), `mint`'s
    /// `Vector3<f32>` likewise. Needs the `bytemuck` feature. Errors as [`Particles::new`].
    ///
    /// ```
    /// use pentagrid::Particles;
    /// let mut p = vec![[0.0f32, 1.0, 2.0]; 4];
    /// let mut v = vec![[0.0f32, -1.0, 0.0]; 4];
    /// let parts = Particles::from_arrays(&mut p, &mut v)?;
    /// assert_eq!(parts.position[0], glam::Vec3::new(0.0, 1.0, 2.0));
    /// assert!(Particles::from_arrays(&mut p, &mut v[..3]).is_err());
    /// # Ok::<(), pentagrid::StepError>(())
    /// ```
    #[cfg(feature = "bytemuck")]
    pub fn from_arrays(
        position: &'a mut [[f32; 3]],
        velocity: &'a mut [[f32; 3]],
    ) -> Result<Self, StepError> {
        Particles::new(
            bytemuck::must_cast_slice_mut(position),
            bytemuck::must_cast_slice_mut(velocity),
        )
    }

    /// Every particle a ball of `radius` (finite, `>= 0`), or [`StepError::InvalidRadius`].
    pub fn with_radius(mut self, radius: f32) -> Result<Self, StepError> {
        self.radius = uniform(radius)?;
        Ok(self)
    }

    /// One radius per particle (each finite and `>= 0`; O(n) check), or
    /// [`StepError::LengthMismatch`] / [`StepError::InvalidRadius`].
    ///
    /// ```
    /// use pentagrid::Particles;
    /// use glam::Vec3;
    /// let (mut p, mut v) = ([Vec3::ZERO; 2], [Vec3::X; 2]);
    /// assert!(Particles::new(&mut p, &mut v).unwrap().with_radii(&[0.1, 0.2]).is_ok());
    /// let (mut p, mut v) = ([Vec3::ZERO; 2], [Vec3::X; 2]);
    /// assert!(Particles::new(&mut p, &mut v).unwrap().with_radii(&[0.1, -1.0]).is_err());
    /// ```
    pub fn with_radii(mut self, radii: &'a [f32]) -> Result<Self, StepError> {
        self.radius = per_particle(radii, self.position.len())?;
        Ok(self)
    }

    /// The group collides only with objects whose layers share a bit with `mask`.
    #[must_use]
    pub fn with_mask(mut self, mask: u32) -> Self {
        self.mask = mask;
        self
    }

    /// Remaining lifetimes, in seconds, one per particle: a contact with an object whose
    /// response has a lifetime loss shortens it; a kill sets it to 0. The step only writes
    /// them on contact (a particle with life `<= 0` is still stepped: recycling is the
    /// caller's). [`StepError::LengthMismatch`] if the length differs.
    pub fn with_life(mut self, life: &'a mut [f32]) -> Result<Self, StepError> {
        self.life = Some(lifetimes(life, self.position.len())?);
        Ok(self)
    }

    /// Each particle's direction of motion as spherical angles (radians) in the frame of the
    /// pipeline's direction window, as [`crate::Grid::angles`] gives them: the pipeline bins
    /// a particle that reaches the 5-D cells into the direction cell of its angles (two
    /// multiply-subtracts and a conversion to integers) instead of computing them from its
    /// velocity (two `atan2`s and a square root). Read only; keep them with the particles
    /// (an effect that perturbs directions in angles has them anyway). Without angles nothing
    /// changes and nothing is paid. [`StepError::LengthMismatch`] if the length differs.
    ///
    /// The angles are the caller's, so they are not trusted: the cell they name is used only
    /// if the particle's displacement `v dt` lies inside that cell's cone (one dot product in
    /// the window's frame against the cell's axis and the cosine of its half-angle, less a
    /// rounding margin: see [`crate::pipeline`], "Carried angles"); a NaN, infinite, stale or
    /// wrong angle, or one outside the window, falls back to the velocity's own direction
    /// cell, exactly as without angles. The step's bits are those of the same step without
    /// angles in conservative culling, whatever the angles. Read by [`crate::Pipeline::step`],
    /// [`crate::Pipeline::step_with`] and the split API ([`crate::Pipeline::classify`]); a
    /// view that also has [free balls](Particles::with_clearance) has its first pass's
    /// listed particles binned from their velocities.
    ///
    /// ```
    /// use pentagrid::{direction::Spherical, Particles};
    /// use glam::Vec3;
    /// let (mut p, mut v) = ([Vec3::ZERO; 2], [Vec3::Y; 2]);
    /// let angles = [Spherical::default(); 2];
    /// assert!(Particles::new(&mut p, &mut v).unwrap().with_angles(&angles).is_ok());
    /// assert!(Particles::new(&mut p, &mut v).unwrap().with_angles(&angles[..1]).is_err());
    /// ```
    pub fn with_angles(mut self, angles: &'a [Spherical]) -> Result<Self, StepError> {
        if angles.len() != self.position.len() {
            return Err(StepError::LengthMismatch);
        }
        self.angles = Some(angles);
        Ok(self)
    }

    /// The view's carried angles ([`Particles::with_angles`]), if any.
    #[inline]
    #[must_use]
    pub fn angles(&self) -> Option<&'a [Spherical]> {
        self.angles
    }

    /// Particle `i`'s carried angles, if the view has them.
    #[inline(always)]
    pub(crate) fn angle(&self, i: usize) -> Option<Spherical> {
        self.angles.and_then(|a| a.get(i).copied())
    }

    /// A [free ball](crate::clearance) per particle, carried from step to step, and the key
    /// of the tables they were built from (keep both with the particles; start from
    /// [`FreeBall::UNKNOWN`] and [`ClearanceKey::NONE`]). The grid strategy's first pass
    /// moves a particle that stays inside its ball without reading the position table; the
    /// bits are those of the same step without balls. A step by a pipeline of another key
    /// forgets the balls first. [`StepError::LengthMismatch`] if the length differs.
    pub fn with_clearance(
        mut self,
        balls: &'a mut [FreeBall],
        key: &'a mut ClearanceKey,
    ) -> Result<Self, StepError> {
        if balls.len() != self.position.len() {
            return Err(StepError::LengthMismatch);
        }
        self.balls = Balls::Unchecked { balls, key };
        Ok(self)
    }

    /// Tie the view's balls to the pipeline of `key` (forgetting them if another built
    /// them): before the view is split, so that the parts carry them.
    pub(crate) fn check_balls(&mut self, key: ClearanceKey) {
        self.balls.check(key);
    }

    /// Particle `i`'s checked ball, if the view has balls.
    #[inline(always)]
    pub(crate) fn ball_mut(&mut self, i: usize) -> Option<&mut FreeBall> {
        self.balls.checked().and_then(|b| b.get_mut(i))
    }

    /// The view's checked balls, if any, and its positions and velocities.
    #[inline(always)]
    pub(crate) fn with_balls(&mut self) -> (Option<&mut [FreeBall]>, &mut [Vec3], &mut [Vec3]) {
        (
            self.balls.checked(),
            &mut *self.position,
            &mut *self.velocity,
        )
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

    /// The group's radius.
    #[inline]
    #[must_use]
    pub fn radius(&self) -> Radius<'a> {
        self.radius
    }

    /// The radius of particle `i` (0 beyond the end).
    #[inline]
    #[must_use]
    pub fn radius_of(&self, i: usize) -> f32 {
        match self.radius {
            Radius::Uniform(r) => r,
            Radius::PerParticle(r) => r.get(i).copied().unwrap_or(0.0),
        }
    }

    /// The radius every particle of the view has, if it is one for all.
    #[inline]
    pub(crate) fn uniform_radius(&self) -> Option<f32> {
        match self.radius {
            Radius::Uniform(r) => Some(r),
            Radius::PerParticle(_) => None,
        }
    }

    /// The largest radius of the view (O(n) for per-particle radii).
    #[must_use]
    pub fn max_radius(&self) -> f32 {
        match self.radius {
            Radius::Uniform(r) => r,
            Radius::PerParticle(r) => r.iter().copied().fold(0.0, f32::max),
        }
    }

    /// The group's collision mask.
    #[inline]
    #[must_use]
    pub fn mask(&self) -> u32 {
        self.mask
    }

    /// The lifetimes, if the view has them.
    #[inline]
    pub fn life(&mut self) -> Option<&mut [f32]> {
        self.life.as_deref_mut()
    }

    /// Index of this view's first particle in the whole set (0 unless the view came from
    /// [`Particles::split_at_mut`]); hit events name particles by `base + i`.
    #[inline]
    #[must_use]
    pub fn base(&self) -> usize {
        self.base
    }

    /// Two disjoint views, `[0, mid)` and `[mid, len)` (`mid` clamped to the length), for
    /// parallel drivers; the second's [`Particles::base`] is `base + mid`.
    pub fn split_at_mut(&mut self, mid: usize) -> (Particles<'_>, Particles<'_>) {
        self.range_mut(0, usize::MAX).split(mid)
    }

    /// [`Particles::split_at_mut`], consuming the view (so both halves keep its lifetime).
    #[must_use]
    pub fn split(self, mid: usize) -> (Particles<'a>, Particles<'a>) {
        let mid = mid.min(self.len());
        let Particles {
            position,
            velocity,
            radius,
            mask,
            life,
            balls,
            angles,
            base,
        } = self;
        let (pa, pb) = position.split_at_mut(mid);
        let (va, vb) = velocity.split_at_mut(mid);
        let (ra, rb) = match radius {
            Radius::Uniform(r) => (Radius::Uniform(r), Radius::Uniform(r)),
            Radius::PerParticle(r) => {
                let (a, b) = r.split_at(mid.min(r.len()));
                (Radius::PerParticle(a), Radius::PerParticle(b))
            }
        };
        let (la, lb) = match life {
            Some(l) => {
                let (a, b) = l.split_at_mut(mid.min(l.len()));
                (Some(a), Some(b))
            }
            None => (None, None),
        };
        let (ba, bb) = balls.split(mid);
        let (aa, ab) = match angles {
            Some(a) => {
                let (x, y) = a.split_at(mid.min(a.len()));
                (Some(x), Some(y))
            }
            None => (None, None),
        };
        (
            Particles {
                position: pa,
                velocity: va,
                radius: ra,
                mask,
                life: la,
                balls: ba,
                angles: aa,
                base,
            },
            Particles {
                position: pb,
                velocity: vb,
                radius: rb,
                mask,
                life: lb,
                balls: bb,
                angles: ab,
                base: base + mid,
            },
        )
    }

    /// A view of particles `[start, end)` (clamped), with `base` moved accordingly.
    pub fn range_mut(&mut self, start: usize, end: usize) -> Particles<'_> {
        let end = end.min(self.len());
        let start = start.min(end);
        let radius = match self.radius {
            Radius::Uniform(r) => Radius::Uniform(r),
            Radius::PerParticle(r) => Radius::PerParticle(r.get(start..end).unwrap_or(&[])),
        };
        let life = match self.life.as_deref_mut() {
            Some(l) => l.get_mut(start..end),
            None => None,
        };
        Particles {
            position: &mut self.position[start..end],
            velocity: &mut self.velocity[start..end],
            radius,
            mask: self.mask,
            life,
            balls: self.balls.range_mut(start, end),
            angles: self.angles.map(|a| a.get(start..end).unwrap_or(&[])),
            base: self.base + start,
        }
    }

    /// A view over the given parts, naming its particles from `base` (for views staged from
    /// another layout, [`crate::soa`]); lengths are the caller's to keep equal.
    #[inline(always)]
    pub(crate) fn staged(
        position: &'a mut [Vec3],
        velocity: &'a mut [Vec3],
        radius: Radius<'a>,
        mask: u32,
        life: Option<&'a mut [f32]>,
        base: usize,
    ) -> Particles<'a> {
        Particles {
            position,
            velocity,
            radius,
            mask,
            life,
            balls: Balls::None,
            angles: None,
            base,
        }
    }

    /// A staged view ([`Particles::staged`]) with the angles of its particles (the caller
    /// keeps the length equal; a shorter slice reads as no angles for the rest).
    #[inline(always)]
    pub(crate) fn with_staged_angles(mut self, angles: Option<&'a [Spherical]>) -> Self {
        self.angles = angles;
        self
    }

    /// Check the view against a pipeline built for `max_radius`: slices of equal length, every
    /// radius at most `max_radius`
    /// ([`StepError::RadiusAboveMax`] otherwise).
    pub(crate) fn check(&self, max_radius: f32) -> Result<(), StepError> {
        let n = self.position.len();
        if self.velocity.len() != n {
            return Err(StepError::LengthMismatch);
        }
        check_group(n, &self.radius, self.life.as_deref(), max_radius)
    }

    /// Particle `i`'s state and properties, for the exact path.
    #[inline]
    pub(crate) fn body(&mut self, i: usize) -> Option<Body<'_>> {
        let radius = self.radius_of(i);
        let mask = self.mask;
        let index = self.base + i;
        let position = self.position.get_mut(i)?;
        let velocity = self.velocity.get_mut(i)?;
        let life = match self.life.as_deref_mut() {
            Some(l) => l.get_mut(i),
            None => None,
        };
        Some(Body {
            position,
            velocity,
            life,
            probe: crate::scene::Probe { radius, mask },
            index,
        })
    }
}

// The group's checks, whatever the layout of the positions and velocities: [`Particles`] and
// [`crate::SoaParticles`] both build and check their groups with these, so each rule and
// its error variant has one home.

/// A uniform radius: finite and `>= 0`, or [`StepError::InvalidRadius`].
#[inline]
pub(crate) fn uniform(radius: f32) -> Result<Radius<'static>, StepError> {
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(StepError::InvalidRadius);
    }
    Ok(Radius::Uniform(radius))
}

/// One radius for each of `n` particles: [`StepError::LengthMismatch`] for another length,
/// then [`StepError::InvalidRadius`] unless each is finite and `>= 0` (O(n)).
pub(crate) fn per_particle(radii: &[f32], n: usize) -> Result<Radius<'_>, StepError> {
    if radii.len() != n {
        return Err(StepError::LengthMismatch);
    }
    if !radii.iter().all(|r| r.is_finite() && *r >= 0.0) {
        return Err(StepError::InvalidRadius);
    }
    Ok(Radius::PerParticle(radii))
}

/// One lifetime for each of `n` particles, or [`StepError::LengthMismatch`].
#[inline]
pub(crate) fn lifetimes(life: &mut [f32], n: usize) -> Result<&mut [f32], StepError> {
    if life.len() != n {
        return Err(StepError::LengthMismatch);
    }
    Ok(life)
}

/// The step's check of a group of `n` particles against a pipeline built for `max_radius`
/// (after the positions and velocities are found to be `n` long): the lifetimes and
/// per-particle radii `n` long ([`StepError::LengthMismatch`]), then every radius at most
/// `max_radius` ([`StepError::RadiusAboveMax`]; O(n) for per-particle radii).
#[inline]
pub(crate) fn check_group(
    n: usize,
    radius: &Radius<'_>,
    life: Option<&[f32]>,
    max_radius: f32,
) -> Result<(), StepError> {
    if life.is_some_and(|l| l.len() != n) {
        return Err(StepError::LengthMismatch);
    }
    match *radius {
        Radius::Uniform(r) => {
            if !(r <= max_radius) {
                return Err(StepError::RadiusAboveMax);
            }
        }
        Radius::PerParticle(r) => {
            if r.len() != n {
                return Err(StepError::LengthMismatch);
            }
            if !r.iter().all(|x| *x <= max_radius) {
                return Err(StepError::RadiusAboveMax);
            }
        }
    }
    Ok(())
}

/// One particle's mutable state and its collision properties.
pub(crate) struct Body<'b> {
    pub position: &'b mut Vec3,
    pub velocity: &'b mut Vec3,
    pub life: Option<&'b mut f32>,
    pub probe: crate::scene::Probe,
    pub index: usize,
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
