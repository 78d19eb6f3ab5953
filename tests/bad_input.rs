//! Bad input: degenerate parameters are construction errors, invalid steps are errors that
//! change nothing, bad particle state is counted and left alone, and the grid's limits
//! (bounds, direction window, cell table, pool) degrade to exact tests with the reference's
//! bits, never to a panic or a dropped particle.

use glam::{Quat, Vec3};
use pentagrid::shape::{Cuboid, HalfSpace, Obb, Shape, Sphere};
use pentagrid::{
    integrate, reference, Aabb, Collider, ConfigError, Conversion, DirectionWindow, Grid,
    Particles, Pipeline, Response, Scene, Settings, ShapeError, StepError, StepStats, Strategy,
    MAX_RAYS,
};
use pentagrid_tests::{bits, first_difference, point_in, same_bits, unit_vector, HeapStorage, Rng};

const BOUNCES: u32 = 4;
const DT: f32 = 0.1;

type TestGrid = Grid<8, 8, 8, 16, 8>;
type TestScene = (
    [Collider<Sphere>; 2],
    [Collider<Cuboid>; 1],
    [Collider<Obb>; 1],
    [Collider<HalfSpace>; 1],
);

fn bounds() -> Aabb {
    Aabb::new(Vec3::new(-10.0, -1.0, -10.0), Vec3::new(10.0, 19.0, 10.0))
}

fn grid() -> TestGrid {
    Grid::new(
        bounds(),
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Precise,
    )
    .unwrap()
}

/// Two spheres, a box, an oriented box and the ground `y = 0`; the second sphere and the box
/// stick out of the grid's bounds.
fn scene() -> TestScene {
    let r = Response::new(0.5, 0.1).unwrap();
    (
        [
            Collider::new(Sphere::new(Vec3::new(0.0, 7.0, 0.0), 2.5).unwrap(), r),
            Collider::new(Sphere::new(Vec3::new(9.0, 3.0, -9.0), 2.0).unwrap(), r),
        ],
        [Collider::new(
            Cuboid::from_corners(Vec3::new(-12.0, 0.0, 4.0), Vec3::new(-6.0, 3.0, 6.0)).unwrap(),
            r,
        )],
        [Collider::new(
            Obb::oriented(
                Vec3::new(5.0, 12.0, 5.0),
                Vec3::new(2.0, 0.3, 1.0),
                Quat::from_rotation_z(0.6),
            )
            .unwrap(),
            r,
        )],
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
            r,
        )],
    )
}

fn storage() -> HeapStorage {
    HeapStorage::new(TestGrid::POSITION_CELLS, 4096, 16384)
}

/// Particles in and around the bounds, heading everywhere; a quarter fast enough to cross
/// several cells in a step.
fn particles(seed: u64, n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(seed);
    let region = bounds().padded(3.0);
    (0..n)
        .map(|_| {
            let speed = if rng.unit() < 0.25 {
                rng.range(20.0, 200.0)
            } else {
                rng.range(0.5, 20.0)
            };
            (point_in(&mut rng, &region), unit_vector(&mut rng) * speed)
        })
        .unzip()
}

/// Step the pipeline and the reference from the same state; assert identical bits and
/// complete accounting. Returns the pipeline's statistics and the reference's.
fn step_both<
    S: Scene,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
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
    assert_eq!(s.particles, pos.len() as u64, "{s:?}");
    assert_eq!(s.accounted(), s.particles, "{s:?}");
    assert_eq!(r.accounted(), r.particles, "{r:?}");
    if let Some(i) = first_difference(pos, vel, &rp, &rv) {
        panic!(
            "particle #{i} from p={:?} v={:?}: accelerated p={:?} v={:?}, reference p={:?} v={:?}; {s:?}",
            p0[i], v0[i], pos[i], vel[i], rp[i], rv[i]
        );
    }
    (s, r)
}

// ---------------------------------------------------------------------------------------
// Construction errors

#[test]
fn sphere_rejects_degenerate_parameters() {
    let c = Vec3::ZERO;
    assert_eq!(Sphere::new(c, 0.0), Err(ShapeError::NonPositiveSize));
    assert_eq!(Sphere::new(c, -0.0), Err(ShapeError::NonPositiveSize));
    assert_eq!(Sphere::new(c, -1.0), Err(ShapeError::NonPositiveSize));
    assert_eq!(Sphere::new(c, f32::NAN), Err(ShapeError::NonFinite));
    assert_eq!(Sphere::new(c, f32::INFINITY), Err(ShapeError::NonFinite));
    assert_eq!(
        Sphere::new(c, f32::NEG_INFINITY),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Sphere::new(Vec3::new(0.0, f32::NAN, 0.0), 1.0),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Sphere::new(Vec3::new(f32::INFINITY, 0.0, 0.0), 1.0),
        Err(ShapeError::NonFinite)
    );
    assert!(Sphere::new(c, f32::MIN_POSITIVE).is_ok());
}

#[test]
fn half_space_rejects_degenerate_parameters() {
    let p = Vec3::ZERO;
    assert_eq!(HalfSpace::new(p, Vec3::ZERO), Err(ShapeError::ZeroNormal));
    assert_eq!(
        HalfSpace::new(p, Vec3::new(-0.0, 0.0, -0.0)),
        Err(ShapeError::ZeroNormal)
    );
    assert_eq!(
        HalfSpace::new(p, Vec3::new(1e-40, 0.0, 0.0)),
        Err(ShapeError::ZeroNormal)
    );
    assert_eq!(
        HalfSpace::new(p, Vec3::new(f32::NAN, 1.0, 0.0)),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        HalfSpace::new(p, Vec3::new(0.0, f32::INFINITY, 0.0)),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        HalfSpace::new(Vec3::splat(f32::NAN), Vec3::Y),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        HalfSpace::new(Vec3::new(0.0, f32::NEG_INFINITY, 0.0), Vec3::Y),
        Err(ShapeError::NonFinite)
    );
    // A finite point whose offset `normal · point` overflows.
    assert_eq!(
        HalfSpace::new(Vec3::splat(3.0e38), Vec3::ONE),
        Err(ShapeError::NonFinite)
    );
}

/// "A zero, denormal or non-finite normal is an error": every other normal, however short
/// or long, is accepted and normalised to unit length (the exact test and the response both
/// rely on `|normal| = 1`).
#[test]
fn half_space_normalises_every_finite_normal_vector() {
    let mut failures = Vec::new();
    for dir in [
        Vec3::Y,
        Vec3::new(1.0, -2.0, 0.5),
        Vec3::new(-0.3, 0.1, -0.9),
    ] {
        let dir = dir / dir.abs().max_element();
        for e in -37..=37 {
            let n = dir * 10f32.powi(e);
            if !n.is_finite() || n.abs().max_element() < f32::MIN_POSITIVE {
                continue;
            }
            match HalfSpace::new(Vec3::new(1.0, 2.0, 3.0), n) {
                Ok(h) => {
                    let u = h.normal();
                    let expected = dir.as_dvec3().normalize();
                    if (u.length() - 1.0).abs() > 1e-6 || (u.as_dvec3() - expected).length() > 1e-6
                    {
                        failures.push(format!(
                            "normal {n:?}: normalised to {u:?} (|n| = {})",
                            u.length()
                        ));
                    }
                }
                Err(err) => failures.push(format!("normal {n:?}: {err:?}")),
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} normals mishandled:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn cuboid_rejects_degenerate_parameters() {
    let c = Vec3::ZERO;
    assert_eq!(
        Cuboid::new(c, Vec3::new(1.0, 0.0, 1.0)),
        Err(ShapeError::NonPositiveSize)
    );
    assert_eq!(
        Cuboid::new(c, Vec3::new(1.0, 1.0, -1.0)),
        Err(ShapeError::NonPositiveSize)
    );
    assert_eq!(
        Cuboid::new(c, Vec3::new(-0.0, 1.0, 1.0)),
        Err(ShapeError::NonPositiveSize)
    );
    assert_eq!(
        Cuboid::new(c, Vec3::new(1.0, f32::NAN, 1.0)),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Cuboid::new(c, Vec3::splat(f32::INFINITY)),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Cuboid::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Cuboid::from_corners(Vec3::ONE, Vec3::ZERO),
        Err(ShapeError::InvertedBox)
    );
    assert_eq!(
        Cuboid::from_corners(Vec3::ZERO, Vec3::new(1.0, 0.0, 1.0)),
        Err(ShapeError::InvertedBox),
        "a box flat on one axis"
    );
    assert_eq!(
        Cuboid::from_corners(Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.0, 1.0, 1.0)),
        Err(ShapeError::InvertedBox)
    );
    assert_eq!(
        Cuboid::from_corners(Vec3::splat(f32::NAN), Vec3::ONE),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Cuboid::from_corners(Vec3::ZERO, Vec3::splat(f32::INFINITY)),
        Err(ShapeError::NonFinite)
    );
    // Finite corners whose size overflows.
    assert!(Cuboid::from_corners(Vec3::splat(-3.0e38), Vec3::splat(3.0e38)).is_err());
}

#[test]
fn obb_rejects_degenerate_parameters() {
    let (c, h) = (Vec3::ZERO, Vec3::ONE);
    assert_eq!(
        Obb::oriented(c, h, Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
        Err(ShapeError::ZeroNormal)
    );
    assert_eq!(
        Obb::oriented(c, h, Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Obb::oriented(c, h, Quat::from_xyzw(0.0, f32::INFINITY, 0.0, 1.0)),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Obb::oriented(Vec3::new(0.0, 0.0, f32::NAN), h, Quat::IDENTITY),
        Err(ShapeError::NonFinite)
    );
    assert_eq!(
        Obb::oriented(c, Vec3::new(1.0, -1.0, 1.0), Quat::IDENTITY),
        Err(ShapeError::NonPositiveSize)
    );
    assert_eq!(
        Obb::oriented(c, Vec3::new(1.0, 0.0, 1.0), Quat::IDENTITY),
        Err(ShapeError::NonPositiveSize)
    );
    // A non-unit quaternion is normalised: the box behaves like the unit one.
    let q = Quat::from_rotation_y(0.7);
    let unit = Obb::oriented(c, h, q).unwrap();
    let scaled = Obb::oriented(
        c,
        h,
        Quat::from_xyzw(q.x * 3.0, q.y * 3.0, q.z * 3.0, q.w * 3.0),
    )
    .unwrap();
    assert!((scaled.rotation().length() - 1.0).abs() < 1e-6);
    let (o, d) = (Vec3::new(-5.0, 0.2, 0.3), Vec3::new(1.0, 0.0, 0.1));
    let (a, b) = (
        unit.cast_local_ray(o, d, 100.0).unwrap(),
        scaled.cast_local_ray(o, d, 100.0).unwrap(),
    );
    assert!(
        (a.toi - b.toi).abs() < 1e-5 && (a.normal - b.normal).length() < 1e-5,
        "{a:?} {b:?}"
    );
}

/// A finite quaternion whose squared length overflows is normalised too, or refused: never
/// turned into a zero rotation (which maps every point to the box's centre).
#[test]
fn obb_normalises_long_quaternions() {
    let (c, h) = (Vec3::ZERO, Vec3::ONE);
    let q = Quat::from_rotation_y(0.7);
    let (o, d) = (Vec3::new(-5.0, 0.2, 0.3), Vec3::new(1.0, 0.0, 0.1));
    let a = Obb::oriented(c, h, q)
        .unwrap()
        .cast_local_ray(o, d, 100.0)
        .unwrap();
    for scale in [1e10f32, 1e20, 1e30, 1e38] {
        let big = Quat::from_xyzw(q.x * scale, q.y * scale, q.z * scale, q.w * scale);
        if let Ok(b) = Obb::oriented(c, h, big) {
            assert!(
                (b.rotation().length() - 1.0).abs() < 1e-6,
                "quaternion scaled by {scale}: rotation {:?}",
                b.rotation()
            );
            let hit = b.cast_local_ray(o, d, 100.0);
            assert!(
                hit.is_some_and(|x| (x.toi - a.toi).abs() < 1e-5),
                "quaternion scaled by {scale}: {hit:?}, expected {a:?}"
            );
        }
    }
}

#[test]
fn response_rejects_invalid_material() {
    for (e, mu, err) in [
        (-0.1, 0.0, ShapeError::InvalidRestitution),
        (1.1, 0.0, ShapeError::InvalidRestitution),
        (f32::NAN, 0.0, ShapeError::InvalidRestitution),
        (f32::INFINITY, 0.0, ShapeError::InvalidRestitution),
        (-0.0 - 1e-30, 0.0, ShapeError::InvalidRestitution),
        // Both bad: restitution is checked first.
        (2.0, -1.0, ShapeError::InvalidRestitution),
        (0.5, -0.1, ShapeError::InvalidFriction),
        (0.5, f32::NAN, ShapeError::InvalidFriction),
        (0.5, f32::INFINITY, ShapeError::InvalidFriction),
    ] {
        assert_eq!(
            Response::new(e, mu),
            Err(err),
            "restitution {e}, friction {mu}"
        );
    }
    for mu in [-1.0, f32::NAN, f32::NEG_INFINITY] {
        assert_eq!(Response::slide(mu), Err(ShapeError::InvalidFriction));
    }
    for (e, mu) in [(0.0, 0.0), (1.0, 0.0), (-0.0, 0.0), (0.3, 1e30)] {
        assert!(
            Response::new(e, mu).is_ok(),
            "restitution {e}, friction {mu}"
        );
    }
}

/// Each builder of a response names the parameter it refuses, and the message says which
/// call and which range.
#[test]
fn response_builders_name_their_parameter() {
    let r = Response::default();
    for d in [-0.1, 1.1, f32::NAN, f32::INFINITY] {
        assert_eq!(
            r.with_dampen(d),
            Err(ShapeError::InvalidDampen),
            "dampen {d}"
        );
    }
    assert!(r.with_dampen(0.0).is_ok() && r.with_dampen(1.0).is_ok());
    for s in [-1.0, f32::NAN, f32::INFINITY] {
        assert_eq!(
            r.with_lifetime_loss(s),
            Err(ShapeError::InvalidLifetimeLoss),
            "lifetime loss {s}"
        );
    }
    assert!(r.with_lifetime_loss(0.0).is_ok());
    for (min, max) in [
        (-1.0, 1.0),
        (2.0, 1.0),
        (f32::NAN, 1.0),
        (0.0, f32::NAN),
        (f32::INFINITY, f32::INFINITY),
    ] {
        assert_eq!(
            r.with_kill_speeds(min, max),
            Err(ShapeError::InvalidKillSpeeds),
            "kill speeds {min}..{max}"
        );
    }
    assert!(r.with_kill_speeds(0.0, f32::INFINITY).is_ok());
    for (e, words) in [
        (
            ShapeError::InvalidRestitution,
            ["Response::new", "restitution", "[0, 1]"],
        ),
        (
            ShapeError::InvalidFriction,
            ["Response::slide", "friction", ">= 0"],
        ),
        (
            ShapeError::InvalidDampen,
            ["Response::with_dampen", "dampen", "[0, 1]"],
        ),
        (
            ShapeError::InvalidLifetimeLoss,
            ["Response::with_lifetime_loss", "seconds", ">= 0"],
        ),
        (
            ShapeError::InvalidKillSpeeds,
            ["Response::with_kill_speeds", "min", "max"],
        ),
    ] {
        let text = e.to_string();
        for w in words {
            assert!(text.contains(w), "{e:?}: {text:?} does not say {w:?}");
        }
    }
}

/// The settings' errors name their parameter and call; `max_bounces = 0` is no error
/// anywhere: `Settings`, the reference and the direct step all take it as 1.
#[test]
fn settings_errors_name_their_parameter_and_zero_bounces_is_one() {
    for (e, words) in [
        (
            ConfigError::InvalidRays,
            ["Settings::sampled", "rays", "1024"],
        ),
        (
            ConfigError::InvalidErrorFactor,
            ["Settings::sampled", "error_factor", "[0, 1)"],
        ),
        (
            ConfigError::InvalidMaxRadius,
            ["Settings::with_max_radius", "radius", ">= 0"],
        ),
        (
            ConfigError::InvalidBounds,
            ["Grid::new", "bounds", "min < max"],
        ),
        (
            ConfigError::InvalidWindow,
            ["DirectionWindow::around", "half-angles", "pi"],
        ),
    ] {
        let text = e.to_string();
        for w in words {
            assert!(text.contains(w), "{e:?}: {text:?} does not say {w:?}");
        }
    }
    for r in [-1.0, f32::NAN, f32::INFINITY] {
        assert_eq!(
            Settings::default().with_max_radius(r),
            Err(ConfigError::InvalidMaxRadius),
            "max radius {r}"
        );
    }
    assert_eq!(Settings::conservative(0).unwrap().max_bounces(), 1);
    assert_eq!(Settings::sampled(16, 0.1, 0).unwrap().max_bounces(), 1);
    assert_eq!(Settings::conservative(0), Settings::conservative(1));
    // The reference and the direct step: 0 gives the bits of 1.
    let scene = scene();
    let (p0, v0) = particles(7, 200);
    let run = |bounces: u32, direct: bool| {
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let mut parts = Particles::new(&mut p, &mut v).unwrap();
        let s = if direct {
            pentagrid::direct::step_with(
                &scene,
                &mut parts,
                DT,
                &Settings::default().with_max_bounces(bounces),
                &(),
                &mut pentagrid::NoEvents,
            )
        } else {
            reference::step(
                &scene,
                &mut parts,
                DT,
                &Settings::default().with_max_bounces(bounces),
            )
        }
        .unwrap();
        (
            p.iter().map(|x| bits(*x)).collect::<Vec<_>>(),
            v.iter().map(|x| bits(*x)).collect::<Vec<_>>(),
            s,
        )
    };
    for direct in [false, true] {
        assert_eq!(run(0, direct), run(1, direct), "direct: {direct}");
    }
    // And the pipeline built with 0 steps as the reference with 1.
    let mut st = storage();
    let mut pipe = Pipeline::new(
        grid(),
        &scene,
        Settings::conservative(0).unwrap(),
        st.as_storage(),
    )
    .unwrap();
    let (mut p, mut v) = (p0.clone(), v0.clone());
    pipe.step(&mut Particles::new(&mut p, &mut v).unwrap(), DT)
        .unwrap();
    let (mut rp, mut rv) = (p0.clone(), v0.clone());
    reference::step(
        &scene,
        &mut Particles::new(&mut rp, &mut rv).unwrap(),
        DT,
        &Settings::default().with_max_bounces(1),
    )
    .unwrap();
    assert_eq!(first_difference(&p, &v, &rp, &rv), None);
}

/// A particle radius: negative or non-finite is `InvalidRadius` at the view; above the
/// pipeline's maximum is `RadiusAboveMax` at the step; a radius above 0 with a shape that
/// cannot grow is `RadiusUnsupported` everywhere (the pipeline when built, the reference and
/// the direct step when stepping), with one message.
#[test]
fn radius_errors_name_the_condition() {
    let (mut p, mut v) = (vec![Vec3::new(2.0, 0.0, 0.0)], vec![Vec3::X]);
    for r in [-0.1, f32::NAN, f32::INFINITY] {
        assert_eq!(
            Particles::new(&mut p, &mut v).unwrap().with_radius(r).err(),
            Some(StepError::InvalidRadius),
            "radius {r}"
        );
        assert_eq!(
            Particles::new(&mut p, &mut v)
                .unwrap()
                .with_radii(&[r])
                .err(),
            Some(StepError::InvalidRadius),
            "radii [{r}]"
        );
    }
    let scene = scene();
    let mut st = storage();
    let mut pipe = Pipeline::new(grid(), &scene, Settings::default(), st.as_storage()).unwrap();
    let mut parts = Particles::new(&mut p, &mut v)
        .unwrap()
        .with_radius(0.1)
        .unwrap();
    assert_eq!(pipe.step(&mut parts, DT), Err(StepError::RadiusAboveMax));
    let text = StepError::RadiusAboveMax.to_string();
    assert!(text.contains("max_radius"), "{text}");
    let cyl = [Collider::new(
        pentagrid::shape::Cylinder::new(Vec3::ZERO, Vec3::Y, 1.0).unwrap(),
        Response::default(),
    )];
    let radius = Settings::default().with_max_radius(0.1).unwrap();
    let mut st = storage();
    assert_eq!(
        Pipeline::new(grid(), &cyl, radius, st.as_storage()).err(),
        Some(ConfigError::RadiusUnsupported)
    );
    assert_eq!(
        reference::step(
            &cyl,
            &mut parts,
            DT,
            &Settings::default().with_max_bounces(BOUNCES)
        ),
        Err(StepError::RadiusUnsupported)
    );
    assert_eq!(
        pentagrid::direct::step_with(
            &cyl,
            &mut parts,
            DT,
            &Settings::default().with_max_bounces(BOUNCES),
            &(),
            &mut pentagrid::NoEvents
        ),
        Err(StepError::RadiusUnsupported)
    );
    assert_eq!(
        ConfigError::RadiusUnsupported.to_string(),
        StepError::RadiusUnsupported.to_string()
    );
    assert_eq!(p[0], Vec3::new(2.0, 0.0, 0.0));
}

#[test]
fn settings_reject_invalid_values() {
    assert_eq!(Settings::sampled(0, 0.1, 4), Err(ConfigError::InvalidRays));
    assert_eq!(
        Settings::sampled(MAX_RAYS + 1, 0.1, 4),
        Err(ConfigError::InvalidRays)
    );
    assert!(Settings::sampled(MAX_RAYS, 0.1, 4).is_ok());
    for e in [1.0, 1.5, -0.1, f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert_eq!(
            Settings::sampled(16, e, 4),
            Err(ConfigError::InvalidErrorFactor),
            "error factor {e}"
        );
    }
    assert!(Settings::sampled(16, 0.0, 4).is_ok());
}

#[test]
fn grid_rejects_invalid_bounds_and_windows() {
    let w = DirectionWindow::full(Vec3::Y).unwrap();
    let bad_bounds = [
        Aabb::new(Vec3::ONE, Vec3::ZERO),
        Aabb::new(Vec3::ZERO, Vec3::new(1.0, 0.0, 1.0)),
        Aabb::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE),
        Aabb::new(Vec3::ZERO, Vec3::new(1.0, f32::INFINITY, 1.0)),
        Aabb::EVERYTHING,
        // Finite, but the size overflows.
        Aabb::new(Vec3::splat(-3.0e38), Vec3::splat(3.0e38)),
    ];
    for b in bad_bounds {
        assert_eq!(
            TestGrid::new(b, w, Conversion::Precise),
            Err(ConfigError::InvalidBounds),
            "{b:?}"
        );
    }
    for base in [
        Vec3::ZERO,
        Vec3::splat(f32::NAN),
        Vec3::new(f32::INFINITY, 0.0, 0.0),
        Vec3::new(0.0, 1e-41, 0.0),
    ] {
        assert_eq!(
            DirectionWindow::full(base),
            Err(ConfigError::InvalidWindow),
            "{base:?}"
        );
    }
    use std::f32::consts::{FRAC_PI_2, PI};
    for (a, e) in [
        (0.0, 1.0),
        (-1.0, 1.0),
        (1.0, 0.0),
        (PI * 1.001, 1.0),
        (1.0, FRAC_PI_2 * 1.001),
        (f32::NAN, 1.0),
        (1.0, f32::NAN),
        (f32::INFINITY, 1.0),
    ] {
        assert_eq!(
            DirectionWindow::around(Vec3::Y, a, e),
            Err(ConfigError::InvalidWindow),
            "{a} {e}"
        );
    }
    assert!(DirectionWindow::around(Vec3::Y, PI, FRAC_PI_2).is_ok());
}

#[test]
fn short_position_table_is_an_error() {
    let s = scene();
    let mut short = HeapStorage::new(TestGrid::POSITION_CELLS - 1, 16, 16);
    let r = Pipeline::new(grid(), &s, Settings::default(), short.as_storage());
    assert_eq!(r.err(), Some(ConfigError::StorageTooSmall));
    let mut none = HeapStorage::new(0, 16, 16);
    let r = Pipeline::new(grid(), &s, Settings::default(), none.as_storage());
    assert_eq!(r.err(), Some(ConfigError::StorageTooSmall));
    for extra in [0, 1, 1000] {
        let mut ok = HeapStorage::new(TestGrid::POSITION_CELLS + extra, 16, 16);
        assert!(Pipeline::new(grid(), &s, Settings::default(), ok.as_storage()).is_ok());
    }
}

// ---------------------------------------------------------------------------------------
// Invalid steps

#[test]
fn invalid_dt_is_an_error_and_changes_nothing() {
    let s = scene();
    let mut st = storage();
    let mut pipeline = Pipeline::new(grid(), &s, Settings::default(), st.as_storage()).unwrap();
    let (mut pos, mut vel) = particles(1, 2000);
    let (p0, v0) = (pos.clone(), vel.clone());
    // Warm the cell table so that a change to it would show.
    let (mut wp, mut wv) = (pos.clone(), vel.clone());
    pipeline
        .step(&mut Particles::new(&mut wp, &mut wv).unwrap(), DT)
        .unwrap();
    let used = pipeline.cells_used();
    for dt in [
        0.0,
        -0.0,
        -1.0,
        -1e-30,
        f32::NAN,
        -f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ] {
        let r = pipeline.step(&mut Particles::new(&mut pos, &mut vel).unwrap(), dt);
        assert_eq!(r, Err(StepError::InvalidDt), "dt = {dt}");
        assert_eq!(
            pipeline.begin_frame(dt),
            Err(StepError::InvalidDt),
            "dt = {dt}"
        );
        let r = reference::step(
            &s,
            &mut Particles::new(&mut pos, &mut vel).unwrap(),
            dt,
            &Settings::default().with_max_bounces(BOUNCES),
        );
        assert_eq!(r, Err(StepError::InvalidDt), "dt = {dt}");
        let r = integrate(&mut Particles::new(&mut pos, &mut vel).unwrap(), dt);
        assert_eq!(r, Err(StepError::InvalidDt), "dt = {dt}");
        assert_eq!(
            first_difference(&pos, &vel, &p0, &v0),
            None,
            "dt = {dt} changed a particle"
        );
        assert_eq!(
            pipeline.cells_used(),
            used,
            "dt = {dt} changed the cell table"
        );
    }
    // The pipeline is as it was: the next valid step matches the reference.
    step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
    // The smallest positive dt is valid.
    step_both(&mut pipeline, &&s, &mut pos, &mut vel, f32::from_bits(1));
}

#[test]
fn particles_new_rejects_mismatched_lengths() {
    let mut p = vec![Vec3::ZERO; 3];
    let mut v = vec![Vec3::X; 2];
    assert_eq!(
        Particles::new(&mut p, &mut v).err(),
        Some(StepError::LengthMismatch)
    );
    assert_eq!(
        Particles::new(&mut p[..0], &mut v[..1]).err(),
        Some(StepError::LengthMismatch)
    );
    assert!(Particles::new(&mut p[..2], &mut v).is_ok());
}

/// `Particles` has public slice fields, so mismatched slices can reach a step after
/// `Particles::new` (by reassigning one); the step must then refuse them
/// (`StepError::LengthMismatch`, "a step that could not run", nothing changed) rather than
/// step a prefix and leave the rest of the longer slice behind, uncounted.
#[test]
fn step_rejects_mismatched_slices() {
    let s = scene();
    let mut st = storage();
    let mut pipeline = Pipeline::new(grid(), &s, Settings::default(), st.as_storage()).unwrap();
    let (mut pos, mut vel) = particles(2, 100);
    let mut short = vel[..60].to_vec();
    let (p0, v0) = (pos.clone(), short.clone());
    let mut parts = Particles::new(&mut pos, &mut vel).unwrap();
    parts.velocity = &mut short;
    let r = pipeline.step(&mut parts, DT);
    assert_eq!(r, Err(StepError::LengthMismatch), "accelerated step");
    let r = reference::step(
        &s,
        &mut parts,
        DT,
        &Settings::default().with_max_bounces(BOUNCES),
    );
    assert_eq!(r, Err(StepError::LengthMismatch), "reference step");
    assert!(pos.iter().zip(&p0).all(|(a, b)| same_bits(*a, *b)) && short == v0);
}

#[test]
fn empty_particle_set_steps() {
    let s = scene();
    let mut st = storage();
    let mut pipeline = Pipeline::new(grid(), &s, Settings::default(), st.as_storage()).unwrap();
    let stats = pipeline
        .step(&mut Particles::new(&mut [], &mut []).unwrap(), DT)
        .unwrap();
    assert_eq!(stats, StepStats::default());
}

// ---------------------------------------------------------------------------------------
// Bad particle state

/// Non-finite values, NaN payloads and signs included.
fn poison(k: usize) -> f32 {
    [
        f32::NAN,
        -f32::NAN,
        f32::from_bits(0x7FC0_1234),
        f32::from_bits(0xFF80_0001),
        f32::INFINITY,
        f32::NEG_INFINITY,
    ][k % 6]
}

#[test]
fn non_finite_particles_are_counted_left_alone_and_harmless() {
    let s = scene();
    for settings in [
        // Auto: the direct strategy for these five objects.
        Settings::default(),
        Settings::default().with_strategy(Strategy::Grid),
        Settings::default()
            .with_nearest_shortcut(false)
            .with_strategy(Strategy::Grid),
        Settings::sampled(8, 0.1, BOUNCES)
            .unwrap()
            .with_strategy(Strategy::Grid),
    ] {
        let (clean_p, clean_v) = particles(3, 3000);
        // Interleave poisoned particles: every kind of non-finite component, in the
        // position, the velocity or both, at positions inside and outside the bounds.
        let mut rng = Rng::new(4);
        let (mut pos, mut vel, mut bad) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..clean_p.len() {
            pos.push(clean_p[i]);
            vel.push(clean_v[i]);
            bad.push(false);
            if i % 3 == 0 {
                let (mut p, mut v) = (
                    clean_p[(i * 7) % clean_p.len()],
                    clean_v[(i * 13) % clean_v.len()],
                );
                let k = rng.next_u64() as usize;
                let axis = (k / 6) % 3;
                match (k / 18) % 3 {
                    0 => p[axis] = poison(k),
                    1 => v[axis] = poison(k),
                    _ => {
                        p[axis] = poison(k);
                        v[(axis + 1) % 3] = poison(k + 1);
                    }
                }
                pos.push(p);
                vel.push(v);
                bad.push(true);
            }
        }
        let invalid = bad.iter().filter(|b| **b).count() as u64;
        let mut st_a = storage();
        let mut st_b = storage();
        let mut with_bad = Pipeline::new(grid(), &s, settings, st_a.as_storage()).unwrap();
        let mut without = Pipeline::new(grid(), &s, settings, st_b.as_storage()).unwrap();
        let (mut cp, mut cv) = (clean_p.clone(), clean_v.clone());
        for step in 0..5 {
            let (p0, v0) = (pos.clone(), vel.clone());
            let stats = with_bad
                .step(&mut Particles::new(&mut pos, &mut vel).unwrap(), DT)
                .unwrap();
            without
                .step(&mut Particles::new(&mut cp, &mut cv).unwrap(), DT)
                .unwrap();
            assert_eq!(stats.invalid, invalid, "step {step}: {stats:?}");
            assert_eq!(stats.particles, pos.len() as u64);
            assert_eq!(stats.accounted(), stats.particles, "{stats:?}");
            let mut j = 0;
            for i in 0..pos.len() {
                if bad[i] {
                    assert_eq!(
                        bits(pos[i]),
                        bits(p0[i]),
                        "step {step}: poisoned position #{i} changed"
                    );
                    assert_eq!(
                        bits(vel[i]),
                        bits(v0[i]),
                        "step {step}: poisoned velocity #{i} changed"
                    );
                } else {
                    assert!(
                        same_bits(pos[i], cp[j]) && same_bits(vel[i], cv[j]),
                        "step {step}, {settings:?}: particle #{i} differs from the run without \
                         the poisoned ones: {:?} {:?} vs {:?} {:?}",
                        pos[i],
                        vel[i],
                        cp[j],
                        cv[j]
                    );
                    j += 1;
                }
            }
            // The reference counts and keeps them the same way.
            let (mut rp, mut rv) = (p0.clone(), v0.clone());
            let r = reference::step(
                &s,
                &mut Particles::new(&mut rp, &mut rv).unwrap(),
                DT,
                &Settings::default().with_max_bounces(BOUNCES),
            )
            .unwrap();
            assert_eq!(r.invalid, invalid, "reference, step {step}: {r:?}");
            if settings.culling() == pentagrid::Culling::Conservative {
                assert_eq!(first_difference(&pos, &vel, &rp, &rv), None, "step {step}");
            }
        }
    }
}

#[test]
fn zero_and_tiny_velocities_never_produce_nan() {
    let s = scene();
    let mut rng = Rng::new(5);
    let region = bounds().padded(3.0);
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    for i in 0..4000 {
        // Some inside objects or on their surfaces, most anywhere.
        let p = match i % 5 {
            0 => Vec3::new(
                rng.symmetric(1.0),
                7.0 + rng.symmetric(1.0),
                rng.symmetric(1.0),
            ),
            1 => Vec3::new(rng.symmetric(10.0), 0.0, rng.symmetric(10.0)),
            2 => Vec3::new(0.0, 9.5, 0.0),
            _ => point_in(&mut rng, &region),
        };
        let v = match i % 7 {
            0 => Vec3::ZERO,
            1 => Vec3::new(-0.0, -0.0, -0.0),
            2 => Vec3::new(0.0, -0.0, 0.0),
            3 => unit_vector(&mut rng) * f32::from_bits(1),
            4 => Vec3::new(f32::from_bits(1), 0.0, -f32::from_bits(3)),
            5 => unit_vector(&mut rng) * 1e-30,
            _ => unit_vector(&mut rng) * f32::MIN_POSITIVE,
        };
        pos.push(p);
        vel.push(v);
    }
    let (p0, v0) = (pos.clone(), vel.clone());
    for settings in [
        Settings::default(),
        Settings::default().with_strategy(Strategy::Grid),
        Settings::default()
            .with_nearest_shortcut(false)
            .with_strategy(Strategy::Grid),
        Settings::sampled(4, 0.1, 2)
            .unwrap()
            .with_strategy(Strategy::Grid),
    ] {
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let mut st = storage();
        let mut pipeline = Pipeline::new(grid(), &s, settings, st.as_storage()).unwrap();
        for _ in 0..3 {
            let (rs, _) = if settings.culling() == pentagrid::Culling::Conservative {
                step_both(&mut pipeline, &&s, &mut p, &mut v, DT)
            } else {
                let stats = pipeline
                    .step(&mut Particles::new(&mut p, &mut v).unwrap(), DT)
                    .unwrap();
                (stats, stats)
            };
            assert_eq!(rs.invalid, 0, "{rs:?}");
            assert!(
                p.iter().chain(&v).all(|x| x.is_finite()),
                "{settings:?}: a NaN or infinity appeared"
            );
        }
        for i in 0..p.len() {
            if v0[i] == Vec3::ZERO {
                // At rest: it stays where it is (numerically; a -0.0 may become +0.0).
                assert_eq!(p[i], p0[i], "particle #{i} at rest moved");
                assert_eq!(v[i], Vec3::ZERO);
            }
        }
    }
}

#[test]
fn huge_finite_velocities_match_the_reference() {
    let s = scene();
    let mut rng = Rng::new(6);
    let (mut pos, mut vel) = particles(7, 2000);
    for (i, v) in vel.iter_mut().enumerate() {
        *v = match i % 4 {
            0 => unit_vector(&mut rng) * 1e30,
            1 => unit_vector(&mut rng) * f32::MAX,
            2 => Vec3::new(f32::MAX, -f32::MAX, f32::MAX),
            _ => unit_vector(&mut rng) * 1e19,
        };
    }
    let mut st = storage();
    let mut pipeline = Pipeline::new(grid(), &s, Settings::default(), st.as_storage()).unwrap();
    for _ in 0..2 {
        step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
    }
}

// ---------------------------------------------------------------------------------------
// The grid's limits

#[test]
fn particles_outside_the_bounds_are_counted_and_collide_exactly() {
    let s = scene();
    let g = grid();
    let mut rng = Rng::new(8);
    // All outside the bounds: beside them, above them, below the ground.
    let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = (0..3000)
        .map(|i| {
            let p = match i % 3 {
                0 => Vec3::new(
                    rng.range(10.0, 14.0),
                    rng.range(0.0, 8.0),
                    rng.range(-12.0, 12.0),
                ),
                1 => Vec3::new(
                    rng.range(-14.0, -10.0),
                    rng.range(0.0, 5.0),
                    rng.range(3.0, 7.0),
                ),
                _ => Vec3::new(
                    rng.symmetric(12.0),
                    rng.range(19.0, 25.0),
                    rng.symmetric(12.0),
                ),
            };
            (p, unit_vector(&mut rng) * rng.range(5.0, 80.0))
        })
        .unzip();
    assert!(pos.iter().all(|p| g.position_cell(*p).is_none()));
    let mut st = storage();
    let mut pipeline = Pipeline::new(
        g,
        &s,
        Settings::default().with_strategy(Strategy::Grid),
        st.as_storage(),
    )
    .unwrap();
    let (stats, r) = step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
    assert_eq!(stats.out_of_bounds, 3000, "{stats:?}");
    assert_eq!(stats.collisions, r.collisions);
    assert!(
        stats.collisions > 100,
        "the scenario must collide: {stats:?}"
    );
}

#[test]
fn particles_outside_the_window_are_counted_and_collide_exactly() {
    let s = scene();
    let window = DirectionWindow::around(Vec3::Y, 0.5, 0.5).unwrap();
    let g = TestGrid::new(bounds(), window, Conversion::Fast).unwrap();
    let mut rng = Rng::new(9);
    // In the bounds, all moving more than the bounds' diagonal per step (so none is far
    // from every object), in every direction: many outside the window, many into the
    // ground or the objects.
    let diag = (bounds().max - bounds().min).length();
    let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = (0..4000)
        .map(|_| {
            let p = point_in(
                &mut rng,
                &Aabb::new(bounds().min, bounds().max - Vec3::splat(1e-3)),
            );
            (
                p,
                unit_vector(&mut rng) * (diag / DT) * rng.range(1.01, 2.0),
            )
        })
        .unzip();
    let expected = pos
        .iter()
        .zip(&vel)
        .filter(|(p, v)| g.position_cell(**p).is_some() && g.direction_cell(**v).is_none())
        .count() as u64;
    assert!(expected > 1000, "{expected}");
    // Only the 5-D cells bin directions (the default without them has no window to leave).
    let settings = Settings::default()
        .with_strategy(Strategy::Grid)
        .with_nearest_shortcut(false)
        .with_cells(true);
    let mut st = storage();
    let mut pipeline = Pipeline::new(g, &s, settings, st.as_storage()).unwrap();
    let (stats, r) = step_both(&mut pipeline, &&s, &mut pos.clone(), &mut vel.clone(), DT);
    assert_eq!(stats.out_of_window, expected, "{stats:?}");
    assert_eq!(stats.out_of_bounds, 0, "{stats:?}");
    assert_eq!(stats.collisions, r.collisions);
    assert!(stats.collisions > 500, "{stats:?}");
    // With the shortcut, some of them may be tested against their nearest object instead.
    let mut st = storage();
    let mut pipeline = Pipeline::new(
        g,
        &s,
        Settings::default().with_strategy(Strategy::Grid),
        st.as_storage(),
    )
    .unwrap();
    let (stats, _) = step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
    assert!(stats.out_of_window <= expected, "{stats:?}");
}

/// A cell table with room for no cell (0 or 1 slots: the table takes at most 7/8 of its
/// slots) or a single one: the particles whose cell does not fit are tested against every
/// object, counted in `over_capacity`, with the reference's bits.
#[test]
fn tiny_cell_table_falls_back_to_exact_tests() {
    let s = scene();
    for slots in [0, 1, 2, 3, 8] {
        for shortcut in [false, true] {
            let settings = Settings::default()
                .with_strategy(Strategy::Grid)
                .with_nearest_shortcut(shortcut);
            let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, slots, 1024);
            let mut pipeline = Pipeline::new(grid(), &s, settings, st.as_storage()).unwrap();
            let (mut pos, mut vel) = particles(10, 5000);
            let mut total = StepStats::default();
            for _ in 0..3 {
                let (stats, _) = step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
                total.merge(&stats);
            }
            let (used, capacity) = pipeline.cells_used();
            assert_eq!(capacity, slots);
            assert!(used * 8 <= capacity * 7, "{used} of {capacity} slots used");
            assert!(
                total.over_capacity > 0,
                "{slots} slots, shortcut {shortcut}: {total:?}"
            );
            if slots <= 1 {
                assert_eq!(used, 0);
                assert_eq!(total.culled + total.candidates, 0, "{total:?}");
            }
            println!(
                "{slots} cell slots, shortcut {shortcut}: {} over capacity",
                total.over_capacity
            );
        }
    }
}

/// A pool too small for the cells' object lists: those cells test every object.
#[test]
fn tiny_pool_falls_back_to_every_object() {
    let s = scene();
    for pool in [0, 1, 2] {
        let settings = Settings::default()
            .with_strategy(Strategy::Grid)
            .with_nearest_shortcut(false);
        let mut st = HeapStorage::new(TestGrid::POSITION_CELLS, 4096, pool);
        let mut pipeline = Pipeline::new(grid(), &s, settings, st.as_storage()).unwrap();
        let (mut pos, mut vel) = particles(11, 5000);
        let mut total = StepStats::default();
        for _ in 0..3 {
            let (stats, _) = step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
            total.merge(&stats);
        }
        assert!(total.pool_overflows > 0, "pool {pool}: {total:?}");
        assert!(pipeline.pool_used().0 <= pool);
        println!("pool of {pool}: {} cells overflowed", total.pool_overflows);
    }
}

#[test]
fn empty_scene_moves_every_particle_freely() {
    let s: [Collider<Sphere>; 0] = [];
    let mut st = storage();
    let mut pipeline = Pipeline::new(grid(), &s, Settings::default(), st.as_storage()).unwrap();
    let (mut pos, mut vel) = particles(12, 2000);
    let (p0, v0) = (pos.clone(), vel.clone());
    let (stats, _) = step_both(&mut pipeline, &&s, &mut pos, &mut vel, DT);
    assert_eq!(stats.collisions, 0);
    assert_eq!(stats.tested(), stats.out_of_bounds, "{stats:?}");
    for i in 0..pos.len() {
        assert!(same_bits(
            pos[i],
            pentagrid_tests::free_flight(p0[i], v0[i], DT)
        ));
        assert!(same_bits(vel[i], v0[i]));
    }
}
