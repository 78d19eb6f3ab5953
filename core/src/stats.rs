//! Per-step statistics.

/// What one step did. Every particle handed to a step is counted in exactly one of `invalid`,
/// `far`, `nearest_only`, `culled`, `candidates`, `out_of_bounds`, `out_of_window`,
/// `over_capacity`, `screened` and `exhaustive`
/// (see [`StepStats::accounted`]).
///
/// Counters are `u64` and are sums over particles, so they are identical whatever the order
/// or the thread count in which particles are processed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepStats {
    /// Particles handed to the step.
    pub particles: u64,
    /// Particles with a NaN or infinite position or velocity component: left unchanged.
    pub invalid: u64,
    /// Particles whose travel this step is shorter than the distance from their position cell
    /// to every object (at rest included): moved without any test.
    pub far: u64,
    /// Of the `far` particles, those their [free ball](crate::clearance) cleared (no table
    /// read); 0 for particles without balls.
    pub carried: u64,
    /// Particles whose travel reaches only the nearest object of their position cell: tested
    /// exactly against that object alone (see [`crate::Settings::with_nearest_shortcut`]).
    pub nearest_only: u64,
    /// Of the `nearest_only` particles, those whose step stays in front of their position
    /// cell's plane (see [`crate::Storage::with_planes`]): moved without the exact test.
    pub plane_culled: u64,
    /// Particles culled by their 5-D cell's cone and per-particle test (without the 5-D
    /// cells, [`crate::Settings::with_cells`], by their position cell's list and the same
    /// per-particle test): moved without any exact test.
    pub culled: u64,
    /// Particles that got an exact test through their cell's object list.
    pub candidates: u64,
    /// Particles outside the grid bounds: exact test against every object.
    pub out_of_bounds: u64,
    /// Particles heading outside the direction window: exact test against every object.
    pub out_of_window: u64,
    /// Particles whose cell did not fit the cell table: exact test against every object.
    pub over_capacity: u64,
    /// Particles the direct strategy's screen cleared ([`crate::direct`]): moved without any
    /// exact test.
    pub screened: u64,
    /// Particles the direct strategy's screen did not clear: exact test against every object.
    pub exhaustive: u64,
    /// Distinct 5-D cells holding particles near an object this step.
    pub occupied_cells: u64,
    /// Cells whose cone was computed this step (not found in the table).
    pub new_cells: u64,
    /// Cells whose object list did not fit the pool (every object is tested for them).
    pub pool_overflows: u64,
    /// Segment-versus-object exact tests performed.
    pub object_tests: u64,
    /// Particles that hit at least one object.
    pub collisions: u64,
    /// Hits in all (a particle may bounce several times in one step).
    pub hits: u64,
    /// Particles killed by a contact this step (see [`crate::Response::kill`]).
    pub killed: u64,
    /// Particles that stuck to a surface this step (see [`crate::Response::stick`]).
    pub stuck: u64,
    /// Trigger entries this step ([`crate::Response::trigger`]): one per particle and entry,
    /// as many as the events of fate [`crate::Fate::Passed`]. Not counted in `hits` or
    /// `collisions`.
    pub trigger_hits: u64,
    /// Cell entries evicted at the start of this step because nobody had used them for a
    /// while (the cell table's ageing, see [`crate::Pipeline::begin_frame`]).
    pub cells_evicted: u64,
    /// Cell-table entries held at the end of the step (of [`crate::Pipeline::cells_used`]'s
    /// capacity; new entries are refused above 7/8 of it). Not a sum over particles: merging
    /// keeps the larger value.
    pub cells_held: u64,
    /// Object-pool entries held at the end of the step (of [`crate::Pipeline::pool_used`]'s
    /// capacity). Merging keeps the larger value.
    pub pool_held: u64,
}

impl StepStats {
    /// Particles that took the exact path because of a grid limit.
    #[inline]
    #[must_use]
    pub fn fallbacks(&self) -> u64 {
        self.out_of_bounds + self.out_of_window + self.over_capacity
    }

    /// Particles given an exact test (the paper's "particles tested"): the `nearest_only` ones
    /// their cell's plane did not decide, the candidates and the fallbacks.
    #[inline]
    #[must_use]
    pub fn tested(&self) -> u64 {
        (self.nearest_only - self.plane_culled.min(self.nearest_only))
            + self.candidates
            + self.exhaustive
            + self.fallbacks()
    }

    /// The sum of the exclusive categories; equals `particles` after every step.
    #[inline]
    #[must_use]
    pub fn accounted(&self) -> u64 {
        self.invalid
            + self.far
            + self.nearest_only
            + self.culled
            + self.candidates
            + self.screened
            + self.exhaustive
            + self.fallbacks()
    }

    /// Add `other`'s counters to `self` (order-independent; the table occupancies take the
    /// larger of the two).
    pub fn merge(&mut self, other: &StepStats) {
        self.particles += other.particles;
        self.invalid += other.invalid;
        self.far += other.far;
        self.carried += other.carried;
        self.nearest_only += other.nearest_only;
        self.plane_culled += other.plane_culled;
        self.culled += other.culled;
        self.candidates += other.candidates;
        self.out_of_bounds += other.out_of_bounds;
        self.out_of_window += other.out_of_window;
        self.over_capacity += other.over_capacity;
        self.screened += other.screened;
        self.exhaustive += other.exhaustive;
        self.occupied_cells += other.occupied_cells;
        self.new_cells += other.new_cells;
        self.pool_overflows += other.pool_overflows;
        self.object_tests += other.object_tests;
        self.collisions += other.collisions;
        self.hits += other.hits;
        self.killed += other.killed;
        self.stuck += other.stuck;
        self.trigger_hits += other.trigger_hits;
        self.cells_evicted += other.cells_evicted;
        self.cells_held = self.cells_held.max(other.cells_held);
        self.pool_held = self.pool_held.max(other.pool_held);
    }
}
