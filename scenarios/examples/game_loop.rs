//! A fixed-timestep game loop: sparks from a grinder hit a bumpy triangle-mesh ramp, the
//! ground, and a paddle that swings back and forth through the spray. Sparks have a
//! lifetime, lose some of it on every contact, die on the paddle's hot face above a kill
//! speed, and are recycled by the loop when dead or expired. Hit events are counted per
//! object and printed once per simulated second.
//!
//! `cargo run --release -p pentagrid-scenarios --example game_loop [-- SECONDS]`
//!
//! The last line is `summary: steps=N particles=N events=N escaped=N` — steps run, particle
//! slots, hit events reported, and sparks that left the grid bounds (recycled).

use glam::{Quat, Vec3};
use pentagrid::events::{EventBuffer, HitEvent};
use pentagrid::shape::{BvhNode, Cuboid, HalfSpace, MeshMode, TriMesh};
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, Fate, FixedStorage, Grid, Kinematic, Particles,
    Pipeline, Response, Settings,
};
use pentagrid_scenarios::scenario::Rng;

/// Simulation rate.
const HZ: u32 = 60;
/// Particle slots.
const SLOTS: usize = 50_000;
/// Sparks emitted per step (while slots are free).
const EMIT: usize = 1_500;
/// Ramp resolution: `2 * RAMP * RAMP` triangles (80 x 80 -> 12,800).
const RAMP: usize = 80;
const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);

fn main() {
    let seconds: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let dt = 1.0 / HZ as f32;

    // A bumpy ramp from (-4, 0.3, -2) to (0, 1.5, 2), as a two-sided mesh.
    let mut vertices = Vec::with_capacity((RAMP + 1) * (RAMP + 1));
    for j in 0..=RAMP {
        for i in 0..=RAMP {
            let (u, w) = (i as f32 / RAMP as f32, j as f32 / RAMP as f32);
            let bump = 0.05 * (u * 31.0).sin() * (w * 23.0).cos();
            vertices.push(Vec3::new(
                -4.0 + 4.0 * u,
                1.5 - 1.2 * u + bump,
                -2.0 + 4.0 * w,
            ));
        }
    }
    let mut indices = Vec::with_capacity(2 * RAMP * RAMP);
    for j in 0..RAMP {
        for i in 0..RAMP {
            let a = (j * (RAMP + 1) + i) as u32;
            let (b, c, d) = (a + 1, a + RAMP as u32 + 1, a + RAMP as u32 + 2);
            indices.push([a, b, d]);
            indices.push([a, d, c]);
        }
    }
    let mut nodes = vec![BvhNode::EMPTY; TriMesh::nodes_needed(indices.len())];
    let ramp = TriMesh::new(&vertices, &indices, &mut nodes, MeshMode::TwoSided).unwrap();

    let bouncy = Response::new(0.4, 0.2)
        .unwrap()
        .with_lifetime_loss(0.3)
        .unwrap();
    let scene = (
        [Collider::new(ramp, bouncy)],
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
            Response::new(0.2, 0.6)
                .unwrap()
                .with_dampen(0.3)
                .unwrap()
                .with_lifetime_loss(0.5)
                .unwrap(),
        )],
    );
    let names = ["ramp", "ground", "paddle"];

    // The paddle: a plate that swings along z through the spray above the ramp's foot.
    let plate = Cuboid::new(Vec3::ZERO, Vec3::new(0.6, 0.6, 0.05)).unwrap();
    let hot = Response::new(0.6, 0.0)
        .unwrap()
        .with_kill_speeds(0.0, 14.0)
        .unwrap();
    let paddle_at = |t: f32| Vec3::new(0.8, 1.2, 1.8 * (t * 2.0).sin());
    let paddle_speed = |t: f32| Vec3::new(0.0, 0.0, 3.6 * (t * 2.0).cos());
    let mut movers = [Kinematic::new(plate, hot, paddle_at(0.0), Quat::IDENTITY).unwrap()];

    let bounds = Aabb::new(Vec3::new(-5.0, -0.5, -4.0), Vec3::new(5.0, 5.0, 4.0));
    let grid = Grid::<32, 16, 32, 32, 16>::new(
        bounds,
        DirectionWindow::full(Vec3::NEG_Y).unwrap(),
        Conversion::Fast,
    )
    .unwrap();
    let mut storage = Box::new(FixedStorage::<{ 32 * 16 * 32 }, 32_768, 262_144>::new());
    let mut table = vec![0.0_f32; 32 * 16 * 32];
    let mut pipeline = Pipeline::with_kinematic(
        grid,
        &scene,
        &mut movers,
        Settings::default(),
        storage.as_storage(),
        &mut table,
    )
    .unwrap();

    // Particle slots; a dead slot has life <= 0 and is parked below the ground at rest.
    let parked = Vec3::new(0.0, -0.25, 0.0);
    let mut pos = vec![parked; SLOTS];
    let mut vel = vec![Vec3::ZERO; SLOTS];
    let mut life = vec![0.0_f32; SLOTS];
    let mut rng = Rng::new(2026);
    let mut slots = vec![HitEvent::default(); 65_536];

    let (mut steps, mut events_total, mut escaped, mut dropped) = (0u64, 0u64, 0u64, 0u64);
    let mut per_object = [0u64; 3];
    let mut killed = [0u64; 3];
    let mut second = [0u64; 3];
    println!(
        "{:>4} {:>7} {:>8} {:>8} {:>8} {:>7} {:>8}",
        "sec", "alive", "ramp", "ground", "paddle", "killed", "escaped"
    );
    for frame in 0..seconds * HZ {
        let t = frame as f32 * dt;
        // Emit into dead slots: a cone of sparks from a grinder at (-3, 3, 0).
        let mut emitted = 0;
        for i in 0..SLOTS {
            if emitted == EMIT {
                break;
            }
            if life[i] <= 0.0 {
                let dir = Vec3::new(
                    1.0 + rng.range(-0.3, 0.3),
                    rng.range(-0.6, 0.2),
                    rng.range(-0.5, 0.5),
                )
                .normalize();
                pos[i] = Vec3::new(-3.0, 3.0, 0.0);
                vel[i] = dir * rng.range(6.0, 16.0);
                life[i] = rng.range(1.5, 3.0);
                emitted += 1;
            }
        }
        // Gravity and ageing (the caller's part of the integration).
        for i in 0..SLOTS {
            if life[i] > 0.0 {
                vel[i] += GRAVITY * dt;
                life[i] -= dt;
            }
        }
        // Move the paddle: pose at the start of this step, its velocity during it.
        let k = &mut pipeline.kinematic_mut()[0];
        k.set_pose(paddle_at(t), Quat::IDENTITY).unwrap();
        k.set_velocity(paddle_speed(t), Vec3::ZERO).unwrap();

        let mut events = EventBuffer::new(&mut slots);
        let mut particles = Particles::new(&mut pos, &mut vel)
            .unwrap()
            .with_life(&mut life)
            .unwrap();
        let stats = pipeline
            .step_with(&mut particles, dt, &(), &mut events)
            .unwrap();
        assert_eq!(stats.accounted(), SLOTS as u64, "every particle is counted");
        dropped += events.dropped();
        for e in events.sorted() {
            let o = (e.object as usize).min(2);
            per_object[o] += 1;
            second[o] += 1;
            killed[o] += u64::from(e.fate == Fate::Killed);
        }
        events_total += events.len() as u64 + events.dropped();
        steps += 1;

        // Recycle: escaped sparks and dead ones are parked.
        for i in 0..SLOTS {
            if life[i] > 0.0 && !bounds.contains(pos[i]) {
                escaped += 1;
                life[i] = 0.0;
            }
            if life[i] <= 0.0 {
                pos[i] = parked;
                vel[i] = Vec3::ZERO;
            }
        }
        if (frame + 1) % HZ == 0 {
            let alive = life.iter().filter(|l| **l > 0.0).count();
            println!(
                "{:>4} {:>7} {:>8} {:>8} {:>8} {:>7} {:>8}",
                (frame + 1) / HZ,
                alive,
                second[0],
                second[1],
                second[2],
                killed.iter().sum::<u64>(),
                escaped
            );
            second = [0; 3];
        }
    }
    println!(
        "events per object: {}",
        names
            .iter()
            .zip(per_object)
            .map(|(n, c)| format!("{n} {c}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "killed by object: {}; events beyond the buffer: {dropped}",
        names
            .iter()
            .zip(killed)
            .map(|(n, c)| format!("{n} {c}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("summary: steps={steps} particles={SLOTS} events={events_total} escaped={escaped}");
}
