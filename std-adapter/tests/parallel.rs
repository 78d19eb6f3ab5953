//! The parallel step gives the core's single-threaded bits and counters, for 1, 2, 3 and 8
//! threads, frame after frame of the paper scene.

use glam::Vec3;
use pentagrid::scene::Scene;
use pentagrid::shape::{HalfSpace, Sphere};
use pentagrid::{
    reference, Collider, Conversion, FixedStorage, PaperStorage, Particles, Pipeline, Response,
    Settings, StepStats,
};
use pentagrid_scenarios::scenario::{paper, Plume};
use pentagrid_std::parallel::{reference_step, ParallelStepper, StepMode};

/// The paper's plume, frame after frame: every frame perturbs the velocities, then emits.
struct Population {
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
    plume: Plume,
}

impl Population {
    fn new() -> Population {
        Population {
            position: Vec::new(),
            velocity: Vec::new(),
            plume: paper::plume(),
        }
    }

    fn advance(&mut self) {
        self.plume.perturb(&mut self.velocity);
        self.plume.emit(&mut self.position, &mut self.velocity);
    }
}

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter().map(|x| x.to_array().map(f32::to_bits)).collect()
}

/// A lattice of small spheres in the plume's path, above the ground: particles there are
/// within reach of several objects, so they go through their 5-D cells.
fn lattice() -> ([Collider<Sphere>; 9], [Collider<HalfSpace>; 1]) {
    let r = Response::new(0.5, 0.1).unwrap();
    let spheres = core::array::from_fn(|i| {
        let (x, z) = ((i % 3) as f32 - 1.0, (i / 3) as f32 - 1.0);
        Collider::new(
            Sphere::new(Vec3::new(x * 0.9, 3.0, z * 0.9), 0.35).unwrap(),
            r,
        )
    });
    (
        spheres,
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
            r,
        )],
    )
}

/// Steps `scene` for `frames` frames of the paper's plume with `Pipeline::step` and with the
/// parallel stepper on `threads` threads (chunks of `chunk` particles), from the same
/// states, with `C` cell slots and `L` pool entries, and compares everything after every
/// frame. Returns the summed counters.
/// A boxed storage, built in a frame of its own: an unoptimised build makes the value on the
/// stack before moving it into the box, and three of the large ones (16,384 cells and 32,768
/// pool entries) in one frame overflowed a test thread's 2 MB stack.
#[inline(never)]
fn boxed_storage<const C: usize, const L: usize>() -> Box<FixedStorage<4096, C, L>> {
    Box::new(FixedStorage::new())
}

fn same_as_core<S: Scene + Sync, const C: usize, const L: usize>(
    scene: &S,
    threads: usize,
    chunk: usize,
    frames: usize,
    settings: Settings,
) -> StepStats {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut storage_a = boxed_storage::<C, L>();
    let mut storage_b = boxed_storage::<C, L>();
    let mut storage_c = boxed_storage::<C, L>();
    let grid = paper::grid(Conversion::Precise);
    let mut core = Pipeline::new(grid, scene, settings, storage_a.as_storage()).unwrap();
    let mut par = Pipeline::new(grid, scene, settings, storage_b.as_storage()).unwrap();
    let mut pop = Population::new();
    let mut fused = ParallelStepper::with_chunk_size(chunk);
    let mut phased = ParallelStepper::with_chunk_size(chunk).with_mode(StepMode::Phased);
    let mut par2 = Pipeline::new(grid, scene, settings, storage_c.as_storage()).unwrap();
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    let (mut pos2, mut vel2) = (Vec::new(), Vec::new());
    let mut total = StepStats::default();
    for frame in 1..=frames {
        pop.advance();
        pos.clone_from(&pop.position);
        vel.clone_from(&pop.velocity);
        pos2.clone_from(&pop.position);
        vel2.clone_from(&pop.velocity);
        let before = pop.velocity.clone();
        let a = core
            .step(
                &mut Particles::new(&mut pop.position, &mut pop.velocity).unwrap(),
                paper::DT,
            )
            .unwrap();
        let b = pool
            .install(|| {
                fused.step(
                    &mut par,
                    &mut Particles::new(&mut pos, &mut vel).unwrap(),
                    paper::DT,
                )
            })
            .unwrap();
        let c = pool
            .install(|| {
                phased.step(
                    &mut par2,
                    &mut Particles::new(&mut pos2, &mut vel2).unwrap(),
                    paper::DT,
                )
            })
            .unwrap();
        for (mode, r, p, v) in [("fused", &b, &pos, &vel), ("phased", &c, &pos2, &vel2)] {
            let at = format!("frame {frame}, {threads} threads, {mode}");
            assert_eq!(a, r.stats, "counters differ at {at}");
            assert_eq!(bits(&pop.position), bits(p), "positions differ at {at}");
            assert_eq!(bits(&pop.velocity), bits(v), "velocities differ at {at}");
        }
        assert_eq!(a.accounted(), a.particles);
        assert!(b.phases.exact_ms.is_none());
        assert!(c.phases.exact_ms.is_some() && c.phases.fallback_ms.is_some());
        // The particles reported as colliding are exactly those whose velocity changed.
        let changed: Vec<usize> = (0..before.len())
            .filter(|&i| bits(&before[i..=i]) != bits(&pop.velocity[i..=i]))
            .collect();
        assert_eq!(fused.collided(), changed, "frame {frame}");
        assert_eq!(phased.collided(), changed, "frame {frame}");
        assert_eq!(changed.len() as u64, a.collisions);
        for p in [&par, &par2] {
            assert_eq!(core.cells_used(), p.cells_used());
            assert_eq!(core.pool_used(), p.pool_used());
        }
        total.merge(&a);
    }
    assert!(total.collisions > 0, "the run must exercise the exact path");
    total
}

fn sampled() -> Settings {
    Settings::sampled(16, 0.1, 4).unwrap()
}

#[test]
fn paper_scene_matches_the_core_on_1_2_3_and_8_threads() {
    let scene = paper::scene();
    for (threads, chunk) in [(1, 4096), (2, 4096), (3, 1000), (8, 777)] {
        same_as_core::<_, 16384, 32768>(&scene, threads, chunk, 40, sampled());
    }
}

#[test]
fn lattice_scene_matches_the_core_on_1_2_3_and_8_threads() {
    let scene = lattice();
    for (threads, chunk) in [(1, 4096), (2, 2048), (3, 999), (8, 300)] {
        let total = same_as_core::<_, 16384, 32768>(&scene, threads, chunk, 20, sampled());
        assert!(
            total.new_cells > 0 && total.candidates > 0 && total.culled > 0,
            "{total:?}"
        );
    }
}

#[test]
fn conservative_culling_matches_the_core() {
    let total = same_as_core::<_, 16384, 32768>(
        &lattice(),
        3,
        2048,
        25,
        Settings::conservative(4).unwrap(),
    );
    assert!(total.candidates > 0);
}

/// A tiny cell table and pool that fill up: which cells get an entry then depends on the
/// order of insertion, and the parallel step must reproduce the core's.
#[test]
fn full_cell_table_matches_the_core() {
    for (threads, chunk) in [(1, 4096), (2, 513), (3, 1000), (8, 129)] {
        let total = same_as_core::<_, 64, 96>(&lattice(), threads, chunk, 20, sampled());
        assert!(total.over_capacity > 0, "the table must fill up: {total:?}");
        assert!(
            total.pool_overflows > 0,
            "the pool must overflow: {total:?}"
        );
    }
}

#[test]
fn parallel_reference_matches_the_single_threaded_one() {
    let scene = paper::scene();
    let mut pop = Population::new();
    for _ in 0..12 {
        pop.advance();
    }
    let (mut p1, mut v1) = (pop.position.clone(), pop.velocity.clone());
    let a = reference::step(
        &scene,
        &mut Particles::new(&mut p1, &mut v1).unwrap(),
        paper::DT,
        &Settings::default(),
    )
    .unwrap();
    for threads in [1, 2, 3, 8] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (mut p2, mut v2) = (pop.position.clone(), pop.velocity.clone());
        let b: StepStats = pool
            .install(|| {
                reference_step(
                    &scene,
                    &mut Particles::new(&mut p2, &mut v2).unwrap(),
                    paper::DT,
                    &Settings::default(),
                )
            })
            .unwrap();
        assert_eq!(a, b);
        assert_eq!(bits(&p1), bits(&p2));
        assert_eq!(bits(&v1), bits(&v2));
    }
}

#[test]
fn errors_change_nothing() {
    let scene = paper::scene();
    let mut storage = Box::new(PaperStorage::new());
    let mut pipe = Pipeline::new(
        paper::grid(Conversion::Precise),
        &scene,
        Settings::default(),
        storage.as_storage(),
    )
    .unwrap();
    let mut pos = vec![Vec3::new(0.0, 4.0, 0.0); 3];
    let mut vel = vec![Vec3::Y; 3];
    let mut stepper = ParallelStepper::new();
    let mut phased = ParallelStepper::new().with_mode(StepMode::Phased);
    for dt in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(phased
            .step(
                &mut pipe,
                &mut Particles::new(&mut pos, &mut vel).unwrap(),
                dt
            )
            .is_err());
        assert!(stepper
            .step(
                &mut pipe,
                &mut Particles::new(&mut pos, &mut vel).unwrap(),
                dt
            )
            .is_err());
        assert!(reference_step(
            &scene,
            &mut Particles::new(&mut pos, &mut vel).unwrap(),
            dt,
            &Settings::default()
        )
        .is_err());
    }
    let mut short = vec![Vec3::Y; 2];
    let mut full = vec![Vec3::Y; 3];
    let mut bad = Particles::new(&mut pos, &mut full).unwrap();
    bad.velocity = &mut short;
    assert!(stepper.step(&mut pipe, &mut bad, 0.1).is_err());
    assert_eq!(pos, vec![Vec3::new(0.0, 4.0, 0.0); 3]);
}
