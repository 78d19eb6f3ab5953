//! Free balls: the room a particle knows it has, carried from one step to the next.
//!
//! A particle far from every object is the common case (nine in ten in the game scene),
//! and the grid strategy's first pass spends most of a step on it: the position cell's
//! index and a read of the position table, to learn again what the last step already knew.
//! A *free ball* remembers it. When the table clears a particle, the pass also records a
//! ball around its start point whose radius is the table's bound for that cell: no object
//! (grown by [`Settings::max_radius`](crate::Settings::max_radius)) reaches into it. On the
//! next steps, a particle whose start and end points are both inside its ball moves with two
//! squared distances and no table read (a ball is convex, so the whole segment is inside);
//! only when it leaves the ball is the table asked again and the ball renewed.
//!
//! **The bits do not depend on the balls.** A ball only decides that a particle is far,
//! and a far particle moves to `p + v dt` exactly as an exact test that finds nothing would
//! move it. A step with balls gives the bits of the same step without them, and so the
//! determinism of every path carries over (`tests/clearance.rs` checks it frame by frame).
//!
//! **Whatever the caller does to the particles, a ball stays true.** A ball says where the
//! objects are not, not where its particle is: a particle moved, respawned or swapped with
//! another one between steps simply fails the test (its start is not inside) or passes it
//! with a ball that is still free. The only thing that makes a ball false is a different
//! scene, so the balls are tied to the tables that built them by a [`ClearanceKey`]: a step
//! whose pipeline has another key (a rebuilt scene, other settings, another grid) forgets
//! every ball first (one pass of writes) and starts over.
//!
//! Cost: 16 bytes a particle of caller storage ([`FreeBall`]), read by every step and
//! written when a ball is renewed. Used by the grid strategy's first pass over `Vec3`
//! arrays with no kinematic objects (their motion would have to be subtracted from every
//! ball); the other paths leave the balls as they are, which keeps them true. Counted in
//! [`StepStats::carried`](crate::StepStats::carried).
//!
//! ```
//! use pentagrid::shape::Sphere;
//! use pentagrid::{Aabb, ClearanceKey, Collider, Conversion, DirectionWindow, FixedStorage,
//!     FreeBall, Grid, Particles, Pipeline, Response, Settings, Strategy};
//! use glam::Vec3;
//! let rocks: [Collider<Sphere>; 2] = [
//!     Collider::new(Sphere::new(Vec3::new(3.0, 0.0, 0.0), 0.5).unwrap(), Response::default()),
//!     Collider::new(Sphere::new(Vec3::new(-3.0, 0.0, 0.0), 0.5).unwrap(), Response::default()),
//! ];
//! let grid = Grid::<8, 8, 8, 16, 8>::new(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)),
//!     DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Precise).unwrap();
//! let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
//! let settings = Settings::default().with_strategy(Strategy::Grid);
//! let mut pipeline = Pipeline::new(grid, &rocks, settings, storage.as_storage()).unwrap();
//! let (mut p, mut v) = ([Vec3::new(0.0, 0.1, 0.2)], [Vec3::new(0.0, 0.5, 0.0)]);
//! let (mut balls, mut key) = ([FreeBall::UNKNOWN], ClearanceKey::NONE);
//! let mut carried = 0;
//! for _ in 0..10 {
//!     let mut parts = Particles::new(&mut p, &mut v).unwrap()
//!         .with_clearance(&mut balls, &mut key).unwrap();
//!     carried += pipeline.step(&mut parts, 1.0 / 60.0).unwrap().carried;
//! }
//! assert_eq!(key, pipeline.clearance_key());
//! assert!(balls[0].radius() > 0.0);
//! assert_eq!(carried, 9); // the first step asked the table, the others their ball
//! ```

use glam::Vec3;

/// A ball that holds no object of one pipeline's scene, each object grown by the pipeline's
/// largest particle radius: a particle whose segment starts and ends inside it cannot touch
/// anything. Centre in world units; 16 bytes (`#[repr(C)]`: the centre's `x, y, z`, then
/// the squared radius, four `f32`s). [`FreeBall::UNKNOWN`] holds nothing (every test fails),
/// the value to start from; so does an all-zero ball (a radius of 0 holds no point), which
/// lets a C caller start from zeroed memory.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct FreeBall {
    centre: Vec3,
    /// The squared radius; negative for [`FreeBall::UNKNOWN`].
    radius_sq: f32,
}

impl FreeBall {
    /// No ball: the next step asks the table.
    pub const UNKNOWN: FreeBall = FreeBall {
        centre: Vec3::ZERO,
        radius_sq: -1.0,
    };

    /// A ball of squared radius `radius_sq` around `centre` (only the pipeline makes them).
    #[inline(always)]
    pub(crate) fn new(centre: Vec3, radius_sq: f32) -> FreeBall {
        FreeBall { centre, radius_sq }
    }

    /// Whether the segment from `p` to `e` lies inside the ball: both ends strictly inside
    /// (`false` for NaN). Two squared distances, no branch.
    #[inline(always)]
    pub(crate) fn holds(&self, p: Vec3, e: Vec3) -> bool {
        ((p - self.centre).length_squared() < self.radius_sq)
            & ((e - self.centre).length_squared() < self.radius_sq)
    }

    /// The centre (world units).
    #[inline]
    #[must_use]
    pub fn centre(&self) -> Vec3 {
        self.centre
    }

    /// The radius (world units); 0 for [`FreeBall::UNKNOWN`].
    #[inline]
    #[must_use]
    pub fn radius(&self) -> f32 {
        if self.radius_sq > 0.0 {
            libm::sqrtf(self.radius_sq)
        } else {
            0.0
        }
    }
}

impl Default for FreeBall {
    fn default() -> Self {
        FreeBall::UNKNOWN
    }
}

/// Which tables a set of [`FreeBall`]s was built from: a 64-bit digest of the pipeline's
/// grid bounds, dimensions and position table ([`crate::Pipeline::clearance_key`]). Two
/// pipelines with the same key have the same table, so a ball true for one is true for the
/// other; a digest collision between different tables (odds about 2^-64 a pair) is the one
/// way a stale ball could be kept. Keep it next to the balls; [`ClearanceKey::NONE`] (the
/// default) matches no pipeline. `#[repr(transparent)]` over a `u64` (0 is `NONE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(transparent)]
pub struct ClearanceKey(pub(crate) u64);

impl ClearanceKey {
    /// Built by no pipeline: the first step forgets the balls and keys them.
    pub const NONE: ClearanceKey = ClearanceKey(0);
}

/// FNV-1a over 32-bit words, never 0 (the digest behind [`ClearanceKey`]).
pub(crate) struct KeyHasher(u64);

impl KeyHasher {
    pub(crate) fn new() -> KeyHasher {
        KeyHasher(0xCBF2_9CE4_8422_2325)
    }

    pub(crate) fn word(&mut self, w: u32) {
        for b in w.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01B3);
        }
    }

    pub(crate) fn finish(&self) -> ClearanceKey {
        ClearanceKey(self.0 | 1)
    }
}

/// The balls a [`crate::Particles`] view carries.
#[derive(Debug)]
pub(crate) enum Balls<'a> {
    /// None.
    None,
    /// Handed in with their key, not yet checked against a pipeline.
    Unchecked {
        balls: &'a mut [FreeBall],
        key: &'a mut ClearanceKey,
    },
    /// Checked against the pipeline stepping the view (a view split from a checked one).
    Checked(&'a mut [FreeBall]),
}

impl<'a> Balls<'a> {
    /// Forget the balls unless `key` built them; then they are checked.
    pub(crate) fn check(&mut self, key: ClearanceKey) {
        if let Balls::Unchecked { .. } = self {
            let Balls::Unchecked { balls, key: held } = core::mem::replace(self, Balls::None)
            else {
                return;
            };
            if *held != key {
                for b in balls.iter_mut() {
                    *b = FreeBall::UNKNOWN;
                }
                *held = key;
            }
            *self = Balls::Checked(balls);
        }
    }

    /// The checked balls of `[start, end)` (clamped); unchecked ones are not handed on.
    pub(crate) fn range_mut(&mut self, start: usize, end: usize) -> Balls<'_> {
        match self {
            Balls::Checked(b) => {
                let end = end.min(b.len());
                Balls::Checked(&mut b[start.min(end)..end])
            }
            _ => Balls::None,
        }
    }

    /// The two halves at `mid` (clamped); unchecked balls are not handed on.
    pub(crate) fn split(self, mid: usize) -> (Balls<'a>, Balls<'a>) {
        match self {
            Balls::Checked(b) => {
                let (x, y) = b.split_at_mut(mid.min(b.len()));
                (Balls::Checked(x), Balls::Checked(y))
            }
            _ => (Balls::None, Balls::None),
        }
    }

    /// The checked balls, if any.
    #[inline(always)]
    pub(crate) fn checked(&mut self) -> Option<&mut [FreeBall]> {
        match self {
            Balls::Checked(b) => Some(b),
            _ => None,
        }
    }
}
