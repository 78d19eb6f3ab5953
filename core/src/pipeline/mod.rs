//! The accelerated step: position cells, then 5-D cells and their cones, then exact tests.
//!
//! # Data flow, per particle
//! 1. `d = v dt`; the position cell of `p` (a few arithmetic operations, no division, no
//!    float-to-int conversion). Outside the bounds: exact test against every object.
//! 2. If `|d|` is below the cell's distance to every object (one read of the position table),
//!    the particle just moves: `p += d`. In typical effects most particles stop here, in a
//!    branch-free first pass over chunks of 256 particles, without trigonometry and without
//!    touching the cell table.
//! 3. If `|d|` reaches only the cell's nearest object (it is below the distance to every
//!    other), the particle is tested exactly against that object alone: exact, and cheaper than
//!    binning its direction ([`Settings::with_nearest_shortcut`] turns this off).
//! 4. Otherwise its direction cell (spherical angles in the window's frame); outside the
//!    window: exact test against every object.
//! 5. The 5-D cell's entry in the cell table (a hash lookup). An entry holds, for each object
//!    the cell's cone can reach, the travel a particle of the cell needs to reach it:
//!    `max(dist(box, object) / w, m (1 - e) - d_far)`, where `w` is the object's *approach
//!    rate* for the cell's directions ([`crate::shape::Shape::approach_rate`]: how fast
//!    those directions can close a distance to it, 1 in general, less for a half-space
//!    the directions run nearly parallel to or away from), `m` the distance from the cone's
//!    apex to the object inside the cone (sampled or bounded, see [`Culling`]), `e` the error
//!    factor and `d_far` the farthest point of the cell's box from the apex (so
//!    `|p - apex| <= d_far` for every particle of the cell); and `w` itself. If `|d|` is
//!    below the smallest threshold, the particle moves. Otherwise the *per-particle test*
//!    runs over the list: the particle's own distance bound to each object
//!    ([`crate::shape::Shape::point_distance_bound`]: `|p - c| - R` for a sphere, the signed
//!    distance for a half-space) against `|d| w`. The particle moves if no object passes
//!    both; else it is tested exactly against the objects that do ([`crate::response`]).
//!
//! The cone's threshold alone is weak where the paper's method is weakest: an apex pushed
//! back until the cone encloses a 1.5 m box for an 11° cell of directions starts metres
//! behind the box (below the ground for the cells next to it), and `d_far` is the box's
//! farthest point from it, so a cell next to an object rarely culls anything. The
//! per-particle test compares each particle's own distance, as the paper does, and the rate
//! lets a half-space drop the directions that cannot reach it (`w = 0`: the object leaves
//! the list) or approach it only slowly.
//!
//! A cell's entry depends only on the cell's geometry, the scene and the settings, never on
//! the particles or `dt`, so it is computed once, the first time a particle needs it, and kept
//! across frames, until the table, crowded, evicts the entries nobody has used for longest
//! (its *ageing*, at the start of a step: see [`Pipeline::begin_frame`]). The scene is static for the pipeline's lifetime; build a new pipeline (or
//! call [`Pipeline::clear_cells`]) when it changes. Objects that move belong in the
//! pipeline's [kinematic set](crate::kinematic) instead: they never enter the cell entries, so
//! moving them invalidates nothing; each step bounds every position cell's distance to their
//! swept boxes, and that bound joins step 2's test.
//!
//! # Without the 5-D cells
//! [`Settings::with_cells`]`(false)` replaces steps 4 and 5 with a classic uniform grid's
//! candidate lists: one per position cell and *travel class* (class `j` holds travels up to
//! `c 2^j / 16`, `c` the cell's shortest edge; the last, at most the 16th or the number of
//! direction cells, is unbounded), stored in the cell table under the key of the direction
//! cell numbered `j` (no 5-D cell is ever stored then, so the keys are free). The list of
//! class `j` holds every object whose distance bound to the cell's box, less the particle
//! radius and lowered by a relative 1e-5, is at most the class's largest travel, with that
//! as its threshold and rate 1. A particle then gets the same per-particle test as in step 5
//! (its own distance bound to each listed object against its travel): if no object passes,
//! it moves (counted in [`StepStats::culled`]); else it is a candidate, tested exactly
//! against the listed objects that pass. No direction is binned, so no particle is out of
//! the window. It is the baseline the 5-D cells are measured against (`pentagrid ablate`).
//! Sound for the same reason as the box bound of step 5: a particle of the cell that hits `k`
//! travels at least `dist(box, k) - r`, so `k` is in the list of its class.
//!
//! # Particle radius
//! A pipeline built with [`Settings::with_max_radius`] lowers every distance bound by that
//! radius (the cone's apex is also moved back by `r / sin α`, so that the cone still holds
//! every point a ball of the cell can touch), and the exact test grows each shape by the
//! particle's own radius ([`crate::shape::Shape::cast_local_sphere`]).
//!
//! # Why this is sound in conservative mode
//! A particle of the cell that hits object `k` at `x = p + t u` (`t <= |d|`) has `x` in the
//! cone ([`crate::cone`]) and in the object, so `|x - apex| >= m_k`, while
//! `|x - apex| <= |p - apex| + t <= d_far + |d|`; and `|d| >= dist(p, k) >= dist(box, k)`.
//! Either bound being above `|d|` proves the particle cannot reach `k`. Thresholds are lowered
//! by a relative 1e-5 to absorb rounding in `|d|`.
//!
//! The rate: every direction `u` of the cell is within the cone's half-angle of its axis, so
//! by [`crate::shape::Shape::approach_rate`]'s contract a ball of radius `r` at `p + t u`
//! touches `k` only if `t w >= b - r`, for `b` the box's distance bound (`p` in the box) or
//! the particle's own point bound. So `|d| >= (dist(box, k) - r) / w` (no hit at all if
//! `w = 0` and the gap is positive), and the per-particle test `|d| w >= b(p) - r` holds for
//! every particle that hits. The stored `w` is rounded up ([`PoolEntry::rate`]), the point
//! bound carries its shape's rounding, and the test lowers it further by `1e-5 · (|p|max +
//! L + |d|)` (`|p|max` bounds a position in the grid, `L` its diagonal): what the dot
//! products and lengths of the bound and of the exact test can be off by in those
//! magnitudes. A non-finite bound reads "may reach".
//! The same distance bounds decide which objects the rest of a segment is tested against after
//! a bounce (none, the nearest, or all), and the nearest-object shortcut of step 3.
//!
//! # Determinism and parallelism
//! Each particle's result depends only on its own state, `dt`, and its cell's entry, which is
//! a pure function of the cell. Which cells get an entry when the table is full depends on the
//! order in which cells are first needed; the single-threaded [`Pipeline::step`] inserts them
//! in particle order, and the split API ([`Pipeline::step_one`], [`Pipeline::insert_cell`])
//! lets a parallel driver reproduce that order exactly, hence the same bits.

use crate::clearance::{ClearanceKey, FreeBall, KeyHasher};
use crate::events::{EventSink, NoEvents};
use crate::forces::Forces;
use crate::grid::Grid;
use crate::kinematic::KinematicSet;
use crate::particles::{Body, Particles};
use crate::response::{resolve, FirstTest, Plan, Subject};
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::storage::{CellEntry, PlaneEntry, PoolEntry, PositionEntry, Storage};
use crate::{ConfigError, StepError};
use glam::Vec3;

mod cells;
mod frame;
mod movers;
mod planes;
mod settings;

pub use cells::AGEING_INTERVAL;
pub(crate) use frame::check_dt;
pub use frame::{Class, ExactWork, Frame, OnMiss, Outcome};
pub use settings::{Culling, Settings, Strategy, DIRECT_MAX_COST, MAX_RAYS};

/// Most objects a scene may hold (object indices are stored as `u16`).
pub const MAX_OBJECTS: usize = u16::MAX as usize;

/// Where [`Pipeline::near_shortcut`] leaves a particle the first pass listed.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Near {
    /// Resolved with no hit: it moves to this point (counted).
    Moved(Vec3),
    /// Outside the grid: every object.
    Outside,
    /// Its position cell and the cell's entry: the 5-D cells next.
    Cell(u32, PositionEntry),
}

/// The accelerated collision pipeline over a static scene `S` and a grid.
///
/// ```
/// use pentagrid::shape::{HalfSpace, Sphere};
/// use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Grid, Particles,
///     Pipeline, Response, Settings};
/// use glam::Vec3;
///
/// let scene = (
///     [Collider::new(Sphere::new(Vec3::new(0.0, 5.0, 0.0), 1.0).unwrap(), Response::default())],
///     [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())],
/// );
/// let bounds = Aabb::new(Vec3::new(-8.0, -1.0, -8.0), Vec3::new(8.0, 15.0, 8.0));
/// let grid = Grid::<8, 8, 8, 16, 8>::new(
///     bounds, DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
/// let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
/// let mut pipeline = Pipeline::new(grid, &scene, Settings::default(), storage.as_storage()).unwrap();
///
/// let mut pos = [Vec3::new(0.0, 3.9, 0.0), Vec3::new(6.0, 1.0, 6.0)];
/// let mut vel = [Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
/// let stats = pipeline.step(&mut Particles::new(&mut pos, &mut vel).unwrap(), 0.1).unwrap();
/// assert_eq!(stats.collisions, 1);          // the first one hit the sphere's underside...
/// assert!(vel[0].y < 0.0);                  // ...and bounced down
/// assert_eq!(stats.accounted(), 2);         // every particle is counted
/// ```
pub struct Pipeline<
    'a,
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
    K = (),
> {
    grid: Grid<NX, NY, NZ, NU, NV>,
    scene: S,
    movers: K,
    settings: Settings,
    positions: &'a mut [PositionEntry],
    cells: &'a mut [CellEntry],
    pool: &'a mut [PoolEntry],
    /// Per position cell (or empty): a plane with the cell's nearest object behind it.
    planes: &'a mut [PlaneEntry],
    /// Squared travel below which the plane test is used (its rounding margin assumes it).
    plane_reach_sq: f32,
    /// The particle radius plus the rounding margin of the per-particle test of the 5-D
    /// cells' lists ([`PoolEntry::reaches`]): see "Per-particle test" in the module docs.
    point_pad: f32,
    /// Per position cell: squared distance bound to every kinematic object's sweep.
    kin: &'a mut [f32],
    cells_used: usize,
    pool_used: usize,
    stamp: u32,
    /// The stamp of the last frame that aged the cell table (0: never).
    aged_at: u32,
    /// Whether the step uses the direct strategy ([`crate::direct`]) instead of the tables.
    direct: bool,
    /// The tables' key for free balls ([`crate::clearance`]).
    key: ClearanceKey,
}

/// Squared distance bound, lowered by a relative 1e-5 against rounding in `|d|`.
#[inline]
fn bound_sq(d: f32) -> f32 {
    let d = d * (1.0 - 1.0e-5);
    d * d
}

impl<
        'a,
        S: Scene,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
    > Pipeline<'a, S, NX, NY, NZ, NU, NV>
{
    /// A pipeline over a static scene. Computes the position table (O(position cells ×
    /// objects)) and empties the cell table; allocation-free.
    pub fn new(
        grid: Grid<NX, NY, NZ, NU, NV>,
        scene: S,
        settings: Settings,
        storage: Storage<'a>,
    ) -> Result<Self, ConfigError> {
        Pipeline::with_kinematic(grid, scene, (), settings, storage, &mut [])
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
    /// A pipeline over a static scene and a set of [kinematic](crate::kinematic) objects,
    /// which the caller moves between steps ([`Pipeline::kinematic_mut`]). `kinematic_table`
    /// holds one `f32` per position cell (`Grid::POSITION_CELLS`; may be empty when `movers`
    /// is). Kinematic objects are numbered after the static ones in hit events.
    ///
    /// ```
    /// use pentagrid::shape::{Cuboid, HalfSpace};
    /// use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Grid, Kinematic,
    ///     Particles, Pipeline, Response, Settings};
    /// use glam::{Quat, Vec3};
    ///
    /// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
    /// let paddle = Cuboid::new(Vec3::ZERO, Vec3::new(0.1, 1.0, 1.0)).unwrap();
    /// let mut paddle = [Kinematic::new(paddle, Response::new(1.0, 0.0).unwrap(),
    ///     Vec3::new(-2.0, 1.0, 0.0), Quat::IDENTITY).unwrap()];
    /// paddle[0].set_velocity(Vec3::new(20.0, 0.0, 0.0), Vec3::ZERO).unwrap();
    /// let bounds = Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0));
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(
    ///     bounds, DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
    /// let mut table = vec![0.0; 512];
    /// let mut pipeline = Pipeline::with_kinematic(grid, &ground, &mut paddle, Settings::default(),
    ///     storage.as_storage(), &mut table).unwrap();
    ///
    /// // A particle at rest in the paddle's way is struck and thrown forward.
    /// let (mut pos, mut vel) = ([Vec3::new(0.0, 1.0, 0.0)], [Vec3::ZERO]);
    /// let stats = pipeline.step(&mut Particles::new(&mut pos, &mut vel).unwrap(), 0.2).unwrap();
    /// assert_eq!(stats.collisions, 1);
    /// assert!(vel[0].x > 20.0);
    /// ```
    pub fn with_kinematic(
        grid: Grid<NX, NY, NZ, NU, NV>,
        scene: S,
        movers: K,
        settings: Settings,
        storage: Storage<'a>,
        kinematic_table: &'a mut [f32],
    ) -> Result<Self, ConfigError> {
        if scene.len() + movers.len() > MAX_OBJECTS {
            return Err(ConfigError::TooManyObjects);
        }
        let r = settings.max_radius;
        if r > 0.0
            && !((0..scene.len()).all(|k| scene.supports_radius(k))
                && (0..movers.len()).all(|k| movers.supports_radius(k)))
        {
            return Err(ConfigError::RadiusUnsupported);
        }
        let Storage {
            near,
            cells,
            pool,
            planes,
        } = storage;
        let positions = Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS;
        if near.len() < positions || (!planes.is_empty() && planes.len() < positions) {
            return Err(ConfigError::StorageTooSmall);
        }
        let plane_len = if planes.is_empty() { 0 } else { positions };
        let kin_len = if movers.is_empty() { 0 } else { positions };
        if kinematic_table.len() < kin_len {
            return Err(ConfigError::KinematicStorageTooSmall);
        }
        let mut p = Pipeline {
            grid,
            scene,
            movers,
            settings,
            positions: &mut near[..positions],
            cells,
            pool,
            planes: &mut planes[..plane_len],
            plane_reach_sq: 0.0,
            point_pad: f32::INFINITY,
            kin: &mut kinematic_table[..kin_len],
            cells_used: 0,
            pool_used: 0,
            stamp: 0,
            aged_at: 0,
            direct: false,
            key: ClearanceKey::NONE,
        };
        p.direct = match settings.strategy {
            Strategy::Grid => false,
            Strategy::Direct => true,
            Strategy::Auto => {
                p.movers.is_empty() && p.scene.screen_cost().is_some_and(|c| c <= DIRECT_MAX_COST)
            }
        };
        for pc in 0..positions {
            let b = p.grid.cell_box(pc as u32);
            let (mut first, mut second, mut nearest) = (f32::INFINITY, f32::INFINITY, 0usize);
            for k in 0..p.scene.len() {
                let d = p.scene.distance_lower_bound(k, &b);
                let d = if d.is_nan() { 0.0 } else { d.max(0.0) };
                if d < first {
                    second = first;
                    first = d;
                    nearest = k;
                } else if d < second {
                    second = d;
                }
            }
            let grown = |d: f32| if r > 0.0 { (d - r).max(0.0) } else { d };
            p.positions[pc] = PositionEntry {
                near_sq: bound_sq(grown(first)),
                second_sq: bound_sq(grown(second)),
                nearest: nearest as u16,
            };
        }
        p.key = {
            let mut h = KeyHasher::new();
            let b = *p.grid.bounds();
            for w in [b.min, b.max] {
                for c in w.to_array() {
                    h.word(c.to_bits());
                }
            }
            for n in [NX, NY, NZ] {
                h.word(n as u32);
            }
            for e in p.positions.iter() {
                h.word(e.near_sq.to_bits());
            }
            h.finish()
        };
        p.fill_planes();
        p.point_pad = {
            // 1e-5 of the largest position in the grid and of its diagonal: far more than
            // the few ulps a distance of a point of the grid can be off by (the shapes cover
            // the rounding in their own magnitudes, the test the part in the travel).
            let b = *p.grid.bounds();
            let far = b.min.length().max(b.max.length());
            let reach = (b.max - b.min).length();
            let pad = r.max(0.0) + 1.0e-5 * (far + reach);
            if pad.is_finite() {
                pad
            } else {
                f32::INFINITY
            }
        };
        for k in p.kin.iter_mut() {
            *k = 0.0;
        }
        p.clear_cells();
        Ok(p)
    }

    /// The grid.
    #[inline]
    pub fn grid(&self) -> &Grid<NX, NY, NZ, NU, NV> {
        &self.grid
    }

    /// The scene.
    #[inline]
    pub fn scene(&self) -> &S {
        &self.scene
    }

    /// The kinematic objects.
    #[inline]
    pub fn kinematic(&self) -> &K {
        &self.movers
    }

    /// The kinematic objects, to move between steps. Nothing cached depends on them: each
    /// step starts from their current poses and velocities.
    #[inline]
    pub fn kinematic_mut(&mut self) -> &mut K {
        &mut self.movers
    }

    /// The settings.
    #[inline]
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The strategy the pipeline steps with: [`Strategy::Grid`] or [`Strategy::Direct`]
    /// (what [`Strategy::Auto`] chose).
    ///
    /// ```
    /// use pentagrid::shape::HalfSpace;
    /// use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Grid, Pipeline,
    ///     Response, Settings, Strategy};
    /// use glam::Vec3;
    /// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
    ///     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
    /// let pipeline = Pipeline::new(grid, &ground, Settings::default(), storage.as_storage()).unwrap();
    /// assert_eq!(pipeline.strategy(), Strategy::Direct); // one plane: no grid needed
    /// ```
    #[inline]
    pub fn strategy(&self) -> Strategy {
        if self.direct {
            Strategy::Direct
        } else {
            Strategy::Grid
        }
    }

    /// The key of this pipeline's tables for [free balls](crate::clearance): a digest of the
    /// grid's bounds and dimensions and of the position table.
    #[inline]
    pub fn clearance_key(&self) -> ClearanceKey {
        self.key
    }

    /// Tie the view's [free balls](crate::clearance) to this pipeline (forgetting them if
    /// another pipeline's tables built them). The whole-view steps do it themselves; a
    /// parallel driver calls it once, with [`Pipeline::check`], before it splits the view,
    /// since the parts of a view not tied yet carry no balls.
    pub fn prepare(&self, particles: &mut Particles<'_>) {
        particles.check_balls(self.key);
    }

    /// Cell-table slots in use and capacity.
    #[inline]
    pub fn cells_used(&self) -> (usize, usize) {
        (self.cells_used, self.cells.len())
    }

    /// Pool entries in use and capacity.
    #[inline]
    pub fn pool_used(&self) -> (usize, usize) {
        (self.pool_used, self.pool.len())
    }

    /// Advance every particle by `dt` seconds, resolving collisions. Single-threaded,
    /// allocation-free, O(particles) plus O(rays × objects) per newly occupied cell, plus
    /// O(position cells × kinematic objects).
    ///
    /// Errors (nothing is changed): [`StepError::InvalidDt`], [`StepError::LengthMismatch`]
    /// if the (public) slices differ in length, [`StepError::RadiusAboveMax`] if a particle's
    /// radius is above [`Settings::max_radius`].
    pub fn step(&mut self, particles: &mut Particles<'_>, dt: f32) -> Result<StepStats, StepError> {
        self.step_with_events(particles, dt, &mut NoEvents)
    }

    /// [`Pipeline::step`], reporting every hit to `events` (see [`crate::events`]).
    pub fn step_with_events<E: EventSink>(
        &mut self,
        particles: &mut Particles<'_>,
        dt: f32,
        events: &mut E,
    ) -> Result<StepStats, StepError> {
        self.step_with(particles, dt, &(), events)
    }

    /// A whole frame in one pass: each particle's velocity gets `forces`
    /// ([`crate::forces`]) in the pass that moves and collides it, and every hit goes to
    /// `events`. The bits are those of applying the forces to every particle first and then
    /// calling [`Pipeline::step_with_events`]; the particles' memory is read and written
    /// once instead of twice. Errors as [`Pipeline::step`] (then nothing is changed, forces
    /// included).
    ///
    /// ```
    /// use pentagrid::shape::HalfSpace;
    /// use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Gravity, Grid,
    ///     NoEvents, Particles, Pipeline, Response, Settings};
    /// use glam::Vec3;
    /// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
    /// let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
    ///     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
    /// let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
    /// let mut pipeline = Pipeline::new(grid, &ground, Settings::default(), storage.as_storage()).unwrap();
    /// let (mut p, mut v) = ([Vec3::new(0.0, 2.0, 0.0)], [Vec3::ZERO]);
    /// let gravity = Gravity(Vec3::new(0.0, -9.81, 0.0));
    /// let mut parts = Particles::new(&mut p, &mut v).unwrap();
    /// pipeline.step_with(&mut parts, 1.0 / 60.0, &gravity, &mut NoEvents).unwrap();
    /// assert_eq!(v[0].y, -9.81 / 60.0);
    /// ```
    pub fn step_with<F: Forces, E: EventSink>(
        &mut self,
        particles: &mut Particles<'_>,
        dt: f32,
        forces: &F,
        events: &mut E,
    ) -> Result<StepStats, StepError> {
        particles.check(self.settings.max_radius)?;
        let frame = self.begin_frame(dt)?;
        particles.check_balls(self.key);
        let mut stats = StepStats::default();
        let n = particles.len();
        let mut near = [(0u32, Vec3::ZERO); CHUNK];
        let mut missing = Deferred::new();
        let mut start = 0;
        while start < n {
            let end = (start + CHUNK).min(n);
            missing.clear();
            let mut chunk = particles.range_mut(start, end);
            self.run_chunk(
                &frame,
                &mut chunk,
                forces,
                &mut near,
                &mut stats,
                &mut |i, key| {
                    let _ = missing.push((i as u32, key));
                },
                events,
            );
            // Cells first needed in this chunk, in particle order, then their particles.
            for &(i, key) in &missing {
                self.insert_cell(key, &mut stats);
                self.step_one_with(
                    &frame,
                    &mut chunk,
                    i as usize,
                    OnMiss::Exact,
                    &mut stats,
                    events,
                );
            }
            start = end;
        }
        self.end_frame(&frame, &mut stats);
        Ok(stats)
    }

    /// Step a run of particles within `frame` (`&self`: threads may step disjoint runs at
    /// once, e.g. views from [`Particles::split_at_mut`]). A particle whose 5-D cell has no
    /// entry yet is left untouched and reported to `missing` with its index in the run and its
    /// cell key, in particle order; insert the keys in that order with
    /// [`Pipeline::insert_cell`], then step those particles with [`Pipeline::step_one`] and
    /// [`OnMiss::Exact`] — which is what [`Pipeline::step`] does, so a parallel driver that
    /// concatenates the runs' reports in order gets its bits. The run is not checked: call
    /// [`Pipeline::check`] on the whole view first.
    ///
    /// Cost: a branch-free first pass over chunks of 256 particles moves every particle that
    /// is far from all objects and lists the others, which the second pass classifies.
    pub fn step_slice<F: FnMut(usize, u32)>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        stats: &mut StepStats,
        missing: F,
    ) {
        self.step_slice_with(frame, particles, stats, missing, &mut NoEvents);
    }

    /// [`Pipeline::step_slice`], reporting hits to `events` (particles are named by
    /// `particles.base() + index in the run`).
    pub fn step_slice_with<F: FnMut(usize, u32), E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        stats: &mut StepStats,
        missing: F,
        events: &mut E,
    ) {
        self.step_slice_forces(frame, particles, &(), stats, missing, events);
    }

    /// [`Pipeline::step_slice_with`] applying `forces` first ([`Pipeline::step_with`]): every
    /// particle of the run gets its forces, the deferred ones too (they are reported with
    /// their new velocity and their old position; step them with [`Pipeline::step_one`]
    /// without forces).
    pub fn step_slice_forces<G: Forces, F: FnMut(usize, u32), E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        forces: &G,
        stats: &mut StepStats,
        mut missing: F,
        events: &mut E,
    ) {
        particles.check_balls(self.key);
        let n = particles.len();
        let mut near = [(0u32, Vec3::ZERO); CHUNK];
        let mut start = 0;
        while start < n {
            let end = (start + CHUNK).min(n);
            self.run_chunk(
                frame,
                &mut particles.range_mut(start, end),
                forces,
                &mut near,
                stats,
                &mut |i, key| missing(start + i, key),
                events,
            );
            start = end;
        }
    }

    /// Check a particle view against the pipeline (slice lengths, radii), as
    /// [`Pipeline::step`] does; the split API ([`Pipeline::step_slice`],
    /// [`Pipeline::step_one`]) assumes it was called.
    pub fn check(&self, particles: &Particles<'_>) -> Result<(), StepError> {
        particles.check(self.settings.max_radius)
    }

    /// One chunk (at most [`CHUNK`] particles) of [`Pipeline::step_slice_with`]; `missing`
    /// gets indices within the chunk.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn run_chunk<G: Forces, E: EventSink>(
        &self,
        frame: &Frame,
        chunk: &mut Particles<'_>,
        forces: &G,
        near: &mut [(u32, Vec3); CHUNK],
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        if self.direct {
            crate::direct::run(
                &self.scene,
                chunk,
                frame.dt,
                forces,
                |p, d| self.movers_reach(p, d),
                stats,
                |parts, i, stats| self.exhaustive(frame, parts, i, stats, events),
            );
            return;
        }
        let end = chunk.len().min(CHUNK);
        let mut count = 0usize;
        let base = chunk.base();
        let (balls, positions, velocities) = chunk.with_balls();
        if let Some(balls) = balls.filter(|b| self.movers.is_empty() && b.len() >= end) {
            // The same pass, a particle inside its free ball moved without the table; a
            // particle the table clears gets a new ball (crate::clearance).
            let grid = self.grid.cell_mapper();
            let table: &[PositionEntry] = self.positions;
            let dt = frame.dt;
            let mut carried = 0u64;
            for (j, ((pos, vel), ball)) in positions[..end]
                .iter_mut()
                .zip(&mut velocities[..end])
                .zip(&mut balls[..end])
                .enumerate()
            {
                let p = *pos;
                let v = forces.velocity(base + j, p, *vel, dt);
                if !G::NONE {
                    *vel = v;
                }
                let d = v * dt;
                let e = p + d;
                let far = if ball.holds(p, e) {
                    carried += 1;
                    true
                } else {
                    let (inside, pc) = grid.cell(p);
                    let near_sq = table.get(pc as usize).map_or(-1.0, |c| c.near_sq);
                    let far = inside & (d.length_squared() < near_sq);
                    if far {
                        *ball = FreeBall::new(p, near_sq);
                    }
                    far
                };
                *pos = e;
                // Nearly every particle is far here: a branch that is almost never taken
                // costs less than the branch-free record of every particle.
                if !far {
                    near[count & (CHUNK - 1)] = (j as u32, p);
                    count += 1;
                }
            }
            stats.carried += carried;
        } else if self.movers.is_empty() {
            // Local copies: the stores into the particles could otherwise alias them.
            let grid = self.grid.cell_mapper();
            let table: &[PositionEntry] = self.positions;
            let dt = frame.dt;
            for (j, (pos, vel)) in positions[..end]
                .iter_mut()
                .zip(&mut velocities[..end])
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
                let far = inside & (l2 < near_sq);
                // Move every particle; the listed ones keep their start in `near` (a
                // branch-free compaction, every particle writing the next slot: an array and
                // a count, not a push that tests for room).
                *pos = p + d;
                near[count & (CHUNK - 1)] = (j as u32, p);
                count += usize::from(!far);
            }
        } else {
            for (j, (pos, vel)) in positions[..end]
                .iter_mut()
                .zip(&mut velocities[..end])
                .enumerate()
            {
                let p = *pos;
                let v = forces.velocity(base + j, p, *vel, frame.dt);
                if !G::NONE {
                    *vel = v;
                }
                let d = v * frame.dt;
                let l2 = d.length_squared();
                let (inside, pc) = self.grid.position_cell_unchecked(p);
                let near_sq = self.positions.get(pc as usize).map_or(-1.0, |c| c.near_sq);
                let kin_sq = self.kin.get(pc as usize).copied().unwrap_or(-1.0);
                let far = inside & (l2 < near_sq) & (l2 < kin_sq);
                *pos = p + d;
                near[count & (CHUNK - 1)] = (j as u32, p);
                count += usize::from(!far);
            }
        }
        let m = end as u64;
        let listed = count.min(CHUNK);
        stats.particles += m - listed as u64;
        stats.far += m - listed as u64;
        for &(j, p) in &near[..listed] {
            let i = j as usize;
            chunk.position[i] = p;
            self.listed(frame, chunk, i, stats, missing, events);
        }
    }

    /// Whether [`Pipeline::soa_first_pass`] serves this pipeline: the grid strategy, no
    /// kinematic objects, and a grid whose cell index is exact in `f32`.
    pub(crate) fn soa_first_pass_applies(&self) -> bool {
        !self.direct
            && self.movers.is_empty()
            && crate::grid::CellMapper::<NX, NY, NZ>::FLOAT_INDEX
            && !self.positions.is_empty()
    }

    /// The first pass of [`Pipeline::step_soa_with`] over particles `start..end` (at most
    /// [`CHUNK`]), when [`Pipeline::soa_first_pass_applies`]: the forces, then every
    /// particle far from all objects moved, `far[j]` set to 1 for particle `start + j` (0
    /// for the others); the others
    /// keep their start (their velocity has the forces). The same operations as
    /// [`Pipeline::run_chunk`]'s first pass, in three loops over the chunk that compile to
    /// vector instructions ([`crate::soa`]).
    #[inline(always)]
    pub(crate) fn soa_first_pass<G: Forces>(
        &self,
        frame: &Frame,
        parts: &mut crate::soa::SoaParticles<'_>,
        start: usize,
        end: usize,
        forces: &G,
        far: &mut [u8; CHUNK],
    ) {
        let m = end.saturating_sub(start).min(CHUNK);
        let (Some(x), Some(y), Some(z), Some(vx), Some(vy), Some(vz)) = (
            parts.x.get_mut(start..start + m),
            parts.y.get_mut(start..start + m),
            parts.z.get_mut(start..start + m),
            parts.vx.get_mut(start..start + m),
            parts.vy.get_mut(start..start + m),
            parts.vz.get_mut(start..start + m),
        ) else {
            return;
        };
        let grid = self.grid.cell_mapper();
        let dt = frame.dt;
        let mut l2 = [0.0f32; CHUNK];
        let mut cell = [0u32; CHUNK];
        let mut inside = [false; CHUNK];
        // 1. Forces, |d|², the cell.
        for j in 0..m {
            let p = Vec3::new(x[j], y[j], z[j]);
            let v = forces.velocity(start + j, p, Vec3::new(vx[j], vy[j], vz[j]), dt);
            if !G::NONE {
                (vx[j], vy[j], vz[j]) = (v.x, v.y, v.z);
            }
            let d = v * dt;
            l2[j] = d.length_squared();
            (inside[j], cell[j]) = grid.cell_f32(p);
        }
        // 2. The table (a gather).
        let table: &[PositionEntry] = self.positions;
        let mut near = [0.0f32; CHUNK];
        for j in 0..m {
            near[j] = table.get(cell[j] as usize).map_or(-1.0, |e| e.near_sq);
        }
        // 3. The far test and the move, blended on the bits (no branch, so that it
        // vectorises; the values are exactly `p + d` or `p`).
        for j in 0..m {
            let f = inside[j] & (l2[j] < near[j]);
            let keep = u32::from(f).wrapping_sub(1); // all ones where not far
            let blend = |p: f32, v: f32| {
                let e = p + v * dt;
                f32::from_bits((e.to_bits() & !keep) | (p.to_bits() & keep))
            };
            x[j] = blend(x[j], vx[j]);
            y[j] = blend(y[j], vy[j]);
            z[j] = blend(z[j], vz[j]);
            far[j] = u8::from(f);
        }
    }

    /// The second pass for particle `i` of `chunk`, which the first pass listed (it is back at
    /// its start): [`Pipeline::near_shortcut`], else its 5-D cell ([`Pipeline::listed_rest`]).
    #[inline(always)]
    pub(crate) fn listed<E: EventSink>(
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
        match self.near_shortcut(frame, p, v, probe, stats) {
            Near::Moved(e) => {
                chunk.position[i] = e;
                if self.movers.is_empty() {
                    if let Some(ball) = chunk.ball_mut(i) {
                        *ball = self.near_ball(p);
                    }
                }
            }
            rest => self.listed_rest(frame, rest, chunk, i, stats, missing, events),
        }
    }

    /// A free ball around `p` (a point of the grid whose cell's nearest object alone is
    /// within reach, [`crate::clearance`]): its radius is the point's own distance bound to
    /// that object, grown by the largest particle radius, and at most the cell's bound to
    /// every other object (so no object reaches into it). A particle beside an object but
    /// moving along or away from it then skips the second pass until it leaves the ball.
    /// One [`Scene::distance_lower_bound`] of a point.
    #[inline]
    fn near_ball(&self, p: Vec3) -> FreeBall {
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        let Some(cell) = self.positions.get(pc as usize).filter(|_| inside) else {
            return FreeBall::UNKNOWN;
        };
        let d = self
            .scene
            .distance_lower_bound(usize::from(cell.nearest), &crate::Aabb::new(p, p));
        let d = if d.is_nan() { 0.0 } else { d.max(0.0) };
        let r = self.settings.max_radius;
        let grown = if r > 0.0 { (d - r).max(0.0) } else { d };
        FreeBall::new(p, bound_sq(grown).min(cell.second_sq))
    }

    /// The cheap part of the second pass for a listed particle at `p` with velocity `v`: if
    /// only its cell's nearest object is within reach, the plane table or one exact test of
    /// that object may resolve it with no hit ([`Near::Moved`], counted); else where it goes
    /// next.
    #[inline(always)]
    pub(crate) fn near_shortcut(
        &self,
        frame: &Frame,
        p: Vec3,
        v: Vec3,
        probe: crate::scene::Probe,
        stats: &mut StepStats,
    ) -> Near {
        // The cell again: cheaper here, for the listed particles, than carried for all.
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        if !inside {
            return Near::Outside;
        }
        let cell = self
            .positions
            .get(pc as usize)
            .copied()
            .unwrap_or(PositionEntry::EMPTY);
        let d = v * frame.dt;
        let l2 = d.length_squared();
        if self.settings.nearest_shortcut && l2 < cell.second_sq && l2 < self.kin_sq(pc) {
            // Only the nearest object is within reach (and `d` is finite). The no-hit case
            // is resolved here: the same `p + d` as `resolve`.
            if self.in_front(pc, p, d, l2) {
                stats.particles += 1;
                stats.nearest_only += 1;
                stats.plane_culled += 1;
                return Near::Moved(p + d);
            }
            let hit = self.scene.cast(usize::from(cell.nearest), p, d, 1.0, probe);
            if hit.is_none_or(|h| !crate::scene::resolves(&h, d)) {
                stats.particles += 1;
                stats.nearest_only += 1;
                stats.object_tests += 1;
                return Near::Moved(p + d);
            }
        }
        Near::Cell(pc, cell)
    }

    /// The rest of the second pass for particle `i` of `chunk` after
    /// [`Pipeline::near_shortcut`] said `near` (not [`Near::Moved`]): its 5-D cell, then the
    /// exact test; a particle whose cell has no entry goes to `missing`, untouched.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn listed_rest<E: EventSink>(
        &self,
        frame: &Frame,
        near: Near,
        chunk: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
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
                self.classify_near(frame, pc, cell, pos, vel, OnMiss::Defer, stats)
            }
        };
        match class {
            Class::Done => {}
            Class::Exact(work) => {
                self.finish_with(frame, work, chunk, i, stats, events);
            }
            Class::Missing(key) => missing(i, key),
        }
    }

    /// Step particle `i` of `particles` within `frame`, adding to `stats` (`particles`
    /// included). Takes `&self`: any number of threads may call it on disjoint particles.
    /// With [`OnMiss::Defer`] a particle whose cell has no entry is left untouched and its key
    /// returned; insert it with [`Pipeline::insert_cell`] and step the particle again.
    /// Equivalent to [`Pipeline::classify`] followed, when it asks for one, by
    /// [`Pipeline::finish`]. An index beyond the view does nothing.
    #[inline]
    pub fn step_one(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        i: usize,
        on_miss: OnMiss,
        stats: &mut StepStats,
    ) -> Outcome {
        self.step_one_with(frame, particles, i, on_miss, stats, &mut NoEvents)
    }

    /// [`Pipeline::step_one`], reporting the particle's hits to `events`.
    #[inline]
    pub fn step_one_with<E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        i: usize,
        on_miss: OnMiss,
        stats: &mut StepStats,
        events: &mut E,
    ) -> Outcome {
        match self.classify(frame, particles, i, on_miss, stats) {
            Class::Done => Outcome::Done,
            Class::Missing(key) => Outcome::Missing(key),
            Class::Exact(work) => {
                self.finish_with(frame, work, particles, i, stats, events);
                Outcome::Done
            }
        }
    }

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
            self.classify_near(frame, pc, cell, position, velocity, on_miss, stats)
        } else {
            self.classify_outside(position, velocity, stats)
        }
    }

    /// [`Pipeline::classify`] for a particle outside the bounds.
    #[inline(never)]
    #[cold]
    fn classify_outside(&self, position: &Vec3, velocity: &Vec3, stats: &mut StepStats) -> Class {
        stats.particles += 1;
        if !position.is_finite() || !velocity.is_finite() {
            stats.invalid += 1;
            return Class::Done;
        }
        stats.out_of_bounds += 1;
        Class::Exact(ExactWork::FALLBACK)
    }

    /// [`Pipeline::classify`] for a particle whose travel reaches its cell's nearest object
    /// or a kinematic object's sweep.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn classify_near(
        &self,
        frame: &Frame,
        pc: u32,
        cell: PositionEntry,
        position: &mut Vec3,
        velocity: &mut Vec3,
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
            return Class::Exact(ExactWork {
                slot: ExactWork::ONE,
                travel: f32::from(cell.nearest),
            });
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
        let Some(dc) = self.grid.direction_cell(v) else {
            stats.particles += 1;
            stats.out_of_window += 1;
            return Class::Exact(ExactWork::FALLBACK);
        };
        let key = Grid::<NX, NY, NZ, NU, NV>::key(pc, dc);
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
        let travel = libm::sqrtf(l2);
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
        Class::Exact(ExactWork {
            slot: if e.all { u32::MAX } else { slot as u32 },
            travel,
        })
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
        let p = *position;
        let travel = libm::sqrtf(d.length_squared());
        let key = Grid::<NX, NY, NZ, NU, NV>::key(pc, self.reach_class(travel));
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
        Class::Exact(ExactWork {
            slot: if e.all { u32::MAX } else { slot as u32 },
            travel,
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

    /// The direct strategy's exact path for particle `i`, which its screen did not clear:
    /// counted, then [`Pipeline::resolve_every`] (left unchanged if not finite).
    #[inline(never)]
    fn exhaustive<E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let Some(body) = particles.body(i) else {
            return;
        };
        stats.particles += 1;
        if !(body.position.is_finite() && body.velocity.is_finite()) {
            stats.invalid += 1;
            return;
        }
        stats.exhaustive += 1;
        self.resolve_every(frame, body, stats, events);
    }

    /// The direct strategy's exact test and response of one particle: every object, as the
    /// reference tests; after a bounce, every object again unless the scene's screen clears
    /// the rest of the step (no table is read: the reference's hits, fewer tests).
    #[inline]
    fn resolve_every<E: EventSink>(
        &self,
        frame: &Frame,
        body: Body<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let probe = body.probe;
        let scene = &self.scene;
        let r = resolve(
            scene,
            &self.movers,
            Subject {
                position: *body.position,
                velocity: *body.velocity,
                life: body.life,
                probe,
                index: body.index,
            },
            frame.dt,
            Plan {
                first: FirstTest::All,
                movers: true,
                // After a bounce, the scene's own screen (no table): most rebounds clear it.
                later: |p, d| {
                    if scene.misses(p, d, probe) {
                        FirstTest::Nothing
                    } else {
                        FirstTest::All
                    }
                },
                movers_later: |p, d| self.movers_reach(p, d),
            },
            self.settings.max_bounces,
            events,
        );
        *body.position = r.position;
        *body.velocity = r.velocity;
        r.record(stats);
    }

    /// The exact test and response of particle `i`, which [`Pipeline::classify`] returned as
    /// [`Class::Exact`] (same frame, same particle state).
    #[inline]
    pub fn finish(
        &self,
        frame: &Frame,
        work: ExactWork,
        particles: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
    ) {
        self.finish_with(frame, work, particles, i, stats, &mut NoEvents);
    }

    /// [`Pipeline::finish`], reporting the particle's hits to `events`.
    #[inline]
    pub fn finish_with<E: EventSink>(
        &self,
        frame: &Frame,
        work: ExactWork,
        particles: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let Some(body) = particles.body(i) else {
            return;
        };
        if self.direct && work.is_fallback() {
            self.resolve_every(frame, body, stats, events);
        } else {
            self.finish_body(frame, work, body, stats, events);
        }
    }

    /// [`Pipeline::finish_with`] on one particle's state.
    #[inline]
    fn finish_body<E: EventSink>(
        &self,
        frame: &Frame,
        work: ExactWork,
        body: Body<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let first = if work.slot == ExactWork::ONE {
            FirstTest::One(work.travel as usize)
        } else if work.slot == ExactWork::NOTHING.slot {
            FirstTest::Nothing
        } else {
            match self.cells.get(work.slot as usize) {
                None => FirstTest::Near,
                Some(e) => {
                    let start = e.start as usize;
                    let list = self.pool.get(start..start + e.len as usize).unwrap_or(&[]);
                    FirstTest::Listed {
                        list,
                        travel: work.travel,
                        pad: self.point_pad,
                    }
                }
            }
        };
        let p = *body.position;
        let v = *body.velocity;
        let movers = work.is_fallback() || self.movers_reach(p, v * frame.dt);
        let r = resolve(
            &self.scene,
            &self.movers,
            Subject {
                position: p,
                velocity: v,
                life: body.life,
                probe: body.probe,
                index: body.index,
            },
            frame.dt,
            Plan {
                first,
                movers,
                later: |p, d| self.reach(p, d),
                movers_later: |p, d| self.movers_reach(p, d),
            },
            self.settings.max_bounces,
            events,
        );
        *body.position = r.position;
        *body.velocity = r.velocity;
        r.record(stats);
    }

    /// The static objects a segment from `p` along `d` can reach, by its position cell's
    /// bounds (used after a bounce, where the particle's 5-D cell no longer describes its
    /// motion).
    #[inline]
    fn reach(&self, p: Vec3, d: Vec3) -> FirstTest<'static> {
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        let Some(cell) = self.positions.get(pc as usize).filter(|_| inside) else {
            return FirstTest::Near;
        };
        let l2 = d.length_squared();
        if l2 < cell.near_sq {
            FirstTest::Nothing
        } else if self.settings.nearest_shortcut && l2 < cell.second_sq {
            FirstTest::One(usize::from(cell.nearest))
        } else {
            FirstTest::Near
        }
    }
}

/// Particles per chunk of [`Pipeline::step_slice`].
const CHUNK: usize = 256;

/// The particles of a chunk that the first pass left for a cell not yet in the table (their
/// index in the chunk and the cell key), in particle order. At most one per particle, so a
/// push into it cannot fail; were it to, the particle would be left out of the list.
pub(crate) type Deferred = heapless::Vec<(u32, u32), CHUNK>;

/// Calls `listed(j)` for every `j` with `far[j] == 0`, in order, reading the flags eight at
/// a time; returns how many flags are set (1).
#[inline(always)]
pub(crate) fn for_each_listed(far: &[u8], mut listed: impl FnMut(usize)) -> u64 {
    let mut moved = 0u64;
    for (w, word) in far.chunks(8).enumerate() {
        let mut bytes = [1u8; 8];
        bytes[..word.len()].copy_from_slice(word);
        let flags = u64::from_le_bytes(bytes);
        moved += u64::from(flags.count_ones()) - (8 - word.len() as u64);
        let mut near = !flags & 0x0101_0101_0101_0101;
        while near != 0 {
            listed(8 * w + (near.trailing_zeros() / 8) as usize);
            near &= near - 1;
        }
    }
    moved
}
