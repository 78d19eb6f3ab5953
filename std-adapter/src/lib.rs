//! # pentagrid-std
//!
//! The std side of [`pentagrid`]: a rayon-parallel step that gives the same bits and the same
//! counters as the core's single-threaded step, with events and kinematic objects, and the
//! per-step reports it returns ([`parallel`]); the particle–particle step on threads
//! ([`pairs`]). Its only normal dependencies are the core and
//! rayon; the `serde` feature adds serde for the report types.
//!
//! This crate holds no collision logic: everything it steps goes through the core's
//! [`pentagrid::Pipeline`] and [`pentagrid::reference`]. The scenes the tests, benchmarks and
//! program share live in `pentagrid-scenarios`; the `pentagrid` program in `pentagrid-cli`.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod pairs;
pub mod parallel;
