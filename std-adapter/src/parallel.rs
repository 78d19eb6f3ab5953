//! A rayon-parallel step with the same bits and the same statistics as the core's
//! single-threaded [`Pipeline::step`], whatever the thread count.
//!
//! # How
//! The only part of a step that changes the pipeline is [`Pipeline::insert_cell`] (computing
//! a newly occupied 5-D cell's cone), and which cells get an entry when the table fills up
//! depends on the order of the insertions. Everything else takes `&self`, so any number of
//! threads may run it on disjoint particles. [`ParallelStepper`] reproduces the
//! single-threaded order of insertions exactly:
//!
//! 1. **classify** (parallel, chunks of particles): every particle is binned and culled;
//!    a particle whose cell has no entry yet is left untouched and queued in its chunk, with
//!    the cell's key, in particle order. In [`StepMode::Fused`] (the default) this pass also
//!    runs the exact tests and responses ([`Pipeline::step_slice`], the core's fast
//!    path); in [`StepMode::Phased`] it only queues them ([`Pipeline::classify`]).
//! 2. **cones** (sequential): the queued keys are inserted chunk by chunk, so in particle
//!    order: the order in which [`Pipeline::step`] meets them. A key already inserted is a
//!    no-op, as it is there.
//! 3. **deferred** (parallel): the queued particles are stepped again with
//!    [`OnMiss::Exact`]. A deferred particle's cell is in the table now exactly when the
//!    single-threaded step found it there (a cell that failed to fit stays out: the table
//!    never shrinks), so it gets the same category.
//! 4. **exact** and 5. **fallbacks** ([`StepMode::Phased`] only, parallel):
//!    [`Pipeline::finish`] for the queued candidates, then for the particles tested against
//!    every object. Each particle's result depends only on its own state and its cell's
//!    entry, and entries never move, so the order does not matter.
//!
//! Every counter of [`StepStats`] is a sum over particles (the per-frame occupancy mark is
//! an atomic swap, so each occupied cell is counted once), and the per-chunk statistics are
//! merged with [`StepStats::merge`]: the totals are the single-threaded ones exactly.
//!
//! The stepper runs in the current rayon pool: wrap calls in [`rayon::ThreadPool::install`]
//! to choose the thread count.

use pentagrid::events::{EventSink, HitEvent, NoEvents};
use pentagrid::forces::Forces;
use pentagrid::scene::Scene;
use pentagrid::{
    reference, Class, ExactWork, Fate, KinematicSet, OnMiss, Particles, Pipeline, Settings,
    StepError, StepStats,
};
use rayon::prelude::*;
use std::time::Instant;

/// Particles per work unit unless [`ParallelStepper::with_chunk_size`] says otherwise.
pub const DEFAULT_CHUNK: usize = 4096;

/// How a step is split into passes (the results are the same bits either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum StepMode {
    /// The exact tests run inside the classify pass, as in the core's own step: fastest;
    /// their time is part of [`PhaseTimes::classify_ms`].
    #[default]
    Fused,
    /// The exact tests are queued and run in passes of their own, so that
    /// [`PhaseTimes::exact_ms`] and [`PhaseTimes::fallback_ms`] are measured (the queues cost
    /// a little).
    Phased,
}

/// Wall-clock time of each phase of one step, in milliseconds (see the
/// [module docs](self) for the phases).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PhaseTimes {
    /// Binning and culling: the classify pass and the deferred particles' pass (position
    /// cell, near test, direction cell, cell lookup, cone threshold). In
    /// [`StepMode::Fused`] it includes the exact tests and responses too.
    pub classify_ms: f64,
    /// Cone queries: computing the entries of newly occupied cells ([`Pipeline::insert_cell`]).
    pub cones_ms: f64,
    /// Exact tests and response of the candidates the position table or the cells' cones
    /// let through ([`StepMode::Phased`] only).
    pub exact_ms: Option<f64>,
    /// Exact tests and response against every object: particles outside the bounds or the
    /// direction window, in cells that did not fit the table, or whose cell's list did not
    /// fit the pool ([`StepMode::Phased`] only).
    pub fallback_ms: Option<f64>,
}

impl PhaseTimes {
    /// Sum of the phases.
    #[must_use]
    pub fn total_ms(&self) -> f64 {
        self.classify_ms
            + self.cones_ms
            + self.exact_ms.unwrap_or(0.0)
            + self.fallback_ms.unwrap_or(0.0)
    }
}

/// What one parallel step did: the core's counters and the phases' times.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// The counters, identical to [`Pipeline::step`]'s.
    pub stats: StepStats,
    /// Time of each phase.
    pub phases: PhaseTimes,
    /// Wall-clock time of the whole step, milliseconds.
    pub total_ms: f64,
}

/// Per-chunk queues, kept between steps so that a step allocates only when a queue grows.
#[derive(Debug, Default)]
struct Chunk {
    /// `(index in chunk, cell key)` of the particles whose cell had no entry.
    missing: Vec<(u32, u32)>,
    /// Candidates to finish through their cell's object list ([`StepMode::Phased`]).
    exact: Vec<(u32, ExactWork)>,
    /// Particles to finish against every object ([`StepMode::Phased`]).
    fallback: Vec<(u32, ExactWork)>,
    /// Particles that hit something this step (global index), unsorted.
    collided: Vec<u32>,
    /// The chunk's events this step, in arrival order ([`ParallelStepper::step_with`]
    /// only).
    events: Vec<HitEvent>,
    stats: StepStats,
}

impl Chunk {
    fn clear(&mut self) {
        self.missing.clear();
        self.exact.clear();
        self.fallback.clear();
        self.collided.clear();
        self.events.clear();
        self.stats = StepStats::default();
    }
}

/// Records the particles that hit something (their first hit of the step; a trigger entry
/// is not a hit). A particle's events arrive together, so the last one recorded tells
/// whether it is already in.
/// With `keep`, every event is also kept in `events`.
struct FirstHits<'a> {
    collided: &'a mut Vec<u32>,
    events: &'a mut Vec<HitEvent>,
    keep: bool,
}

impl EventSink for FirstHits<'_> {
    #[inline]
    fn hit(&mut self, event: HitEvent) {
        if event.fate != Fate::Passed && self.collided.last() != Some(&event.particle) {
            self.collided.push(event.particle);
        }
        if self.keep {
            self.events.push(event);
        }
    }
}

/// Steps a [`Pipeline`] on the current rayon pool, with the bits and the counters of
/// [`Pipeline::step`] (see the [module docs](self)).
///
/// ```
/// use glam::Vec3;
/// use pentagrid::{Conversion, PaperStorage, Particles, Pipeline, Settings};
/// use pentagrid_std::parallel::ParallelStepper;
/// use pentagrid_scenarios::scenario::paper;
///
/// let scene = paper::scene();
/// let mut storage = Box::new(PaperStorage::new());
/// let mut pipeline = Pipeline::new(
///     paper::grid(Conversion::Precise), &scene, Settings::default(), storage.as_storage())?;
/// let mut pos = vec![Vec3::new(5.0, 1.0, 5.0), Vec3::new(0.0, 4.0, 0.0)];
/// let mut vel = vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 10.0, 0.0)];
/// let mut stepper = ParallelStepper::new();
/// let report = stepper.step(&mut pipeline, &mut Particles::new(&mut pos, &mut vel)?, 0.1)?;
/// assert_eq!(report.stats.collisions, 1);
/// assert_eq!(stepper.collided(), vec![1]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct ParallelStepper {
    chunk: usize,
    mode: StepMode,
    chunks: Vec<Chunk>,
    used: usize,
}

impl Default for ParallelStepper {
    fn default() -> Self {
        ParallelStepper::new()
    }
}

impl ParallelStepper {
    /// A [`StepMode::Fused`] stepper with [`DEFAULT_CHUNK`] particles per work unit.
    #[must_use]
    pub fn new() -> ParallelStepper {
        ParallelStepper::with_chunk_size(DEFAULT_CHUNK)
    }

    /// A [`StepMode::Fused`] stepper with `chunk` particles per work unit (at least 1). The
    /// results do not depend on it; only the speed does.
    #[must_use]
    pub fn with_chunk_size(chunk: usize) -> ParallelStepper {
        ParallelStepper {
            chunk: chunk.max(1),
            mode: StepMode::Fused,
            chunks: Vec::new(),
            used: 0,
        }
    }

    /// The same stepper in `mode`.
    #[must_use]
    pub fn with_mode(mut self, mode: StepMode) -> ParallelStepper {
        self.mode = mode;
        self
    }

    /// Particles per work unit.
    #[must_use]
    pub fn chunk_size(&self) -> usize {
        self.chunk
    }

    /// How steps are split into passes.
    #[must_use]
    pub fn mode(&self) -> StepMode {
        self.mode
    }

    /// Advance every particle by `dt`, as [`Pipeline::step`] would, on the current rayon
    /// pool.
    ///
    /// Errors (nothing is changed): [`StepError::InvalidDt`], and
    /// [`StepError::LengthMismatch`] if the two slices differ in length.
    pub fn step<
        S,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K,
    >(
        &mut self,
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV, K>,
        particles: &mut Particles<'_>,
        dt: f32,
    ) -> Result<StepReport, StepError>
    where
        S: Scene + Sync,
        K: KinematicSet + Sync,
    {
        self.step_with(pipeline, particles, dt, &(), &mut NoEvents)
    }

    /// A whole frame, as [`Pipeline::step_with`] would: `forces` applied to each particle's
    /// velocity in the pass that moves it ([`pentagrid::forces`]; `&()` for none), with the
    /// bits of applying them first and then stepping, whatever the thread count; and every
    /// event of the step (hits and trigger entries) reported to `events` once the step is
    /// done, **in key order** (particle, then [`HitEvent::bounce`]): the events
    /// [`Pipeline::step_with`] reports, as a sequence that does not depend on the thread
    /// count or the chunk size (the core's own step reports them in nearly that order; a
    /// particle whose cell was first needed comes at the end of its run). Each chunk's events
    /// are kept in a buffer of the stepper (kept between steps), sorted by key, and handed on
    /// chunk by chunk; with [`NoEvents`] none is kept.
    ///
    /// Errors (nothing is changed, forces included, no event reported): as
    /// [`ParallelStepper::step`].
    pub fn step_with<
        S,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K,
        G,
        E,
    >(
        &mut self,
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV, K>,
        particles: &mut Particles<'_>,
        dt: f32,
        forces: &G,
        events: &mut E,
    ) -> Result<StepReport, StepError>
    where
        S: Scene + Sync,
        K: KinematicSet + Sync,
        G: Forces + Sync,
        E: EventSink,
    {
        let report = self.run(pipeline, particles, dt, forces, !E::NONE)?;
        if E::NONE {
            return Ok(report);
        }
        for c in &mut self.chunks[..self.used] {
            c.events.sort_unstable_by_key(HitEvent::key);
            for &e in &c.events {
                events.hit(e);
            }
        }
        Ok(report)
    }

    /// The step of [`ParallelStepper::step_with`], keeping each chunk's events if
    /// `keep`.
    fn run<
        S,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K,
        G,
    >(
        &mut self,
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV, K>,
        particles: &mut Particles<'_>,
        dt: f32,
        forces: &G,
        keep: bool,
    ) -> Result<StepReport, StepError>
    where
        S: Scene + Sync,
        K: KinematicSet + Sync,
        G: Forces + Sync,
    {
        pipeline.check(particles)?;
        // Free balls tied to the pipeline before the split, so that the parts carry them.
        pipeline.prepare(particles);
        let start = Instant::now();
        let frame = pipeline.begin_frame(dt)?;
        if self.mode == StepMode::Phased && !G::NONE {
            // The phased passes classify without forces: apply them first, in parallel.
            split(particles, self.chunk)
                .par_iter_mut()
                .for_each(|part| {
                    let base = part.base();
                    for (i, (p, v)) in part
                        .position
                        .iter()
                        .zip(part.velocity.iter_mut())
                        .enumerate()
                    {
                        *v = forces.velocity(base + i, *p, *v, dt);
                    }
                });
        }
        let n = particles.len();
        let chunk = self.chunk;
        let count = n.div_ceil(chunk);
        if self.chunks.len() < count {
            self.chunks.resize_with(count, Chunk::default);
        }
        self.used = count;
        let mode = self.mode;
        let chunks = &mut self.chunks[..count];
        let mut phases = PhaseTimes::default();

        // 1. Classify every particle (and, fused, finish it); queue the missing cells.
        let t = Instant::now();
        {
            let pipe = &*pipeline;
            split(particles, chunk)
                .par_iter_mut()
                .zip(chunks.par_iter_mut())
                .for_each(|(part, c)| {
                    c.clear();
                    let Chunk {
                        missing,
                        exact,
                        fallback,
                        collided,
                        events,
                        stats,
                    } = c;
                    match mode {
                        StepMode::Fused => pipe.step_slice(
                            &frame,
                            part,
                            forces,
                            stats,
                            |i, key| missing.push((i as u32, key)),
                            &mut FirstHits {
                                collided,
                                events,
                                keep,
                            },
                        ),
                        StepMode::Phased => {
                            for i in 0..part.len() {
                                match pipe.classify(&frame, part, i, OnMiss::Defer, stats) {
                                    Class::Done => {}
                                    Class::Exact(work) => queue(exact, fallback, i as u32, work),
                                    Class::Missing(key) => missing.push((i as u32, key)),
                                }
                            }
                        }
                    }
                });
        }
        phases.classify_ms += ms(t);

        // 2. Insert the missing cells in particle order.
        let t = Instant::now();
        let mut insert_stats = StepStats::default();
        let mut deferred = false;
        for c in chunks.iter() {
            for &(_, key) in &c.missing {
                pipeline.insert_cell(key, &mut insert_stats);
                deferred = true;
            }
        }
        phases.cones_ms += ms(t);

        let pipe = &*pipeline;
        // 3. Step the deferred particles again; their cells are in the table now, or never
        // will be (then they are tested against every object).
        if deferred {
            let t = Instant::now();
            split(particles, chunk)
                .par_iter_mut()
                .zip(chunks.par_iter_mut())
                .for_each(|(part, c)| {
                    let Chunk {
                        missing,
                        exact,
                        fallback,
                        collided,
                        events,
                        stats,
                    } = c;
                    for &(i, _) in missing.iter() {
                        let j = i as usize;
                        match mode {
                            StepMode::Fused => {
                                let mut sink = FirstHits {
                                    collided,
                                    events,
                                    keep,
                                };
                                pipe.step_one(&frame, part, j, OnMiss::Exact, stats, &mut sink);
                            }
                            StepMode::Phased => {
                                if let Class::Exact(work) =
                                    pipe.classify(&frame, part, j, OnMiss::Exact, stats)
                                {
                                    queue(exact, fallback, i, work);
                                }
                            }
                        }
                    }
                });
            phases.classify_ms += ms(t);
        }

        // 4. and 5. Exact tests and response: candidates, then fallbacks.
        if mode == StepMode::Phased {
            for which in [Queue::Exact, Queue::Fallback] {
                let t = Instant::now();
                split(particles, chunk)
                    .par_iter_mut()
                    .zip(chunks.par_iter_mut())
                    .for_each(|(part, c)| {
                        let Chunk {
                            exact,
                            fallback,
                            collided,
                            events,
                            stats,
                            ..
                        } = c;
                        let queue = match which {
                            Queue::Exact => exact,
                            Queue::Fallback => fallback,
                        };
                        let mut sink = FirstHits {
                            collided,
                            events,
                            keep,
                        };
                        for &(i, work) in queue.iter() {
                            pipe.finish_with(&frame, work, part, i as usize, stats, &mut sink);
                        }
                    });
                let dt = ms(t);
                match which {
                    Queue::Exact => phases.exact_ms = Some(dt),
                    Queue::Fallback => phases.fallback_ms = Some(dt),
                }
            }
        }

        let mut stats = insert_stats;
        for c in chunks.iter() {
            stats.merge(&c.stats);
        }
        pipeline.end_frame(&frame, &mut stats);
        Ok(StepReport {
            stats,
            phases,
            total_ms: ms(start),
        })
    }

    /// Indices, ascending, of the particles that hit something in the last step (those
    /// counted in its `collisions`).
    #[must_use]
    pub fn collided(&self) -> Vec<usize> {
        let mut all: Vec<usize> = self.chunks[..self.used]
            .iter()
            .flat_map(|c| c.collided.iter().map(|&i| i as usize))
            .collect();
        all.sort_unstable();
        all
    }
}

/// `particles` as consecutive views of `chunk` particles (the last may be shorter).
fn split<'p>(particles: &'p mut Particles<'_>, chunk: usize) -> Vec<Particles<'p>> {
    let mut out = Vec::with_capacity(particles.len().div_ceil(chunk.max(1)));
    let mut rest = particles.range_mut(0, usize::MAX);
    while !rest.is_empty() {
        let (head, tail) = rest.split(chunk.max(1));
        out.push(head);
        rest = tail;
    }
    out
}

fn queue(
    exact: &mut Vec<(u32, ExactWork)>,
    fallback: &mut Vec<(u32, ExactWork)>,
    i: u32,
    work: ExactWork,
) {
    if work.is_fallback() {
        fallback.push((i, work));
    } else {
        exact.push((i, work));
    }
}

#[derive(Clone, Copy)]
enum Queue {
    Exact,
    Fallback,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1.0e3
}

/// The brute-force [`reference::step`] run on the current rayon pool, in chunks of
/// [`DEFAULT_CHUNK`] particles: the same bits and counters as the single-threaded call.
///
/// Errors (nothing is changed): [`StepError::InvalidDt`], [`StepError::LengthMismatch`],
/// [`StepError::RadiusUnsupported`] (a radius above 0 with a shape that cannot grow by it).
pub fn reference_step<S: Scene + Sync + ?Sized>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    settings: &Settings,
) -> Result<StepStats, StepError> {
    reference_step_with_kinematic(scene, &(), particles, dt, settings)
}

/// [`reference_step`] with kinematic objects too ([`reference::step_with`]): the
/// same bits and counters as the single-threaded call.
///
/// Errors (nothing is changed): as [`reference_step`].
pub fn reference_step_with_kinematic<S, K>(
    scene: &S,
    movers: &K,
    particles: &mut Particles<'_>,
    dt: f32,
    settings: &Settings,
) -> Result<StepStats, StepError>
where
    S: Scene + Sync + ?Sized,
    K: KinematicSet + Sync + ?Sized,
{
    if particles.position.len() != particles.velocity.len() {
        return Err(StepError::LengthMismatch);
    }
    // Validates dt and the radii before anything moves.
    reference::check(scene, movers, particles)?;
    let step = |part: &mut Particles<'_>| {
        reference::step_with(scene, movers, part, dt, settings, &(), &mut NoEvents)
    };
    step(&mut particles.range_mut(0, 0))?;
    let stats = split(particles, DEFAULT_CHUNK)
        .par_iter_mut()
        .map(|part| step(part).unwrap_or_default())
        .reduce(StepStats::default, |mut a, b| {
            a.merge(&b);
            a
        });
    Ok(stats)
}
