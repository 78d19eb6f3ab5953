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
//! SCENE `dense` is the bench's dense scene (the game's objects, 200,000 particles each
//! within 0.4 m of one), with the game's variants. SCENE `mesh` is the mesh bench's rain on a terrain (200,000 drops; VARIANT `accelerated`
//! or `brute`). SCENE `room` (the ablation's room: sparks through 300 small spheres, frame 30, run by
//! the reference) with VARIANT `angles` does the same for the ablation's two rows with 5-D
//! cells (the default layers plus the cells, and the paper's arrangement), the angles the
//! grid's own (`Grid::angles`, computed before the timed steps).

use pentagrid::{
    integrate, reference, Conversion, DirectionWindow, FixedStorage, Grid, PaperStorage, Particles,
    Pipeline, Settings, Strategy,
};

use pentagrid_scenarios::containment;
use pentagrid_scenarios::game::{self, Rock};
use pentagrid_scenarios::scenario::paper;
use pentagrid_scenarios::terrain;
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

/// The room scene at frame 30 (every emitter's particles after it, stepped by the
/// reference), timed with and without carried angles, alternating.
fn room_angles(steps: usize) {
    use pentagrid_scenarios::room;
    let scene = room::scene();
    let mut emitters = room::emitters();
    let mut parts: Vec<(Vec<glam::Vec3>, Vec<glam::Vec3>)> =
        emitters.iter().map(|_| (Vec::new(), Vec::new())).collect();
    for frame in 0..room::FRAMES {
        for (e, (p, v)) in emitters.iter_mut().zip(&mut parts) {
            e.perturb(v);
            e.emit(p, v);
            if frame + 1 < room::FRAMES {
                let mut ps = Particles::new(p, v).expect("equal lengths");
                ignore(reference::step(
                    &scene,
                    &mut ps,
                    room::DT,
                    &Settings::default(),
                ));
            }
        }
    }
    let p0: Vec<glam::Vec3> = parts.iter().flat_map(|x| x.0.iter().copied()).collect();
    let v0: Vec<glam::Vec3> = parts.iter().flat_map(|x| x.1.iter().copied()).collect();
    let grid = room::grid(Conversion::Fast);
    let angles: Vec<pentagrid::Spherical> = v0.iter().map(|&v| grid.angles(v)).collect();
    let n = p0.len();
    for (label, shortcut) in [
        ("default layers + 5-D cells", true),
        ("paper's arrangement", false),
    ] {
        let settings = Settings::conservative(4)
            .expect("valid settings")
            .with_strategy(Strategy::Grid)
            .with_nearest_shortcut(shortcut)
            .with_cells(true);
        let mut st = [
            pentagrid::HeapStorage::new(room::RoomGrid::POSITION_CELLS, 1 << 17, 1 << 21),
            pentagrid::HeapStorage::new(room::RoomGrid::POSITION_CELLS, 1 << 17, 1 << 21),
            pentagrid::HeapStorage::new(room::RoomGrid::POSITION_CELLS, 1 << 17, 1 << 21),
        ];
        let [a, b, c] = &mut st;
        // Velocities, carried angles, and the uniform grid (the 5-D cells off, the
        // shortcut and the planes on: the ablation's row before the cells).
        let mut pipes = [
            Pipeline::new(grid, &scene, settings, a.as_storage()).expect("valid pipeline"),
            Pipeline::new(grid, &scene, settings, b.as_storage()).expect("valid pipeline"),
            Pipeline::new(
                grid,
                &scene,
                settings.with_nearest_shortcut(true).with_cells(false),
                c.as_storage(),
            )
            .expect("valid pipeline"),
        ];
        let mut times = [Vec::new(), Vec::new(), Vec::new()];
        let mut results = Vec::new();
        for round in 0..=steps {
            for (k, pipe) in pipes.iter_mut().enumerate() {
                let (mut p, mut v) = (p0.clone(), v0.clone());
                let mut ps = Particles::new(&mut p, &mut v).expect("equal lengths");
                if k == 1 {
                    ps = ps.with_angles(&angles).expect("equal lengths");
                }
                let t = Instant::now();
                timed_step(
                    &mut |ps: &mut Particles<'_>| ignore(pipe.step(ps, room::DT)),
                    &mut ps,
                );
                // The first round fills the tables and is not timed.
                if round > 0 {
                    times[k].push(t.elapsed().as_secs_f64() * 1e3);
                } else {
                    results.push((p, v));
                }
            }
        }
        assert!(results[0] == results[1], "carried angles changed the bits");
        assert!(results[0] == results[2], "the 5-D cells changed the bits");
        let med = |t: &mut Vec<f64>| {
            t.sort_by(f64::total_cmp);
            t[t.len() / 2]
        };
        let (m0, m1, m2) = (med(&mut times[0]), med(&mut times[1]), med(&mut times[2]));
        println!(
            "room, {label}: {n} particles, median {m0:.3} ms per step (velocities), {m1:.3} ms (carried angles); without the 5-D cells {m2:.3} ms: gain {:.2}x (velocities), {:.2}x (carried angles)",
            m2 / m0,
            m2 / m1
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
        "room" => room_angles(steps),
        "mesh" => {
            // The mesh bench's scene: rain on the terrain mesh and the ground.
            let mut terrain_arrays = terrain::Terrain::new();
            let scene = terrain::scene(&mut terrain_arrays);
            let mut tables = terrain::tables();
            let mut pipeline = Pipeline::new(
                terrain::grid(Conversion::Fast),
                &scene,
                settings,
                tables.as_storage(),
            )
            .expect("valid pipeline");
            let state = terrain::rain(terrain::PARTICLES, terrain::SEED);
            match variant {
                "brute" => run(
                    |ps| {
                        ignore(reference::step(
                            &scene,
                            ps,
                            terrain::DT,
                            &Settings::default(),
                        ))
                    },
                    &state,
                    steps,
                ),
                _ => run(|ps| ignore(pipeline.step(ps, terrain::DT)), &state, steps),
            }
        }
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
                    |ps| ignore(reference::step(&scene, ps, paper::DT, &Settings::default())),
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
                    |ps| {
                        ignore(reference::step(
                            &walls,
                            ps,
                            containment::DT,
                            &Settings::default(),
                        ))
                    },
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
                    |ps| {
                        ignore(reference::step(
                            &tank,
                            ps,
                            containment::DT,
                            &Settings::default(),
                        ))
                    },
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
            let s = if scene_name == "dense" {
                game::dense(&scene, 200_000, game::PARTICLE_SEED)
            } else {
                game::particles(&scene, game::PARTICLES, game::PARTICLE_SEED)
            };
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
                    |ps| ignore(reference::step(&scene, ps, game::DT, &Settings::default())),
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
