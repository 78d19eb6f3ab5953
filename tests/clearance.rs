//! Free balls (`Particles::with_clearance`, `pentagrid::clearance`): a particle's room,
//! carried from step to step.
//!
//! - **the bits are the same**: the running game (recycling, gravity, 60 frames) with balls
//!   and without: every frame the same positions and velocities, the same collisions and
//!   hits, every particle accounted for, and most far particles cleared by their ball;
//! - **whatever the caller does to the particles**: particles reversed in memory (the balls
//!   left where they were) and a thousand teleported next to the objects between two steps:
//!   still the bits of the twin without balls;
//! - **another scene forgets the balls**: balls built by one pipeline, handed to a pipeline
//!   whose sphere sits where they were free, are dropped (the key differs) and the step has
//!   the bits of the same step without balls; the stale balls would have cleared particles
//!   that hit the sphere (the test would catch a key that kept them);
//! - **threads**: the parallel stepper on 1, 2, 3 and 8 threads, balls carried, the bits and
//!   the counts of one thread;
//! - bad input: a ball slice of another length is an error.

use glam::Vec3;
use pentagrid::shape::{HalfSpace, Sphere};
use pentagrid::{
    Aabb, ClearanceKey, Collider, Conversion, DirectionWindow, FreeBall, GravityOn, Grid, NoEvents,
    Particles, Pipeline, Response, Settings, StepError, Strategy,
};
use pentagrid_scenarios::game::{self, Rock};
use pentagrid_scenarios::scenario::Rng;
use pentagrid_std::parallel::ParallelStepper;
use pentagrid_tests::{first_difference, random_particles, HeapStorage};

/// Particles of the running game.
const GAME_PARTICLES: usize = 100_000;

#[test]
fn the_running_game_has_the_same_bits_with_balls() {
    let mut rock = Rock::new();
    let scene = game::scene(&mut rock);
    let (mut t_plain, mut t_balls) = (game::tables(), game::tables());
    let grid = game::grid(Conversion::Fast);
    let mut plain = Pipeline::new(grid, &scene, Settings::default(), t_plain.as_storage()).unwrap();
    let mut carried_pipe =
        Pipeline::new(grid, &scene, Settings::default(), t_balls.as_storage()).unwrap();
    let mut a = game::particles(&scene, GAME_PARTICLES, game::PARTICLE_SEED);
    let mut b = game::particles(&scene, GAME_PARTICLES, game::PARTICLE_SEED);
    let gravity = GravityOn {
        gravity: game::GRAVITY,
        range: a.fountain.clone(),
    };
    let (mut ra, mut rb) = (Rng::new(3), Rng::new(3));
    let mut balls = vec![FreeBall::UNKNOWN; b.len()];
    let mut key = ClearanceKey::NONE;
    let (mut far, mut carried, mut collisions) = (0u64, 0u64, 0u64);
    for frame in 0..60 {
        a.recycle(&mut ra);
        b.recycle(&mut rb);
        let sa = plain
            .step_with(&mut a.particles(), game::DT, &gravity, &mut NoEvents)
            .unwrap();
        let mut parts = Particles::new(&mut b.position, &mut b.velocity)
            .unwrap()
            .with_clearance(&mut balls, &mut key)
            .unwrap();
        let sb = carried_pipe
            .step_with(&mut parts, game::DT, &gravity, &mut NoEvents)
            .unwrap();
        assert_eq!(
            first_difference(&a.position, &a.velocity, &b.position, &b.velocity),
            None,
            "frame {frame}"
        );
        assert_eq!(
            (sa.collisions, sa.hits),
            (sb.collisions, sb.hits),
            "frame {frame}"
        );
        assert_eq!(sb.accounted(), sb.particles, "frame {frame}");
        assert_eq!(sa.carried, 0);
        assert!(sb.carried <= sb.far);
        if frame > 0 {
            far += sb.far;
            carried += sb.carried;
        }
        collisions += sb.collisions;
    }
    assert_eq!(key, carried_pipe.clearance_key());
    println!(
        "running game: {carried} of {far} far particle-steps carried, {collisions} collisions"
    );
    assert!(collisions > 1_000, "the game collides: {collisions}");
    assert!(
        carried * 10 > far * 7,
        "the balls clear most far particles: {carried} of {far}"
    );
}

/// A small scene of our own: a ground and spheres, grid strategy.
type G = Grid<16, 16, 16, 32, 16>;

fn grid() -> G {
    G::new(
        Aabb::new(Vec3::new(-8.0, -1.0, -8.0), Vec3::new(8.0, 15.0, 8.0)),
        DirectionWindow::full(Vec3::Y).unwrap(),
        Conversion::Fast,
    )
    .unwrap()
}

fn settings() -> Settings {
    Settings::default().with_strategy(Strategy::Grid)
}

/// A ground and three spheres, the third at `third`.
fn scene(third: Vec3) -> [Collider<pentagrid::shape::AnyShape>; 4] {
    use pentagrid::shape::AnyShape;
    let r = Response::default();
    [
        Collider::new(
            AnyShape::HalfSpace(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap()),
            r,
        ),
        Collider::new(
            AnyShape::Sphere(Sphere::new(Vec3::new(-5.0, 3.0, 0.0), 1.0).unwrap()),
            r,
        ),
        Collider::new(
            AnyShape::Sphere(Sphere::new(Vec3::new(5.0, 6.0, 4.0), 1.5).unwrap()),
            r,
        ),
        Collider::new(AnyShape::Sphere(Sphere::new(third, 2.0).unwrap()), r),
    ]
}

fn cloud(seed: u64, n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = pentagrid_tests::Rng::new(seed);
    let region = Aabb::new(Vec3::new(-7.0, 0.2, -7.0), Vec3::new(7.0, 14.0, 7.0));
    random_particles(&mut rng, n, &region, (0.5, 12.0))
}

#[test]
fn moved_swapped_and_teleported_particles_keep_the_bits() {
    let scene = scene(Vec3::new(0.0, 9.0, -4.0));
    let storage = || HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 16);
    let (mut s_plain, mut s_balls) = (storage(), storage());
    let mut plain = Pipeline::new(grid(), &scene, settings(), s_plain.as_storage()).unwrap();
    let mut carried = Pipeline::new(grid(), &scene, settings(), s_balls.as_storage()).unwrap();
    let (mut pa, mut va) = cloud(11, 20_000);
    let (mut pb, mut vb) = (pa.clone(), va.clone());
    let mut balls = vec![FreeBall::UNKNOWN; pa.len()];
    let mut key = ClearanceKey::NONE;
    let mut rng = pentagrid_tests::Rng::new(5);
    let dt = 1.0 / 60.0;
    let mut total_carried = 0;
    for frame in 0..40 {
        if frame == 20 {
            // Reverse both twins in memory (the balls stay where they were), then put a
            // thousand particles 1 cm above the ground or on a sphere's skin, moving in.
            pa.reverse();
            va.reverse();
            pb.reverse();
            vb.reverse();
            for k in 0..1_000 {
                let i = (rng.next_u64() % pa.len() as u64) as usize;
                let (p, v) = if k % 2 == 0 {
                    let x = (rng.next_u64() % 1_400) as f32 / 100.0 - 7.0;
                    (Vec3::new(x, 0.01, 0.5), Vec3::new(0.3, -4.0, 0.0))
                } else {
                    let c = Vec3::new(0.0, 9.0, -4.0);
                    (c + Vec3::new(0.0, 2.02, 0.0), Vec3::new(0.0, -3.0, 0.1))
                };
                (pa[i], va[i], pb[i], vb[i]) = (p, v, p, v);
            }
        }
        let sa = plain
            .step(&mut Particles::new(&mut pa, &mut va).unwrap(), dt)
            .unwrap();
        let mut parts = Particles::new(&mut pb, &mut vb)
            .unwrap()
            .with_clearance(&mut balls, &mut key)
            .unwrap();
        let sb = carried.step(&mut parts, dt).unwrap();
        assert_eq!(first_difference(&pa, &va, &pb, &vb), None, "frame {frame}");
        assert_eq!((sa.collisions, sa.hits), (sb.collisions, sb.hits));
        assert_eq!(sb.accounted(), sb.particles);
        if frame == 20 {
            assert!(
                sb.collisions >= 900,
                "the teleported particles hit: {}",
                sb.collisions
            );
        }
        total_carried += sb.carried;
    }
    assert!(total_carried > 100_000, "balls were used: {total_carried}");
}

#[test]
fn another_scene_forgets_the_balls() {
    // Scene A's third sphere is far off; scene B's sits in the middle of the cloud, where
    // A's balls are free.
    let (scene_a, scene_b) = (
        scene(Vec3::new(0.0, 40.0, 0.0)),
        scene(Vec3::new(0.0, 7.0, 0.0)),
    );
    let storage = || HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 16);
    let (mut s_a, mut s_b, mut s_twin) = (storage(), storage(), storage());
    let mut a = Pipeline::new(grid(), &scene_a, settings(), s_a.as_storage()).unwrap();
    let mut b = Pipeline::new(grid(), &scene_b, settings(), s_b.as_storage()).unwrap();
    let mut twin = Pipeline::new(grid(), &scene_b, settings(), s_twin.as_storage()).unwrap();
    assert_ne!(a.clearance_key(), b.clearance_key());
    assert_eq!(b.clearance_key(), twin.clearance_key());
    let (mut p, mut v) = cloud(23, 20_000);
    let mut balls = vec![FreeBall::UNKNOWN; p.len()];
    let mut key = ClearanceKey::NONE;
    let dt = 1.0 / 60.0;
    for _ in 0..5 {
        let mut parts = Particles::new(&mut p, &mut v)
            .unwrap()
            .with_clearance(&mut balls, &mut key)
            .unwrap();
        a.step(&mut parts, dt).unwrap();
    }
    assert_eq!(key, a.clearance_key());
    // What A's balls would clear, and what B's sphere hits.
    let stale: Vec<bool> = (0..p.len())
        .map(|i| {
            let b = balls[i];
            let e = p[i] + v[i] * dt;
            (p[i] - b.centre()).length() < b.radius() && (e - b.centre()).length() < b.radius()
        })
        .collect();
    let before = v.clone();
    let (mut pt, mut vt) = (p.clone(), v.clone());
    let st = twin
        .step(&mut Particles::new(&mut pt, &mut vt).unwrap(), dt)
        .unwrap();
    let mut parts = Particles::new(&mut p, &mut v)
        .unwrap()
        .with_clearance(&mut balls, &mut key)
        .unwrap();
    let sb = b.step(&mut parts, dt).unwrap();
    assert_eq!(key, b.clearance_key());
    assert_eq!(sb.carried, 0, "B used A's balls");
    assert_eq!(first_difference(&p, &v, &pt, &vt), None);
    assert_eq!((sb.collisions, sb.hits), (st.collisions, st.hits));
    // The check is not empty: A's balls would have cleared particles that B's sphere (or
    // another object) turns.
    let hit_stale = (0..p.len())
        .filter(|&i| stale[i] && vt[i] != before[i])
        .count();
    println!("particles a stale ball would clear that B turns: {hit_stale}");
    assert!(hit_stale > 0, "the scenes do not tell a stale ball apart");
}

#[test]
fn parallel_steps_carry_the_balls() {
    let scene = scene(Vec3::new(0.0, 9.0, -4.0));
    let storage = || HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 16);
    let dt = 1.0 / 60.0;
    let mut runs = Vec::new();
    for threads in [1usize, 2, 3, 8] {
        let mut s = storage();
        let mut pipeline = Pipeline::new(grid(), &scene, settings(), s.as_storage()).unwrap();
        let mut stepper = ParallelStepper::with_chunk_size(1_000);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (mut p, mut v) = cloud(31, 30_000);
        let mut balls = vec![FreeBall::UNKNOWN; p.len()];
        let mut key = ClearanceKey::NONE;
        let mut counts = Vec::new();
        for _ in 0..20 {
            let mut parts = Particles::new(&mut p, &mut v)
                .unwrap()
                .with_clearance(&mut balls, &mut key)
                .unwrap();
            let r = pool
                .install(|| stepper.step(&mut pipeline, &mut parts, dt))
                .unwrap();
            counts.push((r.stats.collisions, r.stats.carried, r.stats.far));
        }
        runs.push((threads, p, v, counts));
    }
    let (_, p1, v1, c1) = &runs[0];
    assert!(
        c1.iter().map(|c| c.1).sum::<u64>() > 100_000,
        "balls were used: {c1:?}"
    );
    for (threads, p, v, c) in &runs[1..] {
        assert_eq!(first_difference(p1, v1, p, v), None, "{threads} threads");
        assert_eq!(c1, c, "{threads} threads");
    }
}

#[test]
fn a_ball_slice_of_another_length_is_an_error() {
    let (mut p, mut v) = (vec![Vec3::ZERO; 4], vec![Vec3::X; 4]);
    let mut balls = vec![FreeBall::UNKNOWN; 3];
    let mut key = ClearanceKey::NONE;
    let r = Particles::new(&mut p, &mut v)
        .unwrap()
        .with_clearance(&mut balls, &mut key);
    assert_eq!(r.err(), Some(StepError::LengthMismatch));
    assert_eq!(FreeBall::UNKNOWN.radius(), 0.0);
    assert_eq!(FreeBall::default(), FreeBall::UNKNOWN);
}
