//! The committed header `ffi/include/pentagrid.h` is what cbindgen generates from the crate
//! `pentagrid-ffi`.

use std::path::Path;

#[test]
fn header_is_current() {
    // This package lives in ffi/header; the crate and its header in ffi.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("ffi/header has a parent");
    let config =
        cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("ffi/cbindgen.toml parses");
    let bindings = cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let generated = String::from_utf8(generated).expect("the header is UTF-8");
    let path = dir.join("include/pentagrid.h");
    if std::env::var("PENTAGRID_BLESS_HEADER").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &generated).expect("write ffi/include/pentagrid.h");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let line = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .map_or_else(
                || committed.lines().count().min(generated.lines().count()) + 1,
                |i| i + 1,
            );
        panic!(
            "ffi/include/pentagrid.h is not what cbindgen generates from ffi/src (first \
             difference at line {line}). Regenerate it with\n    \
             PENTAGRID_BLESS_HEADER=1 cargo test --release -p pentagrid-ffi-header\n\
             and commit it."
        );
    }
}
