//! # pentagrid-std
//!
//! The std side of [`pentagrid`]: a rayon-parallel step that gives the same bits as the
//! core's single-threaded step, the reference scenarios (the paper's smoke plume and
//! others), per-frame reporting, and the `pentagrid` command-line program.
//!
//! This crate holds no collision logic: everything it steps goes through the core's
//! [`pentagrid::Pipeline`] and [`pentagrid::reference`].
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod scenario;
