//! Golden digests: the same bits on every run, build, thread count and architecture.
//!
//! Each test steps a reference scene for a fixed number of frames and folds the whole
//! particle state (every position and velocity component, as bits) and every counter of every
//! frame's [`StepStats`] into one 64-bit FNV-1a digest. That digest must equal the golden
//! value committed below, and the same scene stepped by the parallel drivers with 1, 2, 3
//! and 8 threads must give the same digest:
//!
//! - the core's split API ([`Pipeline::step_slice`] per chunk on a rayon pool, then the
//!   missing cells inserted in chunk order and their particles stepped with
//!   [`OnMiss::Exact`]), the recipe the core documents for parallel drivers;
//! - the std adapter's [`ParallelStepper`] (bits and counters; on the mixed scene its bits
//!   only, see [`ADAPTER_COUNTER_GAP`]).
//!
//! The goldens are the contract written in `docs/determinism.md`: they hold in debug and
//! release builds and on x86_64 and aarch64 (CI runs this target under `qemu-aarch64`).
//! Everything the scenes are built from is deterministic: seeded generators, and only
//! `+ - * /`, `sqrt` and the `libm` crate for the math (no `std` transcendental functions,
//! which come from the platform's C library).
//!
//! # When a golden moves
//! A change that moves a golden changes the bits users replay, and its commit must say why.
//! To regenerate, run
//!
//! ```text
//! PENTAGRID_PRINT_GOLDENS=1 cargo test --release --test determinism -- --nocapture
//! ```
//!
//! which prints every digest as a line of Rust to paste over the constants below (the tests
//! keep failing until they are pasted); then check that `cargo test --test determinism` (debug)
//! passes with the same values.

use glam::{Quat, Vec3};
use pentagrid::scene::Scene;
use pentagrid::shape::{Cuboid, HalfSpace, Obb, Sphere};
use pentagrid::{
    reference, Aabb, Collider, Conversion, Culling, DirectionWindow, Grid, HeapStorage, OnMiss,
    Particles, Pipeline, Response, Settings, StepStats, Strategy,
};
use pentagrid_scenarios::scenario::{paper, Plume, Rng};
use pentagrid_std::parallel::ParallelStepper;
use rayon::prelude::*;

// The goldens. See the module docs before changing one.

/// The paper scene, sampled culling (16 rays, error factor 0.1), `Conversion::Precise`.
const PAPER_SAMPLED_PRECISE: u64 = 0x0AAC2F2CF3375049;
/// The paper scene, sampled culling (16 rays, error factor 0.1), `Conversion::Fast`.
const PAPER_SAMPLED_FAST: u64 = 0xFAAB866258415BF0;
/// The paper scene, conservative culling, `Conversion::Precise`.
const PAPER_CONSERVATIVE_PRECISE: u64 = 0x75D5FA29C3A929C6;
/// The paper scene, conservative culling, `Conversion::Fast`.
const PAPER_CONSERVATIVE_FAST: u64 = 0xA953FCAA4A1A4B38;
/// The paper scene, the direct strategy (no grid; the culling mode is not used).
const PAPER_DIRECT: u64 = 0x0CD96FD9096DF687;
/// The mixed scene with small tables, `Conversion::Precise`.
const MIXED_PRECISE: u64 = 0x5AE2B4B5F7860075;
/// The mixed scene with small tables, `Conversion::Fast`.
const MIXED_FAST: u64 = 0x7021925EB9733F4A;
/// The mixed scene with small tables and no 5-D cells, `Conversion::Fast`.
const MIXED_LISTS: u64 = 0x761F833B26B42D11;
/// The mixed scene stepped by brute force (`reference::step`; no grid, so no conversion).
const MIXED_REFERENCE: u64 = 0xA9D5CBBF2F4A1168;

/// Frames of the paper scene: 5,000 particles emitted per frame, 100,000 at the end.
const PAPER_FRAMES: usize = 20;
/// Frames of the mixed scene.
const MIXED_FRAMES: usize = 30;
/// Time step of the mixed scene.
const MIXED_DT: f32 = 1.0 / 30.0;

/// Thread counts of the parallel drivers, each with its own chunk size (results must not
/// depend on either).
const THREADS: [(usize, usize); 4] = [(1, 4096), (2, 1000), (3, 333), (8, 97)];

/// 64-bit FNV-1a.
struct Digest(u64);

impl Digest {
    fn new() -> Digest {
        Digest(0xCBF2_9CE4_8422_2325)
    }

    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01B3);
        }
    }

    fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }

    fn vec3(&mut self, v: Vec3) {
        for c in v.to_array() {
            self.bytes(&c.to_bits().to_le_bytes());
        }
    }

    /// Every counter. Destructured so that a new counter fails to compile here until it is
    /// hashed too.
    fn stats(&mut self, s: &StepStats) {
        let StepStats {
            particles,
            invalid,
            far,
            nearest_only,
            plane_culled,
            culled,
            candidates,
            out_of_bounds,
            out_of_window,
            over_capacity,
            occupied_cells,
            new_cells,
            pool_overflows,
            object_tests,
            collisions,
            hits,
            killed,
            stuck,
            cells_evicted,
            cells_held,
            pool_held,
            screened,
            exhaustive,
            trigger_hits,
            carried,
        } = *s;
        // The golden runs carry no free balls (tests/clearance.rs checks that balls leave
        // the bits alone); hashing a zero would move every golden.
        assert_eq!(carried, 0, "a golden run carried free balls");
        for x in [
            particles,
            invalid,
            far,
            nearest_only,
            plane_culled,
            culled,
            candidates,
            out_of_bounds,
            out_of_window,
            over_capacity,
            occupied_cells,
            new_cells,
            pool_overflows,
            object_tests,
            collisions,
            hits,
            killed,
            stuck,
            cells_evicted,
            cells_held,
            pool_held,
        ] {
            self.u64(x);
        }
        // Counters added later go in only when they count something, so that the goldens of
        // runs that never use them stay comparable across the addition.
        for (tag, x) in [(1u8, screened), (2, exhaustive), (3, trigger_hits)] {
            if x != 0 {
                self.bytes(&[tag]);
                self.u64(x);
            }
        }
    }

    /// The particle count, then every particle's position and velocity, in order.
    fn particles(&mut self, position: &[Vec3], velocity: &[Vec3]) {
        self.u64(position.len() as u64);
        for (p, v) in position.iter().zip(velocity) {
            self.vec3(*p);
            self.vec3(*v);
        }
    }
}

/// Who steps the particles.
#[derive(Debug, Clone, Copy)]
enum Driver {
    /// `Pipeline::step`, the definition of the bits.
    Single,
    /// The core's split API on a rayon pool of `threads`, `chunk` particles per work unit.
    Split { threads: usize, chunk: usize },
    /// The std adapter's `ParallelStepper`.
    Adapter { threads: usize, chunk: usize },
}

/// Every parallel driver at every thread count.
fn parallel_drivers() -> impl Iterator<Item = Driver> {
    THREADS.into_iter().flat_map(|(threads, chunk)| {
        [
            Driver::Split { threads, chunk },
            Driver::Adapter { threads, chunk },
        ]
    })
}

fn thread_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// What makes and changes the particles between steps (never depends on the driver).
trait Emitter {
    /// Called before each step.
    fn advance(&mut self, position: &mut Vec<Vec3>, velocity: &mut Vec<Vec3>);
}

impl Emitter for Plume {
    /// The paper experiment's frame: perturb the directions, then emit.
    fn advance(&mut self, position: &mut Vec<Vec3>, velocity: &mut Vec<Vec3>) {
        self.perturb(velocity);
        self.emit(position, velocity);
    }
}

/// One step with the core's split API: the chunks' [`Pipeline::step_slice`] runs in
/// parallel against the table as it was at the start of the step, reporting the particles
/// whose cell has no entry; then, in chunk order (hence particle order), each reported cell
/// is inserted and its particle stepped with [`OnMiss::Exact`]. This inserts cells in the
/// order [`Pipeline::step`] does, so it gives its bits and counters.
fn split_step<
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    dt: f32,
    chunk: usize,
) -> StepStats
where
    S: Scene + Sync,
{
    let frame = pipeline.begin_frame(dt).expect("valid dt");
    let mut all = Particles::new(position, velocity).expect("equal lengths");
    let parts: Vec<(Vec<(usize, u32)>, StepStats)> = {
        let pipe = &*pipeline;
        let mut runs = Vec::new();
        let mut rest = all.range_mut(0, usize::MAX);
        while !rest.is_empty() {
            let (head, tail) = rest.split(chunk);
            runs.push(head);
            rest = tail;
        }
        runs.par_iter_mut()
            .map(|run| {
                let mut missing = Vec::new();
                let mut stats = StepStats::default();
                pipe.step_slice(
                    &frame,
                    run,
                    &(),
                    &mut stats,
                    |i, key| missing.push((i, key)),
                    &mut pentagrid::NoEvents,
                );
                (missing, stats)
            })
            .collect()
    };
    let mut total = StepStats::default();
    for (k, (missing, stats)) in parts.iter().enumerate() {
        total.merge(stats);
        for &(i, key) in missing {
            pipeline.insert_cell(key, &mut total);
            let j = k * chunk + i;
            let outcome = pipeline.step_one(
                &frame,
                &mut all,
                j,
                OnMiss::Exact,
                &mut total,
                &mut pentagrid::NoEvents,
            );
            assert_eq!(outcome, pentagrid::Outcome::Done);
        }
    }
    pipeline.end_frame(&frame, &mut total);
    total
}

/// What a run is checked by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Digests {
    /// The final particles' bits, and the grid cells they fall in.
    state: u64,
    /// Every frame's counters.
    counters: u64,
}

impl Digests {
    /// The one value committed as the golden.
    fn golden(&self) -> u64 {
        let mut d = Digest::new();
        d.u64(self.state);
        d.u64(self.counters);
        d.0
    }
}

/// Step a scene for `frames` frames with `driver` from a fresh pipeline and return the
/// digests of the final particles and of every frame's counters.
#[allow(clippy::too_many_arguments)]
fn run<S, E, const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    grid: Grid<NX, NY, NZ, NU, NV>,
    scene: S,
    settings: Settings,
    (cells, pool): (usize, usize),
    mut emitter: E,
    frames: usize,
    dt: f32,
    driver: Driver,
) -> Digests
where
    S: Scene + Sync + Send,
    E: Emitter,
{
    let mut tables = HeapStorage::new(Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS, cells, pool);
    let mut pipeline =
        Pipeline::new(grid, scene, settings, tables.as_storage()).expect("valid pipeline");
    let threads = match driver {
        Driver::Single => None,
        Driver::Split { threads, .. } | Driver::Adapter { threads, .. } => {
            Some(thread_pool(threads))
        }
    };
    let mut stepper = match driver {
        Driver::Adapter { chunk, .. } => ParallelStepper::with_chunk_size(chunk),
        _ => ParallelStepper::new(),
    };
    let (mut position, mut velocity) = (Vec::new(), Vec::new());
    let mut counters = Digest::new();
    for _ in 0..frames {
        emitter.advance(&mut position, &mut velocity);
        let stats = match (driver, &threads) {
            (Driver::Split { chunk, .. }, Some(pool)) => {
                pool.install(|| split_step(&mut pipeline, &mut position, &mut velocity, dt, chunk))
            }
            (Driver::Adapter { .. }, Some(pool)) => pool.install(|| {
                let mut particles =
                    Particles::new(&mut position, &mut velocity).expect("same lengths");
                stepper
                    .step(&mut pipeline, &mut particles, dt)
                    .expect("valid step")
                    .stats
            }),
            _ => {
                let mut particles =
                    Particles::new(&mut position, &mut velocity).expect("same lengths");
                pipeline.step(&mut particles, dt).expect("valid step")
            }
        };
        assert_eq!(stats.particles, position.len() as u64, "{driver:?}");
        assert_eq!(stats.accounted(), stats.particles, "{driver:?}");
        counters.stats(&stats);
    }
    let mut state = Digest::new();
    state.particles(&position, &velocity);
    // The grid's view of the final particles: the angles of their directions (the conversion
    // under test, bit for bit) and their cells. Part of the contract even where they do not
    // change a particle's path.
    let grid = pipeline.grid();
    for (p, v) in position.iter().zip(&velocity) {
        if v.is_finite() {
            let a = grid.angles(*v);
            state.bytes(&a.azimuth.to_bits().to_le_bytes());
            state.bytes(&a.elevation.to_bits().to_le_bytes());
        }
        state.u64(u64::from(grid.position_cell(*p).unwrap_or(u32::MAX)));
        state.u64(u64::from(grid.direction_cell(*v).unwrap_or(u32::MAX)));
    }
    Digests {
        state: state.0,
        counters: counters.0,
    }
}

/// How much of the std adapter's result is compared with `Pipeline::step`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AdapterCheck {
    /// Bits and counters.
    Full,
    /// Bits only: see [`ADAPTER_COUNTER_GAP`].
    BitsOnly,
}

/// Regression guard: a particle at rest (`v == 0`) in a position cell that touches an object,
/// with a second object out of reach, was counted in `nearest_only` by `Pipeline::step` but in
/// `far` by `Pipeline::classify` / `step_one` (which the std adapter uses); the two now check
/// the nearest-object shortcut first, so counters are compared in full everywhere.
const ADAPTER_COUNTER_GAP: AdapterCheck = AdapterCheck::Full;

/// Compare `digest(Single)` with the golden, and every parallel driver with it; print the
/// golden when regenerating.
fn check(
    name: &str,
    golden: u64,
    adapter: AdapterCheck,
    digest: impl Fn(Driver) -> Digests,
) -> Digests {
    let single = digest(Driver::Single);
    if std::env::var_os("PENTAGRID_PRINT_GOLDENS").is_some() {
        println!("const {name}: u64 = {:#018X};", single.golden());
        // The particles' digest alone: a change of counters only leaves it unchanged.
        println!("// state digest of {name}: {:#018X}", single.state);
    }
    let mut failures = Vec::new();
    if single.golden() != golden {
        failures.push(format!(
            "Pipeline::step gives {:#018X}, the golden is {golden:#018X}",
            single.golden()
        ));
    }
    for driver in parallel_drivers() {
        let d = digest(driver);
        let bits_only =
            matches!(driver, Driver::Adapter { .. }) && adapter == AdapterCheck::BitsOnly;
        if d.state != single.state || (!bits_only && d.counters != single.counters) {
            failures.push(format!(
                "{driver:?} gives {d:X?}, Pipeline::step {single:X?}"
            ));
        }
    }
    assert!(failures.is_empty(), "{name}:\n  {}", failures.join("\n  "));
    single
}

// (a), (b): the paper scene.

fn paper_scene(
    name: &str,
    golden: u64,
    culling: Culling,
    conversion: Conversion,
    strategy: Strategy,
) -> Digests {
    let scene = paper::scene();
    // The paper's method: every particle within reach of an object goes through its 5-D
    // cell (with the nearest-object shortcut, almost none does in this two-object scene).
    let settings = Settings::new(culling, 4)
        .expect("valid settings")
        .with_nearest_shortcut(false)
        .with_cells(true)
        .with_strategy(strategy);
    // The paper's storage (`PaperStorage`'s capacities).
    let tables = (16_384, 32_768);
    check(name, golden, AdapterCheck::Full, |driver| {
        let grid = paper::grid(conversion);
        // The plume perturbs directions in spherical angles with the conversion under test.
        let plume = Plume {
            conversion,
            ..paper::plume()
        };
        run(
            grid,
            scene,
            settings,
            tables,
            plume,
            PAPER_FRAMES,
            paper::DT,
            driver,
        )
    })
}

const SAMPLED: Culling = Culling::Sampled {
    rays: 16,
    error_factor: 0.1,
};

#[test]
fn paper_sampled_precise() {
    paper_scene(
        "PAPER_SAMPLED_PRECISE",
        PAPER_SAMPLED_PRECISE,
        SAMPLED,
        Conversion::Precise,
        Strategy::Grid,
    );
}

#[test]
fn paper_sampled_fast() {
    paper_scene(
        "PAPER_SAMPLED_FAST",
        PAPER_SAMPLED_FAST,
        SAMPLED,
        Conversion::Fast,
        Strategy::Grid,
    );
}

#[test]
fn paper_conservative_precise() {
    let (name, golden) = ("PAPER_CONSERVATIVE_PRECISE", PAPER_CONSERVATIVE_PRECISE);
    paper_scene(
        name,
        golden,
        Culling::Conservative,
        Conversion::Precise,
        Strategy::Grid,
    );
}

#[test]
fn paper_conservative_fast() {
    let (name, golden) = ("PAPER_CONSERVATIVE_FAST", PAPER_CONSERVATIVE_FAST);
    paper_scene(
        name,
        golden,
        Culling::Conservative,
        Conversion::Fast,
        Strategy::Grid,
    );
}

/// The direct strategy on the paper scene, with the sampled settings (which it does not
/// use): its own golden (its counters differ), and the particles' digest of the
/// conservative grid (both have the reference's bits).
#[test]
fn paper_direct() {
    let direct = paper_scene(
        "PAPER_DIRECT",
        PAPER_DIRECT,
        SAMPLED,
        Conversion::Fast,
        Strategy::Direct,
    );
    let grid = paper_scene(
        "PAPER_CONSERVATIVE_FAST",
        PAPER_CONSERVATIVE_FAST,
        Culling::Conservative,
        Conversion::Fast,
        Strategy::Grid,
    );
    assert_eq!(direct.state, grid.state);
}

// (c): a mixed scene.

/// The mixed scene's objects, by kind; object indices run through spheres, boxes, oriented
/// boxes, then planes.
struct Mixed {
    spheres: Vec<Collider<Sphere>>,
    cuboids: Vec<Collider<Cuboid>>,
    obbs: Vec<Collider<Obb>>,
    planes: Vec<Collider<HalfSpace>>,
}

type MixedRef<'a> = (
    &'a [Collider<Sphere>],
    &'a [Collider<Cuboid>],
    &'a [Collider<Obb>],
    &'a [Collider<HalfSpace>],
);

/// The mixed scene's grid bounds.
fn mixed_bounds() -> Aabb {
    Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0))
}

/// A uniformly random unit vector, by rejection (basic arithmetic and `sqrt` only).
fn unit(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
        let l2 = v.length_squared();
        if l2 > 1.0e-2 && l2 <= 1.0 {
            return v / v.length();
        }
    }
}

fn point(rng: &mut Rng, half: f32) -> Vec3 {
    Vec3::new(
        rng.symmetric(half),
        rng.symmetric(half),
        rng.symmetric(half),
    )
}

fn response(rng: &mut Rng) -> Response {
    Response::new(rng.range(0.1, 0.9), rng.range(0.0, 0.4)).expect("valid response")
}

impl Mixed {
    /// Spheres, axis-aligned and oriented boxes inside the bounds, a ground, a ceiling and
    /// two tilted walls.
    fn new(seed: u64) -> Mixed {
        let mut rng = Rng::new(seed);
        let spheres = (0..6)
            .map(|_| {
                let s =
                    Sphere::new(point(&mut rng, 7.0), rng.range(0.4, 2.0)).expect("valid sphere");
                Collider::new(s, response(&mut rng))
            })
            .collect();
        let cuboids = (0..4)
            .map(|i| {
                let mut h = Vec3::new(
                    rng.range(0.2, 1.5),
                    rng.range(0.2, 1.5),
                    rng.range(0.2, 1.5),
                );
                if i == 0 {
                    h.y = 0.02; // a thin slab
                }
                let c = Cuboid::new(point(&mut rng, 7.0), h).expect("valid box");
                Collider::new(c, response(&mut rng))
            })
            .collect();
        let obbs = (0..4)
            .map(|_| {
                let h = Vec3::new(
                    rng.range(0.1, 1.5),
                    rng.range(0.1, 1.5),
                    rng.range(0.1, 1.5),
                );
                // Angles through libm (glam's `libm` feature), never the platform's.
                let q = Quat::from_axis_angle(unit(&mut rng), rng.range(0.0, 3.0));
                let o = Obb::oriented(point(&mut rng, 7.0), h, q).expect("valid oriented box");
                Collider::new(o, response(&mut rng))
            })
            .collect();
        let walls = [
            (Vec3::new(0.0, -9.0, 0.0), Vec3::Y),
            (Vec3::new(0.0, 9.5, 0.0), Vec3::NEG_Y),
            (Vec3::new(-9.0, 0.0, 0.0), Vec3::new(1.0, 0.2, 0.1)),
            (Vec3::new(0.0, 0.0, 9.0), Vec3::new(0.1, 0.3, -1.0)),
        ];
        let planes = walls
            .iter()
            .map(|&(p, n)| {
                Collider::new(
                    HalfSpace::new(p, n).expect("valid plane"),
                    response(&mut rng),
                )
            })
            .collect();
        Mixed {
            spheres,
            cuboids,
            obbs,
            planes,
        }
    }

    fn scene(&self) -> MixedRef<'_> {
        (&self.spheres, &self.cuboids, &self.obbs, &self.planes)
    }
}

/// Random particles in and around the bounds (about a fifth outside), gravity, and every
/// kind of bad particle: NaN and infinite components, at rest, denormal, huge, signed zeros,
/// on the boundary.
struct Spray {
    rng: Rng,
    frame: usize,
}

impl Spray {
    fn new(seed: u64) -> Spray {
        Spray {
            rng: Rng::new(seed),
            frame: 0,
        }
    }

    fn particle(&mut self, k: usize) -> (Vec3, Vec3) {
        let p = point(&mut self.rng, 10.8);
        let v = unit(&mut self.rng) * self.rng.range(0.5, 25.0);
        if !k.is_multiple_of(53) {
            return (p, v);
        }
        let nan = f32::NAN;
        let inf = f32::INFINITY;
        match (k / 53) % 10 {
            0 => (Vec3::new(p.x, nan, p.z), v),
            1 => (p, Vec3::new(nan, v.y, v.z)),
            2 => (p, Vec3::new(v.x, v.y, -inf)),
            3 => (Vec3::new(inf, p.y, p.z), v),
            4 => (p, Vec3::ZERO),
            5 => (p, Vec3::splat(1.0e-40)),
            6 => (Vec3::new(1.0e30, -3.0e29, 2.0), v),
            7 => (Vec3::new(-0.0, p.y, -0.0), Vec3::new(-0.0, v.y, 0.0)),
            8 => (Vec3::new(10.0, p.y, -10.0), v),
            _ => (p, v * 1.0e4),
        }
    }
}

impl Emitter for Spray {
    /// Gravity on every particle, then new particles: 4,000 at first, 400 a frame after.
    fn advance(&mut self, position: &mut Vec<Vec3>, velocity: &mut Vec<Vec3>) {
        for v in velocity.iter_mut() {
            v.y -= 9.81 * MIXED_DT;
        }
        let n = if self.frame == 0 { 4000 } else { 400 };
        for k in 0..n {
            let (p, v) = self.particle(k);
            position.push(p);
            velocity.push(v);
        }
        self.frame += 1;
    }
}

/// Seeds of the mixed scene's objects and particles.
const MIXED_SEEDS: (u64, u64) = (7, 11);

fn mixed_scene(
    name: &str,
    golden: u64,
    conversion: Conversion,
    adapter: AdapterCheck,
    cells: bool,
) {
    let mixed = Mixed::new(MIXED_SEEDS.0);
    let window =
        DirectionWindow::around(Vec3::new(0.3, -1.0, 0.2), 2.6, 1.3).expect("valid window");
    // Conservative culling: every shape's cone bound. Tables small enough to fill up, so
    // that cells are refused and lists overflow the pool: the insertion order matters.
    let settings = Settings::conservative(3)
        .expect("valid settings")
        .with_cells(cells)
        .with_strategy(Strategy::Grid);
    let tables = (1024, 2048);
    check(name, golden, adapter, |driver| {
        let grid =
            Grid::<12, 12, 12, 16, 8>::new(mixed_bounds(), window, conversion).expect("valid grid");
        let spray = Spray::new(MIXED_SEEDS.1);
        run(
            grid,
            mixed.scene(),
            settings,
            tables,
            spray,
            MIXED_FRAMES,
            MIXED_DT,
            driver,
        )
    });
}

#[test]
fn mixed_precise() {
    mixed_scene(
        "MIXED_PRECISE",
        MIXED_PRECISE,
        Conversion::Precise,
        ADAPTER_COUNTER_GAP,
        true,
    );
}

#[test]
fn mixed_fast() {
    mixed_scene(
        "MIXED_FAST",
        MIXED_FAST,
        Conversion::Fast,
        ADAPTER_COUNTER_GAP,
        true,
    );
}

/// The mixed scene without the 5-D cells (the default in conservative mode: position-cell
/// lists in the cell table), `Conversion::Fast`.
#[test]
fn mixed_lists() {
    mixed_scene(
        "MIXED_LISTS",
        MIXED_LISTS,
        Conversion::Fast,
        AdapterCheck::Full,
        false,
    );
}

/// The std adapter's counters on the mixed scene (see [`ADAPTER_COUNTER_GAP`]).
#[test]
fn mixed_adapter_counters() {
    mixed_scene(
        "MIXED_PRECISE",
        MIXED_PRECISE,
        Conversion::Precise,
        AdapterCheck::Full,
        true,
    );
    mixed_scene(
        "MIXED_FAST",
        MIXED_FAST,
        Conversion::Fast,
        AdapterCheck::Full,
        true,
    );
}

/// The brute-force path on the mixed scene, alone and on 1, 2, 3 and 8 threads through
/// the std adapter's `reference_step`.
#[test]
fn mixed_reference() {
    let mixed = Mixed::new(MIXED_SEEDS.0);
    let scene = mixed.scene();
    let digest = |threads: Option<usize>| {
        let pool = threads.map(thread_pool);
        let mut spray = Spray::new(MIXED_SEEDS.1);
        let (mut position, mut velocity) = (Vec::new(), Vec::new());
        let mut digest = Digest::new();
        for _ in 0..MIXED_FRAMES {
            spray.advance(&mut position, &mut velocity);
            let mut particles = Particles::new(&mut position, &mut velocity).expect("same lengths");
            let stats = match &pool {
                None => reference::step(
                    &scene,
                    &mut particles,
                    MIXED_DT,
                    &Settings::default().with_max_bounces(3),
                ),
                Some(pool) => pool.install(|| {
                    pentagrid_std::parallel::reference_step(
                        &scene,
                        &mut particles,
                        MIXED_DT,
                        &Settings::default().with_max_bounces(3),
                    )
                }),
            }
            .expect("valid step");
            assert_eq!(stats.accounted(), stats.particles);
            digest.stats(&stats);
        }
        digest.particles(&position, &velocity);
        digest.0
    };
    let single = digest(None);
    if std::env::var_os("PENTAGRID_PRINT_GOLDENS").is_some() {
        println!("const MIXED_REFERENCE: u64 = {single:#018X};");
    }
    let mut failures = Vec::new();
    if single != MIXED_REFERENCE {
        failures.push(format!(
            "reference::step gives {single:#018X}, the golden is {MIXED_REFERENCE:#018X}"
        ));
    }
    for (threads, _) in THREADS {
        let d = digest(Some(threads));
        if d != single {
            failures.push(format!(
                "{threads} threads give {d:#018X}, reference::step {single:#018X}"
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "MIXED_REFERENCE:\n  {}",
        failures.join("\n  ")
    );
}

// ---------------------------------------------------------------------------------------
// Particle–particle collisions

/// A pile of 3,000 balls dropped into an inverted box, 40 frames of `pairs::step` (push-outs
/// as velocities, 4 corrections) then the direct scene step; every frame's pair counters and
/// the final particles. The same digest with 4³ buckets, with overflow, and through
/// `pentagrid_std::pairs` on 1, 2, 3 and 8 threads.
const PAIRS_PILE: u64 = 0xF27F8DD84A1B2F34;

#[test]
fn pairs_pile() {
    use pentagrid::pairs::{self, HeapPairStorage, PairSettings};
    use pentagrid::shape::Inverted;
    use pentagrid::{direct, Gravity, NoEvents};
    let dt = 1.0 / 60.0;
    let tank = [Collider::new(
        Inverted::new(Cuboid::from_corners(Vec3::ZERO, Vec3::new(1.5, 3.0, 1.5)).unwrap()),
        Response::new(0.3, 0.3).unwrap(),
    )];
    let settings = PairSettings::new(0.4, 0.3)
        .unwrap()
        .with_iterations(4)
        .with_push_velocity(dt)
        .unwrap();
    // The same bits whatever the cell lists' size (the pair sums are order-free): roomy,
    // 4³ buckets, and lists 100 particles short (those overflow).
    let digest = |buckets: usize, listed: usize, threads: usize| {
        let mut rng = Rng::new(1515);
        let mut position: Vec<Vec3> = (0..3000)
            .map(|_| {
                Vec3::new(
                    rng.range(0.1, 1.4),
                    rng.range(0.1, 2.9),
                    rng.range(0.1, 1.4),
                )
            })
            .collect();
        let mut velocity: Vec<Vec3> = (0..3000).map(|_| unit(&mut rng)).collect();
        let mut storage = HeapPairStorage::with_capacity(buckets, listed, 3000);
        let mut digest = Digest::new();
        for _ in 0..40 {
            let mut parts = Particles::new(&mut position, &mut velocity)
                .unwrap()
                .with_radius(0.04)
                .unwrap();
            let s = if threads == 0 {
                pairs::step(&mut parts, &settings, &mut storage.as_storage()).unwrap()
            } else {
                let mut runner = pentagrid_std::pairs::ParallelPairs::new(threads * 3);
                thread_pool(threads).install(|| {
                    pentagrid_std::pairs::step(
                        &mut parts,
                        &settings,
                        &mut storage.as_storage(),
                        &mut runner,
                    )
                    .unwrap()
                })
            };
            assert_eq!(s.accounted(), s.particles);
            for x in [s.particles, s.skipped, s.contacts, s.contacts_after] {
                digest.u64(x);
            }
            digest.u64(u64::from(s.corrections));
            digest.u64(u64::from(s.max_overlap.to_bits()));
            let g = Gravity(Vec3::new(0.0, -9.81, 0.0));
            direct::step_with(
                &tank,
                &mut parts,
                dt,
                &Settings::default(),
                &g,
                &mut NoEvents,
            )
            .unwrap();
        }
        digest.particles(&position, &velocity);
        digest.0
    };
    let single = digest(4096, 3000, 0);
    if std::env::var_os("PENTAGRID_PRINT_GOLDENS").is_some() {
        println!("const PAIRS_PILE: u64 = {single:#018X};");
    }
    assert_eq!(single, PAIRS_PILE, "PAIRS_PILE: {single:#018X}");
    assert_eq!(digest(64, 3000, 0), single, "4³ buckets");
    assert_eq!(digest(4096, 2900, 0), single, "overflow");
    for (threads, _) in THREADS {
        assert_eq!(digest(4096, 3000, threads), single, "{threads} threads");
    }
}
