//! # pentagrid-canary
//!
//! Proof that `pentagrid` runs without `std`, `alloc` or a heap: the paper's configuration
//! (one sphere above a ground plane, the 16³ × 32×16 grid, sampled culling with 16 rays and
//! error factor 0.1) stepping a deterministic column of smoke particles, reduced to a
//! checksum.
//!
//! Everything lives in the caller's memory: [`run`] takes the pipeline's storage and the
//! particle arrays as `&mut`, so a bare-metal caller can keep them on its stack (as the
//! `pentagrid-canary` binary does) and nothing needs a `static mut` or `unsafe`.
//!
//! ## Memory
//!
//! [`STORAGE_BYTES`] for the pipeline's tables plus [`BYTES_PER_PARTICLE`] for each particle
//! (position and velocity): 84 KiB + 24 KiB. The firmware's reset handler holds both in a
//! 115 KiB stack frame, which with the calls below it fits the 128 KiB of SRAM of an
//! STM32F405 (`link.x`); `.ci/canary-size.sh` reads the frame off the machine code and checks
//! it against `link.x` with 4 KiB to spare.
//!
//! ## On an emulated Cortex-M4F
//!
//! `.ci/cortex-m.sh` runs the firmware under `qemu-system-arm -machine netduinoplus2` (a
//! Netduino Plus 2: an STM32F405, Cortex-M4F with its FPU) and compares the checksum it
//! reports over semihosting with the host build's: the same bits are the determinism
//! contract (the same IEEE operations in the same order) checked on Thumb-2 and the M4F's
//! single-precision FPU. [`run_observed`] calls back once the pipeline is built and after
//! every step, so the firmware reads SysTick between phases; qemu runs with `-icount
//! shift=0` (its clock advances 1 ns per instruction), so the ticks are instructions, scaled
//! by a calibration loop of known length. [`run`] is the same computation without the
//! callback.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

use glam::Vec3;
use pentagrid::direction::{AngleFrame, Spherical};
use pentagrid::shape::{HalfSpace, Sphere};
use pentagrid::{
    Aabb, Collider, ConfigError, Conversion, DirectionWindow, FixedStorage, PaperGrid, Particles,
    Pipeline, Response, Settings, ShapeError, StepError, StepStats, Storage, Strategy,
};

/// The paper's scene: a sphere above a ground plane.
pub type CanaryScene = ([Collider<Sphere>; 1], [Collider<HalfSpace>; 1]);

/// The pipeline's tables, sized for a microcontroller with 128 KiB of RAM: every position
/// cell of the paper's grid, 1,024 cell slots (896 usable) and 2,048 (cell, object) pairs.
///
/// The canary's particles never need the cell table: with two objects, each one is decided
/// by its position cell (far from both, or near the nearest alone and tested exactly
/// against it), so the cell table and the pool stay empty and their capacity does not
/// change a bit of the result (2,048 slots and 4,096 pairs give the same checksum).
pub type CanaryStorage = FixedStorage<POSITION_CELLS, CELL_SLOTS, POOL_PAIRS>;

/// Position-table entries of [`CanaryStorage`]: one per position cell of the paper's grid.
pub const POSITION_CELLS: usize = 4096;

/// Cell-table slots of [`CanaryStorage`].
pub const CELL_SLOTS: usize = 1024;

/// Object-pool entries of [`CanaryStorage`].
pub const POOL_PAIRS: usize = 2048;

/// Bytes of [`CanaryStorage`].
pub const STORAGE_BYTES: usize = CanaryStorage::BYTES;

/// Bytes each particle needs: its position and velocity.
pub const BYTES_PER_PARTICLE: usize = 2 * core::mem::size_of::<Vec3>();

/// Particles the binary steps.
pub const PARTICLES: usize = 1024;

/// Frames the binary steps: enough for the plume (rising at 3 to 5 m/s from 0.3 m) to reach
/// the sphere (its lowest point at 4.5 m) from the ninth frame on, so the run covers the
/// three paths of the paper's scene: every particle tested exactly against the ground plane
/// in the first frame, moved without a test while far from both objects, and tested against
/// the sphere near it, with 712 hits resolved by the smoke's response.
pub const FRAMES: u32 = 16;

/// Time step, seconds (the paper experiment's).
pub const DT: f32 = 0.1;

/// Most hits resolved per particle per step.
pub const MAX_BOUNCES: u32 = 4;

/// Why [`run`] failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// A shape of the scene was rejected.
    Shape(ShapeError),
    /// The grid, settings or storage were rejected.
    Config(ConfigError),
    /// A step was rejected (the particle slices differ in length).
    Step(StepError),
}

impl From<ShapeError> for Error {
    fn from(e: ShapeError) -> Self {
        Error::Shape(e)
    }
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

impl From<StepError> for Error {
    fn from(e: StepError) -> Self {
        Error::Step(e)
    }
}

/// The sphere (centre `(0, 7, 0)`, radius 2.5) and the ground plane `y = 0`, both with the
/// smoke's response (restitution 0.3, friction 0.2).
pub fn scene() -> Result<CanaryScene, Error> {
    let smoke = Response::new(0.3, 0.2)?;
    let sphere = Sphere::new(Vec3::new(0.0, 7.0, 0.0), 2.5)?;
    let ground = HalfSpace::new(Vec3::ZERO, Vec3::Y)?;
    Ok((
        [Collider::new(sphere, smoke)],
        [Collider::new(ground, smoke)],
    ))
}

/// The paper's grid over a 24 m cube around the plume, the whole sphere of directions with
/// +Y (rising smoke) as the base direction, precise conversion.
pub fn grid() -> Result<PaperGrid, Error> {
    let bounds = Aabb::new(Vec3::new(-12.0, -1.0, -12.0), Vec3::new(12.0, 23.0, 12.0));
    Ok(PaperGrid::new(
        bounds,
        DirectionWindow::full(Vec3::Y)?,
        Conversion::Precise,
    )?)
}

/// A small deterministic generator (xorshift32).
struct Xorshift(u32);

impl Xorshift {
    fn next(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }

    /// Uniform in `[-a, a)`.
    fn symmetric(&mut self, a: f32) -> f32 {
        let unit = (self.next() >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
        a * (2.0 * unit - 1.0)
    }
}

/// Fill the particles with a rising plume: on a disc of radius 1.2 m around the origin,
/// heading within 0.35 rad of +Y in both spherical angles, at 3 to 5 m/s.
pub fn emit(position: &mut [Vec3], velocity: &mut [Vec3], seed: u32) {
    let mut rng = Xorshift(seed | 1);
    let Some(frame) = AngleFrame::with_base(Vec3::Y) else {
        return;
    };
    for (p, v) in position.iter_mut().zip(velocity.iter_mut()) {
        let (a, b) = (rng.symmetric(1.0), rng.symmetric(1.0));
        let (a, b) = if a * a + b * b <= 1.0 {
            (a, b)
        } else {
            (a * 0.7, b * 0.7)
        };
        *p = Vec3::new(0.0, 0.3, 0.0) + (frame.y * a + frame.z * b) * 1.2;
        let s = Spherical {
            azimuth: rng.symmetric(0.35),
            elevation: rng.symmetric(0.35),
        };
        let speed = 4.0 + rng.symmetric(1.0);
        *v = frame.from_spherical(s, Conversion::Fast) * speed;
    }
}

/// FNV-1a over 32-bit words.
struct Fnv(u32);

impl Fnv {
    fn word(&mut self, w: u32) {
        for byte in w.to_le_bytes() {
            self.0 = (self.0 ^ u32::from(byte)).wrapping_mul(0x0100_0193);
        }
    }

    fn vec3(&mut self, v: Vec3) {
        self.word(v.x.to_bits());
        self.word(v.y.to_bits());
        self.word(v.z.to_bits());
    }
}

/// Checksum of the particle state and the summed statistics.
#[must_use]
pub fn checksum(position: &[Vec3], velocity: &[Vec3], stats: &StepStats) -> u32 {
    let mut h = Fnv(0x811C_9DC5);
    for (p, v) in position.iter().zip(velocity) {
        h.vec3(*p);
        h.vec3(*v);
    }
    for count in [
        stats.particles,
        stats.culled,
        stats.candidates,
        stats.collisions,
        stats.hits,
    ] {
        h.word(count as u32);
        h.word((count >> 32) as u32);
    }
    h.0
}

/// Emit the plume into the particle arrays, step it `frames` times with the paper's
/// configuration, and return the checksum of the final state. Allocation-free; all memory
/// is the caller's.
pub fn run(
    storage: &mut CanaryStorage,
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    frames: u32,
) -> Result<u32, Error> {
    run_observed(storage.as_storage(), position, velocity, frames, |_| {})
}

/// [`run`] in tables the caller lays out itself (the same capacities as [`CanaryStorage`],
/// or larger, give the same result), calling `observe(f)` once the pipeline is built and the
/// plume emitted (`f = 0`) and after each step (`f` = the frames done, up to `frames`). The
/// callback sees nothing of the state and cannot change the result: it is there to read a
/// clock between phases.
pub fn run_observed(
    storage: Storage<'_>,
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    frames: u32,
    mut observe: impl FnMut(u32),
) -> Result<u32, Error> {
    let scene = scene()?;
    // The grid, as the paper steps it (the core would choose the direct strategy for two
    // objects): the tables and cones are the code the canary is for.
    let settings = Settings::sampled(16, 0.1, MAX_BOUNCES)?.with_strategy(Strategy::Grid);
    let mut pipeline = Pipeline::new(grid()?, &scene, settings, storage)?;
    emit(position, velocity, 1997);
    observe(0);
    let mut total = StepStats::default();
    for frame in 1..=frames {
        let stats = pipeline.step(&mut Particles::new(position, velocity)?, DT)?;
        total.merge(&stats);
        observe(frame);
    }
    Ok(checksum(position, velocity, &total))
}
