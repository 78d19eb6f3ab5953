//! Scene features: kinematic colliders, particle radius, collision layers and the response
//! options, each through the accelerated pipeline and checked against the brute-force
//! reference on identical states.

use glam::{Quat, Vec3};
use pentagrid::events::EventSink;
use pentagrid::shape::{Capsule, Cuboid, Cylinder, HalfSpace, Obb, Sphere};
use pentagrid::{
    reference, Aabb, Collider, ConfigError, Contact, Conversion, DirectionWindow, EventBuffer,
    Fate, Grid, HitEvent, Kinematic, Particles, Pipeline, Response, Settings, StepError, StepStats,
};
use pentagrid_tests::{first_difference, point_in, unit_vector, HeapStorage, Rng};

type G = Grid<16, 16, 16, 32, 16>;
const POSITION_CELLS: usize = 16 * 16 * 16;

fn bounds() -> Aabb {
    Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0))
}

fn grid() -> G {
    G::new(
        bounds(),
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Precise,
    )
    .unwrap()
}

fn storage() -> HeapStorage {
    HeapStorage::new(POSITION_CELLS, 1 << 14, 1 << 16)
}

fn stream(rng: &mut Rng, n: usize, region: &Aabb, speed: f32) -> (Vec<Vec3>, Vec<Vec3>) {
    let p = (0..n).map(|_| point_in(rng, region)).collect();
    let v = (0..n)
        .map(|_| unit_vector(rng) * speed * rng.unit())
        .collect();
    (p, v)
}

/// A thin paddle (0.1 thick) sweeps along +x through a cloud of particles flying every way
/// at up to 60 units/s, at 25 units/s: no particle may end a step behind its front face
/// within its extent — through it or inside it. Both the accelerated pipeline and the
/// reference, which agree bit for bit.
#[test]
fn paddle_sweeping_through_a_stream_lets_none_through() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::new(0.0, -3.5, 0.0), Vec3::Y).unwrap(),
        Response::default(),
    )];
    let half = Vec3::new(0.05, 2.5, 2.5);
    let plate = Cuboid::new(Vec3::ZERO, half).unwrap();
    let start = Vec3::new(-3.0, 0.0, 0.0);
    let speed = 25.0;
    let make = || {
        let mut k = [Kinematic::new(
            plate,
            Response::new(0.3, 0.0).unwrap(),
            start,
            Quat::IDENTITY,
        )
        .unwrap()];
        k[0].set_velocity(Vec3::new(speed, 0.0, 0.0), Vec3::ZERO)
            .unwrap();
        k
    };
    let mut rng = Rng::new(7);
    let cloud = Aabb::new(Vec3::new(-2.8, -1.5, -1.5), Vec3::new(3.0, 1.5, 1.5));
    let (mut pos, mut vel) = stream(&mut rng, 20_000, &cloud, 60.0);
    let (mut rpos, mut rvel) = (pos.clone(), vel.clone());
    let mut movers = make();
    let mut ref_movers = make();
    let mut st = storage();
    let mut kin = vec![0.0; POSITION_CELLS];
    let mut pipe = Pipeline::with_kinematic(
        grid(),
        &ground,
        &mut movers,
        Settings::default(),
        st.as_storage(),
        &mut kin,
    )
    .unwrap();
    let dt = 1.0 / 60.0;
    let (mut hits, mut through) = (0u64, 0usize);
    for step in 0..14 {
        let start_pos = pos.clone();
        let s = pipe
            .step(&mut Particles::new(&mut pos, &mut vel).unwrap(), dt)
            .unwrap();
        let r = reference::step_with(
            &ground,
            &ref_movers,
            &mut Particles::new(&mut rpos, &mut rvel).unwrap(),
            dt,
            &Settings::default(),
            &(),
            &mut pentagrid::NoEvents,
        )
        .unwrap();
        assert_eq!(s.accounted(), s.particles);
        assert_eq!(
            first_difference(&pos, &vel, &rpos, &rvel),
            None,
            "step {step}: accelerated and reference differ"
        );
        assert_eq!(s.collisions, r.collisions);
        hits += s.hits;
        let c0 = pipe.kinematic()[0].position();
        pipe.kinematic_mut()[0].advance(dt).unwrap();
        ref_movers[0].advance(dt).unwrap();
        let c1 = pipe.kinematic()[0].position();
        // Through: from in front of the front face to behind it, crossing the face (in the
        // paddle's frame, along the straight path) within its extent; inside: ending within
        // the plate.
        for (a, b) in start_pos.iter().zip(&pos) {
            let (r0, r1) = (a.x - c0.x, b.x - c1.x);
            if r0 > half.x && r1 < half.x {
                let f = (r0 - half.x) / (r0 - r1);
                let at = *a + (*b - *a) * f;
                if at.y.abs() < half.y && at.z.abs() < half.z {
                    through += 1;
                }
            }
        }
    }
    eprintln!("paddle: {hits} hits, {through} particles crossed its front face");
    assert!(
        hits > 5_000,
        "the paddle should hit many particles, hit {hits}"
    );
    assert_eq!(through, 0, "particles passed through or into the paddle");
}

/// A paddle rotating about a hinge at 6 rad/s (0.1 rad per step) through a cloud: particles
/// are thrown, none ends a step inside it (the relative segment's ends are exact).
#[test]
fn rotating_paddle_keeps_particles_out() {
    let scene: [Collider<Sphere>; 0] = [];
    let half = Vec3::new(1.5, 0.08, 1.0);
    // The box's local frame is offset so that it turns about its end (the hinge at the
    // object's position).
    let plate = Cuboid::new(Vec3::new(1.5, 0.0, 0.0), half).unwrap();
    let make = || {
        let mut k = [Kinematic::new(
            plate,
            Response::new(0.2, 0.0).unwrap(),
            Vec3::ZERO,
            Quat::IDENTITY,
        )
        .unwrap()];
        k[0].set_velocity(Vec3::ZERO, Vec3::new(0.0, 0.0, 6.0))
            .unwrap();
        k
    };
    let mut rng = Rng::new(11);
    let cloud = Aabb::new(Vec3::new(0.2, 0.15, -0.9), Vec3::new(2.9, 2.9, 0.9));
    let (mut pos, mut vel) = stream(&mut rng, 10_000, &cloud, 3.0);
    let mut movers = make();
    let mut st = storage();
    let mut kin = vec![0.0; POSITION_CELLS];
    let mut pipe = Pipeline::with_kinematic(
        grid(),
        &scene,
        &mut movers,
        Settings::default(),
        st.as_storage(),
        &mut kin,
    )
    .unwrap();
    let dt = 1.0 / 60.0;
    let mut inside_total = 0;
    let mut hits = 0;
    for _ in 0..12 {
        let s = pipe
            .step(&mut Particles::new(&mut pos, &mut vel).unwrap(), dt)
            .unwrap();
        hits += s.hits;
        pipe.kinematic_mut()[0].advance(dt).unwrap();
        let k = pipe.kinematic()[0];
        let inv = k.rotation().conjugate();
        inside_total += pos
            .iter()
            .filter(|p| {
                let l = inv * (**p - k.position()) - Vec3::new(1.5, 0.0, 0.0);
                // Inside by more than rounding: both ends of each relative segment are
                // exact, so no particle may end a step inside.
                let m = 1.0e-4;
                l.x.abs() < half.x - m && l.y.abs() < half.y - m && l.z.abs() < half.z - m
            })
            .count();
    }
    eprintln!("rotating paddle: {hits} hits, {inside_total} inside");
    assert!(hits > 500, "hits {hits}");
    assert_eq!(inside_total, 0);
}

/// A particle at rest in a translating paddle's path is carried forward at the paddle's
/// speed or faster, with a hit event naming the kinematic object after the static ones.
#[test]
fn kinematic_hits_are_reported_after_the_static_objects() {
    let scene = [Collider::new(
        HalfSpace::new(Vec3::new(0.0, -3.9, 0.0), Vec3::Y).unwrap(),
        Response::default(),
    )];
    let box_ = Cuboid::new(Vec3::ZERO, Vec3::new(0.1, 0.5, 0.5)).unwrap();
    let mut movers = [Kinematic::new(
        box_,
        Response::new(1.0, 0.0).unwrap(),
        Vec3::new(-1.0, 0.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap()];
    movers[0]
        .set_velocity(Vec3::new(10.0, 0.0, 0.0), Vec3::ZERO)
        .unwrap();
    let mut st = storage();
    let mut kin = vec![0.0; POSITION_CELLS];
    let mut pipe = Pipeline::with_kinematic(
        grid(),
        &scene,
        &mut movers,
        Settings::default(),
        st.as_storage(),
        &mut kin,
    )
    .unwrap();
    let (mut p, mut v) = (vec![Vec3::ZERO], vec![Vec3::ZERO]);
    let mut slots = [HitEvent::default(); 4];
    let mut events = EventBuffer::new(&mut slots);
    let s = pipe
        .step_with(
            &mut Particles::new(&mut p, &mut v).unwrap(),
            0.2,
            &(),
            &mut events,
        )
        .unwrap();
    assert_eq!(s.collisions, 1);
    let e = events.sorted()[0];
    assert_eq!(e.object, 1, "kinematic objects follow the static ones");
    assert!((e.time - 0.09).abs() < 1e-3, "time {}", e.time);
    assert!(
        (v[0].x - 20.0).abs() < 1e-3,
        "elastic hit by a 10 u/s wall: {:?}",
        v[0]
    );
    assert!(p[0].x > 1.0, "{:?}", p[0]);
}

/// Kinematic objects must be bounded, and the table must cover the grid.
#[test]
fn kinematic_configuration_errors() {
    let plane = HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap();
    assert!(Kinematic::new(plane, Response::default(), Vec3::ZERO, Quat::IDENTITY).is_err());
    let s = Sphere::new(Vec3::ZERO, 1.0).unwrap();
    assert!(Kinematic::new(s, Response::default(), Vec3::NAN, Quat::IDENTITY).is_err());
    let mut k = Kinematic::new(s, Response::default(), Vec3::ZERO, Quat::IDENTITY).unwrap();
    assert!(k.set_velocity(Vec3::INFINITY, Vec3::ZERO).is_err());
    let scene: [Collider<Sphere>; 0] = [];
    let mut movers = [k];
    let mut st = storage();
    let mut kin = vec![0.0; 10];
    let r = Pipeline::with_kinematic(
        grid(),
        &scene,
        &mut movers,
        Settings::default(),
        st.as_storage(),
        &mut kin,
    );
    assert_eq!(r.err(), Some(ConfigError::KinematicStorageTooSmall));
}

/// A random static scene of shapes that support a radius.
type RadiusScene = (
    [Collider<Sphere>; 4],
    [Collider<Cuboid>; 3],
    [Collider<Obb>; 3],
    [Collider<Capsule>; 3],
    [Collider<HalfSpace>; 1],
);

fn radius_scene(rng: &mut Rng) -> RadiusScene {
    let inner = Aabb::new(Vec3::splat(-3.0), Vec3::splat(3.0));
    let r = |rng: &mut Rng| Response::new(rng.range(0.0, 1.0), rng.range(0.0, 0.5)).unwrap();
    let half = |rng: &mut Rng| {
        Vec3::new(
            rng.range(0.05, 0.6),
            rng.range(0.05, 0.6),
            rng.range(0.05, 0.6),
        )
    };
    let spheres = std::array::from_fn(|_| {
        let s = Sphere::new(point_in(rng, &inner), rng.range(0.2, 0.8)).unwrap();
        Collider::new(s, r(rng))
    });
    let boxes = std::array::from_fn(|_| {
        let c = point_in(rng, &inner);
        let h = half(rng);
        Collider::new(Cuboid::new(c, h).unwrap(), r(rng))
    });
    let obbs = std::array::from_fn(|_| {
        let c = point_in(rng, &inner);
        let h = half(rng);
        let q = pentagrid_tests::random_rotation(rng);
        Collider::new(Obb::oriented(c, h, q).unwrap(), r(rng))
    });
    let capsules = std::array::from_fn(|_| {
        let (a, b) = (point_in(rng, &inner), point_in(rng, &inner));
        let c = Capsule::new(a, b, rng.range(0.05, 0.4)).unwrap();
        Collider::new(c, r(rng))
    });
    let floor = [Collider::new(
        HalfSpace::new(Vec3::new(0.0, -3.5, 0.0), Vec3::Y).unwrap(),
        r(rng),
    )];
    (spheres, boxes, obbs, capsules, floor)
}

/// With a uniform radius and with per-particle radii, the accelerated pipeline (conservative)
/// gives the reference's bits on every step, and no particle centre ends within its radius of
/// the floor.
#[test]
fn radius_matches_the_reference_and_keeps_centres_off_surfaces() {
    let mut rng = Rng::new(21);
    let mut total = StepStats::default();
    for round in 0..4 {
        let scene = radius_scene(&mut rng);
        let max_r = 0.15;
        let settings = Settings::default().with_max_radius(max_r).unwrap();
        let mut st = storage();
        let mut pipe = Pipeline::new(grid(), &scene, settings, st.as_storage()).unwrap();
        let region = Aabb::new(Vec3::splat(-3.3), Vec3::splat(3.3));
        let (mut pos, mut vel) = stream(&mut rng, 20_000, &region, 40.0);
        let radii: Vec<f32> = (0..pos.len()).map(|_| rng.range(0.0, max_r)).collect();
        let (mut rpos, mut rvel) = (pos.clone(), vel.clone());
        for step in 0..10 {
            let per = round % 2 == 0;
            let a = Particles::new(&mut pos, &mut vel).unwrap();
            let mut a = if per {
                a.with_radii(&radii).unwrap()
            } else {
                a.with_radius(max_r).unwrap()
            };
            let s = pipe.step(&mut a, 0.02).unwrap();
            let b = Particles::new(&mut rpos, &mut rvel).unwrap();
            let mut b = if per {
                b.with_radii(&radii).unwrap()
            } else {
                b.with_radius(max_r).unwrap()
            };
            reference::step(&scene, &mut b, 0.02, &Settings::default()).unwrap();
            assert_eq!(
                first_difference(&pos, &vel, &rpos, &rvel),
                None,
                "round {round} step {step}"
            );
            total.merge(&s);
            for (i, p) in pos.iter().enumerate() {
                let r = if per { radii[i] } else { max_r };
                if p.x.abs() < 3.3 && p.z.abs() < 3.3 {
                    assert!(
                        p.y >= -3.5 + r * (1.0 - 1e-4) - 1e-5,
                        "round {round} step {step}: particle {i} at {p:?} (radius {r}) is in the floor"
                    );
                }
            }
        }
    }
    eprintln!(
        "radius: {} particle-steps, {} collisions, {} tested",
        total.particles,
        total.collisions,
        total.tested()
    );
    assert!(total.collisions > 1_000);
}

/// A radius above the pipeline's maximum, or a radius with a shape that cannot grow, is an
/// error; nothing moves.
#[test]
fn radius_errors() {
    let scene = [Collider::new(
        Sphere::new(Vec3::ZERO, 1.0).unwrap(),
        Response::default(),
    )];
    let settings = Settings::default().with_max_radius(0.1).unwrap();
    let mut st = storage();
    let mut pipe = Pipeline::new(grid(), &scene, settings, st.as_storage()).unwrap();
    let (mut p, mut v) = (vec![Vec3::new(2.0, 0.0, 0.0)], vec![Vec3::X]);
    let mut parts = Particles::new(&mut p, &mut v)
        .unwrap()
        .with_radius(0.2)
        .unwrap();
    assert_eq!(pipe.step(&mut parts, 0.1), Err(StepError::RadiusAboveMax));
    assert_eq!(p[0], Vec3::new(2.0, 0.0, 0.0));
    let cyl = [Collider::new(
        Cylinder::new(Vec3::ZERO, Vec3::Y, 1.0).unwrap(),
        Response::default(),
    )];
    let mut st = storage();
    assert_eq!(
        Pipeline::new(grid(), &cyl, settings, st.as_storage()).err(),
        Some(ConfigError::RadiusUnsupported)
    );
    let mut parts = Particles::new(&mut p, &mut v)
        .unwrap()
        .with_radius(0.2)
        .unwrap();
    assert_eq!(
        reference::step(&cyl, &mut parts, 0.1, &Settings::default()),
        Err(StepError::RadiusUnsupported)
    );
    assert!(Settings::default().with_max_radius(f32::NAN).is_err());
}

/// Layers: a group collides only with colliders sharing a bit; the accelerated path agrees
/// with the reference for each mask.
#[test]
fn layers_filter_collisions() {
    const A: u32 = 1;
    const B: u32 = 2;
    let scene = (
        [Collider::new(
            Sphere::new(Vec3::new(0.0, 1.0, 0.0), 1.0).unwrap(),
            Response::default(),
        )
        .with_layers(A)],
        [Collider::new(
            HalfSpace::new(Vec3::new(0.0, -2.0, 0.0), Vec3::Y).unwrap(),
            Response::default(),
        )
        .with_layers(B)],
    );
    let mut rng = Rng::new(5);
    let region = Aabb::new(Vec3::splat(-3.0), Vec3::splat(3.0));
    let mut counts = Vec::new();
    for mask in [0, A, B, A | B] {
        let mut st = storage();
        let mut pipe = Pipeline::new(grid(), &scene, Settings::default(), st.as_storage()).unwrap();
        let (mut pos, mut vel) = stream(&mut Rng::new(9), 20_000, &region, 30.0);
        let (mut rpos, mut rvel) = (pos.clone(), vel.clone());
        let mut hits = 0;
        for _ in 0..5 {
            let s = pipe
                .step(
                    &mut Particles::new(&mut pos, &mut vel).unwrap().with_mask(mask),
                    0.02,
                )
                .unwrap();
            reference::step(
                &scene,
                &mut Particles::new(&mut rpos, &mut rvel)
                    .unwrap()
                    .with_mask(mask),
                0.02,
                &Settings::default(),
            )
            .unwrap();
            assert_eq!(
                first_difference(&pos, &vel, &rpos, &rvel),
                None,
                "mask {mask}"
            );
            hits += s.hits;
        }
        counts.push(hits);
        let _ = rng.unit();
    }
    eprintln!("hits by mask (none, A, B, A|B): {counts:?}");
    assert_eq!(counts[0], 0);
    assert!(counts[1] > 0 && counts[2] > 0);
    assert!(counts[3] >= counts[1].max(counts[2]));
}

fn drop_on_floor(
    response: Response,
    v: Vec3,
    life: Option<f32>,
) -> (Vec3, Vec3, Option<f32>, StepStats) {
    let floor = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        response,
    )];
    let mut st = storage();
    let mut pipe = Pipeline::new(grid(), &floor, Settings::default(), st.as_storage()).unwrap();
    let (mut p, mut vv) = (vec![Vec3::new(0.0, 0.2, 0.0)], vec![v]);
    let mut l = vec![life.unwrap_or(0.0)];
    let parts = Particles::new(&mut p, &mut vv).unwrap();
    let mut parts = if life.is_some() {
        parts.with_life(&mut l).unwrap()
    } else {
        parts
    };
    let s = pipe.step(&mut parts, 0.1).unwrap();
    (p[0], vv[0], life.map(|_| l[0]), s)
}

#[test]
fn response_kill_sets_life_to_zero_and_stops() {
    let (p, v, life, s) = drop_on_floor(Response::kill(), Vec3::new(1.0, -10.0, 0.0), Some(5.0));
    assert_eq!((s.collisions, s.killed, s.stuck), (1, 1, 0));
    assert_eq!(v, Vec3::ZERO);
    assert_eq!(life, Some(0.0));
    assert!(p.y >= 0.0 && p.y < 1e-4, "{p:?}");
}

#[test]
fn response_stick_stops_on_the_surface() {
    let (p, v, life, s) = drop_on_floor(Response::stick(), Vec3::new(3.0, -10.0, 0.0), Some(5.0));
    assert_eq!((s.collisions, s.killed, s.stuck), (1, 0, 1));
    assert_eq!(v, Vec3::ZERO);
    assert_eq!(life, Some(5.0));
    assert!(
        (p.x - 0.06).abs() < 1e-5 && p.y >= 0.0 && p.y < 1e-4,
        "{p:?}"
    );
}

#[test]
fn response_slide_keeps_the_tangential_velocity() {
    let r = Response::slide(0.0).unwrap();
    assert_eq!(r.contact(), Contact::Slide);
    let (p, v, _, s) = drop_on_floor(r, Vec3::new(3.0, -10.0, 0.0), None);
    assert_eq!(s.collisions, 1);
    assert_eq!(v, Vec3::new(3.0, 0.0, 0.0));
    assert!(p.y >= 0.0 && p.y < 1e-4 && p.x > 0.29, "{p:?}");
}

#[test]
fn response_dampen_scales_the_speed_after_the_bounce() {
    let plain = Response::new(1.0, 0.0).unwrap();
    let damped = plain.with_dampen(0.25).unwrap();
    let (_, v0, _, _) = drop_on_floor(plain, Vec3::new(2.0, -10.0, 0.0), None);
    let (_, v1, _, _) = drop_on_floor(damped, Vec3::new(2.0, -10.0, 0.0), None);
    assert!((v1 - v0 * 0.75).length() < 1e-5, "{v0:?} {v1:?}");
    assert!(plain.with_dampen(1.5).is_err());
}

#[test]
fn response_lifetime_loss_kills_when_life_runs_out() {
    let r = Response::default().with_lifetime_loss(2.0).unwrap();
    let (_, v, life, s) = drop_on_floor(r, Vec3::new(0.0, -10.0, 0.0), Some(5.0));
    assert_eq!((s.killed, life), (0, Some(3.0)));
    assert!(v.y > 0.0);
    let (_, v, life, s) = drop_on_floor(r, Vec3::new(0.0, -10.0, 0.0), Some(1.5));
    assert_eq!((s.killed, life, v), (1, Some(0.0), Vec3::ZERO));
    assert!(Response::default().with_lifetime_loss(-1.0).is_err());
}

#[test]
fn response_kill_speeds() {
    let r = Response::default().with_kill_speeds(5.0, 20.0).unwrap();
    let slow = drop_on_floor(r, Vec3::new(0.0, -4.9, 0.0), None).3;
    let ok = drop_on_floor(r, Vec3::new(0.0, -10.0, 0.0), None).3;
    let fast = drop_on_floor(r, Vec3::new(0.0, -25.0, 0.0), None).3;
    assert_eq!((slow.killed, ok.killed, fast.killed), (1, 0, 1));
    assert!(Response::default().with_kill_speeds(3.0, 1.0).is_err());
    assert!(Response::default().with_kill_speeds(f32::NAN, 1.0).is_err());
}

/// Events carry the fate.
#[test]
fn events_carry_the_fate() {
    let floor = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::kill(),
    )];
    let (mut p, mut v) = (
        vec![Vec3::new(0.0, 0.5, 0.0)],
        vec![Vec3::new(0.0, -10.0, 0.0)],
    );
    let mut slots = [HitEvent::default(); 2];
    let mut events = EventBuffer::new(&mut slots);
    reference::step_with(
        &floor,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default(),
        &(),
        &mut events,
    )
    .unwrap();
    assert_eq!(events.sorted()[0].fate, Fate::Killed);
}

/// A full event buffer keeps the same events, and counts the same overflow, whatever order
/// the hits arrive in (the order threads would deliver them): the events of a real step are
/// replayed forwards, backwards and interleaved into buffers smaller than their count.
#[test]
fn a_full_event_buffer_keeps_the_same_events_in_any_order() {
    let scene = (
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
            Response::new(0.8, 0.1).unwrap(),
        )],
        [Collider::new(
            Sphere::new(Vec3::new(0.0, 1.0, 0.0), 0.8).unwrap(),
            Response::default(),
        )],
    );
    let mut rng = Rng::new(0xE7E7);
    let n = 4_000;
    let mut p: Vec<Vec3> = (0..n).map(|_| point_in(&mut rng, &bounds())).collect();
    let mut v: Vec<Vec3> = (0..n).map(|_| unit_vector(&mut rng) * 30.0).collect();
    let mut all = vec![HitEvent::default(); 4 * n];
    let mut buffer = EventBuffer::new(&mut all);
    reference::step_with(
        &scene,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default(),
        &(),
        &mut buffer,
    )
    .unwrap();
    assert_eq!(buffer.dropped(), 0);
    let events: Vec<HitEvent> = buffer.sorted().to_vec();
    assert!(events.len() > 500, "{}", events.len());
    let orders: [Vec<usize>; 3] = [
        (0..events.len()).collect(),
        (0..events.len()).rev().collect(),
        (0..events.len())
            .map(|i| {
                if i % 2 == 0 {
                    i / 2
                } else {
                    events.len() - 1 - i / 2
                }
            })
            .collect(),
    ];
    for capacity in [0, 1, 37, events.len() / 3, events.len() - 1] {
        let mut kept: Vec<(Vec<HitEvent>, u64)> = Vec::new();
        for order in &orders {
            let mut slots = vec![HitEvent::default(); capacity];
            let mut small = EventBuffer::new(&mut slots);
            for &i in order {
                small.hit(events[i]);
            }
            kept.push((small.sorted().to_vec(), small.dropped()));
        }
        assert_eq!(kept[0].0, events[..capacity], "capacity {capacity}");
        assert_eq!(kept[0].1, (events.len() - capacity) as u64);
        assert!(kept.iter().all(|k| *k == kept[0]), "capacity {capacity}");
    }
}
