//! A rayon-parallel step with the same bits and the same statistics as the core's
//! single-threaded [`Pipeline::step`], whatever the thread count.
//!
//! # How
//! The core splits a particle's step into a cheap part, [`Pipeline::classify`] (`&self`, so
//! any number of threads may run it), and the exact test and response,
//! [`Pipeline::finish`]. The only step that changes the pipeline is
//! [`Pipeline::insert_cell`] (computing a newly occupied cell's cone), and which cells get an
//! entry when the table fills up depends on the order of the insertions. [`ParallelStepper`]
//! reproduces the single-threaded order exactly:
//!
//! 1. **classify** (parallel, chunks of particles): every particle is classified with
//!    [`OnMiss::Defer`]. Culled particles are moved; particles needing an exact test are
//!    queued in their chunk; particles whose cell has no entry yet are queued, with the
//!    cell's key, in their chunk, in particle order.
//! 2. **cones** (sequential): the queued keys are inserted chunk by chunk, so in particle
//!    order: the order in which [`Pipeline::step`] meets them. A key already inserted is a
//!    no-op, as it is there.
//! 3. **classify again** (parallel): the deferred particles are classified with
//!    [`OnMiss::Exact`]. A deferred particle's cell is in the table now exactly when the
//!    single-threaded step found it there (a cell that failed to fit stays out: the table
//!    never shrinks), so it gets the same category.
//! 4. **exact** and 5. **fallbacks** (parallel): [`Pipeline::finish`] for the queued
//!    candidates, then for the particles tested against every object. Each particle's
//!    result depends only on its own state and its cell's entry, and entries never move, so
//!    the order does not matter.
//!
//! Every counter of [`StepStats`] is a sum over particles (the per-frame occupancy mark is
//! an atomic swap, so each occupied cell is counted once), and the per-chunk statistics are
//! merged with [`StepStats::merge`]: the totals are the single-threaded ones exactly.
//!
//! The stepper runs in the current rayon pool: wrap calls in [`rayon::ThreadPool::install`]
//! to choose the thread count.

use pentagrid::scene::Scene;
use pentagrid::{reference, Class, ExactWork, OnMiss, Particles, Pipeline, StepError, StepStats};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Particles per work unit unless [`ParallelStepper::with_chunk_size`] says otherwise.
pub const DEFAULT_CHUNK: usize = 4096;

/// Wall-clock time of each phase of one step, in milliseconds (see the
/// [module docs](self) for the phases).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Binning and culling: both classify passes (position cell, near test, direction
    /// cell, cell lookup, cone threshold).
    pub classify_ms: f64,
    /// Cone queries: computing the entries of newly occupied cells ([`Pipeline::insert_cell`]).
    pub cones_ms: f64,
    /// Exact tests and response of the candidates the cells' cones let through.
    pub exact_ms: f64,
    /// Exact tests and response against every object: particles outside the bounds or the
    /// direction window, in cells that did not fit the table, or whose cell's list did not
    /// fit the pool.
    pub fallback_ms: f64,
}

impl PhaseTimes {
    /// Sum of the phases.
    #[must_use]
    pub fn total_ms(&self) -> f64 {
        self.classify_ms + self.cones_ms + self.exact_ms + self.fallback_ms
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
    /// Candidates to finish through their cell's object list.
    exact: Vec<(u32, ExactWork)>,
    /// Particles to finish against every object.
    fallback: Vec<(u32, ExactWork)>,
    /// Particles counted in `collisions` this step (index in chunk), unsorted.
    collided: Vec<u32>,
    stats: StepStats,
}

impl Chunk {
    fn clear(&mut self) {
        self.missing.clear();
        self.exact.clear();
        self.fallback.clear();
        self.collided.clear();
        self.stats = StepStats::default();
    }

    fn queue(&mut self, i: u32, work: ExactWork) {
        if work.is_fallback() {
            self.fallback.push((i, work));
        } else {
            self.exact.push((i, work));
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
/// use pentagrid_std::scenario::paper;
///
/// let scene = paper::scene();
/// let mut storage = Box::new(PaperStorage::new());
/// let mut pipeline = Pipeline::new(
///     paper::grid(Conversion::Precise), &scene, Settings::default(), storage.as_storage())?;
/// let mut pos = vec![Vec3::new(0.0, 4.0, 0.0), Vec3::new(5.0, 1.0, 5.0)];
/// let mut vel = vec![Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
/// let mut stepper = ParallelStepper::new();
/// let report = stepper.step(&mut pipeline, &mut Particles::new(&mut pos, &mut vel)?, 0.1)?;
/// assert_eq!(report.stats.collisions, 1);
/// assert_eq!(stepper.collided().collect::<Vec<_>>(), vec![0]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct ParallelStepper {
    chunk: usize,
    chunks: Vec<Chunk>,
    used: usize,
}

impl Default for ParallelStepper {
    fn default() -> Self {
        ParallelStepper::new()
    }
}

impl ParallelStepper {
    /// A stepper with [`DEFAULT_CHUNK`] particles per work unit.
    #[must_use]
    pub fn new() -> ParallelStepper {
        ParallelStepper::with_chunk_size(DEFAULT_CHUNK)
    }

    /// A stepper with `chunk` particles per work unit (at least 1). The results do not
    /// depend on it; only the speed does.
    #[must_use]
    pub fn with_chunk_size(chunk: usize) -> ParallelStepper {
        ParallelStepper {
            chunk: chunk.max(1),
            chunks: Vec::new(),
            used: 0,
        }
    }

    /// Particles per work unit.
    #[must_use]
    pub fn chunk_size(&self) -> usize {
        self.chunk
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
    >(
        &mut self,
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
        particles: &mut Particles<'_>,
        dt: f32,
    ) -> Result<StepReport, StepError>
    where
        S: Scene + Sync,
    {
        if particles.position.len() != particles.velocity.len() {
            return Err(StepError::LengthMismatch);
        }
        let start = Instant::now();
        let frame = pipeline.begin_frame(dt)?;
        let n = particles.position.len();
        let chunk = self.chunk;
        let count = n.div_ceil(chunk);
        if self.chunks.len() < count {
            self.chunks.resize_with(count, Chunk::default);
        }
        self.used = count;
        let chunks = &mut self.chunks[..count];
        let mut phases = PhaseTimes::default();

        // 1. Classify every particle; queue exact work and missing cells.
        let t = Instant::now();
        {
            let pipe = &*pipeline;
            particles
                .position
                .par_chunks_mut(chunk)
                .zip(particles.velocity.par_chunks_mut(chunk))
                .zip(chunks.par_iter_mut())
                .for_each(|((pos, vel), c)| {
                    c.clear();
                    for (i, (p, v)) in pos.iter_mut().zip(vel.iter_mut()).enumerate() {
                        match pipe.classify(&frame, p, v, OnMiss::Defer, &mut c.stats) {
                            Class::Done => {}
                            Class::Exact(work) => c.queue(i as u32, work),
                            Class::Missing(key) => c.missing.push((i as u32, key)),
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
        // 3. Classify the deferred particles again; their cells are in the table now, or
        // never will be (then they are tested against every object).
        if deferred {
            let t = Instant::now();
            particles
                .position
                .par_chunks_mut(chunk)
                .zip(particles.velocity.par_chunks_mut(chunk))
                .zip(chunks.par_iter_mut())
                .for_each(|((pos, vel), c)| {
                    let Chunk {
                        missing,
                        exact,
                        fallback,
                        stats,
                        ..
                    } = c;
                    for &(i, _) in missing.iter() {
                        let (p, v) = (&mut pos[i as usize], &mut vel[i as usize]);
                        if let Class::Exact(work) =
                            pipe.classify(&frame, p, v, OnMiss::Exact, stats)
                        {
                            if work.is_fallback() {
                                fallback.push((i, work));
                            } else {
                                exact.push((i, work));
                            }
                        }
                    }
                });
            phases.classify_ms += ms(t);
        }

        // 4. and 5. Exact tests and response: candidates, then fallbacks.
        for which in [Queue::Exact, Queue::Fallback] {
            let t = Instant::now();
            particles
                .position
                .par_chunks_mut(chunk)
                .zip(particles.velocity.par_chunks_mut(chunk))
                .zip(chunks.par_iter_mut())
                .for_each(|((pos, vel), c)| {
                    let Chunk {
                        exact,
                        fallback,
                        collided,
                        stats,
                        ..
                    } = c;
                    let queue = match which {
                        Queue::Exact => exact,
                        Queue::Fallback => fallback,
                    };
                    for &(i, work) in queue.iter() {
                        let before = stats.collisions;
                        pipe.finish(
                            &frame,
                            work,
                            &mut pos[i as usize],
                            &mut vel[i as usize],
                            stats,
                        );
                        if stats.collisions != before {
                            collided.push(i);
                        }
                    }
                });
            let dt = ms(t);
            match which {
                Queue::Exact => phases.exact_ms += dt,
                Queue::Fallback => phases.fallback_ms += dt,
            }
        }

        let mut stats = insert_stats;
        for c in chunks.iter() {
            stats.merge(&c.stats);
        }
        Ok(StepReport {
            stats,
            phases,
            total_ms: ms(start),
        })
    }

    /// Indices, ascending, of the particles counted in `collisions` by the last step.
    pub fn collided(&self) -> impl Iterator<Item = usize> + '_ {
        let chunk = self.chunk;
        self.chunks[..self.used]
            .iter()
            .enumerate()
            .flat_map(move |(k, c)| {
                let mut local: Vec<u32> = c.collided.clone();
                local.sort_unstable();
                local.into_iter().map(move |i| k * chunk + i as usize)
            })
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
/// Errors (nothing is changed): [`StepError::InvalidDt`], [`StepError::LengthMismatch`].
pub fn reference_step<S: Scene + Sync + ?Sized>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    max_bounces: u32,
) -> Result<StepStats, StepError> {
    if particles.position.len() != particles.velocity.len() {
        return Err(StepError::LengthMismatch);
    }
    // Validates dt before anything moves.
    reference::step(
        scene,
        &mut Particles::new(&mut [], &mut [])?,
        dt,
        max_bounces,
    )?;
    let stats = particles
        .position
        .par_chunks_mut(DEFAULT_CHUNK)
        .zip(particles.velocity.par_chunks_mut(DEFAULT_CHUNK))
        .map(|(p, v)| {
            let mut part = Particles {
                position: p,
                velocity: v,
            };
            reference::step(scene, &mut part, dt, max_bounces).unwrap_or_default()
        })
        .reduce(StepStats::default, |mut a, b| {
            a.merge(&b);
            a
        });
    Ok(stats)
}
