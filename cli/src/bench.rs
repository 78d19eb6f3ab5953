//! The `pentagrid bench` command: the library against the code a user would write instead,
//! scene by scene, timed in one process.
//!
//! Five scenes: the **paper**'s (frame 40 of the plume: a sphere and a ground plane),
//! **containment** (particles in a box of six inward walls, and the same box as one
//! container: its accelerated step and brute force), the **game** (1,000,000
//! particles among 64 objects), **dense** (the game's objects, every particle close to one)
//! and **mesh** (rain on a 10,082-triangle terrain and the ground). Each is timed with the
//! accelerated step (the core's default settings) and the baselines of
//! [`crate::baseline`]: the reference brute force ([`pentagrid::reference`]), the scene's
//! tight loop (every scene), the parry3d `Bvh` cast (game, dense), the bare
//! Euler step and, for the game, the fused floor (forces and move in one pass) against the
//! accelerated *frame* ([`game_frame`]: the forces pass, then the step).
//!
//! For each scene the particle state is built once; every sample steps a fresh clone of it
//! (the clone is not timed) with each variant in turn, so that load on the machine falls on
//! every variant alike; each variant's time is the median over the samples, per particle.
//! Every variant runs once untimed first (which fills the pipelines' cell tables, as in a
//! running effect) and the particles it found colliding there are printed beside its time:
//! the baselines find the same collisions as the reference (the BVH's ray casts are parry's,
//! so its count may differ by a few grazing hits). `--quick` steps the same states with
//! fewer samples.
//!
//! With more than one thread the accelerated steps run through [`ParallelStepper`], brute
//! force through [`reference_step`] and every baseline in parallel chunks
//! ([`baseline::chunked`]); with one thread, the core's own single-threaded functions and
//! each baseline in one call.

use crate::baseline::bvh::BvhScene;
use crate::baseline::tight::{AxisBox, GameObjects, MeshGround, SpherePlane};
use crate::baseline::{self, floor};
use crate::report::thousands;
use glam::Vec3;
use pentagrid::scene::Scene;
use pentagrid::{
    integrate, reference, ClearanceKey, Conversion, FreeBall, GravityOn, NoEvents, PaperStorage,
    Particles, Pipeline, Settings, SoaParticles, StepError, StepStats, Strategy,
};
use pentagrid_scenarios::game::{self, GameState, Rock, Tables};
use pentagrid_scenarios::scenario::{paper, Rng};
use pentagrid_scenarios::{containment, terrain};
use pentagrid_std::parallel::{reference_step, ParallelStepper};
use std::cell::Cell;
use std::ops::Range;
use std::time::Instant;

/// Most hits resolved per particle per step (the default settings' count), in every variant.
pub const MAX_BOUNCES: u32 = 4;

/// Particles of the dense, mesh and containment scenes in a full or quick run.
pub const PARTICLES: usize = 200_000;

/// What `pentagrid bench` runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BenchOptions {
    /// Worker threads (1: the core's single-threaded functions).
    pub threads: usize,
    /// Frames of the paper experiment before the timed steps (5,000 particles each).
    pub paper_frames: usize,
    /// Particles of the game scene.
    pub game_particles: usize,
    /// Particles of the dense, mesh and containment scenes.
    pub particles: usize,
    /// Timed samples per variant.
    pub samples: usize,
}

impl BenchOptions {
    /// The full run: the paper's 40 frames (200,000 particles), the game's 1,000,000
    /// particles, [`PARTICLES`] in the other scenes, 11 samples.
    #[must_use]
    pub fn full(threads: usize) -> BenchOptions {
        BenchOptions {
            threads,
            paper_frames: paper::FRAMES,
            game_particles: game::PARTICLES,
            particles: PARTICLES,
            samples: 11,
        }
    }

    /// The quick run: the same states as the full run (so the same ratios), 3 samples.
    #[must_use]
    pub fn quick(threads: usize) -> BenchOptions {
        BenchOptions {
            samples: 3,
            ..BenchOptions::full(threads)
        }
    }
}

/// What a timed variant is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The accelerated step (the core's default settings).
    Accelerated,
    /// The accelerated frame: the forces pass, then the accelerated step (the game).
    Frame,
    /// The reference brute force.
    Brute,
    /// The scene's tight loop.
    Tight,
    /// The parry3d `Bvh` cast.
    Bvh,
    /// The bare Euler step.
    Floor,
    /// Forces and the Euler step in one pass (the game).
    FusedFloor,
    /// The accelerated frame over the particles as separate arrays
    /// ([`Pipeline::step_soa_with`], one thread).
    FrameSoa,
    /// The fused floor over the particles as separate arrays.
    FusedFloorSoa,
    /// The accelerated step over the scene as one container (containment's inverted box).
    Container,
    /// The reference brute force over the container.
    ContainerBrute,
}

/// One variant's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// What it is.
    pub kind: Kind,
    /// How it is printed.
    pub label: &'static str,
    /// Median time, nanoseconds per particle per step (CPU time per thread, see [`run`]).
    pub ns: f64,
    /// Particles that hit something in its untimed first step.
    pub collisions: u64,
}

/// One scene's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneTimes {
    /// The scene's key in the ratios' names (`paper`, `game`, ...).
    pub key: &'static str,
    /// Particles stepped.
    pub particles: usize,
    /// Every variant, in the order timed.
    pub timings: Vec<Timing>,
    /// Wall-clock time of the accelerated step, median, ns per particle.
    pub wall: f64,
    /// What the accelerated step did in its first (untimed) step.
    pub stats: StepStats,
}

impl SceneTimes {
    /// The median time of the variant of `kind`, if it was timed.
    #[must_use]
    pub fn ns(&self, kind: Kind) -> Option<f64> {
        self.timings.iter().find(|t| t.kind == kind).map(|t| t.ns)
    }

    /// A baseline's time over the accelerated step's (how many times faster the library
    /// is); NaN if either was not timed.
    #[must_use]
    pub fn vs(&self, baseline: Kind) -> f64 {
        match (self.ns(baseline), self.ns(Kind::Accelerated)) {
            (Some(b), Some(a)) => b / a,
            _ => f64::NAN,
        }
    }

    /// The accelerated time over the floor's: the frame over the fused floor where both were
    /// timed (the game), the step over the Euler step otherwise.
    #[must_use]
    pub fn vs_floor(&self) -> f64 {
        let pair = match (self.ns(Kind::Frame), self.ns(Kind::FusedFloor)) {
            (Some(a), Some(f)) => Some((a, f)),
            _ => self.ns(Kind::Accelerated).zip(self.ns(Kind::Floor)),
        };
        pair.map_or(f64::NAN, |(a, f)| a / f)
    }

    /// The scene's ratios line: `KEY_vs_brute=X.XX` and, where timed, `KEY_vs_tight`,
    /// `KEY_vs_bvh`, then `KEY_vs_floor`, then (containment) `container_vs_tight`: the tight
    /// loop's time over the container's accelerated step.
    #[must_use]
    pub fn ratios(&self) -> String {
        let key = self.key;
        let mut line = format!("{key}_vs_brute={:.2}", self.vs(Kind::Brute));
        for (kind, name) in [(Kind::Tight, "tight"), (Kind::Bvh, "bvh")] {
            if self.ns(kind).is_some() {
                line.push_str(&format!(" {key}_vs_{name}={:.2}", self.vs(kind)));
            }
        }
        line.push_str(&format!(" {key}_vs_floor={:.2}", self.vs_floor()));
        if let (Some(a), Some(f)) = (self.ns(Kind::FrameSoa), self.ns(Kind::FusedFloorSoa)) {
            line.push_str(&format!(" {key}_soa_vs_floor={:.2}", a / f));
        }
        if let (Some(c), Some(t)) = (self.ns(Kind::Container), self.ns(Kind::Tight)) {
            line.push_str(&format!(" container_vs_tight={:.2}", t / c));
        }
        line
    }
}

/// Every scene's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The paper's scene.
    pub paper: SceneTimes,
    /// Containment.
    pub containment: SceneTimes,
    /// The game scene.
    pub game: SceneTimes,
    /// The dense scene.
    pub dense: SceneTimes,
    /// Rain on the terrain mesh.
    pub mesh: SceneTimes,
}

impl Summary {
    /// The last line `pentagrid bench` prints.
    #[must_use]
    pub fn line(&self) -> String {
        format!(
            "summary: paper_vs_tight={:.2} paper_vs_brute={:.2} game_vs_floor={:.2} \
             game_vs_bvh={:.2} dense_vs_bvh={:.2} mesh_vs_brute={:.2}",
            self.paper.vs(Kind::Tight),
            self.paper.vs(Kind::Brute),
            self.game.vs_floor(),
            self.game.vs(Kind::Bvh),
            self.dense.vs(Kind::Bvh),
            self.mesh.vs(Kind::Brute),
        )
    }
}

/// A particle state: positions and velocities.
type State = (Vec<Vec3>, Vec<Vec3>);

/// A variant's step: of the particles as `Vec3` arrays, or as separate arrays (split from
/// them before the clock starts).
enum Step<'a> {
    Vectors(Box<dyn FnMut(&mut Particles<'_>) -> u64 + 'a>),
    Arrays(Box<dyn FnMut(&mut SoaParticles<'_>) -> u64 + 'a>),
}

/// The particles as six arrays: `x, y, z, vx, vy, vz`.
type Arrays = [Vec<f32>; 6];

/// Split `(positions, velocities)` into separate arrays.
fn arrays(state: &State) -> Arrays {
    let c = |s: &[Vec3], k: usize| s.iter().map(|a| a[k]).collect::<Vec<f32>>();
    let (p, v) = state;
    [c(p, 0), c(p, 1), c(p, 2), c(v, 0), c(v, 1), c(v, 2)]
}

impl Step<'_> {
    /// Step a fresh copy of `state`, timing only the step: `(collided, CPU ns or None, wall
    /// ns)`.
    fn run(&mut self, state: &State) -> (u64, Option<u64>, f64) {
        let timed = |f: &mut dyn FnMut() -> u64| {
            let cpu = cpu_ns();
            let start = Instant::now();
            let c = std::hint::black_box(f());
            let wall = start.elapsed().as_secs_f64() * 1.0e9;
            (c, cpu.zip(cpu_ns()).map(|(a, b)| b.saturating_sub(a)), wall)
        };
        match self {
            Step::Vectors(step) => {
                let (mut p, mut u) = state.clone();
                let mut particles = Particles::new(&mut p, &mut u).expect("equal lengths");
                timed(&mut || step(&mut particles))
            }
            Step::Arrays(step) => {
                let [mut x, mut y, mut z, mut vx, mut vy, mut vz] = arrays(state);
                let mut particles =
                    SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz)
                        .expect("equal lengths");
                timed(&mut || step(&mut particles))
            }
        }
    }
}

/// One timed variant: a step of the whole state that returns the particles that collided.
struct Variant<'a> {
    kind: Kind,
    label: &'static str,
    step: Step<'a>,
    collisions: u64,
    times: Vec<f64>,
    wall: Vec<f64>,
}

impl<'a> Variant<'a> {
    fn new(
        kind: Kind,
        label: &'static str,
        step: impl FnMut(&mut Particles<'_>) -> u64 + 'a,
    ) -> Variant<'a> {
        Variant {
            kind,
            label,
            step: Step::Vectors(Box::new(step)),
            collisions: 0,
            times: Vec::new(),
            wall: Vec::new(),
        }
    }
}

impl<'a> Variant<'a> {
    /// A variant over the particles as separate arrays.
    fn arrays(
        kind: Kind,
        label: &'static str,
        step: impl FnMut(&mut SoaParticles<'_>) -> u64 + 'a,
    ) -> Variant<'a> {
        Variant {
            kind,
            label,
            step: Step::Arrays(Box::new(step)),
            collisions: 0,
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

/// Run every variant once untimed (its collisions are kept), then `samples` times,
/// round-robin, each on a fresh clone of `state`. Each time is the process's CPU time over
/// the step divided by `threads` where it can be read (on a shared machine wall-clock time
/// also measures the other jobs), the wall-clock time otherwise, per particle.
fn measure(state: &State, variants: &mut [Variant<'_>], samples: usize, threads: usize) {
    let n = state.0.len().max(1) as f64;
    for v in variants.iter_mut() {
        v.collisions = v.step.run(state).0;
    }
    for _ in 0..samples.max(1) {
        for v in variants.iter_mut() {
            let (_, cpu, wall) = v.step.run(state);
            let t = cpu.map_or(wall, |c| c as f64 / threads.max(1) as f64);
            v.times.push(t / n);
            v.wall.push(wall / n);
        }
    }
}

/// The accelerated step: through `stepper` on the current rayon pool when `parallel`, the
/// core's own step otherwise.
fn accelerated<
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    stepper: &mut ParallelStepper,
    particles: &mut Particles<'_>,
    dt: f32,
    parallel: bool,
) -> StepStats
where
    S: Scene + Sync,
{
    let stats = if parallel {
        stepper.step(pipeline, particles, dt).map(|r| r.stats)
    } else {
        pipeline.step(particles, dt)
    };
    stats.unwrap_or_default()
}

/// The accelerated game frame: the game's forces (gravity on the `fountain`'s drops, a pass
/// of its own over their run, [`floor::forces`]), then the accelerated step. The step can
/// take the forces in its own pass ([`Pipeline::step_with`] with [`GravityOn`], the same
/// bits), but over `Vec3` arrays that pass writes every velocity back, where the separate
/// pass touches the fountain's fifth: `pentagrid bench` measured the one-pass frame at 17.14
/// ns a particle against 13.42 for the step alone, so the frame keeps the two passes. Over
/// separate arrays the one pass wins (the frame over arrays in `pentagrid bench`).
pub fn game_frame<
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    stepper: &mut ParallelStepper,
    particles: &mut Particles<'_>,
    fountain: &Range<usize>,
    dt: f32,
    parallel: bool,
) -> StepStats
where
    S: Scene + Sync,
{
    baseline::chunked(particles, parallel, |_, v, base| {
        floor::forces(v, base, fountain, dt);
        0
    });
    accelerated(pipeline, stepper, particles, dt, parallel)
}

/// Frames of the running game before the timed ones (the effect settles, the free balls are
/// built), in a full and a quick run alike.
pub const RUNNING_WARM_FRAMES: usize = 30;

/// The running game: the effect recycling its particles frame after frame (gravity in the
/// step's pass, [`GravityOn`]), stepped by two twin pipelines, one carrying
/// [free balls](pentagrid::clearance) from frame to frame and one without, and the fused
/// floor on a copy of each frame's state. After [`RUNNING_WARM_FRAMES`], `samples` frames are
/// timed (CPU time per thread, as [`measure`]); the twins must keep the same bits every
/// frame (an error otherwise). Prints the medians and
/// `running game: carried_vs_plain=X.XX carried_vs_floor=X.XX carried=P%`.
fn running_game<S: Scene + Sync + ?Sized>(
    scene: &S,
    options: &BenchOptions,
    say: &mut dyn FnMut(&str),
) -> Result<(), String> {
    let parallel = options.threads > 1;
    let grid = game::grid(Conversion::Fast);
    let (mut t_plain, mut t_carried) = (game::tables(), game::tables());
    let mut plain = Pipeline::new(grid, scene, Settings::default(), t_plain.as_storage())
        .map_err(|e| e.to_string())?;
    let mut carried = Pipeline::new(grid, scene, Settings::default(), t_carried.as_storage())
        .map_err(|e| e.to_string())?;
    let mut a = game::particles(scene, options.game_particles, game::PARTICLE_SEED);
    let mut b = game::particles(scene, options.game_particles, game::PARTICLE_SEED);
    let (mut ra, mut rb) = (Rng::new(0x5EED), Rng::new(0x5EED));
    let gravity = GravityOn {
        gravity: game::GRAVITY,
        range: a.fountain.clone(),
    };
    let fountain = a.fountain.clone();
    let mut balls = vec![FreeBall::UNKNOWN; b.len()];
    let mut key = ClearanceKey::NONE;
    let (mut s_plain, mut s_carried) = (ParallelStepper::new(), ParallelStepper::new());
    let threads = options.threads.max(1) as f64;
    let n = a.len().max(1) as f64;
    let timed = |f: &mut dyn FnMut() -> Result<StepStats, StepError>| {
        let cpu = cpu_ns();
        let start = Instant::now();
        let r = f();
        let wall = start.elapsed().as_secs_f64() * 1.0e9;
        let t = cpu
            .zip(cpu_ns())
            .map_or(wall, |(x, y)| y.saturating_sub(x) as f64 / threads);
        r.map(|s| (s, t / n)).map_err(|e| e.to_string())
    };
    let (mut t_p, mut t_c, mut t_f) = (Vec::new(), Vec::new(), Vec::new());
    let (mut share, mut far) = (0u64, 0u64);
    for frame in 0..RUNNING_WARM_FRAMES + options.samples.max(1) {
        a.recycle(&mut ra);
        b.recycle(&mut rb);
        let (mut fp, mut fv) = (a.position.clone(), a.velocity.clone());
        let (_, tp) = timed(&mut || {
            let mut parts = a.particles();
            if parallel {
                s_plain
                    .step_with(
                        &mut plain,
                        &mut parts,
                        game::DT,
                        &gravity,
                        &mut pentagrid::NoEvents,
                    )
                    .map(|r| r.stats)
            } else {
                plain.step_with(&mut parts, game::DT, &gravity, &mut NoEvents)
            }
        })?;
        let (sc, tc) = timed(&mut || {
            let mut parts = Particles::new(&mut b.position, &mut b.velocity)?
                .with_clearance(&mut balls, &mut key)?;
            if parallel {
                s_carried
                    .step_with(
                        &mut carried,
                        &mut parts,
                        game::DT,
                        &gravity,
                        &mut pentagrid::NoEvents,
                    )
                    .map(|r| r.stats)
            } else {
                carried.step_with(&mut parts, game::DT, &gravity, &mut NoEvents)
            }
        })?;
        let (_, tf) = timed(&mut || {
            let mut parts = Particles::new(&mut fp, &mut fv)?;
            baseline::chunked(&mut parts, parallel, |p, v, base| {
                floor::fused_floor(p, v, base, &fountain, game::DT)
            });
            Ok(StepStats::default())
        })?;
        if a.position != b.position || a.velocity != b.velocity {
            return Err(format!(
                "running game, frame {frame}: the free balls changed the bits"
            ));
        }
        if frame >= RUNNING_WARM_FRAMES {
            t_p.push(tp);
            t_c.push(tc);
            t_f.push(tf);
            share += sc.carried;
            far += sc.far;
        }
    }
    let (p, c, f) = (median(&mut t_p), median(&mut t_c), median(&mut t_f));
    say(&format!(
        "running game ({} particles, {} frames timed after {RUNNING_WARM_FRAMES}, recycling, \
         gravity in the step's pass), median CPU time per thread, ns per particle per frame",
        thousands(a.len() as u64),
        options.samples.max(1)
    ));
    say(&format!("  {:<44} {p:>6.2} ns", "accelerated frame"));
    say(&format!(
        "  {:<44} {c:>6.2} ns",
        "accelerated frame, free balls carried"
    ));
    say(&format!(
        "  {:<44} {f:>6.2} ns",
        "fused floor, on the frame's state"
    ));
    say(&format!(
        "  the same bits every frame; {:.1}% of the far particles cleared by their ball",
        100.0 * share as f64 / far.max(1) as f64
    ));
    say(&format!(
        "running game: carried_vs_plain={:.2} carried_vs_floor={:.2} carried={:.1}%",
        p / c,
        c / f,
        100.0 * share as f64 / far.max(1) as f64
    ));
    Ok(())
}

/// Brute force, in parallel chunks when `parallel`; returns the particles that collided.
fn brute<S: Scene + Sync + ?Sized>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    parallel: bool,
) -> u64 {
    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    let stats = if parallel {
        reference_step(scene, particles, dt, &exact)
    } else {
        reference::step(scene, particles, dt, &exact)
    };
    stats.map_or(0, |s| s.collisions)
}

/// The bare Euler step `p += v dt`, in parallel chunks when `parallel`.
fn euler(particles: &mut Particles<'_>, dt: f32, parallel: bool) -> u64 {
    baseline::chunked(particles, parallel, |p, v, _| {
        if let Ok(mut chunk) = Particles::new(p, v) {
            let _ = integrate(&mut chunk, dt);
        }
        0
    })
}

/// Time one scene: the accelerated step of `pipeline` (over `scene`), the variants of
/// `extra`, brute force and the Euler floor.
#[allow(clippy::too_many_arguments)]
fn time_scene<
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    key: &'static str,
    scene: &S,
    pipeline: &mut Pipeline<'_, &S, NX, NY, NZ, NU, NV>,
    extra: Vec<Variant<'_>>,
    state: &State,
    dt: f32,
    options: &BenchOptions,
) -> SceneTimes
where
    S: Scene + Sync + ?Sized,
{
    let parallel = options.threads > 1;
    let first = Cell::new(None);
    let mut stepper = ParallelStepper::new();
    let mut variants = vec![Variant::new(
        Kind::Accelerated,
        "accelerated (default settings)",
        |p| {
            let stats = accelerated(pipeline, &mut stepper, p, dt, parallel);
            if first.get().is_none() {
                first.set(Some(stats));
            }
            stats.collisions
        },
    )];
    variants.extend(extra);
    variants.push(Variant::new(Kind::Brute, "brute force (reference)", |p| {
        brute(scene, p, dt, parallel)
    }));
    variants.push(Variant::new(Kind::Floor, "floor (Euler only)", |p| {
        euler(p, dt, parallel)
    }));
    measure(state, &mut variants, options.samples, options.threads);
    let wall = median(&mut variants[0].wall);
    let timings = variants
        .iter_mut()
        .map(|v| Timing {
            kind: v.kind,
            label: v.label,
            ns: median(&mut v.times),
            collisions: v.collisions,
        })
        .collect();
    drop(variants);
    SceneTimes {
        key,
        particles: state.0.len(),
        timings,
        wall,
        stats: first.get().unwrap_or_default(),
    }
}

/// A tight loop or another slice baseline as a variant, in parallel chunks when `parallel`.
fn chunked_variant<'a>(
    kind: Kind,
    label: &'static str,
    parallel: bool,
    step: impl Fn(&mut [Vec3], &mut [Vec3], usize) -> u64 + Sync + 'a,
) -> Variant<'a> {
    Variant::new(kind, label, move |p| baseline::chunked(p, parallel, &step))
}

/// Lines describing one scene's times.
fn scene_lines(title: &str, t: &SceneTimes, say: &mut dyn FnMut(&str)) {
    say(&format!(
        "{title}: {} particles, median CPU time per thread, ns per particle per step",
        thousands(t.particles as u64)
    ));
    let ms = |ns: f64| ns * t.particles as f64 * 1.0e-6;
    for v in &t.timings {
        let collided = match v.kind {
            Kind::Floor | Kind::FusedFloor | Kind::FusedFloorSoa => String::new(),
            _ => format!("  {} collided", thousands(v.collisions)),
        };
        say(&format!(
            "  {:<40} {:>9.2} ns  {:>9.3} ms{collided}",
            v.label,
            v.ns,
            ms(v.ns)
        ));
    }
    let s = &t.stats;
    let pc = |k: u64| 100.0 * k as f64 / s.particles.max(1) as f64;
    if s.screened + s.exhaustive > 0 {
        say(&format!(
            "  one accelerated step (direct strategy, no grid): screened {:.1}%, every object \
             {:.1}%; {:.2} exact tests per particle",
            pc(s.screened),
            pc(s.exhaustive),
            s.object_tests as f64 / s.particles.max(1) as f64
        ));
    } else {
        say(&format!(
            "  one accelerated step (grid strategy): far {:.1}%, nearest object only {:.1}%, \
             cell lists {:.1}% ({:.1}% culled there), all objects {:.1}%; {:.2} exact tests per \
             particle",
            pc(s.far),
            pc(s.nearest_only),
            pc(s.culled + s.candidates),
            pc(s.culled),
            pc(s.fallbacks()),
            s.object_tests as f64 / s.particles.max(1) as f64
        ));
    }
    say(&format!(
        "  wall clock of the accelerated step: {:.2} ns per particle",
        t.wall
    ));
    say(&format!("  {}", t.ratios()));
}

/// The widest vector instructions this build may use (every variant, the baselines too, is
/// compiled with them): `RUSTFLAGS="-C target-cpu=x86-64-v3"` gives AVX2, with the same
/// bits (docs/performance.md).
fn vector_width() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "AVX-512"
    } else if cfg!(target_feature = "avx2") {
        "AVX2"
    } else if cfg!(target_arch = "x86_64") {
        "SSE2 (the x86_64 baseline)"
    } else if cfg!(target_arch = "aarch64") {
        "NEON"
    } else {
        "this target's baseline"
    }
}

/// Run every scene, printing each scene's figures through `say`; returns the summary (whose
/// [`Summary::line`] the caller prints last).
///
/// # Errors
/// If the worker threads cannot be started or a pipeline cannot be built.
pub fn run(options: &BenchOptions, say: &mut (dyn FnMut(&str) + Send)) -> Result<Summary, String> {
    let threads = options.threads.max(1);
    let parallel = threads > 1;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    say(&format!(
        "pentagrid bench: {threads} thread(s), {} samples per variant, fast direction \
         conversion, at most {MAX_BOUNCES} bounces, built for {}",
        options.samples.max(1),
        vector_width()
    ));
    pool.install(|| {
        // The paper's scene at frame 40.
        let scene = paper::scene();
        let mut storage = Box::new(PaperStorage::new());
        let mut pipeline = Pipeline::new(
            paper::grid(Conversion::Fast),
            &scene,
            Settings::default(),
            storage.as_storage(),
        )
        .map_err(|e| e.to_string())?;
        let state = paper::state(&mut pipeline, options.paper_frames);
        let tight = SpherePlane::new(&scene);
        let extra = vec![chunked_variant(
            Kind::Tight,
            "tight loop (sphere + plane inline)",
            parallel,
            move |p, v, _| tight.step(p, v, paper::DT, MAX_BOUNCES),
        )];
        let paper_times = time_scene(
            "paper",
            &scene,
            &mut pipeline,
            extra,
            &state,
            paper::DT,
            options,
        );
        scene_lines("paper (sphere + plane, frame 40)", &paper_times, say);

        // Containment: six inward walls.
        let scene = containment::walls();
        let mut tables = Tables::new(
            containment::ContainmentGrid::POSITION_CELLS,
            1 << 18,
            1 << 20,
        );
        let mut pipeline = Pipeline::new(
            containment::grid(Conversion::Fast),
            &scene,
            Settings::default(),
            tables.as_storage(),
        )
        .map_err(|e| e.to_string())?;
        let state = containment::particles(options.particles, containment::SEED);
        let tight = AxisBox::new(
            Vec3::ZERO,
            Vec3::splat(containment::SIZE),
            scene[0].response,
        );
        // The same box as one container, the same particles.
        let container = containment::container();
        let mut container_tables = Tables::new(
            containment::ContainmentGrid::POSITION_CELLS,
            1 << 18,
            1 << 20,
        );
        let mut container_pipeline = Pipeline::new(
            containment::grid(Conversion::Fast),
            &container,
            Settings::default(),
            container_tables.as_storage(),
        )
        .map_err(|e| e.to_string())?;
        let container_label = match container_pipeline.strategy() {
            Strategy::Direct => "container, accelerated (Auto: direct)",
            _ => "container, accelerated (Auto: grid)",
        };
        let mut container_stepper = ParallelStepper::new();
        let container_ref = &container;
        let extra = vec![
            chunked_variant(
                Kind::Tight,
                "tight loop (six axis planes)",
                parallel,
                move |p, v, _| tight.step(p, v, containment::DT, MAX_BOUNCES),
            ),
            Variant::new(Kind::Container, container_label, |p| {
                accelerated(
                    &mut container_pipeline,
                    &mut container_stepper,
                    p,
                    containment::DT,
                    parallel,
                )
                .collisions
            }),
            Variant::new(Kind::ContainerBrute, "container, brute force", move |p| {
                brute(container_ref, p, containment::DT, parallel)
            }),
        ];
        let containment_times = time_scene(
            "containment",
            &scene,
            &mut pipeline,
            extra,
            &state,
            containment::DT,
            options,
        );
        scene_lines("containment (six inward planes)", &containment_times, say);

        // The game: a frame (forces, then the step) and the step alone.
        let mut rock = Rock::new();
        let twin = rock.clone();
        let scene = game::scene(&mut rock);
        let bvh = BvhScene::new(&scene, &twin);
        let mut tables_frame = game::tables();
        let mut tables_arrays = game::tables();
        let mut tables_step = game::tables();
        let grid = game::grid(Conversion::Fast);
        let mut frame_pipeline =
            Pipeline::new(grid, &scene, Settings::default(), tables_frame.as_storage())
                .map_err(|e| e.to_string())?;
        let mut arrays_pipeline = Pipeline::new(
            grid,
            &scene,
            Settings::default(),
            tables_arrays.as_storage(),
        )
        .map_err(|e| e.to_string())?;
        let mut pipeline =
            Pipeline::new(grid, &scene, Settings::default(), tables_step.as_storage())
                .map_err(|e| e.to_string())?;
        let GameState {
            position,
            velocity,
            fountain,
            ..
        } = game::particles(&scene, options.game_particles, game::PARTICLE_SEED);
        let state = (position, velocity);
        let mut frame_stepper = ParallelStepper::new();
        let frame_fountain = fountain.clone();
        let arrays_forces = GravityOn {
            gravity: game::GRAVITY,
            range: fountain.clone(),
        };
        let floor_fountain = fountain.clone();
        let bvh_ref = &bvh;
        let objects = GameObjects::new(&scene);
        let objects_ref = &objects;
        let mut extra = vec![
            Variant::new(Kind::Frame, "accelerated frame (forces, then step)", |p| {
                game_frame(
                    &mut frame_pipeline,
                    &mut frame_stepper,
                    p,
                    &frame_fountain,
                    game::DT,
                    parallel,
                )
                .collisions
            }),
            chunked_variant(
                Kind::Tight,
                "tight loop (64 objects inline)",
                parallel,
                move |p, v, _| objects_ref.step(p, v, game::DT, MAX_BOUNCES),
            ),
            chunked_variant(Kind::Bvh, "parry3d Bvh cast", parallel, move |p, v, _| {
                bvh_ref.step(p, v, game::DT, MAX_BOUNCES)
            }),
            chunked_variant(
                Kind::FusedFloor,
                "fused floor (forces + Euler, one pass)",
                parallel,
                move |p, v, base| floor::fused_floor(p, v, base, &fountain, game::DT),
            ),
        ];
        if !parallel {
            // Separate arrays (one thread: the parallel driver takes `Vec3` arrays).
            extra.push(Variant::arrays(
                Kind::FrameSoa,
                "accelerated frame, separate arrays",
                move |p| {
                    arrays_pipeline
                        .step_soa_with(p, game::DT, &arrays_forces, &mut NoEvents)
                        .map_or(0, |s| s.collisions)
                },
            ));
            extra.push(Variant::arrays(
                Kind::FusedFloorSoa,
                "fused floor, separate arrays",
                move |p| floor::fused_floor_arrays(p, &floor_fountain, game::DT),
            ));
        }
        let game_times = time_scene(
            "game",
            &scene,
            &mut pipeline,
            extra,
            &state,
            game::DT,
            options,
        );
        scene_lines("game (64 objects)", &game_times, say);
        let (used, slots) = pipeline.cells_used();
        say(&format!(
            "  tables: {} bytes ({:.1} per particle), {used} of {slots} cell slots used",
            thousands(tables_step.bytes() as u64),
            tables_step.bytes() as f64 / game_times.particles.max(1) as f64
        ));

        running_game(&scene, options, say)?;

        // Dense: the game's objects, every particle close to one. Its particles occupy more
        // cells than the game's tables hold.
        let mut tables = Tables::new(game::POSITION_CELLS, 1 << 16, 1 << 18);
        let mut pipeline = Pipeline::new(grid, &scene, Settings::default(), tables.as_storage())
            .map_err(|e| e.to_string())?;
        let GameState {
            position, velocity, ..
        } = game::dense(&scene, options.particles, game::PARTICLE_SEED);
        let state = (position, velocity);
        let extra = vec![
            chunked_variant(
                Kind::Tight,
                "tight loop (64 objects inline)",
                parallel,
                move |p, v, _| objects_ref.step(p, v, game::DT, MAX_BOUNCES),
            ),
            chunked_variant(Kind::Bvh, "parry3d Bvh cast", parallel, move |p, v, _| {
                bvh_ref.step(p, v, game::DT, MAX_BOUNCES)
            }),
        ];
        let dense_times = time_scene(
            "dense",
            &scene,
            &mut pipeline,
            extra,
            &state,
            game::DT,
            options,
        );
        scene_lines(
            "dense (64 objects, every particle near one)",
            &dense_times,
            say,
        );

        // Rain on the terrain mesh.
        let mut terrain_arrays = terrain::Terrain::new();
        let scene = terrain::scene(&mut terrain_arrays);
        let mut tables = terrain::tables();
        let mut pipeline = Pipeline::new(
            terrain::grid(Conversion::Fast),
            &scene,
            Settings::default(),
            tables.as_storage(),
        )
        .map_err(|e| e.to_string())?;
        let state = terrain::rain(options.particles, terrain::SEED);
        let tight = MeshGround::new(&scene);
        let extra = vec![chunked_variant(
            Kind::Tight,
            "tight loop (mesh hierarchy + plane)",
            parallel,
            move |p, v, _| tight.step(p, v, terrain::DT, MAX_BOUNCES),
        )];
        let mesh_times = time_scene(
            "mesh",
            &scene,
            &mut pipeline,
            extra,
            &state,
            terrain::DT,
            options,
        );
        scene_lines(
            "mesh (rain on a 10,082-triangle terrain + ground)",
            &mesh_times,
            say,
        );

        Ok(Summary {
            paper: paper_times,
            containment: containment_times,
            game: game_times,
            dense: dense_times,
            mesh: mesh_times,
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

    fn scene(key: &'static str, timings: &[(Kind, f64)]) -> SceneTimes {
        SceneTimes {
            key,
            particles: 10,
            timings: timings
                .iter()
                .map(|&(kind, ns)| Timing {
                    kind,
                    label: "",
                    ns,
                    collisions: 0,
                })
                .collect(),
            wall: 2.0,
            stats: StepStats::default(),
        }
    }

    #[test]
    fn summary_line_format() {
        let plain = [
            (Kind::Accelerated, 2.0),
            (Kind::Brute, 5.0),
            (Kind::Tight, 3.0),
            (Kind::Floor, 1.0),
        ];
        let game = [
            (Kind::Accelerated, 2.0),
            (Kind::Frame, 3.0),
            (Kind::Bvh, 60.0),
            (Kind::Brute, 50.0),
            (Kind::Floor, 1.0),
            (Kind::FusedFloor, 1.5),
        ];
        let s = Summary {
            paper: scene("paper", &plain),
            containment: scene("containment", &plain),
            game: scene("game", &game),
            dense: scene(
                "dense",
                &[
                    (Kind::Accelerated, 4.0),
                    (Kind::Bvh, 6.0),
                    (Kind::Brute, 8.0),
                    (Kind::Floor, 1.0),
                ],
            ),
            mesh: scene("mesh", &plain),
        };
        assert_eq!(
            s.line(),
            "summary: paper_vs_tight=1.50 paper_vs_brute=2.50 game_vs_floor=2.00 \
             game_vs_bvh=30.00 dense_vs_bvh=1.50 mesh_vs_brute=2.50"
        );
        assert_eq!(
            s.containment.ratios(),
            "containment_vs_brute=2.50 containment_vs_tight=1.50 containment_vs_floor=2.00"
        );
        let mut with_container = plain.to_vec();
        with_container.push((Kind::Container, 1.5));
        assert_eq!(
            scene("containment", &with_container).ratios(),
            "containment_vs_brute=2.50 containment_vs_tight=1.50 containment_vs_floor=2.00 \
             container_vs_tight=2.00"
        );
        assert_eq!(
            s.game.ratios(),
            "game_vs_brute=25.00 game_vs_bvh=30.00 game_vs_floor=2.00"
        );
    }
}
