//! Classifying a particle ([`Pipeline::classify`]): the cheap part of its step. A particle
//! far from every object moves; one only its cell's nearest object can reach is cleared by
//! the plane table or left for one exact test; the others go through their 5-D cell's list
//! (or, without the 5-D cells, their position cell's list for their travel class), which
//! moves them or leaves them, unchanged, as [`Class::Exact`] for [`Pipeline::finish`]. O(1)
//! per particle plus the per-particle test over the list.

#[cfg(doc)]
use super::Settings;
use super::{Class, ExactWork, Frame, OnMiss, Pipeline, Work};
use crate::grid::Grid;
use crate::kinematic::KinematicSet;
use crate::particles::Particles;
use crate::scene::Scene;
use crate::stats::StepStats;
#[cfg(doc)]
use crate::storage::PoolEntry;
use crate::storage::{CellEntry, PositionEntry};
use glam::Vec3;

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
    /// The cheap part of particle `i`'s step: bin it and cull it. A culled particle is moved
    /// (`p += v dt`) and counted; a particle that needs an exact test is counted in its
    /// category and returned as [`Class::Exact`], unchanged, for [`Pipeline::finish`]. An
    /// index beyond the view is [`Class::Done`] and not counted.
    #[inline(always)]
    pub fn classify(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        i: usize,
        on_miss: OnMiss,
        stats: &mut StepStats,
    ) -> Class {
        let angles = particles.angle(i);
        let (Some(position), Some(velocity)) =
            (particles.position.get_mut(i), particles.velocity.get_mut(i))
        else {
            return Class::Done;
        };
        let p = *position;
        let d = *velocity * frame.dt;
        if self.direct {
            let probe = crate::scene::Probe {
                radius: particles.radius_of(i),
                mask: particles.mask(),
            };
            let e = p + d;
            if crate::reference::finite(e)
                & self.scene.misses(p, d, probe)
                & !self.movers_reach(p, d)
            {
                stats.particles += 1;
                stats.screened += 1;
                particles.position[i] = e;
                return Class::Done;
            }
            stats.particles += 1;
            if !(p.is_finite() && particles.velocity[i].is_finite()) {
                stats.invalid += 1;
                return Class::Done;
            }
            stats.exhaustive += 1;
            return Class::Exact(ExactWork::FALLBACK);
        }
        let l2 = d.length_squared();
        if let Some(pc) = self.grid.position_cell(p) {
            let cell = self
                .positions
                .get(pc as usize)
                .copied()
                .unwrap_or(PositionEntry::EMPTY);
            if l2 < cell.near_sq && l2 < self.kin_sq(pc) {
                stats.particles += 1;
                stats.far += 1;
                *position = p + d;
                return Class::Done;
            }
            self.classify_near(frame, pc, cell, position, velocity, angles, on_miss, stats)
        } else {
            self.classify_outside(position, velocity, stats)
        }
    }

    /// [`Pipeline::classify`] for a particle outside the bounds.
    #[inline(never)]
    #[cold]
    pub(super) fn classify_outside(
        &self,
        position: &Vec3,
        velocity: &Vec3,
        stats: &mut StepStats,
    ) -> Class {
        stats.particles += 1;
        if !position.is_finite() || !velocity.is_finite() {
            stats.invalid += 1;
            return Class::Done;
        }
        stats.out_of_bounds += 1;
        Class::Exact(ExactWork::FALLBACK)
    }

    /// [`Pipeline::classify`] for a particle whose travel reaches its cell's nearest object
    /// or a kinematic object's sweep. A particle that carries its angles
    /// ([`Particles::with_angles`]) takes the direction cell they name if its displacement is
    /// inside that cell's cone ([`Pipeline::carried_cell`]), else its velocity's.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn classify_near(
        &self,
        frame: &Frame,
        pc: u32,
        cell: PositionEntry,
        position: &mut Vec3,
        velocity: &mut Vec3,
        angles: Option<crate::direction::Spherical>,
        on_miss: OnMiss,
        stats: &mut StepStats,
    ) -> Class {
        let p = *position;
        let v = *velocity;
        let d = v * frame.dt;
        let l2 = d.length_squared();
        if !v.is_finite() {
            stats.particles += 1;
            stats.invalid += 1;
            return Class::Done;
        }
        let movers = !(l2 < self.kin_sq(pc));
        if self.settings.nearest_shortcut && l2 < cell.second_sq {
            // Only the nearest static object is within reach: one exact test is cheaper than
            // binning the direction. (Checked before the at-rest case, in the same order as
            // the first pass of `step_slice`, so both count a particle alike.)
            stats.particles += 1;
            stats.nearest_only += 1;
            if !movers && self.in_front(pc, p, d, l2) {
                stats.plane_culled += 1;
                *position = p + d;
                return Class::Done;
            }
            return Class::Exact(ExactWork(Work::One(cell.nearest)));
        }
        if v == Vec3::ZERO || !(l2 >= cell.near_sq) {
            // At rest, or only a kinematic object within reach.
            stats.particles += 1;
            if movers {
                stats.candidates += 1;
                return Class::Exact(ExactWork::NOTHING);
            }
            stats.far += 1;
            *position = p + d;
            return Class::Done;
        }
        if !self.settings.cells {
            return self.classify_listed(frame, pc, position, d, movers, on_miss, stats);
        }
        let carried = angles.and_then(|s| self.carried_cell(s, d, l2));
        let Some(dc) = carried.or_else(|| self.grid.direction_cell(v)) else {
            stats.particles += 1;
            stats.out_of_window += 1;
            return Class::Exact(ExactWork::FALLBACK);
        };
        let key = Grid::<NX, NY, NZ, NU, NV>::key(pc, dc);
        self.cell_entry(
            frame,
            key,
            position,
            d,
            libm::sqrtf(l2),
            movers,
            on_miss,
            stats,
        )
    }

    /// [`Pipeline::classify_near`] without the 5-D cells ([`Settings::with_cells`]): the
    /// particle (finite, moving, within reach of an object of position cell `pc`, moving by
    /// `d`) gets its position cell's list for its travel class; it moves if no listed object
    /// passes the per-particle test, else it is a candidate for the exact test.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn classify_listed(
        &self,
        frame: &Frame,
        pc: u32,
        position: &mut Vec3,
        d: Vec3,
        movers: bool,
        on_miss: OnMiss,
        stats: &mut StepStats,
    ) -> Class {
        let travel = libm::sqrtf(d.length_squared());
        let key = Grid::<NX, NY, NZ, NU, NV>::key(pc, self.reach_class(travel));
        self.cell_entry(frame, key, position, d, travel, movers, on_miss, stats)
    }

    /// The cell-table entry of `key` (a 5-D cell, or a position cell's travel class) for a
    /// particle at `*position` moving by `d` (`travel = |d|`): no entry yet is
    /// [`Class::Missing`] with [`OnMiss::Defer`], else every object; an entry whose objects
    /// the particle cannot reach moves it (culled), or leaves only the kinematic objects;
    /// else the exact test of the entry's list (of every object if the list did not fit).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn cell_entry(
        &self,
        frame: &Frame,
        key: u32,
        position: &mut Vec3,
        d: Vec3,
        travel: f32,
        movers: bool,
        on_miss: OnMiss,
        stats: &mut StepStats,
    ) -> Class {
        let p = *position;
        let Some(slot) = self.find(key) else {
            if on_miss == OnMiss::Defer {
                return Class::Missing(key);
            }
            stats.particles += 1;
            stats.over_capacity += 1;
            return Class::Exact(ExactWork::FALLBACK);
        };
        stats.particles += 1;
        let e = &self.cells[slot];
        stats.occupied_cells += u64::from(e.touch(frame.stamp));
        if travel < e.t_min || !(e.all || self.listed_reach(e, p, travel)) {
            if movers {
                stats.candidates += 1;
                return Class::Exact(ExactWork::NOTHING);
            }
            stats.culled += 1;
            *position = p + d;
            return Class::Done;
        }
        stats.candidates += 1;
        Class::Exact(if e.all {
            ExactWork::FALLBACK
        } else {
            ExactWork(Work::Listed {
                slot: slot as u32,
                travel,
            })
        })
    }

    /// Whether a particle at `p` with travel `travel` may reach an object of cell entry `e`'s
    /// list ([`PoolEntry::reaches`]; the same test [`Pipeline::finish`] applies per object).
    #[inline]
    fn listed_reach(&self, e: &CellEntry, p: Vec3, travel: f32) -> bool {
        let start = e.start as usize;
        let list = self.pool.get(start..start + e.len as usize).unwrap_or(&[]);
        list.iter()
            .any(|x| x.reaches(&self.scene, p, travel, self.point_pad))
    }
}
