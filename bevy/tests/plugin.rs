//! The plugin's step equals the core's, bit for bit, events and counters included: two
//! buffers (points, and particles with radii) under gravity over a ground, spheres and a
//! moving kinematic box, through the plugin's system in `FixedUpdate`; and the task-pool
//! stepper alone with several chunk sizes and thread counts.

use std::time::Duration;

use bevy_app::{App, FixedUpdate, TaskPoolPlugin};
use bevy_ecs::prelude::*;
use bevy_tasks::{TaskPool, TaskPoolBuilder};
use bevy_time::Time;
use glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Cuboid, HalfSpace, Sphere};
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, EventSink, Gravity, HitEvent, Kinematic,
    PaperGrid, Particles, Response, Settings, StepStats,
};
use pentagrid_bevy::{
    advance_kinematic, BufferRadius, ParticleBuffer, ParticleHit, PentagridPlugin, PentagridScene,
    PentagridSettings, PentagridStats, TaskPoolStepper,
};

const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);
const DT: f32 = 0.02;
const FRAMES: usize = 12;

fn scene(settings: Settings) -> PentagridScene {
    let mut colliders = vec![Collider::new(
        AnyShape::HalfSpace(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap()),
        Response::new(0.5, 0.2).unwrap(),
    )];
    for i in 0..3 {
        let c = Vec3::new(-4.0 + 4.0 * i as f32, 2.5, 1.0 - i as f32);
        colliders.push(Collider::new(
            AnyShape::Sphere(Sphere::new(c, 1.2).unwrap()),
            Response::new(0.8, 0.0).unwrap(),
        ));
    }
    let mut paddle = Kinematic::new(
        AnyShape::Cuboid(Cuboid::new(Vec3::ZERO, Vec3::new(0.3, 1.0, 2.0)).unwrap()),
        Response::new(1.0, 0.0).unwrap(),
        Vec3::new(-6.0, 1.0, 0.0),
        Quat::IDENTITY,
    )
    .unwrap();
    paddle
        .set_velocity(Vec3::new(12.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0))
        .unwrap();
    let grid = PaperGrid::new(
        Aabb::new(Vec3::new(-8.0, -1.0, -8.0), Vec3::new(8.0, 11.0, 8.0)),
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Precise,
    )
    .unwrap();
    PentagridScene::new(grid, colliders, vec![paddle], settings).unwrap()
}

fn settings() -> Settings {
    Settings::default().with_max_radius(0.1).unwrap()
}

/// `n` particles from a fixed LCG, moving every way, some at rest.
fn particles(n: usize, seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n)
        .map(|i| {
            let p = Vec3::new(next() * 14.0 - 7.0, 0.2 + next() * 8.0, next() * 14.0 - 7.0);
            let v = if i % 17 == 0 {
                Vec3::ZERO
            } else {
                Vec3::new(
                    next() * 20.0 - 10.0,
                    next() * 20.0 - 10.0,
                    next() * 20.0 - 10.0,
                )
            };
            (p, v)
        })
        .unzip()
}

fn radii(n: usize) -> Vec<f32> {
    (0..n).map(|i| 0.01 * (i % 10) as f32).collect()
}

struct Collect(Vec<HitEvent>);

impl EventSink for Collect {
    fn hit(&mut self, event: HitEvent) {
        self.0.push(event);
    }
}

#[derive(Resource, Default)]
struct Hits(Vec<ParticleHit>);

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

#[test]
fn plugin_step_is_the_cores_step() {
    let n_points = 9_000;
    let n_round = 5_000;
    let (p_pos, p_vel) = particles(n_points, 1);
    let (r_pos, r_vel) = particles(n_round, 2);
    let r = radii(n_round);

    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        PentagridPlugin::new(scene(settings())).with_settings(PentagridSettings {
            gravity: Some(GRAVITY),
            chunk: 1000,
        }),
    ));
    let mut time = Time::<()>::default();
    time.advance_by(Duration::from_secs_f32(DT));
    let dt = time.delta_secs();
    app.insert_resource(time)
        .init_resource::<Hits>()
        .add_systems(
            FixedUpdate,
            (|mut reader: MessageReader<ParticleHit>, mut hits: ResMut<Hits>| {
                hits.0.extend(reader.read().copied());
            })
            .after(pentagrid_bevy::PentagridStep),
        );
    app.finish();
    app.cleanup();
    let points = app
        .world_mut()
        .spawn(ParticleBuffer::new(p_pos.clone(), p_vel.clone()))
        .id();
    let round = app
        .world_mut()
        .spawn(
            ParticleBuffer::new(r_pos.clone(), r_vel.clone())
                .with_radius(BufferRadius::Each(r.clone())),
        )
        .id();

    // The core alone: the buffers in entity order, then the kinematic objects advanced.
    let mut core = scene(settings());
    let (mut cp, mut cv) = (p_pos, p_vel);
    let (mut rp, mut rv) = (r_pos, r_vel);
    let mut expected = Vec::new();
    let mut expected_stats = Vec::new();
    let mut collisions = 0;
    for _ in 0..FRAMES {
        let mut tick = StepStats::default();
        let mut buffers = [
            (points, &mut cp, &mut cv, None),
            (round, &mut rp, &mut rv, Some(&r)),
        ];
        // The plugin steps the buffers in entity order.
        buffers.sort_by_key(|b| b.0);
        for (entity, pos, vel, radii) in buffers {
            let mut parts = Particles::new(pos, vel).unwrap();
            if let Some(r) = radii {
                parts = parts.with_radii(r).unwrap();
            }
            let mut sink = Collect(Vec::new());
            let s = core
                .pipeline_mut()
                .step_with(&mut parts, dt, &Gravity(GRAVITY), &mut sink)
                .unwrap();
            tick.merge(&s);
            sink.0.sort_unstable_by_key(HitEvent::key);
            expected.extend(sink.0.into_iter().map(|hit| ParticleHit {
                buffer: entity,
                hit,
            }));
        }
        collisions += tick.collisions;
        expected_stats.push(tick);
        advance_kinematic(core.kinematic_mut(), dt);
    }

    for (frame, want) in expected_stats.iter().enumerate() {
        app.world_mut().run_schedule(FixedUpdate);
        let stats = app.world().resource::<PentagridStats>();
        assert_eq!(stats.last, *want, "counters, frame {frame}");
    }
    let world = app.world();
    let stats = world.resource::<PentagridStats>();
    assert_eq!(stats.frames, FRAMES as u64);
    assert_eq!(stats.errors, 0);
    assert_eq!(stats.particles, (FRAMES * (n_points + n_round)) as u64);
    let a = world.get::<ParticleBuffer>(points).unwrap();
    let b = world.get::<ParticleBuffer>(round).unwrap();
    assert_eq!(bits(&a.position), bits(&cp));
    assert_eq!(bits(&a.velocity), bits(&cv));
    assert_eq!(bits(&b.position), bits(&rp));
    assert_eq!(bits(&b.velocity), bits(&rv));
    let hits = &world.resource::<Hits>().0;
    assert!(collisions > 100, "too few hits to test: {collisions}");
    assert_eq!(stats.events, expected.len() as u64);
    assert!(
        *hits == expected,
        "hit messages differ from the core's events"
    );
    assert!(
        hits.iter().any(|h| h.hit.object as usize >= 4),
        "no hit on the kinematic box"
    );
}

#[test]
fn task_pool_stepper_is_the_cores_step_on_any_pool() {
    let n = 20_000;
    let (pos0, vel0) = particles(n, 3);
    let mut core = scene(settings());
    let (mut cp, mut cv) = (pos0.clone(), vel0.clone());
    let mut expected = Vec::new();
    let mut expected_stats = Vec::new();
    for _ in 0..6 {
        let mut sink = Collect(Vec::new());
        let mut parts = Particles::new(&mut cp, &mut cv).unwrap();
        expected_stats.push(
            core.pipeline_mut()
                .step_with(&mut parts, DT, &Gravity(GRAVITY), &mut sink)
                .unwrap(),
        );
        sink.0.sort_unstable_by_key(HitEvent::key);
        expected.push(sink.0);
        advance_kinematic(core.kinematic_mut(), DT);
    }
    for (threads, chunk) in [(1, 20_000), (2, 777), (3, 4096), (8, 64)] {
        let pool: TaskPool = TaskPoolBuilder::new().num_threads(threads).build();
        let mut stepper = TaskPoolStepper::new(chunk);
        let mut s = scene(settings());
        let (mut p, mut v) = (pos0.clone(), vel0.clone());
        for (frame, (want, want_stats)) in expected.iter().zip(&expected_stats).enumerate() {
            let mut events = Vec::new();
            let mut parts = Particles::new(&mut p, &mut v).unwrap();
            let stats = stepper
                .step(
                    &pool,
                    s.pipeline_mut(),
                    &mut parts,
                    DT,
                    &Gravity(GRAVITY),
                    &mut events,
                )
                .unwrap();
            assert_eq!(
                &stats, want_stats,
                "{threads} threads, chunk {chunk}, frame {frame}"
            );
            assert!(
                events == *want,
                "events: {threads} threads, chunk {chunk}, frame {frame}"
            );
            advance_kinematic(s.kinematic_mut(), DT);
        }
        assert_eq!(bits(&p), bits(&cp), "{threads} threads, chunk {chunk}");
        assert_eq!(bits(&v), bits(&cv), "{threads} threads, chunk {chunk}");
    }
}

/// Particles passed as `[f32; 3]` slices (`Particles::from_arrays`, how a caller on another
/// glam passes them without a copy) step to the same bits as `Vec3` slices.
#[test]
fn array_particles_step_like_vec3_particles() {
    let n = 5_000;
    let (pos, vel) = particles(n, 4);
    let mut pa: Vec<[f32; 3]> = pos.iter().map(|p| p.to_array()).collect();
    let mut va: Vec<[f32; 3]> = vel.iter().map(|v| v.to_array()).collect();
    let (mut pv, mut vv) = (pos, vel);
    let mut a = scene(settings());
    let mut b = scene(settings());
    for _ in 0..5 {
        let sa = a
            .pipeline_mut()
            .step(&mut Particles::from_arrays(&mut pa, &mut va).unwrap(), DT)
            .unwrap();
        let sb = b
            .pipeline_mut()
            .step(&mut Particles::new(&mut pv, &mut vv).unwrap(), DT)
            .unwrap();
        assert_eq!(sa, sb);
        advance_kinematic(a.kinematic_mut(), DT);
        advance_kinematic(b.kinematic_mut(), DT);
    }
    let back: Vec<Vec3> = pa.iter().map(|&p| Vec3::from_array(p)).collect();
    assert_eq!(bits(&back), bits(&pv));
    let back: Vec<Vec3> = va.iter().map(|&v| Vec3::from_array(v)).collect();
    assert_eq!(bits(&back), bits(&vv));
    assert!(Particles::from_arrays(&mut pa, &mut va[..1]).is_err());
}
