//! The five-dimensional grid: position cells × direction cells.
//!
//! # Positions
//! World `bounds` are split into `NX × NY × NZ` equal boxes. A particle outside the bounds has
//! no position cell and takes the exact path (counted as a fallback).
//!
//! # Directions: spherical angles with the poles moved out of the way
//! Directions are binned in `NU × NV` cells of uniform azimuth `θ` and elevation `φ`
//! ([`crate::direction`]), measured in an [`AngleFrame`] whose *equator* holds the caller's base
//! direction and whose polar axis is perpendicular to it. Uniform `(θ, φ)` cells shrink to
//! slivers at the poles; putting the base direction at `θ = 0, φ = 0` keeps the typical
//! particle — smoke rising along +Y, rain falling along -Y — in the widest, best-shaped cells,
//! however the base direction is oriented (a vertical base is no special case: the frame's
//! poles are then horizontal). A [`DirectionWindow`] may cover the whole sphere or only
//! `|θ| <= Θ, |φ| <= Φ` around the base; directions outside it take the exact path.
//!
//! The half-angle of a cell's cone is bounded rigorously by the length of a path from the
//! cell's centre direction `(θc, φc)` to any `(θ, φ)` of the cell: along the meridian, then
//! along the parallel, `α <= Δφ/2 + (Δθ/2) max cos φ`. The conversion's error bound
//! ([`Conversion::max_angle_error`]) is added, so a direction binned one cell off by rounding
//! is still inside its cell's cone.
//!
//! # Memory
//! The grid itself holds only its parameters (about 100 bytes, whatever the dimensions).
//! Per-cell data lives in caller-provided storage ([`crate::Storage`]) and only for occupied
//! cells: see [`crate::pipeline`].

use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::direction::{AngleFrame, Conversion, Spherical};
use crate::ConfigError;
use core::f32::consts::{FRAC_PI_2, PI};
use glam::Vec3;

/// Which directions the direction axes of the grid cover.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionWindow {
    frame: AngleFrame,
    azimuth_half: f32,
    elevation_half: f32,
}

impl DirectionWindow {
    /// The whole sphere, with `base` on the equator (the poles are perpendicular to it).
    pub fn full(base: Vec3) -> Result<DirectionWindow, ConfigError> {
        DirectionWindow::around(base, PI, FRAC_PI_2)
    }

    /// Directions within `azimuth_half` (in `(0, π]`) of `base` in azimuth and
    /// `elevation_half` (in `(0, π/2]`) in elevation, radians.
    ///
    /// ```
    /// use pentagrid::DirectionWindow;
    /// use glam::Vec3;
    /// let smoke = DirectionWindow::around(Vec3::Y, 1.0, 1.0).unwrap();
    /// assert!(DirectionWindow::around(Vec3::Y, 0.0, 1.0).is_err());
    /// ```
    pub fn around(
        base: Vec3,
        azimuth_half: f32,
        elevation_half: f32,
    ) -> Result<DirectionWindow, ConfigError> {
        let frame = AngleFrame::with_base(base).ok_or(ConfigError::InvalidWindow)?;
        let ok = azimuth_half > 0.0
            && azimuth_half <= PI
            && elevation_half > 0.0
            && elevation_half <= FRAC_PI_2;
        if !ok {
            return Err(ConfigError::InvalidWindow);
        }
        Ok(DirectionWindow {
            frame,
            azimuth_half,
            elevation_half,
        })
    }

    /// The frame the angles are measured in.
    #[inline]
    #[must_use]
    pub fn frame(&self) -> &AngleFrame {
        &self.frame
    }

    /// Half-width in azimuth, radians.
    #[inline]
    #[must_use]
    pub fn azimuth_half(&self) -> f32 {
        self.azimuth_half
    }

    /// Half-width in elevation, radians.
    #[inline]
    #[must_use]
    pub fn elevation_half(&self) -> f32 {
        self.elevation_half
    }
}

/// A 5-D grid of `NX × NY × NZ` position cells times `NU × NV` direction cells.
///
/// Invalid dimensions (any zero, or more than `u32::MAX` cells in all) fail to compile:
///
/// ```compile_fail
/// use pentagrid::{Grid, DirectionWindow, Aabb, Conversion};
/// use glam::Vec3;
/// let w = DirectionWindow::full(Vec3::Y).unwrap();
/// let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
/// let g = Grid::<16, 16, 0, 32, 16>::new(b, w, Conversion::Precise);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>
{
    bounds: Aabb,
    cell: Vec3,
    inv_cell: Vec3,
    pad: f32,
    window: DirectionWindow,
    conversion: Conversion,
    az_min: f32,
    daz: f32,
    inv_daz: f32,
    el_min: f32,
    del: f32,
    inv_del: f32,
    full_azimuth: bool,
}

/// The paper's grid: 16 × 16 × 16 positions × 32 × 16 directions.
pub type PaperGrid = Grid<16, 16, 16, 32, 16>;

impl<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>
    Grid<NX, NY, NZ, NU, NV>
{
    const VALID: () = {
        assert!(
            NX > 0 && NY > 0 && NZ > 0,
            "position dimensions must be non-zero"
        );
        assert!(NU > 0 && NV > 0, "direction dimensions must be non-zero");
        assert!(
            (NX as u128) * (NY as u128) * (NZ as u128) * (NU as u128) * (NV as u128)
                < u32::MAX as u128,
            "the grid must have fewer than 2^32 - 1 cells"
        );
    };

    /// Number of position cells, `NX * NY * NZ`: the length [`crate::Storage`] needs for its
    /// position table.
    pub const POSITION_CELLS: usize = NX * NY * NZ;
    /// Number of direction cells, `NU * NV`.
    pub const DIRECTION_CELLS: usize = NU * NV;
    /// Number of 5-D cells.
    pub const CELLS: usize = NX * NY * NZ * NU * NV;

    /// A grid over `bounds` (finite, `min < max` on every axis) with a direction window;
    /// `conversion` is the one used to bin directions.
    pub fn new(
        bounds: Aabb,
        window: DirectionWindow,
        conversion: Conversion,
    ) -> Result<Self, ConfigError> {
        #[allow(clippy::let_unit_value)]
        let () = Self::VALID;
        if !bounds.is_finite() || !bounds.min.cmplt(bounds.max).all() {
            return Err(ConfigError::InvalidBounds);
        }
        let n = Vec3::new(NX as f32, NY as f32, NZ as f32);
        let size = bounds.max - bounds.min;
        let cell = size / n;
        let inv_cell = n / size;
        if !cell.is_finite() || !inv_cell.is_finite() || !cell.cmpgt(Vec3::ZERO).all() {
            return Err(ConfigError::InvalidBounds);
        }
        let magnitude = bounds.min.abs().max(bounds.max.abs()).max_element() + size.max_element();
        let pad = magnitude * 8.0 * f32::EPSILON;
        let daz = 2.0 * window.azimuth_half / NU as f32;
        let del = 2.0 * window.elevation_half / NV as f32;
        Ok(Grid {
            bounds,
            cell,
            inv_cell,
            pad,
            window,
            conversion,
            az_min: -window.azimuth_half,
            daz,
            inv_daz: 1.0 / daz,
            el_min: -window.elevation_half,
            del,
            inv_del: 1.0 / del,
            full_azimuth: window.azimuth_half >= PI,
        })
    }

    /// World bounds.
    #[inline]
    #[must_use]
    pub fn bounds(&self) -> &Aabb {
        &self.bounds
    }

    /// Size of one position cell.
    #[inline]
    #[must_use]
    pub fn cell_size(&self) -> Vec3 {
        self.cell
    }

    /// The direction window.
    #[inline]
    #[must_use]
    pub fn window(&self) -> &DirectionWindow {
        &self.window
    }

    /// The conversion used to bin directions.
    #[inline]
    #[must_use]
    pub fn conversion(&self) -> Conversion {
        self.conversion
    }

    /// Index of the position cell holding `p` (`x` fastest), or `None` outside the bounds
    /// (NaN and infinities included). A point exactly on a face between two cells may be
    /// given either (both cells' boxes contain it), and a point on the upper face of the
    /// bounds may be given the last cell. Cost: about 20 instructions, no division, no
    /// float-to-int conversion, no branch.
    #[inline(always)]
    #[must_use]
    pub fn position_cell(&self, p: Vec3) -> Option<u32> {
        let (inside, cell) = self.position_cell_unchecked(p);
        if inside {
            Some(cell)
        } else {
            None
        }
    }

    /// Branch-free [`Pipeline`](crate::Pipeline) helper: whether `p` is inside the bounds, and
    /// a cell index that is the cell of `p` when it is (any value otherwise). Same cells as
    /// [`Grid::position_cell`] up to the choice on faces.
    #[inline(always)]
    #[must_use]
    pub fn position_cell_unchecked(&self, p: Vec3) -> (bool, u32) {
        self.cell_mapper().cell(p)
    }

    /// The part of the grid that [`Grid::position_cell_unchecked`] reads, as a small value
    /// to keep in registers over a loop.
    #[inline(always)]
    pub(crate) fn cell_mapper(&self) -> CellMapper<NX, NY, NZ> {
        CellMapper {
            min: self.bounds.min,
            inv_cell: self.inv_cell,
        }
    }
}

/// Maps positions to position cells ([`Grid::position_cell_unchecked`]).
#[derive(Clone, Copy)]
pub(crate) struct CellMapper<const NX: usize, const NY: usize, const NZ: usize> {
    min: Vec3,
    inv_cell: Vec3,
}

impl<const NX: usize, const NY: usize, const NZ: usize> CellMapper<NX, NY, NZ> {
    /// See [`Grid::position_cell_unchecked`].
    #[inline(always)]
    pub(crate) fn cell(&self, p: Vec3) -> (bool, u32) {
        let f = (p - self.min) * self.inv_cell;
        // Out-of-range, NaN and infinite coordinates all map to indices >= N.
        let x = magic_floor(f.x);
        let y = magic_floor(f.y);
        let z = magic_floor(f.z);
        let inside = (x < NX as u32) & (y < NY as u32) & (z < NZ as u32);
        (
            inside,
            x.wrapping_add((NX as u32).wrapping_mul(y.wrapping_add((NY as u32).wrapping_mul(z)))),
        )
    }
}

impl<const NX: usize, const NY: usize, const NZ: usize> CellMapper<NX, NY, NZ> {
    /// Whether [`CellMapper::cell_f32`] serves this grid: fewer than `2^22` position cells.
    pub(crate) const FLOAT_INDEX: bool =
        NX < 1 << 22 && NY < 1 << 22 && NZ < 1 << 22 && NX * NY * NZ <= 1 << 22;

    /// [`CellMapper::cell`] in floating point, so that a loop over particles compiles to
    /// vector instructions (no float-to-integer conversion, which has no vector form with
    /// Rust's saturating semantics): whether `p` is inside the grid, and (only then
    /// meaningful) its cell's index. Valid when [`CellMapper::FLOAT_INDEX`].
    ///
    /// The same cell as [`CellMapper::cell`] for every `p`: both add `MAGIC` to `f - 0.5`
    /// (the same rounded sum `g`); `cell` takes `bits(g) - bits(MAGIC)`, this takes `g -
    /// MAGIC`, exact (Sterbenz) for `g` in `[MAGIC / 2, 2 MAGIC]`, where both are the same
    /// integer `k`; for `k` in `[0, N)` both say inside, and outside that range (`g` beyond
    /// it included, and NaN) both say outside, since `N < 2^22`. The index, an integer below
    /// `2^22` computed exactly in `f32`, becomes a `u32` the same way: `bits(c + 2^23) -
    /// bits(2^23)`.
    #[inline(always)]
    pub(crate) fn cell_f32(&self, p: Vec3) -> (bool, u32) {
        const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23
        const TWO_23: f32 = 8_388_608.0;
        let f = (p - self.min) * self.inv_cell;
        let x = ((f.x - 0.5) + MAGIC) - MAGIC;
        let y = ((f.y - 0.5) + MAGIC) - MAGIC;
        let z = ((f.z - 0.5) + MAGIC) - MAGIC;
        let inside = (x >= 0.0)
            & (x < NX as f32)
            & (y >= 0.0)
            & (y < NY as f32)
            & (z >= 0.0)
            & (z < NZ as f32);
        let c = x + NX as f32 * (y + NY as f32 * z);
        let index = (c + TWO_23).to_bits().wrapping_sub(TWO_23.to_bits());
        (inside, if inside { index } else { 0 })
    }
}

impl<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>
    Grid<NX, NY, NZ, NU, NV>
{
    /// The spherical angles of `v` in the window's frame (with the grid's conversion).
    #[inline]
    #[must_use]
    pub fn angles(&self, v: Vec3) -> Spherical {
        self.window.frame.to_spherical(v, self.conversion)
    }

    /// Index of the direction cell of velocity `v` (any non-zero length; `u` fastest), or
    /// `None` when the direction is outside the window or `v` is zero or non-finite.
    #[inline]
    #[must_use]
    pub fn direction_cell(&self, v: Vec3) -> Option<u32> {
        if v == Vec3::ZERO || !v.is_finite() {
            return None;
        }
        self.direction_cell_of(self.angles(v))
    }

    /// Index of the direction cell of the given angles (window frame), or `None` outside.
    #[inline]
    #[must_use]
    pub fn direction_cell_of(&self, s: Spherical) -> Option<u32> {
        let u = (s.azimuth - self.az_min) * self.inv_daz;
        let w = (s.elevation - self.el_min) * self.inv_del;
        let u = if self.full_azimuth {
            u.clamp(0.0, NU as f32)
        } else {
            u
        };
        let w = if self.window.elevation_half >= FRAC_PI_2 {
            w.clamp(0.0, NV as f32)
        } else {
            w
        };
        if u >= 0.0 && w >= 0.0 && u <= NU as f32 && w <= NV as f32 {
            let iu = (u as u32).min(NU as u32 - 1);
            let iv = (w as u32).min(NV as u32 - 1);
            Some(iu + NU as u32 * iv)
        } else {
            None
        }
    }

    /// The 5-D cell key of a position cell and a direction cell.
    #[inline(always)]
    #[must_use]
    pub fn key(position_cell: u32, direction_cell: u32) -> u32 {
        position_cell * (NU * NV) as u32 + direction_cell
    }

    /// The box of a position cell, padded by a few ulps of the bounds' magnitude so that any
    /// point the binning maps to the cell lies in it despite rounding.
    #[must_use]
    pub fn cell_box(&self, position_cell: u32) -> Aabb {
        let pc = position_cell as usize;
        let i = Vec3::new(
            (pc % NX) as f32,
            ((pc / NX) % NY) as f32,
            (pc / (NX * NY)) as f32,
        );
        let min = self.bounds.min + i * self.cell;
        let max = self.bounds.min + (i + Vec3::ONE) * self.cell;
        Aabb::new(min, max).padded(self.pad)
    }

    /// Centre direction (unit, world frame) and a rigorous half-angle bound (radians) of
    /// direction cell `direction_cell`, including the conversion's error bound.
    #[must_use]
    pub fn direction_cone(&self, direction_cell: u32) -> (Vec3, f32) {
        let dc = direction_cell as usize;
        let (iu, iv) = ((dc % NU) as f32, ((dc / NU) % NV) as f32);
        let az0 = self.az_min + iu * self.daz;
        let el0 = self.el_min + iv * self.del;
        let center = Spherical {
            azimuth: az0 + 0.5 * self.daz,
            elevation: el0 + 0.5 * self.del,
        };
        let axis = self
            .window
            .frame
            .from_spherical(center, Conversion::Precise);
        (
            axis.normalize_or(self.window.frame.x),
            self.row_half_angle(el0),
        )
    }

    /// The half-angle bound of [`Grid::direction_cone`] for the row of direction cells whose
    /// elevation starts at `el0`, margins included.
    fn row_half_angle(&self, el0: f32) -> f32 {
        let el1 = el0 + self.del;
        let cmax = if el0 <= 0.0 && el1 >= 0.0 {
            1.0
        } else {
            let (_, c) = Conversion::Precise.sin_cos(el0.abs().min(el1.abs()));
            c
        };
        let half = 0.5 * self.del + 0.5 * self.daz * cmax;
        let margin = self.conversion.max_angle_error() + crate::cone::ANGLE_SLACK;
        half + margin
    }

    /// `(cos, sin)` of the centre azimuth of the direction cells of column `iu`: with
    /// [`Grid::carried_row`], the axis of [`Grid::direction_cone`] in the window's frame,
    /// `(ce ca, ce sa, se)`, the same products [`AngleFrame::from_spherical`] forms. Two `sin_cos`.
    #[must_use]
    pub(crate) fn carried_column(&self, iu: usize) -> [f32; 2] {
        let az0 = self.az_min + iu as f32 * self.daz;
        let (sa, ca) = Conversion::Precise.sin_cos(az0 + 0.5 * self.daz);
        [ca, sa]
    }

    /// `(cos, sin)` of the centre elevation of the direction cells of row `iv`, and the
    /// carried-angles check's cosine bound: `cos(α) + 64 ε`, `α` the row's half-angle of
    /// [`Grid::direction_cone`] (margins included). A displacement `d` whose computed
    /// `local(d) · axis >= |d| · bound` is then within `α` of the cone's axis: `d` in the
    /// frame (three dot products, `5.2 ε |d|` on the result), the products of the axis
    /// (`ε`), the final dot product (`3 ε`), the cone's axis rebuilt in the world and
    /// normalised (`5.2 ε` and `3 ε`), the frame's departure from orthonormality (`5 ε`),
    /// `|d|` (`2 ε`) and the cosine (an ulp) add up to about `25 ε |d|`, so the `64 ε`
    /// (7.6e-6) covers them whatever `α` (see [`crate::pipeline`], "Carried angles").
    #[must_use]
    pub(crate) fn carried_row(&self, iv: usize) -> [f32; 3] {
        let el0 = self.el_min + iv as f32 * self.del;
        let (se, ce) = Conversion::Precise.sin_cos(el0 + 0.5 * self.del);
        let (_, cos_half) = Conversion::Precise.sin_cos(self.row_half_angle(el0));
        [ce, se, cos_half + 64.0 * f32::EPSILON]
    }

    /// The cone of 5-D cell `key`: it contains every segment that starts in the cell's box
    /// and heads in a direction binned to the cell (see [`crate::cone`]).
    #[must_use]
    pub fn cone(&self, key: u32) -> Cone {
        let (pc, dc) = Self::split(key);
        let (axis, half) = self.direction_cone(dc);
        Cone::enclosing(&self.cell_box(pc), axis, half)
    }

    /// Split a 5-D key into its position cell and direction cell.
    #[inline]
    #[must_use]
    pub fn split(key: u32) -> (u32, u32) {
        let nd = (NU * NV) as u32;
        (key / nd, key % nd)
    }
}

/// `round(f - 0.5)` as an unsigned integer, i.e. `floor(f)` for `f ∈ [0, 2^22)` except that
/// an integer `f` (a point on a cell face) may give `f - 1` (a cell that also contains it):
/// adding 1.5 · 2^23 puts the rounded value in the low mantissa bits. Every `f < 0`, every
/// `f >= 2^22`, NaN and the infinities give a value `>= 2^22`, so one unsigned comparison
/// with the dimension is the bounds test.
#[inline(always)]
fn magic_floor(f: f32) -> u32 {
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23
    ((f - 0.5) + MAGIC).to_bits().wrapping_sub(MAGIC.to_bits())
}

/// Work to do on a grid whose dimensions are known only at run time (read from a scene file,
/// a command line or an engine's settings): the job is generic over the five dimensions and
/// [`grid_sizes!`](crate::grid_sizes) runs it with the compile-time grid that matches.
///
/// Each size a program lists is a separate instance of everything the job calls (the
/// pipeline included); a program that lists one size pays for one.
pub trait GridJob {
    /// What the job returns.
    type Output;

    /// Run with the grid `NX × NY × NZ × NU × NV`.
    fn run<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
        self,
    ) -> Self::Output;
}

/// The grid sizes a program compiles in, written once: declares a unit type with the list
/// (`SIZES`, in the order given) and `run(size, job)`, which runs a [`GridJob`] with the
/// grid of that size, or returns `None` (the job not run) for a size not in the list.
///
/// ```
/// use pentagrid::grid::GridJob;
/// use pentagrid::{Grid, PaperGrid};
///
/// pentagrid::grid_sizes! {
///     /// The sizes this program accepts.
///     pub Sizes = [[8, 8, 8, 16, 8], [16, 16, 16, 32, 16]]
/// }
///
/// struct PositionCells;
/// impl GridJob for PositionCells {
///     type Output = usize;
///     fn run<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
///         self,
///     ) -> usize {
///         Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS
///     }
/// }
///
/// assert_eq!(Sizes::SIZES.len(), 2);
/// assert_eq!(Sizes::run([16, 16, 16, 32, 16], PositionCells), Some(PaperGrid::POSITION_CELLS));
/// assert_eq!(Sizes::run([4, 4, 4, 8, 4], PositionCells), None);
/// ```
#[macro_export]
macro_rules! grid_sizes {
    (
        $(#[$meta:meta])*
        $vis:vis $name:ident = [$([$nx:literal, $ny:literal, $nz:literal, $nu:literal, $nv:literal]),+ $(,)?]
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        $vis struct $name;

        impl $name {
            /// The sizes `[NX, NY, NZ, NU, NV]`, in the order listed.
            pub const SIZES: &'static [[usize; 5]] = &[$([$nx, $ny, $nz, $nu, $nv]),+];

            /// Run `job` with the grid of `size`; `None` if `size` is not in [`Self::SIZES`].
            pub fn run<J: $crate::grid::GridJob>(size: [usize; 5], job: J) -> Option<J::Output> {
                match size {
                    $([$nx, $ny, $nz, $nu, $nv] => Some(job.run::<$nx, $ny, $nz, $nu, $nv>()),)+
                    _ => None,
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `cell_f32` names the cell `cell` does, for coordinates on and around cell faces, far
    /// outside, huge, infinite and NaN.
    #[test]
    fn float_cell_index_is_the_integer_one() {
        let mapper = CellMapper::<32, 16, 8> {
            min: Vec3::new(-3.0, 0.0, 100.0),
            inv_cell: Vec3::new(0.25, 1.5, 1.0 / 3.0),
        };
        const { assert!(CellMapper::<32, 16, 8>::FLOAT_INDEX) };
        let mut coords = std::vec![
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            -1.0e-30,
            1.0e30,
            -1.0e30,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            8_388_608.0,
            12_582_912.0,
            -12_582_912.0,
        ];
        // Every cell face of each axis, and the floats either side of it.
        for k in -40i32..=40 {
            for (min, inv) in [(-3.0f32, 0.25f32), (0.0, 1.5), (100.0, 1.0 / 3.0)] {
                let c = min + k as f32 / inv;
                coords.extend([
                    c,
                    f32::from_bits(c.to_bits() + 1),
                    f32::from_bits(c.to_bits().wrapping_sub(1)),
                ]);
                coords.push(c + 0.5 / inv);
            }
        }
        let mut checked = 0;
        for &x in &coords {
            for &y in coords.iter().step_by(7) {
                for &z in coords.iter().step_by(11) {
                    let p = Vec3::new(x, y, z);
                    let (inside, index) = mapper.cell(p);
                    let (inside_f, index_f) = mapper.cell_f32(p);
                    assert_eq!(inside, inside_f, "{p:?}");
                    if inside {
                        assert_eq!(index, index_f, "{p:?}");
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 100_000, "{checked}");
    }
}
