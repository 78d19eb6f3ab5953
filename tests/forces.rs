//! Forces in the same pass as the step (`pentagrid::forces`): the fused step gives the bits of
//! applying the forces to every particle first and then stepping — on the accelerated path,
//! the reference path and the parallel driver (both of its modes, 1, 2 and 3 threads) — with
//! the same statistics, for uniform gravity, gravity on one group, and a closure (drag and a
//! position-dependent wind).

use glam::Vec3;
use pentagrid::{
    reference, Aabb, Conversion, DirectionWindow, Forces, Gravity, GravityOn, Grid, NoEvents,
    Particles, Pipeline, Settings, StepStats,
};
use pentagrid_std::parallel::{ParallelStepper, StepMode};
use pentagrid_tests::{first_difference, random_velocity, Counts, HeapStorage, MixedScene, Rng};

const BOUNDS: Aabb = Aabb::new(Vec3::new(-16.0, -1.0, -16.0), Vec3::new(16.0, 24.0, 16.0));
const REGION: Aabb = Aabb::new(Vec3::new(-18.0, -2.0, -18.0), Vec3::new(18.0, 26.0, 18.0));
const N: usize = 6_000;
const STEPS: usize = 12;
const DT: f32 = 1.0 / 60.0;
const BOUNCES: u32 = 4;
type TestGrid = Grid<16, 8, 16, 32, 16>;

fn grid() -> TestGrid {
    Grid::new(
        BOUNDS,
        DirectionWindow::full(Vec3::Y).expect("window"),
        Conversion::Precise,
    )
    .expect("grid")
}

fn scene() -> MixedScene {
    let counts = Counts {
        spheres: 6,
        cuboids: 4,
        obbs: 4,
        planes: 3,
    };
    MixedScene::random(&mut Rng::new(5), &BOUNDS, counts)
}

/// Particles in and around the grid, a few non-finite ones among them.
fn particles() -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(17);
    let (mut p, mut v): (Vec<Vec3>, Vec<Vec3>) = (0..N)
        .map(|_| {
            (
                pentagrid_tests::point_in(&mut rng, &REGION),
                random_velocity(&mut rng, (0.05, 120.0)),
            )
        })
        .unzip();
    p[10].x = f32::NAN;
    v[20].y = f32::INFINITY;
    (p, v)
}

/// Drag and a wind that depends on the height.
fn drag_and_wind(_: usize, p: Vec3, v: Vec3, dt: f32) -> Vec3 {
    let wind = Vec3::new(2.0 + 0.1 * p.y, 0.0, -1.0);
    v + (wind - v) * (0.3 * dt)
}

/// The forces first, as a separate pass.
fn apply<F: Forces>(forces: &F, p: &[Vec3], v: &mut [Vec3]) {
    for (i, (p, v)) in p.iter().zip(v.iter_mut()).enumerate() {
        *v = forces.velocity(i, *p, *v, DT);
    }
}

fn assert_same(what: &str, a: (&[Vec3], &[Vec3]), b: (&[Vec3], &[Vec3])) {
    if let Some(i) = first_difference(a.0, a.1, b.0, b.1) {
        panic!(
            "{what}: particle {i} differs: {:?} {:?} against {:?} {:?}",
            a.0[i], a.1[i], b.0[i], b.1[i]
        );
    }
}

/// Every path, fused against forces-first, over several steps.
fn check<F: Forces + Sync>(name: &str, forces: &F) {
    let scene = scene();
    let scene = scene.scene();
    let cells = TestGrid::POSITION_CELLS;
    let (mut sa, mut sb) = (
        HeapStorage::new(cells, 1 << 15, 1 << 18),
        HeapStorage::new(cells, 1 << 15, 1 << 18),
    );
    let settings = Settings::default();
    let mut first = Pipeline::new(grid(), &scene, settings, sa.as_storage()).expect("pipeline");
    let mut fused = Pipeline::new(grid(), &scene, settings, sb.as_storage()).expect("pipeline");
    let (p0, v0) = particles();
    let (mut pa, mut va) = (p0.clone(), v0.clone());
    let (mut pb, mut vb) = (p0.clone(), v0.clone());
    let (mut pr, mut vr) = (p0.clone(), v0.clone());
    let (mut prf, mut vrf) = (p0.clone(), v0.clone());
    let mut hits = 0;
    for step in 0..STEPS {
        // Accelerated.
        apply(forces, &pa, &mut va);
        let a = first
            .step(&mut Particles::new(&mut pa, &mut va).unwrap(), DT)
            .unwrap();
        let b = fused
            .step_with(
                &mut Particles::new(&mut pb, &mut vb).unwrap(),
                DT,
                forces,
                &mut NoEvents,
            )
            .unwrap();
        assert_same(
            &format!("{name}, step {step}, pipeline"),
            (&pa, &va),
            (&pb, &vb),
        );
        assert_eq!(a, b, "{name}, step {step}: pipeline statistics");
        hits += a.hits;
        // Reference.
        apply(forces, &pr, &mut vr);
        let r = reference::step(
            &scene,
            &mut Particles::new(&mut pr, &mut vr).unwrap(),
            DT,
            &Settings::default().with_max_bounces(BOUNCES),
        )
        .unwrap();
        let rf = reference::step_with(
            &scene,
            &(),
            &mut Particles::new(&mut prf, &mut vrf).unwrap(),
            DT,
            &Settings::default().with_max_bounces(BOUNCES),
            forces,
            &mut NoEvents,
        )
        .unwrap();
        assert_same(
            &format!("{name}, step {step}, reference"),
            (&pr, &vr),
            (&prf, &vrf),
        );
        assert_eq!(r, rf, "{name}, step {step}: reference statistics");
        // Conservative culling: the accelerated path has the reference's bits.
        assert_same(
            &format!("{name}, step {step}, paths"),
            (&pa, &va),
            (&pr, &vr),
        );
    }
    assert!(hits > 100, "{name}: too few hits ({hits}) to test anything");

    // The parallel driver, from the same start, against the single-threaded fused step.
    let (mut ps, mut vs) = (p0.clone(), v0.clone());
    let mut ss = HeapStorage::new(cells, 1 << 15, 1 << 18);
    let mut single = Pipeline::new(grid(), &scene, settings, ss.as_storage()).expect("pipeline");
    let mut expected: Vec<(Vec<Vec3>, Vec<Vec3>, StepStats)> = Vec::new();
    for _ in 0..3 {
        let s = single
            .step_with(
                &mut Particles::new(&mut ps, &mut vs).unwrap(),
                DT,
                forces,
                &mut NoEvents,
            )
            .unwrap();
        expected.push((ps.clone(), vs.clone(), s));
    }
    for mode in [StepMode::Fused, StepMode::Phased] {
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let (mut pp, mut vp) = (p0.clone(), v0.clone());
            let mut sp = HeapStorage::new(cells, 1 << 15, 1 << 18);
            let mut pipe =
                Pipeline::new(grid(), &scene, settings, sp.as_storage()).expect("pipeline");
            let mut stepper = ParallelStepper::with_chunk_size(1_000).with_mode(mode);
            for (k, (ep, ev, es)) in expected.iter().enumerate() {
                let report = pool
                    .install(|| {
                        stepper.step_with(
                            &mut pipe,
                            &mut Particles::new(&mut pp, &mut vp).unwrap(),
                            DT,
                            forces,
                            &mut pentagrid::NoEvents,
                        )
                    })
                    .unwrap();
                let what = format!("{name}, {mode:?}, {threads} threads, step {k}");
                assert_same(&what, (&pp, &vp), (ep, ev));
                assert_eq!(&report.stats, es, "{what}: statistics");
            }
        }
    }
}

#[test]
fn uniform_gravity_fused_is_forces_then_step() {
    check("gravity", &Gravity(Vec3::new(0.0, -9.81, 0.0)));
}

#[test]
fn gravity_on_one_group_fused_is_forces_then_step() {
    check(
        "gravity on a group",
        &GravityOn {
            gravity: Vec3::new(0.0, -30.0, 0.0),
            range: 1_000..4_000,
        },
    );
}

#[test]
fn a_closure_fused_is_forces_then_step() {
    check("drag and wind", &drag_and_wind);
}

#[test]
fn no_forces_is_the_plain_step() {
    check("none", &());
}

#[test]
fn a_refused_step_applies_no_forces() {
    let scene = scene();
    let scene = scene.scene();
    let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 12, 1 << 14);
    let mut pipe = Pipeline::new(grid(), &scene, Settings::default(), st.as_storage()).unwrap();
    let (mut p, mut v) = particles();
    let v0 = v.clone();
    let g = Gravity(Vec3::new(0.0, -9.81, 0.0));
    for dt in [0.0_f32.next_down(), f32::NAN, f32::INFINITY] {
        let mut parts = Particles::new(&mut p, &mut v).unwrap();
        assert!(pipe.step_with(&mut parts, dt, &g, &mut NoEvents).is_err());
        assert!(reference::step_with(
            &scene,
            &(),
            &mut parts,
            dt,
            &Settings::default().with_max_bounces(BOUNCES),
            &g,
            &mut NoEvents
        )
        .is_err());
    }
    assert!(
        v.iter()
            .zip(&v0)
            .all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)),
        "a refused step changed velocities"
    );
}
