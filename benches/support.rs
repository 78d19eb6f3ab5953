//! Shared helpers for the benchmarks: seeded scenes and particle states, storage, and the
//! settings every bench uses.
//!
//! Everything is deterministic (seeded [`Rng`]), so every run benches the same particles.

use glam::Vec3;
use pentagrid::shape::Sphere;
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, FixedStorage, Grid, PaperGrid, PaperStorage,
    Particles, Pipeline, Response, Settings, Strategy,
};
use pentagrid_scenarios::scenario::{paper, PaperScene, Rng};

/// Most hits resolved per particle per step, in every bench.
pub const MAX_BOUNCES: u32 = 4;

/// The grid with the paper's sampled culling: 16 rays per cone, error factor 0.1.
#[must_use]
pub fn sampled() -> Settings {
    Settings::sampled(16, 0.1, MAX_BOUNCES)
        .expect("valid settings")
        .with_strategy(Strategy::Grid)
}

/// The grid with conservative culling (provably never misses a hit).
#[must_use]
pub fn conservative() -> Settings {
    Settings::conservative(MAX_BOUNCES)
        .expect("valid settings")
        .with_strategy(Strategy::Grid)
}

/// A particle state (structure of arrays), cloned before every timed step.
#[derive(Debug, Clone, Default)]
pub struct State {
    /// Positions.
    pub position: Vec<Vec3>,
    /// Velocities.
    pub velocity: Vec<Vec3>,
}

impl State {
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
    pub fn particles(&mut self) -> Particles<'_> {
        Particles::new(&mut self.position, &mut self.velocity).expect("equal lengths")
    }
}

/// Run `f` on a thread with a large stack: fixed-capacity storage is built by value, and the
/// larger configurations would not fit the main thread's stack on the way into their box.
pub fn with_large_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(f)
        .expect("spawn a setup thread")
        .join()
        .expect("setup thread panicked")
}

/// Fixed-capacity storage that lives for the rest of the process (benches build their
/// pipelines once and keep them).
#[must_use]
pub fn leaked_storage<const P: usize, const C: usize, const L: usize, const Q: usize>(
) -> &'static mut FixedStorage<P, C, L, Q> {
    Box::leak(with_large_stack(|| {
        Box::new(FixedStorage::<P, C, L, Q>::new())
    }))
}

/// A value that lives for the rest of the process.
#[must_use]
pub fn leak<T>(value: T) -> &'static T {
    Box::leak(Box::new(value))
}

/// Accelerated pipeline over the paper scene and grid.
pub type PaperPipeline = Pipeline<'static, &'static PaperScene, 16, 16, 16, 32, 16>;

/// A paper pipeline with its own [`PaperStorage`].
#[must_use]
pub fn paper_pipeline(
    scene: &'static PaperScene,
    conversion: Conversion,
    settings: Settings,
) -> PaperPipeline {
    let storage: &'static mut PaperStorage = leaked_storage();
    Pipeline::new(
        paper::grid(conversion),
        scene,
        settings,
        storage.as_storage(),
    )
    .expect("valid pipeline")
}

/// The paper experiment's state after its 40 frames (200,000 particles): the plume emits and
/// perturbs, and `pipeline` steps every frame, as in the paper's runs. The pipeline's cell
/// table is warm afterwards.
#[must_use]
pub fn paper_state(pipeline: &mut PaperPipeline) -> State {
    let mut plume = paper::plume();
    let mut state = State::default();
    for _ in 0..paper::FRAMES {
        plume.perturb(&mut state.velocity);
        plume.emit(&mut state.position, &mut state.velocity);
        pipeline
            .step(&mut state.particles(), paper::DT)
            .expect("valid step");
    }
    state
}

/// World of the sphere scenes: a 64 m cube.
pub const WORLD: Aabb = Aabb::new(Vec3::splat(-32.0), Vec3::splat(32.0));

/// Time step of the sphere scenes (as the paper's).
pub const DT: f32 = paper::DT;

/// Particle speeds in the sphere scenes, m/s.
pub const SPEED: (f32, f32) = (1.0, 5.0);

/// Sphere radii in the sphere scenes, m.
pub const RADIUS: (f32, f32) = (0.75, 2.0);

/// The paper's 16^3 x 32x16 grid over [`WORLD`], full sphere of directions.
#[must_use]
pub fn world_grid(conversion: Conversion) -> PaperGrid {
    let window = DirectionWindow::full(Vec3::Y).expect("valid window");
    Grid::new(WORLD, window, conversion).expect("valid grid")
}

/// `K` spheres at uniformly random places in [`WORLD`] (kept off its faces), radii in
/// [`RADIUS`]. Overlaps are allowed.
#[must_use]
pub fn spheres<const K: usize>(seed: u64) -> [Collider<Sphere>; K] {
    let mut rng = Rng::new(seed);
    let response = Response::new(0.5, 0.1).expect("valid response");
    let margin = RADIUS.1;
    core::array::from_fn(|_| {
        let c = Vec3::new(
            rng.range(WORLD.min.x + margin, WORLD.max.x - margin),
            rng.range(WORLD.min.y + margin, WORLD.max.y - margin),
            rng.range(WORLD.min.z + margin, WORLD.max.z - margin),
        );
        let r = rng.range(RADIUS.0, RADIUS.1);
        Collider::new(Sphere::new(c, r).expect("valid sphere"), response)
    })
}

/// A direction uniform on the unit sphere.
fn unit_direction(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
        let l2 = v.length_squared();
        if l2 > 1.0e-4 && l2 <= 1.0 {
            return v / l2.sqrt();
        }
    }
}

/// `n` particles uniformly in [`WORLD`] outside every sphere, heading in uniformly random
/// directions at speeds in [`SPEED`]. With a few percent of the volume near a sphere, most
/// particles are far from every object.
#[must_use]
pub fn scattered(n: usize, spheres: &[Collider<Sphere>], seed: u64) -> State {
    let mut rng = Rng::new(seed);
    let mut state = State {
        position: Vec::with_capacity(n),
        velocity: Vec::with_capacity(n),
    };
    while state.len() < n {
        let p = Vec3::new(
            rng.range(WORLD.min.x, WORLD.max.x),
            rng.range(WORLD.min.y, WORLD.max.y),
            rng.range(WORLD.min.z, WORLD.max.z),
        );
        let inside = spheres.iter().any(|s| {
            let r = s.shape.radius();
            (p - s.shape.center()).length_squared() <= r * r
        });
        if inside {
            continue;
        }
        let speed = rng.range(SPEED.0, SPEED.1);
        state.position.push(p);
        state.velocity.push(unit_direction(&mut rng) * speed);
    }
    state
}

/// Storage of the sphere scenes: 131,072 cell slots and 262,144 pairs (4.7 MB; with the
/// plane table of their 4,096 position cells), enough for
/// every cell those scenes occupy near an object, so that none falls back to brute force.
pub type SceneStorage = FixedStorage<4096, 131_072, 262_144, 4096>;

/// Accelerated pipeline over `K` spheres in [`WORLD`].
pub type SpherePipeline<const K: usize> =
    Pipeline<'static, &'static [Collider<Sphere>; K], 16, 16, 16, 32, 16>;

/// A sphere-scene pipeline with its own [`SceneStorage`].
#[must_use]
pub fn sphere_pipeline<const K: usize>(
    scene: &'static [Collider<Sphere>; K],
    conversion: Conversion,
    settings: Settings,
) -> SpherePipeline<K> {
    let storage: &'static mut SceneStorage = leaked_storage();
    Pipeline::new(
        world_grid(conversion),
        scene,
        settings,
        storage.as_storage(),
    )
    .expect("valid pipeline")
}
