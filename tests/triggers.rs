//! Triggers (`Response::trigger`): objects with no response that report each entry.
//!
//! - **hand-checked entries**: a particle that crosses a trigger box reports one entry (the
//!   point, the normal, the time, its velocity before and after alike), then hits the wall
//!   behind it in the same step, with `max_bounces = 1` (an entry does not consume a
//!   bounce); a particle that starts inside and moves on, or leaves, reports nothing;
//! - **the motion is untouched**: on a random scene of every built-in shape with trigger
//!   spheres and boxes (listed after the solids, then before them), every particle has, every
//!   step, the bits of the same scene without the triggers, and the hit events are the same
//!   (once the entries are taken out and the events renumbered);
//! - **every path agrees**: the reference, the direct strategy's free function, the pipeline
//!   (grid and direct strategies, conservative culling), its separate-arrays step and the
//!   parallel stepper on 1, 2, 3 and 8 threads give the same bits, the same events (sorted
//!   by key) and the same `trigger_hits`;
//! - **kinematic triggers**: a moving trigger box beside a moving paddle, the pipeline against
//!   the reference, and against the same movers without the trigger.
//!
//! Forces onto colliders (`ImpulseSink`):
//! - **hand-checked**: an elastic bounce off a plane gives it `2 m v_n` and its moment; a
//!   kill gives the whole momentum, a stick on a moving paddle the momentum relative to it;
//! - **the same bits everywhere**: on the random scene with triggers, the sums of the
//!   reference, the pipeline (grid, direct) and the parallel stepper on 1, 2, 3 and 8 threads
//!   are equal to the bit, and within 1e-9 (relative) of an `f64` sum over the sorted events.

use glam::{Quat, Vec3};
use pentagrid::shape::{Cuboid, HalfSpace, Sphere};
use pentagrid::{
    direct, reference, Aabb, Collider, ColliderImpulse, Conversion, DirectionWindow, EventSink,
    Fate, Grid, HitEvent, ImpulseSink, Kinematic, KinematicSet, NoEvents, Particles, Pipeline,
    Response, Scene, Settings, SoaParticles, StepStats, Strategy,
};
use pentagrid_std::parallel::ParallelStepper;
use pentagrid_tests::{
    first_difference, log_uniform, point_in, random_particles, Counts, HeapStorage, MixedScene, Rng,
};

type G = Grid<16, 16, 16, 32, 16>;

const DT: f32 = 1.0 / 60.0;

/// Every event, in arrival order.
#[derive(Default)]
struct All(Vec<HitEvent>);

impl EventSink for All {
    fn hit(&mut self, e: HitEvent) {
        self.0.push(e);
    }
}

impl All {
    fn sorted(mut self) -> Vec<HitEvent> {
        self.0.sort_by_key(HitEvent::key);
        self.0
    }
}

/// One path's step of the particles, its events into the sink.
type Stepping<'a> = dyn FnMut(&mut [Vec3], &mut [Vec3], &mut All) -> StepStats + 'a;

fn region() -> Aabb {
    Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0))
}

fn grid() -> G {
    G::new(
        Aabb::new(Vec3::splat(-5.0), Vec3::splat(5.0)),
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Fast,
    )
    .unwrap()
}

// ---------------------------------------------------------------------------------------
// Hand-checked entries

#[test]
fn an_entry_is_reported_once_and_the_wall_behind_is_still_hit() {
    // A trigger box x in [1, 2], a wall x = 3 facing -x behind it.
    let zone = [Collider::new(
        Cuboid::from_corners(Vec3::new(1.0, -1.0, -1.0), Vec3::new(2.0, 1.0, 1.0)).unwrap(),
        Response::trigger(),
    )];
    let wall = [Collider::new(
        HalfSpace::new(Vec3::new(3.0, 0.0, 0.0), Vec3::NEG_X).unwrap(),
        Response::new(1.0, 0.0).unwrap(),
    )];
    let scene = (&zone[..], &wall[..]);
    // From x = 0 at 40 units/s for 0.1 s: the zone at t = 0.025 s, the wall at 0.075 s, then
    // back to x = 2 at the end.
    let (mut p, mut v) = ([Vec3::ZERO], [Vec3::new(40.0, 0.0, 0.0)]);
    let mut events = All::default();
    let s = reference::step_with(
        &scene,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default().with_max_bounces(1),
        &(),
        &mut events,
    )
    .unwrap();
    assert_eq!((s.trigger_hits, s.hits, s.collisions), (1, 1, 1));
    let e = events.sorted();
    assert_eq!(e.len(), 2, "{e:?}");
    assert_eq!(
        (e[0].object, e[0].bounce, e[0].fate),
        (0, 0, Fate::Passed),
        "the entry"
    );
    assert_eq!(e[0].point, Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(e[0].normal, Vec3::NEG_X);
    assert!((e[0].time - 0.025).abs() < 1e-7, "{}", e[0].time);
    assert_eq!(e[0].velocity_before, Vec3::new(40.0, 0.0, 0.0));
    assert_eq!(e[0].velocity_after, e[0].velocity_before);
    // The wall, with the one bounce allowed.
    assert_eq!(
        (e[1].object, e[1].bounce, e[1].fate),
        (1, 1, Fate::Bounced),
        "the wall"
    );
    assert_eq!(v[0], Vec3::new(-40.0, 0.0, 0.0));
    // Without the zone: the same bits.
    let (mut q, mut w) = ([Vec3::ZERO], [Vec3::new(40.0, 0.0, 0.0)]);
    reference::step(
        &wall,
        &mut Particles::new(&mut q, &mut w).unwrap(),
        0.1,
        &Settings::default().with_max_bounces(1),
    )
    .unwrap();
    assert_eq!(
        (p[0].to_array(), v[0].to_array()),
        (q[0].to_array(), w[0].to_array())
    );
    // The one bounce spent, it stays at the wall (pushed out by a skin), as without the
    // zone. A particle inside the zone that moves deeper in, or out, reports nothing.
    assert!(p[0].x < 3.0 && p[0].x > 2.999, "{p:?}");
    for velocity in [Vec3::new(-1.0, 0.0, 0.0), Vec3::new(30.0, 0.0, 0.0)] {
        let (mut q, mut w) = ([Vec3::new(1.5, 0.0, 0.0)], [velocity]);
        let mut events = All::default();
        let s = reference::step_with(
            &scene,
            &(),
            &mut Particles::new(&mut q, &mut w).unwrap(),
            0.01,
            &Settings::default(),
            &(),
            &mut events,
        )
        .unwrap();
        assert_eq!((s.trigger_hits, events.0.len()), (0, 0), "{velocity}");
        assert_eq!(w[0], velocity);
    }
}

#[test]
fn a_particle_through_two_triggers_reports_both_in_order() {
    // Two overlapping trigger spheres along +x, the later one first in index order.
    let zones = [
        Collider::new(
            Sphere::new(Vec3::new(2.0, 0.0, 0.0), 0.5).unwrap(),
            Response::trigger(),
        ),
        Collider::new(
            Sphere::new(Vec3::new(1.0, 0.0, 0.0), 0.25).unwrap(),
            Response::trigger(),
        ),
    ];
    let (mut p, mut v) = ([Vec3::ZERO], [Vec3::new(30.0, 0.0, 0.0)]);
    let mut events = All::default();
    let s = reference::step_with(
        &zones,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.1,
        &Settings::default(),
        &(),
        &mut events,
    )
    .unwrap();
    assert_eq!((s.trigger_hits, s.hits, s.collisions), (2, 0, 0));
    let e = events.sorted();
    let seen: Vec<(u32, u32)> = e.iter().map(|e| (e.object, e.bounce)).collect();
    assert_eq!(seen, [(1, 0), (0, 1)]);
    assert_eq!((e[0].point.x, e[1].point.x), (0.75, 1.5));
    assert_eq!(p[0], Vec3::new(3.0, 0.0, 0.0));
}

// ---------------------------------------------------------------------------------------
// Random scenes

/// Trigger spheres and boxes in the region, of sizes a particle crosses in a few steps.
fn triggers(rng: &mut Rng, n: usize) -> (Vec<Collider<Sphere>>, Vec<Collider<Cuboid>>) {
    let r = region();
    let mut spheres = Vec::new();
    let mut boxes = Vec::new();
    for i in 0..n {
        let c = point_in(rng, &r);
        if i % 2 == 0 {
            let radius = log_uniform(rng, 0.2, 1.2);
            spheres.push(Collider::new(
                Sphere::new(c, radius).unwrap(),
                Response::trigger(),
            ));
        } else {
            let h = Vec3::new(
                log_uniform(rng, 0.05, 1.0),
                log_uniform(rng, 0.05, 1.0),
                log_uniform(rng, 0.05, 1.0),
            );
            boxes.push(Collider::new(
                Cuboid::new(c, h).unwrap(),
                Response::trigger(),
            ));
        }
    }
    (spheres, boxes)
}

fn solids(seed: u64) -> MixedScene {
    MixedScene::random(
        &mut Rng::new(seed),
        &region(),
        Counts {
            spheres: 5,
            cuboids: 5,
            obbs: 4,
            planes: 3,
        },
    )
}

/// The solid events of `events` (a step with `shift` trigger objects before the solids):
/// the entries taken out, the objects shifted back and each particle's events numbered
/// again from 0.
fn without_entries(events: &[HitEvent], shift: u32) -> Vec<HitEvent> {
    let mut out: Vec<HitEvent> = Vec::new();
    for e in events.iter().filter(|e| e.fate != Fate::Passed) {
        let bounce = match out.last() {
            Some(l) if l.particle == e.particle => l.bounce + 1,
            _ => 0,
        };
        out.push(HitEvent {
            object: e.object - shift,
            bounce,
            ..*e
        });
    }
    out
}

/// One reference step of `scene` with events.
fn reference_step<S: Scene + ?Sized>(
    scene: &S,
    p: &mut [Vec3],
    v: &mut [Vec3],
    radius: f32,
) -> (StepStats, Vec<HitEvent>) {
    let mut events = All::default();
    let s = reference::step_with(
        scene,
        &(),
        &mut Particles::new(p, v).unwrap().with_radius(radius).unwrap(),
        DT,
        &Settings::default(),
        &(),
        &mut events,
    )
    .unwrap();
    (s, events.sorted())
}

#[test]
fn triggers_change_no_bits_and_no_hit() {
    let mixed = solids(31);
    let (ts, tc) = triggers(&mut Rng::new(32), 12);
    let shift = (ts.len() + tc.len()) as u32;
    let plain = mixed.scene();
    let last = (mixed.scene(), (&ts[..], &tc[..]));
    let first = ((&ts[..], &tc[..]), mixed.scene());
    for radius in [0.0, 0.05] {
        let (p0, v0) = random_particles(&mut Rng::new(33), 20_000, &region(), (0.5, 60.0));
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let (mut pl, mut vl) = (p0.clone(), v0.clone());
        let (mut pf, mut vf) = (p0, v0);
        let (mut entries, mut hits) = (0, 0);
        for step in 0..30 {
            let (s, e) = reference_step(&plain, &mut p, &mut v, radius);
            let (sl, el) = reference_step(&last, &mut pl, &mut vl, radius);
            let (sf, ef) = reference_step(&first, &mut pf, &mut vf, radius);
            let what = format!("radius {radius}, step {step}");
            assert_eq!(first_difference(&p, &v, &pl, &vl), None, "{what}, last");
            assert_eq!(first_difference(&p, &v, &pf, &vf), None, "{what}, first");
            assert_eq!(without_entries(&el, 0), e, "{what}, last");
            assert_eq!(without_entries(&ef, shift), e, "{what}, first");
            for (t, ev) in [(sl, &el), (sf, &ef)] {
                assert_eq!(
                    (t.hits, t.collisions, t.killed),
                    (s.hits, s.collisions, s.killed)
                );
                let passed = ev.iter().filter(|e| e.fate == Fate::Passed).count() as u64;
                assert_eq!(t.trigger_hits, passed, "{what}");
                assert_eq!(t.accounted(), t.particles);
            }
            assert_eq!(sl.trigger_hits, sf.trigger_hits, "{what}");
            entries += sl.trigger_hits;
            hits += s.hits;
        }
        println!(
            "radius {radius}: {entries} trigger entries, {hits} hits, the bits without triggers"
        );
        assert!(
            entries > 1000 && hits > 1000,
            "{entries} entries, {hits} hits"
        );
    }
}

#[test]
fn every_path_gives_the_reference_bits_and_events() {
    let mixed = solids(41);
    let (ts, tc) = triggers(&mut Rng::new(42), 12);
    let scene = (mixed.scene(), (&ts[..], &tc[..]));
    let (p0, v0) = random_particles(&mut Rng::new(43), 20_000, &region(), (0.5, 60.0));
    let settings = |strategy| Settings::conservative(4).unwrap().with_strategy(strategy);
    let storage = || HeapStorage::new(G::POSITION_CELLS, 1 << 16, 1 << 18);
    let (mut t_grid, mut t_direct, mut t_soa) = (storage(), storage(), storage());
    let mut grid_pipe =
        Pipeline::new(grid(), scene, settings(Strategy::Grid), t_grid.as_storage()).unwrap();
    let mut direct_pipe = Pipeline::new(
        grid(),
        scene,
        settings(Strategy::Direct),
        t_direct.as_storage(),
    )
    .unwrap();
    let mut soa_pipe =
        Pipeline::new(grid(), scene, settings(Strategy::Grid), t_soa.as_storage()).unwrap();
    let threads = [1usize, 2, 3, 8];
    let mut t_par: Vec<HeapStorage> = threads.iter().map(|_| storage()).collect();
    let mut par_pipes: Vec<_> = t_par
        .iter_mut()
        .map(|t| Pipeline::new(grid(), scene, settings(Strategy::Grid), t.as_storage()).unwrap())
        .collect();
    let pools: Vec<rayon::ThreadPool> = threads
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    let mut steppers: Vec<ParallelStepper> = threads
        .iter()
        .map(|_| ParallelStepper::with_chunk_size(1000))
        .collect();

    let (mut rp, mut rv) = (p0.clone(), v0.clone());
    let mut states: Vec<(Vec<Vec3>, Vec<Vec3>)> = vec![(p0.clone(), v0.clone()); 4 + threads.len()];
    let mut entries = 0;
    for step in 0..20 {
        let (r, re) = reference_step(&scene, &mut rp, &mut rv, 0.0);
        let mut results: Vec<(String, StepStats, Vec<HitEvent>)> = Vec::new();
        let mut run = |name: &str, k: usize, f: &mut Stepping<'_>| {
            let (p, v) = &mut states[k];
            let mut events = All::default();
            let s = f(p, v, &mut events);
            results.push((name.to_string(), s, events.sorted()));
        };
        run("direct::step_with", 0, &mut |p, v, e| {
            direct::step_with(
                &scene,
                &mut Particles::new(p, v).unwrap(),
                DT,
                &Settings::default(),
                &(),
                e,
            )
            .unwrap()
        });
        run("pipeline, grid", 1, &mut |p, v, e| {
            grid_pipe
                .step_with(&mut Particles::new(p, v).unwrap(), DT, &(), e)
                .unwrap()
        });
        run("pipeline, direct", 2, &mut |p, v, e| {
            direct_pipe
                .step_with(&mut Particles::new(p, v).unwrap(), DT, &(), e)
                .unwrap()
        });
        run("pipeline, separate arrays", 3, &mut |p, v, e| {
            let (mut x, mut y, mut z): (Vec<f32>, Vec<f32>, Vec<f32>) = (
                p.iter().map(|a| a.x).collect(),
                p.iter().map(|a| a.y).collect(),
                p.iter().map(|a| a.z).collect(),
            );
            let (mut vx, mut vy, mut vz): (Vec<f32>, Vec<f32>, Vec<f32>) = (
                v.iter().map(|a| a.x).collect(),
                v.iter().map(|a| a.y).collect(),
                v.iter().map(|a| a.z).collect(),
            );
            let s = soa_pipe
                .step_soa_with(
                    &mut SoaParticles::new(&mut x, &mut y, &mut z, &mut vx, &mut vy, &mut vz)
                        .unwrap(),
                    DT,
                    &(),
                    e,
                )
                .unwrap();
            for i in 0..p.len() {
                p[i] = Vec3::new(x[i], y[i], z[i]);
                v[i] = Vec3::new(vx[i], vy[i], vz[i]);
            }
            s
        });
        for (j, &n) in threads.iter().enumerate() {
            let (pipe, stepper, pool) = (&mut par_pipes[j], &mut steppers[j], &pools[j]);
            run(&format!("parallel, {n} threads"), 4 + j, &mut |p, v, e| {
                pool.install(|| {
                    stepper.step_with(pipe, &mut Particles::new(p, v).unwrap(), DT, &(), e)
                })
                .unwrap()
                .stats
            });
        }
        for (k, (name, s, e)) in results.iter().enumerate() {
            let (p, v) = &states[k];
            assert_eq!(
                first_difference(p, v, &rp, &rv),
                None,
                "{name}, step {step}"
            );
            assert_eq!(e, &re, "{name}, step {step}: events");
            assert_eq!(
                (s.trigger_hits, s.hits, s.collisions, s.killed, s.stuck),
                (r.trigger_hits, r.hits, r.collisions, r.killed, r.stuck),
                "{name}, step {step}"
            );
            assert_eq!(s.accounted(), s.particles, "{name}");
        }
        entries += r.trigger_hits;
    }
    println!("{entries} trigger entries in 20 steps, every path the reference's bits and events");
    assert!(entries > 1000, "{entries}");
}

#[test]
fn kinematic_triggers_agree_with_the_reference() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::new(0.0, -3.0, 0.0), Vec3::Y).unwrap(),
        Response::new(0.8, 0.1).unwrap(),
    )];
    let paddle = Kinematic::new(
        Cuboid::new(Vec3::ZERO, Vec3::new(0.1, 1.5, 1.5)).unwrap(),
        Response::new(1.0, 0.0).unwrap(),
        Vec3::new(-2.0, 0.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap();
    let gate = Kinematic::new(
        Cuboid::new(Vec3::ZERO, Vec3::new(0.5, 1.0, 1.0)).unwrap(),
        Response::trigger(),
        Vec3::new(1.0, 0.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap();
    let mut with = [paddle, gate];
    let mut without = [paddle];
    with[0]
        .set_velocity(Vec3::new(15.0, 0.0, 0.0), Vec3::ZERO)
        .unwrap();
    without[0]
        .set_velocity(Vec3::new(15.0, 0.0, 0.0), Vec3::ZERO)
        .unwrap();
    with[1]
        .set_velocity(Vec3::new(-8.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0))
        .unwrap();
    let (mut tables, mut kin) = (
        HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 16),
        vec![0.0; G::POSITION_CELLS],
    );
    let mut pipeline = Pipeline::with_kinematic(
        grid(),
        &ground,
        with,
        Settings::conservative(4).unwrap(),
        tables.as_storage(),
        &mut kin,
    )
    .unwrap();
    let (p0, v0) = random_particles(&mut Rng::new(51), 10_000, &region(), (0.5, 30.0));
    let (mut p, mut v) = (p0.clone(), v0.clone());
    let (mut rp, mut rv) = (p0.clone(), v0.clone());
    let (mut np, mut nv) = (p0, v0);
    let mut entries = 0;
    for step in 0..30 {
        let mut events = All::default();
        let s = pipeline
            .step_with(
                &mut Particles::new(&mut p, &mut v).unwrap(),
                DT,
                &(),
                &mut events,
            )
            .unwrap();
        let mut ref_events = All::default();
        let r = reference::step_with(
            &ground,
            pipeline.kinematic(),
            &mut Particles::new(&mut rp, &mut rv).unwrap(),
            DT,
            &Settings::default(),
            &(),
            &mut ref_events,
        )
        .unwrap();
        let mut plain_events = All::default();
        reference::step_with(
            &ground,
            &without,
            &mut Particles::new(&mut np, &mut nv).unwrap(),
            DT,
            &Settings::default(),
            &(),
            &mut plain_events,
        )
        .unwrap();
        let (e, re) = (events.sorted(), ref_events.sorted());
        assert_eq!(first_difference(&p, &v, &rp, &rv), None, "step {step}");
        assert_eq!(
            first_difference(&p, &v, &np, &nv),
            None,
            "step {step}, without the gate"
        );
        assert_eq!(e, re, "step {step}");
        assert_eq!(
            without_entries(&re, 0),
            plain_events.sorted(),
            "step {step}"
        );
        assert_eq!((s.trigger_hits, s.hits), (r.trigger_hits, r.hits));
        assert!(re
            .iter()
            .filter(|e| e.fate == Fate::Passed)
            .all(|e| e.object == 2));
        entries += s.trigger_hits;
        for k in 0..pipeline.kinematic().len() {
            pipeline.kinematic_mut()[k].advance(DT).unwrap();
        }
        without[0].advance(DT).unwrap();
    }
    println!("kinematic gate: {entries} entries in 30 steps");
    assert!(entries > 50, "{entries}");
}

// ---------------------------------------------------------------------------------------
// Forces onto colliders

/// Both sinks.
struct Tee<'a, A, B>(&'a mut A, &'a mut B);

impl<A: EventSink, B: EventSink> EventSink for Tee<'_, A, B> {
    fn hit(&mut self, e: HitEvent) {
        self.0.hit(e);
        self.1.hit(e);
    }
}

#[test]
fn an_elastic_bounce_gives_the_plane_two_m_v_n() {
    let ground = |response| {
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
            response,
        )]
    };
    let mass = 0.5;
    // Elastic: the particle's normal speed 10 turns to -10; the plane gets 2 m v_n = 10
    // downwards at (3, 0, 0), whose moment about (1, 0, 0) is (2, 0, 0) x (0, -10, 0).
    for (response, impulse) in [
        (Response::new(1.0, 0.0).unwrap(), Vec3::new(0.0, -10.0, 0.0)),
        (Response::kill(), Vec3::new(0.0, -5.0, 0.0)),
        (Response::stick(), Vec3::new(0.0, -5.0, 0.0)),
        (Response::new(0.5, 0.0).unwrap(), Vec3::new(0.0, -7.5, 0.0)),
    ] {
        let scene = ground(response);
        let (mut p, mut v) = ([Vec3::new(3.0, 1.0, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
        let mut slots = [ColliderImpulse::about(Vec3::new(1.0, 0.0, 0.0))];
        let mut sink = ImpulseSink::new(&mut slots).with_mass(mass);
        reference::step_with(
            &scene,
            &(),
            &mut Particles::new(&mut p, &mut v).unwrap(),
            0.2,
            &Settings::default(),
            &(),
            &mut sink,
        )
        .unwrap();
        assert_eq!(sink.unmatched(), 0);
        assert_eq!(slots[0].hits(), 1);
        assert_eq!(slots[0].impulse(), impulse, "{response:?}");
        assert_eq!(
            slots[0].moment(),
            Vec3::new(2.0, 0.0, 0.0).cross(impulse),
            "{response:?}"
        );
    }
    // A trigger takes nothing, and an object beyond the slots is counted, not summed.
    let zone = ground(Response::trigger());
    let (mut p, mut v) = ([Vec3::new(3.0, 1.0, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
    let mut slots = [ColliderImpulse::default()];
    let mut sink = ImpulseSink::new(&mut slots);
    reference::step_with(
        &zone,
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.2,
        &Settings::default(),
        &(),
        &mut sink,
    )
    .unwrap();
    assert_eq!(slots[0], ColliderImpulse::default());
    let mut sink = ImpulseSink::new(&mut []);
    let (mut p, mut v) = ([Vec3::new(3.0, 1.0, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
    reference::step_with(
        &ground(Response::default()),
        &(),
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.2,
        &Settings::default(),
        &(),
        &mut sink,
    )
    .unwrap();
    assert_eq!(sink.unmatched(), 1);
}

#[test]
fn a_particle_stuck_on_a_moving_paddle_gives_it_its_relative_momentum() {
    let mut paddle = [Kinematic::new(
        Cuboid::new(Vec3::ZERO, Vec3::new(0.5, 0.5, 0.5)).unwrap(),
        Response::stick(),
        Vec3::new(2.0, 0.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap()];
    paddle[0]
        .set_velocity(Vec3::new(-4.0, 0.0, 0.0), Vec3::ZERO)
        .unwrap();
    // The particle at 8 units/s meets the face x = 1.5 - 4 t at t = 0.125 s (x = 1).
    let (mut p, mut v) = ([Vec3::ZERO], [Vec3::new(8.0, 0.0, 0.0)]);
    let mut slots = [ColliderImpulse::about(Vec3::new(2.0, 0.0, 0.0))];
    let mut sink = ImpulseSink::new(&mut slots);
    let s = reference::step_with(
        &[] as &[Collider<Sphere>],
        &paddle,
        &mut Particles::new(&mut p, &mut v).unwrap(),
        0.25,
        &Settings::default(),
        &(),
        &mut sink,
    )
    .unwrap();
    assert_eq!((s.hits, s.stuck), (1, 1));
    assert_eq!(v[0], Vec3::new(-4.0, 0.0, 0.0));
    assert_eq!(slots[0].impulse(), Vec3::new(12.0, 0.0, 0.0));
    // Along the line through the reference point: no moment.
    assert_eq!(slots[0].moment(), Vec3::ZERO);
}

/// An `f64` sum over `events` in the given order: per object, the impulse and the moment
/// about `points[object]`.
fn direct_sums(events: &[HitEvent], points: &[Vec3], mass: f64) -> Vec<([f64; 3], [f64; 3])> {
    let mut out = vec![([0.0; 3], [0.0; 3]); points.len()];
    for e in events.iter().filter(|e| e.fate != Fate::Passed) {
        let b = e.velocity_before.as_dvec3();
        let a = e.velocity_after.as_dvec3();
        let j = (b - a) * mass;
        let m = (e.point.as_dvec3() - points[e.object as usize].as_dvec3()).cross(j);
        let o = &mut out[e.object as usize];
        for k in 0..3 {
            o.0[k] += j[k];
            o.1[k] += m[k];
        }
    }
    out
}

#[test]
fn impulses_are_the_same_bits_on_every_path_and_thread_count() {
    let mixed = solids(61);
    let (ts, tc) = triggers(&mut Rng::new(62), 8);
    let scene = (mixed.scene(), (&ts[..], &tc[..]));
    let objects = scene.len();
    let mut rng = Rng::new(64);
    let points: Vec<Vec3> = (0..objects)
        .map(|_| point_in(&mut rng, &region()))
        .collect();
    let fresh =
        || -> Vec<ColliderImpulse> { points.iter().map(|&c| ColliderImpulse::about(c)).collect() };
    let mass = 0.003f32;
    let (p0, v0) = random_particles(&mut Rng::new(63), 20_000, &region(), (0.5, 60.0));
    let settings = |strategy| Settings::conservative(4).unwrap().with_strategy(strategy);
    let storage = || HeapStorage::new(G::POSITION_CELLS, 1 << 16, 1 << 18);
    let (mut hits, mut max_quanta) = (0u64, 0.0f64);
    for step_count in [1usize, 5] {
        // The reference, with its events.
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let mut reference_slots = fresh();
        let mut all = All::default();
        for _ in 0..step_count {
            let mut sink = ImpulseSink::new(&mut reference_slots).with_mass(mass);
            reference::step_with(
                &scene,
                &(),
                &mut Particles::new(&mut p, &mut v).unwrap(),
                DT,
                &Settings::default(),
                &(),
                &mut Tee(&mut sink, &mut all),
            )
            .unwrap();
        }
        let events = all.sorted();
        hits += events.iter().filter(|e| e.fate != Fate::Passed).count() as u64;
        // Against an f64 sum over the sorted events: off by at most the quantum 2^-40 per
        // event (each term is truncated) and the f64 sum's own rounding.
        let quantum = (-40f64).exp2();
        for (k, (j, m)) in direct_sums(&events, &points, f64::from(mass))
            .iter()
            .enumerate()
        {
            let (sj, sm) = (
                reference_slots[k].impulse_f64(),
                reference_slots[k].moment_f64(),
            );
            let n = reference_slots[k].hits() as f64;
            for c in 0..3 {
                for (got, want) in [(sj[c], j[c]), (sm[c], m[c])] {
                    let off = (got - want).abs();
                    assert!(
                        off <= (n + 1.0) * quantum + 1e-12 * want.abs(),
                        "object {k}: {got} against {want}, {n} hits"
                    );
                    max_quanta = max_quanta.max(off / quantum / n.max(1.0));
                }
            }
        }
        assert!(reference_slots.iter().filter(|s| s.hits() > 0).count() > objects / 2);
        // The pipeline, grid and direct.
        for strategy in [Strategy::Grid, Strategy::Direct] {
            let mut t = storage();
            let mut pipe =
                Pipeline::new(grid(), scene, settings(strategy), t.as_storage()).unwrap();
            let (mut p, mut v) = (p0.clone(), v0.clone());
            let mut slots = fresh();
            for _ in 0..step_count {
                let mut sink = ImpulseSink::new(&mut slots).with_mass(mass);
                pipe.step_with(
                    &mut Particles::new(&mut p, &mut v).unwrap(),
                    DT,
                    &(),
                    &mut sink,
                )
                .unwrap();
            }
            assert_eq!(slots, reference_slots, "{strategy:?}, {step_count} steps");
        }
        // The parallel stepper.
        for threads in [1, 2, 3, 8] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut t = storage();
            let mut pipe =
                Pipeline::new(grid(), scene, settings(Strategy::Grid), t.as_storage()).unwrap();
            let mut stepper = ParallelStepper::with_chunk_size(700);
            let (mut p, mut v) = (p0.clone(), v0.clone());
            let mut slots = fresh();
            for _ in 0..step_count {
                let mut sink = ImpulseSink::new(&mut slots).with_mass(mass);
                pool.install(|| {
                    stepper.step_with(
                        &mut pipe,
                        &mut Particles::new(&mut p, &mut v).unwrap(),
                        DT,
                        &(),
                        &mut sink,
                    )
                })
                .unwrap();
            }
            assert_eq!(
                slots, reference_slots,
                "{threads} threads, {step_count} steps"
            );
        }
        // A step without the sink: the same bits as with it.
        let (mut q, mut w) = (p0.clone(), v0.clone());
        for _ in 0..step_count {
            reference::step_with(
                &scene,
                &(),
                &mut Particles::new(&mut q, &mut w).unwrap(),
                DT,
                &Settings::default(),
                &(),
                &mut NoEvents,
            )
            .unwrap();
        }
        assert_eq!(first_difference(&p, &v, &q, &w), None);
    }
    println!(
        "impulses of {hits} hits on {objects} objects: the same bits on every path and 1/2/3/8 \
         threads; off the f64 sum of the sorted events by at most {max_quanta:.2} quanta (2^-40) per hit"
    );
}
