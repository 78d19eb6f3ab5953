//! Particle–particle collisions: balls of one set pushed apart and bounced off each other.
//!
//! The rest of the crate collides particles with a scene; this module collides them with each
//! other, the paper's future work ("collisions ... between particles of the same system").
//! Particles need a radius ([`Particles::with_radius`] or [`Particles::with_radii`]); two
//! particles `i`, `j` are in *contact* when their centres are closer than `r_i + r_j`
//! (squared distance against squared sum, strictly less), and — with [`step_masked`] — their
//! masks share a bit. Points (radius 0) touch nothing but balls that reach their centre.
//!
//! # The step
//! [`step`] moves no particle along its velocity: it resolves contacts in place. It runs
//! *scans*; each scan finds every contact of the current state and, unless it is the last,
//! computes for every contact, from that state alone (a Jacobi iteration, not Gauss–Seidel):
//!
//! - a **push-out** along the contact normal `n = (x_j - x_i) / |x_j - x_i|` (`+x` when the
//!   centres coincide) of half the overlap `r_i + r_j - |x_j - x_i|` each, `i` backwards and
//!   `j` forwards; a particle with `k` contacts moves by the mean of its `k` push-outs (so a
//!   particle squeezed from all sides does not overshoot: this is what lets a granular pile
//!   settle);
//! - if the pair approaches (`v_n = (v_j - v_i) · n < 0`), an **impulse** of equal masses
//!   with restitution `e`: `j_n = (1 + e) / 2 · (-v_n)`, `v_i -= j_n n`, `v_j += j_n n`
//!   (the relative normal speed becomes `-e v_n`), and **Coulomb friction** along the
//!   relative tangential velocity `v_t`: `j_t = min(μ j_n, |v_t| / 2)` (at most what stops
//!   the sliding), equal and opposite. Velocity changes are summed over contacts, not
//!   averaged, so that every pair's impulses cancel exactly.
//!
//! Then every particle gets its sums. The scans stop after [`PairSettings::with_iterations`]
//! corrections, or earlier once a scan finds no contact or no overlap deeper than
//! [`PairSettings::with_tolerance`] (after at least one correction, so touching pairs still
//! get their impulse); the last scan only measures. **"No pair deeper than the tolerance"**
//! therefore means: [`PairStats::max_overlap`], the deepest overlap of the final state among
//! pairs that may collide, is at most the tolerance, or the iterations ran out first (then
//! the stats say by how much). A scan costs one rebuild of the cell lists and one pass over
//! the candidate pairs; a step costs `corrections + 1` scans.
//!
//! # Sums in fixed point: the same bits whatever the order
//! Each contact's push-outs and velocity changes are computed in `f32` from the pair's state
//! (the particle of lower index first, so the value does not depend on how the pair was
//! found), converted to `f64`, scaled by `2^32` and truncated to `i64`; the two particles get
//! exactly opposite integers and the integers are added. Integer addition is associative, so
//! a particle's sums — and therefore the bits of the step — do not depend on the order in
//! which pairs are visited: not on the number of cells, not on the capacity of the cell lists
//! (the overflow below), not on how a parallel driver splits the work. Momentum is conserved
//! exactly in the sums (every impulse has its exact negative) and to one `f32` rounding per
//! particle and component when the sums are added to the velocities. The quantum is `2^-32`
//! (2.3e-10 world units, or units per second); a sum is exact up to `2^31` in magnitude
//! (each term saturates there).
//!
//! # Threads
//! [`step_with_runner`] hands two pieces of each scan to a [`PairRunner`]: the sort's first
//! pass ([`BucketJob`]: every particle's bucket, computed once, which any split of the
//! particles gives alike), and, once the cell lists are sorted, the pair tests, which it may
//! split into parts ([`PairJob::scan`]: slabs of whole planes of buckets holding about as
//! many particles each, the overflow dealt round them) on
//! threads, each into a table of its own — only as long as the slots the part writes
//! ([`PairJob::slots`], [`PairJob::scan_slots`]: its slab and the plane after it, about
//! `n / parts` entries) — and add the tables ([`PairScratch::add`]); the std adapter's
//! `pentagrid_std::pairs::ParallelPairs` does both on rayon. Integer sums make the split
//! invisible: the same bits and counters as [`step`]. The sort's counting and placement,
//! the merge and the apply pass stay serial.
//!
//! # The cell lists
//! Contacts are found in a uniform grid of cubes of side `h` ([`PairSettings::with_cell_size`],
//! at least `2 max r`, by default exactly that), rebuilt every scan, in caller storage
//! ([`PairStorage`]): cell `(cx, cy, cz) = floor(x / h)` is folded onto a torus of `m³`
//! *buckets* (`m` per axis, the largest power of two, at least 4, with `m³ + 1 <=` the
//! length of the start table), bucket `(cx mod m) + m (cy mod m) + m² (cz mod m)`. A
//! counting sort (stable: ascending particle index inside a bucket) writes the particles'
//! indices bucket by bucket: the `k`-th entry of the lists is the particle's *slot*.
//! Two particles in contact are at most `h` apart, so their cells differ by at most one on
//! each axis and their buckets are equal or torus neighbours; with `m >= 3` the 26
//! neighbours of a bucket are distinct, so each bucket is paired with itself and 13 forward
//! neighbours and every candidate pair is visited exactly once. Cells far apart that fold
//! onto the same bucket only add distance tests, never a wrong or a missed contact.
//!
//! The scans work in slots. A row's buckets follow each other in the lists, so the 13
//! forward neighbours of a bucket are 5 runs of consecutive slots (the rest of the bucket
//! and the next bucket of the row; three buckets of each of four rows), walked without a
//! look-up per bucket. The sums go into the scratch table by slot, so a bucket's writes are
//! neighbours in memory too (the apply pass maps slots back to particles). With a table of
//! positions ([`PairStorage::with_positions`]: the listed particles' positions, predicted if
//! so, and radii, copied in slot order after the sort) the neighbours' positions are read in
//! order instead of from the caller's arrays at random. A particle's loop loads it once;
//! each kind of scan (masks or not, predictions or not, one radius or many, the table or
//! not) has its own compiled loop, with no test of the kind inside. None of this moves a
//! bit: every contact computes the same `f32` values, and the sums do not depend on order.
//!
//! # Overflow: never dropped
//! The cell lists hold as many particles as their index table (`order`); the particles
//! beyond (the finite particles from the first that does not fit, in index order) are
//! *overflow*: each is tested against every other particle, in O(n), and their count is
//! [`PairStats::overflow`]. Because the sums are order-free, a step with overflow gives the
//! same bits as one with room (`tests/pairs.rs` checks it). The scratch table (one
//! [`PairScratch`] per particle) cannot overflow: a shorter one is
//! [`PairError::StorageTooSmall`], returned before anything is changed.
//!
//! # Bad input
//! Particles with a NaN or infinite position or velocity component are left unchanged and
//! take part in no contact ([`PairStats::skipped`]). Every particle handed to the step is
//! counted once in `listed`, `overflow` or `skipped` ([`PairStats::accounted`]). Nothing
//! panics: indices come from the sort, casts saturate, sums wrap.
//!
//! # Cost and storage sizing
//! Per scan: O(n + m³) for the sort (two passes over the particles, one over the buckets),
//! and one distance test per candidate pair (a pair in the same or a neighbouring bucket);
//! with a bucket count around the particle count or more and `h = 2 r`, that is about 14
//! bucket visits and a few tests per particle. Storage: 4 bytes per bucket (`m³ + 1`
//! entries), 4 per listed particle and 16 more for the table of positions, 56 per particle
//! of scratch; [`FixedPairStorage`] is the no-heap form. For 100,000 particles: 64³ buckets
//! (1 MiB), 400 KB of indices, 1.6 MB of positions, 5.6 MB of scratch. Measured figures
//! (`cargo run --release --example pairs_bench`, 100,000 balls at a volume fraction of 0.3)
//! are in `docs/features.md`.
//!
//! # In one frame with the scene
//! Two orders, one per push-out mode:
//! - **free particles** (sprays, clouds): the scene step (the particles move by `v dt` and
//!   bounce off the scene), then [`step`] with push-outs as positions (the default): the
//!   frame ends with the pairs resolved to the tolerance;
//! - **particles resting on the scene** (piles, grains in a container): [`step`] with
//!   push-outs as velocities over the frame's `dt`
//!   ([`PairSettings::with_push_velocity`]: contacts between the positions predicted a step
//!   ahead), then the scene step, which moves the particles apart with its collision tests,
//!   so that no push carries a particle into a wall. This is the order of the example below
//!   and of `cargo run --release --example grains`.
//!
//! ```
//! use pentagrid::pairs::{self, FixedPairStorage, PairSettings};
//! use pentagrid::shape::{Cuboid, Inverted};
//! use pentagrid::{direct, Collider, Gravity, NoEvents, Particles, Response, Settings};
//! use glam::Vec3;
//! // A tank and 1,000 grains of radius 0.05 dropped in a heap.
//! let tank = [Collider::new(
//!     Inverted::new(Cuboid::from_corners(Vec3::ZERO, Vec3::new(1.0, 4.0, 1.0))?),
//!     Response::new(0.2, 0.3)?,
//! )];
//! let mut pos: Vec<Vec3> = (0..1000)
//!     .map(|i| Vec3::new(0.1 + 0.08 * (i % 10) as f32, 0.1 + 0.08 * (i / 100) as f32,
//!         0.1 + 0.08 * (i / 10 % 10) as f32))
//!     .collect();
//! let mut vel = vec![Vec3::ZERO; 1000];
//! let dt = 1.0 / 60.0;
//! let settings = PairSettings::new(0.1, 0.3)?.with_iterations(8).with_push_velocity(dt)?;
//! // 16³ buckets, 1,000 particles (the cell lists and the scratch: 60 KB).
//! let mut storage = Box::new(FixedPairStorage::<4097, 1000>::new());
//! let gravity = Gravity(Vec3::new(0.0, -9.81, 0.0));
//! for _ in 0..60 {
//!     let mut parts = Particles::new(&mut pos, &mut vel)?.with_radius(0.05)?;
//!     let s = pairs::step(&mut parts, &settings, &mut storage.as_storage())?;
//!     assert_eq!(s.accounted(), 1000);
//!     direct::step_with(&tank, &mut parts, dt, &Settings::default(), &gravity, &mut NoEvents)?;
//! }
//! // The pile rests in the tank: every grain inside it.
//! assert!(pos.iter().all(|p| p.cmpgt(Vec3::ZERO).all() && p.cmplt(Vec3::new(1.0, 4.0, 1.0)).all()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::particles::{Particles, Radius};
use core::fmt;
use core::ops::Range;
use glam::Vec3;

/// The fixed-point scale of the sums: `2^32`.
const SCALE: f64 = (1u64 << 32) as f64;

/// `x` in fixed point: `x 2^32` truncated towards zero (saturating; NaN is 0).
#[inline(always)]
fn fixed(x: f32) -> i64 {
    (f64::from(x) * SCALE) as i64
}

/// What the pair step cannot work with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairError {
    /// Restitution not finite or outside `[0, 1]`.
    InvalidRestitution,
    /// Friction not finite or negative.
    InvalidFriction,
    /// Tolerance not finite or negative.
    InvalidTolerance,
    /// Cell size not finite, negative, or below twice the largest radius.
    InvalidCellSize,
    /// The scratch table is shorter than the particles, or the start table has fewer than
    /// 65 entries (4³ buckets and the end).
    StorageTooSmall,
    /// The masks are not one per particle, or a view's slices differ in length.
    LengthMismatch,
    /// The time step of [`PairSettings::with_push_velocity`] is not finite and positive.
    InvalidDt,
    /// The packing fraction of [`DensitySettings::new`] is not in `(0, 1]`.
    InvalidPacking,
}

impl fmt::Display for PairError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PairError::InvalidRestitution => {
                "PairSettings::new: restitution must be finite and in [0, 1]"
            }
            PairError::InvalidFriction => "PairSettings::new: friction must be finite and >= 0",
            PairError::InvalidTolerance => {
                "PairSettings::with_tolerance: tolerance must be finite and >= 0"
            }
            PairError::InvalidCellSize => {
                "pairs::step: the cell size must be finite and at least twice the largest radius"
            }
            PairError::StorageTooSmall => {
                "pairs::step: the scratch table must hold every particle and the start table at least 65 entries"
            }
            PairError::InvalidPacking => {
                "DensitySettings::new: the packing fraction must be in (0, 1]"
            }
            PairError::InvalidDt => {
                "PairSettings::with_push_velocity: the time step must be finite and > 0"
            }
            PairError::LengthMismatch => {
                "pairs::step: the masks, positions and velocities must have one entry per particle"
            }
        })
    }
}

impl core::error::Error for PairError {}

/// How contacts respond, and how hard the step tries: see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSettings {
    restitution: f32,
    friction: f32,
    iterations: u32,
    tolerance: f32,
    cell: f32,
    /// Push-outs as velocities over this time step (0: as positions).
    push_dt: f32,
}

impl PairSettings {
    /// Restitution `e` in `[0, 1]` (0: the pair stops approaching, 1: elastic) and Coulomb
    /// friction `μ >= 0`; 4 corrections, tolerance 0 (every correction runs while a pair
    /// overlaps), cells of twice the largest radius.
    ///
    /// ```
    /// use pentagrid::pairs::{PairError, PairSettings};
    /// assert!(PairSettings::new(0.5, 0.2).is_ok());
    /// assert_eq!(PairSettings::new(1.5, 0.2), Err(PairError::InvalidRestitution));
    /// assert_eq!(PairSettings::new(0.5, f32::NAN), Err(PairError::InvalidFriction));
    /// ```
    pub fn new(restitution: f32, friction: f32) -> Result<PairSettings, PairError> {
        if !(0.0..=1.0).contains(&restitution) {
            return Err(PairError::InvalidRestitution);
        }
        if !(friction >= 0.0 && friction.is_finite()) {
            return Err(PairError::InvalidFriction);
        }
        Ok(PairSettings {
            restitution,
            friction,
            iterations: 4,
            tolerance: 0.0,
            cell: 0.0,
            push_dt: 0.0,
        })
    }

    /// At most `iterations` corrections per step (0: the step only measures).
    #[must_use]
    pub fn with_iterations(mut self, iterations: u32) -> PairSettings {
        self.iterations = iterations;
        self
    }

    /// Stop correcting (after the first correction) once no overlap is deeper than
    /// `tolerance` world units (finite, `>= 0`), or [`PairError::InvalidTolerance`].
    pub fn with_tolerance(mut self, tolerance: f32) -> Result<PairSettings, PairError> {
        if !(tolerance >= 0.0 && tolerance.is_finite()) {
            return Err(PairError::InvalidTolerance);
        }
        self.tolerance = tolerance;
        Ok(self)
    }

    /// Cells of side `size` world units (0: twice the step's largest radius). A size below
    /// twice the largest radius is refused by the step ([`PairError::InvalidCellSize`]);
    /// a larger one means fewer cells and more tests per cell. The bits do not depend on it.
    #[must_use]
    pub fn with_cell_size(mut self, size: f32) -> PairSettings {
        self.cell = size;
        self
    }

    /// Push-outs as velocities, on the positions a step of `dt` ahead: contacts are found
    /// between the *predicted* positions `x + v dt` (`dt` the frame's time step, finite and
    /// `> 0`, or [`PairError::InvalidDt`]), and a push-out `d` becomes `d / dt` added to the
    /// velocity, so that the prediction moves by `d`. Positions are left alone: the scene
    /// step that follows moves the particles apart *with its collision tests*, so a push
    /// never carries a particle into a wall or out of a container — what a pile resting on
    /// the scene needs. The stats' overlaps are those of the predicted positions.
    pub fn with_push_velocity(mut self, dt: f32) -> Result<PairSettings, PairError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(PairError::InvalidDt);
        }
        self.push_dt = dt;
        Ok(self)
    }

    /// The restitution.
    #[must_use]
    pub fn restitution(&self) -> f32 {
        self.restitution
    }

    /// The friction coefficient.
    #[must_use]
    pub fn friction(&self) -> f32 {
        self.friction
    }

    /// The largest number of corrections per step.
    #[must_use]
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The overlap below which corrections stop.
    #[must_use]
    pub fn tolerance(&self) -> f32 {
        self.tolerance
    }
}

/// One particle's sums of a scan (56 bytes): push-outs and velocity changes in fixed point,
/// and its contact count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairScratch {
    dp: [i64; 3],
    dv: [i64; 3],
    contacts: u32,
}

impl PairScratch {
    /// Add `other`'s sums (integer additions: any order gives the same bits).
    #[inline]
    pub fn add(&mut self, other: &PairScratch) {
        for k in 0..3 {
            self.dp[k] = self.dp[k].wrapping_add(other.dp[k]);
            self.dv[k] = self.dv[k].wrapping_add(other.dv[k]);
        }
        self.contacts = self.contacts.wrapping_add(other.contacts);
    }

    /// The six sums as words, for the sort's use of the table.
    #[inline(always)]
    fn words(&mut self) -> [&mut i64; 6] {
        let [a, b, c] = &mut self.dp;
        let [d, e, f] = &mut self.dv;
        [a, b, c, d, e, f]
    }

    /// Word `w` of [`PairScratch::words`] (0 beyond).
    #[inline(always)]
    fn word(&self, w: usize) -> i64 {
        match w {
            0..=2 => self.dp[w],
            3..=5 => self.dv[w - 3],
            _ => 0,
        }
    }

    /// An empty entry, for initialising storage.
    pub const EMPTY: PairScratch = PairScratch {
        dp: [0; 3],
        dv: [0; 3],
        contacts: 0,
    };
}

/// The pair step's tables, borrowed from the caller: see the [module docs](self).
#[derive(Debug)]
pub struct PairStorage<'a> {
    starts: &'a mut [u32],
    order: &'a mut [u32],
    scratch: &'a mut [PairScratch],
    near: &'a mut [[f32; 4]],
}

impl<'a> PairStorage<'a> {
    /// Storage from caller slices: `starts` (its length `L` gives `m³` buckets, `m` the
    /// largest power of two with `m³ + 1 <= L`; at least 65, `m = 4`), `order` (the cell
    /// lists' capacity, in particles) and `scratch` (at least one per particle). Their
    /// contents are overwritten.
    #[must_use]
    pub fn new(
        starts: &'a mut [u32],
        order: &'a mut [u32],
        scratch: &'a mut [PairScratch],
    ) -> PairStorage<'a> {
        PairStorage {
            starts,
            order,
            scratch,
            near: &mut [],
        }
    }

    /// With a table of the listed particles' positions (predicted, if so) and radii in the
    /// cell lists' order (16 bytes per entry, as long as `order`; overwritten): the sort
    /// writes it, and the scans read the neighbours' positions from it in order instead of
    /// from the particles' arrays at random. The same bits with or without it; a table
    /// shorter than the listed particles is not used. [`FixedPairStorage`] and
    /// `HeapPairStorage` have one.
    #[must_use]
    pub fn with_positions(mut self, near: &'a mut [[f32; 4]]) -> PairStorage<'a> {
        self.near = near;
        self
    }

    /// Buckets per axis (`m`; 0 if the start table has fewer than 65 entries).
    #[must_use]
    pub fn buckets_per_axis(&self) -> usize {
        side(self.starts.len())
    }

    /// Bytes the tables occupy.
    #[must_use]
    pub fn bytes(&self) -> usize {
        core::mem::size_of_val(self.starts)
            + core::mem::size_of_val(self.order)
            + core::mem::size_of_val(self.scratch)
            + core::mem::size_of_val(self.near)
    }
}

/// The largest power of two `m >= 4` with `m³ + 1 <= len` (0 if there is none).
fn side(len: usize) -> usize {
    let mut m = 0usize;
    let mut next = 4usize;
    while next
        .checked_pow(3)
        .is_some_and(|c| c.checked_add(1).is_some_and(|c| c <= len))
    {
        m = next;
        next *= 2;
    }
    m
}

/// Fixed-capacity storage: `S` start entries (buckets + 1) and `N` particles (cell lists,
/// their positions and scratch).
#[derive(Debug)]
pub struct FixedPairStorage<const S: usize, const N: usize> {
    starts: [u32; S],
    order: [u32; N],
    scratch: [PairScratch; N],
    near: [[f32; 4]; N],
}

impl<const S: usize, const N: usize> FixedPairStorage<S, N> {
    /// Empty storage (a `const fn`, so it can initialise a `static`).
    #[must_use]
    pub const fn new() -> Self {
        FixedPairStorage {
            starts: [0; S],
            order: [0; N],
            scratch: [PairScratch::EMPTY; N],
            near: [[0.0; 4]; N],
        }
    }

    /// Borrow as [`PairStorage`].
    pub fn as_storage(&mut self) -> PairStorage<'_> {
        PairStorage::new(&mut self.starts, &mut self.order, &mut self.scratch)
            .with_positions(&mut self.near)
    }

    /// Bytes this storage occupies.
    pub const BYTES: usize = S * 4 + N * 4 + N * core::mem::size_of::<PairScratch>() + N * 16;
}

impl<const S: usize, const N: usize> Default for FixedPairStorage<S, N> {
    fn default() -> Self {
        Self::new()
    }
}

/// Pair storage on the heap (feature `alloc`), sized at run time: about `buckets` buckets
/// (rounded down to a power of two cubed, at least 4³) and `particles` particles.
///
/// ```
/// use pentagrid::pairs::HeapPairStorage;
/// let mut s = HeapPairStorage::new(1 << 18, 100_000);
/// assert_eq!(s.as_storage().buckets_per_axis(), 64);
/// ```
#[cfg(feature = "alloc")]
#[derive(Debug)]
pub struct HeapPairStorage {
    starts: alloc::boxed::Box<[u32]>,
    order: alloc::boxed::Box<[u32]>,
    scratch: alloc::boxed::Box<[PairScratch]>,
    near: alloc::boxed::Box<[[f32; 4]]>,
}

#[cfg(feature = "alloc")]
impl HeapPairStorage {
    /// Tables for `particles` particles and about `buckets` buckets.
    #[must_use]
    pub fn new(buckets: usize, particles: usize) -> HeapPairStorage {
        HeapPairStorage::with_capacity(buckets, particles, particles)
    }

    /// Tables whose cell lists hold only `listed` of the `particles` (the rest overflow).
    #[must_use]
    pub fn with_capacity(buckets: usize, listed: usize, particles: usize) -> HeapPairStorage {
        HeapPairStorage {
            starts: alloc::vec![0; buckets.max(64) + 1].into_boxed_slice(),
            order: alloc::vec![0; listed].into_boxed_slice(),
            scratch: alloc::vec![PairScratch::EMPTY; particles].into_boxed_slice(),
            near: alloc::vec![[0.0; 4]; listed].into_boxed_slice(),
        }
    }

    /// Borrow as [`PairStorage`].
    pub fn as_storage(&mut self) -> PairStorage<'_> {
        PairStorage::new(&mut self.starts, &mut self.order, &mut self.scratch)
            .with_positions(&mut self.near)
    }
}

/// What one pair step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairStats {
    /// Particles handed to the step.
    pub particles: u64,
    /// Particles in the cell lists.
    pub listed: u64,
    /// Finite particles beyond the cell lists' capacity: tested against every other.
    pub overflow: u64,
    /// Particles with a NaN or infinite position or velocity component: unchanged.
    pub skipped: u64,
    /// Scans (corrections plus the final measurement).
    pub scans: u32,
    /// Corrections applied.
    pub corrections: u32,
    /// Distance tests, summed over the scans.
    pub pairs_tested: u64,
    /// Contacts found by the first scan (the state handed in).
    pub contacts: u64,
    /// Contacts left in the final state.
    pub contacts_after: u64,
    /// Deepest overlap of the state handed in (world units; 0 without contacts).
    pub max_overlap_before: f32,
    /// Deepest overlap of the final state.
    pub max_overlap: f32,
    /// Mean overlap over the final state's contacts (0 without contacts).
    pub mean_overlap: f32,
}

impl PairStats {
    /// `listed + overflow + skipped`: equal to `particles`.
    #[must_use]
    pub fn accounted(&self) -> u64 {
        self.listed + self.overflow + self.skipped
    }
}

/// Resolve the contacts of `particles` (every pair may collide): see the
/// [module docs](self). Errors (nothing is changed): [`PairError::StorageTooSmall`],
/// [`PairError::InvalidCellSize`], [`PairError::LengthMismatch`].
pub fn step(
    particles: &mut Particles<'_>,
    settings: &PairSettings,
    storage: &mut PairStorage<'_>,
) -> Result<PairStats, PairError> {
    run(particles, None, settings, storage, NO_VISIT, &mut Serial)
}

/// [`step`] where particles `i` and `j` may collide only if `masks[i] & masks[j] != 0`
/// (one mask per particle): several groups in one set of arrays, each with its bits (a
/// group with mask `0b01` and one with `0b10` pass through each other; `0b11` meets both).
///
/// ```
/// use pentagrid::pairs::{self, FixedPairStorage, PairSettings};
/// use pentagrid::Particles;
/// use glam::Vec3;
/// let mut p = [Vec3::ZERO, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.2, 0.0, 0.0)];
/// let mut v = [Vec3::ZERO; 3];
/// let mut storage = FixedPairStorage::<65, 3>::new();
/// let s = pairs::step_masked(&mut Particles::new(&mut p, &mut v)?.with_radius(0.1)?,
///     &[0b01, 0b10, 0b01], &PairSettings::new(0.0, 0.0)?, &mut storage.as_storage())?;
/// // 0-1 and 1-2 overlap but share no bit; 0 and 2 share one but only touch (0.2 apart,
/// // radii 0.1 + 0.1: not closer than the sum).
/// assert_eq!(s.contacts, 0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn step_masked(
    particles: &mut Particles<'_>,
    masks: &[u32],
    settings: &PairSettings,
    storage: &mut PairStorage<'_>,
) -> Result<PairStats, PairError> {
    if masks.len() != particles.position.len() {
        return Err(PairError::LengthMismatch);
    }
    run(
        particles,
        Some(masks),
        settings,
        storage,
        NO_VISIT,
        &mut Serial,
    )
}

/// [`step_masked`] (masks `None`: [`step`]) with its scans run by `runner`, for parallel
/// drivers: the same bits and counters as [`step`] whatever the runner's split.
pub fn step_with_runner<R: PairRunner + ?Sized>(
    particles: &mut Particles<'_>,
    masks: Option<&[u32]>,
    settings: &PairSettings,
    storage: &mut PairStorage<'_>,
    runner: &mut R,
) -> Result<PairStats, PairError> {
    if masks.is_some_and(|m| m.len() != particles.position.len()) {
        return Err(PairError::LengthMismatch);
    }
    run(particles, masks, settings, storage, NO_VISIT, runner)
}

/// No visitor (a type for `None`).
const NO_VISIT: Option<&mut fn(usize, usize, f32)> = None;

/// Every contact of the current state, without changing it: `visit(i, j, overlap)` for each
/// pair `i < j` in contact (masks as [`step_masked`], `None`: every pair may collide), in the
/// cell lists' order (bucket by bucket, then the overflow). Cells as `settings`' (its
/// response is not used). Returns the measurements as [`PairStats`] (one scan, no
/// correction). Errors as [`step`].
///
/// ```
/// use pentagrid::pairs::{self, FixedPairStorage, PairSettings};
/// use pentagrid::Particles;
/// use glam::Vec3;
/// let mut p = [Vec3::ZERO, Vec3::new(5.0, 0.0, 0.0), Vec3::new(0.15, 0.0, 0.0)];
/// let mut v = [Vec3::ZERO; 3];
/// let mut found = Vec::new();
/// let mut storage = FixedPairStorage::<65, 3>::new();
/// pairs::contacts(&mut Particles::new(&mut p, &mut v)?.with_radius(0.1)?, None,
///     &PairSettings::new(0.0, 0.0)?, &mut storage.as_storage(),
///     |i, j, overlap| found.push((i, j, overlap)))?;
/// assert_eq!(found.len(), 1);
/// assert_eq!((found[0].0, found[0].1), (0, 2));
/// assert!((found[0].2 - 0.05).abs() < 1e-6);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn contacts<F: FnMut(usize, usize, f32)>(
    particles: &mut Particles<'_>,
    masks: Option<&[u32]>,
    settings: &PairSettings,
    storage: &mut PairStorage<'_>,
    mut visit: F,
) -> Result<PairStats, PairError> {
    if masks.is_some_and(|m| m.len() != particles.position.len()) {
        return Err(PairError::LengthMismatch);
    }
    let measure_only = settings.with_iterations(0);
    run(
        particles,
        masks,
        &measure_only,
        storage,
        Some(&mut visit),
        &mut Serial,
    )
}

/// Whether both vectors are finite.
#[inline(always)]
fn finite(p: Vec3, v: Vec3) -> bool {
    p.is_finite() && v.is_finite()
}

/// One scan's constant inputs.
struct Scan<'s> {
    pos: &'s [Vec3],
    vel: &'s [Vec3],
    radius: Radius<'s>,
    masks: Option<&'s [u32]>,
    restitution: f32,
    friction: f32,
    /// The prediction's time step (0: the positions themselves).
    ahead: f32,
    /// The listed particles' positions and radii by slot, or empty (see
    /// [`PairStorage::with_positions`]).
    near: &'s [[f32; 4]],
}

/// What one part of a scan measured (see [`PairRunner`]): combine the parts' with
/// [`PartMeasure::combine`], in any order (the overlaps are summed in fixed point).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PartMeasure {
    tested: u64,
    contacts: u64,
    max: f32,
    /// The overlaps, times `2^32`, truncated.
    sum: u64,
}

impl PartMeasure {
    /// Both parts' measurements.
    #[must_use]
    pub fn combine(self, other: PartMeasure) -> PartMeasure {
        PartMeasure {
            tested: self.tested + other.tested,
            contacts: self.contacts + other.contacts,
            max: self.max.max(other.max),
            sum: self.sum.wrapping_add(other.sum),
        }
    }
}

type Measure = PartMeasure;

/// Scan kinds (bits of a const parameter, so that each kind's pair loop has no test of it):
/// with masks, with predicted positions, with per-particle radii.
const MASKS: u8 = 1;
const AHEAD: u8 = 2;
const RADII: u8 = 4;
/// With the table of positions by slot.
const NEAR: u8 = 8;

/// One particle of a pair loop: index, slot, (predicted) position, radius and mask.
struct Probe {
    i: usize,
    slot: usize,
    p: Vec3,
    r: f32,
    mask: u32,
}

impl Scan<'_> {
    /// Particle `i`'s position (predicted `ahead` seconds on).
    #[inline(always)]
    fn at(&self, i: usize) -> Option<Vec3> {
        let p = *self.pos.get(i)?;
        if self.ahead > 0.0 {
            Some(p + *self.vel.get(i)? * self.ahead)
        } else {
            Some(p)
        }
    }

    #[inline(always)]
    fn radius(&self, i: usize) -> f32 {
        match self.radius {
            Radius::Uniform(r) => r,
            Radius::PerParticle(r) => r.get(i).copied().unwrap_or(0.0),
        }
    }

    /// Particle `i` in slot `slot`, loaded once for its pair loop (`None`: it meets nobody).
    /// [`Scan::probe`] of the listed particle `i` in slot `slot`: from the table of positions
    /// if the scan has one.
    #[inline(always)]
    fn probe_listed<const K: u8>(&self, i: usize, slot: usize) -> Option<Probe> {
        if K & NEAR == 0 {
            return self.probe::<K>(i, slot);
        }
        let c = self.near.get(slot)?;
        let mask = match self.masks {
            Some(masks) if K & MASKS != 0 => *masks.get(i)?,
            _ => u32::MAX,
        };
        Some(Probe {
            i,
            slot,
            p: Vec3::new(c[0], c[1], c[2]),
            r: c[3],
            mask,
        })
    }

    /// [`Scan::test`] of `a` and the listed particle `b` in slot `sb`, whose position and
    /// radius are `c` (the table's entry).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn test_near<const K: u8, F: FnMut(usize, usize, f32)>(
        &self,
        a: &Probe,
        b: usize,
        sb: usize,
        c: &[f32; 4],
        tested: &mut u64,
        m: &mut Measure,
        out: Option<&mut Out<'_>>,
        visit: &mut F,
    ) {
        if let (true, Some(masks)) = (K & MASKS != 0, self.masks) {
            let Some(mb) = masks.get(b) else {
                return;
            };
            if a.mask & mb == 0 {
                return;
            }
        }
        *tested += 1;
        let e = Vec3::new(c[0], c[1], c[2]) - a.p;
        let d2 = e.dot(e);
        let rs = a.r + c[3];
        if !(d2 < rs * rs) {
            return;
        }
        if a.i < b {
            self.contact(a.i, b, a.slot, sb, e, d2, rs, m, out, visit);
        } else {
            self.contact(b, a.i, sb, a.slot, -e, d2, rs, m, out, visit);
        }
    }

    #[inline(always)]
    fn probe<const K: u8>(&self, i: usize, slot: usize) -> Option<Probe> {
        let mask = match self.masks {
            Some(masks) if K & MASKS != 0 => *masks.get(i)?,
            _ => u32::MAX,
        };
        Some(Probe {
            i,
            slot,
            p: self.at_k::<K>(i)?,
            r: self.radius_k::<K>(i),
            mask,
        })
    }

    /// [`Scan::at`] for a scan of kind `K` (its `AHEAD` bit set if and only if `ahead > 0`).
    #[inline(always)]
    fn at_k<const K: u8>(&self, i: usize) -> Option<Vec3> {
        let p = *self.pos.get(i)?;
        if K & AHEAD != 0 {
            Some(p + *self.vel.get(i)? * self.ahead)
        } else {
            Some(p)
        }
    }

    /// [`Scan::radius`] for a scan of kind `K` (its `RADII` bit set if and only if the radii
    /// are per particle).
    #[inline(always)]
    fn radius_k<const K: u8>(&self, i: usize) -> f32 {
        match self.radius {
            Radius::PerParticle(r) if K & RADII != 0 => r.get(i).copied().unwrap_or(0.0),
            Radius::Uniform(r) if K & RADII == 0 => r,
            _ => self.radius(i),
        }
    }

    /// The kind of this scan: which of masks, predictions and per-particle radii it has.
    fn kind(&self) -> u8 {
        let mut k = 0;
        if self.masks.is_some() {
            k |= MASKS;
        }
        if self.ahead > 0.0 {
            k |= AHEAD;
        }
        if let Radius::PerParticle(_) = self.radius {
            k |= RADII;
        }
        if !self.near.is_empty() {
            k |= NEAR;
        }
        k
    }

    /// Test the pair of `a` and particle `b` in slot `sb` (the distance test on `x_b - x_a`,
    /// the exact negative of `x_j - x_i` when `b` is the lower index: the same bits) and, if
    /// they touch, [`Scan::contact`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn test<const K: u8, F: FnMut(usize, usize, f32)>(
        &self,
        a: &Probe,
        b: usize,
        sb: usize,
        tested: &mut u64,
        m: &mut Measure,
        out: Option<&mut Out<'_>>,
        visit: &mut F,
    ) {
        if let (true, Some(masks)) = (K & MASKS != 0, self.masks) {
            let Some(mb) = masks.get(b) else {
                return;
            };
            if a.mask & mb == 0 {
                return;
            }
        }
        let Some(pb) = self.at_k::<K>(b) else {
            return;
        };
        *tested += 1;
        let e = pb - a.p;
        let d2 = e.dot(e);
        let rs = a.r + self.radius_k::<K>(b);
        if !(d2 < rs * rs) {
            return;
        }
        if a.i < b {
            self.contact(a.i, b, a.slot, sb, e, d2, rs, m, out, visit);
        } else {
            self.contact(b, a.i, sb, a.slot, -e, d2, rs, m, out, visit);
        }
    }

    /// The contact of particles `i < j` in slots `si`, `sj`, `d = x_j - x_i`, `d2 = |d|^2 <
    /// rs^2`: measured and, if `out` is given, its sums added into those slots.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn contact<F: FnMut(usize, usize, f32)>(
        &self,
        i: usize,
        j: usize,
        si: usize,
        sj: usize,
        d: Vec3,
        d2: f32,
        rs: f32,
        m: &mut Measure,
        out: Option<&mut Out<'_>>,
        visit: &mut F,
    ) {
        let dist = libm::sqrtf(d2);
        let n = if dist > 0.0 { d / dist } else { Vec3::X };
        let overlap = rs - dist;
        m.contacts += 1;
        m.max = m.max.max(overlap);
        m.sum = m.sum.wrapping_add((f64::from(overlap) * SCALE) as u64);
        visit(i, j, overlap);
        let Some(out) = out else {
            return;
        };
        let (Some(&vi), Some(&vj)) = (self.vel.get(i), self.vel.get(j)) else {
            return;
        };
        let push = n * (0.5 * overlap);
        let vrel = vj - vi;
        let vn = vrel.dot(n);
        let mut dv = Vec3::ZERO;
        if vn < 0.0 {
            let jn = (1.0 + self.restitution) * 0.5 * -vn;
            dv = n * jn;
            let vt = vrel - n * vn;
            let t = libm::sqrtf(vt.dot(vt));
            if t > 0.0 {
                let jt = (self.friction * jn).min(0.5 * t);
                dv += vt * (jt / t);
            }
        }
        // `j` gets `+push` and `+dv`, `i` their exact negatives.
        let dp = [fixed(push.x), fixed(push.y), fixed(push.z)];
        let dq = [fixed(dv.x), fixed(dv.y), fixed(dv.z)];
        if let Some(s) = out.table.get_mut(out.win.index(sj)) {
            for k in 0..3 {
                s.dp[k] = s.dp[k].wrapping_add(dp[k]);
                s.dv[k] = s.dv[k].wrapping_add(dq[k]);
            }
            s.contacts += 1;
        }
        if let Some(s) = out.table.get_mut(out.win.index(si)) {
            for k in 0..3 {
                s.dp[k] = s.dp[k].wrapping_sub(dp[k]);
                s.dv[k] = s.dv[k].wrapping_sub(dq[k]);
            }
            s.contacts += 1;
        }
    }
}

/// `floor(x)` as an integer (saturating; 0 for NaN): the truncation, one less below a
/// negative non-integer (`x` and `t` compare exactly: below `2^23` in magnitude `t` is exact
/// in `f32`, above every `f32` is an integer and `t` is `x`).
#[inline(always)]
fn floor(x: f32) -> i64 {
    let t = x as i64;
    if (t as f32) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The torus bucket of `p` for cells of inverse side `inv`, `m` per axis.
#[inline(always)]
fn bucket(p: Vec3, inv: f32, m: i64) -> usize {
    let c = |x: f32| floor(x * inv) & (m - 1);
    (c(p.x) + m * (c(p.y) + m * c(p.z))) as usize
}

fn run<F: FnMut(usize, usize, f32), R: PairRunner + ?Sized>(
    particles: &mut Particles<'_>,
    masks: Option<&[u32]>,
    settings: &PairSettings,
    storage: &mut PairStorage<'_>,
    mut visit: Option<&mut F>,
    runner: &mut R,
) -> Result<PairStats, PairError> {
    let n = particles.position.len();
    if particles.velocity.len() != n {
        return Err(PairError::LengthMismatch);
    }
    if let Radius::PerParticle(r) = particles.radius() {
        if r.len() != n {
            return Err(PairError::LengthMismatch);
        }
    }
    let m = side(storage.starts.len());
    if m == 0 || storage.scratch.len() < n {
        return Err(PairError::StorageTooSmall);
    }
    let max_r = particles.max_radius();
    let h = if settings.cell == 0.0 {
        2.0 * max_r
    } else {
        settings.cell
    };
    if !(h.is_finite() && h >= 2.0 * max_r) {
        return Err(PairError::InvalidCellSize);
    }
    let mut stats = PairStats {
        particles: n as u64,
        ..PairStats::default()
    };
    // The listed particles: the finite ones below `limit`.
    let cap = storage.order.len();
    let mut limit = n;
    let mut listed = 0usize;
    for i in 0..n {
        if finite(particles.position[i], particles.velocity[i]) {
            if listed == cap {
                limit = i;
                break;
            }
            listed += 1;
        }
    }
    for i in 0..n {
        if !finite(particles.position[i], particles.velocity[i]) {
            stats.skipped += 1;
        } else if i >= limit {
            stats.overflow += 1;
        }
    }
    stats.listed = listed as u64;
    if !(h > 0.0) {
        // Every radius is 0: no contacts.
        stats.scans = 1;
        return Ok(stats);
    }
    let inv = 1.0 / h;
    let buckets = m * m * m;
    let scratch = &mut storage.scratch[..n];
    loop {
        let correct = stats.corrections < settings.iterations;
        let measure = {
            let scan = Scan {
                pos: particles.position,
                vel: particles.velocity,
                radius: particles.radius(),
                masks,
                restitution: settings.restitution,
                friction: settings.friction,
                ahead: settings.push_dt,
                near: &[],
            };
            // The sort: every particle's bucket into the scratch table (six per entry; split
            // by the runner), then the counting sort from them; then the table is zeroed for
            // the sums.
            let temp = limit.div_ceil(6).min(scratch.len());
            let job = BucketJob {
                scan: &scan,
                inv,
                mi: m as i64,
                limit,
            };
            runner.buckets(&job, &mut scratch[..temp]);
            let near = if storage.near.len() >= listed {
                &mut storage.near[..listed]
            } else {
                &mut []
            };
            let starts = place(
                &scratch[..temp],
                storage.starts,
                storage.order,
                buckets,
                limit,
            );
            // The positions in the cell lists' order (read in order: the particles' index
            // table is sequential here).
            for (c, &i) in near.iter_mut().zip(storage.order.iter()) {
                let i = i as usize;
                if let Some(p) = scan.at(i) {
                    *c = [p.x, p.y, p.z, scan.radius(i)];
                }
            }
            let scan = Scan {
                near: &*near,
                ..scan
            };
            if correct {
                scratch.fill(PairScratch::EMPTY);
            }
            let out = if correct { Some(&mut *scratch) } else { None };
            match visit.as_deref_mut() {
                Some(visit) => scan_part(
                    &scan,
                    starts,
                    storage.order,
                    m,
                    limit,
                    listed,
                    0,
                    1,
                    out.map(|table| Out {
                        win: Window::all(table.len()),
                        table,
                    }),
                    visit,
                ),
                None => {
                    let job = PairJob {
                        scan,
                        starts,
                        order: storage.order,
                        m,
                        limit,
                        listed,
                    };
                    runner.run(&job, out)
                }
            }
        };
        if stats.scans == 0 {
            stats.contacts = measure.contacts;
            stats.max_overlap_before = measure.max;
        }
        stats.scans += 1;
        stats.pairs_tested += measure.tested;
        let velocity_push = settings.push_dt > 0.0;
        let done = !correct
            || measure.contacts == 0
            || (stats.corrections > 0 && measure.max <= settings.tolerance);
        if done {
            stats.contacts_after = measure.contacts;
            stats.max_overlap = measure.max;
            stats.mean_overlap = if measure.contacts > 0 {
                (measure.sum as f64 / SCALE / measure.contacts as f64) as f32
            } else {
                0.0
            };
            return Ok(stats);
        }
        let dt = f64::from(settings.push_dt);
        // Slot `k` holds particle `order[k]` (listed) or `limit + k - listed` (overflow).
        for (k, s) in scratch.iter().enumerate() {
            if s.contacts == 0 {
                continue;
            }
            let i = if k < listed {
                storage.order.get(k).map_or(n, |&i| i as usize)
            } else {
                limit + (k - listed)
            };
            let (Some(p), Some(v)) = (particles.position.get_mut(i), particles.velocity.get_mut(i))
            else {
                continue;
            };
            let c = f64::from(s.contacts);
            let mean = |x: i64| (x as f64 / SCALE / c) as f32;
            let sum = |x: i64| (x as f64 / SCALE) as f32;
            if velocity_push {
                let speed = |x: i64| (x as f64 / SCALE / c / dt) as f32;
                let push = Vec3::new(speed(s.dp[0]), speed(s.dp[1]), speed(s.dp[2]));
                *v += Vec3::new(sum(s.dv[0]), sum(s.dv[1]), sum(s.dv[2])) + push;
            } else {
                *p += Vec3::new(mean(s.dp[0]), mean(s.dp[1]), mean(s.dp[2]));
                *v += Vec3::new(sum(s.dv[0]), sum(s.dv[1]), sum(s.dv[2]));
            }
        }
        stats.corrections += 1;
    }
}

/// The first pass of a scan's sort, split by a [`PairRunner`]: the bucket of every particle
/// below the cell lists' limit, six particles per [`PairScratch`] entry (the step's scratch
/// table, before it holds the sums). Shared by reference between threads.
pub struct BucketJob<'s> {
    scan: &'s Scan<'s>,
    inv: f32,
    mi: i64,
    limit: usize,
}

impl BucketJob<'_> {
    /// Entries of the table the job fills (one per six particles).
    #[must_use]
    pub fn entries(&self) -> usize {
        self.limit.div_ceil(6)
    }

    /// Fill entries `first .. first + out.len()` of the table: particle `6 e + w`'s bucket in
    /// word `w` of entry `e` (`-1` for a particle that is not listed). Any split of the table
    /// gives the same table.
    pub fn fill(&self, first: usize, out: &mut [PairScratch]) {
        for (e, entry) in out.iter_mut().enumerate() {
            for (w, word) in entry.words().into_iter().enumerate() {
                let i = (first + e) * 6 + w;
                *word = match (self.scan.pos.get(i), self.scan.vel.get(i)) {
                    (Some(&p), Some(&v)) if i < self.limit && finite(p, v) => {
                        bucket(self.scan.at(i).unwrap_or(p), self.inv, self.mi) as i64
                    }
                    _ => -1,
                };
            }
        }
    }
}

/// The counting sort from the buckets of [`BucketJob::fill`]: counts, inclusive prefix sums,
/// then placement from the back (a bucket's indices ascend): the same cell lists as [`sort`].
fn place<'t>(
    temp: &[PairScratch],
    starts: &'t mut [u32],
    order: &mut [u32],
    buckets: usize,
    limit: usize,
) -> &'t mut [u32] {
    let starts = &mut starts[..=buckets];
    starts.fill(0);
    let word = |i: usize| -> Option<usize> {
        let w = temp.get(i / 6)?.word(i % 6);
        usize::try_from(w).ok()
    };
    for i in 0..limit {
        if let Some(s) = word(i).and_then(|b| starts.get_mut(b)) {
            *s += 1;
        }
    }
    let mut total = 0u32;
    for s in starts[..buckets].iter_mut() {
        total += *s;
        *s = total;
    }
    starts[buckets] = total;
    for i in (0..limit).rev() {
        if let Some(s) = word(i).and_then(|b| starts.get_mut(b)) {
            *s -= 1;
            if let Some(o) = order.get_mut(*s as usize) {
                *o = i as u32;
            }
        }
    }
    starts
}

/// Counting sort of the finite particles below `limit` into the buckets: counts, inclusive
/// prefix sums, then placement from the back (so that a bucket's indices ascend). Returns the
/// start table, `buckets + 1` long: bucket `b` holds `order[starts[b]..starts[b + 1]]`.
fn sort<'t>(
    scan: &Scan<'_>,
    starts: &'t mut [u32],
    order: &mut [u32],
    buckets: usize,
    inv: f32,
    mi: i64,
    limit: usize,
) -> &'t mut [u32] {
    // Counting sort: counts, inclusive prefix sums, then placement from the back (so that a
    // bucket's indices ascend).
    let starts = &mut starts[..=buckets];
    starts.fill(0);
    for i in 0..limit {
        let (p, v) = (scan.pos[i], scan.vel[i]);
        if finite(p, v) {
            let b = bucket(scan.at(i).unwrap_or(p), inv, mi);
            starts[b] += 1;
        }
    }
    let mut total = 0u32;
    for s in starts[..buckets].iter_mut() {
        total += *s;
        *s = total;
    }
    starts[buckets] = total;
    for i in (0..limit).rev() {
        let (p, v) = (scan.pos[i], scan.vel[i]);
        if finite(p, v) {
            let b = bucket(scan.at(i).unwrap_or(p), inv, mi);
            starts[b] -= 1;
            if let Some(o) = order.get_mut(starts[b] as usize) {
                *o = i as u32;
            }
        }
    }
    starts
}

/// The slots a part's table holds: slots `a0..a1` at `0..`, then `b0..b1` after them.
#[derive(Debug, Clone, Copy)]
struct Window {
    a0: usize,
    a1: usize,
    b0: usize,
    b1: usize,
}

impl Window {
    /// Every slot below `n`, in place.
    fn all(n: usize) -> Window {
        Window {
            a0: 0,
            a1: n,
            b0: 0,
            b1: 0,
        }
    }

    /// The table entry of slot `s` (`usize::MAX`, no entry, outside the window).
    #[inline(always)]
    fn index(&self, s: usize) -> usize {
        if s >= self.a0 && s < self.a1 {
            s - self.a0
        } else if s >= self.b0 && s < self.b1 {
            self.a1 - self.a0 + (s - self.b0)
        } else {
            usize::MAX
        }
    }

    /// Entries of the table.
    fn len(&self) -> usize {
        (self.a1 - self.a0) + (self.b1 - self.b0)
    }
}

/// A part's table of sums and the slots it holds.
struct Out<'o> {
    table: &'o mut [PairScratch],
    win: Window,
}

/// The planes `z0..z1` of part `part` of `parts` (`parts >= 1`): slabs of whole planes of
/// buckets holding about `listed / parts` particles each (part `k` starts at the first plane
/// with at least `listed k / parts` particles before it; the last part ends at plane `m`), so
/// that the parts of a cloud filling only some planes cost alike. Any split gives the same
/// sums (see [`PairRunner`]); the parts of `0..parts` tile `0..m`.
fn slab(starts: &[u32], m: usize, listed: usize, part: usize, parts: usize) -> (usize, usize) {
    let bound = |k: usize| -> usize {
        if k == 0 {
            return 0;
        }
        if k >= parts {
            return m;
        }
        // Enough in `u64`: `listed < 2^32`, `k < parts`.
        let want = (listed as u64 * k as u64).div_ceil(parts as u64);
        let before = |z: usize| starts.get(m * m * z).map_or(u64::MAX, |&s| u64::from(s));
        // The first plane `z` in `0..m` with `before(z) >= want` (`m` if none): `before`
        // ascends with `z`.
        let (mut lo, mut hi) = (0usize, m);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if before(mid) >= want {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        lo
    };
    (bound(part), bound(part + 1).max(bound(part)))
}

/// Test every candidate pair of part `part` of `parts` of the sorted cell lists: the listed
/// pairs of the buckets whose `z` lies in the part's slab (see [`slab`]) (each bucket with itself and its 13
/// forward neighbours), then every overflow particle `limit + k` with `k ≡ part (mod parts)`
/// against all others (a pair of two overflow particles once, from the lower index).
///
/// The sums go into the particles' *slots*: slot `k < listed` is the `k`-th entry of the cell
/// lists (`order[k]`), slot `listed + (i - limit)` overflow particle `i`. A bucket's slots
/// are contiguous and a row's buckets follow each other, so the 13 forward neighbours of
/// bucket `x` of a row are 5 runs of slots: the rest of the bucket and bucket `x + 1`, then
/// buckets `x - 1 ..= x + 1` of the four forward rows (split in two where the row wraps).
#[allow(clippy::too_many_arguments)]
fn scan_part<F: FnMut(usize, usize, f32)>(
    scan: &Scan<'_>,
    starts: &[u32],
    order: &[u32],
    m: usize,
    limit: usize,
    listed: usize,
    part: usize,
    parts: usize,
    out: Option<Out<'_>>,
    visit: &mut F,
) -> Measure {
    let args = (starts, order, m, limit, listed, part, parts);
    match scan.kind() {
        0 => scan_kind::<0, F>(scan, args, out, visit),
        1 => scan_kind::<1, F>(scan, args, out, visit),
        2 => scan_kind::<2, F>(scan, args, out, visit),
        3 => scan_kind::<3, F>(scan, args, out, visit),
        4 => scan_kind::<4, F>(scan, args, out, visit),
        5 => scan_kind::<5, F>(scan, args, out, visit),
        6 => scan_kind::<6, F>(scan, args, out, visit),
        7 => scan_kind::<7, F>(scan, args, out, visit),
        8 => scan_kind::<8, F>(scan, args, out, visit),
        9 => scan_kind::<9, F>(scan, args, out, visit),
        10 => scan_kind::<10, F>(scan, args, out, visit),
        11 => scan_kind::<11, F>(scan, args, out, visit),
        12 => scan_kind::<12, F>(scan, args, out, visit),
        13 => scan_kind::<13, F>(scan, args, out, visit),
        14 => scan_kind::<14, F>(scan, args, out, visit),
        _ => scan_kind::<15, F>(scan, args, out, visit),
    }
}

/// The cell lists and the part of a scan: starts, order, `m`, limit, listed, part, parts.
type PartArgs<'a> = (&'a [u32], &'a [u32], usize, usize, usize, usize, usize);

/// [`scan_part`] for a scan of kind `K`.
fn scan_kind<const K: u8, F: FnMut(usize, usize, f32)>(
    scan: &Scan<'_>,
    (starts, order, m, limit, listed, part, parts): PartArgs<'_>,
    mut out: Option<Out<'_>>,
    visit: &mut F,
) -> Measure {
    let mut meas = Measure::default();
    let n = scan.pos.len();
    let parts = parts.max(1);
    let w = m.wrapping_sub(1);
    let (z0, z1) = slab(starts, m, listed, part, parts);
    let start = |b: usize| -> usize { starts.get(b).map_or(0, |&s| s as usize) };
    for z in z0..z1 {
        let zn = (z + 1) & w;
        for y in 0..m {
            let (yp, ym) = ((y + 1) & w, (y + w) & w);
            let row = m * (y + m * z);
            // The rows of the forward offsets with `dy` or `dz` not 0: (y + 1, z),
            // (y - 1, z + 1), (y, z + 1), (y + 1, z + 1).
            let rows = [
                m * (yp + m * z),
                m * (ym + m * zn),
                m * (y + m * zn),
                m * (yp + m * zn),
            ];
            for x in 0..m {
                let (s0, s1) = (start(row + x), start(row + x + 1));
                if s0 >= s1 {
                    continue;
                }
                // Runs of neighbour slots: run 0 the rest of the bucket and bucket `x + 1`
                // (set per particle; bucket `x + 1` apart when the row wraps), then buckets
                // `x - 1 ..= x + 1` of the four rows.
                let mut runs = [(0usize, 0usize); 10];
                let mut k = 1;
                let same_end = if x + 1 < m {
                    start(row + x + 2)
                } else {
                    runs[1] = (start(row), start(row + 1));
                    k = 2;
                    s1
                };
                for &r in &rows {
                    if x == 0 {
                        runs[k] = (start(r + m - 1), start(r + m));
                        runs[k + 1] = (start(r), start(r + 2));
                        k += 2;
                    } else if x + 1 == m {
                        runs[k] = (start(r + m - 2), start(r + m));
                        runs[k + 1] = (start(r), start(r + 1));
                        k += 2;
                    } else {
                        runs[k] = (start(r + x - 1), start(r + x + 2));
                        k += 1;
                    }
                }
                let own = order.get(s0..s1).unwrap_or(&[]);
                for (l, &a) in own.iter().enumerate() {
                    let sa = s0 + l;
                    let Some(a) = scan.probe_listed::<K>(a as usize, sa) else {
                        continue;
                    };
                    runs[0] = (sa + 1, same_end);
                    // Counted apart from `meas` (which the contacts update), so that the
                    // count stays in a register instead of a store per test.
                    let mut tested = 0u64;
                    for &(t0, t1) in &runs[..k] {
                        let other = order.get(t0..t1).unwrap_or(&[]);
                        if K & NEAR != 0 {
                            let near = scan.near.get(t0..t1).unwrap_or(&[]);
                            for (l, (&b, c)) in other.iter().zip(near).enumerate() {
                                let (o, sb, t) = (out.as_mut(), t0 + l, &mut tested);
                                let b = b as usize;
                                scan.test_near::<K, F>(&a, b, sb, c, t, &mut meas, o, visit);
                            }
                        } else {
                            for (l, &b) in other.iter().enumerate() {
                                let (o, sb, t) = (out.as_mut(), t0 + l, &mut tested);
                                scan.test::<K, F>(&a, b as usize, sb, t, &mut meas, o, visit);
                            }
                        }
                    }
                    meas.tested += tested;
                }
            }
        }
    }
    let mut i = limit + part;
    while i < n {
        let si = listed + (i - limit);
        if let (true, Some(a)) = (finite(scan.pos[i], scan.vel[i]), scan.probe::<K>(i, si)) {
            let mut tested = 0u64;
            for (sb, &b) in order.get(..listed).unwrap_or(&[]).iter().enumerate() {
                let (o, t) = (out.as_mut(), &mut tested);
                scan.test::<K, F>(&a, b as usize, sb, t, &mut meas, o, visit);
            }
            for j in i + 1..n {
                if finite(scan.pos[j], scan.vel[j]) {
                    let sj = listed + (j - limit);
                    let (o, t) = (out.as_mut(), &mut tested);
                    scan.test::<K, F>(&a, j, sj, t, &mut meas, o, visit);
                }
            }
            meas.tested += tested;
        }
        i += parts;
    }
    meas
}

/// One scan of a step, sorted and ready to be split into parts: see [`PairRunner`]. Shared
/// by reference between threads.
pub struct PairJob<'s> {
    scan: Scan<'s>,
    starts: &'s [u32],
    order: &'s [u32],
    m: usize,
    limit: usize,
    listed: usize,
}

impl PairJob<'_> {
    /// Particles of the step (the length every part's scratch must have).
    #[must_use]
    pub fn len(&self) -> usize {
        self.scan.pos.len()
    }

    /// Whether the step has no particles.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.scan.pos.is_empty()
    }

    /// Test the pairs of part `part` of `parts` (`0 <= part < parts`; a part beyond has no
    /// pairs), adding their sums into `out` (zeroed by the caller, [`PairJob::len`] long) if
    /// given. The table is indexed by the cell lists' slots, not by particle: every part
    /// uses the same slots, so adding tables entry by entry is right. The parts of
    /// `0..parts` together test every candidate pair once.
    pub fn scan(&self, part: usize, parts: usize, out: Option<&mut [PairScratch]>) -> PartMeasure {
        let out = out.map(|table| Out {
            win: Window::all(table.len()),
            table,
        });
        self.scan_window(part, parts, out)
    }

    /// The slots part `part` of `parts` writes (its sums are 0 elsewhere), as two ranges of
    /// the full table: without overflow, the slots of its slab of buckets and of the plane
    /// after it (the second range holds plane 0's slots when the slab ends at the last
    /// plane); with overflow (overflow particles meet everyone), every slot.
    #[must_use]
    pub fn slots(&self, part: usize, parts: usize) -> [Range<usize>; 2] {
        let w = self.window(part, parts);
        [w.a0..w.a1, w.b0..w.b1]
    }

    /// [`PairJob::scan`] into a table holding only the slots of [`PairJob::slots`]: the first
    /// range's entries, then the second's (`out` zeroed by the caller, at least as long as
    /// both ranges together). Adding the table into the full one at those ranges gives what
    /// [`PairJob::scan`] would have added.
    pub fn scan_slots(&self, part: usize, parts: usize, out: &mut [PairScratch]) -> PartMeasure {
        let win = self.window(part, parts);
        self.scan_window(part, parts, Some(Out { table: out, win }))
    }

    fn window(&self, part: usize, parts: usize) -> Window {
        let n = self.len();
        if self.limit < n {
            return Window::all(n);
        }
        let (m, parts) = (self.m, parts.max(1));
        let (z0, z1) = slab(self.starts, m, self.listed, part, parts);
        if z0 >= z1 {
            return Window::all(0);
        }
        let plane = |z: usize| -> usize {
            self.starts
                .get(m * m * z)
                .map_or(self.listed, |&s| s as usize)
        };
        if z1 < m {
            Window {
                a0: plane(z0),
                a1: plane(z1 + 1),
                b0: 0,
                b1: 0,
            }
        } else if z0 == 0 {
            Window::all(self.listed)
        } else {
            Window {
                a0: plane(z0),
                a1: plane(m),
                b0: plane(0),
                b1: plane(1),
            }
        }
    }

    fn scan_window(&self, part: usize, parts: usize, out: Option<Out<'_>>) -> PartMeasure {
        scan_part(
            &self.scan,
            self.starts,
            self.order,
            self.m,
            self.limit,
            self.listed,
            part,
            parts,
            out,
            &mut |_, _, _| {},
        )
    }

    /// Entries of part `part`'s table for [`PairJob::scan_slots`].
    #[must_use]
    pub fn slots_len(&self, part: usize, parts: usize) -> usize {
        self.window(part, parts).len()
    }
}

/// How a step's scans are run: serially ([`step`]) or split into parts on threads (the std
/// adapter's `pentagrid_std::pairs`). Because the sums are integers, any split gives the
/// same bits.
pub trait PairRunner {
    /// Run [`PairJob::scan`] for every part of a split of your choice, each into a zeroed
    /// scratch table of its own, and add every part's table into `main` with
    /// [`PairScratch::add`] (part 0 may write into `main` directly, which the step has
    /// zeroed; or [`PairJob::scan_slots`] into tables of the part's slots only, added at
    /// [`PairJob::slots`]); without `main` (a measuring scan), scan with no table. Return
    /// the parts' measurements combined.
    fn run(&mut self, job: &PairJob<'_>, main: Option<&mut [PairScratch]>) -> PartMeasure;

    /// Run [`BucketJob::fill`] over `table` ([`BucketJob::entries`] long) in chunks of your
    /// choice (by default, one).
    fn buckets(&mut self, job: &BucketJob<'_>, table: &mut [PairScratch]) {
        job.fill(0, table);
    }
}

/// The serial runner: one part.
struct Serial;

impl PairRunner for Serial {
    fn run(&mut self, job: &PairJob<'_>, main: Option<&mut [PairScratch]>) -> PartMeasure {
        job.scan(0, 1, main)
    }
}

/// The density approximation's parameters: see [`density_step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensitySettings {
    restitution: f32,
    packing: f32,
    stiffness: f32,
    cell: f32,
}

impl DensitySettings {
    /// Restitution `e` in `[0, 1]` of a dense cell's collective collision, and the packing
    /// fraction `φ_max` in `(0, 1]` above which a cell is dense (0.55: a loose random
    /// packing); stiffness 0.5, cells of four times the largest radius.
    pub fn new(restitution: f32, packing: f32) -> Result<DensitySettings, PairError> {
        if !(0.0..=1.0).contains(&restitution) {
            return Err(PairError::InvalidRestitution);
        }
        if !(packing > 0.0 && packing <= 1.0) {
            return Err(PairError::InvalidPacking);
        }
        Ok(DensitySettings {
            restitution,
            packing,
            stiffness: 0.5,
            cell: 0.0,
        })
    }

    /// How far a dense cell's particles move down the density gradient, in cells per unit of
    /// `∇φ / φ_max` (finite, `>= 0`; a push is at most half a cell whatever it is).
    #[must_use]
    pub fn with_stiffness(mut self, stiffness: f32) -> DensitySettings {
        self.stiffness = if stiffness.is_finite() && stiffness >= 0.0 {
            stiffness
        } else {
            0.0
        };
        self
    }

    /// Cells of side `size` (0: four times the largest radius; a size below twice the largest
    /// radius is [`PairError::InvalidCellSize`]).
    #[must_use]
    pub fn with_cell_size(mut self, size: f32) -> DensitySettings {
        self.cell = size;
        self
    }
}

/// What one density step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DensityStats {
    /// Particles handed to the step.
    pub particles: u64,
    /// Particles in the cell lists.
    pub listed: u64,
    /// Finite particles beyond the cell lists' capacity: left unchanged.
    pub overflow: u64,
    /// Particles with a NaN or infinite position or velocity component: unchanged.
    pub skipped: u64,
    /// Occupied cells (buckets).
    pub cells: u64,
    /// Dense cells (packing fraction above `φ_max`).
    pub dense_cells: u64,
    /// Particles in dense cells (relaxed and pushed).
    pub dense_particles: u64,
    /// The largest packing fraction of a cell.
    pub max_packing: f32,
}

impl DensityStats {
    /// `listed + overflow + skipped`: equal to `particles`.
    #[must_use]
    pub fn accounted(&self) -> u64 {
        self.listed + self.overflow + self.skipped
    }
}

/// The density approximation of particle–particle collisions, the paper's own suggestion
/// ("through the density of particles in a three-dimensional cell"): no pair is tested.
///
/// The particles are sorted into cells of side `h` ([`DensitySettings::with_cell_size`]) as
/// for [`step`] (the same cell lists; cells folded onto the same bucket count as one, so
/// give the start table room for the region the particles occupy: `m h` at least its
/// extent). A cell's packing fraction is `φ = k V / h³`, `k` its particles, `V` the volume
/// of a ball of the largest radius. In every cell with `φ > φ_max`, the particles
///
/// - **collide as a whole**: each velocity relaxes toward the cell's mean velocity `v̄`,
///   `v <- v̄ + e (v - v̄)` (the cell's relative velocities scaled by the restitution: a
///   perfectly inelastic cell, `e = 0`, moves as one; the cell's momentum is unchanged up to
///   rounding, because the relative velocities sum to zero);
/// - **flow down the density gradient**: each moves by `-s h ∇φ / (2 φ_max)` (`∇φ` by
///   central differences over the six face neighbours, per cell; `s` the stiffness), at most
///   `h / 2`: dense regions spread into sparse ones, which is what the exact push-outs do on
///   average.
///
/// Cost: one sort (O(n + m³)) and two passes over the listed particles; no distance test.
/// The bits depend on the bucket count (the mean velocity is summed in the cell lists'
/// order); they do not on anything else. Particles beyond the cell lists' capacity, and
/// NaN or infinite ones, are left unchanged and counted. Errors as [`step`].
///
/// `cargo run --release --example pairs_bench` measures its error against exact pairs.
pub fn density_step(
    particles: &mut Particles<'_>,
    settings: &DensitySettings,
    storage: &mut PairStorage<'_>,
) -> Result<DensityStats, PairError> {
    let n = particles.position.len();
    if particles.velocity.len() != n {
        return Err(PairError::LengthMismatch);
    }
    let m = side(storage.starts.len());
    if m == 0 {
        return Err(PairError::StorageTooSmall);
    }
    let max_r = particles.max_radius();
    let h = if settings.cell == 0.0 {
        4.0 * max_r
    } else {
        settings.cell
    };
    if !(h.is_finite() && h >= 2.0 * max_r) {
        return Err(PairError::InvalidCellSize);
    }
    let mut stats = DensityStats {
        particles: n as u64,
        ..DensityStats::default()
    };
    let cap = storage.order.len();
    let (mut limit, mut listed) = (n, 0usize);
    for i in 0..n {
        if finite(particles.position[i], particles.velocity[i]) {
            if listed == cap {
                limit = i;
                break;
            }
            listed += 1;
        }
    }
    for i in 0..n {
        if !finite(particles.position[i], particles.velocity[i]) {
            stats.skipped += 1;
        } else if i >= limit {
            stats.overflow += 1;
        }
    }
    stats.listed = listed as u64;
    if !(h > 0.0) {
        return Ok(stats);
    }
    let buckets = m * m * m;
    let mi = m as i64;
    let w = mi - 1;
    let scan = Scan {
        pos: particles.position,
        vel: particles.velocity,
        radius: particles.radius(),
        masks: None,
        restitution: settings.restitution,
        friction: 0.0,
        ahead: 0.0,
        near: &[],
    };
    let starts = sort(
        &scan,
        storage.starts,
        storage.order,
        buckets,
        1.0 / h,
        mi,
        limit,
    );
    let order = &*storage.order;
    // Packing fraction per particle in a cell.
    let unit = 4.0 / 3.0 * core::f32::consts::PI * max_r * max_r * max_r / (h * h * h);
    let count = |x: i64, y: i64, z: i64| -> f32 {
        let b = ((x & w) + mi * ((y & w) + mi * (z & w))) as usize;
        let (Some(&s0), Some(&s1)) = (starts.get(b), starts.get(b + 1)) else {
            return 0.0;
        };
        s1.saturating_sub(s0) as f32
    };
    let e = settings.restitution;
    let k = settings.stiffness * h * 0.5 / settings.packing;
    for z in 0..mi {
        for y in 0..mi {
            for x in 0..mi {
                let b = (x + mi * (y + mi * z)) as usize;
                let (s0, s1) = (starts[b] as usize, starts[b + 1] as usize);
                if s0 == s1 {
                    continue;
                }
                stats.cells += 1;
                let phi = (s1 - s0) as f32 * unit;
                stats.max_packing = stats.max_packing.max(phi);
                if !(phi > settings.packing) {
                    continue;
                }
                stats.dense_cells += 1;
                stats.dense_particles += (s1 - s0) as u64;
                let ids = &order[s0..s1];
                let mut sum = Vec3::ZERO;
                for &i in ids {
                    sum += particles
                        .velocity
                        .get(i as usize)
                        .copied()
                        .unwrap_or(Vec3::ZERO);
                }
                let mean = sum / (s1 - s0) as f32;
                let grad = Vec3::new(
                    count(x + 1, y, z) - count(x - 1, y, z),
                    count(x, y + 1, z) - count(x, y - 1, z),
                    count(x, y, z + 1) - count(x, y, z - 1),
                ) * (0.5 * unit);
                let mut push = grad * -k;
                let len = libm::sqrtf(push.dot(push));
                if len > 0.5 * h {
                    push *= 0.5 * h / len;
                }
                for &i in ids {
                    let i = i as usize;
                    if let Some(v) = particles.velocity.get_mut(i) {
                        *v = mean + (*v - mean) * e;
                    }
                    if let Some(p) = particles.position.get_mut(i) {
                        *p += push;
                    }
                }
            }
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::slab;

    /// The slabs tile `0..m` in order and hold about `listed / parts` particles each, also
    /// when the particles fill only a few planes.
    #[test]
    fn slabs_tile_the_planes_and_balance_the_particles() {
        let m = 8;
        // Particles per plane: none in the first two and the last three planes.
        let per_plane = [0u32, 0, 40, 10, 30, 0, 0, 0];
        let mut starts = [0u32; 8 * 8 * 8 + 1];
        let mut total = 0;
        for (b, s) in starts.iter_mut().enumerate() {
            *s = total;
            if let Some(&c) = per_plane.get(b / (m * m)) {
                if b % (m * m) == 0 {
                    total += c;
                }
            }
        }
        let listed = 80;
        for parts in 1..12 {
            let mut next = 0;
            for part in 0..parts {
                let (z0, z1) = slab(&starts, m, listed, part, parts);
                assert_eq!(z0, next, "{parts} parts, part {part}");
                assert!(z0 <= z1 && z1 <= m);
                next = z1;
            }
            assert_eq!(next, m, "{parts} parts");
        }
        let own = |z0: usize, z1: usize| per_plane[z0..z1].iter().sum::<u32>();
        let halves: [u32; 2] = core::array::from_fn(|k| {
            let (z0, z1) = slab(&starts, m, listed, k, 2);
            own(z0, z1)
        });
        // Plane 2 (40 particles) alone, then planes 3 and 4 (10 + 30); split evenly by
        // planes, the first half would hold all 80.
        assert_eq!(halves, [40, 40]);
    }
}
