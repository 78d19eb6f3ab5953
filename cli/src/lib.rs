//! # pentagrid-cli
//!
//! The `pentagrid` command-line program ([`app`]) and what it is made of: the per-frame
//! experiment that steps the accelerated and the brute-force paths from identical states
//! ([`experiment`]), per-frame reporting ([`report`]), scene files ([`scene_file`]), figures
//! ([`figures`]), the speed/accuracy sweep ([`trade`]), the ablation of the grid's layers ([`ablate`]), and the benchmarks ([`bench`](mod@bench)) with the
//! baselines they time the library against ([`baseline`]: tight loops, the fused floor and a
//! parry3d bounding-volume hierarchy; the program may link parry3d, the libraries do not).
//!
//! The rayon stepping comes from `pentagrid-std` and the scenes from `pentagrid-scenarios`;
//! this crate holds no collision logic: everything it steps goes through the core's
//! [`pentagrid::Pipeline`] and [`pentagrid::reference`].
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod ablate;
pub mod app;
pub mod baseline;
pub mod bench;
pub mod experiment;
pub mod figures;
pub mod report;
pub mod scene_file;
pub mod trade;
