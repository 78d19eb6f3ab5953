//! The paper's experiment, for any scene: every frame, the particles are perturbed and new
//! ones emitted; the kinematic objects are placed for the frame; the state is copied; the
//! accelerated path steps the particles (timed) and the brute-force reference steps the copy
//! (timed), against the same kinematic objects; the particles whose bits differ are the
//! collisions the accelerated path *missed*; the run continues from the accelerated state.
//!
//! Both paths run on the current rayon pool ([`pentagrid_std::parallel`]), so a speed-up compares
//! like with like at any thread count.
//!
//! # Particle groups
//! Each emitter has a [`Group`]: the radius and collision mask of its particles and their
//! lifetime. The particles of emitters with the same radius and mask are kept consecutive
//! (a *block*), and each block is stepped as one [`Particles`] view by both paths, so that
//! they step identical states; with a single block (every emitter alike, as in the paper's
//! scene) the whole population is one view, in emission order. A frame's figures are the
//! sums over the blocks' steps.
//!
//! # Lifetimes
//! When an emitter gives its particles a `life`, every particle has a remaining lifetime
//! ([`Population::life`]; infinite for the particles of emitters without one). At the start
//! of each frame every living particle ages by `dt`; contacts shorten lives and kills end
//! them (the core's [`pentagrid::Response`]). A particle whose life reaches 0 is *dead*: it
//! is never removed (indices stay put), it is stopped (velocity 0, as the core does for a
//! kill) so that it stays where it died, emitters no longer perturb it, and both paths keep
//! stepping it (at rest). Each frame's report counts the particles that ran out of time that
//! frame and all the dead ones ([`crate::report::Lifetimes`]); the lifetimes are compared
//! between the two paths along with positions and velocities.

use crate::report::{FrameReport, Lifetimes};
use glam::Vec3;
use pentagrid::direction::Spherical;
use pentagrid::scene::Scene;
use pentagrid::Settings;
use pentagrid::{KinematicSet, Particles, Pipeline, StepError, StepStats};
use pentagrid_scenarios::scenario::Plume;
use pentagrid_std::parallel::{
    reference_step_with_kinematic, ParallelStepper, PhaseTimes, StepMode,
};
use std::time::Instant;

/// The particles an emitter makes: their radius, collision mask and lifetime.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Group {
    /// Radius of every particle (0: points).
    pub radius: f32,
    /// Layers the particles collide with.
    pub mask: u32,
    /// Seconds each particle lives (`None`: for ever).
    pub life: Option<f32>,
}

impl Default for Group {
    /// Points that collide with every layer and never die of age.
    fn default() -> Self {
        Group {
            radius: 0.0,
            mask: u32::MAX,
            life: None,
        }
    }
}

/// Consecutive particles stepped as one view: same radius and mask.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    radius: f32,
    mask: u32,
    start: usize,
    len: usize,
}

/// The particles of a run and the emitters that make and perturb them.
///
/// Particles are never removed. Each emitter perturbs only the particles it emitted (in
/// particle order) and then emits its new ones; emitters take turns in their order. New
/// particles join the end of their group's block (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct Population {
    /// Positions.
    pub position: Vec<Vec3>,
    /// Velocities.
    pub velocity: Vec<Vec3>,
    /// Remaining lifetimes, seconds, when some emitter has a life (empty otherwise).
    pub life: Vec<f32>,
    emitters: Vec<Plume>,
    groups: Vec<Group>,
    /// The blocks, in memory order; together they cover every particle.
    blocks: Vec<Block>,
    /// Each emitter's block.
    emitter_block: Vec<usize>,
    /// Runs of consecutive particles emitted by one emitter: `(start, len, emitter)`,
    /// ascending.
    runs: Vec<(usize, usize, usize)>,
    track_life: bool,
    scratch: (Vec<Vec3>, Vec<Vec3>),
    /// Each particle's direction angles as its emitter last set them, when the population
    /// carries them ([`Population::with_carried_angles`]; empty otherwise).
    angles: Vec<Spherical>,
    carry_angles: bool,
}

impl Population {
    /// No particles yet, and these emitters, every one with the default [`Group`].
    #[must_use]
    pub fn new(emitters: Vec<Plume>) -> Population {
        Population::with_groups(emitters, &[])
    }

    /// No particles yet, and these emitters with their groups (`groups[i]` for emitter `i`;
    /// the default [`Group`] for emitters beyond the slice).
    #[must_use]
    pub fn with_groups(emitters: Vec<Plume>, groups: &[Group]) -> Population {
        let groups: Vec<Group> = (0..emitters.len())
            .map(|i| groups.get(i).copied().unwrap_or_default())
            .collect();
        let mut blocks: Vec<Block> = Vec::new();
        let mut emitter_block = Vec::with_capacity(groups.len());
        for g in &groups {
            let same = |b: &Block| b.radius.to_bits() == g.radius.to_bits() && b.mask == g.mask;
            let k = match blocks.iter().position(same) {
                Some(k) => k,
                None => {
                    blocks.push(Block {
                        radius: g.radius,
                        mask: g.mask,
                        start: 0,
                        len: 0,
                    });
                    blocks.len() - 1
                }
            };
            emitter_block.push(k);
        }
        if blocks.is_empty() {
            blocks.push(Block {
                radius: 0.0,
                mask: u32::MAX,
                start: 0,
                len: 0,
            });
        }
        let track_life = groups.iter().any(|g| g.life.is_some());
        Population {
            position: Vec::new(),
            velocity: Vec::new(),
            life: Vec::new(),
            emitters,
            groups,
            blocks,
            emitter_block,
            runs: Vec::new(),
            track_life,
            scratch: (Vec::new(), Vec::new()),
            angles: Vec::new(),
            carry_angles: false,
        }
    }

    /// The population with each particle's direction angles kept as its emitter perturbs
    /// and emits it ([`Plume::perturb_carrying`], [`Plume::emit_carrying`]) and handed to
    /// the step ([`Particles::with_angles`]): the 5-D cells then bin from them. Angles in
    /// each emitter's frame, which should be the grid window's (the paper's plume and grid
    /// share theirs); angles made stale by a bounce or in another frame cost time, never a
    /// hit. The particles are those of the same population without angles, bit for bit.
    #[must_use]
    pub fn with_carried_angles(mut self) -> Population {
        self.carry_angles = true;
        self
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

    /// The emitters' groups.
    #[must_use]
    pub fn groups(&self) -> &[Group] {
        &self.groups
    }

    /// Whether the particles have lifetimes ([`Population::life`]).
    #[must_use]
    pub fn tracks_life(&self) -> bool {
        self.track_life
    }

    /// Age every living particle by `dt` seconds; a particle whose life runs out is
    /// stopped (see the [module docs](self)). Returns how many ran out. Does nothing
    /// without lifetimes.
    pub fn age(&mut self, dt: f32) -> u64 {
        if !self.track_life {
            return 0;
        }
        let mut expired = 0;
        for (l, v) in self.life.iter_mut().zip(self.velocity.iter_mut()) {
            if *l > 0.0 {
                *l -= dt;
                if *l <= 0.0 {
                    *l = 0.0;
                    *v = Vec3::ZERO;
                    expired += 1;
                }
            }
        }
        expired
    }

    /// Particles whose life has reached 0 (0 without lifetimes).
    #[must_use]
    pub fn dead(&self) -> u64 {
        self.life.iter().filter(|l| **l <= 0.0).count() as u64
    }

    /// One frame's emission: every emitter perturbs its particles' directions, then every
    /// emitter appends its new particles to its block. With one emitter this is exactly
    /// `plume.perturb(&mut velocity); plume.emit(&mut position, &mut velocity)`.
    pub fn advance(&mut self) {
        for &(start, len, e) in &self.runs {
            let velocity = &mut self.velocity[start..start + len];
            if self.carry_angles {
                self.emitters[e].perturb_carrying(velocity, &mut self.angles[start..start + len]);
            } else {
                self.emitters[e].perturb(velocity);
            }
        }
        for e in 0..self.emitters.len() {
            let b = self.emitter_block[e];
            let at = self.blocks[b].start + self.blocks[b].len;
            let len = if at == self.position.len() {
                if self.carry_angles {
                    self.emitters[e].emit_carrying(
                        &mut self.position,
                        &mut self.velocity,
                        &mut self.angles,
                    );
                } else {
                    self.emitters[e].emit(&mut self.position, &mut self.velocity);
                }
                self.position.len() - at
            } else {
                let (mut p, mut v) = std::mem::take(&mut self.scratch);
                p.clear();
                v.clear();
                if self.carry_angles {
                    let mut a = Vec::new();
                    self.emitters[e].emit_carrying(&mut p, &mut v, &mut a);
                    self.angles.splice(at..at, a);
                } else {
                    self.emitters[e].emit(&mut p, &mut v);
                }
                let n = p.len();
                self.position.splice(at..at, p.drain(..));
                self.velocity.splice(at..at, v.drain(..));
                self.scratch = (p, v);
                n
            };
            if len == 0 {
                continue;
            }
            if self.track_life {
                let life = self.groups[e].life.unwrap_or(f32::INFINITY);
                self.life.splice(at..at, std::iter::repeat_n(life, len));
            }
            self.blocks[b].len += len;
            for later in &mut self.blocks[b + 1..] {
                later.start += len;
            }
            let k = self.runs.partition_point(|r| r.0 < at);
            for r in &mut self.runs[k..] {
                r.0 += len;
            }
            match k.checked_sub(1).and_then(|j| self.runs.get_mut(j)) {
                Some((s, l, last)) if *last == e && *s + *l == at => *l += len,
                _ => self.runs.insert(k, (at, len, e)),
            }
        }
    }

    /// The population as one view per block, in memory order (the lifetimes included when
    /// it has them).
    pub fn views(&mut self) -> Result<Vec<Particles<'_>>, StepError> {
        let life = if self.track_life {
            Some(&mut self.life[..])
        } else {
            None
        };
        let angles = self.carry_angles.then_some(&self.angles[..]);
        views(
            &self.blocks,
            &mut self.position,
            &mut self.velocity,
            life,
            angles,
        )
    }
}

/// `position`, `velocity` (and `life`) as one view per block.
fn views<'p>(
    blocks: &[Block],
    position: &'p mut [Vec3],
    velocity: &'p mut [Vec3],
    life: Option<&'p mut [f32]>,
    angles: Option<&'p [Spherical]>,
) -> Result<Vec<Particles<'p>>, StepError> {
    let mut rest = Particles::new(position, velocity)?;
    if let Some(l) = life {
        rest = rest.with_life(l)?;
    }
    if let Some(a) = angles {
        rest = rest.with_angles(a)?;
    }
    let mut out = Vec::with_capacity(blocks.len());
    for b in blocks {
        let (head, tail) = rest.split(b.len);
        rest = tail;
        if b.len > 0 {
            out.push(head.with_radius(b.radius)?.with_mask(b.mask));
        }
    }
    Ok(out)
}

/// Why [`run`] stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// A step refused its input.
    Step(StepError),
    /// Placing the kinematic objects failed.
    Motion(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Step(e) => e.fmt(f),
            RunError::Motion(m) => write!(f, "cannot move a kinematic object: {m}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<StepError> for RunError {
    fn from(e: StepError) -> RunError {
        RunError::Step(e)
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
/// split into passes as `mode` says. Before each frame `n` (from 1) is stepped,
/// `place(objects, n)` places the pipeline's kinematic objects (pass `|_, _| Ok(())` when
/// there are none); `observe` sees each frame as it ends. Returns one report per frame.
///
/// Errors: [`StepError::InvalidDt`] (before anything runs), a step's refusal of the
/// particles (a radius the pipeline was not built for), or `place`'s error.
pub fn run<
    S,
    K,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV, K>,
    population: &mut Population,
    frames: usize,
    dt: f32,
    mode: StepMode,
    mut place: impl FnMut(&mut K, usize) -> Result<(), String>,
    mut observe: impl FnMut(FrameView<'_>),
) -> Result<Vec<FrameReport>, RunError>
where
    S: Scene + Sync,
    K: KinematicSet + Sync,
{
    if !(dt.is_finite() && dt > 0.0) {
        return Err(StepError::InvalidDt.into());
    }
    let max_bounces = pipeline.settings().max_bounces();
    let mut stepper = ParallelStepper::new().with_mode(mode);
    let mut reports = Vec::with_capacity(frames);
    let (mut ref_pos, mut ref_vel, mut ref_life) = (Vec::new(), Vec::new(), Vec::new());
    let mut missed = Vec::new();
    let mut collided = Vec::new();
    for frame in 1..=frames {
        let expired = population.age(dt);
        population.advance();
        place(pipeline.kinematic_mut(), frame).map_err(RunError::Motion)?;
        ref_pos.clone_from(&population.position);
        ref_vel.clone_from(&population.velocity);
        ref_life.clone_from(&population.life);
        let track = population.track_life;
        let blocks = population.blocks.clone();

        let (mut stats, mut phases, mut total_ms) =
            (StepStats::default(), PhaseTimes::default(), 0.0);
        collided.clear();
        for mut view in population.views()? {
            let step = stepper.step(pipeline, &mut view, dt)?;
            stats.merge(&step.stats);
            phases = add_phases(phases, step.phases);
            total_ms += step.total_ms;
            collided.extend(stepper.collided());
        }

        let t = Instant::now();
        let mut reference_collisions = 0;
        let life = track.then_some(&mut ref_life[..]);
        for mut view in views(&blocks, &mut ref_pos, &mut ref_vel, life, None)? {
            let s = reference_step_with_kinematic(
                pipeline.scene(),
                pipeline.kinematic(),
                &mut view,
                dt,
                &Settings::default().with_max_bounces(max_bounces),
            )?;
            reference_collisions += s.collisions;
        }
        let time_brute_ms = t.elapsed().as_secs_f64() * 1.0e3;

        let Population {
            position,
            velocity,
            life,
            ..
        } = &*population;
        missed.clear();
        missed.extend((0..position.len()).filter(|&i| {
            bits(position[i]) != bits(ref_pos[i])
                || bits(velocity[i]) != bits(ref_vel[i])
                || (track && life[i].to_bits() != ref_life[i].to_bits())
        }));

        let mut report = FrameReport::new(
            frame,
            stats,
            missed.len() as u64,
            total_ms,
            time_brute_ms,
            phases,
            reference_collisions,
        );
        if track {
            report.lifetimes = Some(Lifetimes {
                expired,
                dead: population.dead(),
            });
        }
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

/// The sum of two steps' phase times.
fn add_phases(a: PhaseTimes, b: PhaseTimes) -> PhaseTimes {
    let add = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => Some(x + y),
        (x, y) => x.or(y),
    };
    PhaseTimes {
        classify_ms: a.classify_ms + b.classify_ms,
        cones_ms: a.cones_ms + b.cones_ms,
        exact_ms: add(a.exact_ms, b.exact_ms),
        fallback_ms: add(a.fallback_ms, b.fallback_ms),
    }
}

/// The bits of a vector, so that every difference counts (signed zeros, NaN payloads).
#[inline]
fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}
