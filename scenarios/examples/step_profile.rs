//! One variant of one scene stepped over and over, single-threaded, for a profiler
//! (callgrind counts instructions repeatably; `perf record -e cpu-clock` samples time).
//!
//! `cargo run --release -p pentagrid-scenarios --example step_profile -- SCENE VARIANT [STEPS]`
//! with SCENE `paper` (200,000 particles), `containment` (200,000), `container` (the same
//! particles in the same box as one `Inverted<Cuboid>`) or `game` (1,000,000), VARIANT
//! `accelerated` (the strategy `Pipeline::new` picks), `grid` or `direct` (that strategy
//! forced), `soa` (game only: the particles as separate arrays, `Pipeline::step_soa`),
//! `brute` or `floor`. Every step starts from the same state; the last line gives the
//! median time of a step.
//!
//! The paper's method on the paper scene (the 5-D cells on, the nearest-object shortcut off,
//! the grid strategy) steps the particles as frame 40's step receives them, fresh from the
//! plume's perturbation: VARIANT `method` (directions binned from the velocities),
//! `carried` (from the angles the plume perturbed, `Particles::with_angles`), or `angles`
//! (both, alternating in one run, with a check that their bits agree; prints both medians).

use pentagrid::{
    integrate, reference, Conversion, DirectionWindow, FixedStorage, Grid, PaperStorage, Particles,
    Pipeline, Settings, Strategy,
};

use pentagrid_scenarios::containment;
use pentagrid_scenarios::game::{self, Rock};
use pentagrid_scenarios::scenario::paper;
use std::time::Instant;

/// Discard a step's result (a profile needs only its cost).
fn ignore<T>(_: T) {}

/// Run the step (not inlined, so that a profiler can count it alone:
/// `valgrind --tool=callgrind --toggle-collect='*timed_step*'`).
#[inline(never)]
fn timed_step<P>(step: &mut impl FnMut(&mut P), particles: &mut P) {
    step(particles);
}

fn run(
    mut step: impl FnMut(&mut Particles<'_>),
    state: &(Vec<glam::Vec3>, Vec<glam::Vec3>),
    steps: usize,
) {
    let mut times = Vec::new();
    for _ in 0..steps {
        let (mut p, mut v) = state.clone();
        let mut particles = Particles::new(&mut p, &mut v).expect("equal lengths");
        let t = Instant::now();
        timed_step(&mut step, &mut particles);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let n = state.0.len();
    let ms = times[times.len() / 2];
    println!(
        "{n} particles, median {ms:.3} ms per step, {:.2} ns per particle",
        ms * 1e6 / n as f64
    );
}

/// [`run`] for particles as separate arrays (`pentagrid::SoaParticles`): the split into
/// arrays is not timed.
fn run_soa(
    mut step: impl FnMut(&mut pentagrid::SoaParticles<'_>),
    state: &(Vec<glam::Vec3>, Vec<glam::Vec3>),
    steps: usize,
) {
    let mut times = Vec::new();
    for _ in 0..steps {
        let split = |v: &[glam::Vec3]| -> [Vec<f32>; 3] {
            [
                v.iter().map(|a| a.x).collect(),
                v.iter().map(|a| a.y).collect(),
                v.iter().map(|a| a.z).collect(),
            ]
        };
        let [mut x, mut y, mut z] = split(&state.0);
        let [mut vx, mut vy, mut vz] = split(&state.1);
        let mut particles =
            pentagrid::SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz)
                .expect("equal lengths");
        let t = Instant::now();
        timed_step(&mut step, &mut particles);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let n = state.0.len();
    let ms = times[times.len() / 2];
    println!(
        "{n} particles (separate arrays), median {ms:.3} ms per step, {:.2} ns per particle",
        ms * 1e6 / n as f64
    );
}

/// The paper's method on frame 40's step of the paper scene, with and/or without the
/// plume's carried angles (see the module docs).
fn paper_method(variant: &str, steps: usize) {
    let scene = paper::scene();
    let settings = Settings::default()
        .with_nearest_shortcut(false)
        .with_cells(true)
        .with_strategy(Strategy::Grid);
    let mut storage = [Box::new(PaperStorage::new()), Box::new(PaperStorage::new())];
    let [a, b] = &mut storage;
    let grid = paper::grid(Conversion::Fast);
    let mut plain = Pipeline::new(grid, &scene, settings, a.as_storage()).expect("valid pipeline");
    let mut carried =
        Pipeline::new(grid, &scene, settings, b.as_storage()).expect("valid pipeline");
    let (p0, v0, angles) = paper::staged(&mut plain, paper::FRAMES);
    let n = p0.len();
    // One untimed step each, so that both tables hold the cells the timed steps need.
    let mut results = Vec::new();
    for with_angles in [false, true] {
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let mut parts = Particles::new(&mut p, &mut v).expect("equal lengths");
        let stats = if with_angles {
            parts = parts.with_angles(&angles).expect("equal lengths");
            carried.step(&mut parts, paper::DT)
        } else {
            plain.step(&mut parts, paper::DT)
        }
        .expect("valid step");
        println!(
            "{}: culled {} candidates {} object tests {} collisions {}",
            if with_angles {
                "carried angles"
            } else {
                "velocities"
            },
            stats.culled,
            stats.candidates,
            stats.object_tests,
            stats.collisions
        );
        results.push((p, v));
    }
    assert!(results[0] == results[1], "carried angles changed the bits");
    let mut times = [Vec::new(), Vec::new()];
    let sides: &[bool] = match variant {
        "method" => &[false],
        "carried" => &[true],
        _ => &[false, true],
    };
    for _ in 0..steps {
        for &with_angles in sides {
            let (mut p, mut v) = (p0.clone(), v0.clone());
            let mut parts = Particles::new(&mut p, &mut v).expect("equal lengths");
            if with_angles {
                parts = parts.with_angles(&angles).expect("equal lengths");
            }
            let pipeline = if with_angles {
                &mut carried
            } else {
                &mut plain
            };
            let t = Instant::now();
            timed_step(
                &mut |ps: &mut Particles<'_>| ignore(pipeline.step(ps, paper::DT)),
                &mut parts,
            );
            times[usize::from(with_angles)].push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    for (k, label) in [(0, "velocities"), (1, "carried angles")] {
        let t = &mut times[k];
        if t.is_empty() {
            continue;
        }
        t.sort_by(f64::total_cmp);
        let ms = t[t.len() / 2];
        println!(
            "paper's method, {label}: {n} particles, median {ms:.3} ms per step, {:.2} ns per particle",
            ms * 1e6 / n as f64
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene_name = args.first().map_or("paper", String::as_str);
    let variant = args.get(1).map_or("accelerated", String::as_str);
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let settings = Settings::default().with_strategy(match variant {
        "grid" => Strategy::Grid,
        "direct" => Strategy::Direct,
        _ => Strategy::Auto,
    });
    match scene_name {
        "paper" | "paper32" => {
            let scene = paper::scene();
            if scene_name == "paper32" {
                let mut fine_storage = Box::new(FixedStorage::<32768, 16384, 32768, 32768>::new());
                let window = DirectionWindow::full(glam::Vec3::Y).expect("valid window");
                let grid =
                    Grid::<32, 32, 32, 32, 16>::new(paper::bounds(), window, Conversion::Fast)
                        .expect("valid grid");
                let mut pipeline = Pipeline::new(grid, &scene, settings, fine_storage.as_storage())
                    .expect("valid pipeline");
                let state = paper::state(&mut pipeline, paper::FRAMES);
                run(|ps| ignore(pipeline.step(ps, paper::DT)), &state, steps);
                return;
            }
            if matches!(variant, "method" | "carried" | "angles") {
                paper_method(variant, steps);
                return;
            }
            let mut storage = Box::new(PaperStorage::new());
            let grid = paper::grid(Conversion::Fast);
            let mut pipeline = Pipeline::new(grid, &scene, settings, storage.as_storage())
                .expect("valid pipeline");
            let state = paper::state(&mut pipeline, paper::FRAMES);
            println!("strategy: {:?}", pipeline.strategy());
            match variant {
                "brute" => run(
                    |ps| ignore(reference::step(&scene, ps, paper::DT, 4)),
                    &state,
                    steps,
                ),
                "floor" => run(|ps| ignore(integrate(ps, paper::DT)), &state, steps),
                _ => run(|ps| ignore(pipeline.step(ps, paper::DT)), &state, steps),
            }
        }
        "containment" => {
            let walls = containment::walls();
            let mut tables = Box::new(FixedStorage::<4096, 16384, 65536, 4096>::new());
            let mut pipeline = Pipeline::new(
                containment::grid(Conversion::Fast),
                &walls,
                settings,
                tables.as_storage(),
            )
            .expect("valid pipeline");
            println!("strategy: {:?}", pipeline.strategy());
            let state = containment::particles(200_000, containment::SEED);
            match variant {
                "brute" => run(
                    |ps| ignore(reference::step(&walls, ps, containment::DT, 4)),
                    &state,
                    steps,
                ),
                "floor" => run(|ps| ignore(integrate(ps, containment::DT)), &state, steps),
                _ => run(
                    |ps| ignore(pipeline.step(ps, containment::DT)),
                    &state,
                    steps,
                ),
            }
        }
        "container" => {
            let tank = containment::container();
            let mut tables = Box::new(FixedStorage::<4096, 16384, 65536, 4096>::new());
            let mut pipeline = Pipeline::new(
                containment::grid(Conversion::Fast),
                &tank,
                settings,
                tables.as_storage(),
            )
            .expect("valid pipeline");
            println!("strategy: {:?}", pipeline.strategy());
            let state = containment::particles(200_000, containment::SEED);
            match variant {
                "brute" => run(
                    |ps| ignore(reference::step(&tank, ps, containment::DT, 4)),
                    &state,
                    steps,
                ),
                "floor" => run(|ps| ignore(integrate(ps, containment::DT)), &state, steps),
                _ => run(
                    |ps| ignore(pipeline.step(ps, containment::DT)),
                    &state,
                    steps,
                ),
            }
        }
        _ => {
            let mut rock = Rock::new();
            let scene = game::scene(&mut rock);
            let mut tables = game::tables();
            let grid = game::grid(Conversion::Fast);
            let mut pipeline =
                Pipeline::new(grid, &scene, settings, tables.as_storage()).expect("valid pipeline");
            let s = game::particles(&scene, game::PARTICLES, game::PARTICLE_SEED);
            let state = (s.position, s.velocity);
            {
                let (mut p, mut v) = state.clone();
                let stats = pipeline.step(&mut Particles::new(&mut p, &mut v).unwrap(), game::DT);
                println!("first step ({:?}): {stats:?}", pipeline.strategy());
            }
            if let "running" | "carried" = variant {
                // The running effect: recycle, gravity and the step, frame after frame from
                // the snapshot; the last `steps` frames are timed (after 30 to settle), with
                // free balls carried from frame to frame or without them.
                let mut st = game::particles(&scene, game::PARTICLES, game::PARTICLE_SEED);
                let mut rng = pentagrid_scenarios::scenario::Rng::new(7);
                let gravity = pentagrid::GravityOn {
                    gravity: game::GRAVITY,
                    range: st.fountain.clone(),
                };
                let mut balls = vec![pentagrid::FreeBall::UNKNOWN; st.len()];
                let mut key = pentagrid::ClearanceKey::NONE;
                let mut times = Vec::new();
                let mut carried = 0;
                for frame in 0..30 + steps {
                    st.recycle(&mut rng);
                    let (p, v) = (&mut st.position, &mut st.velocity);
                    let mut parts = Particles::new(p, v).expect("equal lengths");
                    if variant == "carried" {
                        parts = parts.with_clearance(&mut balls, &mut key).expect("lengths");
                    }
                    let t = Instant::now();
                    let mut stats = None;
                    timed_step(
                        &mut |ps: &mut Particles<'_>| {
                            stats = pipeline
                                .step_with(ps, game::DT, &gravity, &mut pentagrid::NoEvents)
                                .ok();
                        },
                        &mut parts,
                    );
                    if frame >= 30 {
                        times.push(t.elapsed().as_secs_f64() * 1e3);
                        carried += stats.map_or(0, |s| s.carried);
                    }
                    if frame == 30 {
                        println!("frame 30: {stats:?}");
                    }
                }
                times.sort_by(f64::total_cmp);
                let ms = times[times.len() / 2];
                println!(
                    "running game, {variant}: median {ms:.3} ms per frame, {:.2} ns per particle, carried {:.1}%",
                    ms * 1e6 / st.len() as f64,
                    100.0 * carried as f64 / (st.len() * steps) as f64
                );
                return;
            }
            match variant {
                "brute" => run(
                    |ps| ignore(reference::step(&scene, ps, game::DT, 4)),
                    &state,
                    steps,
                ),
                "floor" => run(|ps| ignore(integrate(ps, game::DT)), &state, steps),
                "soa" => run_soa(|ps| ignore(pipeline.step_soa(ps, game::DT)), &state, steps),
                _ => run(|ps| ignore(pipeline.step(ps, game::DT)), &state, steps),
            }
        }
    }
}
