//! # pentagrid
//!
//! Particle-versus-scene collision culling with a five-dimensional grid, after Steigleder &
//! Laschuk's method: particles are binned by position cell (3-D) and direction cell (2-D
//! spherical angles); each occupied 5-D cell gets a cone enclosing every motion that starts in
//! it; the cone is tested against the scene's objects once; only particles that can reach an
//! object get an exact test and a response.
//!
//! The crate is `#![no_std]`, allocation-free (every table is caller storage:
//! [`Storage`], [`FixedStorage`]; the `alloc` feature adds `HeapStorage`, boxed tables
//! sized at run time), free of `unsafe`, and deterministic: the same inputs give
//! the same bits on every run, thread count and platform (the contract, with what breaks it,
//! is `docs/determinism.md` in the repository) (scalar `Vec3` math, no fused multiply-add,
//! `libm` for transcendental functions, stable orderings). No function of the public API
//! panics; bad parameters are errors ([`ShapeError`], [`ConfigError`], [`StepError`]) and bad
//! particle state (NaN, infinities) is counted and left alone.
//!
//! ## Modules
//! - [`direction`]: Cartesian ↔ spherical angles, `Precise` and `Fast`.
//! - [`grid`]: the 5-D grid, its direction window and the cells' geometry.
//! - [`cone`]: the cone of a cell and its apex push-back.
//! - [`shape`]: the [`Shape`](shape::Shape) trait and the built-in shapes.
//! - [`scene`]: static-dispatch collections of colliders.
//! - [`response`]: the exact test and the response (triggers included), shared by both
//!   paths; [`events`]: hit events into caller storage; [`impulse`]: the impulse and moment
//!   particles gave each object, summed from the events in any order to the same bits.
//! - [`pipeline`]: the accelerated step; [`direct`]: the strategy for a few cheap objects,
//!   no grid; [`reference`](mod@reference): brute force.
//! - [`pairs`]: particle–particle collisions (balls of one set pushed apart and bounced off
//!   each other), cell lists in caller storage, sums in fixed point: the same bits in any
//!   order.
//! - [`soa`]: particles kept as separate arrays (`x`, `y`, `z`, `vx`, ...), stepped in place
//!   with a first pass in vector instructions.
//! - [`storage`]: caller-owned tables; [`stats`]: what a step did.
//!
//! ## glam
//! The API speaks [`glam`] 0.32 (re-exported), the glam of the current Bevy release
//! (0.19) that the workspace builds: a release follows that glam, so a Bevy app's `Vec3` is
//! this crate's. A glam upgrade keeps the determinism goldens, or names the glam operation
//! that moved them. A caller on another glam passes its particles without a copy: every
//! glam's `Vec3` (and `mint::Vector3<f32>`) has the layout of `[f32; 3]` (`#[repr(C)]`,
//! three `f32`s), and with the `bytemuck` feature `Particles::from_arrays` takes `[f32; 3]`
//! slices and casts them in place (a compile-time checked cast, no `unsafe` here).
//!
//! ## Example
//! ```
//! use pentagrid::shape::{HalfSpace, Sphere};
//! use pentagrid::{reference, Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Grid,
//!     Particles, Pipeline, Response, Settings};
//! use glam::Vec3;
//!
//! let scene = (
//!     [Collider::new(Sphere::new(Vec3::new(0.0, 6.0, 0.0), 2.0)?, Response::new(0.6, 0.1)?)],
//!     [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y)?, Response::default())],
//! );
//! let grid = Grid::<16, 16, 16, 32, 16>::new(
//!     Aabb::new(Vec3::new(-8.0, -0.5, -8.0), Vec3::new(8.0, 15.5, 8.0)),
//!     DirectionWindow::full(Vec3::Y)?,
//!     Conversion::Precise,
//! )?;
//! let mut storage = Box::new(pentagrid::PaperStorage::new());
//! let mut pipeline = Pipeline::new(grid, &scene, Settings::default(), storage.for_grid(&grid))?;
//!
//! // A column of particles rising into the sphere.
//! let mut pos: Vec<Vec3> = (0..100).map(|i| Vec3::new(0.0, 1.0 + i as f32 * 0.03, 0.0)).collect();
//! let mut vel = vec![Vec3::new(0.0, 20.0, 0.0); 100];
//! let (mut pos_ref, mut vel_ref) = (pos.clone(), vel.clone());
//!
//! for _ in 0..10 {
//!     let s = pipeline.step(&mut Particles::new(&mut pos, &mut vel)?, 1.0 / 60.0)?;
//!     assert_eq!(s.accounted(), s.particles);
//!     reference::step(&scene, &mut Particles::new(&mut pos_ref, &mut vel_ref)?, 1.0 / 60.0, &Settings::default())?;
//! }
//! // Conservative culling: the same bits as brute force.
//! assert_eq!(pos, pos_ref);
//! assert_eq!(vel, vel_ref);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![deny(rustdoc::broken_intra_doc_links)]
// Comparisons are written `!(a < b)` on purpose where NaN must take the "no" branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(test)]
extern crate std;

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod aabb;
pub mod clearance;
pub mod cone;
pub mod direct;
pub mod direction;
mod error;
pub mod events;
pub mod forces;
pub mod grid;
pub mod impulse;
pub mod kinematic;
pub mod pairs;
pub mod particles;
pub mod pipeline;
pub mod reference;
pub mod response;
pub mod scene;
pub mod shape;
pub mod soa;
pub mod stats;
pub mod storage;

pub use aabb::Aabb;
pub use clearance::{ClearanceKey, FreeBall};
pub use direction::{Conversion, Spherical};
pub use error::{ConfigError, ShapeError, StepError};
pub use events::{EventBuffer, EventSink, HitEvent, NoEvents};
pub use forces::{Forces, Gravity, GravityOn};
pub use grid::{DirectionWindow, Grid, GridJob, PaperGrid};
pub use impulse::{ColliderImpulse, ImpulseSink};
pub use kinematic::{Kinematic, KinematicSet};
pub use pairs::{
    DensitySettings, DensityStats, FixedPairStorage, PairError, PairSettings, PairStats,
    PairStorage,
};
pub use particles::Radius;
pub use particles::{integrate, Particles};
pub use pipeline::{
    Class, Culling, ExactWork, Frame, OnMiss, Outcome, Pipeline, Settings, Strategy,
    DIRECT_MAX_COST, MAX_OBJECTS, MAX_RAYS,
};
pub use response::{Contact, Fate, Response};
pub use scene::{Collider, Probe, Scene};
pub use soa::SoaParticles;
pub use stats::StepStats;
#[cfg(feature = "alloc")]
pub use storage::HeapStorage;
pub use storage::{
    CellEntry, FixedStorage, PaperStorage, PlaneEntry, PoolEntry, PositionEntry, Storage,
};

pub use glam;

/// The README's examples, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
pub struct ReadmeDoctests;

/// `docs/embedding.md`'s examples, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../docs/embedding.md")]
pub struct EmbeddingDoctests;

/// `docs/how-it-works.md`'s check of the figures it quotes, run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../../docs/how-it-works.md")]
pub struct HowItWorksDoctests;

/// `docs/shapes.md`'s examples, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../docs/shapes.md")]
pub struct ShapesDoctests;
