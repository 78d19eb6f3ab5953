//! What a pipeline is built with: [`Settings`] (culling mode, bounces, particle radius, the
//! nearest-object shortcut, the 5-D cells, the [`Strategy`]) and their limits.
//!
//! Plain `Copy` values, validated when built (else a [`crate::ConfigError`]), so that a
//! pipeline holding them never checks them again; the pipeline reads the fields directly.
//! O(1) each.

use crate::ConfigError;
#[cfg(doc)]
use crate::{scene::Scene, Pipeline};

/// Most rays a sampled cone may use.
pub const MAX_RAYS: u32 = 1024;

/// How a cell's cone is tested against the scene.
///
/// In `Sampled` mode a ray whose origin (the apex) is inside an object reports distance 0,
/// which says nothing about where particles can meet the object; the object's conservative
/// bound is used for that cell instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Culling {
    /// The paper's method: `rays` rays from the apex inside the cone; the smallest hit
    /// distance per object, lowered by `error_factor` (in `[0, 1)`). Fast to build, works for
    /// any shape with a ray query, but may miss an object that falls between rays.
    Sampled {
        /// Rays per cone, 1 to [`MAX_RAYS`].
        rays: u32,
        /// Fraction by which each sampled distance is reduced, in `[0, 1)`.
        error_factor: f32,
    },
    /// Provably safe bounds ([`crate::shape::Shape::cone_distance_bound`]): never misses a
    /// collision the reference finds.
    Conservative,
}

/// How a pipeline steps its particles ([`Settings::with_strategy`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// Chosen by [`Pipeline::new`] from the scene: [`Strategy::Direct`] when there are no
    /// kinematic objects and the scene's [`Scene::screen_cost`] is at most
    /// [`DIRECT_MAX_COST`] (a few spheres, planes and boxes), else [`Strategy::Grid`].
    Auto,
    /// The tables and the 5-D cells (the module docs), with the culling mode of the
    /// settings.
    Grid,
    /// No tables: every particle screened against every object, then the exact test for the
    /// ones the screen does not clear ([`crate::direct`]). Exact whatever the culling mode
    /// (the bits are the reference's).
    Direct,
}

/// The largest [`Scene::screen_cost`] (instructions per particle, roughly) for which
/// [`Strategy::Auto`] steps without the grid: about what the grid's first pass costs a
/// particle that is far from every object (the cell index, a table read, the move and the
/// bookkeeping), so that below it screening every object is cheaper than the table.
pub const DIRECT_MAX_COST: u32 = 128;

/// Pipeline settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    pub(super) culling: Culling,
    pub(super) max_bounces: u32,
    pub(super) nearest_shortcut: bool,
    pub(super) cells: bool,
    pub(super) max_radius: f32,
    pub(super) strategy: Strategy,
}

impl Default for Settings {
    /// Conservative culling, at most 4 bounces per step, the 5-D cells off (see
    /// [`Settings::with_cells`]).
    fn default() -> Self {
        Settings {
            culling: Culling::Conservative,
            max_bounces: 4,
            nearest_shortcut: true,
            cells: false,
            max_radius: 0.0,
            strategy: Strategy::Auto,
        }
    }
}

impl Settings {
    /// Conservative culling with at most `max_bounces` hits per particle per step (0 is taken
    /// as 1).
    pub fn conservative(max_bounces: u32) -> Result<Settings, ConfigError> {
        Settings::new(Culling::Conservative, max_bounces)
    }

    /// The paper's sampled culling.
    ///
    /// ```
    /// use pentagrid::Settings;
    /// assert!(Settings::sampled(16, 0.1, 4).is_ok());
    /// assert!(Settings::sampled(0, 0.1, 4).is_err());
    /// assert!(Settings::sampled(16, 1.0, 4).is_err());
    /// ```
    pub fn sampled(
        rays: u32,
        error_factor: f32,
        max_bounces: u32,
    ) -> Result<Settings, ConfigError> {
        Settings::new(Culling::Sampled { rays, error_factor }, max_bounces)
    }

    /// Settings from their parts, validated: sampled culling's `rays`
    /// ([`ConfigError::InvalidRays`]) and `error_factor` ([`ConfigError::InvalidErrorFactor`]).
    /// `max_bounces` is the most hits resolved per particle per step; 0 is taken as 1
    /// ([`Settings::with_max_bounces`]).
    ///
    /// ```
    /// use pentagrid::{Culling, Settings};
    /// assert_eq!(Settings::new(Culling::Conservative, 0).unwrap().max_bounces(), 1);
    /// ```
    pub fn new(culling: Culling, max_bounces: u32) -> Result<Settings, ConfigError> {
        if let Culling::Sampled { rays, error_factor } = culling {
            if rays == 0 || rays > MAX_RAYS {
                return Err(ConfigError::InvalidRays);
            }
            if !(error_factor.is_finite() && (0.0..1.0).contains(&error_factor)) {
                return Err(ConfigError::InvalidErrorFactor);
            }
        }
        Ok(Settings {
            culling,
            max_bounces: max_bounces.max(1),
            nearest_shortcut: true,
            // The cones are what sampled culling samples; conservative culling does better
            // without them (see `with_cells`).
            cells: matches!(culling, Culling::Sampled { .. }),
            max_radius: 0.0,
            strategy: Strategy::Auto,
        })
    }

    /// Build the pipeline for particles of radius up to `radius` (finite, `>= 0`; default 0:
    /// points). Every distance bound is lowered by it, so a larger value culls less; particle
    /// views with a larger radius are refused by the step. A radius above 0 needs shapes that
    /// can grow by it ([`crate::shape::Shape::supports_radius`]).
    ///
    /// ```
    /// use pentagrid::Settings;
    /// assert!(Settings::default().with_max_radius(0.05).is_ok());
    /// assert!(Settings::default().with_max_radius(-1.0).is_err());
    /// ```
    pub fn with_max_radius(mut self, radius: f32) -> Result<Settings, ConfigError> {
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(ConfigError::InvalidMaxRadius);
        }
        self.max_radius = radius;
        Ok(self)
    }

    /// The largest particle radius the pipeline is built for.
    #[inline]
    #[must_use]
    pub fn max_radius(&self) -> f32 {
        self.max_radius
    }

    /// The culling mode.
    #[inline]
    #[must_use]
    pub fn culling(&self) -> Culling {
        self.culling
    }

    /// With `on` (the default), a particle whose travel reaches only the nearest object of its
    /// position cell is tested exactly against that object, without binning its direction;
    /// with `off`, every particle within reach of an object goes through its 5-D cell, as in
    /// the paper. Exact either way: the shortcut changes cost, never results.
    #[must_use]
    pub fn with_nearest_shortcut(mut self, on: bool) -> Settings {
        self.nearest_shortcut = on;
        self
    }

    /// Whether the nearest-object shortcut is on.
    #[inline]
    #[must_use]
    pub fn nearest_shortcut(&self) -> bool {
        self.nearest_shortcut
    }

    /// With `on`, a particle the position table and the nearest-object shortcut do not
    /// decide goes through its 5-D cell (its cone and per-particle test, steps 4 and 5 of
    /// the module docs). With `off`, the grid is a classic uniform grid: such a particle is
    /// tested exactly against every object within reach of its *position* cell, whatever its
    /// direction (see "Without the 5-D cells" in the module docs). Exact either way in
    /// conservative mode (the reference's bits); it changes cost, and what sampled culling
    /// may miss.
    ///
    /// Default: off with conservative culling, on with sampled culling (the paper's method,
    /// whose cones the sampling needs). `pentagrid ablate` measured the grid with and without
    /// the cells on seven scenes in conservative mode, and the cells made no scene faster
    /// (the time without them over the time with them was 0.50 to 1.03: `docs/ablation.md`
    /// in the repository), so the conservative default leaves them off.
    ///
    /// ```
    /// use pentagrid::Settings;
    /// assert!(!Settings::default().cells());
    /// assert!(Settings::default().with_cells(true).cells());
    /// assert!(Settings::sampled(16, 0.1, 4).unwrap().cells());
    /// ```
    #[must_use]
    pub fn with_cells(mut self, on: bool) -> Settings {
        self.cells = on;
        self
    }

    /// Whether the 5-D cells are on.
    #[inline]
    #[must_use]
    pub fn cells(&self) -> bool {
        self.cells
    }

    /// At most `max_bounces` hits resolved per particle per step (0 is taken as 1): the one
    /// setting [`crate::reference`] and [`crate::direct::step_with`] read.
    ///
    /// ```
    /// use pentagrid::Settings;
    /// assert_eq!(Settings::default().with_max_bounces(8).max_bounces(), 8);
    /// assert_eq!(Settings::default().with_max_bounces(0).max_bounces(), 1);
    /// ```
    #[must_use]
    pub fn with_max_bounces(mut self, max_bounces: u32) -> Settings {
        self.max_bounces = max_bounces.max(1);
        self
    }

    /// Most hits resolved per particle per step (at least 1: 0 was taken as 1).
    #[inline]
    #[must_use]
    pub fn max_bounces(&self) -> u32 {
        self.max_bounces
    }

    /// Step with `strategy` (default [`Strategy::Auto`]); [`Pipeline::strategy`] tells the one
    /// a pipeline chose.
    ///
    /// ```
    /// use pentagrid::{Settings, Strategy};
    /// let s = Settings::default().with_strategy(Strategy::Grid);
    /// assert_eq!(s.strategy(), Strategy::Grid);
    /// ```
    #[must_use]
    pub fn with_strategy(mut self, strategy: Strategy) -> Settings {
        self.strategy = strategy;
        self
    }

    /// The strategy asked for.
    #[inline]
    #[must_use]
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }
}
