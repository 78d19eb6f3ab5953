//! # pentagrid-std
//!
//! The std side of [`pentagrid`]: a rayon-parallel step that gives the same bits as the
//! core's single-threaded step ([`parallel`]), the reference scenarios (the paper's smoke
//! plume and others, [`scenario`]), the per-frame experiment that steps the accelerated and
//! the brute-force paths from identical states ([`experiment`]), per-frame reporting
//! ([`report`]), scene files ([`scene_file`]), figures ([`figures`]), the speed/accuracy sweep
//! ([`trade`]) and the `pentagrid` command-line program ([`app`]).
//!
//! This crate holds no collision logic: everything it steps goes through the core's
//! [`pentagrid::Pipeline`] and [`pentagrid::reference`].
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod app;
pub mod bench;
pub mod experiment;
pub mod figures;
pub mod game;
pub mod parallel;
pub mod report;
pub mod scenario;
pub mod scene_file;
pub mod trade;
