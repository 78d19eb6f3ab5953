//! The split API: one step cut into parts a parallel driver runs on its threads, with the
//! bits of [`Pipeline::step_with`].
//!
//! A step is a [`Frame`]: [`Pipeline::begin_frame`] validates `dt`, ages the cell table and
//! bounds the kinematic sweeps (`&mut self`, once); then any number of threads step disjoint
//! runs of particles with [`Pipeline::step_slice`] (`&self`), each collecting, in particle
//! order, the particles whose 5-D cell has no entry yet; the driver concatenates those lists
//! in run order, inserts each cell with [`Pipeline::insert_cell`] (`&mut self`, in that
//! order) and steps its particle with [`Pipeline::step_one`] and [`OnMiss::Exact`]; and
//! [`Pipeline::end_frame`] records how full the tables are. Cells are then inserted in the
//! order [`Pipeline::step_with`] inserts them, and each particle's result depends only on
//! its own state and its cell's entry, so the bits and counters are the single-threaded
//! step's for any split into runs and any number of threads (`pentagrid-std`'s
//! `ParallelStepper` is such a driver). [`Pipeline::classify`] and [`Pipeline::finish`] cut
//! [`Pipeline::step_one`] once more, for a driver that batches exact tests.
//!
//! Opening a frame costs O(position cells × kinematic objects), plus an ageing pass when the
//! table is crowded; closing it O(1). The values ([`Frame`], [`Class`], [`ExactWork`],
//! [`Outcome`], [`OnMiss`]) are small and `Copy`.

#[cfg(doc)]
use super::AGEING_INTERVAL;
use super::{bound_sq, Pipeline, CHUNK};
use crate::events::EventSink;
#[cfg(doc)]
use crate::events::NoEvents;
use crate::forces::Forces;
use crate::kinematic::KinematicSet;
use crate::particles::Particles;
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::StepError;
use glam::Vec3;

/// Check a time step: finite and strictly positive.
#[inline]
pub(crate) fn check_dt(dt: f32) -> Result<(), StepError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(StepError::InvalidDt)
    }
}

/// A validated step in progress (from [`Pipeline::begin_frame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub(super) dt: f32,
    pub(super) stamp: u32,
    /// Cell entries [`Pipeline::begin_frame`] evicted for this step.
    pub(super) evicted: u32,
}

impl Frame {
    /// The step's `dt`.
    #[inline]
    #[must_use]
    pub fn dt(&self) -> f32 {
        self.dt
    }
}

/// What to do when a particle's cell has no entry yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnMiss {
    /// Leave the particle untouched and report the cell ([`Outcome::Missing`]).
    Defer,
    /// Test the particle against every object (counted in `over_capacity`).
    Exact,
}

/// Result of [`Pipeline::classify`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Class {
    /// The particle was culled (moved) or is invalid (left unchanged); it is counted.
    Done,
    /// The particle is counted and needs [`Pipeline::finish`].
    Exact(ExactWork),
    /// The particle's cell (this key) has no entry; the particle was not changed or counted.
    Missing(u32),
}

/// An exact test still to do (from [`Pipeline::classify`]): which objects it must try.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactWork(pub(super) Work);

/// The objects an [`ExactWork`] tries first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Work {
    /// Every object: a fallback (outside the grid or the window, no room in the cell
    /// table), or a cell whose list did not fit the pool.
    Every,
    /// The position cell's nearest object only (the nearest-object shortcut).
    One(u16),
    /// No static object: only kinematic ones are within reach.
    Kinematic,
    /// The list of the cell-table slot `slot`, for a travel of `travel` world units.
    Listed { slot: u32, travel: f32 },
}

impl ExactWork {
    pub(super) const FALLBACK: ExactWork = ExactWork(Work::Every);
    pub(super) const NOTHING: ExactWork = ExactWork(Work::Kinematic);

    /// Whether the particle is tested against every object (a fallback, or a cell whose list
    /// did not fit the pool) rather than its cell's list.
    #[inline]
    #[must_use]
    pub fn is_fallback(&self) -> bool {
        self.0 == Work::Every
    }
}

/// Result of [`Pipeline::step_one`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The particle was stepped and counted.
    Done,
    /// The particle's cell (this key) has no entry; the particle was not changed or counted.
    Missing(u32),
}

impl<
        'a,
        S: Scene,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K: KinematicSet,
    > Pipeline<'a, S, NX, NY, NZ, NU, NV, K>
{
    /// Start a step: validates `dt`, ages the cell table if it is crowded (evicting the
    /// entries nobody used for longest, see below), opens a new frame for the occupancy
    /// statistics, and bounds every position cell's distance to the kinematic objects' sweeps
    /// over `dt`. Close the step with [`Pipeline::end_frame`] ([`Pipeline::step`] does both).
    ///
    /// **Ageing.** When the cell table holds more than 3/4 of the entries it takes (7/8 of its
    /// slots), or the pool more than 3/4 of its capacity, the entries are grouped by the
    /// frames since they were last used (the last frame, one before, 2–3, 4–7, and so on, and
    /// never) and the oldest groups are evicted until both tables are at most half of their
    /// limits; an entry used in the last frame always stays. The pass then waits
    /// [`AGEING_INTERVAL`] frames before it may run again. It costs O(slots log slots) when it
    /// runs (two in-place sorts) and is deterministic; a cell's entry being a pure function of
    /// the cell, evicting one changes no result except by letting a later cell in where it
    /// would have overflowed, and in conservative mode not even that (an overflowing particle
    /// gets the reference's bits).
    pub fn begin_frame(&mut self, dt: f32) -> Result<Frame, StepError> {
        check_dt(dt)?;
        let evicted = self.age_cells();
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // Stamp 0 means "never"; after a wrap, reset the marks (the ages start afresh).
            for c in self.cells.iter() {
                c.stamp.store(0, core::sync::atomic::Ordering::Relaxed);
            }
            self.stamp = 1;
            self.aged_at = 0;
        }
        if !self.movers.is_empty() {
            let r = self.settings.max_radius;
            for (pc, slot) in self.kin.iter_mut().enumerate() {
                let b = self.grid.cell_box(pc as u32);
                let mut near = f32::INFINITY;
                for k in 0..self.movers.len() {
                    let d = self.movers.swept_aabb(k, dt).distance_to_aabb(&b);
                    near = near.min(if d.is_nan() { 0.0 } else { d.max(0.0) });
                }
                *slot = bound_sq(if r > 0.0 { (near - r).max(0.0) } else { near });
            }
        }
        Ok(Frame {
            dt,
            stamp: self.stamp,
            evicted: evicted as u32,
        })
    }

    /// Close a step started by [`Pipeline::begin_frame`]: records in `stats` the cell entries
    /// the frame evicted ([`StepStats::cells_evicted`]) and how full the cell table and the
    /// object pool are now ([`StepStats::cells_held`], [`StepStats::pool_held`]). A parallel
    /// driver calls it once per step, after inserting the step's new cells. O(1).
    pub fn end_frame(&self, frame: &Frame, stats: &mut StepStats) {
        stats.cells_evicted += u64::from(frame.evicted);
        stats.cells_held = stats.cells_held.max(self.cells_used as u64);
        stats.pool_held = stats.pool_held.max(self.pool_used as u64);
    }

    /// Step a run of particles within `frame` (`&self`: threads may step disjoint runs at
    /// once, e.g. views from [`Particles::split_at_mut`]), applying `forces` first as
    /// [`Pipeline::step_with`] does (`&()` for none) and reporting hits to `events` (particles
    /// named by `particles.base() + index in the run`; [`NoEvents`] for none). A particle
    /// whose 5-D cell has no entry yet is reported to `missing` with its index in the run and
    /// its cell key, in particle order, with its new velocity (forces applied) and its old
    /// position; insert the keys in that order with [`Pipeline::insert_cell`], then step those
    /// particles with [`Pipeline::step_one`] and [`OnMiss::Exact`] (no forces: they have
    /// theirs) — which is what [`Pipeline::step_with`] does, so a parallel driver that
    /// concatenates the runs' reports in order gets its bits. The run is not checked: call
    /// [`Pipeline::check`] on the whole view first.
    ///
    /// Cost: a branch-free first pass over chunks of 256 particles moves every particle that
    /// is far from all objects and lists the others, which the second pass classifies.
    pub fn step_slice<G: Forces, F: FnMut(usize, u32), E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        forces: &G,
        stats: &mut StepStats,
        mut missing: F,
        events: &mut E,
    ) {
        particles.check_balls(self.key);
        let n = particles.len();
        let mut near = [(0u32, Vec3::ZERO); CHUNK];
        let mut start = 0;
        while start < n {
            let end = (start + CHUNK).min(n);
            let mut chunk = particles.range_mut(start, end);
            let mut defer = |i: usize, key: u32| missing(start + i, key);
            self.run_chunk(
                frame, &mut chunk, forces, &mut near, stats, &mut defer, events,
            );
            start = end;
        }
    }

    /// Check a particle view against the pipeline (slice lengths, radii), as
    /// [`Pipeline::step`] does; the split API ([`Pipeline::step_slice`],
    /// [`Pipeline::step_one`]) assumes it was called.
    pub fn check(&self, particles: &Particles<'_>) -> Result<(), StepError> {
        particles.check(self.settings.max_radius)
    }

    /// Step particle `i` of `particles` within `frame`, adding to `stats` (`particles`
    /// included) and reporting its hits to `events` ([`NoEvents`] for none). Takes `&self`:
    /// any number of threads may call it on disjoint particles. With [`OnMiss::Defer`] a
    /// particle whose cell has no entry is left untouched and its key returned; insert it
    /// with [`Pipeline::insert_cell`] and step the particle again. Equivalent to
    /// [`Pipeline::classify`] followed, when it asks for one, by [`Pipeline::finish`]. An
    /// index beyond the view does nothing.
    #[inline]
    pub fn step_one<E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        i: usize,
        on_miss: OnMiss,
        stats: &mut StepStats,
        events: &mut E,
    ) -> Outcome {
        match self.classify(frame, particles, i, on_miss, stats) {
            Class::Done => Outcome::Done,
            Class::Missing(key) => Outcome::Missing(key),
            Class::Exact(work) => {
                self.finish_with(frame, work, particles, i, stats, events);
                Outcome::Done
            }
        }
    }
}
