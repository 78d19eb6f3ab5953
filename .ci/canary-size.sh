#!/usr/bin/env bash
# Build the no_std canary (canary/) for a bare-metal Cortex-M4F and print its code size and
# memory; fail if the code is over budget.
#
#   .ci/canary-size.sh          build for thumbv7em-none-eabihf and report sizes
#   .ci/canary-size.sh --host   build and run the canary on the host only (no size report)
#
# What is measured: the canary is a complete firmware image (a `bin` with its own vector
# table and linker script, linked by rust-lld with --gc-sections), so .text holds exactly
# the code reachable from its reset handler: pentagrid's pipeline, shapes and response,
# libm and the compiler's built-ins. Nothing is initialised before the reset handler, so the
# image has no .data and no .bss (the linker script asserts it): the pipeline's storage and
# the particles live in the reset handler's stack frame, which is read off the machine code.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
canary="$here/canary"
target=thumbv7em-none-eabihf
budget=$((64 * 1024))
target_dir="${CARGO_TARGET_DIR:-$canary/target}"

cd "$canary"

host_run() {
    cargo build --quiet --release
    "$target_dir/release/pentagrid-canary"
}

if [[ "${1:-}" == "--host" ]]; then
    echo "canary: host build and run (no bare-metal size report)"
    host_run
    exit 0
fi

cargo build --quiet --release --target "$target"
elf="$target_dir/$target/release/pentagrid-canary"

# LLVM's binutils from the toolchain (rustup's llvm-tools), else whatever is on PATH.
tools="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin"
if [[ ! -x "$tools/llvm-size" ]]; then
    rustup component add llvm-tools >/dev/null 2>&1 || true
fi
size_tool=""
objdump_tool=""
for t in "$tools/llvm-size" "$(command -v llvm-size || true)" "$(command -v size || true)"; do
    if [[ -n "$t" && -x "$t" ]]; then size_tool="$t"; break; fi
done
for t in "$tools/llvm-objdump" "$(command -v llvm-objdump || true)"; do
    if [[ -n "$t" && -x "$t" ]]; then objdump_tool="$t"; break; fi
done
if [[ -z "$size_tool" ]]; then
    echo "canary: built $elf, but no size tool (llvm-size or size) was found" >&2
    exit 1
fi

kib() { awk -v b="$1" 'BEGIN { printf "%.1f", b / 1024 }'; }
section() { "$size_tool" -A "$elf" | awk -v s="$1" '$1 == s { print $2; found = 1 } END { if (!found) print 0 }'; }
text=$(section .text)
rodata=$(section .rodata)
vectors=$(section .vector_table)
data=$(section .data)
bss=$(section .bss)
flash=$((vectors + text + rodata + data))

echo "canary: $elf"
echo "canary: sizes from $(basename "$size_tool") -A (bytes)"
printf '  %-28s %8d  (%s KiB; budget %d KiB)\n' ".text (code)" "$text" "$(kib "$text")" $((budget / 1024))
printf '  %-28s %8d\n' ".rodata" "$rodata" ".vector_table" "$vectors" ".data" "$data" ".bss" "$bss"
printf '  %-28s %8d\n' "flash (all of the above)" "$flash"

# Stack frame of the reset handler, which holds the storage and the particle arrays:
# the sum of its `sub sp, sp, #imm` instructions.
if [[ -n "$objdump_tool" ]]; then
    frame=0
    for imm in $("$objdump_tool" -d --no-show-raw-insn "$elf" \
        | awk '/^[0-9a-f]+ <.*bare5reset.*>:$/ { inside = 1; next }
               inside && /^$/ { exit }
               inside && $2 ~ /^sub/ && $3 == "sp," && $4 == "sp," { sub(/^#/, "", $5); print $5 }'); do
        frame=$((frame + imm))
    done
    printf '  %-28s %8d  (%s KiB: storage, particles and locals)\n' "reset handler stack frame" "$frame" "$(kib "$frame")"
    # The stack starts at the top of the RAM that link.x declares (the STM32F405's 128 KiB of
    # SRAM); the frame and the calls below it must fit in it. Those calls need under 1 KiB:
    # under qemu (.ci/cortex-m.sh) the canary still runs with the RAM cut to the frame plus
    # 1 KiB and locks up on a stack overflow with the frame alone. The check keeps 4 KiB.
    ram=$(awk '/^ *RAM *:/ { for (i = 1; i <= NF; i++) if ($i ~ /^[0-9]+K,?$/) { sub(/K,?$/, "", $i); print $i * 1024 } }' link.x)
    margin=4096
    if [[ -n "$ram" ]]; then
        printf '  %-28s %8d  (%s KiB; the frame + %d B for calls must fit)\n' "RAM (link.x)" "$ram" "$(kib "$ram")" "$margin"
        if ((frame + margin > ram)); then
            echo "canary: the reset handler's frame ($frame B) + $margin B does not fit the $ram B of RAM in link.x" >&2
            exit 1
        fi
    fi
fi

# The memory the canary asks for, as the host build computes it (same layout on both).
host_run | sed 's/^/  host: /'

if ((text > budget)); then
    echo "canary: .text is $text bytes, over the $budget-byte budget" >&2
    exit 1
fi
echo "canary: .text within budget"
