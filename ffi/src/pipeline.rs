//! Pipelines configured at run time, and their steps.
//!
//! The core's grid dimensions are compile-time constants; a [`PgPipeline`] holds one of a
//! fixed set of instantiations ([`pg_supported_grid`]: the same four as the program's scene
//! files) behind the handle, chosen by [`PgPipelineConfig::grid`], and refuses any other
//! with [`PG_ERR_UNSUPPORTED_GRID`].
//!
//! # Storage
//! The core works in caller storage and never allocates. This layer is the caller: when a
//! pipeline is created it allocates, on the heap, a copy of the scene and the core's tables,
//! sized from the configuration (the position table and, with `plane_table`, the plane table
//! have one entry per position cell of the grid; the cell table `cell_slots` entries, the
//! object pool `pool_entries`), and hands them to the core's pipeline for its whole life.
//! They are freed with the pipeline. Allocating here rather than taking memory from C keeps
//! the core's table types (which hold atomics and private invariants) out of the ABI.

use crate::{
    config_status, guard, non_null, step_status, write_out, PgStatus, PgVec3, PG_ERR_BAD_LENGTH,
    PG_ERR_INVALID_ENUM, PG_ERR_MISALIGNED, PG_ERR_OUT_OF_MEMORY, PG_ERR_OUT_OF_RANGE,
    PG_ERR_OVERLAP, PG_ERR_POISONED, PG_ERR_UNSUPPORTED_GRID, PG_MAX_EVENTS, PG_MAX_TABLE_ENTRIES,
};
use crate::{PgScene, PG_ERR_TOO_MANY_OBJECTS};
use core::mem::{align_of, size_of, ManuallyDrop};
use glam::Vec3;
use pentagrid::shape::AnyShape;
use pentagrid::{
    Aabb, CellEntry, ClearanceKey, Collider, Conversion, Culling, DirectionWindow, EventBuffer,
    Fate, FreeBall, Grid, GridJob, HitEvent, NoEvents, Particles, Pipeline, PlaneEntry, PoolEntry,
    PositionEntry, Settings, StepError, StepStats, Storage, Strategy, MAX_OBJECTS,
};

/// How directions are binned: one of the `PG_CONVERSION_*` values.
pub type PgConversion = u32;
/// `libm`'s `atan2f`, `sinf` and `cosf`.
pub const PG_CONVERSION_PRECISE: PgConversion = 0;
/// The core's polynomial approximations (within 2.5e-5 radians).
pub const PG_CONVERSION_FAST: PgConversion = 1;

/// How a cell's cone is tested against the scene: one of the `PG_CULLING_*` values.
pub type PgCulling = u32;
/// Provably safe bounds: never misses a collision the brute-force reference finds.
pub const PG_CULLING_CONSERVATIVE: PgCulling = 0;
/// The paper's method: `rays` sampled rays per cone, distances lowered by `error_factor`.
pub const PG_CULLING_SAMPLED: PgCulling = 1;

/// How a pipeline steps its particles: one of the `PG_STRATEGY_*` values.
pub type PgStrategy = u32;
/// The core chooses from the scene: no grid for a few cheap shapes, else the grid.
pub const PG_STRATEGY_AUTO: PgStrategy = 0;
/// The tables and the 5-D cells, with the configured culling.
pub const PG_STRATEGY_GRID: PgStrategy = 1;
/// No grid: every particle screened against every object, exact tests for the rest (the
/// brute force's bits, whatever the culling).
pub const PG_STRATEGY_DIRECT: PgStrategy = 2;

/// What became of a particle at a hit: one of the `PG_FATE_*` values.
pub type PgFate = u32;
/// It bounced or slid and moves on.
pub const PG_FATE_BOUNCED: PgFate = 0;
/// It stuck to the surface.
pub const PG_FATE_STUCK: PgFate = 1;
/// It was killed.
pub const PG_FATE_KILLED: PgFate = 2;
/// It entered a trigger and passed on, its motion untouched.
pub const PG_FATE_PASSED: PgFate = 3;

/// The grid's dimensions: `nx × ny × nz` position cells times `nu × nv` direction cells.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PgGridDims {
    /// Position cells along x.
    pub nx: u32,
    /// Position cells along y.
    pub ny: u32,
    /// Position cells along z.
    pub nz: u32,
    /// Direction cells in azimuth.
    pub nu: u32,
    /// Direction cells in elevation.
    pub nv: u32,
}

pentagrid::grid_sizes! {
    /// The grids a pipeline can be built with, in [`pg_supported_grid`]'s order: the one list
    /// the handle's instantiations come from.
    Supported = [
        [8, 8, 8, 16, 8],
        [16, 16, 16, 32, 16],
        [32, 32, 32, 32, 16],
        [32, 32, 32, 64, 32],
    ]
}

/// A size of [`Supported::SIZES`] as the C type (every dimension is at most 64).
const fn dims(s: [usize; 5]) -> PgGridDims {
    PgGridDims {
        nx: s[0] as u32,
        ny: s[1] as u32,
        nz: s[2] as u32,
        nu: s[3] as u32,
        nv: s[4] as u32,
    }
}

/// The number of supported grid sizes.
#[no_mangle]
pub extern "C" fn pg_supported_grid_count() -> usize {
    Supported::SIZES.len()
}

/// Supported grid size number `index` (from 0 to [`pg_supported_grid_count`] − 1) into
/// `*out`: 8×8×8 × 16×8, 16×16×16 × 32×16 (the paper's), 32×32×32 × 32×16 and
/// 32×32×32 × 64×32. [`PG_ERR_OUT_OF_RANGE`] past the end.
///
/// # Safety
/// `out` must be NULL (an error) or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn pg_supported_grid(index: usize, out: *mut PgGridDims) -> PgStatus {
    guard(|| {
        non_null(out)?;
        let d = dims(*Supported::SIZES.get(index).ok_or(PG_ERR_OUT_OF_RANGE)?);
        // SAFETY: non-NULL and valid for a write (caller's contract).
        unsafe { write_out(out, d) };
        Ok(())
    })
}

/// A pipeline's configuration. Start from [`pg_pipeline_config_default`], then set at least
/// the bounds.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PgPipelineConfig {
    /// The grid's dimensions: one of the supported sizes ([`pg_supported_grid`]).
    pub grid: PgGridDims,
    /// The grid's world bounds, lower corner (finite, below `bounds_max` on every axis).
    pub bounds_min: PgVec3,
    /// The grid's world bounds, upper corner.
    pub bounds_max: PgVec3,
    /// The direction window's base direction (any non-zero length).
    pub window_base: PgVec3,
    /// The window's half-width in azimuth, radians, in `(0, pi]`.
    pub azimuth_half: f32,
    /// The window's half-width in elevation, radians, in `(0, pi/2]`. With `pi` and `pi/2`
    /// (the default) the window is the whole sphere of directions.
    pub elevation_half: f32,
    /// A `PG_CONVERSION_*` value.
    pub conversion: PgConversion,
    /// A `PG_CULLING_*` value.
    pub culling: PgCulling,
    /// Sampled culling: rays per cone, 1 to 1,024.
    pub rays: u32,
    /// Sampled culling: fraction each sampled distance is lowered by, in `[0, 1)`.
    pub error_factor: f32,
    /// Most hits resolved per particle per step (0 is taken as 1, as in the core).
    pub max_bounces: u32,
    /// Non-zero: a particle that can reach only its cell's nearest object is tested against
    /// it directly (exact either way; the core's default). Zero: as in the paper.
    pub nearest_shortcut: u32,
    /// The largest particle radius the pipeline is built for (finite, `>= 0`; 0: points).
    pub max_radius: f32,
    /// Cell-table slots (at most [`PG_MAX_TABLE_ENTRIES`]; 20 bytes each).
    pub cell_slots: u32,
    /// Object-pool entries (at most [`PG_MAX_TABLE_ENTRIES`]; 8 bytes each).
    pub pool_entries: u32,
    /// Non-zero: allocate the plane table (16 bytes per position cell), which lets particles
    /// near one object skip its exact test; the results are the same bits either way.
    pub plane_table: u32,
    /// A `PG_STRATEGY_*` value (default [`PG_STRATEGY_AUTO`]).
    pub strategy: PgStrategy,
}

/// The default configuration: the paper's grid (16×16×16 × 32×16), **empty bounds (to be
/// set)**, the whole sphere of directions around +Y, precise conversion, conservative
/// culling (with 16 rays and error factor 0.1 should sampled culling be chosen), 4 bounces,
/// the nearest-object shortcut, points, the paper's storage: 16,384 cell slots, 32,768
/// pool entries and the plane table, and the strategy the core chooses.
#[no_mangle]
pub extern "C" fn pg_pipeline_config_default() -> PgPipelineConfig {
    PgPipelineConfig {
        // The paper's, second in the list.
        grid: dims(Supported::SIZES[1]),
        bounds_min: PgVec3::default(),
        bounds_max: PgVec3::default(),
        window_base: PgVec3 {
            x: 0.0,
            y: 1.0,
            z: 0.0,
        },
        azimuth_half: core::f32::consts::PI,
        elevation_half: core::f32::consts::FRAC_PI_2,
        conversion: PG_CONVERSION_PRECISE,
        culling: PG_CULLING_CONSERVATIVE,
        rays: 16,
        error_factor: 0.1,
        max_bounces: 4,
        nearest_shortcut: 1,
        max_radius: 0.0,
        cell_slots: 16_384,
        pool_entries: 32_768,
        plane_table: 1,
        strategy: PG_STRATEGY_AUTO,
    }
}

/// The particles of a step: arrays used in place during the call. Make one with
/// [`pg_particles`], which sets the defaults of the optional fields.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PgParticles {
    /// `3 * count` floats, `x, y, z` per particle; read and written.
    pub positions: *mut f32,
    /// `3 * count` floats, `x, y, z` per particle; read and written.
    pub velocities: *mut f32,
    /// Number of particles (at most `UINT32_MAX`); the arrays may be NULL when it is 0.
    pub count: usize,
    /// Every particle's radius (finite, `>= 0`, at most the pipeline's `max_radius`).
    pub radius: f32,
    /// Collision layers the particles collide with (`UINT32_MAX`: every layer). Note that a
    /// zero-initialised struct has mask 0 and collides with nothing.
    pub mask: u32,
    /// NULL, or `count` remaining lifetimes in seconds (shortened or zeroed by contacts).
    pub life: *mut f32,
    /// NULL, or `count` free balls carried from step to step (keep them with the particles;
    /// zeroed memory is a valid start): a particle that stays inside its ball moves without
    /// a table read, with the bits of a step without balls (see the core's `clearance`
    /// module). Needs `clearance_key`.
    pub balls: *mut PgFreeBall,
    /// NULL when `balls` is; else the key of the tables the balls were built from, kept
    /// with them (0 to start): a step by another pipeline forgets the balls first.
    pub clearance_key: *mut u64,
}

/// One particle's free ball (opaque: four floats, the core's `FreeBall`). All zeros holds
/// nothing, the state to start from.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PgFreeBall {
    /// The ball: its centre's `x, y, z` and its squared radius.
    pub data: [f32; 4],
}

// The cast of `PgFreeBall` arrays to the core's `FreeBall` relies on the same layout.
const _: () = assert!(
    size_of::<PgFreeBall>() == size_of::<FreeBall>()
        && align_of::<PgFreeBall>() == align_of::<FreeBall>()
        && size_of::<u64>() == size_of::<ClearanceKey>()
        && align_of::<u64>() == align_of::<ClearanceKey>()
);

/// A particle view over `count` positions and velocities (`3 * count` floats each): points
/// (radius 0), every layer, no lifetimes.
#[no_mangle]
pub extern "C" fn pg_particles(
    positions: *mut f32,
    velocities: *mut f32,
    count: usize,
) -> PgParticles {
    PgParticles {
        positions,
        velocities,
        count,
        radius: 0.0,
        mask: u32::MAX,
        life: core::ptr::null_mut(),
        balls: core::ptr::null_mut(),
        clearance_key: core::ptr::null_mut(),
    }
}

/// What one step did: the core's step statistics. Every particle is counted in exactly one
/// of `invalid`, `far`, `nearest_only`, `culled`, `candidates`, `out_of_bounds`,
/// `out_of_window`, `over_capacity`, `screened` and `exhaustive`, whose sum is `particles`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PgStepStats {
    /// Particles handed to the step.
    pub particles: u64,
    /// Particles with a NaN or infinite component: left unchanged.
    pub invalid: u64,
    /// Particles whose travel is below their position cell's distance to every object.
    pub far: u64,
    /// Particles that can reach only their cell's nearest object: tested against it alone.
    pub nearest_only: u64,
    /// Of the `nearest_only` ones, those that stayed in front of their cell's plane.
    pub plane_culled: u64,
    /// Particles culled by their 5-D cell's cone.
    pub culled: u64,
    /// Particles tested against their cell's object list.
    pub candidates: u64,
    /// Particles outside the grid bounds: tested against every object.
    pub out_of_bounds: u64,
    /// Particles heading outside the direction window: tested against every object.
    pub out_of_window: u64,
    /// Particles whose cell did not fit the cell table: tested against every object.
    pub over_capacity: u64,
    /// Distinct 5-D cells holding particles near an object.
    pub occupied_cells: u64,
    /// Cells whose cone was computed this step.
    pub new_cells: u64,
    /// Cells whose object list did not fit the pool.
    pub pool_overflows: u64,
    /// Segment-versus-object exact tests.
    pub object_tests: u64,
    /// Particles that hit at least one object.
    pub collisions: u64,
    /// Hits in all.
    pub hits: u64,
    /// Particles killed by a contact.
    pub killed: u64,
    /// Particles that stuck to a surface.
    pub stuck: u64,
    /// Cell entries evicted at the start of the step (the cell table's ageing).
    pub cells_evicted: u64,
    /// Cell-table entries held at the end of the step.
    pub cells_held: u64,
    /// Object-pool entries held at the end of the step.
    pub pool_held: u64,
    /// Particles the direct strategy's screen cleared: moved without an exact test.
    pub screened: u64,
    /// Particles the direct strategy's screen did not clear: tested against every object.
    pub exhaustive: u64,
    /// Trigger entries (not counted in `hits` or `collisions`).
    pub trigger_hits: u64,
    /// Of the `far` particles, those their free ball cleared (no table read).
    pub carried: u64,
}

impl From<StepStats> for PgStepStats {
    fn from(s: StepStats) -> PgStepStats {
        PgStepStats {
            particles: s.particles,
            invalid: s.invalid,
            far: s.far,
            nearest_only: s.nearest_only,
            plane_culled: s.plane_culled,
            culled: s.culled,
            candidates: s.candidates,
            out_of_bounds: s.out_of_bounds,
            out_of_window: s.out_of_window,
            over_capacity: s.over_capacity,
            occupied_cells: s.occupied_cells,
            new_cells: s.new_cells,
            pool_overflows: s.pool_overflows,
            object_tests: s.object_tests,
            collisions: s.collisions,
            hits: s.hits,
            killed: s.killed,
            stuck: s.stuck,
            cells_evicted: s.cells_evicted,
            cells_held: s.cells_held,
            pool_held: s.pool_held,
            screened: s.screened,
            exhaustive: s.exhaustive,
            trigger_hits: s.trigger_hits,
            carried: s.carried,
        }
    }
}

/// One resolved hit.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PgHitEvent {
    /// Index of the particle in the step's arrays.
    pub particle: u32,
    /// Index of the object hit (its order of addition to the scene).
    pub object: u32,
    /// Which hit of this particle in this step (0 for the first).
    pub bounce: u32,
    /// A `PG_FATE_*` value.
    pub fate: PgFate,
    /// Where the particle met the surface.
    pub point: PgVec3,
    /// Outward unit normal of the surface there.
    pub normal: PgVec3,
    /// Velocity just before the hit.
    pub velocity_before: PgVec3,
    /// Velocity just after the response.
    pub velocity_after: PgVec3,
    /// Time of impact since the start of the step, seconds.
    pub time: f32,
}

impl From<&HitEvent> for PgHitEvent {
    fn from(e: &HitEvent) -> PgHitEvent {
        PgHitEvent {
            particle: e.particle,
            object: e.object,
            bounce: e.bounce,
            fate: match e.fate {
                Fate::Bounced => PG_FATE_BOUNCED,
                Fate::Stuck => PG_FATE_STUCK,
                Fate::Killed => PG_FATE_KILLED,
                Fate::Passed => PG_FATE_PASSED,
            },
            point: e.point.into(),
            normal: e.normal.into(),
            velocity_before: e.velocity_before.into(),
            velocity_after: e.velocity_after.into(),
            time: e.time,
        }
    }
}

/// How full a pipeline's tables are, and their size.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PgTableUsage {
    /// Position cells of the grid (the position table's length).
    pub position_cells: usize,
    /// Cell-table entries held.
    pub cells_used: usize,
    /// Cell-table slots (new entries are refused above 7/8 of them).
    pub cells_capacity: usize,
    /// Object-pool entries held.
    pub pool_used: usize,
    /// Object-pool entries.
    pub pool_capacity: usize,
    /// Bytes of the tables and of the pipeline's copy of the scene.
    pub storage_bytes: usize,
}

/// The core's scene type behind every pipeline.
type CoreScene = &'static [Collider<AnyShape>];

/// The heap memory a pipeline borrows: each field comes from `Box::into_raw` (an empty box
/// until filled) and is freed by `Drop`. While a pipeline built on them lives, these
/// pointers are not used; [`Owned`] drops its pipeline first.
struct Tables {
    scene: *mut [Collider<AnyShape>],
    near: *mut [PositionEntry],
    cells: *mut [CellEntry],
    pool: *mut [PoolEntry],
    planes: *mut [PlaneEntry],
}

// SAFETY: `Tables` owns its allocations exclusively, as boxes would (nothing else points to
// them but the pipeline it travels with), and the tables hold plain data and atomics: moving
// it to another thread moves that ownership, nothing thread-affine.
unsafe impl Send for Tables {}

/// `n` values of `fill()` on the heap, or [`PG_ERR_OUT_OF_MEMORY`].
fn boxed<T>(n: usize, fill: impl FnMut() -> T) -> Result<*mut [T], PgStatus> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| PG_ERR_OUT_OF_MEMORY)?;
    v.resize_with(n, fill);
    Ok(Box::into_raw(v.into_boxed_slice()))
}

fn empty<T>() -> *mut [T] {
    Box::into_raw(Box::<[T]>::default())
}

impl Tables {
    /// A copy of `scene` and the tables, allocated (freed again if one allocation fails).
    fn new(
        scene: &[Collider<AnyShape>],
        near: usize,
        cells: usize,
        pool: usize,
        planes: usize,
    ) -> Result<Tables, PgStatus> {
        let mut t = Tables {
            scene: empty(),
            near: empty(),
            cells: empty(),
            pool: empty(),
            planes: empty(),
        };
        let mut i = 0;
        t.scene = boxed(scene.len(), || {
            let c = scene[i];
            i += 1;
            c
        })?;
        t.near = boxed(near, || PositionEntry::EMPTY)?;
        t.cells = boxed(cells, || CellEntry::EMPTY)?;
        t.pool = boxed(pool, || PoolEntry::EMPTY)?;
        t.planes = boxed(planes, || PlaneEntry::EMPTY)?;
        Ok(t)
    }

    /// The scene and the storage, borrowed for the pipeline's life.
    ///
    /// # Safety
    /// Call once per `Tables`, and drop everything built on the returned references before
    /// the `Tables` (which frees their memory).
    unsafe fn borrow(&self) -> (CoreScene, Storage<'static>) {
        // SAFETY: each pointer comes from `Box::into_raw` (valid, aligned, initialised, not
        // aliased: nothing else refers to the memory) and is freed only by `Drop`, after the
        // references made here are gone (this function's contract). One reference is made
        // per pointer, so the mutable ones are unique.
        unsafe {
            (
                &*self.scene,
                Storage::new(&mut *self.near, &mut *self.cells, &mut *self.pool)
                    .with_planes(&mut *self.planes),
            )
        }
    }
}

impl Drop for Tables {
    fn drop(&mut self) {
        // SAFETY: each pointer comes from `Box::into_raw` of a boxed slice of its type, is
        // freed only here, and no reference to its memory is alive any more (see `Owned`).
        unsafe {
            drop(Box::from_raw(self.scene));
            drop(Box::from_raw(self.near));
            drop(Box::from_raw(self.cells));
            drop(Box::from_raw(self.pool));
            drop(Box::from_raw(self.planes));
        }
    }
}

/// A core pipeline with the memory it borrows.
struct Owned<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize> {
    pipeline: ManuallyDrop<Pipeline<'static, CoreScene, NX, NY, NZ, NU, NV>>,
    tables: Tables,
}

impl<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize> Drop
    for Owned<NX, NY, NZ, NU, NV>
{
    fn drop(&mut self) {
        // SAFETY: dropped once, here, and never used again; the borrows of `tables` it holds
        // end before `tables` is dropped (after this function).
        unsafe { ManuallyDrop::drop(&mut self.pipeline) };
    }
}

/// A validated configuration, independent of the grid.
struct Checked {
    bounds: Aabb,
    window: DirectionWindow,
    conversion: Conversion,
    settings: Settings,
    cell_slots: usize,
    pool_entries: usize,
    planes: bool,
}

fn check(c: &PgPipelineConfig) -> Result<Checked, PgStatus> {
    let conversion = match c.conversion {
        PG_CONVERSION_PRECISE => Conversion::Precise,
        PG_CONVERSION_FAST => Conversion::Fast,
        _ => return Err(PG_ERR_INVALID_ENUM),
    };
    let culling = match c.culling {
        PG_CULLING_CONSERVATIVE => Culling::Conservative,
        PG_CULLING_SAMPLED => Culling::Sampled {
            rays: c.rays,
            error_factor: c.error_factor,
        },
        _ => return Err(PG_ERR_INVALID_ENUM),
    };
    if c.cell_slots > PG_MAX_TABLE_ENTRIES || c.pool_entries > PG_MAX_TABLE_ENTRIES {
        return Err(PG_ERR_BAD_LENGTH);
    }
    let settings = Settings::new(culling, c.max_bounces)
        .and_then(|s| s.with_max_radius(c.max_radius))
        .map_err(config_status)?
        .with_nearest_shortcut(c.nearest_shortcut != 0)
        .with_strategy(match c.strategy {
            PG_STRATEGY_AUTO => Strategy::Auto,
            PG_STRATEGY_GRID => Strategy::Grid,
            PG_STRATEGY_DIRECT => Strategy::Direct,
            _ => return Err(PG_ERR_INVALID_ENUM),
        });
    let window = DirectionWindow::around(c.window_base.into(), c.azimuth_half, c.elevation_half)
        .map_err(config_status)?;
    Ok(Checked {
        bounds: Aabb::new(c.bounds_min.into(), c.bounds_max.into()),
        window,
        conversion,
        settings,
        cell_slots: c.cell_slots as usize,
        pool_entries: c.pool_entries as usize,
        planes: c.plane_table != 0,
    })
}

impl<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>
    Owned<NX, NY, NZ, NU, NV>
{
    fn new(scene: &[Collider<AnyShape>], c: &Checked) -> Result<Self, PgStatus> {
        let grid = Grid::<NX, NY, NZ, NU, NV>::new(c.bounds, c.window, c.conversion)
            .map_err(config_status)?;
        let cells = Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS;
        let planes = if c.planes { cells } else { 0 };
        let tables = Tables::new(scene, cells, c.cell_slots, c.pool_entries, planes)?;
        // SAFETY: called once for these tables; the references go into `pipeline` only, which
        // `Owned`'s `Drop` drops before the tables (or, on error, they are dropped with the
        // failed call's arguments before `tables` goes out of scope).
        let (scene, storage) = unsafe { tables.borrow() };
        let pipeline = Pipeline::new(grid, scene, c.settings, storage).map_err(config_status)?;
        Ok(Owned {
            pipeline: ManuallyDrop::new(pipeline),
            tables,
        })
    }
}

/// What a handle asks of the pipeline it holds, whatever its grid: one virtual call per C
/// call, so the grid's constants stay compile-time inside each step.
trait Held: Send {
    fn step(
        &mut self,
        particles: &mut Particles<'_>,
        dt: f32,
        events: Option<&mut EventBuffer<'_>>,
    ) -> Result<StepStats, StepError>;
    fn clear_cells(&mut self);
    /// ((cells used, capacity), (pool used, capacity), position cells).
    fn usage(&self) -> ((usize, usize), (usize, usize), usize);
    /// Bytes of the tables and the scene copy.
    fn storage_bytes(&self) -> usize;
}

impl<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize> Held
    for Owned<NX, NY, NZ, NU, NV>
{
    fn step(
        &mut self,
        particles: &mut Particles<'_>,
        dt: f32,
        events: Option<&mut EventBuffer<'_>>,
    ) -> Result<StepStats, StepError> {
        match events {
            Some(buffer) => self.pipeline.step_with(particles, dt, &(), buffer),
            None => self.pipeline.step_with(particles, dt, &(), &mut NoEvents),
        }
    }

    fn clear_cells(&mut self) {
        self.pipeline.clear_cells();
    }

    fn usage(&self) -> ((usize, usize), (usize, usize), usize) {
        (
            self.pipeline.cells_used(),
            self.pipeline.pool_used(),
            self.tables.near.len(),
        )
    }

    fn storage_bytes(&self) -> usize {
        let t = &self.tables;
        t.scene.len() * size_of::<Collider<AnyShape>>()
            + t.near.len() * size_of::<PositionEntry>()
            + t.cells.len() * size_of::<CellEntry>()
            + t.pool.len() * size_of::<PoolEntry>()
            + t.planes.len() * size_of::<PlaneEntry>()
    }
}

/// Builds the pipeline of one of the [`Supported`] grids.
struct Build<'a> {
    scene: &'a [Collider<AnyShape>],
    checked: &'a Checked,
}

impl GridJob for Build<'_> {
    type Output = Result<Box<dyn Held>, PgStatus>;

    fn run<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
        self,
    ) -> Self::Output {
        Ok(Box::new(Owned::<NX, NY, NZ, NU, NV>::new(
            self.scene,
            self.checked,
        )?))
    }
}

/// A pipeline: an opaque handle ([`pg_pipeline_new`], [`pg_pipeline_free`]).
pub struct PgPipeline {
    held: Box<dyn Held>,
    /// Scratch for [`pg_pipeline_step_events`].
    events: Vec<HitEvent>,
    storage_bytes: usize,
    /// Set while a step runs; left set if it panicked.
    poisoned: bool,
}

impl PgPipeline {
    /// A pipeline over `scene` (copied) with configuration `config`.
    ///
    /// # Errors
    /// The status code of the first problem found.
    pub fn new(scene: &PgScene, config: &PgPipelineConfig) -> Result<PgPipeline, PgStatus> {
        let c = check(config)?;
        let scene = scene.colliders();
        if scene.len() > MAX_OBJECTS {
            return Err(PG_ERR_TOO_MANY_OBJECTS);
        }
        let g = config.grid;
        let size = [g.nx, g.ny, g.nz, g.nu, g.nv].map(|n| n as usize);
        let build = Build { scene, checked: &c };
        let held = Supported::run(size, build).ok_or(PG_ERR_UNSUPPORTED_GRID)??;
        let storage_bytes = held.storage_bytes();
        Ok(PgPipeline {
            held,
            events: Vec::new(),
            storage_bytes,
            poisoned: false,
        })
    }

    /// Step `particles` by `dt`, reporting hits to `events` (None: to nothing).
    fn step(
        &mut self,
        particles: &mut Particles<'_>,
        dt: f32,
        events: Option<&mut EventBuffer<'_>>,
    ) -> Result<StepStats, StepError> {
        self.held.step(particles, dt, events)
    }

    /// The table usage.
    #[must_use]
    pub fn usage(&self) -> PgTableUsage {
        let ((cells_used, cells_capacity), (pool_used, pool_capacity), position_cells) =
            self.held.usage();
        PgTableUsage {
            position_cells,
            cells_used,
            cells_capacity,
            pool_used,
            pool_capacity,
            storage_bytes: self.storage_bytes,
        }
    }
}

/// Create a pipeline over `scene` (copied: the scene may be changed or freed afterwards)
/// with configuration `config`, into `*out`. Allocates the pipeline's tables (see
/// [`PgTableUsage::storage_bytes`]) and computes the position table: O(position cells ×
/// objects).
///
/// # Safety
/// `scene` NULL or a live scene handle, not changed during the call; `config` NULL or a valid
/// `PgPipelineConfig`; `out` NULL or valid for writing a pointer.
#[no_mangle]
pub unsafe extern "C" fn pg_pipeline_new(
    scene: *const PgScene,
    config: *const PgPipelineConfig,
    out: *mut *mut PgPipeline,
) -> PgStatus {
    guard(|| {
        non_null(scene)?;
        non_null(config)?;
        non_null(out)?;
        // SAFETY: a live handle, only read during the call (caller's contract).
        let scene = unsafe { &*scene };
        // SAFETY: non-NULL and valid (caller's contract); plain data, validated by `new`.
        let config = unsafe { config.read() };
        let p = Box::into_raw(Box::new(PgPipeline::new(scene, &config)?));
        // SAFETY: non-NULL and valid for a write (caller's contract).
        unsafe { write_out(out, p) };
        Ok(())
    })
}

/// Free a pipeline (NULL is accepted and ignored).
///
/// # Safety
/// `pipeline` must be NULL or a live handle from [`pg_pipeline_new`], not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn pg_pipeline_free(pipeline: *mut PgPipeline) {
    let _ = guard(|| {
        if !pipeline.is_null() {
            // SAFETY: from `Box::into_raw` in `pg_pipeline_new`, freed once (caller's
            // contract).
            drop(unsafe { Box::from_raw(pipeline) });
        }
        Ok(())
    });
}

/// Forget every cell entry (rebuilt as particles need them). Results do not change.
///
/// # Safety
/// `pipeline` NULL or a live handle, not used elsewhere during the call.
#[no_mangle]
pub unsafe extern "C" fn pg_pipeline_clear_cells(pipeline: *mut PgPipeline) -> PgStatus {
    guard(|| {
        non_null(pipeline)?;
        // SAFETY: a live handle, not aliased during the call (caller's contract).
        let p = unsafe { &mut *pipeline };
        if p.poisoned {
            return Err(PG_ERR_POISONED);
        }
        p.held.clear_cells();
        Ok(())
    })
}

/// The pipeline's table usage and size, into `*out`.
///
/// # Safety
/// `pipeline` NULL or a live handle; `out` NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn pg_pipeline_usage(
    pipeline: *const PgPipeline,
    out: *mut PgTableUsage,
) -> PgStatus {
    guard(|| {
        non_null(pipeline)?;
        non_null(out)?;
        // SAFETY: a live handle, only read (caller's contract).
        let u = unsafe { &*pipeline }.usage();
        // SAFETY: non-NULL and valid for a write (caller's contract).
        unsafe { write_out(out, u) };
        Ok(())
    })
}

/// Whether the byte ranges `[a, a + la)` and `[b, b + lb)` overlap (empty ranges never do).
fn overlaps(a: usize, la: usize, b: usize, lb: usize) -> bool {
    la > 0 && lb > 0 && a < b.saturating_add(lb) && b < a.saturating_add(la)
}

/// `Err` unless `p` is non-NULL and aligned for `T`.
fn check_array<T, U>(p: *const U) -> Result<(), PgStatus> {
    non_null(p)?;
    if !p.cast::<T>().is_aligned() {
        return Err(PG_ERR_MISALIGNED);
    }
    Ok(())
}

/// The core's particle view over a [`PgParticles`].
///
/// # Safety
/// Unless `v.count` is 0, `v.positions` and `v.velocities` must each be valid for reads and
/// writes of `3 * v.count` floats, `v.life` NULL or valid for `v.count` floats, and
/// `v.balls` NULL or valid for `v.count` balls with `v.clearance_key` valid for one `u64`,
/// for `'a`, and nothing else may access them meanwhile. (NULL, misalignment, overlap and an
/// implausible count are checked.)
unsafe fn view<'a>(v: &PgParticles) -> Result<Particles<'a>, PgStatus> {
    let n = v.count;
    if n > u32::MAX as usize
        || n.checked_mul(size_of::<Vec3>())
            .is_none_or(|b| b > isize::MAX as usize)
    {
        return Err(PG_ERR_BAD_LENGTH);
    }
    let parts = if n == 0 {
        Particles::new(&mut [], &mut [])
    } else {
        check_array::<Vec3, _>(v.positions)?;
        check_array::<Vec3, _>(v.velocities)?;
        let bytes = n * size_of::<Vec3>();
        let (p, q, l) = (v.positions as usize, v.velocities as usize, v.life as usize);
        if overlaps(p, bytes, q, bytes)
            || (!v.life.is_null() && (overlaps(p, bytes, l, n * 4) || overlaps(q, bytes, l, n * 4)))
        {
            return Err(PG_ERR_OVERLAP);
        }
        // SAFETY: non-NULL, aligned for `Vec3` (`#[repr(C)]`, three `f32`, checked at compile
        // time), valid for `n` of them (`3 n` floats) and not otherwise accessed for `'a`
        // (this function's contract), the two ranges disjoint (checked); every bit pattern
        // is a valid `f32`. The total size is at most `isize::MAX` (checked).
        let (pos, vel) = unsafe {
            (
                core::slice::from_raw_parts_mut(v.positions.cast::<Vec3>(), n),
                core::slice::from_raw_parts_mut(v.velocities.cast::<Vec3>(), n),
            )
        };
        Particles::new(pos, vel)
    };
    let mut parts = parts
        .and_then(|p| p.with_radius(v.radius))
        .map_err(step_status)?
        .with_mask(v.mask);
    if n > 0 && !v.life.is_null() {
        check_array::<f32, _>(v.life)?;
        // SAFETY: as above, for `n` floats, disjoint from the other two arrays (checked).
        let life = unsafe { core::slice::from_raw_parts_mut(v.life, n) };
        parts = parts.with_life(life).map_err(step_status)?;
    }
    if n > 0 && !v.balls.is_null() {
        check_array::<FreeBall, _>(v.balls)?;
        check_array::<ClearanceKey, _>(v.clearance_key)?;
        let (b, k) = (v.balls as usize, v.clearance_key as usize);
        let (bytes, balls) = (n * size_of::<Vec3>(), n * size_of::<FreeBall>());
        let (p, q, l) = (v.positions as usize, v.velocities as usize, v.life as usize);
        let life = if v.life.is_null() { 0 } else { n * 4 };
        if overlaps(b, balls, p, bytes)
            || overlaps(b, balls, q, bytes)
            || overlaps(b, balls, l, life)
            || [(p, bytes), (q, bytes), (l, life), (b, balls)]
                .iter()
                .any(|&(a, la)| overlaps(k, 8, a, la))
        {
            return Err(PG_ERR_OVERLAP);
        }
        // SAFETY: non-NULL and aligned (checked), valid for `n` balls and one key for `'a`
        // and not otherwise accessed (this function's contract), disjoint from the other
        // arrays (checked); `PgFreeBall` has `FreeBall`'s layout and `u64` `ClearanceKey`'s
        // (asserted at compile time), and every bit pattern is valid for both (floats and
        // an integer).
        let (balls, key) = unsafe {
            (
                core::slice::from_raw_parts_mut(v.balls.cast::<FreeBall>(), n),
                &mut *v.clearance_key.cast::<ClearanceKey>(),
            )
        };
        parts = parts.with_clearance(balls, key).map_err(step_status)?;
    }
    Ok(parts)
}

/// Step a pipeline's particles under the poison flag.
///
/// # Safety
/// `pipeline` a live handle not used elsewhere; `particles` valid as [`view`] requires.
unsafe fn step_checked(
    pipeline: *mut PgPipeline,
    particles: *const PgParticles,
    dt: f32,
    events: Option<&mut EventBuffer<'_>>,
) -> Result<StepStats, PgStatus> {
    non_null(pipeline)?;
    non_null(particles)?;
    // SAFETY: non-NULL and a valid `PgParticles` (caller's contract); plain data.
    let v = unsafe { particles.read() };
    // SAFETY: the arrays are valid for the call (caller's contract).
    let mut parts = unsafe { view(&v) }?;
    // SAFETY: a live handle, not aliased during the call (caller's contract).
    let p = unsafe { &mut *pipeline };
    if p.poisoned {
        return Err(PG_ERR_POISONED);
    }
    p.poisoned = true;
    let r = p.step(&mut parts, dt, events);
    p.poisoned = false;
    r.map_err(step_status)
}

/// Advance the particles by `dt` seconds (finite, `> 0`), resolving their collisions with the
/// scene; the step's statistics go to `*stats` unless that is NULL. On error nothing is
/// changed. Single-threaded; allocation-free.
///
/// # Safety
/// `pipeline` NULL or a live handle, not used elsewhere during the call; `particles` NULL or
/// a valid `PgParticles` whose arrays are valid for `count` particles (see [`PgParticles`])
/// and not accessed by anything else during the call; `stats` NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn pg_pipeline_step(
    pipeline: *mut PgPipeline,
    particles: *const PgParticles,
    dt: f32,
    stats: *mut PgStepStats,
) -> PgStatus {
    guard(|| {
        // SAFETY: forwarded under this function's contract.
        let s = unsafe { step_checked(pipeline, particles, dt, None) }?;
        if !stats.is_null() {
            // SAFETY: non-NULL and valid for a write (caller's contract).
            unsafe { write_out(stats, s.into()) };
        }
        Ok(())
    })
}

/// [`pg_pipeline_step`], reporting hits: at most `capacity` events go to `events`, sorted by
/// particle then bounce, their number to `*event_count`. When more hits occur, the events of
/// the lowest particle indices are kept (whatever the order the step met them in) and the
/// number of the others goes to `*dropped` (unless it is NULL; 0 when none was dropped).
/// `events` may be NULL when `capacity` is 0 (the hits are then only counted). On error,
/// `*event_count` is 0 and nothing else is changed. The pipeline keeps a scratch buffer of
/// the largest capacity asked for (one core event per slot).
///
/// # Safety
/// As [`pg_pipeline_step`]; `events` NULL or valid for writing `capacity` `PgHitEvent`s (it
/// need not be initialised) and disjoint from the particle arrays; `event_count` NULL (an
/// error) or valid for a write; `dropped` NULL or valid for a write.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn pg_pipeline_step_events(
    pipeline: *mut PgPipeline,
    particles: *const PgParticles,
    dt: f32,
    events: *mut PgHitEvent,
    capacity: usize,
    event_count: *mut usize,
    dropped: *mut u64,
    stats: *mut PgStepStats,
) -> PgStatus {
    guard(|| {
        non_null(event_count)?;
        // SAFETY: non-NULL and valid for a write (caller's contract).
        unsafe { write_out(event_count, 0) };
        if capacity > PG_MAX_EVENTS {
            return Err(PG_ERR_BAD_LENGTH);
        }
        if capacity > 0 {
            check_array::<PgHitEvent, _>(events)?;
        }
        non_null(pipeline)?;
        // Take the scratch out of the handle while the step borrows the handle.
        // SAFETY: a live handle, not aliased during the call (caller's contract); this
        // reference ends before `step_checked` makes its own.
        let mut scratch = core::mem::take(unsafe { &mut (*pipeline).events });
        if scratch.len() < capacity {
            scratch
                .try_reserve_exact(capacity - scratch.len())
                .map_err(|_| PG_ERR_OUT_OF_MEMORY)?;
            scratch.resize(capacity, HitEvent::default());
        }
        let mut buffer = EventBuffer::new(&mut scratch[..capacity]);
        // SAFETY: forwarded under this function's contract.
        let result = unsafe { step_checked(pipeline, particles, dt, Some(&mut buffer)) };
        let lost = buffer.dropped();
        let held = buffer.sorted();
        let n = held.len();
        if result.is_ok() {
            for (i, e) in held.iter().enumerate() {
                // SAFETY: `events` is valid for `capacity` events (caller's contract), aligned
                // (checked), and `i < n <= capacity`.
                unsafe { events.add(i).write(PgHitEvent::from(e)) };
            }
        }
        // SAFETY: a live handle (caller's contract); the step's reference has ended.
        unsafe { (*pipeline).events = scratch };
        let s = result?;
        // SAFETY: non-NULL and valid for a write (caller's contract).
        unsafe { write_out(event_count, n) };
        if !dropped.is_null() {
            // SAFETY: non-NULL and valid for a write (caller's contract).
            unsafe { write_out(dropped, lost) };
        }
        if !stats.is_null() {
            // SAFETY: non-NULL and valid for a write (caller's contract).
            unsafe { write_out(stats, s.into()) };
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{pg_scene_add_sphere, pg_scene_free, pg_scene_new, PG_OK};

    #[test]
    fn a_poisoned_pipeline_refuses_steps() {
        let mut scene = core::ptr::null_mut();
        // SAFETY: valid out-pointers and live handles throughout.
        unsafe {
            assert_eq!(pg_scene_new(&mut scene), PG_OK);
            let c = PgVec3 {
                x: 0.0,
                y: 1.0,
                z: 0.0,
            };
            let none = core::ptr::null_mut();
            assert_eq!(
                pg_scene_add_sphere(scene, c, 0.5, core::ptr::null(), none),
                PG_OK
            );
            let mut config = pg_pipeline_config_default();
            config.bounds_min = PgVec3 {
                x: -2.0,
                y: -2.0,
                z: -2.0,
            };
            config.bounds_max = PgVec3 {
                x: 2.0,
                y: 2.0,
                z: 2.0,
            };
            let mut p = core::ptr::null_mut();
            assert_eq!(pg_pipeline_new(scene, &config, &mut p), PG_OK);
            pg_scene_free(scene);
            let (mut pos, mut vel) = ([Vec3::ZERO; 2], [Vec3::Y; 2]);
            let parts = pg_particles(pos.as_mut_ptr().cast(), vel.as_mut_ptr().cast(), 2);
            assert_eq!(
                pg_pipeline_step(p, &parts, 0.1, core::ptr::null_mut()),
                PG_OK
            );
            // As a step that panicked leaves it.
            (*p).poisoned = true;
            assert_eq!(
                pg_pipeline_step(p, &parts, 0.1, core::ptr::null_mut()),
                PG_ERR_POISONED
            );
            assert_eq!(pg_pipeline_clear_cells(p), PG_ERR_POISONED);
            pg_pipeline_free(p);
        }
    }
}
