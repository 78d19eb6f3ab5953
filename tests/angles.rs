//! Carried angles (`Particles::with_angles`): the 5-D cells bin a particle from the angles
//! its caller hands over, after a cone test of its actual displacement against the chosen
//! cell, so that wrong angles cost time, never a hit.
//!
//! - With correct angles (the grid's own, `Grid::angles`), a step has the bits *and the
//!   counts* of the same step without them.
//! - With angles off by a little (1e-7 to 1e-3 rad), by half a cell, by a lot (anywhere),
//!   NaN, infinite, outside the window (a partial window), stale (the angles of the first
//!   step kept for every later one), a step has the bits of the reference brute force
//!   (`reference::step`) and of the same step without angles, every step, in several scenes
//!   of spheres, boxes, oriented boxes and planes, with both conversions and the
//!   nearest-object shortcut on and off; and no collision is missed.
//! - Angles off by half a cell do name other cells (the table's cells differ): the angles
//!   are used, not ignored.
//! - The split API (`step_slice`, `insert_cell`, `step_one`), a view with free balls,
//!   separate arrays (`SoaParticles::with_angles`) and the parallel stepper
//!   (`pentagrid_std`, both modes, two threads) read them too, with the same bits.
//!
//! Run with `--nocapture` for the totals per kind of angles.

use glam::Vec3;
use pentagrid::direction::Spherical;
use pentagrid::{
    Aabb, ClearanceKey, Conversion, DirectionWindow, Frame, FreeBall, Grid, HeapStorage, OnMiss,
    Particles, Pipeline, Settings, SoaParticles, StepError, StepStats,
};
use pentagrid_std::parallel::{ParallelStepper, StepMode};
use pentagrid_tests::{
    assert_accounted, first_difference, random_particles, reference_step, Counts, HitCounts,
    MixedScene, Rng,
};

type TestGrid = Grid<12, 12, 12, 24, 12>;

/// How the carried angles relate to the velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// The grid's own angles of each velocity.
    Correct,
    /// Off by up to the given angle (radians) in each of azimuth and elevation.
    Off(f32),
    /// Anywhere on the sphere.
    Random,
    /// NaN in one or both angles.
    Nan,
    /// Infinite.
    Infinite,
    /// Outside any window: azimuth and elevation beyond ±π and ±π/2.
    Outside,
    /// The first step's angles, kept for every later step (stale after bounces).
    Stale,
}

const KINDS: [Kind; 10] = [
    Kind::Correct,
    Kind::Off(1.0e-7),
    Kind::Off(1.0e-5),
    Kind::Off(1.0e-3),
    Kind::Off(0.15),
    Kind::Random,
    Kind::Nan,
    Kind::Infinite,
    Kind::Outside,
    Kind::Stale,
];

fn carried(kind: Kind, grid: &TestGrid, vel: &[Vec3], rng: &mut Rng) -> Vec<Spherical> {
    vel.iter()
        .map(|&v| {
            let s = grid.angles(v);
            match kind {
                Kind::Correct | Kind::Stale => s,
                Kind::Off(a) => Spherical {
                    azimuth: s.azimuth + rng.range(-a, a),
                    elevation: s.elevation + rng.range(-a, a),
                },
                Kind::Random => Spherical {
                    azimuth: rng.range(-4.0, 4.0),
                    elevation: rng.range(-2.0, 2.0),
                },
                Kind::Nan => match rng.next_u64() % 3 {
                    0 => Spherical {
                        azimuth: f32::NAN,
                        ..s
                    },
                    1 => Spherical {
                        elevation: f32::NAN,
                        ..s
                    },
                    _ => Spherical {
                        azimuth: f32::NAN,
                        elevation: f32::NAN,
                    },
                },
                Kind::Infinite => Spherical {
                    azimuth: if rng.unit() < 0.5 {
                        f32::INFINITY
                    } else {
                        f32::NEG_INFINITY
                    },
                    elevation: if rng.unit() < 0.5 {
                        s.elevation
                    } else {
                        f32::INFINITY
                    },
                },
                Kind::Outside => Spherical {
                    azimuth: s.azimuth + 7.0,
                    elevation: s.elevation - 3.5,
                },
            }
        })
        .collect()
}

/// One scene with a window and settings.
struct Case {
    name: &'static str,
    seed: u64,
    counts: Counts,
    window: Option<(f32, f32)>,
}

const CASES: [Case; 3] = [
    Case {
        name: "spheres and planes, full window",
        seed: 12,
        counts: Counts {
            spheres: 24,
            cuboids: 0,
            obbs: 0,
            planes: 3,
        },
        window: None,
    },
    Case {
        name: "boxes, oriented boxes, full window",
        seed: 120,
        counts: Counts {
            spheres: 4,
            cuboids: 12,
            obbs: 12,
            planes: 1,
        },
        window: None,
    },
    Case {
        name: "mixture, partial window",
        seed: 1_200,
        counts: Counts {
            spheres: 10,
            cuboids: 6,
            obbs: 6,
            planes: 2,
        },
        window: Some((1.2, 0.9)),
    },
];

const PARTICLES: usize = 6_000;
const STEPS: usize = 6;
const DT: f32 = 0.05;

#[derive(Debug, Default, Clone, Copy)]
struct Totals {
    particle_steps: u64,
    collisions: u64,
    misses: u64,
    differ_reference: u64,
    differ_plain: u64,
    cells_differ: u64,
}

/// Every kind of angles in one scene, with one conversion and shortcut setting.
fn run(case: &Case, conversion: Conversion, shortcut: bool, kind: Kind) -> Totals {
    let region = Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0));
    let bounds = Aabb::new(Vec3::splat(-9.0), Vec3::splat(9.0));
    let mut rng = Rng::new(case.seed);
    let mixed = MixedScene::random(&mut rng, &region, case.counts);
    let scene = mixed.scene();
    let window = match case.window {
        None => DirectionWindow::full(Vec3::Y).unwrap(),
        Some((az, el)) => DirectionWindow::around(Vec3::new(0.3, 1.0, 0.2), az, el).unwrap(),
    };
    let grid = TestGrid::new(bounds, window, conversion).unwrap();
    let settings = Settings::conservative(4)
        .unwrap()
        .with_nearest_shortcut(shortcut)
        .with_cells(true);
    let mut st_a = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
    let mut st_b = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
    let mut with = Pipeline::new(grid, scene, settings, st_a.as_storage()).unwrap();
    let mut plain = Pipeline::new(grid, scene, settings, st_b.as_storage()).unwrap();
    let (mut pos, mut vel) = random_particles(&mut rng, PARTICLES, &region, (0.5, 200.0));
    let mut stale = Vec::new();
    let mut t = Totals::default();
    let (mut hits, mut ref_hits) = (HitCounts::default(), HitCounts::default());
    for step in 0..STEPS {
        let angles = if kind == Kind::Stale && step > 0 {
            stale.clone()
        } else {
            carried(kind, &grid, &vel, &mut rng)
        };
        if step == 0 {
            stale = angles.clone();
        }
        let (mut rp, mut rv) = (pos.clone(), vel.clone());
        reference_step(&scene, &mut rp, &mut rv, DT, 4, &mut ref_hits).unwrap();
        let (mut pp, mut pv) = (pos.clone(), vel.clone());
        let sp = plain
            .step(&mut Particles::new(&mut pp, &mut pv).unwrap(), DT)
            .unwrap();
        hits.reset(pos.len());
        let sw = with
            .step_with(
                &mut Particles::new(&mut pos, &mut vel)
                    .unwrap()
                    .with_angles(&angles)
                    .unwrap(),
                DT,
                &(),
                &mut hits,
            )
            .unwrap();
        assert_accounted(case.name, PARTICLES, &sw);
        t.particle_steps += PARTICLES as u64;
        t.collisions += ref_hits.count() as u64;
        t.misses += (0..PARTICLES)
            .filter(|&i| ref_hits.collided(i) && !hits.collided(i))
            .count() as u64;
        if let Some(i) = first_difference(&pos, &vel, &rp, &rv) {
            t.differ_reference += 1;
            eprintln!(
                "{} {kind:?} step {step}: particle {i} differs from the reference",
                case.name
            );
        }
        if first_difference(&pos, &vel, &pp, &pv).is_some() {
            t.differ_plain += 1;
        }
        if with.cells_used() != plain.cells_used() {
            t.cells_differ += 1;
        }
        if kind == Kind::Correct && conversion == Conversion::Precise {
            assert_eq!(sw, sp, "{}: correct angles, other counts", case.name);
        }
        // The run goes on from the reference's state (the same bits, when it passes).
        (pos, vel) = (rp, rv);
    }
    t
}

/// Every kind of angles: the reference's bits, the bits without angles, no miss.
#[test]
fn wrong_angles_never_miss() {
    let mut any_collision = 0;
    for kind in KINDS {
        let mut all = Totals::default();
        for case in &CASES {
            for conversion in [Conversion::Precise, Conversion::Fast] {
                for shortcut in [false, true] {
                    let t = run(case, conversion, shortcut, kind);
                    all.particle_steps += t.particle_steps;
                    all.collisions += t.collisions;
                    all.misses += t.misses;
                    all.differ_reference += t.differ_reference;
                    all.differ_plain += t.differ_plain;
                    all.cells_differ += t.cells_differ;
                }
            }
        }
        println!(
            "{kind:?}: particle-steps {} collisions {} misses {} steps differing from the \
             reference {} / from the step without angles {}; steps whose table differs {}",
            all.particle_steps,
            all.collisions,
            all.misses,
            all.differ_reference,
            all.differ_plain,
            all.cells_differ
        );
        assert_eq!(all.misses, 0, "{kind:?}");
        assert_eq!(all.differ_reference, 0, "{kind:?}");
        assert_eq!(all.differ_plain, 0, "{kind:?}");
        if kind == Kind::Off(0.15) {
            // Half a cell off (cells are 0.26 rad wide in azimuth): other cells are named
            // and pass the cone test, so the angles were read.
            assert!(all.cells_differ > 0, "{kind:?}: the angles were not used");
        }
        if kind == Kind::Nan {
            // Refused every time: the velocity's own cells, the same table. (Infinite and
            // outside angles are clamped to an edge cell of a full window, which the cone
            // test may accept for a particle heading there: sound, and counted.)
            assert_eq!(all.cells_differ, 0, "{kind:?}");
        }
        any_collision += all.collisions;
    }
    assert!(any_collision > 10_000, "{any_collision}");
}

/// A length mismatch is an error; an empty view takes empty angles.
#[test]
fn angles_length_mismatch() {
    let (mut p, mut v) = (vec![Vec3::ZERO; 3], vec![Vec3::X; 3]);
    let two = [Spherical::default(); 2];
    let err = Particles::new(&mut p, &mut v).unwrap().with_angles(&two);
    assert!(matches!(err, Err(StepError::LengthMismatch)));
    let (mut p, mut v) = (Vec::<Vec3>::new(), Vec::<Vec3>::new());
    assert!(Particles::new(&mut p, &mut v)
        .unwrap()
        .with_angles(&[])
        .is_ok());
    let (mut p, mut v) = (vec![Vec3::ZERO; 3], vec![Vec3::X; 3]);
    let three = [Spherical::default(); 3];
    let parts = Particles::new(&mut p, &mut v)
        .unwrap()
        .with_angles(&three)
        .unwrap();
    assert_eq!(parts.angles().map(<[Spherical]>::len), Some(3));
}

/// The split API (first pass, deferred cells inserted in order, then `step_one`) and a view
/// with free balls read the angles too, with the bits of the plain step.
#[test]
fn split_api_and_balls_read_angles() {
    let region = Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0));
    let mut rng = Rng::new(77);
    let mixed = MixedScene::random(
        &mut rng,
        &region,
        Counts {
            spheres: 16,
            cuboids: 4,
            obbs: 4,
            planes: 2,
        },
    );
    let scene = mixed.scene();
    let grid = TestGrid::new(
        Aabb::new(Vec3::splat(-9.0), Vec3::splat(9.0)),
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Precise,
    )
    .unwrap();
    let settings = Settings::conservative(4)
        .unwrap()
        .with_nearest_shortcut(false)
        .with_cells(true);
    let (pos0, vel0) = random_particles(&mut rng, 5_000, &region, (0.5, 200.0));
    // Off by half a cell: many name other cells (and pass the cone test).
    let angles = carried(Kind::Off(0.15), &grid, &vel0, &mut rng);

    let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
    let mut plain = Pipeline::new(grid, scene, settings, st.as_storage()).unwrap();
    let (mut pp, mut pv) = (pos0.clone(), vel0.clone());
    plain
        .step(&mut Particles::new(&mut pp, &mut pv).unwrap(), DT)
        .unwrap();

    // The split API.
    let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
    let mut split = Pipeline::new(grid, scene, settings, st.as_storage()).unwrap();
    let (mut sp, mut sv) = (pos0.clone(), vel0.clone());
    let frame: Frame = split.begin_frame(DT).unwrap();
    let mut stats = StepStats::default();
    let mut missing = Vec::new();
    {
        let mut parts = Particles::new(&mut sp, &mut sv)
            .unwrap()
            .with_angles(&angles)
            .unwrap();
        split.check(&parts).unwrap();
        split.step_slice(
            &frame,
            &mut parts,
            &(),
            &mut stats,
            |i, key| missing.push((i, key)),
            &mut pentagrid::NoEvents,
        );
    }
    for &(i, key) in &missing {
        split.insert_cell(key, &mut stats);
        let mut parts = Particles::new(&mut sp, &mut sv)
            .unwrap()
            .with_angles(&angles)
            .unwrap();
        split.step_one(
            &frame,
            &mut parts,
            i,
            OnMiss::Exact,
            &mut stats,
            &mut pentagrid::NoEvents,
        );
    }
    split.end_frame(&frame, &mut stats);
    assert_accounted("split", 5_000, &stats);
    assert_eq!(first_difference(&sp, &sv, &pp, &pv), None, "split API");
    assert_ne!(
        split.cells_used(),
        plain.cells_used(),
        "the split API did not read the angles"
    );

    // Free balls.
    let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
    let mut balled = Pipeline::new(grid, scene, settings, st.as_storage()).unwrap();
    let (mut bp, mut bv) = (pos0.clone(), vel0.clone());
    let mut balls = vec![FreeBall::UNKNOWN; bp.len()];
    let mut key = ClearanceKey::NONE;
    balled
        .step(
            &mut Particles::new(&mut bp, &mut bv)
                .unwrap()
                .with_clearance(&mut balls, &mut key)
                .unwrap()
                .with_angles(&angles)
                .unwrap(),
            DT,
        )
        .unwrap();
    assert_eq!(first_difference(&bp, &bv, &pp, &pv), None, "free balls");

    // Separate arrays: the vector first pass and the staged one (kinematic objects would
    // force the latter; a free-ball-less plain pipeline takes the former).
    let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
    let mut soa = Pipeline::new(grid, scene, settings, st.as_storage()).unwrap();
    let split3 = |v: &[Vec3]| -> [Vec<f32>; 3] {
        [
            v.iter().map(|a| a.x).collect(),
            v.iter().map(|a| a.y).collect(),
            v.iter().map(|a| a.z).collect(),
        ]
    };
    let [mut x, mut y, mut z] = split3(&pos0);
    let [mut vx, mut vy, mut vz] = split3(&vel0);
    assert!(matches!(
        SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz)
            .unwrap()
            .with_angles(&angles[..10]),
        Err(StepError::LengthMismatch)
    ));
    soa.step_soa(
        &mut SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz)
            .unwrap()
            .with_angles(&angles)
            .unwrap(),
        DT,
    )
    .unwrap();
    let join = |a: &[f32], b: &[f32], c: &[f32]| -> Vec<Vec3> {
        (0..a.len()).map(|i| Vec3::new(a[i], b[i], c[i])).collect()
    };
    let (op, ov) = (join(&x, &y, &z), join(&vx, &vy, &vz));
    assert_eq!(
        first_difference(&op, &ov, &pp, &pv),
        None,
        "separate arrays"
    );
    assert_ne!(
        soa.cells_used(),
        plain.cells_used(),
        "separate arrays did not read the angles"
    );

    // The parallel stepper (both modes, two threads): the views it splits keep the angles.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for mode in [StepMode::Fused, StepMode::Phased] {
        let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 16, 1 << 20);
        let mut par = Pipeline::new(grid, scene, settings, st.as_storage()).unwrap();
        let (mut qp, mut qv) = (pos0.clone(), vel0.clone());
        let mut stepper = ParallelStepper::with_chunk_size(512).with_mode(mode);
        pool.install(|| {
            stepper
                .step(
                    &mut par,
                    &mut Particles::new(&mut qp, &mut qv)
                        .unwrap()
                        .with_angles(&angles)
                        .unwrap(),
                    DT,
                )
                .unwrap()
        });
        assert_eq!(first_difference(&qp, &qv, &pp, &pv), None, "{mode:?}");
        assert_ne!(
            par.cells_used(),
            plain.cells_used(),
            "{mode:?}: the angles were not read"
        );
    }
}
