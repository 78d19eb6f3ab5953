//! The canary program.
//!
//! On a bare-metal target (`target_os = "none"`, e.g. `thumbv7em-none-eabihf`) it is a
//! complete `#![no_std]`, `#![no_main]` firmware image for an STM32F405 (a Cortex-M4F; the
//! memory map is `link.x`'s): a vector table whose entry turns the FPU on and calls the reset
//! handler, which keeps the pipeline's tables and the particles in its own stack frame, runs
//! [`pentagrid_canary::run_observed`] with SysTick read around each phase, reports the
//! checksum and the tick counts over ARM semihosting and ends the program with SYS_EXIT.
//! Nothing is initialised before the reset handler, so the image has no `.data` and no
//! `.bss` (the linker script checks).
//!
//! The reports need a semihosting host: an emulator (`.ci/cortex-m.sh` runs the image under
//! `qemu-system-arm -machine netduinoplus2 -semihosting-config enable=on`) or a debug probe.
//! On a bare board with no debugger attached the first `bkpt 0xAB` faults and the core locks
//! up.
//!
//! `unsafe` is denied, and allowed in four documented places: the entry's `global_asm!`,
//! the semihosting `bkpt`, SysTick's registers and the calibration loop.
//!
//! On a host it is an ordinary program that runs the same computation and prints the
//! checksum and the memory it used.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]
#![deny(unsafe_code)]

#[cfg(target_os = "none")]
mod bare {
    use glam::Vec3;
    use pentagrid::{CellEntry, PoolEntry, PositionEntry, Storage};
    use pentagrid_canary::{
        run_observed, CELL_SLOTS, FRAMES, PARTICLES, POOL_PAIRS, POSITION_CELLS,
    };

    // The reset vector and the entry it points to. The entry grants full access to the FPU
    // (CPACR, 0xE000ED88: CP10 and CP11, bits 20..=23) and waits for the write to take
    // effect (DSB, ISB) before it branches to Rust: with the hard-float ABI any Rust function
    // may use the FPU from its first instruction, and an instruction of this assembly cannot
    // be reordered by the compiler, so no float instruction runs before the FPU is on.
    // The lint counts `global_asm!` as unsafe code: this is the program's one piece of
    // start-up code, it touches nothing but CPACR and the stack pointer is the one the
    // vector table set.
    #[allow(unsafe_code)]
    mod entry {
        core::arch::global_asm!(
            ".section .vector_table.reset_vector, \"a\", %progbits",
            ".word pentagrid_canary_entry",
            ".section .text.pentagrid_canary_entry, \"ax\", %progbits",
            ".global pentagrid_canary_entry",
            ".type pentagrid_canary_entry, %function",
            ".thumb_func",
            "pentagrid_canary_entry:",
            "movw r0, #0xED88",
            "movt r0, #0xE000",
            "ldr r1, [r0]",
            "orr r1, r1, #0x00F00000",
            "str r1, [r0]",
            "dsb",
            "isb",
            "b {main}",
            ".size pentagrid_canary_entry, . - pentagrid_canary_entry",
            main = sym super::reset,
        );
    }

    /// The whole program: runs the canary once with SysTick read around each phase, reports
    /// the checksum and the tick counts over semihosting, and ends the emulator (exit status
    /// 0 if the canary ran, 1 if it failed).
    extern "C" fn reset() -> ! {
        // The tables of `CanaryStorage`, each its own array: built in place, where a
        // `CanaryStorage::new()` has two of its arrays built in a temporary and copied
        // (12 KiB more stack in this build).
        let mut near = [PositionEntry::EMPTY; POSITION_CELLS];
        let mut cells = [CellEntry::EMPTY; CELL_SLOTS];
        let mut pool = [PoolEntry::EMPTY; POOL_PAIRS];
        let storage = Storage::new(&mut near, &mut cells, &mut pool);
        let mut position = [Vec3::ZERO; PARTICLES];
        let mut velocity = [Vec3::ZERO; PARTICLES];

        systick::start();
        let calibration = systick::calibrate();
        // Ticks of each phase: [0] building the pipeline and emitting the plume, [f] frame
        // f, [FRAMES + 1] the checksum and the return (the callback's own few instructions
        // are left out). Each phase is read on its own, so the 24-bit counter may wrap over
        // the run as long as no single phase is that long.
        let mut ticks = [0u32; FRAMES as usize + 2];
        let mut last = systick::now();
        let sum = run_observed(storage, &mut position, &mut velocity, FRAMES, |f| {
            let now = systick::now();
            ticks[f as usize] = systick::elapsed(last, now);
            last = systick::now();
        });
        ticks[FRAMES as usize + 1] = systick::elapsed(last, systick::now());

        let Ok(sum) = sum else {
            report::line(&[b"canary: run failed"]);
            semihosting::exit(false);
        };
        // The report, one line each (parsed by .ci/cortex-m.sh):
        //   canary: particles P frames F
        //   canary: checksum XXXXXXXX
        //   canary: calibration I instructions T ticks
        //   canary: ticks setup T | ticks frame N T | ticks checksum T
        let (mut a, mut b) = ([0u8; 10], [0u8; 10]);
        report::line(&[
            b"canary: particles ",
            report::dec(PARTICLES as u32, &mut a),
            b" frames ",
            report::dec(FRAMES, &mut b),
        ]);
        let mut hex = [0u8; 8];
        report::line(&[b"canary: checksum ", report::hex(sum, &mut hex)]);
        report::line(&[
            b"canary: calibration ",
            report::dec(systick::CALIBRATION_INSTRUCTIONS, &mut a),
            b" instructions ",
            report::dec(calibration, &mut b),
            b" ticks",
        ]);
        report::line(&[b"canary: ticks setup ", report::dec(ticks[0], &mut a)]);
        for (frame, &t) in ticks.iter().enumerate().take(FRAMES as usize + 1).skip(1) {
            report::line(&[
                b"canary: ticks frame ",
                report::dec(frame as u32, &mut a),
                b" ",
                report::dec(t, &mut b),
            ]);
        }
        let last = ticks[FRAMES as usize + 1];
        report::line(&[b"canary: ticks checksum ", report::dec(last, &mut a)]);
        semihosting::exit(true);
    }

    /// The SysTick timer as a free-running 24-bit down-counter on the processor clock.
    mod systick {
        /// SysTick control and status, reload value and current value registers.
        const CSR: *mut u32 = 0xE000_E010 as *mut u32;
        const RVR: *mut u32 = 0xE000_E014 as *mut u32;
        const CVR: *mut u32 = 0xE000_E018 as *mut u32;
        const MASK: u32 = 0x00FF_FFFF;

        /// Instructions the calibration loop executes: 2 a turn (`subs`, `bne`).
        pub const CALIBRATION_INSTRUCTIONS: u32 = 2 * TURNS;
        const TURNS: u32 = 1_000_000;

        /// Reload 2^24 - 1, clear the count, run on the processor clock with no interrupt.
        #[allow(unsafe_code)]
        pub fn start() {
            // SAFETY: SysTick's registers are always present on a Cortex-M (ARMv7-M B3.3);
            // these volatile accesses are aligned word accesses to them, nothing else uses
            // SysTick, and no interrupt is enabled (TICKINT stays 0).
            unsafe {
                RVR.write_volatile(MASK);
                CVR.write_volatile(0);
                CSR.write_volatile(0b101); // ENABLE | CLKSOURCE (processor clock)
            }
        }

        /// The counter now.
        #[allow(unsafe_code)]
        pub fn now() -> u32 {
            // SAFETY: as in `start`; reading CVR has no side effect.
            unsafe { CVR.read_volatile() & MASK }
        }

        /// Ticks from `earlier` to `later` (one wrap of the down-counter at most).
        pub fn elapsed(earlier: u32, later: u32) -> u32 {
            earlier.wrapping_sub(later) & MASK
        }

        /// Ticks taken by a loop of exactly [`CALIBRATION_INSTRUCTIONS`] instructions: under an
        /// emulator counting instructions it gives ticks per instruction, on hardware ticks
        /// (cycles) per loop instruction.
        #[allow(unsafe_code)]
        pub fn calibrate() -> u32 {
            let t0 = now();
            // SAFETY: a register-only countdown loop: it reads and writes only `n` and the
            // flags, touches no memory and no stack.
            unsafe {
                core::arch::asm!(
                    "2:",
                    "subs {n}, {n}, #1",
                    "bne 2b",
                    n = inout(reg) TURNS => _,
                    options(nomem, nostack),
                );
            }
            elapsed(t0, now())
        }
    }

    /// ARM semihosting (the debugger, or the emulator, services `bkpt 0xAB`).
    mod semihosting {
        const SYS_WRITE0: u32 = 0x04;
        const SYS_EXIT: u32 = 0x18;
        /// ADP_Stopped_ApplicationExit: a normal end (the emulator exits with status 0).
        const APPLICATION_EXIT: usize = 0x2_0026;
        /// ADP_Stopped_RunTimeErrorUnknown: a failure (status 1).
        const RUN_TIME_ERROR: usize = 0x2_0023;

        #[allow(unsafe_code)]
        fn call(op: u32, arg: usize) {
            // SAFETY: the semihosting call reads at most the NUL-terminated string `arg`
            // points to (SYS_WRITE0) and writes only r0; the asm block may read memory, so
            // the string is in place before it.
            unsafe {
                core::arch::asm!(
                    "bkpt #0xab",
                    inout("r0") op => _,
                    in("r1") arg,
                    options(nostack, preserves_flags),
                );
            }
        }

        /// Print a NUL-terminated string on the host's console.
        pub fn write0(text: &[u8]) {
            debug_assert_eq!(text.last(), Some(&0));
            call(SYS_WRITE0, text.as_ptr() as usize);
        }

        /// End the program.
        pub fn exit(ok: bool) -> ! {
            call(SYS_EXIT, if ok { APPLICATION_EXIT } else { RUN_TIME_ERROR });
            // Without a host to end it, park the core.
            loop {
                core::hint::spin_loop();
            }
        }
    }

    /// One-line reports, formatted without `core::fmt` (which would double the code size).
    mod report {
        use super::semihosting;

        /// Print the pieces and a newline as one line (truncated at 127 bytes).
        pub fn line(pieces: &[&[u8]]) {
            let mut buf = [0u8; 128];
            let mut n = 0;
            for &b in pieces.iter().flat_map(|p| p.iter()).chain(b"\n") {
                if n + 1 < buf.len() {
                    buf[n] = b;
                    n += 1;
                }
            }
            buf[n] = 0;
            semihosting::write0(&buf[..=n]);
        }

        /// `v` as 8 lowercase hexadecimal digits.
        pub fn hex(v: u32, out: &mut [u8; 8]) -> &[u8] {
            for (i, d) in out.iter_mut().enumerate() {
                let nibble = (v >> (28 - 4 * i)) & 0xF;
                *d = b"0123456789abcdef"[nibble as usize];
            }
            out
        }

        /// `v` in decimal.
        pub fn dec(mut v: u32, out: &mut [u8; 10]) -> &[u8] {
            let mut i = out.len();
            loop {
                i -= 1;
                out[i] = b'0' + (v % 10) as u8;
                v /= 10;
                if v == 0 {
                    break;
                }
            }
            &out[i..]
        }
    }

    #[panic_handler]
    fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
        report::line(&[b"canary: panic"]);
        semihosting::exit(false);
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    use glam::Vec3;
    use pentagrid_canary::{
        run, CanaryStorage, BYTES_PER_PARTICLE, FRAMES, PARTICLES, STORAGE_BYTES,
    };

    let mut storage = Box::new(CanaryStorage::new());
    let mut position = vec![Vec3::ZERO; PARTICLES];
    let mut velocity = vec![Vec3::ZERO; PARTICLES];
    match run(&mut storage, &mut position, &mut velocity, FRAMES) {
        Ok(sum) => {
            println!("checksum {sum:08x} ({PARTICLES} particles, {FRAMES} frames)");
            println!(
                "memory: storage {STORAGE_BYTES} B + {PARTICLES} x {BYTES_PER_PARTICLE} B particles = {} B",
                STORAGE_BYTES + PARTICLES * BYTES_PER_PARTICLE
            );
        }
        Err(e) => {
            eprintln!("canary failed: {e:?}");
            std::process::exit(1);
        }
    }
}
