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
//! # Carried angles
//! A view with [`Particles::with_angles`] hands step 4 each particle's direction as angles
//! in the window's frame. The direction cell is then their quantisation
//! ([`Grid::direction_cell_of`]: no `atan2`), kept only if the particle's displacement `d`
//! passes the chosen cell's cone test, `local(d) · a >= |d| (cos α + 64 ε)`, with `a` the
//! cell's axis in the window's frame and `α` the half-angle of [`Grid::direction_cone`]
//! (from a table of `NU + NV` rows filled when the pipeline is built: no trigonometry per
//! particle). The computed dot product, the frame's rotation, the axis's normalisation and
//! `|d|` are off by about `25 ε |d|` together (`Grid::carried_row` counts them), so a
//! displacement that passes is
//! within `α` of the axis of the cone the cell's entry was built from, hence inside the
//! cone from anywhere in the box: the entry's list holds every object it can reach, as for
//! its own cell. Angles that fail (stale after a bounce, wrong, rounded across a face by
//! more than the margins, NaN, infinite, outside the window) bin the velocity as without
//! angles. A cell only decides which objects the exact test may skip, and that test's
//! result does not depend on which conservative list it is given, so in conservative mode
//! the step's bits are those without angles, whatever the angles (`tests/angles.rs`);
//! what may differ is which cells get entries, hence the counts of culled and tested
//! particles. [`crate::SoaParticles::with_angles`] hands them over for separate arrays.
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
//!
//! # Where the code lives
//! This file holds the [`Pipeline`], its construction (the position table and the clearance
//! key) and the stepping methods; the rest sits in files named after what they hold:
//! `settings` ([`Settings`] and its parts), [`split`] (the split API for parallel drivers: a step's
//! opening and closing, its per-run and per-particle steps, and their values), `first_pass` (steps 1 to 3), `classify` (steps 4 and 5, and the
//! position lists' test), `finish` (the exact tests and the response), `cells` (the cell
//! table, its thresholds and its ageing), `planes` (the plane table) and `movers` (the
//! kinematic bounds).

use crate::clearance::{ClearanceKey, KeyHasher};
use crate::events::{EventSink, NoEvents};
use crate::forces::Forces;
use crate::grid::Grid;
use crate::kinematic::KinematicSet;
use crate::particles::Particles;
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::storage::{CellEntry, PlaneEntry, PoolEntry, PositionEntry, Storage};
use crate::{ConfigError, StepError};
use glam::Vec3;

mod carried;
mod cells;
mod classify;
mod finish;
mod first_pass;
mod movers;
mod planes;
mod settings;
pub mod split;

pub use cells::AGEING_INTERVAL;
pub(crate) use first_pass::{for_each_listed, Near};
pub use settings::{Culling, Settings, Strategy, DIRECT_MAX_COST, MAX_RAYS};
pub(crate) use split::check_dt;
use split::Work;
pub use split::{Class, ExactWork, Frame, OnMiss, Outcome};

/// Most objects a scene may hold (object indices are stored as `u16`).
pub const MAX_OBJECTS: usize = u16::MAX as usize;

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
/// let mut pipeline = Pipeline::new(grid, &scene, Settings::default(), storage.for_grid(&grid)).unwrap();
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
    /// The direction cells' axes and cosine bounds for carried angles
    /// ([`Particles::with_angles`]).
    carried: carried::CarriedTable<NU, NV>,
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
            carried: carried::CarriedTable::new(&grid),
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
        self.step_with(particles, dt, &(), &mut NoEvents)
    }

    /// A whole frame in one pass: each particle's velocity gets `forces`
    /// ([`crate::forces`]; `&()` for none) in the pass that moves and collides it, and every
    /// hit goes to `events` ([`crate::events`]; [`NoEvents`] for none). The bits are those of
    /// applying the forces to every particle first and then calling [`Pipeline::step`] (with
    /// no forces, events change nothing); the particles' memory is read and written once
    /// instead of twice. Errors as [`Pipeline::step`] (then nothing is changed, forces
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
            let mut defer = |i: usize, key: u32| {
                let _ = missing.push((i as u32, key));
            };
            self.run_chunk(
                &frame, &mut chunk, forces, &mut near, &mut stats, &mut defer, events,
            );
            self.step_deferred(&frame, &missing, &mut chunk, &mut stats, events);
            start = end;
        }
        self.end_frame(&frame, &mut stats);
        Ok(stats)
    }

    /// The particles of a chunk that `run_chunk` deferred (`missing`: index in `chunk`, cell
    /// key): each cell is inserted in particle order, then its particle stepped with
    /// [`OnMiss::Exact`], which is what the split API's callers do too.
    pub(crate) fn step_deferred<E: EventSink>(
        &mut self,
        frame: &Frame,
        missing: &Deferred,
        chunk: &mut Particles<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        for &(i, key) in missing {
            self.insert_cell(key, stats);
            self.step_one(frame, chunk, i as usize, OnMiss::Exact, stats, events);
        }
    }
}

/// Particles per chunk of [`Pipeline::step_slice`].
const CHUNK: usize = 256;

/// The particles of a chunk that the first pass left for a cell not yet in the table (their
/// index in the chunk and the cell key), in particle order. At most one per particle, so a
/// push into it cannot fail; were it to, the particle would be left out of the list.
pub(crate) type Deferred = heapless::Vec<(u32, u32), CHUNK>;
