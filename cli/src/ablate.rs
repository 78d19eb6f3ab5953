//! `pentagrid ablate`: what each layer of the grid strategy buys, scene by scene.
//!
//! The grid strategy ([`pentagrid::Strategy::Grid`]) is a stack of layers in front of the
//! exact test: the position table (a particle whose travel is below its position cell's
//! distance to every object just moves), the nearest-object shortcut
//! ([`Settings::with_nearest_shortcut`]), the plane table ([`Storage::with_planes`]; it
//! serves the shortcut) and the 5-D cells ([`Settings::with_cells`]). Without the 5-D cells
//! the grid is a classic uniform grid: a particle within reach of an object is tested against
//! every object within reach of its position cell. The ablation steps every scene with the
//! layers switched on one by one ([`Layers`]), and with the 5-D cells alone behind the
//! position table (the paper's arrangement), from the *same* state, and times each against
//! the reference brute force ([`pentagrid::reference::step`]).
//!
//! Every accelerated row uses conservative culling, so every row's particles get the
//! reference's bits (checked: a difference is an error), and the rows differ only in cost.
//!
//! # The scenes
//! The state of each scene is a snapshot: `paper`, `rain`, `sparks` and `containment` are
//! the sweep's scenes (`pentagrid trade`) and `room` ([`pentagrid_scenarios::room`]: sparks
//! with long steps through a room of 300 small spheres) run by the reference for their
//! frames, then measured in their last frame; `game` and `dense` are the game scene's
//! snapshots ([`pentagrid_scenarios::game::particles`] and
//! [`pentagrid_scenarios::game::dense`]).
//!
//! # The figures (`ablation.csv`, columns [`CSV_HEADER`])
//! - `layers`: the row's layers ([`Layers::label`]), or `brute`;
//! - `particles`: particles of the measured frame;
//! - `exact_tests`: segment-versus-object tests of one step ([`StepStats::object_tests`]);
//! - `collisions`: particles that hit something in that step (the reference's, in every row);
//! - `tests_per_collision`: `exact_tests / collisions`;
//! - `ideal_tests`: the particles of the frame that some direction of their own direction
//!   cell, from their own position, would take into an object within their travel — the
//!   floor of any conservative culling on that grid, since no culling that knows only the
//!   direction cell can tell those directions apart. Computed by casting, per particle
//!   within reach of an object at all, a [`LATTICE`] × [`LATTICE`] lattice over the cell's
//!   azimuth and elevation interval (edges included) plus the particle's own direction
//!   against every object within reach; a sampling, so a slight under-estimate of the true
//!   floor (a lower bound). The same in every row of a scene;
//! - `time_ms`: the median over [`SAMPLES`] steps (quick: [`QUICK_SAMPLES`]) of one
//!   single-threaded step from the same state, after a first step that filled the tables;
//! - `speedup`: the brute force's median time over the row's.
//!
//! # The summary line
//! `summary: scenes=N best_5d_gain=X.XX best_5d_share=X.XX paper_tests_per_collision=X.XX`:
//! `best_5d_gain` is the largest ratio, over scenes, of the time of every layer but the 5-D
//! cells ([`Layers::Planes`]) to the time with them ([`Layers::Full`]); `best_5d_share` the
//! fraction of that scene's particles the 5-D layer decided in the [`Layers::Full`] row
//! (moved on its cone and per-particle test, [`StepStats::culled`], or sent to the exact
//! test with its list, [`StepStats::candidates`]); the last is `tests_per_collision` of the
//! paper's arrangement ([`Layers::Paper`]) on the paper scene (about 200,000 particles).

use crate::app::AppError;
use crate::experiment::Population;
use crate::figures::{self, Canvas, FigureError, FONT};
use crate::report::thousands;
use crate::trade::{self, SceneSpec};
use clap::Args;
use glam::Vec3;
use pentagrid::direction::Spherical;
use pentagrid::scene::{Probe, Scene};
use pentagrid::{
    CellEntry, ConfigError, Conversion, DirectionWindow, Grid, Particles, Pipeline, PlaneEntry,
    PoolEntry, PositionEntry, Settings, StepError, StepStats, Storage, Strategy,
};
use pentagrid_scenarios::{game, room};
use plotters::prelude::*;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The header of `ablation.csv`.
pub const CSV_HEADER: &str =
    "scene,layers,particles,exact_tests,collisions,tests_per_collision,ideal_tests,time_ms,speedup";

/// Most hits resolved per particle per step, in every row and the reference.
pub const MAX_BOUNCES: u32 = 4;

/// Timed steps per row (the median counts).
pub const SAMPLES: usize = 9;

/// Timed steps per row with `--quick`.
pub const QUICK_SAMPLES: usize = 3;

/// Directions per side of the lattice `ideal_tests` casts over a direction cell.
pub const LATTICE: usize = 9;

/// Particles of the game and dense snapshots.
pub const GAME_PARTICLES: usize = 200_000;

/// The scenes, in order.
pub const SCENES: [&str; 7] = [
    "paper",
    "rain",
    "sparks",
    "containment",
    "game",
    "dense",
    "room",
];

/// Cell-table slots and pool entries of every accelerated row (enough that no scene's cells
/// overflow them).
const CELL_SLOTS: usize = 1 << 17;
const POOL_ENTRIES: usize = 1 << 21;

/// Options of `ablate`.
#[derive(Debug, Args)]
pub struct AblateArgs {
    /// Directory ablation.csv and ablation.png are written into (created if needed).
    #[arg(long, short = 'o', value_name = "DIR", default_value = "out/ablate")]
    pub out: PathBuf,
    /// Fewer timed steps per row (the same scenes and particles).
    #[arg(long)]
    pub quick: bool,
    /// Hand the rows with 5-D cells each particle's direction angles
    /// (`Particles::with_angles`, the grid's own angles of the state's velocities, computed
    /// before the timed steps, as an effect that keeps its angles would have them): the
    /// same rows, counts and bits, their times with carried angles.
    #[arg(long)]
    pub carried_angles: bool,
    /// Divide every scene's particles by N (for tests; the figures are not comparable).
    #[arg(long, hide = true, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub particle_divisor: u32,
}

/// The layers of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layers {
    /// The position table, then the exact test against every object within reach of the
    /// position cell (a uniform grid).
    Position,
    /// [`Layers::Position`] and the nearest-object shortcut.
    Nearest,
    /// [`Layers::Nearest`] and the plane table.
    Planes,
    /// [`Layers::Planes`] and the 5-D cells: the default.
    Full,
    /// The position table and the 5-D cells alone: the paper's method.
    Paper,
    /// The reference brute force.
    Brute,
}

impl Layers {
    /// The accelerated rows, in order.
    pub const ACCELERATED: [Layers; 5] = [
        Layers::Position,
        Layers::Nearest,
        Layers::Planes,
        Layers::Full,
        Layers::Paper,
    ];

    /// The row's `layers` field.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Layers::Position => "position",
            Layers::Nearest => "position+nearest",
            Layers::Planes => "position+nearest+planes",
            Layers::Full => "position+nearest+planes+5d",
            Layers::Paper => "position+5d(paper)",
            Layers::Brute => "brute",
        }
    }

    fn settings(self) -> Result<Settings, ConfigError> {
        let cells = matches!(self, Layers::Full | Layers::Paper);
        let shortcut = matches!(self, Layers::Nearest | Layers::Planes | Layers::Full);
        Ok(Settings::conservative(MAX_BOUNCES)?
            .with_strategy(Strategy::Grid)
            .with_nearest_shortcut(shortcut)
            .with_cells(cells))
    }

    fn cells(self) -> bool {
        matches!(self, Layers::Full | Layers::Paper)
    }

    fn planes(self) -> bool {
        matches!(self, Layers::Planes | Layers::Full)
    }
}

/// One row of `ablation.csv`.
#[derive(Debug, Clone)]
pub struct Row {
    /// Scene name.
    pub scene: &'static str,
    /// Layers.
    pub layers: Layers,
    /// The step's counters.
    pub stats: StepStats,
    /// The scene's `ideal_tests`.
    pub ideal_tests: u64,
    /// Median step time, ms.
    pub time_ms: f64,
    /// The brute force's median step time on the same state, ms.
    pub brute_ms: f64,
}

impl Row {
    /// Exact tests per colliding particle (0 without collisions).
    #[must_use]
    pub fn tests_per_collision(&self) -> f64 {
        if self.stats.collisions == 0 {
            0.0
        } else {
            self.stats.object_tests as f64 / self.stats.collisions as f64
        }
    }

    /// Brute-force time over the row's.
    #[must_use]
    pub fn speedup(&self) -> f64 {
        if self.time_ms > 0.0 {
            self.brute_ms / self.time_ms
        } else {
            0.0
        }
    }

    /// Fraction of the particles the 5-D layer decided (culled, or listed for the exact test).
    #[must_use]
    pub fn share_5d(&self) -> f64 {
        let n = self.stats.particles.max(1) as f64;
        (self.stats.culled + self.stats.candidates) as f64 / n
    }

    /// The row as a CSV line (no newline).
    #[must_use]
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{:.3},{},{:.3},{:.2}",
            self.scene,
            self.layers.label(),
            self.stats.particles,
            self.stats.object_tests,
            self.stats.collisions,
            self.tests_per_collision(),
            self.ideal_tests,
            self.time_ms,
            self.speedup()
        )
    }
}

/// A measured scene.
#[derive(Debug, Clone)]
pub struct SceneInfo {
    /// Name.
    pub name: &'static str,
    /// One line about it.
    pub description: String,
    /// Objects.
    pub objects: usize,
}

/// The whole ablation.
#[derive(Debug, Default)]
pub struct Ablation {
    /// Scenes in order.
    pub scenes: Vec<SceneInfo>,
    /// Rows, scene by scene, in [`Layers::ACCELERATED`] order then brute.
    pub rows: Vec<Row>,
}

impl Ablation {
    fn row(&self, scene: &str, layers: Layers) -> Option<&Row> {
        self.rows
            .iter()
            .find(|r| r.scene == scene && r.layers == layers)
    }

    /// Time without the 5-D layer over time with it, on `scene`.
    #[must_use]
    pub fn gain_5d(&self, scene: &str) -> Option<f64> {
        let (off, on) = (
            self.row(scene, Layers::Planes)?,
            self.row(scene, Layers::Full)?,
        );
        (on.time_ms > 0.0).then(|| off.time_ms / on.time_ms)
    }

    /// The scene where the 5-D layer gains most: name, gain, share.
    #[must_use]
    pub fn best_5d(&self) -> Option<(&'static str, f64, f64)> {
        self.scenes
            .iter()
            .filter_map(|s| {
                let g = self.gain_5d(s.name)?;
                Some((s.name, g, self.row(s.name, Layers::Full)?.share_5d()))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// `ablation.csv`.
    #[must_use]
    pub fn csv(&self) -> String {
        let mut s = String::from(CSV_HEADER);
        s.push('\n');
        for r in &self.rows {
            s.push_str(&r.csv());
            s.push('\n');
        }
        s
    }

    /// The summary line.
    #[must_use]
    pub fn summary_line(&self) -> String {
        let (gain, share) = self.best_5d().map_or((0.0, 0.0), |b| (b.1, b.2));
        let paper = self
            .row("paper", Layers::Paper)
            .map_or(0.0, Row::tests_per_collision);
        format!(
            "summary: scenes={} best_5d_gain={gain:.2} best_5d_share={share:.2} paper_tests_per_collision={paper:.2}",
            self.scenes.len()
        )
    }

    /// A readable table of one scene.
    #[must_use]
    pub fn table_text(&self, scene: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "  {:<28} {:>10} {:>11} {:>10} {:>8} {:>10} {:>7} {:>10} {:>8}",
            "layers",
            "particles",
            "exact tests",
            "collisions",
            "tests/c",
            "ideal",
            "5d",
            "time ms",
            "speedup"
        );
        for r in self.rows.iter().filter(|r| r.scene == scene) {
            let share = if matches!(r.layers, Layers::Full | Layers::Paper) {
                format!("{:.1}%", 100.0 * r.share_5d())
            } else {
                "-".into()
            };
            let _ = writeln!(
                s,
                "  {:<28} {:>10} {:>11} {:>10} {:>8.2} {:>10} {:>7} {:>10.3} {:>7.2}x",
                r.layers.label(),
                thousands(r.stats.particles),
                thousands(r.stats.object_tests),
                thousands(r.stats.collisions),
                r.tests_per_collision(),
                thousands(r.ideal_tests),
                share,
                r.time_ms,
                r.speedup()
            );
        }
        if let Some(g) = self.gain_5d(scene) {
            let _ = writeln!(
                s,
                "  5-D layer: {g:.2}x (time without it over time with it)"
            );
        }
        s
    }
}

/// Why an ablation failed.
#[derive(Debug)]
pub enum AblateError {
    /// The core rejected a configuration.
    Config(ConfigError),
    /// A step failed.
    Step(StepError),
    /// A conservative row's particles differ from the reference's.
    Differs(String),
}

impl std::fmt::Display for AblateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AblateError::Config(e) => write!(f, "configuration rejected: {e:?}"),
            AblateError::Step(e) => write!(f, "step failed: {e:?}"),
            AblateError::Differs(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for AblateError {}

impl From<ConfigError> for AblateError {
    fn from(e: ConfigError) -> Self {
        AblateError::Config(e)
    }
}

impl From<StepError> for AblateError {
    fn from(e: StepError) -> Self {
        AblateError::Step(e)
    }
}

/// A scene's measured state.
struct Case<'s, S> {
    name: &'static str,
    description: String,
    scene: &'s S,
    dt: f32,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
}

/// The state of a sweep scene in its last frame: the reference runs the frames before.
fn spec_state<S: Scene + Sync>(
    spec: &SceneSpec<S>,
    divisor: usize,
) -> Result<(Vec<Vec3>, Vec<Vec3>), StepError> {
    let mut emitters = spec.emitters.clone();
    for e in &mut emitters {
        e.per_frame = (e.per_frame / divisor.max(1)).max(1);
    }
    let mut population = Population::new(emitters);
    for frame in 0..spec.frames {
        population.advance();
        if frame + 1 < spec.frames {
            pentagrid::reference::step(
                &spec.scene,
                &mut Particles::new(&mut population.position, &mut population.velocity)?,
                spec.dt,
                &Settings::default().with_max_bounces(MAX_BOUNCES),
            )?;
        }
    }
    Ok((population.position, population.velocity))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

/// The scene's `ideal_tests` on `grid` (see the module docs). Parallel over particles.
fn ideal_tests<
    S: Scene + Sync,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    case: &Case<'_, S>,
    grid: &Grid<NX, NY, NZ, NU, NV>,
) -> u64 {
    let window = grid.window();
    let frame = *window.frame();
    let daz = 2.0 * window.azimuth_half() / NU as f32;
    let del = 2.0 * window.elevation_half() / NV as f32;
    let scene = case.scene;
    let dt = case.dt;
    (0..case.position.len())
        .into_par_iter()
        .filter(|&i| {
            let (p, v) = (case.position[i], case.velocity[i]);
            let d = v * dt;
            let travel = d.length();
            if !(p.is_finite() && d.is_finite()) || travel == 0.0 {
                return false;
            }
            // The objects within reach at all (a margin for the bounds' rounding).
            let pad = 1.0e-4 * (1.0 + p.abs().max_element() + travel);
            let near: Vec<usize> = (0..scene.len())
                .filter(|&k| {
                    // NaN reads "within reach".
                    let b = scene.point_distance_bound(k, p) - pad;
                    b.is_nan() || b <= travel
                })
                .collect();
            if near.is_empty() {
                return false;
            }
            let hits = |dir: Vec3| {
                near.iter()
                    .any(|&k| scene.cast(k, p, dir, 1.0, Probe::POINT).is_some())
            };
            if hits(d) {
                return true;
            }
            let Some(dc) = grid.direction_cell(v) else {
                return true; // outside the window: every culling tests it
            };
            let (iu, iv) = ((dc as usize % NU) as f32, (dc as usize / NU) as f32);
            let (az0, el0) = (
                -window.azimuth_half() + iu * daz,
                -window.elevation_half() + iv * del,
            );
            let last = (LATTICE - 1) as f32;
            (0..LATTICE * LATTICE).any(|j| {
                let s = Spherical {
                    azimuth: az0 + daz * (j % LATTICE) as f32 / last,
                    elevation: el0 + del * (j / LATTICE) as f32 / last,
                };
                let u = frame.from_spherical(s, Conversion::Precise);
                hits(u.normalize_or_zero() * travel)
            })
        })
        .count() as u64
}

/// The particles as one view, with `angles` unless empty.
fn view<'p>(
    pos: &'p mut [Vec3],
    vel: &'p mut [Vec3],
    angles: &'p [Spherical],
) -> Result<Particles<'p>, StepError> {
    let parts = Particles::new(pos, vel)?;
    if angles.is_empty() {
        Ok(parts)
    } else {
        parts.with_angles(angles)
    }
}

/// Measure every row of one scene on grid `NX × … × NV` over `bounds`.
#[allow(clippy::too_many_arguments)]
fn measure<
    S: Scene + Sync,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    case: &Case<'_, S>,
    bounds: pentagrid::Aabb,
    base: Vec3,
    samples: usize,
    carried: bool,
    ablation: &mut Ablation,
) -> Result<(), AblateError> {
    let grid =
        Grid::<NX, NY, NZ, NU, NV>::new(bounds, DirectionWindow::full(base)?, Conversion::Fast)?;
    let angles: Vec<Spherical> = if carried {
        case.velocity.iter().map(|&v| grid.angles(v)).collect()
    } else {
        Vec::new()
    };
    let ideal = ideal_tests(case, &grid);
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    // The reference: its bits, its counters, its median time.
    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    let (mut ref_pos, mut ref_vel) = (case.position.clone(), case.velocity.clone());
    let reference = pentagrid::reference::step(
        case.scene,
        &mut Particles::new(&mut ref_pos, &mut ref_vel)?,
        case.dt,
        &exact,
    )?;
    let mut times = Vec::with_capacity(samples);
    for _ in 0..samples {
        pos.clone_from(&case.position);
        vel.clone_from(&case.velocity);
        let t = Instant::now();
        pentagrid::reference::step(
            case.scene,
            &mut Particles::new(&mut pos, &mut vel)?,
            case.dt,
            &exact,
        )?;
        times.push(t.elapsed().as_secs_f64() * 1.0e3);
    }
    let brute_ms = median(times);
    for layers in Layers::ACCELERATED {
        let mut near = vec![PositionEntry::EMPTY; Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS];
        let mut cells: Vec<CellEntry> = (0..CELL_SLOTS).map(|_| CellEntry::EMPTY).collect();
        let mut pool = vec![PoolEntry::EMPTY; POOL_ENTRIES];
        let mut planes = vec![PlaneEntry::EMPTY; Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS];
        let storage = Storage::new(&mut near, &mut cells, &mut pool);
        let storage = if layers.planes() {
            storage.with_planes(&mut planes)
        } else {
            storage
        };
        let mut pipeline = Pipeline::new(grid, case.scene, layers.settings()?, storage)?;
        let angles = if layers.cells() { &angles[..] } else { &[] };
        // The first step fills the tables; its counters are the row's.
        pos.clone_from(&case.position);
        vel.clone_from(&case.velocity);
        let stats = pipeline.step(&mut view(&mut pos, &mut vel, angles)?, case.dt)?;
        let differ = (0..pos.len())
            .filter(|&i| bits(pos[i]) != bits(ref_pos[i]) || bits(vel[i]) != bits(ref_vel[i]))
            .count();
        if differ > 0 {
            return Err(AblateError::Differs(format!(
                "scene {}, layers {}: {differ} particles differ from the reference",
                case.name,
                layers.label()
            )));
        }
        let mut times = Vec::with_capacity(samples);
        for _ in 0..samples {
            pos.clone_from(&case.position);
            vel.clone_from(&case.velocity);
            let mut parts = view(&mut pos, &mut vel, angles)?;
            let t = Instant::now();
            pipeline.step(&mut parts, case.dt)?;
            times.push(t.elapsed().as_secs_f64() * 1.0e3);
        }
        ablation.rows.push(Row {
            scene: case.name,
            layers,
            stats,
            ideal_tests: ideal,
            time_ms: median(times),
            brute_ms,
        });
    }
    ablation.rows.push(Row {
        scene: case.name,
        layers: Layers::Brute,
        stats: reference,
        ideal_tests: ideal,
        time_ms: brute_ms,
        brute_ms,
    });
    ablation.scenes.push(SceneInfo {
        name: case.name,
        description: case.description.clone(),
        objects: case.scene.len(),
    });
    Ok(())
}

/// A sweep scene, measured on the paper's resolution (16³ × 32×16).
fn sweep_scene<S: Scene + Sync>(
    spec: &SceneSpec<S>,
    samples: usize,
    divisor: usize,
    carried: bool,
    ablation: &mut Ablation,
) -> Result<(), AblateError> {
    let (position, velocity) = spec_state(spec, divisor)?;
    let case = Case {
        name: spec.name,
        description: format!("{}; frame {}", spec.description, spec.frames),
        scene: &spec.scene,
        dt: spec.dt,
        position,
        velocity,
    };
    measure::<S, 16, 16, 16, 32, 16>(&case, spec.bounds, spec.base, samples, carried, ablation)
}

/// The room scene ([`pentagrid_scenarios::room`]) as a sweep scene.
fn room_scene() -> SceneSpec<room::RoomScene> {
    SceneSpec {
        name: "room",
        description: "sparks at 40-60 m/s, 1.3-2 m a step, through a closed room of 300 small spheres (306 objects), 4,000 a frame, dt 1/30",
        scene: room::scene(),
        bounds: room::bounds(),
        base: Vec3::X,
        dt: room::DT,
        frames: room::FRAMES,
        emitters: room::emitters(),
        container: None,
    }
}

/// Run the ablation over every scene of [`SCENES`] with `samples` timed steps per row and
/// every scene's particles divided by `divisor` (1: the scenes as documented); `done` sees
/// each scene's result as it ends.
///
/// Errors: a configuration the core rejects, a failed step, or a row whose bits differ
/// from the reference's (the core would be wrong).
pub fn run(
    samples: usize,
    divisor: usize,
    done: impl FnMut(&Ablation),
) -> Result<Ablation, AblateError> {
    run_with(samples, divisor, false, done)
}

/// [`run`], the rows with 5-D cells handed each particle's angles when `carried`
/// (`pentagrid ablate --carried-angles`).
pub fn run_with(
    samples: usize,
    divisor: usize,
    carried: bool,
    mut done: impl FnMut(&Ablation),
) -> Result<Ablation, AblateError> {
    let (samples, divisor) = (samples.max(1), divisor.max(1));
    let mut a = Ablation::default();
    sweep_scene(&trade::paper_scene(), samples, divisor, carried, &mut a)?;
    done(&a);
    sweep_scene(&trade::rain_scene(), samples, divisor, carried, &mut a)?;
    done(&a);
    sweep_scene(&trade::sparks_scene(), samples, divisor, carried, &mut a)?;
    done(&a);
    sweep_scene(
        &trade::containment_scene(),
        samples,
        divisor,
        carried,
        &mut a,
    )?;
    done(&a);
    let game_particles = (GAME_PARTICLES / divisor).max(1);
    let mut rock = game::Rock::new();
    let scene = game::scene(&mut rock);
    for (name, state) in [
        (
            "game",
            game::particles(&scene, game_particles, game::PARTICLE_SEED),
        ),
        (
            "dense",
            game::dense(&scene, game_particles, game::PARTICLE_SEED),
        ),
    ] {
        let description = if name == "game" {
            "the game scene (64 objects of five kinds), a snapshot of rain, a fountain and smoke, most far from every object"
        } else {
            "the game scene's objects with every particle within 0.4 m of one, at 1-5 m/s in random directions"
        };
        let case = Case {
            name,
            description: description.into(),
            scene: &scene,
            dt: game::DT,
            position: state.position,
            velocity: state.velocity,
        };
        measure::<_, 32, 32, 32, 32, 16>(&case, game::bounds(), Vec3::Y, samples, carried, &mut a)?;
        done(&a);
    }
    sweep_scene(&room_scene(), samples, divisor, carried, &mut a)?;
    done(&a);
    Ok(a)
}

/// Draw `ablation.png`: per scene, the speed-up over brute force of each accelerated row.
///
/// Errors: drawing or writing the file failed.
pub fn chart(path: &Path, a: &Ablation) -> Result<(), FigureError> {
    use figures::err;
    let (w, h) = (1400u32, 800u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = Canvas::new(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let n = a.scenes.len().max(1);
        let top = a.rows.iter().map(Row::speedup).fold(1.0f64, f64::max) * 3.0;
        let floor = a
            .rows
            .iter()
            .map(Row::speedup)
            .filter(|&s| s > 0.0)
            .fold(1.0f64, f64::min)
            * 0.5;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Speed-up over brute force per scene, layers switched on one by one",
                (FONT, 22),
            )
            .margin(16)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n as f64, (floor..top).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("speed-up (brute-force time / row time)")
            .y_label_formatter(&|v| format!("{v:.1}"))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let colors = [
            RGBColor(160, 160, 160),
            RGBColor(31, 119, 180),
            RGBColor(44, 160, 44),
            RGBColor(214, 39, 40),
            RGBColor(148, 103, 189),
        ];
        let width = 1.0 / (Layers::ACCELERATED.len() as f64 + 1.0);
        for (j, (layers, color)) in Layers::ACCELERATED.iter().zip(colors).enumerate() {
            let bars: Vec<_> = a
                .scenes
                .iter()
                .enumerate()
                .filter_map(|(i, s)| {
                    let r = a.row(s.name, *layers)?;
                    let x0 = i as f64 + width * (j as f64 + 0.5);
                    Some(Rectangle::new(
                        [(x0, floor), (x0 + width, r.speedup().max(floor))],
                        color.filled(),
                    ))
                })
                .collect();
            chart
                .draw_series(bars)
                .map_err(err)?
                .label(layers.label())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
                });
        }
        chart
            .draw_series(a.scenes.iter().enumerate().map(|(i, s)| {
                Text::new(
                    s.name.to_string(),
                    (i as f64 + 0.35, floor * 1.15),
                    (FONT, 15),
                )
            }))
            .map_err(err)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    figures::save(path, w, h, buf)
}

/// Write `ablation.csv` and `ablation.png` into `out` (created if needed).
///
/// Errors: a message naming the directory or file that could not be written.
pub fn write_outputs(out: &Path, a: &Ablation) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let csv = out.join("ablation.csv");
    std::fs::write(&csv, a.csv()).map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    chart(&out.join("ablation.png"), a).map_err(|e| format!("ablation.png: {e}"))
}

/// Print a line on standard output; a closed pipe is not an error worth a panic.
fn say(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// The `ablate` command: measures every scene, prints each scene's table, writes
/// `ablation.csv` and `ablation.png`; returns the summary line.
pub fn run_command(a: &AblateArgs) -> Result<String, AppError> {
    let samples = if a.quick { QUICK_SAMPLES } else { SAMPLES };
    say(&format!(
        "pentagrid ablate{}: {} scenes, conservative culling in every row (the reference's bits, checked), one thread; time is the median of {samples} steps from the same state",
        if a.quick { " --quick" } else { "" },
        SCENES.len()
    ));
    if a.carried_angles {
        say("the rows with 5-D cells carry each particle's angles (Particles::with_angles)");
    }
    let ablation = run_with(
        samples,
        a.particle_divisor as usize,
        a.carried_angles,
        |s| {
            if let Some(scene) = s.scenes.last() {
                say(&format!(
                    "\nscene {}: {} ({} objects)",
                    scene.name, scene.description, scene.objects
                ));
                say(s.table_text(scene.name).trim_end());
            }
        },
    )
    .map_err(|e| AppError::Failed(e.to_string()))?;
    write_outputs(&a.out, &ablation).map_err(AppError::Failed)?;
    if let Some((scene, gain, share)) = ablation.best_5d() {
        say(&format!(
            "\nthe 5-D layer gains most on {scene}: {gain:.2}x, deciding {:.1}% of its particles",
            100.0 * share
        ));
    }
    say(&format!(
        "wrote {}: ablation.csv, ablation.png",
        a.out.display()
    ));
    Ok(ablation.summary_line())
}
