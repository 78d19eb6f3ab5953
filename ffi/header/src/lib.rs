//! The check of `ffi/include/pentagrid.h`: the test `tests/header.rs` generates the header
//! from the crate `pentagrid-ffi` with cbindgen (`ffi/cbindgen.toml`) and compares it with
//! the committed file. Regenerate it with
//! `PENTAGRID_BLESS_HEADER=1 cargo test --release -p pentagrid-ffi-header`.
//!
//! It is a package of its own so that this test, which compiles cbindgen's parser into its
//! executable, can be built unoptimised (the workspace's `[profile.release.package]` entries
//! for it and for cbindgen). Under the release profile (one codegen unit, thin LTO) that
//! executable took 112 s to build on the 2-core machine and cbindgen 30 s; unoptimised, 20 s
//! and 10 s, and the whole check, cbindgen's own dependencies included, 38 s from a workspace
//! whose other crates are built. Optimisation does not matter here: it generates one header.
