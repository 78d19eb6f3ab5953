//! The direct strategy ([`pentagrid::direct`]): its screen never contradicts an exact test,
//! its steps have the reference's bits (forces, events, radii, layers, kinematic objects, the
//! split API, the parallel driver), and [`Strategy::Auto`] chooses it where it should.
//!
//! `cargo test --release -p pentagrid-tests --test direct -- --nocapture` prints how many
//! segments each shape's screen cleared, to show the screen test decides something.

use glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Cuboid, HalfSpace, Inverted, Obb, Segments, Shape, Sphere};
use pentagrid::{
    direct, reference, Aabb, Collider, Conversion, EventSink, Gravity, HitEvent, Kinematic,
    NoEvents, OnMiss, Outcome, Particles, Pipeline, Probe, Response, Scene, Settings, Strategy,
};
use pentagrid_scenarios::containment;
use pentagrid_scenarios::game::{self, Rock};
use pentagrid_scenarios::scenario::paper;
use pentagrid_std::parallel::ParallelStepper;
use pentagrid_tests::{
    first_difference, log_uniform, random_particles, random_rotation, small_grid, unit_vector,
    Counts, HeapStorage, MixedCase, Rng,
};

/// Every hit event, in order.
#[derive(Default)]
struct Events(Vec<HitEvent>);

impl EventSink for Events {
    fn hit(&mut self, event: HitEvent) {
        self.0.push(event);
    }
}

/// A segment near `shape`'s surface or far from it, at an offset of up to 1e6.
fn segment(rng: &mut Rng, around: Vec3, scale: f32) -> (Vec3, Vec3) {
    let origin = around + unit_vector(rng) * scale * rng.range(0.0, 2.0);
    let d = unit_vector(rng) * log_uniform(rng, 1.0e-4, 4.0) * scale;
    (origin, d)
}

/// Screens `shape` with `n` random segments of each radius; panics if one clears a segment
/// the exact test hits. Returns how many it cleared.
fn check_screen<S: Shape>(name: &str, shape: &S, around: Vec3, scale: f32, seed: u64) -> usize {
    let mut rng = Rng::new(seed);
    let radii = [
        0.0,
        0.01 * scale,
        0.3 * scale,
        -1.0,
        f32::NAN,
        f32::INFINITY,
    ];
    let (mut cleared, mut total) = (0, 0);
    for _ in 0..20_000 {
        let (o, d) = segment(&mut rng, around, scale);
        for r in radii {
            total += 1;
            if shape.misses_segment(o, d, r) {
                cleared += 1;
                let hit = shape.cast_local_sphere(o, d, 1.0, r);
                assert!(
                    hit.is_none(),
                    "{name}: the screen cleared a segment that hits: origin {o:?}, d {d:?}, radius {r}: {hit:?}"
                );
            }
        }
    }
    // The block screen gives each lane's answer, and-ed into what the lane held.
    let mut rng = Rng::new(seed ^ 0x5EED);
    for round in 0..2_000 {
        let mut block = Segments::default();
        let mut lanes = [(Vec3::ZERO, Vec3::ZERO, 0.0f32); Segments::LANES];
        for (j, lane) in lanes.iter_mut().enumerate() {
            let (o, d) = segment(&mut rng, around, scale);
            let r = radii[(round + j) % radii.len()];
            *lane = (o, d, r);
            block.set(j, o, d, r);
        }
        let before: [bool; Segments::LANES] = core::array::from_fn(|j| (round + j) % 3 != 0);
        let mut clear = before;
        shape.misses_segments(&block, &mut clear);
        for (j, &(o, d, r)) in lanes.iter().enumerate() {
            assert_eq!(
                clear[j],
                before[j] & shape.misses_segment(o, d, r),
                "{name}: lane {j} of a block disagrees with its own screen"
            );
        }
    }
    println!("{name}: the screen cleared {cleared} of {total} segments");
    assert!(
        cleared > total / 10,
        "{name}: the screen decides almost nothing"
    );
    cleared
}

#[test]
fn screens_never_clear_a_hit() {
    for (k, offset) in [0.0f32, 1.0e3, 1.0e5, 1.0e6].into_iter().enumerate() {
        let c = Vec3::new(offset, -0.5 * offset, 0.25 * offset);
        let seed = 10 + k as u64;
        let sphere = Sphere::new(c, 1.5).expect("valid sphere");
        check_screen("sphere", &sphere, c, 1.5, seed);
        let plane = HalfSpace::new(c, Vec3::new(0.3, 1.0, -0.2)).expect("valid plane");
        check_screen("half-space", &plane, c, 1.5, seed);
        let wall = HalfSpace::new(c, Vec3::NEG_Z).expect("valid plane");
        check_screen("half-space, axis normal", &wall, c, 1.5, seed);
        let room = Inverted::new(Cuboid::new(c, Vec3::new(2.0, 1.5, 2.5)).expect("valid box"));
        check_screen("inverted box", &room, c, 1.5, seed);
        let cuboid = Cuboid::new(c, Vec3::new(1.0, 0.2, 2.0)).expect("valid box");
        check_screen("cuboid", &cuboid, c, 1.5, seed);
        let mut rng = Rng::new(seed);
        let obb = Obb::new(
            Cuboid::new(Vec3::ZERO, Vec3::new(1.0, 0.3, 0.6)).expect("valid box"),
            random_rotation(&mut rng),
            c,
        )
        .expect("valid transform");
        check_screen("oriented box", &obb, c, 1.5, seed);
    }
}

/// A scene's block screen ([`Scene::misses_block`]) gives each lane its own
/// [`Scene::misses`]: tuples, arrays, slices of run-time shapes, layers that match some
/// probes' mask and not others.
#[test]
fn block_screens_are_the_lane_screens() {
    let mut rng = Rng::new(77);
    let response = Response::default();
    let spheres: [Collider<Sphere>; 3] = core::array::from_fn(|k| {
        Collider::new(
            Sphere::new(Vec3::new(k as f32 * 2.0, 0.0, 0.0), 0.7).expect("valid sphere"),
            response,
        )
        .with_layers(1 << k)
    });
    // An axis normal (one coordinate per end), a negative axis one and an oblique one (the
    // dot products).
    let planes = [
        Collider::new(
            HalfSpace::new(Vec3::new(0.0, -1.0, 0.0), Vec3::Y).expect("valid plane"),
            response,
        ),
        Collider::new(
            HalfSpace::new(Vec3::new(3.5, 0.0, 0.0), Vec3::NEG_X).expect("valid plane"),
            response,
        )
        .with_layers(0b1),
        Collider::new(
            HalfSpace::new(Vec3::new(0.0, 0.0, -1.5), Vec3::new(0.3, 0.2, 1.0))
                .expect("valid plane"),
            response,
        )
        .with_layers(0b10),
    ];
    let boxes = [Collider::new(
        Cuboid::new(Vec3::new(2.0, 1.0, 0.0), Vec3::new(0.5, 0.3, 0.8)).expect("valid box"),
        response,
    )
    .with_layers(0b10)];
    let tuple = (spheres, planes, boxes);
    let any: Vec<Collider<AnyShape>> = vec![
        Collider::new(AnyShape::Sphere(spheres[0].shape), response),
        Collider::new(AnyShape::HalfSpace(planes[0].shape), response).with_layers(0b100),
        Collider::new(AnyShape::Cuboid(boxes[0].shape), response),
    ];
    let mut cleared = 0;
    for round in 0..5_000 {
        let mask = [u32::MAX, 0b1, 0b10, 0b100, 0][round % 5];
        let mut block = Segments::default();
        let mut lanes = [(Vec3::ZERO, Vec3::ZERO, 0.0f32); Segments::LANES];
        for (j, lane) in lanes.iter_mut().enumerate() {
            let (o, d) = segment(&mut rng, Vec3::new(2.0, 0.0, 0.0), 2.0);
            let r = [0.0, 0.05, 0.4][(round + j) % 3];
            *lane = (o, d, r);
            block.set(j, o, d, r);
        }
        let check = |name: &str,
                     scene: &dyn Fn(&Segments, &mut [bool; 8]),
                     lane: &dyn Fn(Vec3, Vec3, Probe) -> bool| {
            let mut clear = [true; Segments::LANES];
            scene(&block, &mut clear);
            for (j, &(o, d, radius)) in lanes.iter().enumerate() {
                assert_eq!(
                    clear[j],
                    lane(o, d, Probe { radius, mask }),
                    "{name}: lane {j} of a block disagrees with its own screen"
                );
            }
            clear.iter().filter(|&&c| c).count()
        };
        cleared += check(
            "tuple",
            &|b, c| tuple.misses_block(b, mask, c),
            &|o, d, p| tuple.misses(o, d, p),
        );
        check(
            "run-time shapes",
            &|b, c| any.as_slice().misses_block(b, mask, c),
            &|o, d, p| any.as_slice().misses(o, d, p),
        );
    }
    assert!(
        cleared > 5_000,
        "the screens decide almost nothing: {cleared}"
    );
}

/// The paper's plume with the strategy `Auto` picks (direct) and its sampled settings too:
/// the reference's bits every frame.
#[test]
fn paper_plume_direct_is_the_reference() {
    let scene = paper::scene();
    for settings in [
        Settings::default(),
        Settings::sampled(16, 0.1, 4).expect("valid settings"),
    ] {
        let mut storage = Box::new(pentagrid::PaperStorage::new());
        let mut pipeline = Pipeline::new(
            paper::grid(Conversion::Precise),
            &scene,
            settings,
            storage.as_storage(),
        )
        .expect("valid pipeline");
        assert_eq!(pipeline.strategy(), Strategy::Direct);
        let mut plume = paper::plume();
        let (mut p, mut v) = (Vec::new(), Vec::new());
        let (mut screened, mut exhaustive) = (0, 0);
        for frame in 0..paper::FRAMES {
            plume.perturb(&mut v);
            plume.emit(&mut p, &mut v);
            let (mut rp, mut rv) = (p.clone(), v.clone());
            let s = pipeline
                .step(&mut Particles::new(&mut p, &mut v).unwrap(), paper::DT)
                .unwrap();
            let r = reference::step(
                &scene,
                &mut Particles::new(&mut rp, &mut rv).unwrap(),
                paper::DT,
                &Settings::default(),
            )
            .unwrap();
            assert_eq!(first_difference(&p, &v, &rp, &rv), None, "frame {frame}");
            assert_eq!(s.accounted(), s.particles);
            assert_eq!(s.screened + s.exhaustive + s.invalid, s.particles);
            assert_eq!((s.collisions, s.hits), (r.collisions, r.hits));
            screened += s.screened;
            exhaustive += s.exhaustive;
        }
        println!("paper plume, {settings:?}: {screened} screened, {exhaustive} exhaustive");
        assert!(screened > 20 * exhaustive);
    }
}

/// Random mixed scenes (spheres, boxes, oriented boxes, planes), per-particle radii, a layer
/// mask, gravity and events: the standalone step and a pipeline forced to the direct strategy
/// both give the reference's bits and events.
#[test]
fn mixed_scenes_direct_is_the_reference() {
    let region = Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0));
    let gravity = Gravity(Vec3::new(0.0, -9.81, 0.0));
    for seed in 0..6u64 {
        let counts = Counts {
            spheres: 4,
            cuboids: 3,
            obbs: 2,
            planes: 2,
        };
        let case = MixedCase::random(&mut Rng::new(100 + seed), &region, counts, 4000, seed);
        let scene = case.mixed.scene();
        let (p0, v0, radii, mask) = (case.position, case.velocity, case.radii, case.mask);
        let settings = Settings::default()
            .with_max_radius(0.05)
            .unwrap()
            .with_strategy(Strategy::Direct);
        let mut tables = HeapStorage::new(8 * 8 * 8, 1024, 4096);
        let grid = small_grid(region);
        let mut pipeline = Pipeline::new(grid, scene, settings, tables.as_storage()).unwrap();
        assert_eq!(pipeline.strategy(), Strategy::Direct);
        let (mut rp, mut rv) = (p0.clone(), v0.clone());
        let (mut dp, mut dv) = (p0.clone(), v0.clone());
        let (mut pp, mut pv) = (p0, v0);
        for step in 0..4 {
            let (mut re, mut de, mut pe) =
                (Events::default(), Events::default(), Events::default());
            let r = reference::step_with(
                &scene,
                &(),
                &mut Particles::new(&mut rp, &mut rv)
                    .unwrap()
                    .with_radii(&radii)
                    .unwrap()
                    .with_mask(mask),
                1.0 / 60.0,
                &Settings::default(),
                &gravity,
                &mut re,
            )
            .unwrap();
            let d = direct::step_with(
                &scene,
                &mut Particles::new(&mut dp, &mut dv)
                    .unwrap()
                    .with_radii(&radii)
                    .unwrap()
                    .with_mask(mask),
                1.0 / 60.0,
                &Settings::default(),
                &gravity,
                &mut de,
            )
            .unwrap();
            let s = pipeline
                .step_with(
                    &mut Particles::new(&mut pp, &mut pv)
                        .unwrap()
                        .with_radii(&radii)
                        .unwrap()
                        .with_mask(mask),
                    1.0 / 60.0,
                    &gravity,
                    &mut pe,
                )
                .unwrap();
            let what = format!("seed {seed}, step {step}");
            assert_eq!(
                first_difference(&dp, &dv, &rp, &rv),
                None,
                "standalone, {what}"
            );
            assert_eq!(
                first_difference(&pp, &pv, &rp, &rv),
                None,
                "pipeline, {what}"
            );
            assert_eq!(de.0, re.0, "standalone events, {what}");
            assert_eq!(pe.0, re.0, "pipeline events, {what}");
            assert!(r.collisions > 0, "{what}: nothing to compare");
            for st in [d, s] {
                assert_eq!(st.accounted(), st.particles, "{what}");
                assert_eq!((st.collisions, st.hits), (r.collisions, r.hits), "{what}");
                assert!(st.screened > st.exhaustive, "{what}: {st:?}");
            }
        }
    }
}

/// Non-finite particles and travels that overflow: counted and handled as the reference
/// does.
#[test]
fn bad_particles_as_the_reference() {
    let scene = paper::scene();
    let big = f32::MAX / 2.0;
    let p0 = vec![
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(f32::NAN, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(big, big, big),
        Vec3::new(0.0, 4.0, 0.0),
        Vec3::new(0.0, 0.5, 0.0),
    ];
    let v0 = vec![
        Vec3::new(0.0, -100.0, 0.0),
        Vec3::ZERO,
        Vec3::new(f32::INFINITY, 0.0, 0.0),
        Vec3::new(big, big, big),
        Vec3::new(0.0, 1.0e30, 0.0),
        Vec3::ZERO,
    ];
    let (mut rp, mut rv) = (p0.clone(), v0.clone());
    let (mut dp, mut dv) = (p0, v0);
    let r = reference::step(
        &scene,
        &mut Particles::new(&mut rp, &mut rv).unwrap(),
        0.1,
        &Settings::default(),
    )
    .unwrap();
    let d = direct::step_with(
        &scene,
        &mut Particles::new(&mut dp, &mut dv).unwrap(),
        0.1,
        &Settings::default(),
        &(),
        &mut NoEvents,
    )
    .unwrap();
    assert_eq!(first_difference(&dp, &dv, &rp, &rv), None);
    assert_eq!(d.invalid, r.invalid);
    assert_eq!(d.invalid, 2);
    assert_eq!(d.accounted(), 6);
    assert_eq!(d.collisions, r.collisions);
}

/// `Auto`'s choices, and `Grid` / `Direct` honoured.
#[test]
fn auto_chooses_by_the_scene() {
    let paper_scene = paper::scene();
    let mut storage = Box::new(pentagrid::PaperStorage::new());
    let grid = paper::grid(Conversion::Fast);
    let auto = Pipeline::new(
        grid,
        &paper_scene,
        Settings::default(),
        storage.as_storage(),
    )
    .expect("valid pipeline")
    .strategy();
    assert_eq!(auto, Strategy::Direct, "sphere and plane");
    let forced = Pipeline::new(
        grid,
        &paper_scene,
        Settings::default().with_strategy(Strategy::Grid),
        storage.as_storage(),
    )
    .expect("valid pipeline")
    .strategy();
    assert_eq!(forced, Strategy::Grid);

    // The game scene: 64 objects, a mesh among them.
    let mut rock = Rock::new();
    let game_scene = game::scene(&mut rock);
    let mut tables = game::tables();
    let g = Pipeline::new(
        game::grid(Conversion::Fast),
        &game_scene,
        Settings::default(),
        tables.as_storage(),
    )
    .expect("valid pipeline")
    .strategy();
    assert_eq!(g, Strategy::Grid, "64 objects");

    // Containment: six planes.
    let walls = containment::walls();
    let mut tables = HeapStorage::new(16 * 16 * 16, 16384, 65536);
    let c = Pipeline::new(
        containment::grid(Conversion::Fast),
        &walls,
        Settings::default(),
        tables.as_storage(),
    )
    .expect("valid pipeline")
    .strategy();
    assert_eq!(c, Strategy::Direct, "six planes");

    // Kinematic objects: the grid, unless asked.
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::default(),
    )];
    let paddle = Cuboid::new(Vec3::ZERO, Vec3::new(0.1, 1.0, 1.0)).unwrap();
    let mut movers = [Kinematic::new(
        paddle,
        Response::new(1.0, 0.0).unwrap(),
        Vec3::new(-2.0, 1.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap()];
    movers[0]
        .set_velocity(Vec3::new(20.0, 0.0, 0.0), Vec3::ZERO)
        .unwrap();
    let small = small_grid(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)));
    let mut tables = HeapStorage::new(512, 1024, 4096);
    let mut kin = vec![0.0; 512];
    let k = Pipeline::with_kinematic(
        small,
        &ground,
        &mut movers,
        Settings::default(),
        tables.as_storage(),
        &mut kin,
    )
    .unwrap();
    assert_eq!(k.strategy(), Strategy::Grid, "kinematic objects");
}

/// A forced direct strategy with a kinematic paddle: the reference's bits.
#[test]
fn direct_with_kinematic_objects_is_the_reference() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::default(),
    )];
    let paddle = Cuboid::new(Vec3::ZERO, Vec3::new(0.1, 1.0, 1.0)).unwrap();
    let mut movers = [Kinematic::new(
        paddle,
        Response::new(1.0, 0.0).unwrap(),
        Vec3::new(-2.0, 1.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap()];
    movers[0]
        .set_velocity(Vec3::new(20.0, 0.0, 0.0), Vec3::ZERO)
        .unwrap();
    let reference_movers = movers;
    let region = Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0));
    let grid = small_grid(region);
    let mut tables = HeapStorage::new(512, 1024, 4096);
    let mut kin = vec![0.0; 512];
    let mut pipeline = Pipeline::with_kinematic(
        grid,
        &ground,
        &mut movers,
        Settings::default().with_strategy(Strategy::Direct),
        tables.as_storage(),
        &mut kin,
    )
    .unwrap();
    assert_eq!(pipeline.strategy(), Strategy::Direct);
    let mut rng = Rng::new(7);
    let inner = Aabb::new(Vec3::new(-3.0, 0.1, -1.0), Vec3::new(3.0, 2.0, 1.0));
    let (mut p, mut v) = random_particles(&mut rng, 3000, &inner, (0.1, 30.0));
    let (mut rp, mut rv) = (p.clone(), v.clone());
    let mut collided = 0;
    for _ in 0..5 {
        let s = pipeline
            .step(&mut Particles::new(&mut p, &mut v).unwrap(), 0.02)
            .unwrap();
        let r = reference::step_with(
            &ground,
            &reference_movers,
            &mut Particles::new(&mut rp, &mut rv).unwrap(),
            0.02,
            &Settings::default(),
            &(),
            &mut NoEvents,
        )
        .unwrap();
        assert_eq!(first_difference(&p, &v, &rp, &rv), None);
        assert_eq!(s.collisions, r.collisions);
        assert_eq!(s.accounted(), s.particles);
        collided += s.collisions;
    }
    assert!(collided > 0);
}

/// The split API (`step_one`) and the parallel driver, in the direct strategy, give the
/// single-threaded step's bits and counters.
#[test]
fn split_api_and_parallel_driver_in_direct_mode() {
    let walls = containment::walls();
    let (p0, v0) = containment::particles(20_000, 5);
    let settings = Settings::default().with_strategy(Strategy::Direct);
    let mut t1 = HeapStorage::new(16 * 16 * 16, 16384, 65536);
    let mut single = Pipeline::new(
        containment::grid(Conversion::Fast),
        &walls,
        settings,
        t1.as_storage(),
    )
    .unwrap();
    let mut t2 = HeapStorage::new(16 * 16 * 16, 16384, 65536);
    let mut split = Pipeline::new(
        containment::grid(Conversion::Fast),
        &walls,
        settings,
        t2.as_storage(),
    )
    .unwrap();
    let mut t3 = HeapStorage::new(16 * 16 * 16, 16384, 65536);
    let mut parallel = Pipeline::new(
        containment::grid(Conversion::Fast),
        &walls,
        settings,
        t3.as_storage(),
    )
    .unwrap();
    let (mut ap, mut av) = (p0.clone(), v0.clone());
    let (mut bp, mut bv) = (p0.clone(), v0.clone());
    let (mut cp, mut cv) = (p0, v0);
    let mut stepper = ParallelStepper::with_chunk_size(1000);
    for _ in 0..6 {
        let a = single
            .step(&mut Particles::new(&mut ap, &mut av).unwrap(), 1.0 / 60.0)
            .unwrap();
        let frame = split.begin_frame(1.0 / 60.0).unwrap();
        let mut b = pentagrid::StepStats::default();
        let mut view = Particles::new(&mut bp, &mut bv).unwrap();
        for i in 0..view.len() {
            let out = split.step_one(
                &frame,
                &mut view,
                i,
                OnMiss::Defer,
                &mut b,
                &mut pentagrid::NoEvents,
            );
            assert_eq!(out, Outcome::Done);
        }
        split.end_frame(&frame, &mut b);
        let c = stepper
            .step(
                &mut parallel,
                &mut Particles::new(&mut cp, &mut cv).unwrap(),
                1.0 / 60.0,
            )
            .unwrap()
            .stats;
        assert_eq!(first_difference(&ap, &av, &bp, &bv), None, "split API");
        assert_eq!(
            first_difference(&ap, &av, &cp, &cv),
            None,
            "parallel driver"
        );
        assert_eq!(a, b);
        assert_eq!(a, c);
        assert!(a.collisions > 0 && a.screened > 0);
    }
}
