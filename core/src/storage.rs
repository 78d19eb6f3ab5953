//! Caller-owned storage for the pipeline's per-cell data.
//!
//! The pipeline never allocates. It works in tables that the caller hands in, either as
//! slices ([`Storage::new`], smoltcp-style) or as one fixed-capacity value
//! ([`FixedStorage`], heapless-style) that can live in a `static`, on the stack or in a box:
//!
//! | table | length | bytes each | what |
//! |---|---|---|---|
//! | position table | `Grid::POSITION_CELLS` | 12 | per position cell, lower bounds on the squared distances to the nearest and second-nearest objects, and the nearest one's index |
//! | cell table | any (a hash table) | 20 | per *occupied* 5-D cell near an object: its cone's thresholds |
//! | object pool | any | 8 | per (cell, object) pair: the travel a particle needs to reach the object, and how fast the cell's directions approach it |
//! | plane table (optional, [`Storage::with_planes`]) | `Grid::POSITION_CELLS` or 0 | 16 | per position cell, a plane with its nearest object behind it |
//!
//! Nothing scales with the number of 5-D cells (2,097,152 for the paper's grid): only the
//! cells that hold particles *near* an object get an entry, and the caller chooses how many
//! may. When the cell table is 7/8 full, or the pool cannot take a cell's list, the
//! particles concerned take the exact path (or test every object) and are counted, never
//! dropped. The tables age: when either is 3/4 of the way to full, the next step evicts the
//! entries nobody used for longest ([`crate::Pipeline::begin_frame`]), so a long-running
//! effect that moves on to other regions keeps finding room; [`crate::StepStats`] reports
//! the evictions and how full both tables are. The paper's configuration with [`PaperStorage`] uses 48 KiB + 320 KiB + 256 KiB + 64 KiB.

use crate::grid::Grid;
use core::sync::atomic::{AtomicU32, Ordering};

/// Key of an empty cell-table slot.
pub(crate) const EMPTY: u32 = u32::MAX;

/// One position cell's distance bounds (12 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionEntry {
    /// Squared lower bound on the distance from the cell to the nearest object.
    pub(crate) near_sq: f32,
    /// Squared lower bound on the distance from the cell to every other object.
    pub(crate) second_sq: f32,
    /// Index of the nearest object.
    pub(crate) nearest: u16,
}

impl PositionEntry {
    /// An unused entry, for initialising storage.
    pub const EMPTY: PositionEntry = PositionEntry {
        near_sq: 0.0,
        second_sq: 0.0,
        nearest: 0,
    };
}

impl Default for PositionEntry {
    fn default() -> Self {
        PositionEntry::EMPTY
    }
}

/// One position cell's plane (16 bytes): its nearest object lies behind
/// `normal · x = offset`, the offset raised by the particle radius and a rounding margin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneEntry {
    pub(crate) normal: glam::Vec3,
    pub(crate) offset: f32,
}

impl PlaneEntry {
    /// An unused entry (no plane: nothing is in front of it), for initialising storage.
    pub const EMPTY: PlaneEntry = PlaneEntry {
        normal: glam::Vec3::ZERO,
        offset: f32::INFINITY,
    };
}

impl Default for PlaneEntry {
    fn default() -> Self {
        PlaneEntry::EMPTY
    }
}

/// One slot of the cell table (20 bytes).
#[derive(Debug)]
pub struct CellEntry {
    pub(crate) key: u32,
    /// Smallest travel that can reach any listed object.
    pub(crate) t_min: f32,
    pub(crate) start: u32,
    pub(crate) len: u16,
    /// The list did not fit the pool: test every object.
    pub(crate) all: bool,
    /// Last frame this cell was occupied (for statistics; atomic so that parallel readers
    /// can share the table).
    pub(crate) stamp: AtomicU32,
}

impl CellEntry {
    /// An empty slot, for initialising storage (`[CellEntry::EMPTY; N]`: each use is a fresh
    /// value, which is what the atomic stamp needs).
    #[allow(clippy::declare_interior_mutable_const)]
    pub const EMPTY: CellEntry = CellEntry {
        key: EMPTY,
        t_min: 0.0,
        start: 0,
        len: 0,
        all: false,
        stamp: AtomicU32::new(0),
    };

    /// Mark occupied in frame `frame`; true if this is the first mark of that frame.
    #[inline]
    pub(crate) fn touch(&self, frame: u32) -> bool {
        self.stamp.load(Ordering::Relaxed) != frame
            && self.stamp.swap(frame, Ordering::Relaxed) != frame
    }
}

impl Default for CellEntry {
    fn default() -> Self {
        CellEntry::EMPTY
    }
}

/// One object of a cell's list (8 bytes): the travel a particle of the cell needs to reach
/// the object, and the rate at which the cell's directions can approach it.
///
/// A particle at `p` with travel `t` (`|v dt|`) is tested against the object only if
/// `t >= threshold` *and* `t · rate >= dist(p) - pad`, where `dist(p)` is the object's own
/// per-particle bound ([`crate::shape::Shape::point_distance_bound`]) and `pad` the particle
/// radius plus a rounding margin (see [`crate::pipeline`], "Why this is sound"). The rate is
/// [`crate::shape::Shape::approach_rate`] for the cell's directions, rounded up to a multiple
/// of 1/65535, so the test stays conservative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoolEntry {
    pub(crate) threshold: f32,
    pub(crate) object: u16,
    /// [`PoolEntry::rate`] times 65535, rounded up.
    pub(crate) rate: u16,
}

// The documented size (and `FixedStorage::BYTES`) rest on it.
const _: () = assert!(core::mem::size_of::<PoolEntry>() == 8);

impl PoolEntry {
    /// An unused entry, for initialising storage.
    pub const EMPTY: PoolEntry = PoolEntry {
        threshold: 0.0,
        object: 0,
        rate: u16::MAX,
    };

    /// The object index.
    #[inline]
    #[must_use]
    pub fn object(&self) -> usize {
        self.object as usize
    }

    /// The travel (world units) a particle of the cell needs before it can reach the object.
    #[inline]
    #[must_use]
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// An upper bound on how fast (per unit of travel, in `[0, 1]`) a particle of the cell
    /// can close its distance to the object.
    #[inline]
    #[must_use]
    pub fn rate(&self) -> f32 {
        f32::from(self.rate) * (1.0 / 65535.0)
    }

    /// `rate` (in `[0, 1]`) as stored: times 65535, rounded up (1 for NaN or above 1).
    #[inline]
    pub(crate) fn quantize_rate(rate: f32) -> u16 {
        if !(rate < 1.0) {
            return u16::MAX;
        }
        if !(rate > 0.0) {
            return 0;
        }
        // `q / 65535` rounds to within a relative 6e-8 of the quotient; the extra 1e-6 keeps
        // the stored rate at or above `rate` after that rounding.
        let q = libm::ceilf(rate * (65535.0 * (1.0 + 1.0e-6)));
        if q >= 65535.0 {
            u16::MAX
        } else {
            q as u16
        }
    }

    /// Whether a particle at `p` with travel `travel` may reach the listed object: its travel
    /// reaches the threshold, and the object's per-particle bound, less `pad`, does not
    /// exceed what the travel can close at the cell's rate. `NaN` anywhere reads "may reach".
    #[inline(always)]
    pub(crate) fn reaches<S: crate::scene::Scene + ?Sized>(
        &self,
        scene: &S,
        p: glam::Vec3,
        travel: f32,
        pad: f32,
    ) -> bool {
        if !(self.threshold <= travel) {
            return false;
        }
        let dist = scene.point_distance_bound(self.object(), p);
        !(dist - (pad + travel * 1.0e-5) > travel * self.rate())
    }
}

/// The tables, borrowed from the caller.
#[derive(Debug)]
pub struct Storage<'a> {
    pub(crate) near: &'a mut [PositionEntry],
    pub(crate) cells: &'a mut [CellEntry],
    pub(crate) pool: &'a mut [PoolEntry],
    pub(crate) planes: &'a mut [PlaneEntry],
}

impl<'a> Storage<'a> {
    /// Storage from caller slices; `near` must hold at least `Grid::POSITION_CELLS` values
    /// (checked by [`crate::Pipeline::new`]). Their contents are overwritten.
    #[must_use]
    pub fn new(
        near: &'a mut [PositionEntry],
        cells: &'a mut [CellEntry],
        pool: &'a mut [PoolEntry],
    ) -> Self {
        Storage {
            near,
            cells,
            pool,
            planes: &mut [],
        }
    }

    /// Add the plane table: one [`PlaneEntry`] per position cell (at least
    /// `Grid::POSITION_CELLS`, checked by [`crate::Pipeline::new`]; its contents are
    /// overwritten). With it, a particle near only its cell's nearest object is first tested
    /// against a plane that has the object behind it (two dot products), and takes the exact
    /// test only if its step crosses the plane. Without it (the default of
    /// [`Storage::new`]) every such particle takes the exact test; the results are the same
    /// bits either way, only the cost differs.
    #[must_use]
    pub fn with_planes(mut self, planes: &'a mut [PlaneEntry]) -> Self {
        self.planes = planes;
        self
    }

    /// Bytes the tables occupy.
    #[must_use]
    pub fn bytes(&self) -> usize {
        core::mem::size_of_val(self.near)
            + core::mem::size_of_val(self.cells)
            + core::mem::size_of_val(self.pool)
            + core::mem::size_of_val(self.planes)
    }
}

/// Fixed-capacity storage: `P` position cells, `C` cell-table slots, `L` pool entries and `Q`
/// plane entries (`0`, the default: no plane table, or `P`: see [`Storage::with_planes`]; a
/// plane table of another length is refused by [`crate::Pipeline::new`]).
#[derive(Debug)]
pub struct FixedStorage<const P: usize, const C: usize, const L: usize, const Q: usize = 0> {
    near: [PositionEntry; P],
    cells: [CellEntry; C],
    pool: [PoolEntry; L],
    planes: [PlaneEntry; Q],
}

/// Storage for [`crate::PaperGrid`]: 4,096 position cells with their planes, 16,384 cell
/// slots, 32,768 pairs.
pub type PaperStorage = FixedStorage<4096, 16384, 32768, 4096>;

impl<const P: usize, const C: usize, const L: usize, const Q: usize> FixedStorage<P, C, L, Q> {
    /// Empty storage (a `const fn`, so it can initialise a `static`).
    #[must_use]
    pub const fn new() -> Self {
        FixedStorage {
            near: [PositionEntry::EMPTY; P],
            cells: [CellEntry::EMPTY; C],
            pool: [PoolEntry::EMPTY; L],
            planes: [PlaneEntry::EMPTY; Q],
        }
    }

    /// Borrow as [`Storage`] (with its plane table if `Q > 0`).
    pub fn as_storage(&mut self) -> Storage<'_> {
        Storage::new(&mut self.near, &mut self.cells, &mut self.pool).with_planes(&mut self.planes)
    }

    /// Borrow as [`Storage`] for `grid`, with the sizes checked when the program compiles:
    /// the position table must hold the grid's [`Grid::POSITION_CELLS`], and a plane table
    /// (`Q > 0`) as many. [`FixedStorage::as_storage`] leaves that check to
    /// [`crate::Pipeline::new`] ([`crate::ConfigError::StorageTooSmall`]); this one cannot
    /// fail at run time. The cell table and the pool may have any length: a full one sends
    /// the cells that do not fit to the exact path, counted in [`crate::StepStats`].
    ///
    /// ```
    /// use glam::Vec3;
    /// use pentagrid::{Aabb, Conversion, DirectionWindow, FixedStorage, Grid};
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
    ///     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut tables = Box::new(FixedStorage::<512, 1024, 4096, 512>::new());
    /// let storage = tables.for_grid(&grid);
    /// assert_eq!(storage.bytes(), FixedStorage::<512, 1024, 4096, 512>::BYTES);
    /// ```
    ///
    /// A position table too short for the grid does not compile:
    ///
    /// ```compile_fail
    /// use glam::Vec3;
    /// use pentagrid::{Aabb, Conversion, DirectionWindow, FixedStorage, Grid};
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
    ///     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut tables = Box::new(FixedStorage::<256, 1024, 4096>::new());
    /// let storage = tables.for_grid(&grid);
    /// ```
    ///
    /// Nor does a plane table of the wrong length:
    ///
    /// ```compile_fail
    /// use glam::Vec3;
    /// use pentagrid::{Aabb, Conversion, DirectionWindow, FixedStorage, Grid};
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
    ///     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut tables = Box::new(FixedStorage::<512, 1024, 4096, 64>::new());
    /// let storage = tables.for_grid(&grid);
    /// ```
    pub fn for_grid<
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
    >(
        &mut self,
        _grid: &Grid<NX, NY, NZ, NU, NV>,
    ) -> Storage<'_> {
        const {
            assert!(
                P >= Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS,
                "the position table is shorter than the grid's position cells"
            );
            assert!(
                Q == 0 || Q >= Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS,
                "the plane table is shorter than the grid's position cells"
            );
        }
        self.as_storage()
    }

    /// Bytes this storage occupies.
    pub const BYTES: usize = P * core::mem::size_of::<PositionEntry>()
        + C * core::mem::size_of::<CellEntry>()
        + L * 8
        + Q * core::mem::size_of::<PlaneEntry>();
}

impl<const P: usize, const C: usize, const L: usize, const Q: usize> Default
    for FixedStorage<P, C, L, Q>
{
    fn default() -> Self {
        Self::new()
    }
}

/// Storage on the heap, sized at run time (feature `alloc`): `position_cells` position
/// entries with as many plane entries, `cell_slots` cell-table slots and `pool_entries` pool
/// entries, each a boxed slice. The one heap-owned form of [`Storage`] for programs and
/// tests that size their tables from a scene or a command line; [`FixedStorage`] is the
/// no-alloc form.
///
/// ```
/// use pentagrid::{HeapStorage, PaperGrid};
/// let mut tables = HeapStorage::new(PaperGrid::POSITION_CELLS, 16_384, 32_768);
/// assert_eq!(tables.bytes(), tables.as_storage().bytes());
/// assert_eq!(tables.bytes(), pentagrid::PaperStorage::BYTES);
/// ```
#[cfg(feature = "alloc")]
#[derive(Debug)]
pub struct HeapStorage {
    near: alloc::boxed::Box<[PositionEntry]>,
    cells: alloc::boxed::Box<[CellEntry]>,
    pool: alloc::boxed::Box<[PoolEntry]>,
    planes: alloc::boxed::Box<[PlaneEntry]>,
}

#[cfg(feature = "alloc")]
impl HeapStorage {
    /// Empty tables of the given lengths (the plane table as long as the position table).
    #[must_use]
    pub fn new(position_cells: usize, cell_slots: usize, pool_entries: usize) -> HeapStorage {
        HeapStorage {
            near: (0..position_cells).map(|_| PositionEntry::EMPTY).collect(),
            cells: (0..cell_slots).map(|_| CellEntry::EMPTY).collect(),
            pool: (0..pool_entries).map(|_| PoolEntry::EMPTY).collect(),
            planes: (0..position_cells).map(|_| PlaneEntry::EMPTY).collect(),
        }
    }

    /// Borrow as [`Storage`], with the plane table.
    pub fn as_storage(&mut self) -> Storage<'_> {
        Storage::new(&mut self.near, &mut self.cells, &mut self.pool).with_planes(&mut self.planes)
    }

    /// Borrow as [`Storage`] without the plane table (the same bits, another cost).
    pub fn without_planes(&mut self) -> Storage<'_> {
        Storage::new(&mut self.near, &mut self.cells, &mut self.pool)
    }

    /// Bytes the tables occupy.
    #[must_use]
    pub fn bytes(&self) -> usize {
        core::mem::size_of_val(&*self.near)
            + core::mem::size_of_val(&*self.cells)
            + core::mem::size_of_val(&*self.pool)
            + core::mem::size_of_val(&*self.planes)
    }
}
