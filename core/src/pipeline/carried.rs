//! Carried angles ([`Particles::with_angles`]): binning a particle into its direction cell
//! from the angles its caller keeps, as a quantisation, then one cone test of its actual
//! displacement against the chosen cell, with no trigonometry (the second pass reads them,
//! `Pipeline::listed_rest`). See "Carried angles" in [`crate::pipeline`].

use super::Pipeline;
use crate::direction::Spherical;
use crate::grid::Grid;
use crate::kinematic::KinematicSet;
use crate::scene::Scene;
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
}
