//! The paper's experiment, for any scene: every frame, the particles are perturbed and new
//! ones emitted; the state is copied; the accelerated path steps the particles (timed) and
//! the brute-force reference steps the copy (timed); the particles whose bits differ are the
//! collisions the accelerated path *missed*; the run continues from the accelerated state.
//!
//! Both paths run on the current rayon pool ([`crate::parallel`]), so a speed-up compares
//! like with like at any thread count.

use crate::parallel::{reference_step, ParallelStepper, StepMode};
use crate::report::FrameReport;
use crate::scenario::Plume;
use glam::Vec3;
use pentagrid::scene::Scene;
use pentagrid::{Particles, Pipeline, StepError};
use std::time::Instant;

/// The particles of a run and the emitters that make and perturb them.
///
/// Particles are never removed. Each emitter perturbs only the particles it emitted (in
/// particle order) and then emits its new ones; emitters take turns in their order.
#[derive(Debug, Clone)]
pub struct Population {
    /// Positions.
    pub position: Vec<Vec3>,
    /// Velocities.
    pub velocity: Vec<Vec3>,
    emitters: Vec<Plume>,
    /// Runs of consecutive particles emitted by one emitter: `(start, len, emitter)`.
    runs: Vec<(usize, usize, usize)>,
}

impl Population {
    /// No particles yet, and these emitters.
    #[must_use]
    pub fn new(emitters: Vec<Plume>) -> Population {
        Population {
            position: Vec::new(),
            velocity: Vec::new(),
            emitters,
            runs: Vec::new(),
        }
    }

    /// Number of particles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// The emitters.
    #[must_use]
    pub fn emitters(&self) -> &[Plume] {
        &self.emitters
    }

    /// One frame's emission: every emitter perturbs its particles' directions, then every
    /// emitter appends its new particles. With one emitter this is exactly
    /// `plume.perturb(&mut velocity); plume.emit(&mut position, &mut velocity)`.
    pub fn advance(&mut self) {
        for &(start, len, e) in &self.runs {
            self.emitters[e].perturb(&mut self.velocity[start..start + len]);
        }
        for (e, emitter) in self.emitters.iter_mut().enumerate() {
            let start = self.position.len();
            emitter.emit(&mut self.position, &mut self.velocity);
            let len = self.position.len() - start;
            match self.runs.last_mut() {
                Some((s, l, last)) if *last == e && *s + *l == start => *l += len,
                _ if len > 0 => self.runs.push((start, len, e)),
                _ => {}
            }
        }
    }
}

/// What [`run`] shows its observer after each frame.
#[derive(Debug)]
pub struct FrameView<'a> {
    /// The frame's figures.
    pub report: &'a FrameReport,
    /// Positions after the accelerated step.
    pub position: &'a [Vec3],
    /// Particles the accelerated path counted as colliding this frame (ascending).
    pub collided: &'a [usize],
    /// Particles whose bits differ from the reference's this frame (ascending).
    pub missed: &'a [usize],
}

/// Run `frames` frames of the experiment on the current rayon pool, the accelerated path
/// split into passes as `mode` says; `observe` sees each frame as it ends. Returns one
/// report per frame.
///
/// Errors: [`StepError::InvalidDt`] (before anything runs).
pub fn run<S, const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    population: &mut Population,
    frames: usize,
    dt: f32,
    mode: StepMode,
    mut observe: impl FnMut(FrameView<'_>),
) -> Result<Vec<FrameReport>, StepError>
where
    S: Scene + Sync,
{
    if !(dt.is_finite() && dt > 0.0) {
        return Err(StepError::InvalidDt);
    }
    let max_bounces = pipeline.settings().max_bounces();
    let mut stepper = ParallelStepper::new().with_mode(mode);
    let mut reports = Vec::with_capacity(frames);
    let (mut ref_pos, mut ref_vel) = (Vec::new(), Vec::new());
    let mut missed = Vec::new();
    for frame in 1..=frames {
        population.advance();
        ref_pos.clone_from(&population.position);
        ref_vel.clone_from(&population.velocity);

        let Population {
            position, velocity, ..
        } = population;
        let step = stepper.step(pipeline, &mut Particles::new(position, velocity)?, dt)?;

        let t = Instant::now();
        let reference = reference_step(
            pipeline.scene(),
            &mut Particles::new(&mut ref_pos, &mut ref_vel)?,
            dt,
            max_bounces,
        )?;
        let time_brute_ms = t.elapsed().as_secs_f64() * 1.0e3;

        missed.clear();
        missed.extend((0..position.len()).filter(|&i| {
            bits(position[i]) != bits(ref_pos[i]) || bits(velocity[i]) != bits(ref_vel[i])
        }));
        let collided = stepper.collided();

        let report = FrameReport::new(
            frame,
            step.stats,
            missed.len() as u64,
            step.total_ms,
            time_brute_ms,
            step.phases,
            reference.collisions,
        );
        observe(FrameView {
            report: &report,
            position,
            collided: &collided,
            missed: &missed,
        });
        reports.push(report);
    }
    Ok(reports)
}

/// The bits of a vector, so that every difference counts (signed zeros, NaN payloads).
#[inline]
fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}
