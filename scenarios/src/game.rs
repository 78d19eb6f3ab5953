//! Game-like scenes for the performance measurements: **game**, 64 static objects of five
//! kinds with a million particles from rain, a fountain and a smoke plume, most of them far
//! from every object; and **dense**, the same objects with every particle close to one (the
//! method's worst case).
//!
//! The scene is a tuple of arrays, one per shape kind (static dispatch, see
//! [`pentagrid::scene`]): a ground plane, spheres, axis-aligned boxes, oriented boxes and one
//! closed triangle mesh (a rock). The mesh borrows its vertices, triangles and hierarchy nodes
//! from a [`Rock`], which owns them; [`scene`] builds the tuple over it.
//!
//! Everything is seeded: the same objects and particles, bit for bit, on every run.
//!
//! ```
//! use pentagrid::{Conversion, Particles, Pipeline, Settings};
//! use pentagrid_scenarios::game::{self, Rock, Tables};
//!
//! let mut rock = Rock::new();
//! let scene = game::scene(&mut rock);
//! let mut tables = Tables::new(game::POSITION_CELLS, 4096, 8192);
//! let mut pipeline = Pipeline::new(
//!     game::grid(Conversion::Fast), &scene, Settings::default(), tables.as_storage())?;
//! let mut state = game::particles(&scene, 2_000, 7);
//! let stats = pipeline.step(&mut state.particles(), game::DT)?;
//! assert_eq!(stats.accounted(), 2_000);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::scenario::Rng;
use glam::{EulerRot, Quat, Vec3};
use pentagrid::scene::Scene;
use pentagrid::shape::{BvhNode, Cuboid, HalfSpace, MeshMode, Obb, Sphere, TriMesh};
use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, Grid, Particles, Response};
use std::ops::Range;

/// Spheres in the game scene (boulders on the ground and floating balls).
pub const SPHERES: usize = 24;
/// Axis-aligned boxes (buildings, crates, the fountain's pedestal).
pub const BOXES: usize = 16;
/// Oriented boxes (tilted crates, ramps, debris).
pub const OBBS: usize = 22;
/// Objects in all: the ground, the spheres, the boxes, the oriented boxes and the rock.
pub const OBJECTS: usize = 1 + SPHERES + BOXES + OBBS + 1;

/// The game scene: ground, spheres, boxes, oriented boxes, the rock mesh (object indices in
/// that order).
pub type GameScene<'a> = (
    [Collider<HalfSpace>; 1],
    [Collider<Sphere>; SPHERES],
    [Collider<Cuboid>; BOXES],
    [Collider<Obb>; OBBS],
    [Collider<TriMesh<'a>>; 1],
);

/// The game grid: 32 × 32 × 32 position cells of 4 × 1.5 × 4 m, times 32 × 16 directions.
/// A 64 × 32 × 64 grid leaves fewer particles near an object (4.8% against 8.3%) and steps
/// faster when its tables stay in the caches, but slower when other work runs between steps
/// (its tables take 4.5 MB against 1.8 MB): `pentagrid bench`, which steps four variants in
/// turn, measured 10.65 against 8.97 to 9.63 ns per particle.
pub type GameGrid = Grid<32, 32, 32, 32, 16>;

/// Position cells of [`GameGrid`] (the position table's length).
pub const POSITION_CELLS: usize = GameGrid::POSITION_CELLS;

/// Time step of one frame, seconds (60 frames per second).
pub const DT: f32 = 1.0 / 60.0;

/// Particles of the game scene.
pub const PARTICLES: usize = 1_000_000;

/// Cell-table slots of [`tables`]. The game's million particles occupy about 540
/// cells near objects (`pentagrid bench` prints the count), the dense scene's a few
/// thousand: the table keeps ample room, and its size does not depend on the particles.
pub const CELL_SLOTS: usize = 1 << 14;

/// Object-pool entries of [`tables`].
pub const POOL_ENTRIES: usize = 1 << 16;

/// Seed of the scene's layout.
pub const SCENE_SEED: u64 = 64;

/// Seed of the particles.
pub const PARTICLE_SEED: u64 = 2026;

/// Gravity, m/s².
pub const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);

/// Centre of the fountain's pedestal on the ground.
pub const FOUNTAIN: Vec3 = Vec3::new(24.0, 0.0, -24.0);

/// Source of the smoke plume on the ground.
pub const SMOKE: Vec3 = Vec3::new(-24.0, 0.0, 24.0);

/// Centre of the rock mesh.
pub const ROCK_CENTER: Vec3 = Vec3::new(6.0, 0.5, 10.0);

/// World bounds of the grid: 128 × 48 × 128 m above the ground.
#[must_use]
pub fn bounds() -> Aabb {
    Aabb::new(Vec3::new(-64.0, -1.0, -64.0), Vec3::new(64.0, 47.0, 64.0))
}

/// The game grid over [`bounds`]: every direction, the base direction straight down (rain).
#[must_use]
pub fn grid(conversion: Conversion) -> GameGrid {
    let window = DirectionWindow::full(Vec3::NEG_Y).expect("valid window");
    GameGrid::new(bounds(), window, conversion).expect("valid grid")
}

/// The rock: a closed, irregular latitude–longitude mesh (226 vertices, 448 triangles) with
/// its hierarchy storage. [`scene`] builds the mesh over it.
#[derive(Debug, Clone)]
pub struct Rock {
    /// Vertices, world frame.
    pub vertices: Vec<Vec3>,
    /// Triangles (vertex indices).
    pub indices: Vec<[u32; 3]>,
    /// Hierarchy nodes, filled by [`TriMesh::new`].
    pub nodes: Vec<BvhNode>,
}

/// Latitude rings of the rock, poles excluded.
const ROCK_RINGS: usize = 14;
/// Longitude segments of the rock.
const ROCK_SEGMENTS: usize = 16;

impl Rock {
    /// The rock centred at [`ROCK_CENTER`], about 4 m across, flattened and bumpy.
    #[must_use]
    pub fn new() -> Rock {
        let mut rng = Rng::new(SCENE_SEED ^ 0x0F0C);
        let radius = |rng: &mut Rng| 3.0 + rng.range(-0.4, 0.4);
        let scale = Vec3::new(1.4, 0.8, 1.0);
        let mut vertices = Vec::with_capacity(2 + ROCK_RINGS * ROCK_SEGMENTS);
        vertices.push(ROCK_CENTER + Vec3::Y * scale.y * radius(&mut rng));
        for i in 0..ROCK_RINGS {
            let polar = core::f32::consts::PI * (i + 1) as f32 / (ROCK_RINGS + 1) as f32;
            for j in 0..ROCK_SEGMENTS {
                let azimuth = core::f32::consts::TAU * j as f32 / ROCK_SEGMENTS as f32;
                let dir = Vec3::new(
                    libm::sinf(polar) * libm::cosf(azimuth),
                    libm::cosf(polar),
                    libm::sinf(polar) * libm::sinf(azimuth),
                );
                vertices.push(ROCK_CENTER + dir * scale * radius(&mut rng));
            }
        }
        vertices.push(ROCK_CENTER - Vec3::Y * scale.y * radius(&mut rng));
        let ring = |i: usize, j: usize| (1 + i * ROCK_SEGMENTS + j % ROCK_SEGMENTS) as u32;
        let bottom = (vertices.len() - 1) as u32;
        let mut indices = Vec::with_capacity(2 * ROCK_SEGMENTS * ROCK_RINGS);
        for j in 0..ROCK_SEGMENTS {
            indices.push([0, ring(0, j + 1), ring(0, j)]);
            indices.push([bottom, ring(ROCK_RINGS - 1, j), ring(ROCK_RINGS - 1, j + 1)]);
        }
        for i in 0..ROCK_RINGS - 1 {
            for j in 0..ROCK_SEGMENTS {
                let (a, b) = (ring(i, j), ring(i, j + 1));
                let (c, d) = (ring(i + 1, j), ring(i + 1, j + 1));
                indices.push([a, b, d]);
                indices.push([a, d, c]);
            }
        }
        let nodes = vec![BvhNode::EMPTY; TriMesh::nodes_needed(indices.len())];
        Rock {
            vertices,
            indices,
            nodes,
        }
    }
}

impl Default for Rock {
    fn default() -> Self {
        Rock::new()
    }
}

/// Whether `c` (a centre on the ground) keeps clear of the emitters and the rock.
fn clear_of_emitters(c: Vec3, margin: f32) -> bool {
    let flat = |p: Vec3| Vec3::new(p.x, 0.0, p.z);
    [FOUNTAIN, SMOKE, ROCK_CENTER]
        .iter()
        .all(|&e| (flat(c) - flat(e)).length() > margin)
}

/// A ground position in `[-56, 56]²`, at least `margin` from the emitters and the rock.
fn ground_spot(rng: &mut Rng, margin: f32) -> Vec3 {
    loop {
        let c = Vec3::new(rng.range(-56.0, 56.0), 0.0, rng.range(-56.0, 56.0));
        if clear_of_emitters(c, margin) {
            return c;
        }
    }
}

/// The game scene over `rock` (whose hierarchy it builds). Seeded by [`SCENE_SEED`].
///
/// # Panics
/// Never for the built-in layout (every shape is valid by construction).
#[must_use]
pub fn scene(rock: &mut Rock) -> GameScene<'_> {
    let mut rng = Rng::new(SCENE_SEED);
    let stone = Response::new(0.4, 0.2).expect("valid response");
    let soft = Response::new(0.2, 0.4).expect("valid response");
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("valid plane"),
        soft,
    )];
    let spheres: [Collider<Sphere>; SPHERES] = core::array::from_fn(|i| {
        let (c, r) = match i {
            // A ball over the smoke plume, as the paper's sphere.
            0 => (SMOKE + Vec3::new(0.0, 16.0, 0.0), 2.5),
            // Floating balls in the rain.
            1..=7 => {
                let c = ground_spot(&mut rng, 8.0);
                (c + Vec3::Y * rng.range(8.0, 24.0), rng.range(1.0, 2.5))
            }
            // Boulders half buried in the ground.
            _ => {
                let r = rng.range(0.8, 2.5);
                (ground_spot(&mut rng, 8.0) + Vec3::Y * (0.4 * r), r)
            }
        };
        Collider::new(Sphere::new(c, r).expect("valid sphere"), stone)
    });
    let boxes: [Collider<Cuboid>; BOXES] = core::array::from_fn(|i| {
        let shape = if i == 0 {
            // The fountain's pedestal.
            Cuboid::new(FOUNTAIN + Vec3::Y * 0.75, Vec3::new(1.0, 0.75, 1.0))
        } else {
            let h = Vec3::new(
                rng.range(1.0, 5.0),
                rng.range(1.0, 6.0),
                rng.range(1.0, 5.0),
            );
            Cuboid::new(ground_spot(&mut rng, 10.0) + Vec3::Y * h.y, h)
        };
        Collider::new(shape.expect("valid box"), stone)
    });
    let obbs: [Collider<Obb>; OBBS] = core::array::from_fn(|_| {
        let h = Vec3::new(
            rng.range(0.5, 3.0),
            rng.range(0.2, 1.5),
            rng.range(0.5, 3.0),
        );
        let c = ground_spot(&mut rng, 9.0) + Vec3::Y * rng.range(0.5, 6.0);
        let q = Quat::from_euler(
            EulerRot::YXZ,
            rng.range(0.0, core::f32::consts::TAU),
            rng.range(-0.6, 0.6),
            rng.range(-0.6, 0.6),
        );
        Collider::new(Obb::oriented(c, h, q).expect("valid box"), stone)
    });
    let Rock {
        vertices,
        indices,
        nodes,
    } = rock;
    let mesh = TriMesh::new(vertices, indices, nodes, MeshMode::Solid).expect("valid mesh");
    (ground, spheres, boxes, obbs, [Collider::new(mesh, stone)])
}

/// The pipeline tables of the game scenes: the core's heap-owned storage.
pub type Tables = pentagrid::HeapStorage;

/// The game grid's tables: [`POSITION_CELLS`], [`CELL_SLOTS`], [`POOL_ENTRIES`].
#[must_use]
pub fn tables() -> Tables {
    Tables::new(POSITION_CELLS, CELL_SLOTS, POOL_ENTRIES)
}

/// A particle state (structure of arrays) and which emitter each run of particles came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GameState {
    /// Positions.
    pub position: Vec<Vec3>,
    /// Velocities.
    pub velocity: Vec<Vec3>,
    /// Rain drops (at terminal velocity: no force).
    pub rain: Range<usize>,
    /// Fountain drops (under gravity).
    pub fountain: Range<usize>,
    /// Smoke (rising at constant speed: no force).
    pub smoke: Range<usize>,
}

impl GameState {
    /// Number of particles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// The core's view of the particles.
    ///
    /// # Panics
    /// If the two arrays were given different lengths.
    pub fn particles(&mut self) -> Particles<'_> {
        Particles::new(&mut self.position, &mut self.velocity).expect("equal lengths")
    }

    /// The forces of one frame: gravity on the fountain's drops (`v += g dt`).
    pub fn forces(&mut self, dt: f32) {
        let end = self.fountain.end.min(self.velocity.len());
        let start = self.fountain.start.min(end);
        for v in &mut self.velocity[start..end] {
            *v += GRAVITY * dt;
        }
    }

    /// The emitters' side of a running effect: rain drops that hit something (slowed below
    /// 7.5 m/s of fall) or drifted out of the world start again at the top, fountain drops
    /// that came down to the ground leave the nozzle again, and smoke above 40 m starts
    /// again at the source. Keeps the particle count and the mix steady from frame to frame.
    pub fn recycle(&mut self, rng: &mut Rng) {
        let n = self.position.len().min(self.velocity.len());
        for i in self.rain.start.min(n)..self.rain.end.min(n) {
            let (p, v) = (self.position[i], self.velocity[i]);
            if v.y > -7.5 || p.x > 63.0 || !p.is_finite() {
                self.position[i] = Vec3::new(rng.range(-63.0, 63.0), 46.0, rng.range(-63.0, 63.0));
                self.velocity[i] = rain_velocity(rng);
            }
        }
        for i in self.fountain.start.min(n)..self.fountain.end.min(n) {
            let y = self.position[i].y;
            if y <= 0.25 || y.is_nan() {
                self.position[i] = FOUNTAIN + Vec3::Y * 1.6;
                self.velocity[i] = fountain_velocity(rng);
            }
        }
        for i in self.smoke.start.min(n)..self.smoke.end.min(n) {
            let y = self.position[i].y;
            if y >= 40.0 || y.is_nan() {
                self.position[i] = SMOKE + Vec3::new(rng.symmetric(1.0), 0.3, rng.symmetric(1.0));
                self.velocity[i] = smoke_velocity(rng);
            }
        }
    }
}

/// A rain drop's velocity: 8–11 m/s down, a little wind.
fn rain_velocity(rng: &mut Rng) -> Vec3 {
    Vec3::new(
        1.2 + rng.symmetric(0.3),
        -rng.range(8.0, 11.0),
        rng.symmetric(0.3),
    )
}

/// A fountain drop's velocity at the nozzle.
fn fountain_velocity(rng: &mut Rng) -> Vec3 {
    let azimuth = rng.range(0.0, core::f32::consts::TAU);
    let horizontal = rng.range(1.0, 2.2);
    Vec3::new(
        horizontal * libm::cosf(azimuth),
        rng.range(7.0, 9.0),
        horizontal * libm::sinf(azimuth),
    )
}

/// A smoke particle's velocity: rising, drifting.
fn smoke_velocity(rng: &mut Rng) -> Vec3 {
    Vec3::new(
        0.3 + rng.symmetric(0.4),
        rng.range(1.5, 3.0),
        rng.symmetric(0.4),
    )
}

/// Whether `p` is inside (or on) an object of `scene`.
fn inside<S: Scene + ?Sized>(scene: &S, p: Vec3) -> bool {
    (0..scene.len()).any(|k| scene.cast_ray(k, p, Vec3::X, 0.0).is_some())
}

/// Whether `p` is within `reach` of an object of `scene`, along one of the six axes.
fn near<S: Scene + ?Sized>(scene: &S, p: Vec3, reach: f32) -> bool {
    const AXES: [Vec3; 6] = [
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::Z,
        Vec3::NEG_Z,
    ];
    (0..scene.len()).any(|k| {
        AXES.iter()
            .any(|&u| scene.cast_ray(k, p, u, reach).is_some())
    })
}

/// `n` particles of the game, a snapshot of a running effect: 60% rain over the whole world
/// (falling at 8–11 m/s with a little wind), 20% fountain drops on their arcs from the top of
/// the pedestal at [`FOUNTAIN`], 20% smoke rising from [`SMOKE`] and widening with height.
/// No particle starts inside an object. Seeded.
#[must_use]
pub fn particles<S: Scene + ?Sized>(scene: &S, n: usize, seed: u64) -> GameState {
    let mut rng = Rng::new(seed);
    let n_rain = n * 3 / 5;
    let n_fountain = n / 5;
    let mut state = GameState {
        position: Vec::with_capacity(n),
        velocity: Vec::with_capacity(n),
        rain: 0..n_rain,
        fountain: n_rain..n_rain + n_fountain,
        smoke: n_rain + n_fountain..n,
    };
    let push = |state: &mut GameState, p: Vec3, v: Vec3| {
        if inside(scene, p) {
            false
        } else {
            state.position.push(p);
            state.velocity.push(v);
            true
        }
    };
    while state.len() < n_rain {
        let p = Vec3::new(
            rng.range(-63.0, 63.0),
            rng.range(0.2, 46.0),
            rng.range(-63.0, 63.0),
        );
        let v = rain_velocity(&mut rng);
        push(&mut state, p, v);
    }
    let top = FOUNTAIN + Vec3::Y * 1.6;
    while state.len() < n_rain + n_fountain {
        let v0 = fountain_velocity(&mut rng);
        // Flight time back to the ground, and an age along it.
        let flight = (v0.y + libm::sqrtf(v0.y * v0.y + 2.0 * 9.81 * top.y)) / 9.81;
        let t = rng.range(0.0, flight);
        let p = top + v0 * t + GRAVITY * (0.5 * t * t);
        let v = v0 + GRAVITY * t;
        push(&mut state, p, v);
    }
    while state.len() < n {
        let h = rng.range(0.3, 40.0);
        let spread = 1.0 + 0.15 * h;
        let p = SMOKE + Vec3::new(rng.symmetric(spread), h, rng.symmetric(spread));
        let v = smoke_velocity(&mut rng);
        push(&mut state, p, v);
    }
    state
}

/// `n` particles close to the objects of the game scene (the method's worst case): each
/// starts outside every object, within 0.4 m of one along an axis, in a box 0.5 m around a
/// randomly chosen object (the ground: a 0.4 m layer over `[-60, 60]²`), moving in a uniformly
/// random direction at 1–5 m/s. All are counted as rain (no force). Seeded.
#[must_use]
pub fn dense(scene: &GameScene<'_>, n: usize, seed: u64) -> GameState {
    let mut rng = Rng::new(seed);
    let mut boxes = Vec::with_capacity(OBJECTS);
    boxes.push(Aabb::new(
        Vec3::new(-60.0, 0.0, -60.0),
        Vec3::new(60.0, 0.4, 60.0),
    ));
    let grow = |b: Aabb| Aabb::new(b.min - Vec3::splat(0.5), b.max + Vec3::splat(0.5));
    for c in &scene.1 {
        let (o, r) = (c.shape.center(), c.shape.radius());
        boxes.push(grow(Aabb::new(o - Vec3::splat(r), o + Vec3::splat(r))));
    }
    for c in &scene.2 {
        let (o, h) = (c.shape.center(), c.shape.half_extents());
        boxes.push(grow(Aabb::new(o - h, o + h)));
    }
    for c in &scene.3 {
        boxes.push(grow(pentagrid::shape::Shape::local_aabb(&c.shape)));
    }
    boxes.push(grow(pentagrid::shape::Shape::local_aabb(&scene.4[0].shape)));
    let mut state = GameState {
        position: Vec::with_capacity(n),
        velocity: Vec::with_capacity(n),
        rain: 0..n,
        fountain: n..n,
        smoke: n..n,
    };
    while state.len() < n {
        let b = boxes[(rng.next_u64() % boxes.len() as u64) as usize];
        let p = Vec3::new(
            rng.range(b.min.x, b.max.x),
            rng.range(b.min.y.max(0.01), b.max.y),
            rng.range(b.min.z, b.max.z),
        );
        if inside(scene, p) || !near(scene, p, 0.4) {
            continue;
        }
        let u = loop {
            let u = Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
            let l2 = u.length_squared();
            if l2 > 1.0e-4 && l2 <= 1.0 {
                break u / libm::sqrtf(l2);
            }
        };
        state.position.push(p);
        state.velocity.push(u * rng.range(1.0, 5.0));
    }
    state
}

#[cfg(test)]
mod tests {
    use super::*;
    use pentagrid::{reference, Pipeline, Settings};

    #[test]
    fn scene_has_every_kind_and_the_right_count() {
        let mut rock = Rock::new();
        let scene = scene(&mut rock);
        assert_eq!(scene.len(), OBJECTS);
        assert_eq!(OBJECTS, 64);
        assert_eq!(scene.4[0].shape.len(), 448);
    }

    #[test]
    fn particles_start_outside_and_in_bounds() {
        let mut rock = Rock::new();
        let scene = scene(&mut rock);
        let state = particles(&scene, 5_000, 1);
        assert_eq!(state.len(), 5_000);
        assert_eq!(state.smoke.end, 5_000);
        let b = bounds();
        for &p in &state.position {
            assert!(!inside(&scene, p));
            assert!(p.cmpge(b.min).all() && p.cmplt(b.max).all(), "{p}");
        }
        assert_eq!(particles(&scene, 5_000, 1), state, "seeded");
    }

    #[test]
    fn recycling_keeps_the_effect_steady() {
        let mut rock = Rock::new();
        let scene = scene(&mut rock);
        let mut tables = Tables::new(POSITION_CELLS, 1 << 14, 1 << 15);
        let mut pipeline = Pipeline::new(
            grid(Conversion::Fast),
            &scene,
            Settings::default(),
            tables.as_storage(),
        )
        .unwrap();
        let mut state = particles(&scene, 20_000, 9);
        let mut rng = Rng::new(9);
        let mut first = None;
        let mut last = 0;
        for _ in 0..240 {
            state.forces(DT);
            let s = pipeline.step(&mut state.particles(), DT).unwrap();
            state.recycle(&mut rng);
            first.get_or_insert(s.far);
            last = s.far;
        }
        // Four seconds on, about as many particles are far from every object as at first.
        let first = first.unwrap();
        assert!(
            last * 10 >= first * 9,
            "far: {first} at first, {last} after 4 s"
        );
        let b = bounds();
        assert!(state
            .position
            .iter()
            .all(|p| p.cmpge(b.min).all() && p.cmplt(b.max).all()));
    }

    #[test]
    fn dense_particles_are_near_objects() {
        let mut rock = Rock::new();
        let scene = scene(&mut rock);
        let state = dense(&scene, 2_000, 3);
        assert!(state.position.iter().all(|&p| near(&scene, p, 0.4)));
    }

    #[test]
    fn conservative_steps_match_brute_force() {
        let mut rock = Rock::new();
        let scene = scene(&mut rock);
        let mut tables = Tables::new(POSITION_CELLS, 1 << 14, 1 << 15);
        let mut pipeline = Pipeline::new(
            grid(Conversion::Fast),
            &scene,
            Settings::default(),
            tables.as_storage(),
        )
        .unwrap();
        for mut state in [particles(&scene, 4_000, 5), dense(&scene, 4_000, 5)] {
            let mut reference_state = state.clone();
            let mut collisions = 0;
            for _ in 0..10 {
                state.forces(DT);
                reference_state.forces(DT);
                collisions += pipeline
                    .step(&mut state.particles(), DT)
                    .unwrap()
                    .collisions;
                reference::step(
                    &scene,
                    &mut reference_state.particles(),
                    DT,
                    &Settings::default(),
                )
                .unwrap();
            }
            assert!(collisions > 0);
            assert_eq!(state, reference_state);
        }
    }
}
