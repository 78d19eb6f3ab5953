#!/usr/bin/env bash
# The C ABI end to end: build the static and dynamic libraries (release), compile
# ffi/c/paper.c with the system's C compiler against each, run it (the paper's scene through
# the C ABI) and the Rust side (ffi/examples/paper_digest.rs: the same scene and particles
# through the core directly), and compare the digests of the final states.
#
#     bash ffi/run.sh [N [S]]      (N particles, S frames; defaults 20000 and 40)
#
# The last line is
#     summary: steps=S particles=N digest=0x... rust_digest=0x... match=1
# and the exit status is non-zero if the digests (or the hit counts) differ, or if the
# program built against the dynamic library disagrees with the static one. The compiler is
# $CC (default cc); the C side's float arithmetic is built with -ffp-contract=off, so that no
# compiler fuses its multiply-adds (the core never does).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
n=${1:-20000}
steps=${2:-40}
target=${CARGO_TARGET_DIR:-$root/target}
lib=$target/release
cc=${CC:-cc}
cflags=(-O2 -std=c99 -ffp-contract=off -Wall -Wextra -Werror -Iffi/include)
# What the Rust standard library inside the static library needs (Linux, glibc).
static_libs=(-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc)

cargo build --quiet --release -p pentagrid-ffi --lib --example paper_digest
"$cc" --version 2>&1 | sed -n 1p

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$cc" "${cflags[@]}" ffi/c/paper.c "$lib/libpentagrid_ffi.a" "${static_libs[@]}" \
    -o "$out/paper-static"
"$cc" "${cflags[@]}" ffi/c/paper.c -L"$lib" -lpentagrid_ffi -lm -o "$out/paper-dynamic"
if command -v c++ >/dev/null 2>&1; then
    # The header is C++ too (its extern "C" block).
    printf '#include "pentagrid.h"\nint main() { return pg_version() == nullptr; }\n' \
        >"$out/header.cpp"
    c++ -std=c++11 -Wall -Wextra -Werror -Iffi/include "$out/header.cpp" -o "$out/header-cpp" \
        -L"$lib" -lpentagrid_ffi
    LD_LIBRARY_PATH="$lib" "$out/header-cpp"
    echo "pentagrid.h: compiles and links as C++"
fi

"$out/paper-static" "$n" "$steps" | tee "$out/static.txt"
echo "dynamic library: $(LD_LIBRARY_PATH="$lib" ldd "$out/paper-dynamic" | grep -o "libpentagrid_ffi[^ ]* => [^ ]*" || echo "libpentagrid_ffi not in ldd output")"
LD_LIBRARY_PATH="$lib" "$out/paper-dynamic" "$n" "$steps" >"$out/dynamic.txt"
"$lib/examples/paper_digest" "$n" "$steps" | tee "$out/rust.txt"

c_line=$(grep '^c: ' "$out/static.txt")
d_line=$(grep '^c: ' "$out/dynamic.txt")
r_line=$(grep '^rust: ' "$out/rust.txt")
field() { sed -n "s/.* $1=\([^ ]*\).*/\1/p" <<<" $2"; }
digest=$(field digest "$c_line")
rust_digest=$(field digest "$r_line")

status=0
if [[ "$d_line" != "$c_line" ]]; then
    echo "the program linked against the dynamic library printed: $d_line" >&2
    status=1
else
    echo "dynamic library: same line as the static one"
fi
if [[ "${c_line#c: }" != "${r_line#rust: }" ]]; then
    echo "C and Rust differ: '${c_line#c: }' vs '${r_line#rust: }'" >&2
    status=1
fi
match=0
if [[ -n "$digest" && "$digest" == "$rust_digest" ]]; then
    match=1
else
    status=1
fi
echo "summary: steps=$(field steps "$c_line") particles=$(field particles "$c_line") digest=$digest rust_digest=$rust_digest match=$match"
exit $status
