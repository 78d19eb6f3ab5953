//! The `pentagrid` program: command-line options, the `paper` and `run` commands, and the
//! files they write.

use crate::bench::{self, BenchOptions};
use crate::experiment::{self, FrameView, Population};
use crate::figures::{self, Camera, RenderInput};
use crate::report::{thousands, FrameReport, Report};
use crate::scene_file::{self, culling_label, SceneConfig, SceneError};
use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;
use pentagrid::scene::Scene;
use pentagrid::shape::AnyShape;
use pentagrid::{
    Conversion, Culling, Grid, GridJob, HeapStorage, Kinematic, KinematicSet, PaperStorage,
    Pipeline, Settings, Strategy,
};
use pentagrid_scenarios::scenario::paper;
use pentagrid_std::parallel::StepMode;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Exit code of a usage error or an invalid scene file.
pub const EXIT_INVALID: i32 = 2;
/// Exit code of a failure while running or writing results.
pub const EXIT_FAILURE: i32 = 1;

/// Frames rendered by `paper` (as the paper's Figure 5).
pub const PAPER_SNAPSHOTS: [usize; 4] = [10, 20, 30, 40];

const AFTER_HELP: &str = "\
Each frame, both paths step the same particle state: the accelerated path (5-D grid) is
timed and its result kept; the brute-force reference (every particle against every object)
steps a copy and is timed. Particles whose bits differ afterwards are the collisions the
accelerated path missed. Both paths use the same worker threads (--threads). Times are
wall-clock milliseconds per frame for the collision step alone (emission and perturbation
are not timed).

The last line printed is
  summary: frames=N particles=N tested=N collisions=N missed=N speedup=X.XX
with the LAST FRAME's figures (Table 1's last row): particles stepped in that frame,
particles given an exact test, particles colliding, particles missed, and the brute-force
time over the 5-D time of that frame.

Exit codes: 0 success, 2 invalid options or scene file (nothing is written), 1 failure
while running or writing.";

/// Particle-versus-scene collision culling with a five-dimensional grid (Steigleder &
/// Laschuk, 1997): reproduce the paper's experiment or run a scene file.
#[derive(Debug, Parser)]
#[command(name = "pentagrid", version, after_long_help = AFTER_HELP, after_help = "Run `pentagrid help <command>` or `--help` for details.")]
pub struct Cli {
    /// What to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Reproduce the paper's experiment: Table 1, Figures 4 and 5.
    ///
    /// A smoke plume rises from below a sphere over a ground plane; 5,000 particles are
    /// emitted per frame (about 200,000 after 40 frames); the grid has 16x16x16 position
    /// cells times 32x16 direction cells. Prints Table 1 (every fifth frame and the last)
    /// beside the paper's published figures, and writes into --out: table1.csv (Table 1's
    /// rows), frames.csv (every frame, same columns), table1.md (ours beside the paper's),
    /// phases.csv and report.json (every counter and the time of each
    /// phase, per frame), fig4.png (time
    /// per frame against particles, ours and the paper's) and fig5-frame10/20/30/40.png
    /// (renders, colliding particles in red).
    #[command(after_long_help = AFTER_HELP)]
    Paper(PaperArgs),
    /// Run a scene file.
    ///
    /// The file (TOML) sets the objects with their response (sphere, plane, box, obb,
    /// capsule, cylinder, heightfield, mesh, csg and the moving kinematic objects; a sphere,
    /// box or obb with inverted = true is a container), the emitters (plume), the grid (size,
    /// bounds, direction window, conversion, table sizes), the culling settings (mode, rays,
    /// error factor, bounces, nearest-object shortcut, strategy), the number of frames and
    /// dt; an invalid file is reported with the field and line, and nothing is written.
    /// Prints Table 1 for the scene and writes into --out: frames.csv (one row per frame, the columns of
    /// table1.csv), phases.csv, report.json, fig4.png and the renders the file's camera.snapshots
    /// list asks for (fig5-frameN.png).
    #[command(after_long_help = AFTER_HELP)]
    Run(RunArgs),
    /// Time the library against the baselines, scene by scene, in one run.
    ///
    /// Scenes: paper (frame 40), containment, game (1,000,000 particles), dense, mesh. Prints,
    /// per scene, the median time per particle of one step for the accelerated path (default
    /// settings), the reference brute force, the scene's tight loop, the parry3d Bvh cast (game, dense), the bare Euler step and, for the game, the
    /// accelerated frame (forces, then the step) and the fused floor (forces and move in one
    /// pass); then the scene's ratios (KEY_vs_brute, KEY_vs_tight, KEY_vs_bvh: the baseline's
    /// time over the accelerated step's; KEY_vs_floor: accelerated over the floor). The last
    /// line is
    ///   summary: paper_vs_tight=X.XX paper_vs_brute=X.XX game_vs_floor=X.XX game_vs_bvh=X.XX dense_vs_bvh=X.XX mesh_vs_brute=X.XX
    /// (game_vs_floor: the game's accelerated frame over the fused floor). Writes no file.
    Bench(BenchArgs),
    /// Measure the speed/accuracy trade of the culling settings.
    ///
    /// Sweeps rays per cone, error factor, grid resolution and conversion (sampled
    /// culling), conservative culling and brute force over four scenes (the paper's plume,
    /// rain on boxes, sparks at thin edges and capsules, particles in a closed box), every
    /// setting stepping the same states. Prints a table per scene and writes into --out
    /// trade.csv (one row per scene and setting) and trade.png (miss rate against speed-up,
    /// with the Pareto front). The last line printed is
    ///   summary: settings=N scenes=N conservative_missed=N best_sampled_speedup=X.XX
    Trade(crate::trade::TradeArgs),
    /// Measure what each layer of the grid buys, scene by scene.
    ///
    /// Steps seven scenes (paper, rain, sparks, containment, game, dense, and room: fast
    /// sparks through a room of 300 small spheres) from the same state with the grid's layers
    /// switched on one by one: the position table alone (then a uniform grid's exact tests),
    /// then with the nearest-object shortcut, the plane table and the 5-D cells (the default),
    /// and the 5-D cells alone behind the position table (the paper's method); every row conservative
    /// (the reference's bits, checked) and timed against the brute force. Prints a table per
    /// scene and writes into --out ablation.csv and ablation.png. The last line printed is
    ///   summary: scenes=N best_5d_gain=X.XX best_5d_share=X.XX paper_tests_per_collision=X.XX
    Ablate(crate::ablate::AblateArgs),
}

/// Options of `bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// A shorter run: the same scenes and particle counts, 3 samples instead of 11.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads (1: the core's single-threaded step; 0: one per core).
    #[arg(long, short = 't', default_value_t = 1, value_name = "T")]
    pub threads: usize,
    /// Game particles, instead of the run's default.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=10_000_000))]
    pub game_particles: Option<u32>,
    /// Particles of the dense, mesh and containment scenes, instead of 200,000.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=10_000_000))]
    pub particles: Option<u32>,
    /// Frames of the paper experiment before timing (5,000 particles each), instead of 40.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=400))]
    pub paper_frames: Option<u32>,
    /// Timed samples per variant, instead of the run's default.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub samples: Option<u32>,
}

/// Options of both commands.
#[derive(Debug, Args)]
pub struct CommonArgs {
    /// Worker threads for both paths (0: one per core). The results are the same bits
    /// for any count; only the times change.
    #[arg(long, short = 't', default_value_t = 1, value_name = "T")]
    pub threads: usize,
    /// Directory the result files are written into (created if needed; files of the same
    /// names are replaced). Default: out/paper for `paper`, out/STEM for `run` (STEM: the scene file's name without extension).
    #[arg(long, short = 'o', value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print only the summary line: no progress bar, no tables. (The progress bar is also
    /// hidden when standard error is not a terminal.)
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Time the exact tests and the fallbacks in passes of their own instead of inside the
    /// classify pass (as the core's own step runs them), so that the phases table and
    /// report.json show them apart. Same results; the 5-D time grows a little.
    #[arg(long)]
    pub phases: bool,
}

impl CommonArgs {
    fn mode(&self) -> StepMode {
        if self.phases {
            StepMode::Phased
        } else {
            StepMode::Fused
        }
    }
}

/// How a cell's cone is tested against the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CullingArg {
    /// The paper's method: rays sampled inside the cone, distances lowered by an error
    /// factor. May miss a collision that falls between rays.
    Sampled,
    /// Provably safe bounds: never misses a collision the reference finds.
    Conservative,
}

/// How the pipeline steps the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StrategyArg {
    /// The 3-D tables and the 5-D cells: the paper's method.
    Grid,
    /// No grid: every particle screened against every object, exact tests for the rest.
    Direct,
    /// What the core chooses for the scene (the direct strategy for the paper's two objects).
    Auto,
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Strategy {
        match s {
            StrategyArg::Grid => Strategy::Grid,
            StrategyArg::Direct => Strategy::Direct,
            StrategyArg::Auto => Strategy::Auto,
        }
    }
}

/// How directions are converted to spherical angles when binning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ConversionArg {
    /// libm's atan2/sin/cos.
    Precise,
    /// Polynomial approximations (error below 2.5e-5 rad; the cones are widened by it).
    Fast,
}

/// Options of `paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Frames to run (the paper ran 40; Table 1 shows every fifth frame and the last).
    #[arg(long, short = 'n', default_value_t = paper::FRAMES as u32, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=2000))]
    pub frames: u32,
    /// Culling mode.
    #[arg(long, value_enum, default_value_t = CullingArg::Sampled)]
    pub culling: CullingArg,
    /// Rays sampled per cone (sampled culling only), 1 to 1024.
    #[arg(long, default_value_t = 16, value_name = "N")]
    pub rays: u32,
    /// Fraction by which sampled distances are lowered (sampled culling only), in [0, 1).
    #[arg(long, default_value_t = 0.1, value_name = "E")]
    pub error_factor: f32,
    /// Most hits resolved per particle per step (>= 1).
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub max_bounces: u32,
    /// Conversion used to bin directions.
    #[arg(long, value_enum, default_value_t = ConversionArg::Precise)]
    pub conversion: ConversionArg,
    /// Test a particle that can reach only the nearest object of its position cell exactly
    /// against that object, without binning its direction (the core's default). `false`
    /// sends every particle within reach of an object through its 5-D cell, as in the paper.
    /// Exact either way: this changes costs and the "tested" count, never the results.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    pub nearest_shortcut: bool,
    /// How the particles are stepped: `grid` is the paper's method (the experiment's
    /// default); `auto` lets the core choose (the direct strategy here); `direct` forces it.
    #[arg(long, value_enum, default_value_t = StrategyArg::Grid)]
    pub strategy: StrategyArg,
    /// Hand the paper's method (the second run) each particle's direction angles as the
    /// plume perturbed them (`Particles::with_angles`), so that its 5-D cells bin them
    /// without trigonometry, as the paper does; `false` bins the velocities.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    pub carried_angles: bool,
    /// Threads, output directory, quiet.
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Options of `run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scene file (TOML).
    #[arg(value_name = "SCENE")]
    pub scene: PathBuf,
    /// Frames to run, instead of the file's `frames`.
    #[arg(long, short = 'n', value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub frames: Option<u32>,
    /// Threads, output directory, quiet.
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Why a command failed.
#[derive(Debug)]
pub enum AppError {
    /// Invalid options (exit code 2).
    Usage(String),
    /// Invalid scene file (exit code 2).
    Scene(SceneError),
    /// A failure while running or writing (exit code 1).
    Failed(String),
}

impl AppError {
    /// The process exit code.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self {
            AppError::Usage(_) | AppError::Scene(_) => EXIT_INVALID,
            AppError::Failed(_) => EXIT_FAILURE,
        }
    }
}

impl std::fmt::Display for AppError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AppError::Usage(m) | AppError::Failed(m) => f.write_str(m),
            AppError::Scene(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for AppError {}

/// Parse `args` (the program name first) and run; returns the exit code.
pub fn main_with<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return e.exit_code();
        }
    };
    let result = match cli.command {
        Command::Paper(a) => run_paper(&a),
        Command::Run(a) => run_scene_file(&a),
        Command::Bench(a) => run_bench(&a),
        Command::Trade(a) => crate::trade::run_command(&a),
        Command::Ablate(a) => crate::ablate::run_command(&a),
    };
    match result {
        Ok(summary) => {
            say(&summary);
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// The `bench` command: prints each scene's figures; returns the summary line.
pub fn run_bench(a: &BenchArgs) -> Result<String, AppError> {
    let threads = if a.threads == 0 {
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    } else {
        a.threads
    };
    let mut options = if a.quick {
        BenchOptions::quick(threads)
    } else {
        BenchOptions::full(threads)
    };
    if let Some(n) = a.game_particles {
        options.game_particles = n as usize;
    }
    if let Some(n) = a.particles {
        options.particles = n as usize;
    }
    if let Some(n) = a.paper_frames {
        options.paper_frames = n as usize;
    }
    if let Some(n) = a.samples {
        options.samples = n as usize;
    }
    let summary = bench::run(&options, &mut |line| say(line)).map_err(AppError::Failed)?;
    Ok(summary.line())
}

/// Print a line on standard output; a closed pipe is not an error worth a panic.
fn say(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, AppError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| AppError::Failed(format!("cannot start {threads} worker threads: {e}")))
}

/// Progress bar on standard error, hidden when quiet or not a terminal.
fn progress(frames: usize, quiet: bool) -> indicatif::ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(frames as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} frame {pos}/{len}  {msg}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// A frame to render, captured during the run.
struct Snapshot {
    frame: usize,
    position: Vec<Vec3>,
    collided: Vec<usize>,
    missed: Vec<usize>,
}

/// Run the experiment with a progress bar, capturing the frames in `snapshots`; `place`
/// moves the kinematic objects before each frame (see [`experiment::run`]).
#[allow(clippy::too_many_arguments)]
fn drive<
    S,
    K,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    pool: &rayon::ThreadPool,
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV, K>,
    population: &mut Population,
    frames: usize,
    dt: f32,
    snapshots: &[usize],
    common: &CommonArgs,
    place: impl FnMut(&mut K, usize) -> Result<(), String> + Send,
) -> Result<(Vec<FrameReport>, Vec<Snapshot>), AppError>
where
    S: Scene + Sync + Send,
    K: KinematicSet + Sync + Send,
{
    let bar = progress(frames, common.quiet);
    let mut shots = Vec::new();
    let reports = pool
        .install(|| {
            experiment::run(
                pipeline,
                population,
                frames,
                dt,
                common.mode(),
                place,
                |v: FrameView<'_>| {
                    bar.inc(1);
                    bar.set_message(format!(
                        "{} particles, {:.1}x",
                        thousands(v.report.particles),
                        v.report.speedup
                    ));
                    if snapshots.contains(&v.report.frame) {
                        shots.push(Snapshot {
                            frame: v.report.frame,
                            position: v.position.to_vec(),
                            collided: v.collided.to_vec(),
                            missed: v.missed.to_vec(),
                        });
                    }
                },
            )
        })
        .map_err(|e| AppError::Failed(format!("step failed: {e}")))?;
    bar.finish_and_clear();
    Ok((reports, shots))
}

/// The `paper` command; returns the summary line.
pub fn run_paper(a: &PaperArgs) -> Result<String, AppError> {
    let culling = match a.culling {
        CullingArg::Sampled => Culling::Sampled {
            rays: a.rays,
            error_factor: a.error_factor,
        },
        CullingArg::Conservative => Culling::Conservative,
    };
    let settings = Settings::new(culling, a.max_bounces)
        .map_err(|e| AppError::Usage(e.to_string()))?
        .with_nearest_shortcut(a.nearest_shortcut)
        .with_strategy(a.strategy.into());
    let conversion = match a.conversion {
        ConversionArg::Precise => Conversion::Precise,
        ConversionArg::Fast => Conversion::Fast,
    };
    let pool = thread_pool(a.common.threads)?;
    let threads = pool.current_num_threads();
    let out = a
        .common
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/paper"));

    let scene = paper::scene();
    let mut storage = Box::new(PaperStorage::new());
    let mut pipeline = Pipeline::new(
        paper::grid(conversion),
        &scene,
        settings,
        storage.as_storage(),
    )
    .map_err(|e| AppError::Failed(e.to_string()))?;
    let mut population = Population::new(vec![paper::plume()]);
    if !a.common.quiet {
        say(&format!(
            "pentagrid paper: {} frames, {} particles emitted per frame, grid 16x16x16 x 32x16, {}, {} thread(s)",
            a.frames,
            thousands(paper::PER_FRAME as u64),
            culling_label(&settings),
            threads
        ));
    }
    let (frames, shots) = drive(
        &pool,
        &mut pipeline,
        &mut population,
        a.frames as usize,
        paper::DT,
        &PAPER_SNAPSHOTS,
        &a.common,
        |_: &mut (), _| Ok(()),
    )?;
    let report = Report {
        scene: "paper".into(),
        threads,
        grid: [16, 16, 16, 32, 16],
        culling: culling_label(&settings),
        mode: a.common.mode(),
        dt: paper::DT,
        frames,
    };
    // The paper's method on the same frames: the grid, the position table and the 5-D
    // cells, without the nearest-object shortcut (and so without the plane table).
    let method_settings = settings
        .with_nearest_shortcut(false)
        .with_cells(true)
        .with_strategy(Strategy::Grid);
    let mut method_storage = Box::new(PaperStorage::new());
    let mut method_pipeline = Pipeline::new(
        paper::grid(conversion),
        &scene,
        method_settings,
        method_storage.as_storage(),
    )
    .map_err(|e| AppError::Failed(e.to_string()))?;
    let mut method_population = Population::new(vec![paper::plume()]);
    if a.carried_angles {
        method_population = method_population.with_carried_angles();
    }
    let (method_frames, _) = drive(
        &pool,
        &mut method_pipeline,
        &mut method_population,
        a.frames as usize,
        paper::DT,
        &[],
        &a.common,
        |_: &mut (), _| Ok(()),
    )?;
    let method = Report {
        culling: culling_label(&method_settings),
        frames: method_frames,
        ..report.clone()
    };

    create_dir(&out)?;
    let mut written = Vec::new();
    write(&out, "table1.csv", &report.table1_csv(), &mut written)?;
    write(&out, "table1.md", &report.table1_markdown(), &mut written)?;
    write(
        &out,
        "table1-paper-method.csv",
        &method.table1_csv(),
        &mut written,
    )?;
    write(&out, "frames.csv", &report.frames_csv(), &mut written)?;
    write(&out, "phases.csv", &report.phases_csv(), &mut written)?;
    write(&out, "report.json", &report.to_json(), &mut written)?;
    figure(&out, "fig4.png", &mut written, |p| {
        figures::fig4_methods(
            p,
            &report.frames,
            Some(("the paper's method (5-D grid)", &method.frames)),
            "Figure 4: time per frame against particles",
            true,
        )
    })?;
    for s in &shots {
        render(&out, &scene, &Camera::PAPER, s, &mut written)?;
    }
    if !a.common.quiet {
        say("\nTable 1: ours beside the paper's published figures\n");
        say(report.table1_text(true).trim_end());
        say(&format!(
            "\nTable 1, these settings ({}) and the paper's method ({}: no nearest-object shortcut), beside the paper's figures\n",
            report.culling, method.culling
        ));
        say(crate::report::table1_methods_text(
            &report,
            &method,
            ("these settings", "the paper's method"),
        )
        .trim_end());
        say(&format!("\n{}\n", phases_title(report.mode)));
        say(report.phases_text().trim_end());
        say(&format!("\n{}", report.totals_line()));
        say(&format!("wrote {}: {}", out.display(), written.join(", ")));
    }
    Ok(report.summary_line())
}

/// The `run` command; returns the summary line.
pub fn run_scene_file(a: &RunArgs) -> Result<String, AppError> {
    let path = a.scene.to_string_lossy().into_owned();
    let mut config = scene_file::load(&path).map_err(AppError::Scene)?;
    if let Some(n) = a.frames {
        config.frames = n as usize;
    }
    let particles = config
        .emitters
        .iter()
        .map(|e| e.per_frame as u64)
        .sum::<u64>()
        * config.frames as u64;
    if particles > scene_file::MAX_PARTICLES {
        return Err(AppError::Usage(format!(
            "--frames {}: the run would create {particles} particles, more than {}",
            config.frames,
            scene_file::MAX_PARTICLES
        )));
    }
    let pool = thread_pool(a.common.threads)?;
    let out = a.common.out.clone().unwrap_or_else(|| {
        let stem = a
            .scene
            .file_stem()
            .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
        Path::new("out").join(stem)
    });
    let size = config.grid_size;
    let job = RunScene {
        config: &config,
        path: &path,
        pool: &pool,
        out: &out,
        common: &a.common,
    };
    scene_file::Grids::run(size, job).unwrap_or_else(|| {
        Err(AppError::Failed(format!(
            "grid {size:?} is not compiled in"
        )))
    })
}

/// `pentagrid run` on a scene file, at the grid size the file names.
struct RunScene<'a> {
    config: &'a SceneConfig,
    path: &'a str,
    pool: &'a rayon::ThreadPool,
    out: &'a Path,
    common: &'a CommonArgs,
}

impl GridJob for RunScene<'_> {
    type Output = Result<String, AppError>;

    fn run<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
        self,
    ) -> Self::Output {
        run_config::<NX, NY, NZ, NU, NV>(self.config, self.path, self.pool, self.out, self.common)
    }
}

fn run_config<
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    config: &SceneConfig,
    path: &str,
    pool: &rayon::ThreadPool,
    out: &Path,
    common: &CommonArgs,
) -> Result<String, AppError> {
    let quiet = common.quiet;
    let grid = Grid::<NX, NY, NZ, NU, NV>::new(config.bounds, config.window, config.conversion)
        .map_err(|e| AppError::Failed(e.to_string()))?;
    let mut bvh = config.bvh_storage();
    let shapes = config
        .shapes(&mut bvh)
        .map_err(|e| AppError::Failed(e.to_string()))?;
    let scene = shapes.scene();
    let mut tables = HeapStorage::new(
        Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS,
        config.cell_slots,
        config.pool_entries,
    );
    let storage = tables.as_storage();
    let mut movers = config.kinematic_objects();
    let mut kinematic_table = if movers.is_empty() {
        Vec::new()
    } else {
        vec![0.0; Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS]
    };
    let mut pipeline = Pipeline::with_kinematic(
        grid,
        scene,
        &mut movers[..],
        config.settings,
        storage,
        &mut kinematic_table,
    )
    .map_err(|e| AppError::Failed(e.to_string()))?;
    let mut population = Population::with_groups(config.emitters.clone(), &config.groups);
    let motions: Vec<_> = config.kinematic.iter().map(|k| k.motion).collect();
    let dt = config.dt;
    let place = |objects: &mut &mut [Kinematic<AnyShape>], frame: usize| {
        let t = (frame - 1) as f32 * dt;
        for (object, motion) in objects.iter_mut().zip(&motions) {
            motion.place(object, t, dt).map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    let threads = pool.current_num_threads();
    if !quiet {
        let per_frame: u64 = config.emitters.iter().map(|e| e.per_frame as u64).sum();
        let [nx, ny, nz, nu, nv] = config.grid_size;
        say(&format!(
            "pentagrid run {path}: {} frames, {} objects, {} particles emitted per frame, grid {nx}x{ny}x{nz} x {nu}x{nv}, {}, {} thread(s)",
            config.frames,
            config.object_count(),
            thousands(per_frame),
            config.culling_label(),
            threads
        ));
    }
    let snapshots: Vec<usize> = config.snapshots.clone();
    let (frames, shots) = drive(
        pool,
        &mut pipeline,
        &mut population,
        config.frames,
        config.dt,
        &snapshots,
        common,
        place,
    )?;
    let report = Report {
        scene: path.to_string(),
        threads,
        grid: config.grid_size,
        culling: config.culling_label(),
        mode: common.mode(),
        dt: config.dt,
        frames,
    };
    let framing = Camera::framing(config.bounds.min, config.bounds.max);
    let camera = match config.camera {
        None => framing,
        Some(o) => Camera {
            eye: o.eye.unwrap_or(framing.eye),
            target: o.target.unwrap_or(framing.target),
            fov_deg: o.fov_deg.unwrap_or(framing.fov_deg),
        },
    };

    create_dir(out)?;
    let mut written = Vec::new();
    write(out, "frames.csv", &report.frames_csv(), &mut written)?;
    write(out, "phases.csv", &report.phases_csv(), &mut written)?;
    write(out, "report.json", &report.to_json(), &mut written)?;
    figure(out, "fig4.png", &mut written, |p| {
        figures::fig4(
            p,
            &report.frames,
            &format!("time per frame against particles: {path}"),
            false,
        )
    })?;
    for s in &shots {
        render(out, &scene, &camera, s, &mut written)?;
    }
    if !quiet {
        say("\nTable 1 for this scene (every fifth frame and the last):\n");
        say(report.table1_text(false).trim_end());
        say(&format!("\n{}\n", phases_title(report.mode)));
        say(report.phases_text().trim_end());
        say(&format!("\n{}", report.totals_line()));
        if let Some(line) = lifetimes_line(&report) {
            say(&line);
        }
        let entries: u64 = report.frames.iter().map(|f| f.counters.trigger_hits).sum();
        if entries > 0 {
            say(&format!(
                "triggers: {} entries over the run (the particles passed on; not in collisions)",
                thousands(entries)
            ));
        }
        say(&format!("wrote {}: {}", out.display(), written.join(", ")));
    }
    Ok(report.summary_line())
}

/// What became of the particles' lifetimes, when they have them.
fn lifetimes_line(report: &Report) -> Option<String> {
    let last = report.last()?.lifetimes?;
    let expired: u64 = report
        .frames
        .iter()
        .filter_map(|f| f.lifetimes.map(|l| l.expired))
        .sum();
    let killed: u64 = report.frames.iter().map(|f| f.counters.killed).sum();
    let stuck: u64 = report.frames.iter().map(|f| f.counters.stuck).sum();
    Some(format!(
        "lifetimes: {} of {} particles dead after the last frame ({} ran out of time; \
         contacts killed {} and stuck {} over the run)",
        thousands(last.dead),
        thousands(report.last().map_or(0, |f| f.particles)),
        thousands(expired),
        thousands(killed),
        thousands(stuck)
    ))
}

fn phases_title(mode: StepMode) -> &'static str {
    match mode {
        StepMode::Fused => {
            "Phases of the 5-D step (ms; the exact tests run inside classify, --phases times them apart) and counters:"
        }
        StepMode::Phased => "Phases of the 5-D step (ms) and counters:",
    }
}

fn create_dir(out: &Path) -> Result<(), AppError> {
    std::fs::create_dir_all(out)
        .map_err(|e| AppError::Failed(format!("cannot create {}: {e}", out.display())))
}

fn write(out: &Path, name: &str, text: &str, written: &mut Vec<String>) -> Result<(), AppError> {
    let p = out.join(name);
    std::fs::write(&p, text)
        .map_err(|e| AppError::Failed(format!("cannot write {}: {e}", p.display())))?;
    written.push(name.to_string());
    Ok(())
}

fn figure(
    out: &Path,
    name: &str,
    written: &mut Vec<String>,
    draw: impl FnOnce(&Path) -> Result<(), figures::FigureError>,
) -> Result<(), AppError> {
    draw(&out.join(name)).map_err(|e| AppError::Failed(format!("{name}: {e}")))?;
    written.push(name.to_string());
    Ok(())
}

fn render<S: Scene + ?Sized>(
    out: &Path,
    scene: &S,
    camera: &Camera,
    s: &Snapshot,
    written: &mut Vec<String>,
) -> Result<(), AppError> {
    let caption = format!(
        "frame {}: {} particles, {} colliding (red), {} missed (yellow)",
        s.frame,
        thousands(s.position.len() as u64),
        thousands(s.collided.len() as u64),
        thousands(s.missed.len() as u64)
    );
    let input = RenderInput {
        position: &s.position,
        collided: &s.collided,
        missed: &s.missed,
        caption: &caption,
    };
    let name = format!("fig5-frame{}.png", s.frame);
    figure(out, &name, written, |p| {
        figures::fig5(p, scene, camera, &input)
    })
}
