#!/usr/bin/env bash
# Run the no_std canary (canary/) on an emulated Cortex-M4F and compare its checksum with the
# host build's; report the instructions it executes per particle-step.
#
#   .ci/cortex-m.sh
#
# The machine is qemu-system-arm's netduinoplus2, a Netduino Plus 2 board: an STM32F405, the
# Cortex-M4F with FPU that canary/link.x lays out (1 MiB of flash at 0x08000000, 128 KiB of
# SRAM at 0x20000000, as qemu maps them). Of the Cortex-M4 machines qemu models it is the
# common microcontroller (mps2-an386 is an FPGA development image, ast1030-evb a server
# management controller), so the image is the one a real STM32F4 board would run. The
# firmware reports over ARM semihosting (`bkpt 0xAB`): its lines go to a file, and SYS_EXIT
# ends qemu with status 0 (the canary ran) or 1 (it failed or panicked).
#
# Instructions: qemu runs with `-icount shift=0`, so its virtual clock advances exactly 1 ns
# per guest instruction, and the firmware reads SysTick (on the processor clock) around each
# phase of `pentagrid_canary::run`: building the pipeline and emitting the plume, each frame,
# the checksum. A loop of a known instruction count, timed the same way, gives the ticks per
# instruction, so nothing here assumes the emulated clock's frequency. The figure counts
# Thumb-2 instructions as qemu executes them, not cycles.
#
# Needs qemu-system-arm on PATH (Debian: `apt-get install qemu-system-arm`) and the
# thumbv7em-none-eabihf target; .ci/run installs both or warns. Exits non-zero if a build or
# the emulator fails, the report cannot be read, or the checksums differ.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
canary="$here/canary"
target=thumbv7em-none-eabihf
machine=netduinoplus2
target_dir="${CARGO_TARGET_DIR:-$canary/target}"

qemu=$(command -v qemu-system-arm || true)
if [[ -z "$qemu" ]]; then
    echo "cortex-m: qemu-system-arm is not installed (apt-get install qemu-system-arm)" >&2
    exit 1
fi

# The firmware (already built when .ci/canary-size.sh ran before this) and the host's checksum.
(cd "$canary" && cargo build --quiet --release --target "$target")
elf="$target_dir/$target/release/pentagrid-canary"
host_out=$(bash "$here/.ci/canary-size.sh" --host)
host=$(sed -n 's/^checksum \([0-9a-f]\{8\}\) .*/\1/p' <<<"$host_out")
if [[ -z "$host" ]]; then
    printf 'cortex-m: no checksum in the host run:\n%s\n' "$host_out" >&2
    exit 1
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
report="$work/semihosting.txt"
set +e
timeout 300 "$qemu" -machine "$machine" -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native,chardev=semihosting \
    -chardev "file,id=semihosting,path=$report" \
    -icount shift=0 -kernel "$elf" >"$work/qemu.txt" 2>&1
rc=$?
set -e

echo "cortex-m: $elf"
echo "cortex-m: $("$qemu" --version | head -n 1), -machine $machine -icount shift=0"
echo "cortex-m: firmware output (semihosting):"
sed 's/^/  /' "$report" 2>/dev/null || true
if ((rc != 0)); then
    if ((rc == 124)); then
        echo "cortex-m: qemu did not finish within 300 s" >&2
    else
        echo "cortex-m: qemu exited with status $rc" >&2
    fi
    sed 's/^/  qemu: /' "$work/qemu.txt" >&2
    exit 1
fi

field() { sed -n "s/^canary: $1\$/\\1/p" "$report" | head -n 1; }
checksum=$(field 'checksum \([0-9a-f]\{8\}\)')
particles=$(field 'particles \([0-9]*\) frames [0-9]*')
frames=$(field 'particles [0-9]* frames \([0-9]*\)')
cal_insns=$(field 'calibration \([0-9]*\) instructions [0-9]* ticks')
cal_ticks=$(field 'calibration [0-9]* instructions \([0-9]*\) ticks')
setup=$(field 'ticks setup \([0-9]*\)')
tail_ticks=$(field 'ticks checksum \([0-9]*\)')
frame_ticks=$(sed -n 's/^canary: ticks frame [0-9]* \([0-9]*\)$/\1/p' "$report")
for v in checksum particles frames cal_insns cal_ticks setup tail_ticks frame_ticks; do
    if [[ -z "${!v}" ]]; then
        echo "cortex-m: the firmware's report has no $v" >&2
        exit 1
    fi
done
if (($(wc -l <<<"$frame_ticks") != frames)) || ((cal_ticks == 0)); then
    echo "cortex-m: the firmware's report is incomplete" >&2
    exit 1
fi

# Instructions from ticks, by the calibration; one line a phase, then the totals.
awk -v ci="$cal_insns" -v ct="$cal_ticks" -v setup="$setup" -v tail="$tail_ticks" \
    -v n=$((particles * frames)) -v particles="$particles" -v frames="$frames" \
    -v frame_ticks="$(tr '\n' ' ' <<<"$frame_ticks")" '
    function insns(t) { return t * ci / ct }
    BEGIN {
        printf "cortex-m: instructions (SysTick ticks x %d / %d, the calibration loop'"'"'s):\n", ci, ct
        printf "  %-34s %10.0f\n", "setup (pipeline, emit the plume)", insns(setup)
        split(frame_ticks, f, " ")
        steps = 0
        for (i = 1; i <= frames; i++) {
            printf "  %-34s %10.0f  (%.1f per particle)\n", "frame " i, insns(f[i]), insns(f[i]) / particles
            steps += f[i]
        }
        printf "  %-34s %10.0f\n", "checksum", insns(tail)
        printf "  %-34s %10.0f  (%.1f per particle-step)\n", "steps (" frames " frames)", insns(steps), insns(steps) / n
        run = setup + steps + tail
        printf "  %-34s %10.0f  (%.1f per particle-step, %d particle-steps)\n", "run (setup + steps + checksum)", insns(run), insns(run) / n, n
        # A phase over half the 24-bit counter could have wrapped unseen.
        if (setup > 8388608 || tail > 8388608) { print "cortex-m: a phase is too long for SysTick" > "/dev/stderr"; exit 1 }
        for (i = 1; i <= frames; i++) if (f[i] > 8388608) { print "cortex-m: a frame is too long for SysTick" > "/dev/stderr"; exit 1 }
    }'
per_step=$(awk -v ci="$cal_insns" -v ct="$cal_ticks" -v n=$((particles * frames)) \
    -v run=$((setup + tail_ticks + $(paste -sd+ <<<"$frame_ticks"))) \
    'BEGIN { printf "%.0f", run * ci / ct / n }')

echo "cortex-m: host build: $(grep '^checksum' <<<"$host_out")"
match=0
[[ "$checksum" == "$host" ]] && match=1
if ((match == 0)); then
    echo "cortex-m: the Cortex-M4F checksum $checksum differs from the host's $host" >&2
fi
echo "summary: checksum=$checksum host=$host match=$match instructions_per_particle_step=$per_step"
((match == 1))
