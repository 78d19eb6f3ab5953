//! Particles kept as separate arrays (structure of arrays), stepped without a copy.
//!
//! Engines keep particles as often in one array per coordinate (`x`, `y`, `z`, `vx`, `vy`,
//! `vz`) as in arrays of vectors. [`SoaParticles`] borrows such arrays as they are, and
//! [`Pipeline::step_soa_with`] steps them in place, with the bits of
//! [`Pipeline::step_with`] on the same particles as `Vec3` arrays.
//!
//! The layout is also the one a first pass can run in vector instructions: for the grid
//! strategy with no kinematic objects, each chunk of 256 particles goes through three
//! loops over contiguous `f32`s, which the compiler turns into vector code (four or eight
//! lanes at a time):
//!
//! 1. the forces, `d = v dt`, `|d|²` and the position cell, computed in floating point
//!    ([`CellMapper::cell_f32`](crate::grid), the same cell as the array-of-vectors path);
//! 2. the position table read for each particle (a gather, scalar on most targets);
//! 3. the far test `inside & |d|² < near²` and the move `p + d` of every far particle,
//!    written back with a blend.
//!
//! The particles the first pass does not move (the few near an object) are taken one at a
//! time through the same second pass as the array-of-vectors path, each staged in a
//! one-particle view. Every other case (the direct strategy, kinematic objects, a grid too
//! large for an exact `f32` cell index) stages each chunk in arrays of vectors on the stack
//! and steps it as [`Pipeline::step_with`] does: the same bits, for the cost of the copy.
//!
//! The same IEEE operations in the same order as the array-of-vectors path, lane by lane,
//! and no fused multiply-add: the bits do not depend on the layout, the target, or whether
//! the compiler vectorised the loops.

use crate::direction::Spherical;
use crate::events::EventSink;
use crate::forces::Forces;
use crate::kinematic::KinematicSet;
use crate::particles::{self, Particles, Radius};
use crate::pipeline::{Near, OnMiss, Pipeline};
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::StepError;
use glam::Vec3;

/// Particles in the chunks the step works in.
const CHUNK: usize = 256;

/// Mutable views of the particles as separate arrays: positions `x`, `y`, `z` (world units)
/// and velocities `vx`, `vy`, `vz` (units per second), with the group's radius, mask and
/// lifetimes as in [`Particles`]. Index `i` of each array is particle `i`.
///
/// ```
/// use pentagrid::SoaParticles;
/// let (mut x, mut y, mut z) = ([0.0f32; 4], [1.0f32; 4], [2.0f32; 4]);
/// let (mut vx, mut vy, mut vz) = ([0.0f32; 4], [-1.0f32; 4], [0.0f32; 4]);
/// let parts = SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz)?;
/// assert_eq!(parts.len(), 4);
/// let mut short = [0.0f32; 3];
/// assert!(SoaParticles::new(&mut short, &mut y, &mut z, &mut vx, &mut vy, &mut vz).is_err());
/// # Ok::<(), pentagrid::StepError>(())
/// ```
#[derive(Debug)]
pub struct SoaParticles<'a> {
    /// Position, x.
    pub x: &'a mut [f32],
    /// Position, y.
    pub y: &'a mut [f32],
    /// Position, z.
    pub z: &'a mut [f32],
    /// Velocity, x.
    pub vx: &'a mut [f32],
    /// Velocity, y.
    pub vy: &'a mut [f32],
    /// Velocity, z.
    pub vz: &'a mut [f32],
    radius: Radius<'a>,
    mask: u32,
    life: Option<&'a mut [f32]>,
    angles: Option<&'a [Spherical]>,
}

impl<'a> SoaParticles<'a> {
    /// Views of equal length, or [`StepError::LengthMismatch`]. Points (radius 0), mask
    /// `u32::MAX` (every layer), no lifetimes.
    pub fn new(
        x: &'a mut [f32],
        y: &'a mut [f32],
        z: &'a mut [f32],
        vx: &'a mut [f32],
        vy: &'a mut [f32],
        vz: &'a mut [f32],
    ) -> Result<Self, StepError> {
        let n = x.len();
        if [y.len(), z.len(), vx.len(), vy.len(), vz.len()]
            .iter()
            .any(|&l| l != n)
        {
            return Err(StepError::LengthMismatch);
        }
        Ok(SoaParticles {
            x,
            y,
            z,
            vx,
            vy,
            vz,
            radius: Radius::Uniform(0.0),
            mask: u32::MAX,
            life: None,
            angles: None,
        })
    }

    /// Every particle a ball of `radius` (finite, `>= 0`), or [`StepError::InvalidRadius`].
    pub fn with_radius(mut self, radius: f32) -> Result<Self, StepError> {
        self.radius = particles::uniform(radius)?;
        Ok(self)
    }

    /// One radius per particle (each finite and `>= 0`; O(n) check), or
    /// [`StepError::LengthMismatch`] / [`StepError::InvalidRadius`].
    pub fn with_radii(mut self, radii: &'a [f32]) -> Result<Self, StepError> {
        self.radius = particles::per_particle(radii, self.x.len())?;
        Ok(self)
    }

    /// The group collides only with objects whose layers share a bit with `mask`.
    #[must_use]
    pub fn with_mask(mut self, mask: u32) -> Self {
        self.mask = mask;
        self
    }

    /// Remaining lifetimes, one per particle, as [`Particles::with_life`].
    pub fn with_life(mut self, life: &'a mut [f32]) -> Result<Self, StepError> {
        self.life = Some(particles::lifetimes(life, self.x.len())?);
        Ok(self)
    }

    /// Each particle's direction angles, as [`Particles::with_angles`] (the same check, the
    /// same fall-back to the velocity's cell, the same bits), or
    /// [`StepError::LengthMismatch`].
    pub fn with_angles(mut self, angles: &'a [Spherical]) -> Result<Self, StepError> {
        if angles.len() != self.x.len() {
            return Err(StepError::LengthMismatch);
        }
        self.angles = Some(angles);
        Ok(self)
    }

    /// Number of particles.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no particles.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Particle `i`'s position and velocity.
    #[inline(always)]
    fn get(&self, i: usize) -> (Vec3, Vec3) {
        (
            Vec3::new(self.x[i], self.y[i], self.z[i]),
            Vec3::new(self.vx[i], self.vy[i], self.vz[i]),
        )
    }

    /// Set particle `i`'s position and velocity.
    #[inline(always)]
    fn set(&mut self, i: usize, p: Vec3, v: Vec3) {
        (self.x[i], self.y[i], self.z[i]) = (p.x, p.y, p.z);
        (self.vx[i], self.vy[i], self.vz[i]) = (v.x, v.y, v.z);
    }

    /// The radius part of particles `start..end`.
    fn radius_range(&self, start: usize, end: usize) -> Radius<'a> {
        match self.radius {
            Radius::Uniform(r) => Radius::Uniform(r),
            Radius::PerParticle(r) => Radius::PerParticle(r.get(start..end).unwrap_or(&[])),
        }
    }

    /// Check against a pipeline built for `max_radius`, as [`Particles`] are.
    fn check(&self, max_radius: f32) -> Result<(), StepError> {
        let n = self.len();
        let equal = [
            self.y.len(),
            self.z.len(),
            self.vx.len(),
            self.vy.len(),
            self.vz.len(),
        ]
        .iter()
        .all(|&l| l == n);
        if !equal {
            return Err(StepError::LengthMismatch);
        }
        particles::check_group(n, &self.radius, self.life.as_deref(), max_radius)
    }
}

/// Step one particle of `parts` staged in a one-particle view: `run` gets the view (its
/// particle is index 0, named `index` in events) and the particle is written back.
#[inline(always)]
fn with_one(parts: &mut SoaParticles<'_>, i: usize, run: impl FnOnce(&mut Particles<'_>)) {
    let (p, v) = parts.get(i);
    let (mut pos, mut vel) = ([p], [v]);
    {
        let radius = parts.radius_range(i, i + 1);
        let life = match parts.life.as_deref_mut() {
            Some(l) => l.get_mut(i..i + 1),
            None => None,
        };
        let angles = parts.angles.map(|a| a.get(i..i + 1).unwrap_or(&[]));
        let mut one = Particles::staged(&mut pos, &mut vel, radius, parts.mask, life, i)
            .with_staged_angles(angles);
        run(&mut one);
    }
    parts.set(i, pos[0], vel[0]);
}

impl<
        S: Scene,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K: KinematicSet,
    > Pipeline<'_, S, NX, NY, NZ, NU, NV, K>
{
    /// The second pass for listed particle `i`: the nearest-object shortcut on its values,
    /// and only if that does not resolve it, the rest in a one-particle view.
    #[inline(always)]
    fn soa_listed<E: EventSink>(
        &self,
        frame: &crate::pipeline::Frame,
        parts: &mut SoaParticles<'_>,
        i: usize,
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        if i >= parts.len() {
            return;
        }
        let (p, v) = parts.get(i);
        let radius = match parts.radius {
            Radius::Uniform(r) => r,
            Radius::PerParticle(r) => r.get(i).copied().unwrap_or(0.0),
        };
        let probe = crate::scene::Probe {
            radius,
            mask: parts.mask,
        };
        match self.near_shortcut(frame, p, v, probe, stats) {
            Near::Moved(e) => (parts.x[i], parts.y[i], parts.z[i]) = (e.x, e.y, e.z),
            near => with_one(parts, i, |one| {
                self.listed_rest(
                    frame,
                    near,
                    one,
                    0,
                    stats,
                    &mut |_, key| missing(i, key),
                    events,
                );
            }),
        }
    }

    /// [`Pipeline::step`] for particles kept as separate arrays.
    pub fn step_soa(
        &mut self,
        particles: &mut SoaParticles<'_>,
        dt: f32,
    ) -> Result<StepStats, StepError> {
        self.step_soa_with(particles, dt, &(), &mut crate::NoEvents)
    }

    /// [`Pipeline::step_with`] (forces in the same pass, every hit to `events`) for
    /// particles kept as separate arrays, in place: the same bits, events and counts as
    /// `step_with` on the same particles as `Vec3` arrays. See the [module docs](crate::soa)
    /// for how it runs. Errors as [`Pipeline::step`] (then nothing is changed).
    ///
    /// ```
    /// use pentagrid::shape::HalfSpace;
    /// use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Gravity, Grid,
    ///     NoEvents, Pipeline, Response, Settings, SoaParticles};
    /// use glam::Vec3;
    /// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
    ///     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
    /// let mut pipeline = Pipeline::new(grid, &ground, Settings::default(), storage.as_storage()).unwrap();
    /// let (mut x, mut y, mut z) = ([0.0f32, 1.0], [2.0f32, 0.05], [0.0f32; 2]);
    /// let (mut vx, mut vy, mut vz) = ([0.0f32; 2], [0.0f32, -6.0], [0.0f32; 2]);
    /// let mut parts = SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz).unwrap();
    /// let gravity = Gravity(Vec3::new(0.0, -9.81, 0.0));
    /// let stats = pipeline.step_soa_with(&mut parts, 1.0 / 60.0, &gravity, &mut NoEvents).unwrap();
    /// assert_eq!((stats.accounted(), stats.collisions), (2, 1));
    /// assert!(y[1] > 0.0 && vy[1] > 0.0);
    /// ```
    pub fn step_soa_with<F: Forces, E: EventSink>(
        &mut self,
        particles: &mut SoaParticles<'_>,
        dt: f32,
        forces: &F,
        events: &mut E,
    ) -> Result<StepStats, StepError> {
        particles.check(self.settings().max_radius())?;
        let frame = self.begin_frame(dt)?;
        let mut stats = StepStats::default();
        let n = particles.len();
        // Deferred particles (index, cell key), one at most per particle of a chunk.
        let mut missing = crate::pipeline::Deferred::new();
        let vector = self.soa_first_pass_applies();
        let mut start = 0;
        while start < n {
            let end = (start + CHUNK).min(n);
            missing.clear();
            let mut report = |i: usize, key: u32| {
                let _ = missing.push((i as u32, key));
            };
            if vector {
                let mut far = [0u8; CHUNK];
                self.soa_first_pass(&frame, particles, start, end, forces, &mut far);
                let moved = crate::pipeline::for_each_listed(&far[..end - start], |j| {
                    self.soa_listed(
                        &frame,
                        particles,
                        start + j,
                        &mut stats,
                        &mut report,
                        events,
                    );
                });
                stats.particles += moved;
                stats.far += moved;
                for &(i, key) in &missing {
                    self.insert_cell(key, &mut stats);
                    with_one(particles, i as usize, |one| {
                        self.step_one(&frame, one, 0, OnMiss::Exact, &mut stats, events);
                    });
                }
            } else {
                // Staged: the chunk as `Vec3` arrays on the stack, stepped as `step_with`.
                let m = end - start;
                let mut pos = [Vec3::ZERO; CHUNK];
                let mut vel = [Vec3::ZERO; CHUNK];
                for j in 0..m {
                    (pos[j], vel[j]) = particles.get(start + j);
                }
                {
                    let radius = particles.radius_range(start, end);
                    let life = match particles.life.as_deref_mut() {
                        Some(l) => l.get_mut(start..end),
                        None => None,
                    };
                    let mask = particles.mask;
                    let angles = particles.angles.map(|a| a.get(start..end).unwrap_or(&[]));
                    let mut chunk =
                        Particles::staged(&mut pos[..m], &mut vel[..m], radius, mask, life, start)
                            .with_staged_angles(angles);
                    self.step_slice(&frame, &mut chunk, forces, &mut stats, &mut report, events);
                    self.step_deferred(&frame, &missing, &mut chunk, &mut stats, events);
                }
                for j in 0..m {
                    particles.set(start + j, pos[j], vel[j]);
                }
            }
            start = end;
        }
        self.end_frame(&frame, &mut stats);
        Ok(stats)
    }
}
