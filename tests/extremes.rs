//! Extremes: one named test per edge of the input space, each comparing the accelerated step
//! with the brute-force reference (bits and collided-particle sets, conservative culling with
//! the nearest-object shortcut on and off) and checking the accounting, and where the edge
//! has a documented rule, the rule itself.
//!
//! # Precision far from the origin
//! Positions are `f32`. Between 2^16 and 2^17 (65,536 to 131,072, so at 1e5) one ulp is
//! 2^-7 = 0.0078 units; between 2^19 and 2^20 (at 1e6) it is 2^-4 = 0.0625 units: a particle
//! there moves in steps of 6 cm, and one slower than half an ulp per step (3.75 units/s at
//! 1e6 with dt = 1/120) does not move at all. The exact test still never lets a particle
//! through a surface: after a hit the particle is pushed out along the normal by the skin
//! `8 ε max(1, |x|∞)` (0.095 units at 1e5, 0.95 at 1e6 — 12 and 15 ulps), and a half-space's
//! crossing is decided on the rounded end point of the segment. `far_from_origin_1e5` and
//! `far_from_origin_1e6` check it: of 20,000 particles fired for 30 steps at a ground plane, a
//! tilted plane and a sphere placed there, none ends a step inside one, and none flies freely
//! through the sphere (computed in `f64` from the stored `f32` parameters), beyond what `f32`
//! can resolve there: 0 for the ground (its signed distance `y - offset` is exact); for the
//! tilted plane, the rounding bound of evaluating `n · x - offset` in `f32` (about 9 ulps of
//! the coordinate, 0.58 units at 1e6); for the sphere, the rounding of a segment's end point
//! (`√3/2` ulp), since a segment that passes just outside the sphere can end inside once its
//! end point is rounded. Measured (printed with `--nocapture`): at 1e5 no particle ends inside
//! any surface, and the deepest free flight through the sphere's surface is 0.004 units (0.5
//! ulp); at 1e6 the deepest ends inside are 0.146 units (2.3 ulps) for the tilted plane and
//! 0.022 (0.34 ulp) for the sphere, the deepest free flight through the sphere's surface 0.039
//! (0.62 ulp), and nothing ends below the ground.

use glam::{Quat, Vec3};
use pentagrid::direction::FAST_MAX_ANGLE_ERROR;
use pentagrid::shape::{AnyShape, Capsule, Cuboid, Cylinder, HalfSpace, Obb, Sphere};
use pentagrid::{
    integrate, reference, Aabb, Collider, Conversion, Culling, DirectionWindow, Grid, Particles,
    Pipeline, Response, Settings, StepError, StepStats,
};
use pentagrid_std::parallel::ParallelStepper;
use pentagrid_tests::{
    accelerated_step, assert_accounted, log_uniform, point_in, reference_step, same_bits,
    unit_vector, HeapStorage, HitCounts, Rng, Tally,
};

const BOUNCES: u32 = 4;
const DT: f32 = 1.0 / 60.0;

type G = Grid<8, 8, 8, 16, 8>;
type Scene<'a> = &'a [Collider<AnyShape>];

fn bounds() -> Aabb {
    Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0))
}

fn grid(conversion: Conversion) -> G {
    G::new(
        bounds(),
        DirectionWindow::full(Vec3::Y).unwrap(),
        conversion,
    )
    .unwrap()
}

/// One object of each built-in kind inside [`bounds`].
fn scene() -> Vec<Collider<AnyShape>> {
    let r = Response::new(0.5, 0.1).unwrap();
    let shapes = [
        AnyShape::Sphere(Sphere::new(Vec3::new(0.0, 2.0, 0.0), 2.0).unwrap()),
        AnyShape::HalfSpace(HalfSpace::new(Vec3::new(0.0, -8.0, 0.0), Vec3::Y).unwrap()),
        AnyShape::Cuboid(Cuboid::new(Vec3::new(5.0, -3.0, 5.0), Vec3::new(1.5, 0.5, 2.0)).unwrap()),
        AnyShape::Obb(
            Obb::oriented(
                Vec3::new(-5.0, 3.0, -4.0),
                Vec3::new(2.0, 0.2, 1.0),
                Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.7, -0.2),
            )
            .unwrap(),
        ),
        AnyShape::Capsule(
            Capsule::new(Vec3::new(-5.0, -4.0, 5.0), Vec3::new(-3.0, -2.0, 6.0), 0.7).unwrap(),
        ),
        AnyShape::Cylinder(
            Cylinder::new(Vec3::new(5.0, 4.0, -5.0), Vec3::new(5.0, 7.0, -5.0), 1.2).unwrap(),
        ),
    ];
    shapes.iter().map(|s| Collider::new(*s, r)).collect()
}

fn finite(p: Vec3, v: Vec3) -> bool {
    p.is_finite() && v.is_finite()
}

/// Step conservative pipelines (nearest shortcut on and off) and the reference `steps`
/// times from `pos`/`vel`, continuing from the reference's state; panic on any difference
/// in bits or collided particles, on incomplete accounting, or on a NaN appearing in a
/// particle that was finite. Returns the reference's tally and the pipelines' summed stats.
fn agree<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    what: &str,
    grid: Grid<NX, NY, NZ, NU, NV>,
    scene: Scene<'_>,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    dt: f32,
    steps: usize,
) -> (Tally, StepStats) {
    let n = pos.len();
    let cells = Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS;
    let mut st = [
        HeapStorage::new(cells, 1 << 15, 1 << 17),
        HeapStorage::new(cells, 1 << 15, 1 << 17),
    ];
    let [a, b] = &mut st;
    // The 5-D cells (their direction window, candidates and culls are what is checked).
    let settings = Settings::conservative(BOUNCES).unwrap().with_cells(true);
    let mut pipelines = [
        Pipeline::new(grid, scene, settings, a.as_storage()).unwrap(),
        Pipeline::new(
            grid,
            scene,
            settings.with_nearest_shortcut(false),
            b.as_storage(),
        )
        .unwrap(),
    ];
    let mut tally = Tally::default();
    let mut stats = StepStats::default();
    let (mut ref_hits, mut hits) = (HitCounts::default(), HitCounts::default());
    for step in 0..steps {
        let (p0, v0) = (pos.to_vec(), vel.to_vec());
        let r = reference_step(scene, pos, vel, dt, BOUNCES, &mut ref_hits).unwrap();
        assert_accounted(&format!("{what}, reference, step {step}"), n, &r);
        for i in 0..n {
            if finite(p0[i], v0[i]) {
                assert!(
                    !pos[i].is_nan() && !vel[i].is_nan(),
                    "{what}, step {step}: NaN from a finite particle #{i} p={:?} v={:?}: \
                     p={:?} v={:?}",
                    p0[i],
                    v0[i],
                    pos[i],
                    vel[i]
                );
            }
        }
        tally.particle_steps += n as u64;
        tally.collisions += ref_hits.count() as u64;
        for (k, pipeline) in pipelines.iter_mut().enumerate() {
            let (mut ap, mut av) = (p0.clone(), v0.clone());
            let s = accelerated_step(pipeline, &mut ap, &mut av, dt, &mut hits).unwrap();
            let label = format!("{what}, shortcut {}, step {step}", k == 0);
            assert_accounted(&label, n, &s);
            let (t, first) = Tally::compare(&ap, &av, &hits, pos, vel, &ref_hits);
            if let Some(i) = first {
                panic!(
                    "{label}: {t:?}; #{i} from p={:?} v={:?}: accelerated p={:?} v={:?}, \
                     reference p={:?} v={:?}",
                    p0[i], v0[i], ap[i], av[i], pos[i], vel[i]
                );
            }
            assert_eq!((t.misses, t.extra), (0, 0), "{label}");
            stats.merge(&s);
        }
    }
    (tally, stats)
}

/// Step a sampled pipeline and the reference `steps` times (continuing from the
/// reference's state); every bit difference must be a particle the reference saw collide.
/// Returns the comparison's tally (its `misses` are the collisions culling lost).
#[allow(clippy::too_many_arguments)]
fn sampled<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    what: &str,
    grid: Grid<NX, NY, NZ, NU, NV>,
    scene: Scene<'_>,
    settings: Settings,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    dt: f32,
    steps: usize,
) -> Tally {
    let n = pos.len();
    let mut st = HeapStorage::new(Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS, 1 << 15, 1 << 17);
    let mut pipeline = Pipeline::new(grid, scene, settings, st.as_storage()).unwrap();
    let mut tally = Tally::default();
    let (mut ref_hits, mut hits) = (HitCounts::default(), HitCounts::default());
    for step in 0..steps {
        let (mut ap, mut av) = (pos.to_vec(), vel.to_vec());
        let bounces = settings.max_bounces();
        reference_step(scene, pos, vel, dt, bounces, &mut ref_hits).unwrap();
        let s = accelerated_step(&mut pipeline, &mut ap, &mut av, dt, &mut hits).unwrap();
        assert_accounted(&format!("{what}, step {step}"), n, &s);
        let (t, _) = Tally::compare(&ap, &av, &hits, pos, vel, &ref_hits);
        assert_eq!(t.unexplained, 0, "{what}, step {step}: {t:?}");
        tally.add(&t);
    }
    tally
}

/// `n` particles uniform in the bounds, speeds log-uniform in `speed`, directions from `dir`.
fn particles(
    seed: u64,
    n: usize,
    speed: (f32, f32),
    mut dir: impl FnMut(&mut Rng) -> Vec3,
) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let p = point_in(&mut rng, &bounds());
            let s = log_uniform(&mut rng, speed.0, speed.1);
            (p, dir(&mut rng) * s)
        })
        .unzip()
}

/// Both conversions through [`agree`]; returns the reference's collisions.
fn agree_both(what: &str, scene: Scene<'_>, pos: &[Vec3], vel: &[Vec3], steps: usize) -> u64 {
    let mut collisions = 0;
    for conversion in [Conversion::Precise, Conversion::Fast] {
        let (mut p, mut v) = (pos.to_vec(), vel.to_vec());
        let (t, _) = agree(
            &format!("{what}, {conversion:?}"),
            grid(conversion),
            scene,
            &mut p,
            &mut v,
            DT,
            steps,
        );
        collisions = t.collisions;
    }
    collisions
}

const AXES: [Vec3; 6] = [
    Vec3::X,
    Vec3::NEG_X,
    Vec3::Y,
    Vec3::NEG_Y,
    Vec3::Z,
    Vec3::NEG_Z,
];

// ---------------------------------------------------------------------------------------
// Directions

#[test]
fn directions_along_each_axis() {
    let s = scene();
    for (k, axis) in AXES.into_iter().enumerate() {
        for base in AXES {
            let g = G::new(
                bounds(),
                DirectionWindow::full(base).unwrap(),
                Conversion::Fast,
            )
            .unwrap();
            let a = g.angles(axis);
            assert!(a.azimuth.is_finite() && a.elevation.is_finite(), "{a:?}");
            assert!(
                g.direction_cell(axis).is_some(),
                "{axis} in frame of {base}"
            );
        }
        let (pos, vel) = particles(10 + k as u64, 4000, (0.1, 300.0), |_| axis);
        let collisions = agree_both(&format!("along {axis}"), &s, &pos, &vel, 6);
        assert!(collisions > 0, "along {axis}: nothing collided");
    }
}

/// Unit vectors at `tilt` radians from `pole`, at `count` azimuths.
fn around_pole(pole: Vec3, tilt: f32, count: usize) -> Vec<Vec3> {
    let (b1, b2) = pole.any_orthonormal_pair();
    (0..count)
        .map(|i| {
            let phi = core::f32::consts::TAU * i as f32 / count as f32;
            (pole * tilt.cos() + (b1 * phi.cos() + b2 * phi.sin()) * tilt.sin()).normalize()
        })
        .collect()
}

#[test]
fn directions_at_and_near_the_poles() {
    let s = scene();
    for base in [Vec3::Y, Vec3::new(1.0, 2.0, 3.0)] {
        let window = DirectionWindow::full(base).unwrap();
        let pole = window.frame().z;
        let mut dirs = vec![pole, -pole];
        for tilt in [1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1] {
            dirs.extend(around_pole(pole, tilt, 16));
            dirs.extend(around_pole(-pole, tilt, 16));
        }
        for conversion in [Conversion::Precise, Conversion::Fast] {
            let g = G::new(bounds(), window, conversion).unwrap();
            for d in &dirs {
                let a = g.angles(*d);
                assert!(
                    a.azimuth.is_finite() && a.elevation.is_finite(),
                    "{d} {a:?}"
                );
                let dc = g.direction_cell(*d).expect("full window");
                // Within 0.1 rad of a pole: the top or bottom row of cells (8 rows of 22.5°).
                let row = dc / 16;
                assert!(row == 0 || row == 7, "{d}: row {row}");
                // The cell's cone holds the whole motion of a particle of its cells.
                let p = Vec3::new(1.3, -0.7, 4.1);
                let pc = g.position_cell(p).unwrap();
                let cone = g.cone(G::key(pc, dc));
                for t in [0.0, 0.5, 3.0, 40.0, 1e3] {
                    assert!(cone.contains(p + *d * t), "{d} t={t} {cone:?}");
                }
            }
        }
        let mut rng = Rng::new(20);
        let (pos, vel): (Vec<Vec3>, Vec<Vec3>) = (0..6000)
            .map(|i| {
                let p = point_in(&mut rng, &bounds());
                (p, dirs[i % dirs.len()] * log_uniform(&mut rng, 0.1, 300.0))
            })
            .unzip();
        let collisions = agree_both(&format!("poles of {base}"), &s, &pos, &vel, 6);
        assert!(collisions > 0);
    }
}

#[test]
fn base_direction_at_a_world_pole() {
    // The world frame's polar axis is +Z; a window based there must behave like any other.
    let s = scene();
    for base in [Vec3::Z, Vec3::NEG_Z] {
        for window in [
            DirectionWindow::full(base).unwrap(),
            DirectionWindow::around(base, 0.4, 0.3).unwrap(),
        ] {
            let mut dirs = vec![base];
            for tilt in [1e-6, 1e-3, 0.1, 0.35] {
                dirs.extend(around_pole(base, tilt, 12));
            }
            let g = G::new(bounds(), window, Conversion::Fast).unwrap();
            let a = g.angles(base);
            assert_eq!((a.azimuth, a.elevation), (0.0, 0.0), "{base}");
            assert!(g.direction_cell(base).is_some());
            let mut rng = Rng::new(21);
            let (pos, vel): (Vec<Vec3>, Vec<Vec3>) = (0..5000)
                .map(|i| {
                    let p = point_in(&mut rng, &bounds());
                    (p, dirs[i % dirs.len()] * log_uniform(&mut rng, 0.1, 300.0))
                })
                .unzip();
            for conversion in [Conversion::Precise, Conversion::Fast] {
                let g = G::new(bounds(), window, conversion).unwrap();
                let (mut p, mut v) = (pos.clone(), vel.clone());
                let (t, st) = agree(&format!("base {base}"), g, &s, &mut p, &mut v, DT, 6);
                assert!(t.collisions > 0);
                assert!(st.candidates > 0, "{st:?}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Speeds and time steps

#[test]
fn zero_speed_particles_stay_put() {
    let s = scene();
    let mut rng = Rng::new(30);
    let mut pos: Vec<Vec3> = (0..3000).map(|_| point_in(&mut rng, &bounds())).collect();
    // Some on surfaces: the sphere's top, the ground.
    pos[0] = Vec3::new(0.0, 4.0, 0.0);
    pos[1] = Vec3::new(3.0, -8.0, 1.0);
    let zeros = [Vec3::ZERO, Vec3::new(-0.0, 0.0, -0.0), Vec3::splat(-0.0)];
    let vel: Vec<Vec3> = (0..pos.len()).map(|i| zeros[i % 3]).collect();
    let (mut p, mut v) = (pos.clone(), vel.clone());
    let (t, _) = agree("at rest", grid(Conversion::Fast), &s, &mut p, &mut v, DT, 5);
    assert_eq!(t.collisions, 0);
    for i in 0..pos.len() {
        assert_eq!(p[i], pos[i], "#{i} moved");
        assert_eq!(v[i], Vec3::ZERO);
    }
}

#[test]
fn denormal_speeds_never_produce_nan() {
    let s = scene();
    let tiny = [
        f32::from_bits(1),
        f32::from_bits(0x0000_0400),
        f32::from_bits(0x007F_FFFF),
        f32::MIN_POSITIVE,
    ];
    let mut k = 0;
    let (pos, vel) = particles(31, 4000, (1.0, 1.0), |rng| {
        k += 1;
        if k % 2 == 0 {
            unit_vector(rng) * tiny[k % 4]
        } else {
            AXES[k % 6] * tiny[(k / 2) % 4]
        }
    });
    let (mut p, mut v) = (pos.clone(), vel.clone());
    agree(
        "denormal",
        grid(Conversion::Precise),
        &s,
        &mut p,
        &mut v,
        DT,
        4,
    );
    assert!(p.iter().chain(&v).all(|x| x.is_finite()));
    // They barely move: at most by the skin of a push-out (8 ε |x|∞ <= 1e-5) for those
    // that start inside a solid.
    for i in 0..p.len() {
        assert!((p[i] - pos[i]).abs().max_element() <= 2e-5, "#{i}");
    }
}

fn huge_speed_particles() -> (Vec<Vec3>, Vec<Vec3>) {
    let speeds = [1e20, 1e30, 1e37, f32::MAX];
    let mut k = 0;
    particles(32, 4000, (1.0, 1.0), |rng| {
        k += 1;
        let d = if k % 3 == 0 {
            AXES[k % 6]
        } else {
            unit_vector(rng)
        };
        d * speeds[k % 4]
    })
}

#[test]
fn huge_speeds_match_the_reference() {
    let s = scene();
    let (pos, vel) = huge_speed_particles();
    for dt in [DT, 1.0] {
        let (mut p, mut v) = (pos.clone(), vel.clone());
        let (t, _) = agree(
            &format!("huge speeds, dt {dt}"),
            grid(Conversion::Fast),
            &s,
            &mut p,
            &mut v,
            dt,
            2,
        );
        assert!(t.collisions > 0, "dt {dt}");
    }
}

/// A finite particle whose position, speed or travel is at the edge of the `f32` range and
/// that hits a surface never gets a NaN position or velocity. These three inputs did (both
/// paths alike), until `response::resolve` learnt to stop a particle whose hit overflows at
/// the start of that segment, the last finite point of its path:
/// - `v dt` overflows to infinity (here `|v| = f32::MAX`, `dt = 100`): the hit point
///   `p + d toi` is `p + ∞ · 0` when the time of impact rounds to 0 (a half-space's
///   `s0 / (s0 - s1)` with `s1 = -∞`). Reproducer: `reference::step` of a ground
///   `HalfSpace::new(Vec3::ZERO, Vec3::Y)` with one particle at `(0, 1, 0)`, velocity
///   `(0, -f32::MAX, 0)`, `dt = 100` gives position `(0, NaN, 0)`.
/// - `|v|` overflows (`v = (-f32::MAX, -f32::MAX, 0)`, `dt = 1`, `v dt` finite): in
///   `Response::reflect`, `v · n` and the normal and tangential parts overflow, and
///   `∞ - ∞` or `∞ · 0` gives a NaN velocity. Reproducer: a sphere of radius 4.24681 at
///   `(-8.624533, 0, 5.216523)`, restitution 0, a particle at `(0, 11.443385, 4.257009)` with
///   that velocity: its velocity becomes NaN.
/// - the push-out overflows: a particle at `(0, -f32::MAX, -f32::MAX)` with velocity
///   `(0, -85.28649, 0)`, `dt = 1`, inside two half-spaces through the origin (normals
///   `(0, -0.9012711, 0.43325552)` and `(0, 0.9957112, -0.092515476)`, restitution 0 and
///   0.95, 2 bounces): the push-out `x + n skin(x)`, with `skin = 8 ε |x|∞ = 3.2e32`, rounds
///   to infinity, and the next segment's `∞ - ∞` gives a NaN position.
#[test]
fn overflowing_values_never_produce_nan() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::default(),
    )];
    let (mut p, mut v) = ([Vec3::new(0.0, 1.0, 0.0)], [Vec3::new(0.0, -f32::MAX, 0.0)]);
    reference::step(
        &ground,
        &mut Particles::new(&mut p, &mut v).unwrap(),
        100.0,
        &Settings::default().with_max_bounces(BOUNCES),
    )
    .unwrap();
    let travel = (p[0], v[0]);
    let ball = [Collider::new(
        Sphere::new(Vec3::new(-8.624533, 0.0, 5.216523), 4.24681).unwrap(),
        Response::new(0.0, 0.0).unwrap(),
    )];
    let (mut p, mut v) = (
        [Vec3::new(0.0, 11.443385, 4.257009)],
        [Vec3::new(-f32::MAX, -f32::MAX, 0.0)],
    );
    reference::step(
        &ball,
        &mut Particles::new(&mut p, &mut v).unwrap(),
        1.0,
        &Settings::default().with_max_bounces(BOUNCES),
    )
    .unwrap();
    let speed = (p[0], v[0]);
    let r = Response::new(0.0, 0.0).unwrap();
    let planes = [
        Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::new(0.0, -0.9012711, 0.43325552)).unwrap(),
            r,
        ),
        Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::new(0.0, 0.9957112, -0.092515476)).unwrap(),
            Response::new(0.95146704, 0.0).unwrap(),
        ),
    ];
    let (mut p, mut v) = (
        [Vec3::new(0.0, -f32::MAX, -f32::MAX)],
        [Vec3::new(0.0, -85.28649, 0.0)],
    );
    reference::step(
        &planes,
        &mut Particles::new(&mut p, &mut v).unwrap(),
        1.0,
        &Settings::default().with_max_bounces(2),
    )
    .unwrap();
    let push_out = (p[0], v[0]);
    let nan: Vec<_> = [
        ("v dt overflows", travel),
        ("|v| overflows", speed),
        ("the push-out overflows", push_out),
    ]
    .into_iter()
    .filter(|(_, (p, v))| p.is_nan() || v.is_nan())
    .collect();
    assert!(nan.is_empty(), "NaN from finite particles: {nan:?}");
    let s = scene();
    let (mut p, mut v) = huge_speed_particles();
    agree(
        "huge speeds, dt 100",
        grid(Conversion::Fast),
        &s,
        &mut p,
        &mut v,
        100.0,
        1,
    );
}

#[test]
fn invalid_dt_is_an_error_everywhere_and_changes_nothing() {
    let s = scene();
    let (pos, vel) = particles(33, 1000, (0.1, 100.0), unit_vector);
    let mut st = HeapStorage::new(G::POSITION_CELLS, 4096, 16384);
    let mut pipeline = Pipeline::new(
        grid(Conversion::Fast),
        &s[..],
        Settings::default(),
        st.as_storage(),
    )
    .unwrap();
    let mut stepper = ParallelStepper::new();
    let bad = [
        0.0,
        -0.0,
        -1.0,
        -f32::MIN_POSITIVE,
        -f32::from_bits(1),
        f32::NAN,
        -f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ];
    for dt in bad {
        let (mut p, mut v) = (pos.clone(), vel.clone());
        let mut parts = Particles::new(&mut p, &mut v).unwrap();
        assert_eq!(
            pipeline.step(&mut parts, dt).unwrap_err(),
            StepError::InvalidDt,
            "{dt}"
        );
        assert_eq!(
            reference::step(
                &s[..],
                &mut parts,
                dt,
                &Settings::default().with_max_bounces(BOUNCES)
            )
            .unwrap_err(),
            StepError::InvalidDt
        );
        assert_eq!(integrate(&mut parts, dt).unwrap_err(), StepError::InvalidDt);
        assert_eq!(
            stepper.step(&mut pipeline, &mut parts, dt).unwrap_err(),
            StepError::InvalidDt
        );
        assert_eq!(pipeline.begin_frame(dt).unwrap_err(), StepError::InvalidDt);
        assert_eq!(pipeline.cells_used().0, 0, "{dt}: cells were computed");
        for i in 0..p.len() {
            assert!(
                same_bits(p[i], pos[i]) && same_bits(v[i], vel[i]),
                "{dt}: #{i}"
            );
        }
    }
    // The smallest positive dt is valid, and gives the reference's bits.
    let (mut p, mut v) = (pos.clone(), vel.clone());
    let dt = f32::from_bits(1);
    let (t, _) = agree(
        "denormal dt",
        grid(Conversion::Fast),
        &s,
        &mut p,
        &mut v,
        dt,
        2,
    );
    eprintln!(
        "dt = {dt:e}: {} collisions (particles inside a solid)",
        t.collisions
    );
}

// ---------------------------------------------------------------------------------------
// Non-finite particles

fn poison(k: usize) -> f32 {
    [
        f32::NAN,
        -f32::NAN,
        f32::from_bits(0x7FA0_0001), // a signalling NaN
        f32::from_bits(0xFFC0_BEEF),
        f32::INFINITY,
        f32::NEG_INFINITY,
    ][k % 6]
}

/// The documented rule (`StepStats::invalid`, `reference::step`, the README's Guarantees):
/// a particle with a NaN or infinite position or velocity component is counted in
/// `invalid` and left unchanged, bit for bit, and never reaches the grid. Here each poisoned
/// particle is a copy of a clean neighbour (same position and direction cells) with one or
/// two components poisoned; the clean particles must get exactly the bits of a run without
/// the poisoned ones, and the cell table must hold the same cells.
#[test]
fn non_finite_particles_are_invalid_unchanged_and_do_not_spread() {
    let s = scene();
    let (clean_p, clean_v) = particles(40, 3000, (0.5, 200.0), unit_vector);
    let mut rng = Rng::new(41);
    let (mut pos, mut vel, mut bad) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..clean_p.len() {
        let (mut p, mut v) = (clean_p[i], clean_v[i]);
        pos.push(p);
        vel.push(v);
        bad.push(false);
        let k = rng.next_u64() as usize;
        let axis = k % 3;
        match (k / 3) % 4 {
            0 => p[axis] = poison(k / 12),
            1 => v[axis] = poison(k / 12),
            2 => {
                p[axis] = poison(k / 12);
                v[(axis + 1) % 3] = poison(k / 12 + 1);
            }
            _ => v = Vec3::splat(poison(k / 12)),
        }
        pos.push(p);
        vel.push(v);
        bad.push(true);
    }
    let n_bad = bad.iter().filter(|b| **b).count() as u64;
    for settings in [
        Settings::default(),
        Settings::default().with_nearest_shortcut(false),
        Settings::sampled(8, 0.1, BOUNCES).unwrap(),
    ] {
        let mut st_a = HeapStorage::new(G::POSITION_CELLS, 1 << 16, 1 << 18);
        let mut st_b = HeapStorage::new(G::POSITION_CELLS, 1 << 16, 1 << 18);
        let mut st_c = HeapStorage::new(G::POSITION_CELLS, 1 << 16, 1 << 18);
        let g = grid(Conversion::Fast);
        let mut with_bad = Pipeline::new(g, &s[..], settings, st_a.as_storage()).unwrap();
        let mut without = Pipeline::new(g, &s[..], settings, st_b.as_storage()).unwrap();
        let mut parallel = Pipeline::new(g, &s[..], settings, st_c.as_storage()).unwrap();
        let mut stepper = ParallelStepper::with_chunk_size(97);
        let (mut p, mut v) = (pos.clone(), vel.clone());
        let (mut pp, mut pv) = (pos.clone(), vel.clone());
        let (mut cp, mut cv) = (clean_p.clone(), clean_v.clone());
        let (mut rp, mut rv) = (pos.clone(), vel.clone());
        for step in 0..5 {
            let stats = with_bad
                .step(&mut Particles::new(&mut p, &mut v).unwrap(), DT)
                .unwrap();
            let clean = without
                .step(&mut Particles::new(&mut cp, &mut cv).unwrap(), DT)
                .unwrap();
            let report = stepper
                .step(
                    &mut parallel,
                    &mut Particles::new(&mut pp, &mut pv).unwrap(),
                    DT,
                )
                .unwrap();
            let r = reference::step(
                &s[..],
                &mut Particles::new(&mut rp, &mut rv).unwrap(),
                DT,
                &Settings::default().with_max_bounces(BOUNCES),
            )
            .unwrap();
            let what = format!("{settings:?}, step {step}");
            assert_accounted(&what, pos.len(), &stats);
            assert_eq!(stats.invalid, n_bad, "{what}: {stats:?}");
            assert_eq!(report.stats.invalid, n_bad, "{what}");
            assert_eq!(r.invalid, n_bad, "{what}");
            assert_eq!(clean.invalid, 0);
            assert_eq!(stats.collisions, clean.collisions, "{what}");
            assert_eq!(with_bad.cells_used(), without.cells_used(), "{what}");
            assert_eq!(with_bad.pool_used(), without.pool_used(), "{what}");
            let mut j = 0;
            for i in 0..pos.len() {
                if bad[i] {
                    assert!(
                        same_bits(p[i], pos[i]) && same_bits(v[i], vel[i]),
                        "{what}: poisoned #{i} changed: {:?} {:?} -> {:?} {:?}",
                        pos[i],
                        vel[i],
                        p[i],
                        v[i]
                    );
                    assert!(same_bits(rp[i], pos[i]) && same_bits(rv[i], vel[i]));
                } else {
                    assert!(
                        same_bits(p[i], cp[j]) && same_bits(v[i], cv[j]),
                        "{what}: clean #{i} differs from the run without poisoned particles"
                    );
                    j += 1;
                }
                assert!(
                    same_bits(pp[i], p[i]) && same_bits(pv[i], v[i]),
                    "{what}: #{i}"
                );
            }
            if settings.culling() == Culling::Conservative {
                for i in 0..pos.len() {
                    assert!(
                        same_bits(rp[i], p[i]) && same_bits(rv[i], v[i]),
                        "{what}: #{i}"
                    );
                }
            } else {
                // Keep the reference on the pipeline's track.
                rp.clone_from(&p);
                rv.clone_from(&v);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Far from the origin

/// The ulp of `f32` at magnitude `x`.
fn ulp(x: f32) -> f32 {
    let x = x.abs();
    f32::from_bits(x.to_bits() + 1) - x
}

fn far_from_origin(origin: f32) {
    let o = Vec3::splat(origin);
    let u = ulp(origin + 20.0);
    let skin = pentagrid::response::skin(o + Vec3::splat(20.0));
    eprintln!(
        "at {origin:e}: ulp {u} (ulp at {origin:e} itself: {}), skin {skin} ({:.0} ulps)",
        ulp(origin),
        skin / u
    );
    let r = Response::new(0.5, 0.0).unwrap();
    let tilted_n = Vec3::new(1.0, 0.3, -0.2).normalize();
    let ground = HalfSpace::new(o + Vec3::new(0.0, -15.0, 0.0), Vec3::Y).unwrap();
    let tilted = HalfSpace::new(o + Vec3::new(-12.0, 0.0, 0.0), tilted_n).unwrap();
    let ball = Sphere::new(o + Vec3::new(8.0, 6.0, -5.0), 4.0).unwrap();
    let planes = [ground, tilted];
    let s: Vec<Collider<AnyShape>> = vec![
        Collider::new(AnyShape::HalfSpace(ground), r),
        Collider::new(AnyShape::HalfSpace(tilted), r),
        Collider::new(AnyShape::Sphere(ball), r),
    ];
    let b = Aabb::new(o - Vec3::splat(20.0), o + Vec3::splat(20.0));
    let g = G::new(b, DirectionWindow::full(Vec3::Y).unwrap(), Conversion::Fast).unwrap();
    // Above the tilted plane, outside the ball, heading down at the planes or at the ball.
    let mut rng = Rng::new(origin as u64);
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    while pos.len() < 20_000 {
        let p = point_in(&mut rng, &b);
        if !outside(p, &planes, &ball, 0.0) {
            continue;
        }
        let target = if rng.unit() < 0.5 {
            ball.center() + unit_vector(&mut rng) * ball.radius()
        } else {
            p - tilted_n * rng.range(0.0, 30.0) + unit_vector(&mut rng) * 5.0
        };
        let d = (target - p).normalize_or(Vec3::NEG_Y);
        pos.push(p);
        vel.push(d * log_uniform(&mut rng, 0.5, 3000.0));
    }
    let dt = 1.0 / 120.0;
    let mut collisions = 0;
    let mut worst = [f64::NEG_INFINITY; 3];
    let mut worst_crossing = f64::NEG_INFINITY;
    for step in 0..30 {
        let (p0, v0) = (pos.clone(), vel.clone());
        let (t, _) = agree(
            &format!("at {origin:e}, step {step}"),
            g,
            &s,
            &mut pos,
            &mut vel,
            dt,
            1,
        );
        collisions += t.collisions;
        for (i, p) in pos.iter().enumerate() {
            let tol = tolerances(*p, &tilted, u);
            let depth = depths(*p, &planes, &ball);
            // A particle that flew freely must not have crossed the ball on the way.
            let free = same_bits(vel[i], v0[i]) && same_bits(*p, p0[i] + v0[i] * dt);
            let crossed = if free {
                f64::from(ball.radius()) - segment_distance(p0[i], v0[i] * dt, ball.center())
            } else {
                f64::NEG_INFINITY
            };
            for k in 0..3 {
                worst[k] = worst[k].max(depth[k]);
            }
            worst_crossing = worst_crossing.max(crossed);
            assert!(
                (0..3).all(|k| depth[k] <= tol[k]) && crossed <= tol[2],
                "at {origin:e}, step {step}: particle #{i} from {:?} {:?} ended at {p:?} {:?}, \
                 inside by {depth:?} (ground, tilted plane, sphere), through the sphere by \
                 {crossed}",
                p0[i],
                v0[i],
                vel[i]
            );
        }
    }
    eprintln!(
        "at {origin:e}: {collisions} collisions over 30 steps of 20,000 particles; deepest end \
         inside: ground {:e}, tilted plane {:e}, sphere {:e}; deepest free flight through the \
         sphere {:e} (negative: outside)",
        worst[0], worst[1], worst[2], worst_crossing
    );
    assert!(collisions > 10_000, "{collisions}");
}

/// How deep `p` is inside each plane and the ball (negative: outside), in `f64` from the
/// shapes' stored `f32` parameters.
fn depths(p: Vec3, planes: &[HalfSpace; 2], ball: &Sphere) -> [f64; 3] {
    let p = p.as_dvec3();
    let plane = |h: &HalfSpace| f64::from(h.offset()) - h.normal().as_dvec3().dot(p);
    let c = ball.center().as_dvec3();
    [
        plane(&planes[0]),
        plane(&planes[1]),
        f64::from(ball.radius()) - (p - c).length(),
    ]
}

/// How far inside each surface a particle may end without having passed through it: the
/// ground's signed distance `y - offset` is exact in `f32` (0); the tilted plane's
/// `n · x - offset` is evaluated in `f32` within `γ₄ (Σ|nᵢ xᵢ| + |offset|)`, `γ₄ = 4u / (1 -
/// 4u)`, `u = 2^-24` (the standard bound for three products and three sums), so its sign is
/// only known to that; for the sphere, `|w|² - r²` is accurate (`w = x - c` is exact) but a
/// segment that passes just outside it can end, once its end point is rounded to the `f32`
/// grid, up to half an ulp per axis (`√3/2` ulp) inside.
fn tolerances(p: Vec3, tilted: &HalfSpace, ulp: f32) -> [f64; 3] {
    let u = 2f64.powi(-24);
    let gamma4 = 4.0 * u / (1.0 - 4.0 * u);
    let n = tilted.normal().as_dvec3();
    let x = p.as_dvec3();
    let sum = (n * x).abs().element_sum() + f64::from(tilted.offset()).abs();
    [0.0, gamma4 * sum, 0.5 * 3f64.sqrt() * f64::from(ulp)]
}

/// Distance from `c` to the segment `p + t d`, `t` in `[0, 1]`, in `f64`.
fn segment_distance(p: Vec3, d: Vec3, c: Vec3) -> f64 {
    let (p, d, c) = (p.as_dvec3(), d.as_dvec3(), c.as_dvec3());
    let a = d.length_squared();
    let t = if a > 0.0 {
        ((c - p).dot(d) / a).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p + d * t - c).length()
}

fn outside(p: Vec3, planes: &[HalfSpace; 2], ball: &Sphere, margin: f64) -> bool {
    depths(p, planes, ball).iter().all(|d| *d < -margin)
}

#[test]
fn far_from_origin_1e5() {
    far_from_origin(1.0e5);
}

#[test]
fn far_from_origin_1e6() {
    far_from_origin(1.0e6);
}

// ---------------------------------------------------------------------------------------
// Cell boundaries, bounds, window

#[test]
fn particles_exactly_on_cell_boundaries() {
    let s = scene();
    let g = grid(Conversion::Precise);
    let cell = g.cell_size();
    let mut rng = Rng::new(50);
    let lattice = |rng: &mut Rng| (rng.next_u64() % 9) as f32;
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for i in 0..6000 {
        // A lattice corner, a point on an edge (two lattice coordinates) or a face (one).
        let free = i % 3;
        let mut p = bounds().min
            + Vec3::new(lattice(&mut rng), lattice(&mut rng), lattice(&mut rng)) * cell;
        for k in 0..free {
            p[(i + k) % 3] = rng.range(-10.0, 10.0);
        }
        pos.push(p);
        vel.push(if i % 4 == 0 {
            AXES[i % 6] * log_uniform(&mut rng, 0.1, 300.0)
        } else {
            unit_vector(&mut rng) * log_uniform(&mut rng, 0.1, 300.0)
        });
    }
    let collisions = agree_both("cell boundaries", &s, &pos, &vel, 5);
    assert!(collisions > 0);
}

#[test]
fn particles_on_the_faces_of_the_grid_bounds() {
    let s = scene();
    let g = grid(Conversion::Precise);
    let b = bounds();
    let mut rng = Rng::new(51);
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    let (mut inside_min, mut outside_max) = (0, 0);
    for i in 0..6000 {
        let mut p = point_in(&mut rng, &b);
        let axis = i % 3;
        // On a face, or one ulp inside or outside it.
        let face = if i % 2 == 0 { b.min[axis] } else { b.max[axis] };
        p[axis] = match (i / 6) % 3 {
            0 => face,
            1 => f32::from_bits(face.to_bits() - 1), // towards zero: inside
            _ => f32::from_bits(face.to_bits() + 1), // away from zero: outside
        };
        if (i / 6) % 3 == 0 && i % 2 == 0 {
            // The lower faces belong to the grid.
            assert!(g.position_cell(p).is_some(), "{p}");
            inside_min += 1;
        }
        if (i / 6) % 3 == 2 {
            assert!(g.position_cell(p).is_none(), "{p}");
            outside_max += 1;
        }
        pos.push(p);
        vel.push(unit_vector(&mut rng) * log_uniform(&mut rng, 0.1, 300.0));
    }
    assert!(inside_min > 0 && outside_max > 0);
    let (mut p, mut v) = (pos.clone(), vel.clone());
    let (t, st) = agree("bounds faces", g, &s, &mut p, &mut v, DT, 5);
    assert!(t.collisions > 0);
    assert!(st.out_of_bounds > 0, "{st:?}");
}

#[test]
fn particles_outside_the_bounds_and_the_direction_window() {
    let s = scene();
    let window = DirectionWindow::around(Vec3::NEG_Y, 0.5, 0.4).unwrap();
    let g = G::new(bounds(), window, Conversion::Fast).unwrap();
    let frame = *window.frame();
    let mut rng = Rng::new(52);
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for i in 0..6000 {
        // A third outside the bounds, within 5 units of them.
        let p = if i % 3 == 0 {
            let mut p = point_in(&mut rng, &bounds().padded(5.0));
            let axis = (i / 3) % 3;
            p[axis] = if rng.unit() < 0.5 { -12.0 } else { 12.0 };
            p
        } else {
            point_in(&mut rng, &bounds())
        };
        // Directions on the window's edges (in both angles), just inside and just outside,
        // and anywhere.
        let edge = |h: f32, k: usize| h * [1.0, 1.0 - 1e-6, 1.0 + 1e-6, -1.0][k % 4];
        let a = match i % 4 {
            0 => pentagrid::Spherical {
                azimuth: edge(0.5, i / 4),
                elevation: rng.symmetric(0.4),
            },
            1 => pentagrid::Spherical {
                azimuth: rng.symmetric(0.5),
                elevation: edge(0.4, i / 4),
            },
            2 => pentagrid::Spherical {
                azimuth: edge(0.5, i / 4),
                elevation: edge(0.4, i / 8),
            },
            _ => pentagrid::Spherical {
                azimuth: rng.symmetric(core::f32::consts::PI),
                elevation: rng.symmetric(core::f32::consts::FRAC_PI_2),
            },
        };
        pos.push(p);
        vel.push(frame.from_spherical(a, Conversion::Precise) * log_uniform(&mut rng, 0.1, 300.0));
    }
    let (t, st) = agree(
        "outside bounds and window",
        g,
        &s,
        &mut pos,
        &mut vel,
        DT,
        5,
    );
    assert!(t.collisions > 0);
    assert!(st.out_of_bounds > 0 && st.out_of_window > 0, "{st:?}");
    assert!(st.candidates > 0 && st.culled > 0, "{st:?}");
}

// ---------------------------------------------------------------------------------------
// Contact cases

#[test]
fn tangent_grazing_hits() {
    let s = scene();
    let mut rng = Rng::new(60);
    let (c, r) = (Vec3::new(0.0, 2.0, 0.0), 2.0f32);
    let (mut pos, mut vel, mut sliding) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..6000 {
        let speed = log_uniform(&mut rng, 0.1, 300.0);
        let travel = speed * DT;
        match i % 3 {
            0 => {
                // A tangent line of the sphere, passing at r (1 + e), |e| <= 1e-3, or exactly r.
                let n = unit_vector(&mut rng);
                let (t1, _) = n.any_orthonormal_pair();
                let e = if i % 2 == 0 { 0.0 } else { rng.symmetric(1e-3) };
                let x = c + n * (r * (1.0 + e));
                pos.push(x - t1 * (travel * rng.range(0.0, 2.0)));
                vel.push(t1 * speed);
                sliding.push(false);
            }
            1 => {
                // Parallel to the ground: on it, or 1e-6 to 1e-2 above or below.
                let h = match i % 4 {
                    0 => 0.0,
                    _ => rng.symmetric(1.0) * 10f32.powf(rng.range(-6.0, -2.0)),
                };
                let p = Vec3::new(rng.symmetric(9.0), -8.0 + h, rng.symmetric(9.0));
                let phi = rng.range(0.0, core::f32::consts::TAU);
                pos.push(p);
                vel.push(Vec3::new(phi.cos(), 0.0, phi.sin()) * speed);
                sliding.push(h == 0.0);
            }
            _ => {
                // Along the top face of the box (y = -2.5), on it or just above or below.
                let h = [0.0, 1e-6, -1e-6, 1e-3][i % 4];
                let p = Vec3::new(5.0 + rng.symmetric(1.4), -2.5 + h, 5.0 + rng.symmetric(1.9));
                pos.push(p);
                vel.push(axis_in_plane(&mut rng) * speed);
                sliding.push(false);
            }
        }
    }
    let (p0, v0) = (pos.clone(), vel.clone());
    let collisions = agree_both("tangent", &s, &pos, &vel, 1);
    assert!(collisions > 0);
    // On the ground and moving along it: the surface is not entered, the particle slides.
    let (mut p, mut v) = (p0.clone(), v0.clone());
    agree("sliding", grid(Conversion::Fast), &s, &mut p, &mut v, DT, 1);
    for i in (0..p.len()).filter(|&i| sliding[i]) {
        assert!(same_bits(v[i], v0[i]), "#{i} was deflected");
        assert!(
            same_bits(p[i], p0[i] + v0[i] * DT),
            "#{i} did not slide freely"
        );
    }
}

fn axis_in_plane(rng: &mut Rng) -> Vec3 {
    [Vec3::X, Vec3::NEG_X, Vec3::Z, Vec3::NEG_Z][(rng.next_u64() % 4) as usize]
}

#[test]
fn particles_starting_on_a_surface() {
    let s = scene();
    let mut rng = Rng::new(61);
    let (c, r) = (Vec3::new(0.0, 2.0, 0.0), 2.0f32);
    let (mut pos, mut vel, mut outward) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..4000 {
        // On the sphere (as close as f32 gets) or on the ground, heading in or out.
        let (x, n) = if i % 2 == 0 {
            let n = unit_vector(&mut rng);
            (c + n * r, n)
        } else {
            (
                Vec3::new(rng.symmetric(9.0), -8.0, rng.symmetric(9.0)),
                Vec3::Y,
            )
        };
        let mut d = unit_vector(&mut rng);
        let out = (i / 2) % 2 == 0;
        if (d.dot(n) > 0.0) != out {
            d = -d;
        }
        pos.push(x);
        vel.push(d * log_uniform(&mut rng, 0.1, 100.0));
        outward.push(out && d.dot(n) > 0.05);
    }
    let (p0, v0) = (pos.clone(), vel.clone());
    let (mut p, mut v) = (pos.clone(), vel.clone());
    let mut hits = HitCounts::default();
    reference_step(&s[..], &mut p, &mut v, DT, BOUNCES, &mut hits).unwrap();
    let mut inward_hit = 0;
    for i in 0..p.len() {
        if outward[i] {
            // Leaving the surface: no hit, free flight.
            assert!(!hits.collided(i), "#{i} leaving the surface was stopped");
            assert!(same_bits(p[i], p0[i] + v0[i] * DT));
        } else if hits.collided(i) {
            inward_hit += 1;
        }
    }
    assert!(inward_hit > 1000, "{inward_hit}");
    agree_both("on a surface", &s, &pos, &vel, 4);
}

#[test]
fn particles_starting_inside_a_solid_are_turned_out() {
    let s = scene();
    let mut rng = Rng::new(62);
    let (c, r) = (Vec3::new(0.0, 2.0, 0.0), 2.0f32);
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for i in 0..4000 {
        let p = match i % 3 {
            0 => c + unit_vector(&mut rng) * (r * rng.unit().sqrt() * 0.999),
            1 => Vec3::new(
                5.0 + rng.symmetric(1.4),
                -3.0 + rng.symmetric(0.45),
                5.0 + rng.symmetric(1.9),
            ),
            _ => Vec3::new(
                rng.symmetric(9.0),
                -8.0 - rng.range(0.0, 1.5),
                rng.symmetric(9.0),
            ),
        };
        pos.push(p);
        vel.push(unit_vector(&mut rng) * log_uniform(&mut rng, 0.5, 30.0));
    }
    let (mut p, mut v) = (pos.clone(), vel.clone());
    let (t, _) = agree(
        "inside",
        grid(Conversion::Precise),
        &s,
        &mut p,
        &mut v,
        DT,
        1,
    );
    assert!(t.collisions > 1000, "{t:?}");
    // After the first step none is heading deeper into the solid it started in: its normal
    // velocity (with respect to that solid's nearest boundary) is outward or zero.
    let ground = |p: Vec3, v: Vec3| p.y < -8.0 && v.y < 0.0;
    let sphere = |p: Vec3, v: Vec3| (p - c).length() < r && v.dot(p - c) < 0.0;
    for i in 0..p.len() {
        let deeper = match i % 3 {
            0 => sphere(p[i], v[i]),
            2 => ground(p[i], v[i]),
            _ => false,
        };
        assert!(
            !deeper,
            "#{i} from {} {}: still heading in: {} {}",
            pos[i], vel[i], p[i], v[i]
        );
    }
    agree_both("inside", &s, &pos, &vel, 4);
}

#[test]
fn tunnelling_through_thin_and_small_objects() {
    // Travel per step of 16 to 1,600 units: far more than a cell (2.5) or the objects.
    let r = Response::new(0.5, 0.0).unwrap();
    let plate = Cuboid::new(Vec3::new(2.0, 0.0, 0.0), Vec3::new(1e-3, 3.0, 3.0)).unwrap();
    let pebble = Sphere::new(Vec3::new(-3.0, 4.0, 2.0), 0.01).unwrap();
    let needle = Obb::oriented(
        Vec3::new(-4.0, -4.0, -4.0),
        Vec3::new(2.0, 1e-3, 1e-3),
        Quat::from_rotation_y(0.4),
    )
    .unwrap();
    let s: Vec<Collider<AnyShape>> = vec![
        Collider::new(AnyShape::Cuboid(plate), r),
        Collider::new(AnyShape::Sphere(pebble), r),
        Collider::new(AnyShape::Obb(needle), r),
    ];
    let mut rng = Rng::new(70);
    let targets = |rng: &mut Rng, k: usize| match k % 3 {
        0 => Vec3::new(2.0, rng.symmetric(2.9), rng.symmetric(2.9)),
        1 => pebble.center() + unit_vector(rng) * 0.009,
        _ => needle.translation() + needle.rotation() * Vec3::new(rng.symmetric(1.9), 0.0, 0.0),
    };
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for i in 0..6000 {
        let t = targets(&mut rng, i);
        let mut d = unit_vector(&mut rng);
        while i % 3 == 0 && d.x.abs() < 0.05 {
            // Not along the plate, so as to start outside it.
            d = unit_vector(&mut rng);
        }
        let speed = log_uniform(&mut rng, 1e3, 1e5);
        // Start within the bounds, the target between the start and the step's end.
        let back = rng.range(0.5, 5.0);
        pos.push(t - d * back);
        vel.push(d * speed);
    }
    let (mut p, mut v) = (pos.clone(), vel.clone());
    let mut hits = HitCounts::default();
    reference_step(&s[..], &mut p, &mut v, DT, BOUNCES, &mut hits).unwrap();
    assert_eq!(
        hits.count(),
        pos.len(),
        "a particle aimed at an object tunnelled through"
    );
    agree_both("tunnelling", &s, &pos, &vel, 2);
    for rays in [1, 4, 16] {
        let (mut p, mut v) = (pos.clone(), vel.clone());
        let settings = Settings::sampled(rays, 0.1, BOUNCES)
            .unwrap()
            .with_nearest_shortcut(false);
        let t = sampled(
            "tunnelling, sampled",
            grid(Conversion::Fast),
            &s,
            settings,
            &mut p,
            &mut v,
            DT,
            1,
        );
        eprintln!(
            "tunnelling, sampled {rays} rays: {} of {} collisions missed",
            t.misses, t.collisions
        );
    }
}

// ---------------------------------------------------------------------------------------
// Direction cell sizes

#[test]
fn very_narrow_direction_cells() {
    let s = scene();
    type Narrow = Grid<4, 4, 4, 256, 128>;
    let mut rng = Rng::new(80);
    for (window, label) in [
        (
            DirectionWindow::around(Vec3::NEG_Y, 0.02, 0.02).unwrap(),
            "window 0.02 rad",
        ),
        (DirectionWindow::full(Vec3::NEG_Y).unwrap(), "full sphere"),
    ] {
        let g = Narrow::new(bounds(), window, Conversion::Fast).unwrap();
        let (pos, vel): (Vec<Vec3>, Vec<Vec3>) = (0..6000)
            .map(|_| {
                let p = point_in(&mut rng, &bounds());
                let a = pentagrid::Spherical {
                    azimuth: rng.symmetric(window.azimuth_half()),
                    elevation: rng.symmetric(window.elevation_half()),
                };
                let v = window.frame().from_spherical(a, Conversion::Precise);
                (p, v * log_uniform(&mut rng, 0.1, 300.0))
            })
            .unzip();
        // The cone of a cell near the window's centre: the half-angle is raised to 1° and
        // the apex pushed back accordingly, at most ~58 half-diagonals.
        let pc = g.position_cell(Vec3::ZERO).unwrap();
        let dc = g.direction_cell(window.frame().x).unwrap();
        let (_, half) = g.direction_cone(dc);
        let cone = g.cone(Narrow::key(pc, dc));
        let cell = g.cell_box(pc);
        let back = (cone.apex - cell.center()).length() / cell.half_extents().length();
        eprintln!(
            "{label}: direction cell half-angle {half:e} rad, cone half-angle {} rad, apex {back:.1} \
             half-diagonals behind the cell",
            cone.half_angle
        );
        if window.azimuth_half() < 0.1 {
            assert_eq!(cone.half_angle, pentagrid::cone::MIN_HALF_ANGLE);
            assert!(back > 10.0 && back < 60.0, "{back}");
        }
        for conversion in [Conversion::Precise, Conversion::Fast] {
            let g = Narrow::new(bounds(), window, conversion).unwrap();
            let (mut p, mut v) = (pos.clone(), vel.clone());
            let (t, st) = agree(label, g, &s, &mut p, &mut v, DT, 4);
            assert!(t.collisions > 0);
            assert!(st.culled > 0 && st.candidates > 0, "{st:?}");
        }
    }
}

#[test]
fn very_wide_direction_cells() {
    let s = scene();
    let (pos, vel) = particles(81, 5000, (0.1, 300.0), unit_vector);
    fn run<const NU: usize, const NV: usize>(s: Scene<'_>, pos: &[Vec3], vel: &[Vec3]) -> bool {
        let mut wide = false;
        for conversion in [Conversion::Precise, Conversion::Fast] {
            let g = Grid::<8, 8, 8, NU, NV>::new(
                bounds(),
                DirectionWindow::full(Vec3::Y).unwrap(),
                conversion,
            )
            .unwrap();
            wide |= g.cone(0).is_wide();
            let (mut p, mut v) = (pos.to_vec(), vel.to_vec());
            let (t, _) = agree(
                &format!("{NU}x{NV} directions"),
                g,
                s,
                &mut p,
                &mut v,
                DT,
                4,
            );
            assert!(t.collisions > 0);
        }
        wide
    }
    // One cell for the whole sphere, two or six for it: cones of at least 90°, never used
    // to cull; four by four: cones of 54° to 67°.
    assert!(run::<1, 1>(&s, &pos, &vel));
    assert!(run::<2, 1>(&s, &pos, &vel));
    assert!(run::<3, 2>(&s, &pos, &vel));
    assert!(!run::<4, 4>(&s, &pos, &vel));
}

// ---------------------------------------------------------------------------------------
// Fast versus precise conversion

/// The largest angle between `v` and the direction rebuilt precisely from `Fast`'s angles of
/// `v` in `frame`, over a longitude-latitude sweep of the frame (its poles included), the
/// six world axes, and directions within 1e-7 to 1e-3 rad of the poles. Also counts the
/// directions `Fast` and `Precise` bin to different cells of `grid`.
fn fast_error(grid_fast: &G, grid_precise: &G) -> (f32, usize, usize) {
    let frame = *grid_fast.window().frame();
    let mut worst = 0.0f32;
    let (mut count, mut other_cell) = (0, 0);
    let mut check = |v: Vec3| {
        let a = frame.to_spherical(v, Conversion::Fast);
        let back = frame.from_spherical(a, Conversion::Precise).as_dvec3();
        worst = worst.max(back.angle_between(v.as_dvec3()) as f32);
        count += 1;
        other_cell += usize::from(grid_fast.direction_cell(v) != grid_precise.direction_cell(v));
    };
    let (nl, nb) = (1441, 721);
    for i in 0..nl {
        let lon = -core::f32::consts::PI + core::f32::consts::TAU * i as f32 / (nl - 1) as f32;
        for j in 0..nb {
            let lat =
                -core::f32::consts::FRAC_PI_2 + core::f32::consts::PI * j as f32 / (nb - 1) as f32;
            let local = Vec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
            check(frame.to_world(local));
        }
    }
    for tilt in [1e-7, 1e-6, 1e-5, 1e-4, 1e-3] {
        for d in around_pole(frame.z, tilt, 64)
            .into_iter()
            .chain(around_pole(-frame.z, tilt, 64))
        {
            check(d);
        }
    }
    for a in AXES {
        check(a);
    }
    (worst, count, other_cell)
}

#[test]
fn fast_versus_precise_conversion() {
    for base in [Vec3::Y, Vec3::Z, Vec3::new(1.0, 2.0, 3.0)] {
        let w = DirectionWindow::full(base).unwrap();
        let fast = G::new(bounds(), w, Conversion::Fast).unwrap();
        let precise = G::new(bounds(), w, Conversion::Precise).unwrap();
        let (worst, count, other) = fast_error(&fast, &precise);
        eprintln!(
            "base {base}: Fast's largest angular error {worst:e} rad over {count} directions \
             (bound {FAST_MAX_ANGLE_ERROR:e}); {other} binned to another cell than Precise's"
        );
        assert!(worst < FAST_MAX_ANGLE_ERROR, "{worst}");
    }
    // The effect on culling: conservative misses nothing with either; sampled misses what its
    // rays do not see, about as often with either.
    let s = scene();
    let (pos, vel) = particles(90, 20_000, (0.1, 300.0), unit_vector);
    for conversion in [Conversion::Precise, Conversion::Fast] {
        let (mut p, mut v) = (pos.clone(), vel.clone());
        let (t, _) = agree(
            &format!("{conversion:?}"),
            grid(conversion),
            &s,
            &mut p,
            &mut v,
            DT,
            5,
        );
        eprintln!(
            "conservative, {conversion:?}: 0 misses of {} collisions",
            t.collisions
        );
        for (rays, e) in [(4, 0.1), (16, 0.1), (16, 0.0)] {
            let settings = Settings::sampled(rays, e, BOUNCES)
                .unwrap()
                .with_nearest_shortcut(false);
            let (mut p, mut v) = (pos.clone(), vel.clone());
            let t = sampled(
                "sampled",
                grid(conversion),
                &s,
                settings,
                &mut p,
                &mut v,
                DT,
                5,
            );
            eprintln!(
                "sampled {rays} rays, error factor {e}, {conversion:?}: {} misses of {} \
                 collisions",
                t.misses, t.collisions
            );
        }
    }
}

/// A ray from far away passes 14 units from a capsule of radius 1 (found by the fuzz target:
/// `|w|² - r²` lost the radius at 116,000 units, and the capsule reported a tangent hit).
/// Capsules, cylinders and CSG spheres take their discriminant from the line's distance to
/// the axis or centre, so a far origin changes nothing.
#[test]
fn far_rays_do_not_touch_round_shapes_off_their_line() {
    use pentagrid::shape::{Shape, Union};
    let capsule = Capsule::new(
        Vec3::new(-6.300_355_4, 0.0, 0.0),
        Vec3::new(-6.300_355_4, 0.0, 3.302_203_2),
        1.0,
    )
    .unwrap();
    let cylinder =
        Cylinder::new(Vec3::new(-6.3, 0.0, -1.0), Vec3::new(-6.3, 0.0, 3.0), 1.0).unwrap();
    let union = Union::new(
        Sphere::new(Vec3::new(-6.3, 0.0, 0.0), 1.0).unwrap(),
        Sphere::new(Vec3::new(-6.3, 0.0, 2.0), 1.0).unwrap(),
    );
    let mut checked = 0;
    for far in [1.0e3f32, 1.0e4, 1.161_425_55e5, 1.0e6, 1.0e7] {
        for x in [7.889_915f32, 2.0, -4.0, -8.6] {
            let origin = Vec3::new(x, -far, 0.0);
            let dir = Vec3::new(-1.906_385_5e-28, 4.439_334e7, 0.0);
            let t = 2.0 * far / dir.y;
            for (name, hit) in [
                ("capsule", capsule.cast_local_ray(origin, dir, t)),
                ("cylinder", cylinder.cast_local_ray(origin, dir, t)),
                ("union of spheres", union.cast_local_ray(origin, dir, t)),
            ] {
                assert!(hit.is_none(), "{name}: from {origin:?}: {hit:?}");
                checked += 1;
            }
        }
        // And one that does pass through them still hits, near y = 0.
        let origin = Vec3::new(-6.3, -far, 0.5);
        let h = capsule
            .cast_local_ray(origin, Vec3::Y, 2.0 * far)
            .expect("through the capsule");
        assert!(
            (h.toi - far).abs() <= 1.0 + 1.0e-6 * far,
            "{h:?} from {far}"
        );
    }
    assert_eq!(checked, 60);
}
