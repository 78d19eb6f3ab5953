//! `pentagrid trade`: the speed/accuracy trade of the culling settings, measured.
//!
//! A sweep steps four scenes ([`SCENES`]) with many settings at once, from identical
//! states. Every frame the emitters perturb and emit; the brute-force reference
//! ([`pentagrid::reference::step`], through [`reference_step`]) steps a copy of the state
//! (timed); then every accelerated setting steps its own copy of the *same* state (timed,
//! the step alone) and is compared with the reference bit for bit; then the run continues
//! from the reference's state, so every setting sees the same states in every frame. Each
//! setting keeps its own pipeline (and so its own cell table) for the whole run.
//!
//! What each setting is swept over:
//! - **sampled** culling (the paper's method): rays per cone and error factor on the paper's
//!   grid (16³ × 32×16) with the precise conversion; and, at 16 rays and error factor 0.1,
//!   every grid resolution ([`Resolution`]) with both conversions;
//! - **conservative** culling on every grid with both conversions;
//! - **brute** force (the reference itself).
//!
//! The nearest-object shortcut is on (the core's default) in every accelerated setting,
//! and every step resolves up to [`MAX_BOUNCES`] hits.
//!
//! # The figures (`trade.csv`)
//! One row per scene and setting, columns [`CSV_HEADER`]:
//! - `mode`: `sampled`, `conservative` or `brute`;
//! - `rays`, `error_factor`: sampled rows only; `grid` (`NXxNYxNZxNUxNV`) and `conversion`
//!   (`precise`/`fast`): accelerated rows only. A field that does not apply is written
//!   [`NOT_APPLICABLE`] (`-`), always;
//! - `collisions`: particles the setting found colliding, summed over the frames (for
//!   `brute`, the reference's);
//! - `missed`: particles whose position or velocity bits differ from the reference's after
//!   the frame's step, summed over the frames. From the same state the accelerated path gives
//!   the reference's bits to every particle unless its culling skipped an object the
//!   reference hits first, so these are the collisions the culling lost (some of those
//!   particles hit another object instead, so `collisions` drops by less). Always 0 for
//!   `brute` (the reference against itself);
//! - `miss_rate`: `missed` over the reference's collisions in the same frames;
//! - `candidates_per_particle`: exact segment-versus-object tests per particle and frame
//!   ([`StepStats::object_tests`] over the particles stepped); for `brute`, about the
//!   number of objects;
//! - `time_ms`: mean wall-clock time of one frame's step, milliseconds (the accelerated
//!   step alone; for `brute`, the reference step). Each frame's step is measured
//!   [`REPEATS`] times from the same state and the fastest counts, plus the cone building
//!   of the first (see [`Row::time_ms`]);
//! - `speedup`: the reference's total time over the setting's total time, both measured
//!   in the same frames of the same run (1.00 for `brute`).
//!
//! In the containment scene (particles inside a closed box) a missed collision is
//! typically an *escape*: a particle the reference keeps inside that the setting lets
//! through a wall. The printed table counts escapes apart.
//!
//! # The summary line
//! `summary: settings=N scenes=N conservative_missed=N best_sampled_speedup=X.XX`:
//! settings per scene (brute included), scenes, the missed collisions of every conservative
//! row of every scene (0 unless the core is wrong), and the best speed-up of a sampled
//! setting whose miss rate is at most [`BEST_MISS_RATE`] (1e-3) **on the paper scene**
//! (0.00 if none qualifies).

use crate::app::AppError;
use crate::experiment::Population;
use crate::figures::{self, Canvas, FigureError, FONT};
use crate::report::thousands;
use crate::scene_file::Grids;
use clap::Args;
use glam::{Quat, Vec3};
use pentagrid::direction::AngleFrame;
use pentagrid::scene::Scene;
use pentagrid::shape::{Capsule, Cuboid, HalfSpace, Obb};
use pentagrid::{
    Aabb, Collider, ConfigError, Conversion, Culling, DirectionWindow, Grid, GridJob, Particles,
    Pipeline, Response, Settings, StepError, StepStats, Storage, Strategy,
};
use pentagrid_scenarios::scenario::{paper, Plume, Rng};
use pentagrid_std::parallel::{reference_step, ParallelStepper, StepReport};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The header of `trade.csv`.
pub const CSV_HEADER: &str = "scene,mode,rays,error_factor,grid,conversion,collisions,missed,miss_rate,candidates_per_particle,time_ms,speedup";

/// What `trade.csv` holds in a field that does not apply to the row's mode.
pub const NOT_APPLICABLE: &str = "-";

/// Most hits resolved per particle per step, in every setting and the reference.
pub const MAX_BOUNCES: u32 = 4;

/// Measurements of each frame's step per setting in the full and quick sweeps.
pub const REPEATS: usize = 3;

/// Highest miss rate a sampled setting may have to count for `best_sampled_speedup`.
pub const BEST_MISS_RATE: f64 = 1.0e-3;

/// The scenes of a sweep, in order.
pub const SCENES: [&str; 4] = ["paper", "rain", "sparks", "containment"];

/// Options of `trade`.
#[derive(Debug, Args)]
pub struct TradeArgs {
    /// Directory trade.csv and trade.png are written into (created if needed).
    #[arg(long, short = 'o', value_name = "DIR", default_value = "out/trade")]
    pub out: PathBuf,
    /// Fewer settings and 10 frames per scene (every mode and scene still present).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads for every path (0: one per core). Results are the same bits for any
    /// count; only the times change.
    #[arg(long, short = 't', default_value_t = 1, value_name = "T")]
    pub threads: usize,
}

/// A grid resolution compiled into the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resolution {
    /// 8×8×8 positions × 16×8 directions.
    Coarse,
    /// 16×16×16 × 32×16, the paper's.
    Paper,
    /// 32×32×32 × 64×32.
    Fine,
}

impl Resolution {
    /// Every resolution, coarse to fine.
    pub const ALL: [Resolution; 3] = [Resolution::Coarse, Resolution::Paper, Resolution::Fine];

    /// `NXxNYxNZxNUxNV`.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Resolution::Coarse => "8x8x8x16x8",
            Resolution::Paper => "16x16x16x32x16",
            Resolution::Fine => "32x32x32x64x32",
        }
    }

    /// `[NX, NY, NZ, NU, NV]`, one of [`Grids::SIZES`].
    #[must_use]
    pub fn size(self) -> [usize; 5] {
        match self {
            Resolution::Coarse => [8, 8, 8, 16, 8],
            Resolution::Paper => [16, 16, 16, 32, 16],
            Resolution::Fine => [32, 32, 32, 64, 32],
        }
    }

    fn position_cells(self) -> usize {
        let [nx, ny, nz, _, _] = self.size();
        nx * ny * nz
    }

    /// Cell-table slots (the table takes 7/8 of them), sized so that no scene of the
    /// sweep fills it (the coarse grid's 65,536 cells all fit).
    fn cell_slots(self) -> usize {
        match self {
            Resolution::Coarse => 1 << 17,
            Resolution::Paper => 1 << 18,
            Resolution::Fine => 1 << 19,
        }
    }

    fn pool_entries(self) -> usize {
        self.cell_slots() * 2
    }
}

/// How a setting finds collisions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// The paper's sampled cones.
    Sampled {
        /// Rays per cone.
        rays: u32,
        /// Error factor.
        error_factor: f32,
    },
    /// Provable cone bounds.
    Conservative,
    /// Every particle against every object (the reference).
    Brute,
}

/// One point of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    /// Culling method.
    pub method: Method,
    /// Grid and conversion of an accelerated setting (`None` for brute force).
    pub grid: Option<(Resolution, Conversion)>,
}

impl Setting {
    /// A sampled setting.
    #[must_use]
    pub fn sampled(rays: u32, error_factor: f32, grid: Resolution, conversion: Conversion) -> Self {
        Setting {
            method: Method::Sampled { rays, error_factor },
            grid: Some((grid, conversion)),
        }
    }

    /// A conservative setting.
    #[must_use]
    pub fn conservative(grid: Resolution, conversion: Conversion) -> Self {
        Setting {
            method: Method::Conservative,
            grid: Some((grid, conversion)),
        }
    }

    /// Brute force.
    pub const BRUTE: Setting = Setting {
        method: Method::Brute,
        grid: None,
    };

    /// `sampled`, `conservative` or `brute`.
    #[must_use]
    pub fn mode(&self) -> &'static str {
        match self.method {
            Method::Sampled { .. } => "sampled",
            Method::Conservative => "conservative",
            Method::Brute => "brute",
        }
    }

    /// Rays per cone, or `-`.
    #[must_use]
    pub fn rays(&self) -> String {
        match self.method {
            Method::Sampled { rays, .. } => rays.to_string(),
            _ => NOT_APPLICABLE.into(),
        }
    }

    /// Error factor, or `-`.
    #[must_use]
    pub fn error_factor(&self) -> String {
        match self.method {
            Method::Sampled { error_factor, .. } => error_factor.to_string(),
            _ => NOT_APPLICABLE.into(),
        }
    }

    /// Grid label, or `-`.
    #[must_use]
    pub fn grid_label(&self) -> &'static str {
        self.grid.map_or(NOT_APPLICABLE, |(g, _)| g.label())
    }

    /// `precise`, `fast` or `-`.
    #[must_use]
    pub fn conversion_label(&self) -> &'static str {
        match self.grid {
            Some((_, Conversion::Precise)) => "precise",
            Some((_, Conversion::Fast)) => "fast",
            None => NOT_APPLICABLE,
        }
    }

    fn culling(&self) -> Option<Culling> {
        match self.method {
            Method::Sampled { rays, error_factor } => Some(Culling::Sampled { rays, error_factor }),
            Method::Conservative => Some(Culling::Conservative),
            Method::Brute => None,
        }
    }
}

/// What a sweep runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepConfig {
    /// The settings, each run on every scene. Brute force is always measured (it is the
    /// reference) and reported as the last row of each scene whether listed or not.
    pub settings: Vec<Setting>,
    /// Frames per scene instead of each scene's own count (at most that count).
    pub frames: Option<usize>,
    /// Each emitter emits `per_frame / particle_divisor` particles a frame (at least 1).
    pub particle_divisor: usize,
    /// Times each frame's step of each setting (and the reference's) is measured, from the
    /// same state; the fastest counts (see [`Row::time_ms`]).
    pub repeats: usize,
}

impl SweepConfig {
    /// The full sweep: rays {1, 2, 4, 8, 16, 32, 64} × error factor {0, 0.05, 0.1, 0.2,
    /// 0.4} on the paper grid, precise; 16 rays and 0.1 on every grid with both
    /// conversions; conservative on every grid with both conversions; brute force. Every
    /// scene's own frames and particles.
    #[must_use]
    pub fn full() -> SweepConfig {
        SweepConfig::from_parts(
            &[1, 2, 4, 8, 16, 32, 64],
            &[0.0, 0.05, 0.1, 0.2, 0.4],
            &[
                (Resolution::Coarse, Conversion::Precise),
                (Resolution::Coarse, Conversion::Fast),
                (Resolution::Paper, Conversion::Fast),
                (Resolution::Fine, Conversion::Precise),
                (Resolution::Fine, Conversion::Fast),
            ],
            &[
                (Resolution::Coarse, Conversion::Precise),
                (Resolution::Coarse, Conversion::Fast),
                (Resolution::Paper, Conversion::Precise),
                (Resolution::Paper, Conversion::Fast),
                (Resolution::Fine, Conversion::Precise),
                (Resolution::Fine, Conversion::Fast),
            ],
            None,
        )
    }

    /// The quick sweep: rays {1, 4, 16} × error factor {0, 0.1} on the paper grid,
    /// precise; 16 rays and 0.1 on the coarse and fine grids and with the fast conversion;
    /// conservative on every grid (precise) and on the paper grid (fast); brute force; 10
    /// frames per scene.
    #[must_use]
    pub fn quick() -> SweepConfig {
        SweepConfig::from_parts(
            &[1, 4, 16],
            &[0.0, 0.1],
            &[
                (Resolution::Coarse, Conversion::Precise),
                (Resolution::Paper, Conversion::Fast),
                (Resolution::Fine, Conversion::Precise),
            ],
            &[
                (Resolution::Coarse, Conversion::Precise),
                (Resolution::Paper, Conversion::Precise),
                (Resolution::Paper, Conversion::Fast),
                (Resolution::Fine, Conversion::Precise),
            ],
            Some(10),
        )
    }

    /// Sampled `rays × error_factors` on the paper grid (precise); sampled 16 rays, 0.1 on
    /// each of `varied`; conservative on each of `conservative`; brute force.
    #[must_use]
    pub fn from_parts(
        rays: &[u32],
        error_factors: &[f32],
        varied: &[(Resolution, Conversion)],
        conservative: &[(Resolution, Conversion)],
        frames: Option<usize>,
    ) -> SweepConfig {
        let mut settings = Vec::new();
        for &r in rays {
            for &e in error_factors {
                settings.push(Setting::sampled(
                    r,
                    e,
                    Resolution::Paper,
                    Conversion::Precise,
                ));
            }
        }
        for &(g, c) in varied {
            let s = Setting::sampled(16, 0.1, g, c);
            if !settings.contains(&s) {
                settings.push(s);
            }
        }
        for &(g, c) in conservative {
            settings.push(Setting::conservative(g, c));
        }
        settings.push(Setting::BRUTE);
        SweepConfig {
            settings,
            frames,
            particle_divisor: 1,
            repeats: REPEATS,
        }
    }
}

/// One scene and setting of a sweep: the totals over the frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Scene name.
    pub scene: &'static str,
    /// The setting.
    pub setting: Setting,
    /// Frames run.
    pub frames: usize,
    /// Particles the setting found colliding (sum over frames).
    pub collisions: u64,
    /// Particles the reference found colliding (sum over frames).
    pub reference_collisions: u64,
    /// Particles whose bits differ from the reference's (sum over frames).
    pub missed: u64,
    /// Containment scene only: particles outside the container after the setting's step
    /// that the reference kept inside (sum over frames).
    pub escapes: Option<u64>,
    /// The setting's counters, summed over frames.
    pub stats: StepStats,
    /// Total time of the setting's steps, milliseconds. Each frame's step is measured
    /// [`SweepConfig::repeats`] times from the same state, on a fresh copy each time; the
    /// frame counts the fastest, without cone building, plus the cone building of the first
    /// measurement (the only one that meets new cells). The results compared with the
    /// reference are the first measurement's. The minimum keeps other work on a shared
    /// machine out of the figures.
    pub time_ms: f64,
    /// Total time of the reference's steps in the same frames (the fastest of as many
    /// measurements each), milliseconds.
    pub brute_ms: f64,
}

impl Row {
    /// `missed` over the reference's collisions (0 when both are 0).
    #[must_use]
    pub fn miss_rate(&self) -> f64 {
        if self.missed == 0 {
            0.0
        } else {
            self.missed as f64 / self.reference_collisions.max(1) as f64
        }
    }

    /// Exact segment-versus-object tests per particle and frame.
    #[must_use]
    pub fn candidates_per_particle(&self) -> f64 {
        self.stats.object_tests as f64 / self.stats.particles.max(1) as f64
    }

    /// Mean time of one frame's step, milliseconds.
    #[must_use]
    pub fn time_per_frame_ms(&self) -> f64 {
        self.time_ms / self.frames.max(1) as f64
    }

    /// Brute-force time over this setting's time.
    #[must_use]
    pub fn speedup(&self) -> f64 {
        if self.time_ms > 0.0 {
            self.brute_ms / self.time_ms
        } else {
            0.0
        }
    }

    /// The row of `trade.csv` (no line end).
    #[must_use]
    pub fn csv(&self) -> String {
        let s = &self.setting;
        format!(
            "{},{},{},{},{},{},{},{},{:.8},{:.4},{:.4},{:.2}",
            self.scene,
            s.mode(),
            s.rays(),
            s.error_factor(),
            s.grid_label(),
            s.conversion_label(),
            self.collisions,
            self.missed,
            self.miss_rate(),
            self.candidates_per_particle(),
            self.time_per_frame_ms(),
            self.speedup()
        )
    }
}

/// What a scene of the sweep was.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneInfo {
    /// Name.
    pub name: &'static str,
    /// One line describing it.
    pub description: &'static str,
    /// Objects.
    pub objects: usize,
    /// Frames run.
    pub frames: usize,
    /// Particles in the last frame.
    pub particles: usize,
}

/// The result of a sweep.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sweep {
    /// The scenes, in order.
    pub scenes: Vec<SceneInfo>,
    /// Every row: per scene, the settings in order, brute force last.
    pub rows: Vec<Row>,
}

impl Sweep {
    /// The rows of one scene.
    pub fn scene_rows<'s>(&'s self, scene: &'s str) -> impl Iterator<Item = &'s Row> + 's {
        self.rows.iter().filter(move |r| r.scene == scene)
    }

    /// Settings per scene (brute force included).
    #[must_use]
    pub fn settings_per_scene(&self) -> usize {
        self.scenes
            .first()
            .map_or(0, |s| self.scene_rows(s.name).count())
    }

    /// Missed collisions of every conservative row.
    #[must_use]
    pub fn conservative_missed(&self) -> u64 {
        self.rows
            .iter()
            .filter(|r| r.setting.method == Method::Conservative)
            .map(|r| r.missed)
            .sum()
    }

    /// The best speed-up of a sampled setting on the paper scene whose miss rate is at most
    /// [`BEST_MISS_RATE`], and that setting (`None` if none qualifies).
    #[must_use]
    pub fn best_sampled(&self) -> Option<&Row> {
        self.scene_rows("paper")
            .filter(|r| matches!(r.setting.method, Method::Sampled { .. }))
            .filter(|r| r.miss_rate() <= BEST_MISS_RATE)
            .max_by(|a, b| a.speedup().total_cmp(&b.speedup()))
    }

    /// `trade.csv`.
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

    /// `summary: settings=N scenes=N conservative_missed=N best_sampled_speedup=X.XX`.
    #[must_use]
    pub fn summary_line(&self) -> String {
        format!(
            "summary: settings={} scenes={} conservative_missed={} best_sampled_speedup={:.2}",
            self.settings_per_scene(),
            self.scenes.len(),
            self.conservative_missed(),
            self.best_sampled().map_or(0.0, Row::speedup)
        )
    }

    /// One scene's table as text: the columns of `trade.csv` (`tests/p` is
    /// `candidates_per_particle`), escapes for the containment scene, `cells/fr` the cones
    /// built per frame (new 5-D cells), and `*` marking the settings on the Pareto front.
    #[must_use]
    pub fn table_text(&self, scene: &str) -> String {
        let rows: Vec<&Row> = self.scene_rows(scene).collect();
        let front = pareto_front(&rows);
        let escapes = rows.iter().any(|r| r.escapes.is_some());
        let mut s = String::new();
        let _ = write!(
            s,
            "{:<12} {:>4} {:>5} {:>14} {:>7} {:>10} {:>8} {:>10}",
            "mode", "rays", "e", "grid", "conv", "collisions", "missed", "miss rate"
        );
        if escapes {
            let _ = write!(s, " {:>7}", "escapes");
        }
        let _ = writeln!(
            s,
            " {:>8} {:>9} {:>8} {:>9} {:>5}",
            "tests/p", "cells/fr", "ms/frame", "speed-up", "front"
        );
        for (i, r) in rows.iter().enumerate() {
            let st = &r.setting;
            let _ = write!(
                s,
                "{:<12} {:>4} {:>5} {:>14} {:>7} {:>10} {:>8} {:>10.2e}",
                st.mode(),
                st.rays(),
                st.error_factor(),
                st.grid_label(),
                st.conversion_label(),
                thousands(r.collisions),
                thousands(r.missed),
                r.miss_rate()
            );
            if escapes {
                let e = r.escapes.map_or_else(|| NOT_APPLICABLE.into(), thousands);
                let _ = write!(s, " {e:>7}");
            }
            let cells = if r.setting.method == Method::Brute {
                NOT_APPLICABLE.to_string()
            } else {
                thousands(r.stats.new_cells / r.frames.max(1) as u64)
            };
            let _ = writeln!(
                s,
                " {:>8.3} {:>8} {:>9.3} {:>7.2}x {:>5}",
                r.candidates_per_particle(),
                cells,
                r.time_per_frame_ms(),
                r.speedup(),
                if front.contains(&i) { "*" } else { "" }
            );
        }
        let full: Vec<u64> = rows
            .iter()
            .map(|r| r.stats.over_capacity + r.stats.pool_overflows)
            .filter(|&n| n > 0)
            .collect();
        if let Some(most) = full.iter().max() {
            let _ = writeln!(
                s,
                "note: a table filled up in {} settings (up to {} particle steps tested against every object)",
                full.len(),
                thousands(*most)
            );
        }
        s
    }
}

/// Indices (into `rows`) of the Pareto front: the rows no other row beats on both miss rate
/// (lower or equal) and speed-up (higher or equal, one of them strictly). Ordered by miss
/// rate.
#[must_use]
pub fn pareto_front(rows: &[&Row]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| {
        rows[a]
            .miss_rate()
            .total_cmp(&rows[b].miss_rate())
            .then(rows[b].speedup().total_cmp(&rows[a].speedup()))
    });
    let mut front = Vec::new();
    let mut best = f64::NEG_INFINITY;
    for i in order {
        if rows[i].speedup() > best {
            best = rows[i].speedup();
            front.push(i);
        }
    }
    front
}

/// Why a sweep failed.
#[derive(Debug)]
pub enum TradeError {
    /// A setting the core rejects.
    Config(ConfigError),
    /// A step failed.
    Step(StepError),
}

impl std::fmt::Display for TradeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TradeError::Config(e) => write!(f, "invalid setting: {e}"),
            TradeError::Step(e) => write!(f, "step failed: {e}"),
        }
    }
}

impl std::error::Error for TradeError {}

impl From<ConfigError> for TradeError {
    fn from(e: ConfigError) -> Self {
        TradeError::Config(e)
    }
}

impl From<StepError> for TradeError {
    fn from(e: StepError) -> Self {
        TradeError::Step(e)
    }
}

/// A scene of the sweep: objects, emitters, grid bounds and time step.
pub(crate) struct SceneSpec<S> {
    pub(crate) name: &'static str,
    pub(crate) description: &'static str,
    pub(crate) scene: S,
    pub(crate) bounds: Aabb,
    /// Base direction of the (full) direction window.
    pub(crate) base: Vec3,
    pub(crate) dt: f32,
    pub(crate) frames: usize,
    pub(crate) emitters: Vec<Plume>,
    /// The closed box the particles must stay in (containment scene).
    pub(crate) container: Option<Aabb>,
}

fn response(restitution: f32, friction: f32) -> Response {
    Response::new(restitution, friction).expect("valid response")
}

fn plume_towards(seed: u64, origin: Vec3, target: Vec3, per_frame: usize) -> Plume {
    let base = (target - origin).normalize();
    Plume {
        rng: Rng::new(seed),
        frame: AngleFrame::with_base(base).expect("valid frame"),
        origin,
        radius: 0.2,
        speed: (30.0, 45.0),
        spread: 0.1,
        jitter: 0.01,
        recenter: 0.0,
        per_frame,
        conversion: Conversion::Fast,
    }
}

/// The paper's experiment: smoke rising under a sphere, over the ground.
pub(crate) fn paper_scene() -> SceneSpec<pentagrid_scenarios::scenario::PaperScene> {
    SceneSpec {
        name: "paper",
        description: "the paper's smoke plume under a sphere over the ground (2 objects), 5,000 particles a frame, dt 0.1",
        scene: paper::scene(),
        bounds: paper::bounds(),
        base: Vec3::Y,
        dt: paper::DT,
        frames: paper::FRAMES,
        emitters: vec![paper::plume()],
        container: None,
    }
}

pub(crate) type RainScene = (
    [Collider<Cuboid>; 4],
    [Collider<Obb>; 3],
    [Collider<HalfSpace>; 1],
);

/// Rain on two houses with tilted roofs, a shed, a thin wall, an awning and the ground.
pub(crate) fn rain_scene() -> SceneSpec<RainScene> {
    let wall = response(0.1, 0.3);
    let cuboid = |min: Vec3, max: Vec3| {
        Collider::new(Cuboid::from_corners(min, max).expect("valid box"), wall)
    };
    let obb = |center: Vec3, half: Vec3, rotation: Quat| {
        Collider::new(
            Obb::oriented(center, half, rotation).expect("valid box"),
            wall,
        )
    };
    let scene = (
        [
            cuboid(Vec3::new(-9.0, 0.0, -5.0), Vec3::new(-3.0, 4.0, 3.0)),
            cuboid(Vec3::new(2.0, 0.0, 4.0), Vec3::new(8.0, 3.0, 10.0)),
            cuboid(Vec3::new(4.0, 0.0, -10.0), Vec3::new(7.0, 2.5, -6.0)),
            cuboid(Vec3::new(-12.0, 0.0, 8.0), Vec3::new(-2.0, 1.5, 8.4)),
        ],
        [
            obb(
                Vec3::new(-6.0, 4.6, -1.0),
                Vec3::new(3.6, 0.15, 4.4),
                Quat::from_rotation_z(20f32.to_radians()),
            ),
            obb(
                Vec3::new(5.0, 3.7, 7.0),
                Vec3::new(3.5, 0.15, 3.6),
                Quat::from_rotation_x(-25f32.to_radians()),
            ),
            obb(
                Vec3::new(0.0, 2.5, -2.0),
                Vec3::new(1.5, 0.05, 1.0),
                Quat::from_axis_angle(Vec3::new(1.0, 0.0, 1.0).normalize(), 30f32.to_radians()),
            ),
        ],
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("valid plane"),
            response(0.1, 0.5),
        )],
    );
    let cloud = Plume {
        rng: Rng::new(7),
        frame: AngleFrame::with_base(Vec3::NEG_Y).expect("valid frame"),
        origin: Vec3::new(0.0, 9.0, 0.0),
        radius: 14.0,
        speed: (9.0, 11.0),
        spread: 0.08,
        jitter: 0.02,
        recenter: 0.1,
        per_frame: 4_000,
        conversion: Conversion::Fast,
    };
    SceneSpec {
        name: "rain",
        description: "rain on four boxes, three oriented boxes and the ground (8 objects), 4,000 drops a frame at 9-11 m/s, dt 0.05",
        scene,
        bounds: Aabb::new(Vec3::new(-16.0, -1.0, -16.0), Vec3::new(16.0, 15.0, 16.0)),
        base: Vec3::NEG_Y,
        dt: 0.05,
        frames: 40,
        emitters: vec![cloud],
        container: None,
    }
}

pub(crate) type SparksScene = (
    [Collider<Cuboid>; 2],
    [Collider<Obb>; 1],
    [Collider<Capsule>; 2],
    [Collider<HalfSpace>; 1],
);

/// Fast sparks fired at the edges and corners of thin plates and at two capsules.
pub(crate) fn sparks_scene() -> SceneSpec<SparksScene> {
    let metal = response(0.6, 0.1);
    let fin_rotation = Quat::from_rotation_y(35f32.to_radians());
    let fin_center = Vec3::new(-4.0, 3.0, -3.0);
    let fin_half = Vec3::new(1.5, 1.5, 0.04);
    let scene = (
        [
            // A thin horizontal plate and a thin vertical one.
            Collider::new(
                Cuboid::new(Vec3::new(0.0, 4.0, 0.0), Vec3::new(2.0, 0.04, 1.5))
                    .expect("valid box"),
                metal,
            ),
            Collider::new(
                Cuboid::new(Vec3::new(5.0, 3.0, -3.0), Vec3::new(0.04, 2.0, 1.5))
                    .expect("valid box"),
                metal,
            ),
        ],
        [Collider::new(
            Obb::oriented(fin_center, fin_half, fin_rotation).expect("valid box"),
            metal,
        )],
        [
            Collider::new(
                Capsule::new(Vec3::new(-3.0, 1.0, 3.0), Vec3::new(-3.0, 6.0, 3.0), 0.25)
                    .expect("valid capsule"),
                metal,
            ),
            Collider::new(
                Capsule::new(Vec3::new(1.0, 7.0, -4.0), Vec3::new(6.0, 7.0, -1.0), 0.2)
                    .expect("valid capsule"),
                metal,
            ),
        ],
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("valid plane"),
            response(0.3, 0.4),
        )],
    );
    let fin_corner = fin_center + fin_rotation * fin_half * Vec3::new(1.0, 1.0, 0.0);
    let emitters = vec![
        // The horizontal plate's corner, then the middle of its far edge.
        plume_towards(11, Vec3::new(8.0, 2.0, 8.0), Vec3::new(2.0, 4.0, 1.5), 700),
        plume_towards(
            12,
            Vec3::new(0.0, 1.0, -9.0),
            Vec3::new(0.0, 4.0, -1.5),
            700,
        ),
        // The vertical plate's top edge.
        plume_towards(
            13,
            Vec3::new(10.0, 8.0, 3.0),
            Vec3::new(5.0, 5.0, -3.0),
            700,
        ),
        // The oriented fin's upper corner.
        plume_towards(14, Vec3::new(-9.0, 6.0, -9.0), fin_corner, 700),
        // The upright capsule and the slanted bar.
        plume_towards(
            15,
            Vec3::new(-9.0, 3.0, 8.0),
            Vec3::new(-3.0, 3.5, 3.0),
            700,
        ),
        plume_towards(16, Vec3::new(3.0, 2.0, 6.0), Vec3::new(3.5, 7.0, -2.5), 700),
    ];
    SceneSpec {
        name: "sparks",
        description: "sparks at 30-45 m/s fired at thin plates' edges and corners and at two capsules, over the ground (6 objects), 4,200 a frame, dt 1/30",
        scene,
        bounds: Aabb::new(Vec3::new(-12.0, -1.0, -12.0), Vec3::new(12.0, 15.0, 12.0)),
        base: Vec3::X,
        dt: 1.0 / 30.0,
        frames: 30,
        emitters,
        container: None,
    }
}

/// Half-width of the containment scene's box.
const BOX_HALF: f32 = 5.0;

/// Fast particles bouncing inside a closed box made of six inward half-spaces.
pub(crate) fn containment_scene() -> SceneSpec<[Collider<HalfSpace>; 6]> {
    let bouncy = response(0.9, 0.0);
    let wall = |axis: Vec3| {
        // Solid outside the box: the normal points inwards.
        Collider::new(
            HalfSpace::new(axis * BOX_HALF, -axis).expect("valid plane"),
            bouncy,
        )
    };
    let scene = [
        wall(Vec3::X),
        wall(Vec3::NEG_X),
        wall(Vec3::Y),
        wall(Vec3::NEG_Y),
        wall(Vec3::Z),
        wall(Vec3::NEG_Z),
    ];
    let burst = Plume {
        rng: Rng::new(2024),
        frame: AngleFrame::with_base(Vec3::Y).expect("valid frame"),
        origin: Vec3::ZERO,
        radius: 3.0,
        speed: (30.0, 50.0),
        spread: 3.0,
        jitter: 0.05,
        recenter: 0.0,
        per_frame: 4_000,
        conversion: Conversion::Fast,
    };
    let margin = Vec3::splat(BOX_HALF + 0.5);
    SceneSpec {
        name: "containment",
        description: "particles at 30-50 m/s in every direction inside a closed 10 m box of six inward half-spaces, 4,000 a frame, dt 0.02",
        scene,
        bounds: Aabb::new(-margin, margin),
        base: Vec3::Y,
        dt: 0.02,
        frames: 30,
        emitters: vec![burst],
        container: Some(Aabb::new(Vec3::splat(-BOX_HALF), Vec3::splat(BOX_HALF))),
    }
}

/// An accelerated setting's pipeline and stepper, behind one type for every grid.
trait Accelerated {
    fn step(&mut self, particles: &mut Particles<'_>, dt: f32) -> Result<StepReport, StepError>;
}

struct Accel<
    'a,
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
> {
    pipeline: Pipeline<'a, &'a S, NX, NY, NZ, NU, NV>,
    stepper: ParallelStepper,
}

impl<S, const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>
    Accelerated for Accel<'_, S, NX, NY, NZ, NU, NV>
where
    S: Scene + Sync,
{
    fn step(&mut self, particles: &mut Particles<'_>, dt: f32) -> Result<StepReport, StepError> {
        self.stepper.step(&mut self.pipeline, particles, dt)
    }
}

/// A setting's tables.
type Tables = pentagrid::HeapStorage;

/// The tables of a setting's grid.
fn tables(grid: Resolution) -> Tables {
    Tables::new(
        grid.position_cells(),
        grid.cell_slots(),
        grid.pool_entries(),
    )
}

fn accel<
    'a,
    S,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    scene: &'a S,
    bounds: Aabb,
    window: DirectionWindow,
    conversion: Conversion,
    settings: Settings,
    storage: Storage<'a>,
) -> Result<Box<dyn Accelerated + 'a>, ConfigError>
where
    S: Scene + Sync,
{
    let grid = Grid::<NX, NY, NZ, NU, NV>::new(bounds, window, conversion)?;
    Ok(Box::new(Accel {
        pipeline: Pipeline::new(grid, scene, settings, storage)?,
        stepper: ParallelStepper::new(),
    }))
}

fn accelerated<'a, S: Scene + Sync>(
    spec: &'a SceneSpec<S>,
    culling: Culling,
    grid: Resolution,
    conversion: Conversion,
    tables: &'a mut Tables,
) -> Result<Box<dyn Accelerated + 'a>, ConfigError> {
    // The sweep measures the grid's culling modes: the grid, whatever the scene.
    let settings = Settings::new(culling, MAX_BOUNCES)?.with_strategy(Strategy::Grid);
    let window = DirectionWindow::full(spec.base)?;
    let job = Accelerate {
        scene: &spec.scene,
        bounds: spec.bounds,
        window,
        conversion,
        settings,
        storage: tables.as_storage(),
    };
    Grids::run(grid.size(), job)
        .expect("every resolution is compiled in (test `resolutions_are_compiled_in`)")
}

/// [`accel`] at a grid size chosen at run time.
struct Accelerate<'a, S> {
    scene: &'a S,
    bounds: Aabb,
    window: DirectionWindow,
    conversion: Conversion,
    settings: Settings,
    storage: Storage<'a>,
}

impl<'a, S: Scene + Sync> GridJob for Accelerate<'a, S> {
    type Output = Result<Box<dyn Accelerated + 'a>, ConfigError>;

    fn run<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
        self,
    ) -> Self::Output {
        accel::<S, NX, NY, NZ, NU, NV>(
            self.scene,
            self.bounds,
            self.window,
            self.conversion,
            self.settings,
            self.storage,
        )
    }
}

fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1.0e3
}

fn outside(b: &Aabb, p: Vec3) -> bool {
    !(p.cmpge(b.min).all() && p.cmple(b.max).all())
}

/// Sweep one scene on the current rayon pool, appending its rows (brute force last).
fn sweep_scene<S: Scene + Sync>(
    spec: &SceneSpec<S>,
    config: &SweepConfig,
    sweep: &mut Sweep,
) -> Result<(), TradeError> {
    let frames = config
        .frames
        .map_or(spec.frames, |f| f.min(spec.frames))
        .max(1);
    let accelerated_settings: Vec<(Setting, Culling, Resolution, Conversion)> = config
        .settings
        .iter()
        .filter_map(|s| {
            let (g, c) = s.grid?;
            Some((*s, s.culling()?, g, c))
        })
        .collect();
    let mut tables: Vec<Tables> = accelerated_settings
        .iter()
        .map(|&(_, _, g, _)| tables(g))
        .collect();
    let mut runners: Vec<Box<dyn Accelerated + '_>> = accelerated_settings
        .iter()
        .zip(tables.iter_mut())
        .map(|(&(_, culling, g, c), t)| accelerated(spec, culling, g, c, t))
        .collect::<Result<_, _>>()?;
    let new_row = |setting: Setting| Row {
        scene: spec.name,
        setting,
        frames,
        collisions: 0,
        reference_collisions: 0,
        missed: 0,
        escapes: spec.container.map(|_| 0),
        stats: StepStats::default(),
        time_ms: 0.0,
        brute_ms: 0.0,
    };
    let mut rows: Vec<Row> = accelerated_settings
        .iter()
        .map(|&(s, ..)| new_row(s))
        .collect();
    let mut brute = new_row(Setting::BRUTE);

    let mut emitters = spec.emitters.clone();
    for e in &mut emitters {
        e.per_frame = (e.per_frame / config.particle_divisor.max(1)).max(1);
    }
    let mut population = Population::new(emitters);
    let (mut ref_pos, mut ref_vel) = (Vec::new(), Vec::new());
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    let mut brute_ms = 0.0;
    let repeats = config.repeats.max(1);
    let exact = Settings::default().with_max_bounces(MAX_BOUNCES);
    for _ in 0..frames {
        population.advance();
        ref_pos.clone_from(&population.position);
        ref_vel.clone_from(&population.velocity);
        let t = Instant::now();
        let reference = reference_step(
            &spec.scene,
            &mut Particles::new(&mut ref_pos, &mut ref_vel)?,
            spec.dt,
            &exact,
        )?;
        let mut frame_brute_ms = ms(t);
        for _ in 1..repeats {
            pos.clone_from(&population.position);
            vel.clone_from(&population.velocity);
            let t = Instant::now();
            reference_step(
                &spec.scene,
                &mut Particles::new(&mut pos, &mut vel)?,
                spec.dt,
                &exact,
            )?;
            frame_brute_ms = frame_brute_ms.min(ms(t));
        }
        brute_ms += frame_brute_ms;
        brute.stats.merge(&reference);
        brute.collisions += reference.collisions;
        brute.reference_collisions += reference.collisions;
        brute.time_ms += frame_brute_ms;

        for (runner, row) in runners.iter_mut().zip(rows.iter_mut()) {
            let (mut fastest, mut cones) = (f64::INFINITY, 0.0);
            for repeat in 0..repeats {
                pos.clone_from(&population.position);
                vel.clone_from(&population.velocity);
                let report = runner.step(&mut Particles::new(&mut pos, &mut vel)?, spec.dt)?;
                fastest = fastest.min(report.total_ms - report.phases.cones_ms);
                if repeat > 0 {
                    continue;
                }
                // The first step builds the cones of the newly occupied cells; the
                // figures are its own.
                cones = report.phases.cones_ms;
                row.stats.merge(&report.stats);
                row.collisions += report.stats.collisions;
                row.reference_collisions += reference.collisions;
                row.missed += (0..pos.len())
                    .filter(|&i| {
                        bits(pos[i]) != bits(ref_pos[i]) || bits(vel[i]) != bits(ref_vel[i])
                    })
                    .count() as u64;
                if let (Some(c), Some(escapes)) = (&spec.container, row.escapes.as_mut()) {
                    *escapes += (0..pos.len())
                        .filter(|&i| outside(c, pos[i]) && !outside(c, ref_pos[i]))
                        .count() as u64;
                }
            }
            row.time_ms += fastest + cones;
        }
        // Every setting continues from the reference's state.
        std::mem::swap(&mut population.position, &mut ref_pos);
        std::mem::swap(&mut population.velocity, &mut ref_vel);
    }
    for row in rows.iter_mut().chain(std::iter::once(&mut brute)) {
        row.brute_ms = brute_ms;
    }
    sweep.scenes.push(SceneInfo {
        name: spec.name,
        description: spec.description,
        objects: spec.scene.len(),
        frames,
        particles: population.len(),
    });
    sweep.rows.extend(rows);
    sweep.rows.push(brute);
    Ok(())
}

/// Run a sweep over every scene of [`SCENES`] on the current rayon pool; `done` sees each
/// scene's result as it ends.
///
/// Errors: a setting the core rejects, or a failed step.
pub fn run(config: &SweepConfig, mut done: impl FnMut(&Sweep)) -> Result<Sweep, TradeError> {
    let mut sweep = Sweep::default();
    sweep_scene(&paper_scene(), config, &mut sweep)?;
    done(&sweep);
    sweep_scene(&rain_scene(), config, &mut sweep)?;
    done(&sweep);
    sweep_scene(&sparks_scene(), config, &mut sweep)?;
    done(&sweep);
    sweep_scene(&containment_scene(), config, &mut sweep)?;
    done(&sweep);
    Ok(sweep)
}

/// `trade.png`: per scene, miss rate (log scale; a rate of 0 on the bottom line) against
/// speed-up, with the Pareto front (the highest speed-up for a given miss rate) in red.
pub fn chart(path: &Path, sweep: &Sweep) -> Result<(), FigureError> {
    let (w, h) = (1200u32, 1000u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = Canvas::new(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(figures::err)?;
        let root = root
            .titled(
                "Miss rate against speed-up over brute force (Pareto front in red)",
                (FONT, 22),
            )
            .map_err(figures::err)?;
        let rows_count = sweep.scenes.len().div_ceil(2).max(1);
        let panels = root.split_evenly((rows_count, 2));
        for (area, scene) in panels.iter().zip(&sweep.scenes) {
            let rows: Vec<&Row> = sweep.scene_rows(scene.name).collect();
            scene_panel(area, scene.name, &rows)?;
        }
        root.present().map_err(figures::err)?;
    }
    figures::save(path, w, h, buf)
}

/// A legend entry of the chart: label, colour, and which rows it draws.
type MarkerClass = (&'static str, RGBColor, fn(&Row) -> bool);

fn scene_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scene: &str,
    rows: &[&Row],
) -> Result<(), FigureError>
where
    DB::ErrorType: 'static,
{
    use figures::err;
    let smallest = rows
        .iter()
        .map(|r| r.miss_rate())
        .filter(|&m| m > 0.0)
        .fold(f64::INFINITY, f64::min);
    // Zero is drawn on the bottom line, a decade below the smallest rate (or at 1e-6).
    let floor = if smallest.is_finite() {
        10f64.powf(smallest.log10().floor() - 1.0).min(1.0e-6)
    } else {
        1.0e-6
    };
    let y = |r: &Row| r.miss_rate().max(floor);
    let x_max = rows.iter().map(|r| r.speedup()).fold(1.0, f64::max) * 1.15;
    let mut chart = ChartBuilder::on(area)
        .caption(scene, (FONT, 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..x_max, (floor * 0.7..1.0).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("speed-up (brute-force time / setting time)")
        .y_desc("miss rate (missed / collisions)")
        .y_label_formatter(&|v| {
            if (v / floor - 1.0).abs() < 1.0e-6 {
                "0".into()
            } else {
                format!("{v:.0e}")
            }
        })
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    let blue = RGBColor(31, 119, 180);
    let purple = RGBColor(148, 103, 189);
    let green = RGBColor(44, 160, 44);
    let red = RGBColor(214, 39, 40);
    let classes: [MarkerClass; 4] = [
        ("sampled, paper grid, precise", blue, |r| {
            matches!(r.setting.method, Method::Sampled { .. })
                && r.setting.grid == Some((Resolution::Paper, Conversion::Precise))
        }),
        (
            "sampled, 16 rays, e 0.1, other grid/conversion",
            purple,
            |r| {
                matches!(r.setting.method, Method::Sampled { .. })
                    && r.setting.grid != Some((Resolution::Paper, Conversion::Precise))
            },
        ),
        ("conservative", green, |r| {
            r.setting.method == Method::Conservative
        }),
        ("brute force", BLACK, |r| r.setting.method == Method::Brute),
    ];
    for (label, color, member) in classes {
        chart
            .draw_series(
                rows.iter()
                    .filter(|r| member(r))
                    .map(|r| Circle::new((r.speedup(), y(r)), 4, color.filled())),
            )
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
    }
    // The front as a staircase: the best speed-up available at each miss rate.
    let front = pareto_front(rows);
    let mut stairs = Vec::new();
    for (k, &i) in front.iter().enumerate() {
        let r = rows[i];
        stairs.push((r.speedup(), y(r)));
        if let Some(&next) = front.get(k + 1) {
            stairs.push((r.speedup(), y(rows[next])));
        } else {
            stairs.push((r.speedup(), 1.0));
        }
    }
    chart
        .draw_series(LineSeries::new(stairs, red.stroke_width(2)))
        .map_err(err)?
        .label("Pareto front")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], red.stroke_width(2)));
    chart
        .draw_series(front.iter().map(|&i| {
            let r = rows[i];
            Circle::new((r.speedup(), y(r)), 7, red.stroke_width(2))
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
    Ok(())
}

/// Write `trade.csv` and `trade.png` into `out` (created if needed).
///
/// Errors: a message naming the directory or file that could not be written.
pub fn write_outputs(out: &Path, sweep: &Sweep) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let csv = out.join("trade.csv");
    std::fs::write(&csv, sweep.csv())
        .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    chart(&out.join("trade.png"), sweep).map_err(|e| format!("trade.png: {e}"))
}

/// Print a line on standard output; a closed pipe is not an error worth a panic.
fn say(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// The `trade` command: runs the sweep, prints each scene's table, writes `trade.csv` and
/// `trade.png`; returns the summary line.
pub fn run_command(a: &TradeArgs) -> Result<String, AppError> {
    let config = if a.quick {
        SweepConfig::quick()
    } else {
        SweepConfig::full()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()
        .map_err(|e| AppError::Failed(format!("cannot start {} worker threads: {e}", a.threads)))?;
    say(&format!(
        "pentagrid trade{}: {} settings per scene, {} scenes, {} thread(s); times are the step alone, speed-up is brute-force time over the setting's, both from this run",
        if a.quick { " --quick" } else { "" },
        config.settings.len(),
        SCENES.len(),
        pool.current_num_threads()
    ));
    let sweep = pool
        .install(|| {
            run(&config, |s| {
                if let Some(scene) = s.scenes.last() {
                    say(&format!(
                        "\nscene {}: {}; {} frames, {} particles at the end",
                        scene.name,
                        scene.description,
                        scene.frames,
                        thousands(scene.particles as u64)
                    ));
                    say(s.table_text(scene.name).trim_end());
                }
            })
        })
        .map_err(|e| AppError::Failed(e.to_string()))?;
    write_outputs(&a.out, &sweep).map_err(AppError::Failed)?;
    match sweep.best_sampled() {
        Some(r) => say(&format!(
            "\nbest sampled setting on the paper scene with miss rate <= {BEST_MISS_RATE:.0e}: {} rays, e {}, grid {}, {} ({:.2}x, miss rate {:.2e})",
            r.setting.rays(),
            r.setting.error_factor(),
            r.setting.grid_label(),
            r.setting.conversion_label(),
            r.speedup(),
            r.miss_rate()
        )),
        None => say(&format!(
            "\nno sampled setting on the paper scene has a miss rate <= {BEST_MISS_RATE:.0e}"
        )),
    }
    say(&format!("wrote {}: trade.csv, trade.png", a.out.display()));
    Ok(sweep.summary_line())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolutions_are_compiled_in() {
        for r in Resolution::ALL {
            let size = r.size();
            assert!(Grids::SIZES.contains(&size), "{size:?} is not in Grids");
            let label: Vec<String> = size.iter().map(usize::to_string).collect();
            assert_eq!(r.label(), label.join("x"));
        }
    }
}
