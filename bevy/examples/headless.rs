//! A headless Bevy app (the plugins of Bevy's `MinimalPlugins`) stepping 200,000 particles
//! over a ground, a field of spheres and a kinematic paddle for 120 fixed ticks, then the
//! core alone on the same particles for the same ticks; asserts that both end bit-identical
//! (particles and hit events) and prints
//!
//! ```text
//! summary: frames=N particles=N events=N ms_per_frame=X.XX core_ms_per_frame=X.XX
//! ```
//!
//! `ms_per_frame` is a fixed tick inside Bevy's schedule (the plugin's system, its messages,
//! the schedule itself); `core_ms_per_frame` is [`Pipeline::step_with`] single-threaded on the
//! same particles: their difference is the integration's cost, less what the task pool's
//! threads win.
//!
//! Run: `cargo run --release -p pentagrid-bevy --example headless [PARTICLES] [FRAMES]`.

use std::time::{Duration, Instant};

use bevy_app::{App, ScheduleRunnerPlugin, TaskPoolPlugin};
use bevy_ecs::prelude::*;
use bevy_time::{Fixed, Time, TimePlugin, TimeUpdateStrategy};
use pentagrid::glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Cuboid, HalfSpace, Sphere};
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, Gravity, HitEvent, Kinematic, PaperGrid, Response,
    Settings,
};
use pentagrid_bevy::{
    advance_kinematic, ParticleBuffer, ParticleHit, PentagridPlugin, PentagridScene,
    PentagridSettings, PentagridStats,
};

/// Fixed ticks per second.
const HZ: f64 = 60.0;
const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);

fn scene() -> Result<PentagridScene, Box<dyn std::error::Error>> {
    let mut colliders = vec![Collider::new(
        AnyShape::HalfSpace(HalfSpace::new(Vec3::ZERO, Vec3::Y)?),
        Response::new(0.5, 0.1)?,
    )];
    for i in 0..4 {
        for j in 0..4 {
            let c = Vec3::new(
                -6.0 + 4.0 * i as f32,
                2.0 + (i + j) as f32 * 0.5,
                -6.0 + 4.0 * j as f32,
            );
            colliders.push(Collider::new(
                AnyShape::Sphere(Sphere::new(c, 1.0)?),
                Response::new(0.7, 0.0)?,
            ));
        }
    }
    let mut paddle = Kinematic::new(
        AnyShape::Cuboid(Cuboid::new(Vec3::ZERO, Vec3::new(0.25, 1.0, 3.0))?),
        Response::new(1.0, 0.0)?,
        Vec3::new(-7.0, 1.5, 0.0),
        Quat::IDENTITY,
    )?;
    paddle.set_velocity(Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0))?;
    let grid = PaperGrid::new(
        Aabb::new(Vec3::new(-10.0, -1.0, -10.0), Vec3::new(10.0, 15.0, 10.0)),
        DirectionWindow::full(Vec3::Y)?,
        Conversion::Precise,
    )?;
    Ok(PentagridScene::new(
        grid,
        colliders,
        vec![paddle],
        Settings::default(),
    )?)
}

/// `n` particles in a block above the spheres, moving every way (a fixed LCG).
fn particles(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    for _ in 0..n {
        pos.push(Vec3::new(
            next() * 18.0 - 9.0,
            1.0 + next() * 12.0,
            next() * 18.0 - 9.0,
        ));
        vel.push(Vec3::new(
            next() * 8.0 - 4.0,
            next() * 8.0 - 4.0,
            next() * 8.0 - 4.0,
        ));
    }
    (pos, vel)
}

/// Counts the hit messages, keeps them for the comparison.
#[derive(Resource, Default)]
struct Hits(Vec<HitEvent>);

fn collect_hits(mut reader: MessageReader<ParticleHit>, mut hits: ResMut<Hits>) {
    hits.0.extend(reader.read().map(|h| h.hit));
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(200_000), |a| a.parse())?;
    let frames: u64 = args.next().map_or(Ok(120), |a| a.parse())?;
    let (pos0, vel0) = particles(n);
    let timestep = Duration::from_secs_f64(1.0 / HZ);

    // The plugins of `MinimalPlugins` (its frame counter aside), the clock advanced by
    // exactly one fixed timestep per update.
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        TimePlugin,
        ScheduleRunnerPlugin::default(),
        PentagridPlugin::new(scene()?).with_settings(PentagridSettings {
            gravity: Some(GRAVITY),
            ..PentagridSettings::default()
        }),
    ))
    .insert_resource(Time::<Fixed>::from_duration(timestep))
    .insert_resource(TimeUpdateStrategy::ManualDuration(timestep))
    .init_resource::<Hits>()
    .add_systems(bevy_app::FixedPostUpdate, collect_hits);
    app.finish();
    app.cleanup();
    let buffer = app
        .world_mut()
        .spawn(ParticleBuffer::new(pos0.clone(), vel0.clone()))
        .id();

    // Warm-up updates until the first fixed tick, outside the timing.
    while app.world().resource::<PentagridStats>().frames == 0 {
        app.update();
    }
    let dt = app.world().resource::<Time<Fixed>>().delta_secs();
    let t = Instant::now();
    while app.world().resource::<PentagridStats>().frames < frames {
        app.update();
    }
    let bevy_ms = t.elapsed().as_secs_f64() * 1.0e3;
    let stats = *app.world().resource::<PentagridStats>();
    // The first tick ran before the timing started.
    let timed = stats.frames - 1;

    // The core alone, single-threaded, on the same particles and the same ticks.
    let mut core = scene()?;
    let (mut pos, mut vel) = (pos0, vel0);
    let mut events = Vec::new();
    let mut core_ms = 0.0;
    for frame in 0..stats.frames {
        let t = Instant::now();
        let first = events.len();
        let mut parts = pentagrid::Particles::new(&mut pos, &mut vel)?;
        core.pipeline_mut()
            .step_with(&mut parts, dt, &Gravity(GRAVITY), &mut Sink(&mut events))?;
        advance_kinematic(core.kinematic_mut(), dt);
        if frame > 0 {
            core_ms += t.elapsed().as_secs_f64() * 1.0e3;
        }
        // The messages' order: per tick, by particle and bounce.
        events[first..].sort_unstable_by_key(HitEvent::key);
    }

    let world = app.world();
    let out = world
        .get::<ParticleBuffer>(buffer)
        .ok_or("buffer entity gone")?;
    let hits = &world.resource::<Hits>().0;
    assert!(
        bits(&out.position) == bits(&pos) && bits(&out.velocity) == bits(&vel),
        "the plugin's particles differ from the core's"
    );
    assert_eq!(
        hits.len() as u64,
        stats.events,
        "messages read versus written"
    );
    assert!(
        *hits == events,
        "the plugin's hit messages differ from the core's events"
    );
    assert_eq!(stats.errors, 0, "a buffer's step failed");
    println!(
        "compute task pool: {} threads; bits and {} hit messages equal the core's",
        bevy_tasks::ComputeTaskPool::get().thread_num(),
        hits.len()
    );
    println!(
        "summary: frames={} particles={} events={} ms_per_frame={:.2} core_ms_per_frame={:.2}",
        stats.frames,
        n,
        stats.events,
        bevy_ms / timed.max(1) as f64,
        core_ms / timed.max(1) as f64,
    );
    Ok(())
}

struct Sink<'a>(&'a mut Vec<HitEvent>);

impl pentagrid::EventSink for Sink<'_> {
    fn hit(&mut self, event: HitEvent) {
        self.0.push(event);
    }
}

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}
