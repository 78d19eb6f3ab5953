//! The `pentagrid bench` command: the paper scene and the game scene timed in one process.
//!
//! For each scene the particle state is built once; every sample steps a fresh clone of it
//! (the clone is not timed) with each variant in turn — the accelerated step with
//! conservative culling (the core's default settings), with the paper's sampled culling,
//! brute force ([`pentagrid::reference`]) and the bare Euler step ([`pentagrid::integrate`],
//! the floor) — so that load on the machine falls on every variant alike. Each variant's
//! time is the median over the samples, per particle. The pipelines' cell tables are filled
//! by an untimed step first, as in a running effect.
//!
//! With more than one thread the accelerated variants run through
//! [`ParallelStepper`], brute force through
//! [`reference_step`] and the floor in parallel chunks; with
//! one thread, the core's own single-threaded functions.
//!
//! A ray-cast baseline over a bounding-volume hierarchy (parry3d) is timed by the criterion
//! benches (`benches/game.rs`), not here: it would make parry3d a dependency of this crate.

use glam::Vec3;
use pentagrid::scene::Scene;
use pentagrid::{
    integrate, reference, Conversion, PaperStorage, Particles, Pipeline, Settings, StepStats,
};
use pentagrid_scenarios::game::{self, GameState, Rock, Tables};
use pentagrid_scenarios::scenario::paper;
use pentagrid_std::parallel::{reference_step, ParallelStepper};
use rayon::prelude::*;
use std::time::Instant;

/// Most hits resolved per particle per step.
pub const MAX_BOUNCES: u32 = 4;

/// Particles per parallel work unit of the floor.
const FLOOR_CHUNK: usize = 16_384;

/// What `pentagrid bench` runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BenchOptions {
    /// Worker threads (1: the core's single-threaded functions).
    pub threads: usize,
    /// Frames of the paper experiment before the timed steps (5,000 particles each).
    pub paper_frames: usize,
    /// Particles of the game scene.
    pub game_particles: usize,
    /// Timed samples per variant.
    pub samples: usize,
}

impl BenchOptions {
    /// The full run: the paper's 40 frames (200,000 particles), the game's 1,000,000
    /// particles, 11 samples.
    #[must_use]
    pub fn full(threads: usize) -> BenchOptions {
        BenchOptions {
            threads,
            paper_frames: paper::FRAMES,
            game_particles: game::PARTICLES,
            samples: 11,
        }
    }

    /// The quick run: the same paper state, 250,000 game particles, 5 samples.
    #[must_use]
    pub fn quick(threads: usize) -> BenchOptions {
        BenchOptions {
            threads,
            paper_frames: paper::FRAMES,
            game_particles: 250_000,
            samples: 5,
        }
    }
}

/// Median times of one scene, nanoseconds per particle per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneTimes {
    /// Particles stepped.
    pub particles: usize,
    /// Accelerated step, conservative culling (the default settings).
    pub conservative: f64,
    /// Accelerated step, the paper's sampled culling (16 rays, error factor 0.1).
    pub sampled: f64,
    /// Brute force.
    pub brute: f64,
    /// Bare Euler step.
    pub floor: f64,
    /// Wall-clock time of the accelerated (default) step, median, ns per particle.
    pub wall: f64,
    /// What the default accelerated step did in its first (untimed) step.
    pub stats: StepStats,
}

impl SceneTimes {
    /// How many times faster than brute force the accelerated (default) step is.
    #[must_use]
    pub fn vs_brute(&self) -> f64 {
        self.brute / self.conservative
    }

    /// The accelerated (default) step's time over the floor's.
    #[must_use]
    pub fn vs_floor(&self) -> f64 {
        self.conservative / self.floor
    }
}

/// Both scenes' times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// The paper scene.
    pub paper: SceneTimes,
    /// The game scene.
    pub game: SceneTimes,
}

impl Summary {
    /// The last line `pentagrid bench` prints.
    #[must_use]
    pub fn line(&self) -> String {
        format!(
            "summary: paper_vs_brute={:.2} game_vs_brute={:.2} game_vs_floor={:.2}",
            self.paper.vs_brute(),
            self.game.vs_brute(),
            self.game.vs_floor()
        )
    }
}

/// A particle state: positions and velocities.
type State = (Vec<Vec3>, Vec<Vec3>);

/// One timed variant: a name and a step of the whole state.
struct Variant<'a> {
    step: Box<dyn FnMut(&mut Particles<'_>) + 'a>,
    times: Vec<f64>,
    wall: Vec<f64>,
}

impl<'a> Variant<'a> {
    fn new(step: impl FnMut(&mut Particles<'_>) + 'a) -> Variant<'a> {
        Variant {
            step: Box::new(step),
            times: Vec::new(),
            wall: Vec::new(),
        }
    }
}

/// Median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// CPU time of the whole process so far, nanoseconds (`None` where the clock is missing).
#[cfg(unix)]
fn cpu_ns() -> Option<u64> {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ProcessCPUTime);
    let s = u64::try_from(t.tv_sec).ok()?;
    let ns = u64::try_from(t.tv_nsec).ok()?;
    Some(s * 1_000_000_000 + ns)
}

/// CPU time of the whole process so far (`None`: not available here).
#[cfg(not(unix))]
fn cpu_ns() -> Option<u64> {
    None
}

/// Time every variant `samples` times, round-robin, each on a fresh clone of `state`.
/// Returns the median nanoseconds per particle of each: the process's CPU time over the step
/// divided by `threads` where it can be read (on a shared machine wall-clock time also
/// measures the other jobs), the wall-clock time otherwise.
fn measure(
    state: &State,
    variants: &mut [Variant<'_>],
    samples: usize,
    threads: usize,
) -> Vec<f64> {
    let n = state.0.len().max(1) as f64;
    for _ in 0..samples.max(1) {
        for v in variants.iter_mut() {
            let (mut p, mut u) = state.clone();
            let mut particles = Particles::new(&mut p, &mut u).expect("equal lengths");
            let cpu = cpu_ns();
            let start = Instant::now();
            (v.step)(&mut particles);
            let wall = start.elapsed().as_secs_f64() * 1.0e9;
            let t = match (cpu, cpu_ns()) {
                (Some(a), Some(b)) => b.saturating_sub(a) as f64 / threads.max(1) as f64,
                _ => wall,
            };
            v.times.push(t / n);
            v.wall.push(wall / n);
        }
    }
    variants.iter_mut().map(|v| median(&mut v.times)).collect()
}

/// The floor: `p += v dt`, in parallel chunks when `parallel`.
fn floor(particles: &mut Particles<'_>, dt: f32, parallel: bool) {
    if parallel {
        particles
            .position
            .par_chunks_mut(FLOOR_CHUNK)
            .zip(particles.velocity.par_chunks_mut(FLOOR_CHUNK))
            .for_each(|(p, v)| {
                let _ = integrate(&mut Particles::new(p, v).expect("equal lengths"), dt);
            });
    } else {
        let _ = integrate(particles, dt);
    }
}

/// Brute force, in parallel chunks when `parallel`.
fn brute<S: Scene + Sync + ?Sized>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    parallel: bool,
) {
    let _ = if parallel {
        reference_step(scene, particles, dt, MAX_BOUNCES)
    } else {
        reference::step(scene, particles, dt, MAX_BOUNCES)
    };
}

/// The paper's sampled settings.
fn sampled() -> Settings {
    Settings::sampled(16, 0.1, MAX_BOUNCES).expect("valid settings")
}

/// Time one scene: the two accelerated pipelines (built by the caller over `scene`), brute
/// force and the floor.
#[allow(clippy::too_many_arguments)]
fn time_scene<
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    scene: &S,
    conservative: &mut Pipeline<'_, &S, NX, NY, NZ, NU, NV>,
    sampled: &mut Pipeline<'_, &S, NX, NY, NZ, NU, NV>,
    state: &State,
    dt: f32,
    options: &BenchOptions,
) -> SceneTimes
where
    S: Scene + Sync + ?Sized,
{
    let parallel = options.threads > 1;
    // Fill the cell tables (untimed), as in a running effect.
    let (mut p, mut v) = state.clone();
    let stats = conservative
        .step(
            &mut Particles::new(&mut p, &mut v).expect("equal lengths"),
            dt,
        )
        .unwrap_or_default();
    let (mut p, mut v) = state.clone();
    let _ = sampled.step(
        &mut Particles::new(&mut p, &mut v).expect("equal lengths"),
        dt,
    );
    let mut stepper_a = ParallelStepper::new();
    let mut stepper_b = ParallelStepper::new();
    let mut variants = [
        Variant::new(|p: &mut Particles<'_>| {
            let _ = if parallel {
                stepper_a.step(conservative, p, dt).map(|r| r.stats)
            } else {
                conservative.step(p, dt)
            };
        }),
        Variant::new(|p: &mut Particles<'_>| {
            let _ = if parallel {
                stepper_b.step(sampled, p, dt).map(|r| r.stats)
            } else {
                sampled.step(p, dt)
            };
        }),
        Variant::new(|p: &mut Particles<'_>| brute(scene, p, dt, parallel)),
        Variant::new(|p: &mut Particles<'_>| floor(p, dt, parallel)),
    ];
    let t = measure(state, &mut variants, options.samples, options.threads);
    let wall = median(&mut variants[0].wall);
    SceneTimes {
        particles: state.0.len(),
        conservative: t[0],
        sampled: t[1],
        brute: t[2],
        floor: t[3],
        wall,
        stats,
    }
}

/// Lines describing one scene's times.
fn scene_lines(name: &str, t: &SceneTimes, say: &mut dyn FnMut(&str)) {
    say(&format!(
        "{name}: {} particles, median CPU time per thread, ns per particle per step",
        crate::report::thousands(t.particles as u64)
    ));
    let ms = |ns: f64| ns * t.particles as f64 * 1.0e-6;
    for (label, ns) in [
        ("accelerated (conservative, default)", t.conservative),
        ("accelerated (sampled, 16 rays)", t.sampled),
        ("brute force", t.brute),
        ("floor (Euler only)", t.floor),
    ] {
        say(&format!("  {label:<36} {ns:>9.2} ns  {:>9.3} ms", ms(ns)));
    }
    let s = &t.stats;
    let pc = |k: u64| 100.0 * k as f64 / s.particles.max(1) as f64;
    say(&format!(
        "  one step: far {:.1}%, nearest object only {:.1}%, 5-D cells {:.1}% ({:.1}% culled \
         there), all objects {:.1}%; {:.2} exact tests per particle",
        pc(s.far),
        pc(s.nearest_only),
        pc(s.culled + s.candidates),
        pc(s.culled),
        pc(s.fallbacks()),
        s.object_tests as f64 / s.particles.max(1) as f64
    ));
    say(&format!(
        "  wall clock of the accelerated (default) step: {:.2} ns per particle",
        t.wall
    ));
    say(&format!(
        "  accelerated vs brute force: {:.2}x faster (sampled: {:.2}x); accelerated / floor: {:.2}x",
        t.vs_brute(),
        t.brute / t.sampled,
        t.vs_floor()
    ));
}

/// Run both scenes, printing each scene's figures through `say`; returns the summary (whose
/// [`Summary::line`] the caller prints last).
///
/// # Errors
/// If the worker threads cannot be started.
pub fn run(options: &BenchOptions, say: &mut (dyn FnMut(&str) + Send)) -> Result<Summary, String> {
    let threads = options.threads.max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    say(&format!(
        "pentagrid bench: {threads} thread(s), {} samples per variant, fast direction conversion",
        options.samples.max(1)
    ));
    pool.install(|| {
        let scene = paper::scene();
        let mut storage_a = Box::new(PaperStorage::new());
        let mut storage_b = Box::new(PaperStorage::new());
        let grid = paper::grid(Conversion::Fast);
        let mut conservative =
            Pipeline::new(grid, &scene, Settings::default(), storage_a.as_storage())
                .map_err(|e| e.to_string())?;
        let mut sampled_pipeline = Pipeline::new(grid, &scene, sampled(), storage_b.as_storage())
            .map_err(|e| e.to_string())?;
        let state = paper::state(&mut conservative, options.paper_frames);
        let paper_times = time_scene(
            &scene,
            &mut conservative,
            &mut sampled_pipeline,
            &state,
            paper::DT,
            options,
        );
        scene_lines("paper (sphere + plane)", &paper_times, say);

        let mut rock = Rock::new();
        let scene = game::scene(&mut rock);
        let mut tables_a = Tables::for_game();
        let mut tables_b = Tables::for_game();
        let grid = game::grid(Conversion::Fast);
        let mut conservative =
            Pipeline::new(grid, &scene, Settings::default(), tables_a.as_storage())
                .map_err(|e| e.to_string())?;
        let mut sampled_pipeline = Pipeline::new(grid, &scene, sampled(), tables_b.as_storage())
            .map_err(|e| e.to_string())?;
        let GameState {
            position, velocity, ..
        } = game::particles(&scene, options.game_particles, game::PARTICLE_SEED);
        let state = (position, velocity);
        let game_times = time_scene(
            &scene,
            &mut conservative,
            &mut sampled_pipeline,
            &state,
            game::DT,
            options,
        );
        scene_lines("game (64 objects)", &game_times, say);
        let (used, slots) = conservative.cells_used();
        say(&format!(
            "  tables: {} bytes ({:.1} per particle), {used} of {slots} cell slots used",
            crate::report::thousands(tables_a.bytes() as u64),
            tables_a.bytes() as f64 / game_times.particles.max(1) as f64
        ));
        Ok(Summary {
            paper: paper_times,
            game: game_times,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }

    #[test]
    fn summary_line_format() {
        let t = SceneTimes {
            particles: 10,
            conservative: 2.0,
            sampled: 2.0,
            brute: 5.0,
            floor: 1.0,
            wall: 2.0,
            stats: StepStats::default(),
        };
        let s = Summary { paper: t, game: t };
        assert_eq!(
            s.line(),
            "summary: paper_vs_brute=2.50 game_vs_brute=2.50 game_vs_floor=2.00"
        );
    }
}
