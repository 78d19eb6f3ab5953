//! The core path allocates nothing.
//!
//! This test binary replaces the global allocator with [`Counting`], which forwards every
//! call to [`System`] and counts allocations (`alloc`, `alloc_zeroed` and `realloc`): per
//! thread, for the core's single-threaded paths, and in total, for the std adapter's
//! parallel step whose work runs on rayon's threads. The core tests assert zero
//! allocations over 100 steps with pre-allocated particles and storage; the adapter's
//! allocations per step are measured and printed (`-- --nocapture`), not asserted.
//!
//! The tests take [`SERIAL`] so that the process-wide count of one is not polluted by
//! another running at the same time.

use glam::Vec3;
use pentagrid::{
    reference, Conversion, EventBuffer, HeapStorage, HitEvent, OnMiss, PaperStorage, Particles,
    Pipeline, Settings, StepStats, Strategy,
};
use pentagrid_scenarios::scenario::paper;
use pentagrid_std::parallel::{reference_step, ParallelStepper};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The system allocator, counting allocations.
struct Counting;

/// Allocations by every thread since the start.
static TOTAL: AtomicUsize = AtomicUsize::new(0);
/// Bytes requested by those allocations.
static TOTAL_BYTES: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Allocations by this thread since it started. A `const` thread-local of a `Cell` has no
    /// destructor and needs no lazy initialisation, so reading it never allocates.
    static MINE: Cell<usize> = const { Cell::new(0) };
}

impl Counting {
    #[inline]
    fn count(size: usize) {
        TOTAL.fetch_add(1, Ordering::Relaxed);
        TOTAL_BYTES.fetch_add(size, Ordering::Relaxed);
        // `try_with`: the slot may already be gone while a thread shuts down.
        let _ = MINE.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: every method forwards its arguments unchanged to `System`, which implements
// `GlobalAlloc` soundly, and returns its result unchanged; so each method meets the
// trait's contract exactly as `System` does. The counting before the call touches only an
// atomic and a `const` thread-local `Cell`: it neither allocates (which would recurse)
// nor unwinds.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Counting::count(layout.size());
        // SAFETY: forwarded with the caller's guarantees (`layout` has a non-zero size).
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Counting::count(layout.size());
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Counting::count(new_size);
        // SAFETY: forwarded with the caller's guarantees (`ptr` was allocated by this
        // allocator, hence by `System`, with `layout`; `new_size` is valid for it).
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded with the caller's guarantees (`ptr` came from `System`).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Held by every test: one at a time, so the process-wide count is one test's.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Allocations made by this thread while running `f`.
fn allocations_here<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = MINE.with(Cell::get);
    let r = f();
    (MINE.with(Cell::get) - before, r)
}

/// Allocations (and bytes) made by any thread while running `f`.
fn allocations_anywhere<R>(f: impl FnOnce() -> R) -> (usize, usize, R) {
    let (n, b) = (
        TOTAL.load(Ordering::SeqCst),
        TOTAL_BYTES.load(Ordering::SeqCst),
    );
    let r = f();
    (
        TOTAL.load(Ordering::SeqCst) - n,
        TOTAL_BYTES.load(Ordering::SeqCst) - b,
        r,
    )
}

const STEPS: usize = 100;
/// Steps of the adapter's measurement once every particle is emitted.
const STEADY: usize = 20;
/// Particles emitted per step: the vectors hold all `STEPS * PER_STEP` from the start, and
/// step `k` runs on the first `(k + 1) * PER_STEP`, so the population grows as in the paper
/// experiment without a vector ever growing.
const PER_STEP: usize = 1000;

/// Every particle the run will use, emitted up front by the paper's plume.
fn particles() -> (Vec<Vec3>, Vec<Vec3>) {
    let mut plume = paper::plume();
    plume.per_frame = STEPS * PER_STEP;
    let (mut p, mut v) = (
        Vec::with_capacity(STEPS * PER_STEP),
        Vec::with_capacity(STEPS * PER_STEP),
    );
    plume.emit(&mut p, &mut v);
    (p, v)
}

/// Heap storage sized like `PaperStorage`, allocated before anything is counted.
fn paper_tables() -> HeapStorage {
    HeapStorage::new(4096, 16_384, 32_768)
}

/// `Pipeline::new` and 100 `Pipeline::step`s on the paper scene, in each culling mode and
/// conversion, with `FixedStorage` (`PaperStorage`) and with caller slices.
#[test]
fn core_step_allocates_nothing() {
    let _serial = serial();
    let scene = paper::scene();
    let sampled = Settings::sampled(16, 0.1, 4)
        .expect("valid settings")
        .with_strategy(Strategy::Grid);
    let conservative = Settings::conservative(4)
        .expect("valid settings")
        .with_strategy(Strategy::Grid);
    let configs = [
        (sampled.with_nearest_shortcut(false), Conversion::Precise),
        (sampled, Conversion::Fast),
        (conservative, Conversion::Precise),
        (conservative.with_nearest_shortcut(false), Conversion::Fast),
        // What `Pipeline::new` chooses for the paper's scene: the direct strategy.
        (Settings::default(), Conversion::Fast),
    ];
    for (k, (settings, conversion)) in configs.into_iter().enumerate() {
        let (mut pos, mut vel) = particles();
        let mut fixed = Box::new(PaperStorage::new());
        let mut tables = paper_tables();
        let storage = if k % 2 == 0 {
            fixed.as_storage()
        } else {
            tables.as_storage()
        };
        let grid = paper::grid(conversion);
        let (n, pipeline) = allocations_here(|| Pipeline::new(grid, &scene, settings, storage));
        assert_eq!(
            n, 0,
            "Pipeline::new allocated ({settings:?}, {conversion:?})"
        );
        let mut pipeline = pipeline.expect("valid pipeline");
        let mut total = StepStats::default();
        let (n, ()) = allocations_here(|| {
            for step in 0..STEPS {
                let len = (step + 1) * PER_STEP;
                let mut particles =
                    Particles::new(&mut pos[..len], &mut vel[..len]).expect("same lengths");
                let s = pipeline
                    .step(&mut particles, paper::DT)
                    .expect("valid step");
                total.merge(&s);
            }
        });
        assert_eq!(
            n, 0,
            "{STEPS} steps allocated {n} times ({settings:?}, {conversion:?})"
        );
        // The run went through every kind of work, so the zero covers it.
        if pipeline.strategy() == Strategy::Direct {
            assert!(
                total.screened > 0 && total.exhaustive > 0 && total.collisions > 0,
                "{total:?}"
            );
            continue;
        }
        assert!(
            total.far > 0 && total.out_of_bounds > 0 && total.collisions > 0,
            "{total:?}"
        );
        if settings.nearest_shortcut() {
            assert!(total.nearest_only > 0, "{total:?}");
        } else {
            assert!(
                total.new_cells > 0 && total.culled > 0 && total.candidates > 0,
                "{total:?}"
            );
        }
    }
}

/// The rest of the core's step API: hit events into a fixed buffer, the split API a
/// parallel driver uses, `clear_cells`, and `reference::step`.
#[test]
fn core_apis_allocate_nothing() {
    let _serial = serial();
    let scene = paper::scene();
    let settings = Settings::sampled(16, 0.1, 4)
        .expect("valid settings")
        .with_nearest_shortcut(false)
        .with_strategy(Strategy::Grid);
    let mut storage = Box::new(PaperStorage::new());
    let mut pipeline = Pipeline::new(
        paper::grid(Conversion::Precise),
        &scene,
        settings,
        storage.as_storage(),
    )
    .expect("valid pipeline");
    let mut slots = vec![HitEvent::default(); 4096];
    let (mut pos, mut vel) = particles();
    let (mut ref_pos, mut ref_vel) = (pos.clone(), vel.clone());
    let mut missing = [(0usize, 0u32); 256];

    let (n, events) = allocations_here(|| {
        let mut events = EventBuffer::new(&mut slots);
        let mut hits = 0;
        for step in 0..STEPS {
            let len = (step + 1) * PER_STEP;
            let (p, v) = (&mut pos[..len], &mut vel[..len]);
            if step % 2 == 0 {
                events.clear();
                let mut particles = Particles::new(p, v).expect("same lengths");
                pipeline
                    .step_with(&mut particles, paper::DT, &(), &mut events)
                    .expect("valid step");
                hits += events.sorted().len();
            } else {
                // The split API, in runs of 256 particles, as a parallel driver would use it.
                let frame = pipeline.begin_frame(paper::DT).expect("valid dt");
                let mut stats = StepStats::default();
                let mut all = Particles::new(p, v).expect("same lengths");
                for c in 0..len.div_ceil(256) {
                    let mut run = all.range_mut(c * 256, (c + 1) * 256);
                    let mut count = 0;
                    pipeline.step_slice(
                        &frame,
                        &mut run,
                        &(),
                        &mut stats,
                        |i, key| {
                            missing[count] = (i, key);
                            count += 1;
                        },
                        &mut pentagrid::NoEvents,
                    );
                    for &(i, key) in &missing[..count] {
                        pipeline.insert_cell(key, &mut stats);
                        let outcome = pipeline.step_one(
                            &frame,
                            &mut run,
                            i,
                            OnMiss::Exact,
                            &mut stats,
                            &mut pentagrid::NoEvents,
                        );
                        assert_eq!(outcome, pentagrid::Outcome::Done, "chunk {c}");
                    }
                }
                assert_eq!(stats.accounted(), len as u64);
            }
            if step == STEPS / 2 {
                pipeline.clear_cells();
            }
        }
        hits
    });
    assert_eq!(n, 0, "the step API allocated {n} times");
    assert!(events > 0, "no hit events");

    let (n, ()) = allocations_here(|| {
        for step in 0..STEPS {
            let len = (step + 1) * PER_STEP;
            let mut particles =
                Particles::new(&mut ref_pos[..len], &mut ref_vel[..len]).expect("same lengths");
            reference::step(&scene, &mut particles, paper::DT, &Settings::default())
                .expect("valid step");
        }
    });
    assert_eq!(n, 0, "{STEPS} reference steps allocated {n} times");
}

/// The std adapter's parallel step with 2 threads: allocations per step, printed.
#[test]
fn adapter_allocations_per_step() {
    let _serial = serial();
    let scene = paper::scene();
    let settings = Settings::sampled(16, 0.1, 4).expect("valid settings");
    let mut storage = Box::new(PaperStorage::new());
    let mut pipeline = Pipeline::new(
        paper::grid(Conversion::Precise),
        &scene,
        settings,
        storage.as_storage(),
    )
    .expect("valid pipeline");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool");
    // Start the pool's threads before counting.
    pool.install(|| rayon::join(|| (), || ()));
    let (mut pos, mut vel) = particles();
    let (mut ref_pos, mut ref_vel) = (pos.clone(), vel.clone());
    let mut stepper = ParallelStepper::new();

    // A growing population (`STEPS` steps), then `STEADY` steps of the whole population.
    let mut per_step = Vec::with_capacity(STEPS + STEADY);
    let mut reference_per_step = Vec::with_capacity(STEPS + STEADY);
    for step in 0..STEPS + STEADY {
        let len = (step + 1).min(STEPS) * PER_STEP;
        let (n, bytes, ()) = allocations_anywhere(|| {
            pool.install(|| {
                let mut particles =
                    Particles::new(&mut pos[..len], &mut vel[..len]).expect("same lengths");
                stepper
                    .step(&mut pipeline, &mut particles, paper::DT)
                    .expect("valid step");
            });
        });
        let (rn, rbytes, ()) = allocations_anywhere(|| {
            pool.install(|| {
                let mut particles =
                    Particles::new(&mut ref_pos[..len], &mut ref_vel[..len]).expect("same lengths");
                reference_step(&scene, &mut particles, paper::DT, &Settings::default())
                    .expect("valid step");
            });
        });
        per_step.push((n, bytes));
        reference_per_step.push((rn, rbytes));
    }
    let summary = |name: &str, v: &[(usize, usize)]| {
        let count = |v: &[(usize, usize)]| v.iter().map(|x| x.0).sum::<usize>();
        let (growing, steady) = v.split_at(STEPS);
        let bytes: usize = v.iter().map(|x| x.1).sum();
        println!(
            "{name}, 2 threads: {} allocations in {STEPS} steps of a population growing by \
             {PER_STEP} to {} particles ({:.2} per step, first step {}, at most {} in one); \
             {} in {STEADY} more steps of all of them ({:.2} per step); {bytes} bytes in all",
            count(growing),
            STEPS * PER_STEP,
            count(growing) as f64 / STEPS as f64,
            v[0].0,
            growing.iter().map(|x| x.0).max().unwrap_or(0),
            count(steady),
            count(steady) as f64 / STEADY as f64,
        );
    };
    summary("ParallelStepper::step", &per_step);
    summary("parallel::reference_step", &reference_per_step);
}
