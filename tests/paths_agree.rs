//! The accelerated path (`Pipeline::step`) against brute force (`pentagrid::reference`) from
//! identical states, over many steps.
//!
//! Guards:
//! - with conservative culling, every particle gets the reference's bits (position and
//!   velocity, compared with `to_bits`) after every step, and the two count the same
//!   collisions and hits;
//! - with the paper's sampled culling (several ray counts), every particle that differs from
//!   the reference is one the reference says collided: differences come only from culling;
//! - every step accounts for every particle (`stats.accounted() == stats.particles == n`).
//!
//! Scenes: (a) the paper's smoke plume rising into a sphere above a ground plane, emitted and
//! perturbed every frame as in `scenarios/examples/paper_steps.rs`; (b) a mixed scene of
//! spheres, axis-aligned and oriented boxes and planes with random particles heading
//! everywhere, slow and fast (up to several cells per step), under gravity, with particles
//! outside the grid's bounds and, for one grid, outside its direction window; (c) the same
//! scene with particles aimed at points of the objects' surfaces, each travelling just short
//! of the surface or just past it in the step (where culling bounds are tightest).

use glam::Vec3;
use pentagrid::{
    reference, Aabb, Conversion, DirectionWindow, Grid, PaperStorage, Particles, Pipeline, Scene,
    Settings, StepStats, Strategy,
};
use pentagrid_scenarios::scenario::paper;
use pentagrid_tests::{
    first_difference, free_flight, random_velocity, same_bits, Counts, HeapStorage, MixedScene, Rng,
};

const BOUNCES: u32 = 4;

fn check_accounting(what: &str, step: usize, n: usize, s: &StepStats) {
    assert_eq!(
        s.particles, n as u64,
        "{what}, step {step}: particles counted {s:?}"
    );
    assert_eq!(
        s.accounted(),
        s.particles,
        "{what}, step {step}: categories {s:?}"
    );
}

/// One step of both paths from the same state; panics on any bit difference.
fn conservative_step<
    S: Scene,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    what: &str,
    step: usize,
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    scene: &S,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    dt: f32,
) -> (StepStats, StepStats) {
    let (p0, v0) = (pos.to_vec(), vel.to_vec());
    let (mut rp, mut rv) = (p0.clone(), v0.clone());
    let s = pipeline
        .step(&mut Particles::new(pos, vel).unwrap(), dt)
        .unwrap();
    let r = reference::step(
        scene,
        &mut Particles::new(&mut rp, &mut rv).unwrap(),
        dt,
        &Settings::default().with_max_bounces(BOUNCES),
    )
    .unwrap();
    check_accounting(what, step, pos.len(), &s);
    check_accounting(&format!("{what} (reference)"), step, pos.len(), &r);
    if let Some(i) = first_difference(pos, vel, &rp, &rv) {
        let differing = (0..pos.len())
            .filter(|&j| !same_bits(pos[j], rp[j]) || !same_bits(vel[j], rv[j]))
            .count();
        panic!(
            "{what}, step {step}: {differing} particles differ from the reference; the first, \
             #{i}: from p={:?} v={:?}, accelerated p={:?} v={:?}, reference p={:?} v={:?}; \
             stats {s:?}",
            p0[i], v0[i], pos[i], vel[i], rp[i], rv[i]
        );
    }
    assert_eq!(
        (s.collisions, s.hits),
        (r.collisions, r.hits),
        "{what}, step {step}"
    );
    (s, r)
}

/// One sampled step; every particle that differs from the reference must have collided in
/// the reference. Returns (particles that differ, of which moved freely by the pipeline).
fn sampled_step<
    S: Scene,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    what: &str,
    step: usize,
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    scene: &S,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    dt: f32,
) -> (StepStats, usize, usize) {
    let (p0, v0) = (pos.to_vec(), vel.to_vec());
    let s = pipeline
        .step(&mut Particles::new(pos, vel).unwrap(), dt)
        .unwrap();
    check_accounting(what, step, pos.len(), &s);
    let (mut differ, mut missed) = (0, 0);
    for i in 0..pos.len() {
        let (mut p, mut v) = (p0[i], v0[i]);
        let mut one = StepStats::default();
        {
            let (ps, vs) = (core::slice::from_mut(&mut p), core::slice::from_mut(&mut v));
            let mut single = Particles::new(ps, vs).unwrap();
            reference::step_one(
                scene,
                &(),
                &mut single,
                0,
                dt,
                &Settings::default().with_max_bounces(BOUNCES),
                &mut one,
                &mut pentagrid::NoEvents,
            );
        }
        assert_eq!(one.accounted(), 1, "{what}: reference accounting {one:?}");
        if same_bits(pos[i], p) && same_bits(vel[i], v) {
            continue;
        }
        differ += 1;
        assert!(
            one.collisions > 0,
            "{what}, step {step}: particle #{i} from p={:?} v={:?} differs from the reference \
             (accelerated p={:?} v={:?}, reference p={p:?} v={v:?}) although the reference \
             found no collision",
            p0[i],
            v0[i],
            pos[i],
            vel[i]
        );
        missed += usize::from(
            same_bits(pos[i], free_flight(p0[i], v0[i], dt)) && same_bits(vel[i], v0[i]),
        );
    }
    (s, differ, missed)
}

// ---------------------------------------------------------------------------------------
// (a) The paper's scene

fn paper_run(settings: Settings, conversion: Conversion) -> Vec<(StepStats, usize, usize)> {
    let scene = paper::scene();
    let mut storage = Box::new(PaperStorage::new());
    let mut pipeline = Pipeline::new(
        paper::grid(conversion),
        &scene,
        settings,
        storage.as_storage(),
    )
    .unwrap();
    let mut plume = paper::plume();
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    let conservative = settings.culling() == pentagrid::Culling::Conservative;
    let what = format!("paper scene, {settings:?}, {conversion:?}");
    let mut out = Vec::new();
    for frame in 1..=paper::FRAMES {
        plume.perturb(&mut vel);
        plume.emit(&mut pos, &mut vel);
        if conservative {
            let (s, _) = conservative_step(
                &what,
                frame,
                &mut pipeline,
                &&scene,
                &mut pos,
                &mut vel,
                paper::DT,
            );
            out.push((s, 0, 0));
        } else {
            out.push(sampled_step(
                &what,
                frame,
                &mut pipeline,
                &&scene,
                &mut pos,
                &mut vel,
                paper::DT,
            ));
        }
    }
    out
}

#[test]
fn paper_scene_conservative_matches_reference_bits() {
    for conversion in [Conversion::Precise, Conversion::Fast] {
        for shortcut in [true, false] {
            let settings = Settings::conservative(BOUNCES)
                .unwrap()
                .with_nearest_shortcut(shortcut)
                .with_strategy(Strategy::Grid);
            let steps = paper_run(settings, conversion);
            let last = steps.last().unwrap().0;
            let collisions: u64 = steps.iter().map(|s| s.0.collisions).sum();
            let tested: u64 = steps.iter().map(|s| s.0.tested()).sum();
            println!(
                "paper, conservative, {conversion:?}, nearest shortcut {shortcut}: {} frames, \
                 {} particles at the end, {tested} exact tests, {collisions} collisions, \
                 identical bits every frame",
                steps.len(),
                last.particles
            );
            // The scenario must actually collide, or bit equality says little.
            assert!(collisions > 10_000, "only {collisions} collisions");
            assert!(
                last.culled + last.far > last.particles / 2,
                "little culling: {last:?}"
            );
        }
    }
}

#[test]
fn paper_scene_without_cells_matches_reference_bits() {
    for conversion in [Conversion::Precise, Conversion::Fast] {
        for shortcut in [true, false] {
            let settings = Settings::conservative(BOUNCES)
                .unwrap()
                .with_nearest_shortcut(shortcut)
                .with_cells(false)
                .with_strategy(Strategy::Grid);
            let steps = paper_run(settings, conversion);
            let last = steps.last().unwrap().0;
            let collisions: u64 = steps.iter().map(|s| s.0.collisions).sum();
            let culled: u64 = steps.iter().map(|s| s.0.culled).sum();
            let candidates: u64 = steps.iter().map(|s| s.0.candidates).sum();
            println!(
                "paper, conservative, no 5-D cells, {conversion:?}, nearest shortcut {shortcut}: \
                 {} frames, {} particles at the end, {culled} culled by the lists, \
                 {candidates} candidates, {collisions} collisions, identical bits every frame",
                steps.len(),
                last.particles
            );
            assert!(collisions > 10_000, "only {collisions} collisions");
            // The position cells' lists decide the particles within reach of both objects
            // (with the shortcut on, the plume never reaches both).
            assert!(culled + candidates > 0 || shortcut);
        }
    }
}

#[test]
fn paper_scene_sampled_differs_only_by_culling() {
    let cases = [
        (1, 0.1, false),
        (4, 0.1, false),
        (16, 0.1, false),
        (64, 0.0, false),
        (256, 0.3, false),
        (1, 0.1, true),
        (16, 0.1, true),
    ];
    for (rays, e, shortcut) in cases {
        let settings = Settings::sampled(rays, e, BOUNCES)
            .unwrap()
            .with_nearest_shortcut(shortcut);
        let steps = paper_run(settings, Conversion::Precise);
        let differ: usize = steps.iter().map(|s| s.1).sum();
        let missed: usize = steps.iter().map(|s| s.2).sum();
        let collisions: u64 = steps.iter().map(|s| s.0.collisions).sum();
        let culled: u64 = steps.iter().map(|s| s.0.culled).sum();
        println!(
            "paper, sampled {rays} rays, error factor {e}, nearest shortcut {shortcut}: {} frames, \
             {culled} culled by cones, {collisions} collisions, {differ} particle-steps differ \
             from the reference (all of them collided there), {missed} of them moved freely",
            steps.len()
        );
        assert!(collisions > 10_000, "only {collisions} collisions");
    }
}

// ---------------------------------------------------------------------------------------
// (b) A mixed scene

const REGION: Aabb = Aabb::new(Vec3::new(-18.0, -2.0, -18.0), Vec3::new(18.0, 26.0, 18.0));
const GRID_BOUNDS: Aabb = Aabb::new(Vec3::new(-16.0, -1.0, -16.0), Vec3::new(16.0, 24.0, 16.0));
const N: usize = 20_000;
const STEPS: usize = 30;
const DT: f32 = 0.05;
const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);

fn mixed_scene(seed: u64) -> MixedScene {
    let mut rng = Rng::new(seed);
    let counts = Counts {
        spheres: 6,
        cuboids: 4,
        obbs: 4,
        planes: 3,
    };
    MixedScene::random(&mut rng, &GRID_BOUNDS, counts)
}

/// A particle somewhere in the region, slow or fast.
fn spawn(rng: &mut Rng) -> (Vec3, Vec3) {
    let p = pentagrid_tests::point_in(rng, &REGION);
    (p, random_velocity(rng, (0.05, 300.0)))
}

/// The scenario between steps, applied to the shared state: gravity, and particles that left
/// the region (or went non-finite) respawned.
fn advance(rng: &mut Rng, pos: &mut [Vec3], vel: &mut [Vec3]) {
    for (p, v) in pos.iter_mut().zip(vel.iter_mut()) {
        *v += GRAVITY * DT;
        if !(p.is_finite() && v.is_finite() && REGION.contains(*p)) {
            (*p, *v) = spawn(rng);
        }
    }
}

fn mixed_run<
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    grid: Grid<NX, NY, NZ, NU, NV>,
    settings: Settings,
    seed: u64,
) -> (StepStats, usize, usize) {
    let scene = mixed_scene(seed);
    let scene = scene.scene();
    let mut storage =
        HeapStorage::new(Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS, 1 << 16, 1 << 19);
    let mut pipeline = Pipeline::new(grid, &scene, settings, storage.as_storage()).unwrap();
    let mut rng = Rng::new(seed ^ 0xABCD);
    let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = (0..N).map(|_| spawn(&mut rng)).unzip();
    let conservative = settings.culling() == pentagrid::Culling::Conservative;
    let what = format!("mixed scene {seed}, {settings:?}, {:?}", grid.conversion());
    let mut total = StepStats::default();
    let (mut differ, mut missed) = (0, 0);
    for step in 1..=STEPS {
        advance(&mut rng, &mut pos, &mut vel);
        let s = if conservative {
            conservative_step(&what, step, &mut pipeline, &&scene, &mut pos, &mut vel, DT).0
        } else {
            let (s, d, m) =
                sampled_step(&what, step, &mut pipeline, &&scene, &mut pos, &mut vel, DT);
            differ += d;
            missed += m;
            s
        };
        total.merge(&s);
    }
    (total, differ, missed)
}

fn full_grid(conversion: Conversion) -> Grid<16, 8, 16, 32, 16> {
    Grid::new(
        GRID_BOUNDS,
        DirectionWindow::full(Vec3::Y).unwrap(),
        conversion,
    )
    .unwrap()
}

fn windowed_grid() -> Grid<8, 8, 8, 16, 8> {
    let window = DirectionWindow::around(Vec3::new(0.3, -1.0, 0.1), 1.2, 0.8).unwrap();
    Grid::new(GRID_BOUNDS, window, Conversion::Fast).unwrap()
}

#[test]
fn mixed_scene_conservative_matches_reference_bits() {
    for (seed, conversion) in [
        (1, Conversion::Precise),
        (2, Conversion::Fast),
        (3, Conversion::Precise),
    ] {
        for shortcut in [true, false] {
            let settings = Settings::conservative(BOUNCES)
                .unwrap()
                .with_nearest_shortcut(shortcut);
            let (t, _, _) = mixed_run(full_grid(conversion), settings, seed);
            println!(
                "mixed {seed}, conservative, {conversion:?}, shortcut {shortcut}: {STEPS} steps x \
                 {N} particles, {} collisions, {} hits, {} culled, {} candidates, {} out of bounds: \
                 identical bits every step",
                t.collisions, t.hits, t.culled, t.candidates, t.out_of_bounds
            );
            assert!(
                t.collisions > 1_000 && t.culled > 1_000 && t.out_of_bounds > 1_000,
                "{t:?}"
            );
        }
    }
    for (seed, shortcut) in [(5, true), (6, false)] {
        let settings = Settings::conservative(BOUNCES)
            .unwrap()
            .with_nearest_shortcut(shortcut)
            .with_cells(false);
        let (t, _, _) = mixed_run(full_grid(Conversion::Fast), settings, seed);
        println!(
            "mixed {seed}, conservative, no 5-D cells, shortcut {shortcut}: {STEPS} steps x {N} \
             particles, {} collisions, {} candidates: identical bits every step",
            t.collisions, t.candidates
        );
        assert!(t.collisions > 1_000 && t.candidates > 1_000, "{t:?}");
        let (t, _, _) = mixed_run(windowed_grid(), settings, seed);
        assert!(t.out_of_window == 0, "{t:?}");
    }
    let settings = Settings::conservative(BOUNCES).unwrap().with_cells(true);
    let (t, _, _) = mixed_run(windowed_grid(), settings, 4);
    println!(
        "mixed 4, conservative, windowed grid: {} collisions, {} out of window: identical bits",
        t.collisions, t.out_of_window
    );
    assert!(t.out_of_window > 1_000 && t.collisions > 1_000, "{t:?}");
}

#[test]
fn mixed_scene_sampled_differs_only_by_culling() {
    for (rays, e) in [(1, 0.1), (3, 0.1), (16, 0.1), (64, 0.0)] {
        let settings = Settings::sampled(rays, e, BOUNCES).unwrap();
        let (t, differ, missed) = mixed_run(full_grid(Conversion::Precise), settings, 5);
        println!(
            "mixed 5, sampled {rays} rays, error factor {e}: {} collisions, {differ} \
             particle-steps differ from the reference (all collided there), {missed} of them \
             moved freely",
            t.collisions
        );
        assert!(t.collisions > 1_000, "{t:?}");
    }
    let settings = Settings::sampled(8, 0.1, BOUNCES).unwrap();
    let (t, differ, _) = mixed_run(windowed_grid(), settings, 6);
    println!(
        "mixed 6, sampled 8 rays, windowed grid: {} collisions, {differ} differ",
        t.collisions
    );
}

// ---------------------------------------------------------------------------------------
// (c) Particles that end their step just short of a surface or just past it

/// A point of a surface of the scene and the outward normal there.
fn surface_point(rng: &mut Rng, scene: &MixedScene) -> (Vec3, Vec3) {
    let face = |rng: &mut Rng, h: Vec3| {
        let axis = (rng.next_u64() % 3) as usize;
        let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
        let mut p = h * Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
        p[axis] = sign * h[axis];
        let mut n = Vec3::ZERO;
        n[axis] = sign;
        (p, n)
    };
    loop {
        match rng.next_u64() % 4 {
            0 if !scene.spheres.is_empty() => {
                let s =
                    &scene.spheres[(rng.next_u64() % scene.spheres.len() as u64) as usize].shape;
                let n = pentagrid_tests::unit_vector(rng);
                return (s.center() + n * s.radius(), n);
            }
            1 if !scene.cuboids.is_empty() => {
                let c =
                    &scene.cuboids[(rng.next_u64() % scene.cuboids.len() as u64) as usize].shape;
                let (p, n) = face(rng, c.half_extents());
                return (c.center() + p, n);
            }
            2 if !scene.obbs.is_empty() => {
                let o = &scene.obbs[(rng.next_u64() % scene.obbs.len() as u64) as usize].shape;
                let (p, n) = face(rng, o.shape().half_extents());
                return (o.rotation() * p + o.translation(), o.rotation() * n);
            }
            3 if !scene.planes.is_empty() => {
                let h = &scene.planes[(rng.next_u64() % scene.planes.len() as u64) as usize].shape;
                let q = pentagrid_tests::point_in(rng, &GRID_BOUNDS);
                return (q - h.normal() * h.signed_distance(q), h.normal());
            }
            _ => {}
        }
    }
}

/// A particle whose step ends a tiny relative distance before or after `x`, coming from
/// outside at up to 80 degrees from the normal.
fn aimed_particle(rng: &mut Rng, x: Vec3, n: Vec3) -> (Vec3, Vec3) {
    let (t1, t2) = n.any_orthonormal_pair();
    let tilt = rng.range(0.0, 1.4);
    let turn = rng.range(0.0, std::f32::consts::TAU);
    let u = -(n * tilt.cos() + (t1 * turn.cos() + t2 * turn.sin()) * tilt.sin());
    let reach = pentagrid_tests::log_uniform(rng, 0.01, 20.0);
    let delta =
        pentagrid_tests::log_uniform(rng, 1e-6, 1e-2) * if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    (x - u * reach, u * (reach * (1.0 + delta) / DT))
}

#[test]
fn particles_ending_at_surfaces_match_reference_bits() {
    for seed in [7, 8, 9] {
        let owned = mixed_scene(seed);
        let scene = owned.scene();
        for (conversion, shortcut) in [(Conversion::Precise, false), (Conversion::Fast, true)] {
            let settings = Settings::conservative(BOUNCES)
                .unwrap()
                .with_nearest_shortcut(shortcut);
            let mut storage = HeapStorage::new(2048, 1 << 16, 1 << 19);
            let mut pipeline = Pipeline::new(
                full_grid(conversion),
                &scene,
                settings,
                storage.as_storage(),
            )
            .unwrap();
            let mut rng = Rng::new(seed * 31);
            let (mut total, mut hits) = (0, 0);
            for step in 1..=10 {
                let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = (0..N)
                    .map(|_| {
                        let (x, n) = surface_point(&mut rng, &owned);
                        aimed_particle(&mut rng, x, n)
                    })
                    .unzip();
                let what =
                    format!("surface particles, scene {seed}, {conversion:?}, shortcut {shortcut}");
                let (s, _) =
                    conservative_step(&what, step, &mut pipeline, &&scene, &mut pos, &mut vel, DT);
                total += s.particles;
                hits += s.collisions;
            }
            println!(
                "surface particles, scene {seed}, {conversion:?}, shortcut {shortcut}: {total} \
                 particles, {hits} collisions: identical bits"
            );
            assert!(hits > total / 4, "{hits} of {total}");
        }
    }
}
