//! Containers (`Inverted<Cuboid>`, `Inverted<Sphere>`, `Inverted<Obb>`, `Inverted<Capsule>`,
//! `Inverted<Cylinder>`): the outside of a box, a ball, an oriented box, a capsule or a
//! cylinder is the solid, particles live inside.
//!
//! - **the no-miss guarantee**: for random segments and radii, at offsets up to 1e5, the
//!   screen (`misses_segment`) never clears a segment the sphere cast hits, a cast that
//!   finds nothing leaves the rounded end point inside, and every hit is well formed;
//! - the accelerated pipeline in conservative mode, grid and direct strategies, gives the
//!   reference's bits on container scenes (points and balls);
//! - **0 escapes**: 100,000 fast particles for 1,000 steps in a box container, a spherical
//!   one, a capsule and a cylinder (conservative culling, grid and direct strategies, 2
//!   threads): every
//!   particle ends every step inside the interior (`Inverted::holds`);
//! - exit points and normals of rays from inside a box, a sphere, an oriented box and a
//!   capsule agree with parry3d's `cast_ray_and_get_normal` with `solid = false`, and from
//!   inside a cylinder with an f64 bisection of the exit;
//! - a particle that starts outside a container is turned back towards it (or stopped by a
//!   stick), and reaches the interior;
//! - the culling bounds (point, region, cone, approach rate) never exceed the true
//!   distances, in f64, at offsets up to 1e4.

use glam::{Quat, Vec3};
use parry3d::math::{Pose, Rotation as PRot, Vector as PVec};
use parry3d::query::{Ray, RayCast};
use pentagrid::shape::{Capsule, Cuboid, Cylinder, Inverted, Obb, RayHit, Shape, Sphere};
use pentagrid::{
    reference, Aabb, Collider, Conversion, DirectionWindow, Fate, Grid, HitEvent, Particles,
    Pipeline, Response, Settings, Strategy,
};
use pentagrid_std::parallel::ParallelStepper;
use pentagrid_tests::{
    assert_accounted, first_difference, log_uniform, random_rotation, unit_vector, HeapStorage, Rng,
};
use std::time::Instant;

type G = Grid<16, 16, 16, 32, 16>;

const SIZE: f32 = 10.0;
const DT: f32 = 1.0 / 60.0;

fn elastic() -> Response {
    Response::new(1.0, 0.0).unwrap()
}

fn tank() -> Inverted<Cuboid> {
    Inverted::new(Cuboid::from_corners(Vec3::ZERO, Vec3::splat(SIZE)).unwrap())
}

fn vessel() -> Inverted<Sphere> {
    Inverted::new(Sphere::new(Vec3::splat(SIZE * 0.5), SIZE * 0.5).unwrap())
}

fn pill() -> Inverted<Capsule> {
    let c = Vec3::splat(SIZE * 0.5);
    let axis = Vec3::new(1.0, 0.6, -0.4).normalize() * 2.5;
    Inverted::new(Capsule::new(c - axis, c + axis, SIZE * 0.45).unwrap())
}

fn drum() -> Inverted<Cylinder> {
    let c = Vec3::splat(SIZE * 0.5);
    let axis = Vec3::new(-0.3, 1.0, 0.5).normalize() * 4.0;
    Inverted::new(Cylinder::new(c - axis, c + axis, SIZE * 0.4).unwrap())
}

fn crate_box() -> Inverted<Obb> {
    let r = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.6);
    Inverted::new(Obb::oriented(Vec3::splat(SIZE * 0.5), Vec3::new(4.0, 3.0, 3.5), r).unwrap())
}

// ---------------------------------------------------------------------------------------
// The screen and the ray queries

/// A random segment near the container whose interior's box is `b`: origins inside, near
/// the walls or a little outside, directions over four decades of length.
fn segment(rng: &mut Rng, b: &Aabb) -> (Vec3, Vec3) {
    let c = b.center();
    let h = b.half_extents();
    let o = match rng.next_u64() % 3 {
        // Anywhere in the box and a tenth around it.
        0 => c + Vec3::new(rng.symmetric(1.1), rng.symmetric(1.1), rng.symmetric(1.1)) * h,
        // Close to a face of the box (on one axis within 1e-3 of its size).
        1 => {
            let mut u = Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
            let axis = (rng.next_u64() % 3) as usize;
            u[axis] = (if rng.unit() < 0.5 { -1.0 } else { 1.0 }) * (1.0 + rng.symmetric(1e-3));
            c + u * h
        }
        // Close to the centre.
        _ => c + unit_vector(rng) * h.min_element() * rng.unit(),
    };
    let d = unit_vector(rng) * log_uniform(rng, 1e-3, 2.0) * h.max_element();
    (o, d)
}

/// Checks the contract on `n` random segments; returns (screened, hits).
fn screen_cases<S: Shape + ?Sized>(
    name: &str,
    s: &S,
    holds: impl Fn(Vec3, f32) -> bool,
    b: &Aabb,
    n: usize,
    rng: &mut Rng,
) -> (usize, usize) {
    let (mut screened, mut hits) = (0, 0);
    let small = b.half_extents().min_element();
    for i in 0..n {
        let (o, d) = segment(rng, b);
        let r = match i % 4 {
            0 => 0.0,
            1 => log_uniform(rng, 1e-4, 0.5) * small,
            2 => log_uniform(rng, 1e-6, 1e-2) * small,
            _ => rng.unit() * 1.2 * small, // sometimes no interior at all
        };
        let hit = s.cast_local_sphere(o, d, 1.0, r);
        let cleared = s.misses_segment(o, d, r);
        let ctx = || format!("{name}: o={o:?} d={d:?} r={r} hit={hit:?}");
        if cleared {
            screened += 1;
            assert!(hit.is_none(), "screen cleared a hit: {}", ctx());
        }
        match hit {
            None => {
                assert!(
                    holds(o, r) && holds(o + d, r),
                    "no hit, ends outside: {}",
                    ctx()
                );
            }
            Some(RayHit { toi, normal }) => {
                hits += 1;
                assert!((0.0..=1.0).contains(&toi), "toi: {}", ctx());
                assert!((normal.length() - 1.0).abs() < 1e-5, "normal: {}", ctx());
                if holds(o, r) {
                    assert!(toi > 0.0 || d.length() < 1e-3 * small, "{}", ctx());
                } else {
                    assert_eq!(toi, 0.0, "{}", ctx());
                }
            }
        }
        // A zero radius is the ray cast, bit for bit.
        if r == 0.0 {
            assert_eq!(hit, s.cast_local_ray(o, d, 1.0), "{}", ctx());
        }
    }
    (screened, hits)
}

/// A container for [`screen_cases`]: its name, the shape, its interior test
/// (`Inverted::holds`) and the box its segments are drawn around.
type Screened<'a> = (&'a str, &'a dyn Shape, &'a dyn Fn(Vec3, f32) -> bool, Aabb);

#[test]
fn the_screen_never_clears_a_segment_the_cast_hits() {
    let mut rng = Rng::new(41);
    for offset in [0.0, 1.0e3, 3.0e4, 1.0e5] {
        for scale in [0.01, 1.0, 100.0] {
            let at = Vec3::new(offset, -offset * 0.5, offset * 0.25);
            let lo = at - Vec3::new(3.0, 2.0, 1.0) * scale;
            let hi = at + Vec3::new(1.0, 2.0, 3.0) * scale;
            let boxed = Inverted::new(Cuboid::from_corners(lo, hi).unwrap());
            let ball = Inverted::new(Sphere::new(at, 2.0 * scale).unwrap());
            let rot = random_rotation(&mut rng);
            let obb =
                Inverted::new(Obb::oriented(at, Vec3::new(2.0, 1.0, 1.5) * scale, rot).unwrap());
            let axis = rot * Vec3::new(1.5, 0.0, 0.0) * scale;
            let pill = Inverted::new(Capsule::new(at - axis, at + axis, 1.5 * scale).unwrap());
            let drum = Inverted::new(Cylinder::new(at - axis, at + axis, 1.5 * scale).unwrap());
            let near = Aabb::new(at - Vec3::splat(2.0 * scale), at + Vec3::splat(2.0 * scale));
            let wide = Aabb::new(at - Vec3::splat(3.0 * scale), at + Vec3::splat(3.0 * scale));
            let containers: [Screened<'_>; 5] = [
                ("box", &boxed, &|p, r| boxed.holds(p, r), Aabb::new(lo, hi)),
                ("sphere", &ball, &|p, r| ball.holds(p, r), near),
                ("obb", &obb, &|p, r| obb.holds(p, r), near),
                ("capsule", &pill, &|p, r| pill.holds(p, r), wide),
                ("cylinder", &drum, &|p, r| drum.holds(p, r), wide),
            ];
            let counts = containers.map(|(name, shape, holds, b)| {
                let counts = screen_cases(name, shape, holds, &b, 40_000, &mut rng);
                (name, counts)
            });
            let line: Vec<String> = counts
                .iter()
                .map(|(name, counts)| format!("{name} {counts:?}"))
                .collect();
            println!(
                "offset {offset:e}, scale {scale}: (screened, hits) {} of 40000 each",
                line.join(", ")
            );
            // The screen decides most segments inside (they are short and well inside).
            for (name, (screened, hits)) in counts {
                assert!(screened > 1000 && hits > 1000, "{name}: {screened}, {hits}");
            }
        }
    }
}

/// Where the ray `o + t d` leaves the cylinder of axis `a`–`b` and `radius`, from inside:
/// the time bisected in f64 on the inside test, and the inward normal of the wall it leaves
/// through (the side or a cap).
fn cylinder_exit(a: Vec3, b: Vec3, radius: f32, o: Vec3, d: Vec3) -> (f32, Vec3) {
    let (a, b, o, d) = (a.as_dvec3(), b.as_dvec3(), o.as_dvec3(), d.as_dvec3());
    let (e, len, r) = ((b - a).normalize(), (b - a).length(), f64::from(radius));
    let frame = |x: glam::DVec3| {
        let along = (x - a).dot(e);
        (along, (x - a) - e * along)
    };
    let inside = |x: glam::DVec3| {
        let (along, across) = frame(x);
        along > 0.0 && along < len && across.length() < r
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while inside(o + d * hi) {
        hi *= 2.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if inside(o + d * mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (along, across) = frame(o + d * lo);
    let gaps = [r - across.length(), along, len - along];
    let normal = if gaps[1] <= gaps[0] && gaps[1] <= gaps[2] {
        e
    } else if gaps[2] <= gaps[0] {
        -e
    } else {
        -across.normalize()
    };
    (lo as f32, normal.as_vec3())
}

/// A container, a ray origin and the expected exit (time, normal): parry's, or the f64
/// bisection's for a cylinder.
type Case<'a> = (&'a dyn Shape, Vec3, Option<(f32, Vec3)>);

#[test]
fn rays_from_inside_exit_where_parry_says() {
    let mut rng = Rng::new(43);
    let pv = |v: Vec3| PVec::from_array(v.to_array());
    let gv = |v: PVec| Vec3::from_array(v.to_array());
    let mut compared = 0;
    for _ in 0..200 {
        let c = Vec3::new(
            rng.symmetric(10.0),
            rng.symmetric(10.0),
            rng.symmetric(10.0),
        );
        let h = Vec3::new(
            log_uniform(&mut rng, 0.2, 5.0),
            log_uniform(&mut rng, 0.2, 5.0),
            log_uniform(&mut rng, 0.2, 5.0),
        );
        let rot = random_rotation(&mut rng);
        let radius = log_uniform(&mut rng, 0.2, 5.0);
        let boxed = Inverted::new(Cuboid::new(c, h).unwrap());
        let obb = Inverted::new(Obb::oriented(c, h, rot).unwrap());
        let ball = Inverted::new(Sphere::new(c, radius).unwrap());
        let axis = rot * Vec3::new(h.x, 0.0, 0.0);
        let pill = Inverted::new(Capsule::new(c - axis, c + axis, radius).unwrap());
        let p_pill = parry3d::shape::Capsule::new(pv(c - axis), pv(c + axis), radius);
        let drum = Inverted::new(Cylinder::new(c - axis, c + axis, radius).unwrap());
        let p_box = parry3d::shape::Cuboid::new(pv(h));
        let p_ball = parry3d::shape::Ball::new(radius);
        let at = Pose::from_translation(pv(c));
        let q = obb.shape().rotation();
        let turned = Pose::from_parts(pv(c), PRot::from_xyzw(q.x, q.y, q.z, q.w));
        for _ in 0..100 {
            let u = Vec3::new(
                rng.symmetric(0.95),
                rng.symmetric(0.95),
                rng.symmetric(0.95),
            );
            let d = unit_vector(&mut rng) * log_uniform(&mut rng, 0.1, 10.0);
            let cases: [Case<'_>; 5] = [
                {
                    let o = c + u * h;
                    let p = p_box.cast_ray_and_get_normal(&at, &Ray::new(pv(o), pv(d)), 1e9, false);
                    (&boxed, o, p.map(|x| (x.time_of_impact, gv(x.normal))))
                },
                {
                    let o = c + rot * (u * h);
                    let p =
                        p_box.cast_ray_and_get_normal(&turned, &Ray::new(pv(o), pv(d)), 1e9, false);
                    (&obb, o, p.map(|x| (x.time_of_impact, gv(x.normal))))
                },
                {
                    let o = c + u * radius / 3.0_f32.sqrt();
                    let p =
                        p_ball.cast_ray_and_get_normal(&at, &Ray::new(pv(o), pv(d)), 1e9, false);
                    (&ball, o, p.map(|x| (x.time_of_impact, gv(x.normal))))
                },
                {
                    // Inside: along the segment, then off it by less than the radius.
                    let off = unit_vector(&mut rng) * radius * 0.9 * rng.unit();
                    let o = c + axis * u.x + off;
                    let p = p_pill.cast_ray_and_get_normal(
                        &Pose::IDENTITY,
                        &Ray::new(pv(o), pv(d)),
                        1e9,
                        false,
                    );
                    (&pill, o, p.map(|x| (x.time_of_impact, gv(x.normal))))
                },
                {
                    // Inside: along the axis, then across it by less than the radius. parry's
                    // cylinder put one exit from inside a flat cylinder (0.46 long, radius
                    // 3.2) 7.6 times too far, where this bisection agrees with ours; the exit
                    // is bisected in f64 instead.
                    let e = axis.normalize();
                    let across = unit_vector(&mut rng).reject_from(e);
                    let o = c + axis * u.y + across.normalize_or_zero() * radius * 0.9 * rng.unit();
                    (
                        &drum,
                        o,
                        Some(cylinder_exit(c - axis, c + axis, radius, o, d)),
                    )
                },
            ];
            for (k, (shape, o, theirs)) in cases.into_iter().enumerate() {
                let ours = shape.cast_local_ray(o, d, f32::INFINITY).unwrap();
                let (t, n) = theirs.expect("parry finds the exit");
                let tol = 1e-4 * (t * d.length()).max(1.0) + 1e-5 * c.abs().max_element();
                assert!(
                    ((ours.toi - t) * d.length()).abs() <= tol,
                    "{k}: o={o:?} d={d:?} ours {ours:?} parry ({t}, {n:?})"
                );
                // Parry's normal at the exit faces the ray's origin, as a container's does.
                assert!(
                    (ours.normal - n).abs().max_element() < 1e-3,
                    "{k}: o={o:?} d={d:?} ours {ours:?} parry ({t}, {n:?})"
                );
                compared += 1;
            }
        }
    }
    println!("{compared} exits compared (parry3d; f64 bisection for cylinders)");
}

// ---------------------------------------------------------------------------------------
// Pipelines

fn grid() -> G {
    let bounds = Aabb::new(Vec3::splat(-0.5), Vec3::splat(SIZE + 0.5));
    G::new(
        bounds,
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Fast,
    )
    .unwrap()
}

fn particles(n: usize, seed: u64, holds: impl Fn(Vec3) -> bool) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(seed);
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    while pos.len() < n {
        let p = Vec3::new(
            rng.range(0.0, SIZE),
            rng.range(0.0, SIZE),
            rng.range(0.0, SIZE),
        );
        let v = unit_vector(&mut rng) * log_uniform(&mut rng, 1.0, 120.0);
        if holds(p) {
            pos.push(p);
            vel.push(v);
        }
    }
    (pos, vel)
}

/// `steps` steps of the pipeline (conservative, `strategy`, `radius`) against the reference:
/// the same bits every step.
fn agrees<S: Shape + Copy>(name: &str, shape: S, strategy: Strategy, radius: f32, steps: usize) {
    let scene = [Collider::new(shape, elastic())];
    let settings = Settings::conservative(4)
        .unwrap()
        .with_strategy(strategy)
        .with_max_radius(radius)
        .unwrap();
    let mut storage = HeapStorage::new(G::POSITION_CELLS, 1 << 16, 1 << 18);
    let mut pipeline = Pipeline::new(grid(), &scene, settings, storage.as_storage()).unwrap();
    assert_eq!(pipeline.strategy(), strategy);
    let (mut p, mut v) = particles(20_000, 5, |p| {
        shape
            .cast_local_sphere(p, Vec3::ZERO, 0.0, radius)
            .is_none()
    });
    let (mut rp, mut rv) = (p.clone(), v.clone());
    let mut hits = 0;
    for step in 0..steps {
        let s = pipeline
            .step(
                &mut Particles::new(&mut p, &mut v)
                    .unwrap()
                    .with_radius(radius)
                    .unwrap(),
                DT,
            )
            .unwrap();
        let r = reference::step(
            &scene,
            &mut Particles::new(&mut rp, &mut rv)
                .unwrap()
                .with_radius(radius)
                .unwrap(),
            DT,
            &Settings::default(),
        )
        .unwrap();
        assert_eq!(
            first_difference(&p, &v, &rp, &rv),
            None,
            "{name}, {strategy:?}, radius {radius}, step {step}"
        );
        assert_eq!((s.collisions, s.hits), (r.collisions, r.hits));
        hits += s.hits;
    }
    assert!(hits > 1000, "{name}: {hits} hits");
    println!("{name}, {strategy:?}, radius {radius}: {hits} hits, the reference's bits");
}

#[test]
fn conservative_grid_and_direct_give_the_reference_bits() {
    for strategy in [Strategy::Grid, Strategy::Direct] {
        for radius in [0.0, 0.25] {
            agrees("box", tank(), strategy, radius, 60);
            agrees("sphere", vessel(), strategy, radius, 60);
            agrees("obb", crate_box(), strategy, radius, 60);
            agrees("capsule", pill(), strategy, radius, 60);
            agrees("cylinder", drum(), strategy, radius, 60);
        }
    }
}

#[test]
fn auto_steps_a_container_directly() {
    for strategy in [
        Pipeline::new(
            grid(),
            &[Collider::new(tank(), elastic())],
            Settings::conservative(4).unwrap(),
            HeapStorage::new(G::POSITION_CELLS, 1 << 10, 1 << 12).as_storage(),
        )
        .unwrap()
        .strategy(),
        Pipeline::new(
            grid(),
            &[Collider::new(vessel(), elastic())],
            Settings::default(),
            HeapStorage::new(G::POSITION_CELLS, 1 << 10, 1 << 12).as_storage(),
        )
        .unwrap()
        .strategy(),
    ] {
        assert_eq!(strategy, Strategy::Direct);
    }
}

/// 100,000 particles, 1,000 steps, conservative culling with `strategy`, 2 threads: the
/// particle-steps that ended outside the interior, and the hits.
fn escapes<S: Shape + Copy + Sync>(
    shape: S,
    holds: impl Fn(Vec3) -> bool,
    strategy: Strategy,
) -> (u64, u64, f64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let scene = [Collider::new(shape, elastic())];
    let settings = Settings::conservative(4).unwrap().with_strategy(strategy);
    let mut storage = HeapStorage::new(G::POSITION_CELLS, 1 << 18, 1 << 20);
    let mut pipeline = Pipeline::new(grid(), &scene, settings, storage.as_storage()).unwrap();
    assert_eq!(pipeline.strategy(), strategy);
    let mut stepper = ParallelStepper::new();
    let (mut pos, mut vel) = particles(100_000, 7, &holds);
    let (mut outside, mut hits) = (0, 0);
    let start = Instant::now();
    for step in 0..1000 {
        let report = pool
            .install(|| stepper.step(&mut pipeline, &mut Particles::new(&mut pos, &mut vel)?, DT))
            .unwrap();
        assert_accounted(
            &format!("{strategy:?}, step {step}"),
            pos.len(),
            &report.stats,
        );
        hits += report.stats.hits;
        outside += pos.iter().filter(|p| !holds(**p)).count() as u64;
    }
    (outside, hits, start.elapsed().as_secs_f64())
}

#[test]
fn no_particle_escapes_a_box_container() {
    let t = tank();
    for strategy in [Strategy::Direct, Strategy::Grid] {
        let (outside, hits, s) = escapes(t, |p| t.holds(p, 0.0), strategy);
        println!(
            "box container, {strategy:?}: 100000 particles x 1000 steps, {hits} hits, \
             {outside} particle-steps ended outside; {s:.1} s"
        );
        assert!(hits > 1_000_000);
        assert_eq!(outside, 0);
    }
}

#[test]
fn no_particle_escapes_a_spherical_container() {
    let b = vessel();
    for strategy in [Strategy::Direct, Strategy::Grid] {
        let (outside, hits, s) = escapes(b, |p| b.holds(p, 0.0), strategy);
        println!(
            "sphere container, {strategy:?}: 100000 particles x 1000 steps, {hits} hits, \
             {outside} particle-steps ended outside; {s:.1} s"
        );
        assert!(hits > 1_000_000);
        assert_eq!(outside, 0);
    }
}

#[test]
fn no_particle_escapes_a_cylindrical_container() {
    let c = drum();
    for strategy in [Strategy::Direct, Strategy::Grid] {
        let (outside, hits, s) = escapes(c, |p| c.holds(p, 0.0), strategy);
        println!(
            "cylinder container, {strategy:?}: 100000 particles x 1000 steps, {hits} hits, \
             {outside} particle-steps ended outside; {s:.1} s"
        );
        assert!(hits > 1_000_000);
        assert_eq!(outside, 0);
    }
}

#[test]
fn no_particle_escapes_a_capsule_container() {
    let c = pill();
    for strategy in [Strategy::Direct, Strategy::Grid] {
        let (outside, hits, s) = escapes(c, |p| c.holds(p, 0.0), strategy);
        println!(
            "capsule container, {strategy:?}: 100000 particles x 1000 steps, {hits} hits, \
             {outside} particle-steps ended outside; {s:.1} s"
        );
        assert!(hits > 1_000_000);
        assert_eq!(outside, 0);
    }
}

// ---------------------------------------------------------------------------------------
// Starting outside

/// Every hit's fate, in order.
#[derive(Default)]
struct Fates(Vec<(Fate, Vec3)>);

impl pentagrid::EventSink for Fates {
    fn hit(&mut self, e: HitEvent) {
        self.0.push((e.fate, e.normal));
    }
}

#[test]
fn a_particle_outside_is_turned_back_in() {
    let t = tank();
    let scene = [Collider::new(t, elastic())];
    // Outside the +x wall, moving away from the box: the t = 0 hit turns it around.
    let (mut p, mut v) = (
        vec![Vec3::new(11.0, 5.0, 5.0)],
        vec![Vec3::new(3.0, 0.5, 0.0)],
    );
    let mut fates = Fates::default();
    reference::step_with(
        &scene,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default(),
        &(),
        &mut fates,
    )
    .unwrap();
    assert_eq!(fates.0, vec![(Fate::Bounced, Vec3::NEG_X)]);
    assert_eq!(v[0], Vec3::new(-3.0, 0.5, 0.0));
    // Then it flies freely until it is inside, and stays there.
    for _ in 0..100 {
        reference::step(
            &scene,
            &mut Particles::new(&mut p, &mut v).unwrap(),
            0.1,
            &Settings::default(),
        )
        .unwrap();
    }
    assert!(t.holds(p[0], 0.0), "{p:?}");
    // Outside and moving towards the box: no hit at all.
    let (mut p, mut v) = (
        vec![Vec3::new(-2.0, 5.0, 5.0)],
        vec![Vec3::new(1.0, 0.0, 0.0)],
    );
    let s = reference::step(
        &scene,
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default(),
    )
    .unwrap();
    assert_eq!(s.hits, 0);
    assert_eq!(p[0], Vec3::new(-1.9, 5.0, 5.0));
    // A sticky container stops an outside particle that moves away, where it is.
    let sticky = [Collider::new(vessel(), Response::stick())];
    let (mut p, mut v) = (
        vec![Vec3::new(5.0, 12.0, 5.0)],
        vec![Vec3::new(0.0, 1.0, 0.0)],
    );
    let mut fates = Fates::default();
    reference::step_with(
        &sticky,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default(),
        &(),
        &mut fates,
    )
    .unwrap();
    assert_eq!(fates.0.len(), 1);
    assert_eq!(fates.0[0].0, Fate::Stuck);
    assert!((fates.0[0].1 - Vec3::NEG_Y).length() < 1e-6);
    assert_eq!(v[0], Vec3::ZERO);
    assert!((p[0] - Vec3::new(5.0, 12.0, 5.0)).length() < 1e-4);
}

// ---------------------------------------------------------------------------------------
// Culling bounds

/// One container of each kind, in the order of `solid_distance`'s `kind`.
type Containers<'a> = (
    &'a Inverted<Cuboid>,
    &'a Inverted<Sphere>,
    &'a Inverted<Obb>,
    &'a Inverted<Capsule>,
    &'a Inverted<Cylinder>,
);

/// The distance from `p` to the solid (the outside of the interior), in f64: 0 outside.
fn solid_distance(kind: usize, shape: Containers<'_>, p: Vec3) -> f64 {
    let p = p.as_dvec3();
    let to_box = |q: glam::DVec3, lo: glam::DVec3, hi: glam::DVec3| {
        (q - lo).min(hi - q).min_element().max(0.0)
    };
    match kind {
        0 => {
            let b = shape.0.shape().local_aabb();
            to_box(p, b.min.as_dvec3(), b.max.as_dvec3())
        }
        1 => {
            let s = shape.1.shape();
            (f64::from(s.radius()) - (p - s.center().as_dvec3()).length()).max(0.0)
        }
        3 => {
            let c = shape.3.shape();
            let (a, b) = (c.a().as_dvec3(), c.b().as_dvec3());
            let ab = b - a;
            let s = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            (f64::from(c.radius()) - (p - (a + ab * s)).length()).max(0.0)
        }
        4 => {
            let c = shape.4.shape();
            let (a, b) = (c.a().as_dvec3(), c.b().as_dvec3());
            let e = (b - a).normalize();
            let w = p - a;
            let along = w.dot(e);
            let across = (w - e * along).length();
            (f64::from(c.radius()) - across)
                .min(along)
                .min((b - a).length() - along)
                .max(0.0)
        }
        _ => {
            let o = shape.2.shape();
            let q = o.rotation().as_dquat();
            let local = q.inverse() * (p - o.translation().as_dvec3());
            let h = o.shape().half_extents().as_dvec3();
            to_box(local, -h, h)
        }
    }
}

/// Point, region, cone and approach-rate bounds never exceed the true distances (f64), at
/// offsets up to 1e4: the point bound at random points, the region bound at the region's
/// corners (the distance to the outside of a convex set is concave inside it, so its
/// minimum over a box is at a corner), the cone bound and the approach rate along sampled
/// rays from the apex and the region, whose resolved hits (motion into the solid, the exact
/// test's rule) are solid points.
#[test]
fn culling_bounds_are_below_the_distances() {
    let mut rng = Rng::new(47);
    let mut checked = 0u64;
    for offset in [0.0f32, 100.0, 1.0e4] {
        let at = Vec3::new(offset, offset * 0.5, -offset);
        let tank = Inverted::new(Cuboid::new(at, Vec3::new(5.0, 3.0, 4.0)).unwrap());
        let ball = Inverted::new(Sphere::new(at, 4.0).unwrap());
        let rot = random_rotation(&mut rng);
        let obb = Inverted::new(Obb::oriented(at, Vec3::new(5.0, 3.0, 4.0), rot).unwrap());
        let axis = rot * Vec3::new(2.0, 0.0, 0.0);
        let pill = Inverted::new(Capsule::new(at - axis, at + axis, 3.5).unwrap());
        let drum = Inverted::new(Cylinder::new(at - axis, at + axis, 3.5).unwrap());
        let shapes: [&dyn Shape; 5] = [&tank, &ball, &obb, &pill, &drum];
        for (kind, s) in shapes.iter().enumerate() {
            let truth = |p: Vec3| solid_distance(kind, (&tank, &ball, &obb, &pill, &drum), p);
            let slack = 1e-5 * f64::from(offset.max(1.0));
            for _ in 0..20_000 {
                let p = at + Vec3::new(rng.symmetric(6.0), rng.symmetric(6.0), rng.symmetric(6.0));
                let b = s.point_distance_bound(p);
                assert!(f64::from(b) <= truth(p) + slack * 0.01, "{kind}: {p:?} {b}");
                let h = Vec3::new(rng.unit(), rng.unit(), rng.unit()) * 1.5;
                let region = Aabb::new(p - h, p + h);
                let rb = s.distance_lower_bound(&region);
                let corners = (0..8)
                    .map(|i| truth(region.corner(i)))
                    .fold(f64::MAX, f64::min);
                assert!(
                    f64::from(rb) <= corners + slack * 0.01,
                    "{kind}: {region:?} {rb}"
                );
                // A cone from the region and a ray in it: its exit is a solid point.
                let axis = unit_vector(&mut rng);
                let half = rng.unit() * 1.5;
                let cone = pentagrid::cone::Cone::enclosing(&region, axis, half);
                let u = cone.sample_direction((rng.next_u64() % 16) as u32, 16);
                // Only hits the exact test resolves (moving into the solid) count.
                let resolved = |h: &RayHit, u: Vec3| h.normal.dot(u) < 0.0;
                if let Some(hit) = s
                    .cast_local_ray(cone.apex, u, f32::INFINITY)
                    .filter(|h| resolved(h, u))
                {
                    let bound = s.cone_distance_bound(&cone);
                    assert!(
                        bound.is_some_and(|c| f64::from(c) <= f64::from(hit.toi) + slack),
                        "{kind}: cone {cone:?} along {u:?} exits at {} but bound {bound:?}",
                        hit.toi
                    );
                }
                let w = s.approach_rate(&region, axis, cone.half_angle);
                let q = region.center()
                    + (h * Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0)));
                let v = cone.sample_direction((rng.next_u64() % 16) as u32, 16);
                if let Some(hit) = s
                    .cast_local_ray(q, v, f32::INFINITY)
                    .filter(|h| resolved(h, v))
                {
                    let travel = f64::from(hit.toi) * f64::from(w);
                    let pb = f64::from(s.point_distance_bound(q));
                    assert!(
                        travel >= pb.min(f64::from(rb)) - slack,
                        "{kind}: rate {w} from {q:?} along {v:?}"
                    );
                    assert!(
                        travel >= pb - slack,
                        "{kind}: rate {w} from {q:?} along {v:?}: {travel} < {pb}"
                    );
                }
                checked += 1;
            }
        }
    }
    println!("{checked} points, regions, cones and rates checked");
}
