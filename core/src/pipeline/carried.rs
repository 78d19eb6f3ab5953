//! Carried angles ([`Particles::with_angles`]): binning a particle into its direction cell
//! from the angles its caller keeps, as a quantisation, then one cone test of its actual
//! displacement against the chosen cell, with no trigonometry; and the step's chunk driver
//! that hands each listed particle its angles. See "Carried angles" in [`crate::pipeline`].

use super::{Class, Frame, Near, OnMiss, Pipeline, CHUNK};
use crate::direction::Spherical;
use crate::events::EventSink;
use crate::forces::Forces;
use crate::grid::Grid;
use crate::kinematic::KinematicSet;
use crate::particles::Particles;
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::storage::PositionEntry;
use glam::Vec3;

/// Per column and per row of direction cells, what the carried-angles check reads: the
/// cone's axis is `(ce ca, ce sa, se)` in the window's frame, `(ca, sa)` from the column and
/// `(ce, se)` from the row, which also holds the cosine bound ([`Grid::carried_row`]).
/// `8 NU + 12 NV` bytes (448 for the paper's 32 x 16), filled once when the pipeline is
/// built (`NU + 2 NV` `sin_cos`).
#[derive(Debug, Clone, Copy)]
pub(super) struct CarriedTable<const NU: usize, const NV: usize> {
    columns: [[f32; 2]; NU],
    rows: [[f32; 3]; NV],
}

impl<const NU: usize, const NV: usize> CarriedTable<NU, NV> {
    /// The table of `grid`'s direction cells.
    pub(super) fn new<const NX: usize, const NY: usize, const NZ: usize>(
        grid: &Grid<NX, NY, NZ, NU, NV>,
    ) -> Self {
        CarriedTable {
            columns: core::array::from_fn(|iu| grid.carried_column(iu)),
            rows: core::array::from_fn(|iv| grid.carried_row(iv)),
        }
    }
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
    /// The direction cell named by carried angles `s` for a particle moving by `d` (finite,
    /// non-zero, `l2 = |d|²`), if `d` lies inside that cell's cone; `None` (bin the velocity
    /// instead) for angles outside the window, NaN, or naming a cell whose cone does not hold
    /// `d`. Sound for any `s`: a cell is returned only if `d` is within the half-angle of
    /// its cone ([`Grid::carried_row`]), and a cell's entry holds every object any segment
    /// from its box in such a direction can reach. Cost: the quantisation, two table reads,
    /// `d` in the window's frame (9 multiplies), one dot product, one square root.
    #[inline]
    pub(super) fn carried_cell(&self, s: Spherical, d: Vec3, l2: f32) -> Option<u32> {
        let dc = self.grid.direction_cell_of(s)?;
        let (iu, iv) = (dc as usize % NU, dc as usize / NU);
        let [ca, sa] = *self.carried.columns.get(iu)?;
        let [ce, se, bound] = *self.carried.rows.get(iv)?;
        let axis = Vec3::new(ce * ca, ce * sa, se);
        let local = self.grid.window().frame().to_local(d);
        let travel = libm::sqrtf(l2);
        // An overflowing `|d|²` is refused (the velocity's own cell decides).
        let inside = travel < f32::INFINITY && local.dot(axis) >= travel * bound;
        if inside {
            Some(dc)
        } else {
            None
        }
    }

    /// Whether a chunk is stepped by [`Pipeline::run_chunk_carried`]: it carries angles, the
    /// pipeline uses its tables (not the direct strategy), and the first pass has no free
    /// balls to keep (a view with balls and no kinematic objects goes through
    /// [`Pipeline::run_chunk`], which bins its listed particles from their velocities).
    #[inline]
    pub(super) fn carries(&self, chunk: &mut Particles<'_>) -> bool {
        !self.direct
            && chunk.angles().is_some()
            && (chunk.with_balls().0.is_none() || !self.movers.is_empty())
    }

    /// [`Pipeline::run_chunk`] for a view with carried angles and no free balls: the same
    /// first pass (the same operations, so the same bits and counts), then each listed
    /// particle's nearest-object shortcut and its 5-D cell binned from its angles
    /// ([`Pipeline::classify_near_carried`]); `missing` gets indices within the chunk.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_chunk_carried<G: Forces, E: EventSink>(
        &self,
        frame: &Frame,
        chunk: &mut Particles<'_>,
        forces: &G,
        near: &mut [(u32, Vec3); CHUNK],
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        let end = chunk.len().min(CHUNK);
        let base = chunk.base();
        let mut count = 0usize;
        let grid = self.grid.cell_mapper();
        let table: &[PositionEntry] = self.positions;
        let dt = frame.dt;
        let no_movers = self.movers.is_empty();
        for (j, (pos, vel)) in chunk.position[..end]
            .iter_mut()
            .zip(&mut chunk.velocity[..end])
            .enumerate()
        {
            let p = *pos;
            let v = forces.velocity(base + j, p, *vel, dt);
            if !G::NONE {
                *vel = v;
            }
            let d = v * dt;
            let l2 = d.length_squared();
            let (inside, pc) = grid.cell(p);
            let near_sq = table.get(pc as usize).map_or(-1.0, |c| c.near_sq);
            let clear = no_movers || l2 < self.kin.get(pc as usize).copied().unwrap_or(-1.0);
            let far = inside & (l2 < near_sq) & clear;
            *pos = p + d;
            near[count & (CHUNK - 1)] = (j as u32, p);
            count += usize::from(!far);
        }
        let m = end as u64;
        let listed = count.min(CHUNK);
        stats.particles += m - listed as u64;
        stats.far += m - listed as u64;
        for &(j, p) in &near[..listed] {
            let i = j as usize;
            chunk.position[i] = p;
            self.listed_carried(frame, chunk, i, stats, missing, events);
        }
    }

    /// The second pass of [`Pipeline::run_chunk_carried`] for particle `i` (back at its
    /// start): the nearest-object shortcut, else its 5-D cell from its carried angles, then
    /// the exact test, or `missing` for a cell not yet in the table.
    #[inline(always)]
    fn listed_carried<E: EventSink>(
        &self,
        frame: &Frame,
        chunk: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        let (Some(&p), Some(&v)) = (chunk.position.get(i), chunk.velocity.get(i)) else {
            return;
        };
        let probe = crate::scene::Probe {
            radius: chunk.radius_of(i),
            mask: chunk.mask(),
        };
        let near = self.near_shortcut(frame, p, v, probe, stats);
        self.rest_carried(frame, near, chunk, i, stats, missing, events);
    }

    /// After [`Pipeline::near_shortcut`] said `near` for particle `i` of `chunk`: its 5-D
    /// cell from its carried angles if it has them (else from its velocity, the operations
    /// of `Pipeline::listed_rest`), then the exact test, or `missing` for a cell not yet in
    /// the table. Also the separate arrays' second pass ([`crate::soa`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn rest_carried<E: EventSink>(
        &self,
        frame: &Frame,
        near: Near,
        chunk: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        let angles = chunk.angle(i);
        let (Some(pos), Some(vel)) = (chunk.position.get_mut(i), chunk.velocity.get_mut(i)) else {
            return;
        };
        let class = match near {
            Near::Moved(e) => {
                *pos = e;
                return;
            }
            Near::Outside => self.classify_outside(pos, vel, stats),
            Near::Cell(pc, cell) => {
                self.classify_near_carried(frame, pc, cell, pos, vel, angles, OnMiss::Defer, stats)
            }
        };
        match class {
            Class::Done => {}
            Class::Exact(work) => self.finish_with(frame, work, chunk, i, stats, events),
            Class::Missing(key) => missing(i, key),
        }
    }
}
