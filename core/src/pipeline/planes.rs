//! The plane table: per position cell, a plane with the cell's nearest object behind it
//! (or none), filled once by the constructor from the position table. A particle whose
//! step stays in front of its cell's plane cannot reach that object: two dot products
//! instead of an exact test. The offsets carry the particle radius and a rounding margin
//! (see `fill_planes`); the storage may leave the table out (empty).

use super::Pipeline;
use crate::kinematic::KinematicSet;
use crate::scene::Scene;
use crate::storage::PlaneEntry;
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
    /// Fill the plane table (if there is one) from the position table's nearest objects.
    ///
    /// The test it serves, `n · p >= offset && n · (p + d) >= offset`, is done in `f32`, as
    /// is the exact test it stands in for; so the stored offset is raised by the particle
    /// radius and by `1e-5 · (|offset| + |p|max + L)`, where `|p|max` bounds the length of a
    /// position inside the grid and `L`, the grid's diagonal, bounds the travel the test is
    /// used for — far more than the few ulps either computation can be off by.
    pub(super) fn fill_planes(&mut self) {
        if self.planes.is_empty() {
            return;
        }
        let bounds = *self.grid.bounds();
        let reach = (bounds.max - bounds.min).length();
        let far = bounds.min.length().max(bounds.max.length());
        self.plane_reach_sq = if (reach * reach).is_finite() && far.is_finite() {
            reach * reach
        } else {
            0.0
        };
        let r = self.settings.max_radius;
        for (pc, slot) in self.planes.iter_mut().enumerate() {
            let b = self.grid.cell_box(pc as u32);
            let k = usize::from(self.positions[pc].nearest);
            *slot = self
                .scene
                .separating_plane(k, &b)
                .and_then(|pl| {
                    let len = pl.normal.length();
                    if !(len > 0.5 && len < 2.0 && pl.offset.is_finite()) {
                        return None;
                    }
                    let (normal, offset) = (pl.normal / len, pl.offset / len);
                    let margin = 1.0e-5 * (offset.abs() + far + reach);
                    let offset = offset + r + margin;
                    (normal.is_finite() && offset.is_finite())
                        .then_some(PlaneEntry { normal, offset })
                })
                .unwrap_or(PlaneEntry::EMPTY);
        }
    }

    /// Whether the step from `p` along `d` (`|d|² = l2`) stays in front of position cell
    /// `pc`'s plane, so that it cannot reach the cell's nearest object.
    #[inline(always)]
    pub(super) fn in_front(&self, pc: u32, p: Vec3, d: Vec3, l2: f32) -> bool {
        match self.planes.get(pc as usize) {
            Some(pl) => {
                (pl.normal.dot(p) >= pl.offset)
                    & (pl.normal.dot(p + d) >= pl.offset)
                    & (l2 < self.plane_reach_sq)
            }
            None => false,
        }
    }
}
