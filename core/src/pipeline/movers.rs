//! Kinematic bounds: per position cell, a squared distance bound to every kinematic
//! object's swept box over the step, filled by [`Pipeline::begin_frame`] (O(position cells
//! × kinematic objects) per step). A travel below it reaches no kinematic object; nothing
//! cached depends on their poses. Without kinematic objects the table is empty and the
//! bound infinite.

use super::Pipeline;
use crate::kinematic::KinematicSet;
use crate::scene::Scene;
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
    /// Squared distance bound from position cell `pc` to every kinematic sweep (infinite
    /// without kinematic objects).
    #[inline(always)]
    pub(super) fn kin_sq(&self, pc: u32) -> f32 {
        if self.movers.is_empty() {
            f32::INFINITY
        } else {
            self.kin.get(pc as usize).copied().unwrap_or(0.0)
        }
    }

    /// Whether a segment from `p` along `d` may reach a kinematic object.
    #[inline]
    pub(super) fn movers_reach(&self, p: Vec3, d: Vec3) -> bool {
        if self.movers.is_empty() {
            return false;
        }
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        !(inside && d.length_squared() < self.kin_sq(pc))
    }
}
