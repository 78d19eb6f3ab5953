//! The cell table and its culling thresholds: an open-addressed hash table (linear probing)
//! of entries, each the least travel to reach any object of its 5-D cell's cone and a run of
//! the object pool with every such object's threshold and approach rate. An entry is built
//! the first time a particle needs it ([`Pipeline::insert_cell`]: O(objects × rays)), kept
//! across frames, and evicted by ageing when the table is crowded (deterministic, O(slots
//! log slots)); at most 7/8 of the slots hold one, so every probe ends at an empty slot.

use super::{Culling, Pipeline};
use crate::cone::Cone;
use crate::grid::Grid;
use crate::kinematic::KinematicSet;
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::storage::{CellEntry, PoolEntry, EMPTY};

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
    /// Forget every cell entry (they are rebuilt as particles need them).
    pub fn clear_cells(&mut self) {
        for c in self.cells.iter_mut() {
            *c = CellEntry::EMPTY;
        }
        self.cells_used = 0;
        self.pool_used = 0;
    }

    /// Evict the cell entries nobody used lately, if the cell table or the object pool is
    /// more than 3/4 of the way to full (the table takes entries up to 7/8 of its slots);
    /// returns how many were evicted. Called by [`Pipeline::begin_frame`], before the new
    /// frame's stamp.
    ///
    /// Ages are counted in frames since an entry was last used (its stamp). The entries are
    /// grouped by age in powers of two (used in the last frame, one frame before, 2–3, 4–7,
    /// ..., never used); the oldest groups go, as many as it takes to bring both the table and
    /// the pool down to half of their limits, but an entry used in the last frame is always
    /// kept. The survivors keep their stamps, their lists are moved to the front of the pool
    /// in their order there, and the table is laid out again as its linear probing needs.
    /// After an ageing pass the next one waits [`AGEING_INTERVAL`] frames, so a table too small
    /// for one frame's cells is not re-sorted every frame (those cells then overflow, counted
    /// in [`StepStats::over_capacity`], as before).
    ///
    /// Deterministic: it depends only on the stamps, which depend only on which cells the
    /// particles used in which frame. A cell's entry is a pure function of the cell, so
    /// evicting one changes no particle's bits except by letting a later cell in where it
    /// would have overflowed; in conservative mode an overflowing particle gets the
    /// reference's bits anyway, so the bits do not depend on ageing at all.
    ///
    /// Cost when it runs: O(slots log slots) for two in-place sorts, plus one pass over the
    /// pool; otherwise O(1).
    pub(super) fn age_cells(&mut self) -> usize {
        let len = self.cells.len();
        let limit = len * 7 / 8;
        let pool_len = self.pool.len();
        let crowded =
            self.cells_used * 4 > limit * 3 || (pool_len > 0 && self.pool_used * 4 > pool_len * 3);
        if len == 0 || !crowded {
            return 0;
        }
        if self.aged_at != 0 && self.stamp.wrapping_sub(self.aged_at) < AGEING_INTERVAL {
            return 0;
        }
        self.aged_at = self.stamp.max(1);
        let now = self.stamp;
        let group = |e: &CellEntry| -> usize {
            let t = e.stamp.load(core::sync::atomic::Ordering::Relaxed);
            if t == 0 || t > now {
                return AGE_GROUPS - 1; // never used
            }
            let age = now - t;
            (u32::BITS - age.leading_zeros()) as usize
        };
        // Entries and pool entries per age group.
        let mut cells_in = [0usize; AGE_GROUPS];
        let mut pool_in = [0usize; AGE_GROUPS];
        for e in self.cells.iter() {
            if e.key != EMPTY {
                let g = group(e);
                cells_in[g] += 1;
                pool_in[g] += usize::from(e.len);
            }
        }
        // Keep the youngest groups that fit in half of each limit (at least the last frame's).
        let (mut keep, mut kept_cells, mut kept_pool) = (0usize, cells_in[0], pool_in[0]);
        while keep + 1 < AGE_GROUPS - 1 {
            let (c, q) = (
                kept_cells + cells_in[keep + 1],
                kept_pool + pool_in[keep + 1],
            );
            if c * 2 > limit || q * 2 > pool_len {
                break;
            }
            (kept_cells, kept_pool) = (c, q);
            keep += 1;
        }
        // An empty slot: no probe sequence runs through it, so with the table rotated to
        // start just after it, none wraps around the end.
        let Some(empty) = self.cells.iter().position(|e| e.key == EMPTY) else {
            return 0;
        };
        let shift = empty + 1;
        self.cells.rotate_left(shift % len);
        let mut evicted = 0;
        for e in self.cells.iter_mut() {
            if e.key != EMPTY && group(e) > keep {
                *e = CellEntry::EMPTY;
                evicted += 1;
            }
        }
        if evicted == 0 {
            self.cells.rotate_right(shift % len);
            return 0;
        }
        // The survivors in pool order; their lists slide to the front of the pool.
        self.cells
            .sort_unstable_by_key(|e| (e.key == EMPTY, e.start, e.len, e.key));
        let kept = self.cells_used - evicted;
        let mut w = 0usize;
        for e in self.cells[..kept].iter_mut() {
            let (s, n) = (e.start as usize, usize::from(e.len));
            if n > 0 && s + n <= pool_len && w <= s {
                self.pool.copy_within(s..s + n, w);
            }
            e.start = w as u32;
            w += n;
        }
        self.pool_used = w;
        // Lay the survivors out again: by home slot (in the rotated table), each at its home
        // or just after the one before, which keeps every probe sequence unbroken. Moving them
        // to the end first lets each move down into a free slot, never over another.
        let home = |key: u32| (slot_of(key, len) + len - shift % len) % len;
        self.cells[..kept].sort_unstable_by_key(|e| (home(e.key), e.key));
        self.cells.rotate_left(kept);
        let mut next = 0usize;
        for i in 0..kept {
            let src = len - kept + i;
            let pos = home(self.cells[src].key).max(next).min(src);
            self.cells.swap(pos, src);
            next = pos + 1;
        }
        self.cells.rotate_right(shift % len);
        self.cells_used = kept;
        evicted
    }

    /// Slot of `key` in the cell table.
    #[inline]
    pub(super) fn find(&self, key: u32) -> Option<usize> {
        let len = self.cells.len();
        if len == 0 {
            return None;
        }
        let mut i = slot_of(key, len);
        for _ in 0..len {
            let k = self.cells[i].key;
            if k == key {
                return Some(i);
            }
            if k == EMPTY {
                return None;
            }
            i += 1;
            if i == len {
                i = 0;
            }
        }
        None
    }

    /// Compute and store the entry of 5-D cell `key`, counting it in `stats.new_cells` (and
    /// `stats.pool_overflows` if its list did not fit the pool). Nothing happens if the cell is
    /// already present or the table is full (7/8 of its slots): then the cell's particles take
    /// the exact path. O(objects × rays).
    pub fn insert_cell(&mut self, key: u32, stats: &mut StepStats) {
        if key >= Grid::<NX, NY, NZ, NU, NV>::CELLS as u32 || self.find(key).is_some() {
            return;
        }
        let len = self.cells.len();
        if (self.cells_used + 1) * 8 > len * 7 {
            return;
        }
        let (pc, _) = Grid::<NX, NY, NZ, NU, NV>::split(key);
        if !self.settings.cells {
            // A position cell's list for a travel class (module docs).
            let (_, class) = Grid::<NX, NY, NZ, NU, NV>::split(key);
            if class < Self::reach_classes() {
                self.insert_position_list(key, pc, self.class_reach(class), stats);
            }
            return;
        }
        let region = self.grid.cell_box(pc);
        let r = self.settings.max_radius;
        let mut cone = self.grid.cone(key);
        if r > 0.0 && !cone.is_wide() {
            // Contacts of a ball of radius `r` whose centre stays in the cone lie in the cone
            // grown by `r`, which the same cone with its apex `r / sin α` further back holds.
            let sin = libm::sinf(cone.half_angle);
            cone.apex -= cone.axis * (r / sin * (1.0 + 1.0e-5));
        }
        let d_far = cone.far_distance(&region);
        let start = self.pool_used;
        let mut t_min = f32::INFINITY;
        let mut count = 0usize;
        let mut overflow = false;
        for k in 0..self.scene.len() {
            let rate = PoolEntry::quantize_rate(self.scene.approach_rate(
                k,
                &region,
                cone.axis,
                cone.half_angle,
            ));
            let Some(threshold) = self.threshold(k, &region, &cone, d_far, rate) else {
                continue;
            };
            t_min = t_min.min(threshold);
            if self.pool_used < self.pool.len() && count < u16::MAX as usize {
                self.pool[self.pool_used] = PoolEntry {
                    threshold,
                    object: k as u16,
                    rate,
                };
                self.pool_used += 1;
                count += 1;
            } else {
                overflow = true;
            }
        }
        if overflow {
            self.pool_used = start;
            count = 0;
        }
        self.store_cell(key, t_min, start, count, overflow, stats);
    }

    /// Store a new cell entry (the table has room: [`Pipeline::insert_cell`] checked).
    fn store_cell(
        &mut self,
        key: u32,
        t_min: f32,
        start: usize,
        count: usize,
        overflow: bool,
        stats: &mut StepStats,
    ) {
        let len = self.cells.len();
        let mut i = slot_of(key, len);
        while self.cells[i].key != EMPTY {
            i += 1;
            if i == len {
                i = 0;
            }
        }
        self.cells[i] = CellEntry {
            key,
            t_min,
            start: start as u32,
            len: count as u16,
            all: overflow,
            stamp: core::sync::atomic::AtomicU32::new(0),
        };
        self.cells_used += 1;
        stats.new_cells += 1;
        stats.pool_overflows += u64::from(overflow);
    }

    /// The candidate list of position cell `pc` for travels up to `reach` without the 5-D
    /// cells, stored under `key`: every object whose distance bound to the cell's box, less
    /// the particle radius and lowered by a relative 1e-5, is at most `reach`, with that as
    /// its threshold and rate 1. O(objects).
    fn insert_position_list(&mut self, key: u32, pc: u32, reach: f32, stats: &mut StepStats) {
        let region = self.grid.cell_box(pc);
        let r = self.settings.max_radius;
        let start = self.pool_used;
        let mut t_min = f32::INFINITY;
        let mut count = 0usize;
        let mut overflow = false;
        for k in 0..self.scene.len() {
            let lb = self.scene.distance_lower_bound(k, &region);
            let lb = if lb.is_nan() { 0.0 } else { lb.max(0.0) };
            if lb == f32::INFINITY {
                continue;
            }
            let gap = if r > 0.0 { lb - r } else { lb };
            let threshold = gap - gap.abs() * 1.0e-5;
            if !(threshold <= reach) {
                continue;
            }
            t_min = t_min.min(threshold);
            if self.pool_used < self.pool.len() && count < u16::MAX as usize {
                self.pool[self.pool_used] = PoolEntry {
                    threshold,
                    object: k as u16,
                    rate: u16::MAX,
                };
                self.pool_used += 1;
                count += 1;
            } else {
                overflow = true;
            }
        }
        if overflow {
            self.pool_used = start;
            count = 0;
        }
        self.store_cell(key, t_min, start, count, overflow, stats);
    }

    /// Travel a particle of the cell needs to reach object `k`, or `None` if it cannot;
    /// `rate` is the object's stored approach rate for the cell ([`PoolEntry::rate`]).
    fn threshold(
        &self,
        k: usize,
        region: &crate::Aabb,
        cone: &Cone,
        d_far: f32,
        rate: u16,
    ) -> Option<f32> {
        let lb = self.scene.distance_lower_bound(k, region);
        let lb = if lb.is_nan() { 0.0 } else { lb.max(0.0) };
        if lb == f32::INFINITY {
            return None;
        }
        let m = if cone.is_wide() {
            0.0
        } else {
            match self.settings.culling {
                Culling::Conservative => self.scene.cone_distance_bound(k, cone)?,
                Culling::Sampled { rays, error_factor } => {
                    let mut best = f32::INFINITY;
                    for j in 0..rays {
                        let u = cone.sample_direction(j, rays);
                        if let Some(h) = self.scene.cast_ray(k, cone.apex, u, f32::INFINITY) {
                            best = best.min(h.toi);
                        }
                    }
                    if best == f32::INFINITY {
                        return None;
                    }
                    if best == 0.0 {
                        // The apex is inside the object: the rays carry no distance, so use
                        // the object's own bound (a half-space behind the cone is dropped).
                        self.scene.cone_distance_bound(k, cone)?
                    } else {
                        best * (1.0 - error_factor)
                    }
                }
            }
        };
        let m = if m.is_nan() { 0.0 } else { m };
        let r = self.settings.max_radius;
        // The box bound, divided by the rate at which the cell's directions can close it.
        let gap = if r > 0.0 { lb - r } else { lb };
        let gap = if !(gap > 0.0) || rate == u16::MAX {
            gap
        } else if rate == 0 {
            return None; // no direction of the cell approaches the object
        } else {
            gap / (PoolEntry {
                rate,
                ..PoolEntry::EMPTY
            })
            .rate()
        };
        let cone = if r > 0.0 { m - d_far - r } else { m - d_far };
        let t = gap.max(cone);
        Some(t - t.abs() * 1.0e-5)
    }

    /// Travel classes of the position cells' lists without the 5-D cells (at most the
    /// direction cells, whose keys they use).
    #[inline]
    fn reach_classes() -> u32 {
        (NU * NV).min(REACH_CLASSES) as u32
    }

    /// The largest travel of class `j`: `c 2^j / 16` for `c` the cell's shortest edge, the
    /// last class unbounded. Exact powers of two, so every caller gets the same bits.
    #[inline]
    fn class_reach(&self, j: u32) -> f32 {
        if j + 1 >= Self::reach_classes() {
            f32::INFINITY
        } else {
            self.grid.cell_size().min_element() * (1.0 / 16.0) * (1u32 << j) as f32
        }
    }

    /// The travel class of `travel`: the first whose largest travel is at least it.
    #[inline]
    pub(super) fn reach_class(&self, travel: f32) -> u32 {
        let mut j = 0;
        while j + 1 < Self::reach_classes() && !(travel <= self.class_reach(j)) {
            j += 1;
        }
        j
    }
}

/// Most travel classes of the position cells' lists without the 5-D cells.
const REACH_CLASSES: usize = 16;

/// Frames an ageing pass of the cell table waits after the one before.
pub const AGEING_INTERVAL: u32 = 8;

/// Age groups of the cell table's ageing: the last frame, then powers of two, then "never".
const AGE_GROUPS: usize = 34;

/// Home slot of a key: a multiplicative hash mapped onto `0..len` without division.
#[inline]
fn slot_of(key: u32, len: usize) -> usize {
    let h = key.wrapping_mul(0x9E37_79B1);
    ((u64::from(h) * len as u64) >> 32) as usize
}
