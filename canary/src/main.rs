//! The canary program.
//!
//! On a bare-metal target (`target_os = "none"`, e.g. `thumbv7em-none-eabihf`) it is a
//! complete `#![no_std]`, `#![no_main]` firmware image: a vector table whose reset handler
//! keeps the pipeline's storage and the particles in its own stack frame, runs
//! [`pentagrid_canary::run`] and parks the core. Nothing is initialised before the reset
//! handler, so the image has no `.data` and no `.bss` (the linker script checks).
//!
//! On a host it is an ordinary program that runs the same computation and prints the
//! checksum and the memory it used.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]
#![deny(unsafe_code)]

#[cfg(target_os = "none")]
mod bare {
    use glam::Vec3;
    use pentagrid_canary::{run, CanaryStorage, FRAMES, PARTICLES};

    /// The whole program: runs the canary once, keeps the checksum observable, then waits.
    extern "C" fn reset() -> ! {
        let mut storage = CanaryStorage::new();
        let mut position = [Vec3::ZERO; PARTICLES];
        let mut velocity = [Vec3::ZERO; PARTICLES];
        let sum = run(&mut storage, &mut position, &mut velocity, FRAMES);
        core::hint::black_box(sum.unwrap_or(0));
        loop {
            core::hint::spin_loop();
        }
    }

    /// The reset vector, placed after the initial stack pointer by `link.x`. Placing a
    /// static in a named section is the one thing here the `unsafe_code` lint flags: the
    /// section is the hardware's contract, and nothing else is placed by hand.
    #[allow(unsafe_code)]
    #[link_section = ".vector_table.reset_vector"]
    #[used]
    static RESET_VECTOR: extern "C" fn() -> ! = reset;

    #[panic_handler]
    fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
        loop {
            core::hint::spin_loop();
        }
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
