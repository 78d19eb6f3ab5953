//! # pentagrid-scenarios
//!
//! The scenes shared by pentagrid's tests, benchmarks and the `pentagrid` program, seeded so
//! that they are the same bits on every run: the paper's smoke plume over a sphere and a
//! ground plane ([`scenario`]), and the game and dense scenes of 64 objects with their
//! heap-owned pipeline tables ([`game`]), particles in a box of six inward walls
//! ([`containment`]), rain on a terrain mesh ([`terrain`]) and fast sparks through a room
//! of many small spheres ([`room`]). Not published: nothing here is API of the library.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod containment;
pub mod game;
pub mod room;
pub mod scenario;
pub mod terrain;

/// `docs/performance.md`, whose code blocks check the figures it quotes from this crate's
/// scenes and the core's storage (a quoted number that drifts from the code fails the tests).
#[cfg(doctest)]
#[doc = include_str!("../../docs/performance.md")]
pub struct PerformanceDoctests;
