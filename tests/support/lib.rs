//! Shared helpers for the workspace integration tests: seeded random geometry, the shape
//! tests' differential harness ([`differential`]) and random shapes ([`cases`]), heap-backed
//! pipeline storage, a mixed scene of every built-in shape, bit-level comparisons, and
//! per-particle hit counts for comparing the accelerated step with the reference.
//!
//! Everything here is deterministic: the same seed gives the same values on every run.

use glam::{Quat, Vec3};
use pentagrid::shape::{Cuboid, HalfSpace, Obb, Sphere};
use pentagrid::Settings;
use pentagrid::{
    reference, Aabb, Collider, Conversion, DirectionWindow, EventSink, Grid, HitEvent, Particles,
    Pipeline, Response, Scene, StepError, StepStats,
};

pub use pentagrid_scenarios::scenario::Rng;

pub mod cases;
pub mod differential;

/// The bit patterns of a vector's components.
#[must_use]
pub fn bits(v: Vec3) -> [u32; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

/// Whether two vectors are identical bit for bit (NaN payloads and signed zeros included).
#[must_use]
pub fn same_bits(a: Vec3, b: Vec3) -> bool {
    bits(a) == bits(b)
}

/// Index of the first particle whose position or velocity differs in any bit.
#[must_use]
pub fn first_difference(pa: &[Vec3], va: &[Vec3], pb: &[Vec3], vb: &[Vec3]) -> Option<usize> {
    assert_eq!(pa.len(), pb.len(), "position slices differ in length");
    assert_eq!(va.len(), vb.len(), "velocity slices differ in length");
    (0..pa.len()).find(|&i| !same_bits(pa[i], pb[i]) || !same_bits(va[i], vb[i]))
}

/// Uniform in `[lo, hi)` on a logarithmic scale (`0 < lo < hi`).
pub fn log_uniform(rng: &mut Rng, lo: f32, hi: f32) -> f32 {
    let (a, b) = (lo.ln(), hi.ln());
    (a + (b - a) * rng.unit()).exp().clamp(lo, hi)
}

/// A uniformly distributed unit vector.
pub fn unit_vector(rng: &mut Rng) -> Vec3 {
    let z = rng.range(-1.0, 1.0);
    let phi = rng.range(0.0, core::f32::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(r * phi.cos(), r * phi.sin(), z).normalize()
}

/// A uniformly distributed rotation (Shoemake's method).
pub fn random_rotation(rng: &mut Rng) -> Quat {
    let (u1, u2, u3) = (rng.unit(), rng.unit(), rng.unit());
    let tau = core::f32::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// A point uniformly distributed in the box.
pub fn point_in(rng: &mut Rng, b: &Aabb) -> Vec3 {
    Vec3::new(
        rng.range(b.min.x, b.max.x),
        rng.range(b.min.y, b.max.y),
        rng.range(b.min.z, b.max.z),
    )
}

/// One of the six axis directions, picked uniformly.
pub fn axis_direction(rng: &mut Rng) -> Vec3 {
    match rng.next_u64() % 6 {
        0 => Vec3::X,
        1 => Vec3::NEG_X,
        2 => Vec3::Y,
        3 => Vec3::NEG_Y,
        4 => Vec3::Z,
        _ => Vec3::NEG_Z,
    }
}

/// A random response (restitution in `[0, 1]`, friction in `[0, 0.5]`).
pub fn random_response(rng: &mut Rng) -> Response {
    Response::new(rng.unit(), 0.5 * rng.unit()).expect("valid response")
}

/// The pipeline tables on the heap, with chosen lengths (the plane table as long as the
/// position table): the core's `alloc` feature.
pub use pentagrid::HeapStorage;

/// A scene of every built-in shape kind, as owned vectors.
#[derive(Debug, Clone, Default)]
pub struct MixedScene {
    /// Spheres.
    pub spheres: Vec<Collider<Sphere>>,
    /// Axis-aligned boxes.
    pub cuboids: Vec<Collider<Cuboid>>,
    /// Oriented boxes.
    pub obbs: Vec<Collider<Obb>>,
    /// Half-spaces.
    pub planes: Vec<Collider<HalfSpace>>,
}

/// The borrowed form of [`MixedScene`] that implements [`pentagrid::Scene`]: object indices
/// run through spheres, cuboids, oriented boxes, then planes.
pub type MixedRef<'a> = (
    &'a [Collider<Sphere>],
    &'a [Collider<Cuboid>],
    &'a [Collider<Obb>],
    &'a [Collider<HalfSpace>],
);

/// How many objects of each kind [`MixedScene::random`] builds.
#[derive(Debug, Clone, Copy)]
pub struct Counts {
    /// Spheres.
    pub spheres: usize,
    /// Axis-aligned boxes.
    pub cuboids: usize,
    /// Oriented boxes.
    pub obbs: usize,
    /// Half-spaces.
    pub planes: usize,
}

impl MixedScene {
    /// Random objects inside `region`: spheres and boxes of size up to a fifth of the
    /// region (some thin), and planes through random points of the region with random
    /// normals (the first plane, if any, is a ground `y = region.min.y + 1` facing up).
    pub fn random(rng: &mut Rng, region: &Aabb, counts: Counts) -> MixedScene {
        let size = (region.max - region.min).min_element();
        let mut s = MixedScene::default();
        for _ in 0..counts.spheres {
            let c = point_in(rng, region);
            let r = log_uniform(rng, 0.02 * size, 0.2 * size);
            s.spheres.push(Collider::new(
                Sphere::new(c, r).expect("sphere"),
                random_response(rng),
            ));
        }
        for _ in 0..counts.cuboids {
            let c = point_in(rng, region);
            let h = random_half_extents(rng, size);
            s.cuboids.push(Collider::new(
                Cuboid::new(c, h).expect("cuboid"),
                random_response(rng),
            ));
        }
        for _ in 0..counts.obbs {
            let c = point_in(rng, region);
            let h = random_half_extents(rng, size);
            let q = random_rotation(rng);
            s.obbs.push(Collider::new(
                Obb::oriented(c, h, q).expect("obb"),
                random_response(rng),
            ));
        }
        for i in 0..counts.planes {
            let (p, n) = if i == 0 {
                (Vec3::new(0.0, region.min.y + 1.0, 0.0), Vec3::Y)
            } else {
                // Walls leaning inwards from the region's sides.
                let n = (unit_vector(rng) * Vec3::new(1.0, 0.3, 1.0)).normalize_or(Vec3::X);
                let c = region.center();
                (c - n * (0.45 * size), n)
            };
            s.planes.push(Collider::new(
                HalfSpace::new(p, n).expect("plane"),
                random_response(rng),
            ));
        }
        s
    }

    /// The scene as a [`pentagrid::Scene`].
    #[must_use]
    pub fn scene(&self) -> MixedRef<'_> {
        (&self.spheres, &self.cuboids, &self.obbs, &self.planes)
    }

    /// Number of objects.
    #[must_use]
    pub fn len(&self) -> usize {
        self.spheres.len() + self.cuboids.len() + self.obbs.len() + self.planes.len()
    }

    /// Whether the scene has no objects.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The small grid the bit-for-bit tests share: 8 x 8 x 8 position cells over `region`, 16 x 8
/// direction cells over the full sphere about +Y, the precise conversion.
///
/// # Panics
/// If `region` is not a valid grid box (empty or not finite).
#[must_use]
pub fn small_grid(region: Aabb) -> Grid<8, 8, 8, 16, 8> {
    Grid::new(
        region,
        DirectionWindow::full(Vec3::Y).expect("+Y is a valid axis"),
        Conversion::Precise,
    )
    .expect("valid grid")
}

/// A random case for the tests that compare two ways of stepping bit for bit: a
/// [`MixedScene`] with every second sphere on layer 3 only, particles uniform in the region at
/// speeds of 0.5 to 300, per-particle radii below 0.05 (every third particle a point), and the
/// probes' layer mask.
#[derive(Debug, Clone)]
pub struct MixedCase {
    /// The objects.
    pub mixed: MixedScene,
    /// Start positions.
    pub position: Vec<Vec3>,
    /// Start velocities.
    pub velocity: Vec<Vec3>,
    /// Per-particle radii.
    pub radii: Vec<f32>,
    /// The particles' layer mask: every layer for an even `seed`, layer 0 for an odd one.
    pub mask: u32,
}

impl MixedCase {
    /// The case of `counts` objects and `n` particles in `region`, drawn from `rng` (the
    /// objects, then the particles, then the radii).
    pub fn random(rng: &mut Rng, region: &Aabb, counts: Counts, n: usize, seed: u64) -> MixedCase {
        let mut mixed = MixedScene::random(rng, region, counts);
        for (k, c) in mixed.spheres.iter_mut().enumerate() {
            if k % 2 == 1 {
                c.layers = 1 << 3;
            }
        }
        let (position, velocity) = random_particles(rng, n, region, (0.5, 300.0));
        let radii = (0..n)
            .map(|i| if i % 3 == 0 { 0.0 } else { 0.05 * rng.unit() })
            .collect();
        MixedCase {
            mixed,
            position,
            velocity,
            radii,
            mask: if seed.is_multiple_of(2) {
                u32::MAX
            } else {
                1 << 0
            },
        }
    }
}

/// Half-extents between 1% and 10% of `size`, one axis made thin a third of the time.
fn random_half_extents(rng: &mut Rng, size: f32) -> Vec3 {
    let mut h = Vec3::new(
        log_uniform(rng, 0.01 * size, 0.1 * size),
        log_uniform(rng, 0.01 * size, 0.1 * size),
        log_uniform(rng, 0.01 * size, 0.1 * size),
    );
    if rng.unit() < 1.0 / 3.0 {
        let axis = (rng.next_u64() % 3) as usize;
        h[axis] = 0.002 * size;
    }
    h
}

/// Random particles: positions uniform in `region`, directions uniform on the sphere, speeds
/// log-uniform in `speed` (a few percent of them at rest).
pub fn random_particles(
    rng: &mut Rng,
    n: usize,
    region: &Aabb,
    speed: (f32, f32),
) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    for _ in 0..n {
        pos.push(point_in(rng, region));
        vel.push(random_velocity(rng, speed));
    }
    (pos, vel)
}

/// A random velocity: uniform direction, log-uniform speed; 2% at rest, 3% along an axis.
pub fn random_velocity(rng: &mut Rng, speed: (f32, f32)) -> Vec3 {
    let k = rng.next_u64() % 100;
    let s = log_uniform(rng, speed.0, speed.1);
    if k < 2 {
        Vec3::ZERO
    } else if k < 5 {
        axis_direction(rng) * s
    } else {
        unit_vector(rng) * s
    }
}

/// The free flight `p + v dt`, with the same operations as the pipeline's culled path.
#[must_use]
pub fn free_flight(p: Vec3, v: Vec3, dt: f32) -> Vec3 {
    let d = v * dt;
    p + d
}

/// Hits per particle in one step, collected from the step's hit events.
#[derive(Debug, Clone, Default)]
pub struct HitCounts(pub Vec<u32>);

impl HitCounts {
    /// Zero hits for each of `n` particles.
    #[must_use]
    pub fn new(n: usize) -> HitCounts {
        HitCounts(vec![0; n])
    }

    /// Forget every hit and resize to `n` particles.
    pub fn reset(&mut self, n: usize) {
        self.0.clear();
        self.0.resize(n, 0);
    }

    /// Whether particle `i` hit something.
    #[must_use]
    pub fn collided(&self, i: usize) -> bool {
        self.0.get(i).is_some_and(|&h| h > 0)
    }

    /// Number of particles that hit something.
    #[must_use]
    pub fn count(&self) -> usize {
        self.0.iter().filter(|&&h| h > 0).count()
    }
}

impl EventSink for HitCounts {
    fn hit(&mut self, event: HitEvent) {
        if let Some(h) = self.0.get_mut(event.particle as usize) {
            *h += 1;
        }
    }
}

/// What comparing an accelerated step with the reference step from the same state found,
/// summed over particle-steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Particle-steps compared.
    pub particle_steps: u64,
    /// Particle-steps in which the reference found a hit.
    pub collisions: u64,
    /// Particle-steps in which the reference found a hit and the accelerated path none: the
    /// collisions culling lost.
    pub misses: u64,
    /// Particle-steps in which the accelerated path found a hit and the reference none.
    pub extra: u64,
    /// Particle-steps whose position or velocity bits differ from the reference's.
    pub differ: u64,
    /// Bit differences in particle-steps where the reference found no hit (culling cannot
    /// explain those: it only ever skips exact tests).
    pub unexplained: u64,
}

impl Tally {
    /// Add `other`'s counts.
    pub fn add(&mut self, other: &Tally) {
        self.particle_steps += other.particle_steps;
        self.collisions += other.collisions;
        self.misses += other.misses;
        self.extra += other.extra;
        self.differ += other.differ;
        self.unexplained += other.unexplained;
    }

    /// Compare an accelerated result (`pos`, `vel`, `hits`) with the reference's from the
    /// same start. Returns the counts and the first differing particle, if any.
    #[must_use]
    pub fn compare(
        pos: &[Vec3],
        vel: &[Vec3],
        hits: &HitCounts,
        ref_pos: &[Vec3],
        ref_vel: &[Vec3],
        ref_hits: &HitCounts,
    ) -> (Tally, Option<usize>) {
        assert_eq!(pos.len(), ref_pos.len(), "position slices differ in length");
        assert_eq!(vel.len(), ref_vel.len(), "velocity slices differ in length");
        let mut t = Tally {
            particle_steps: pos.len() as u64,
            ..Tally::default()
        };
        let mut first = None;
        for i in 0..pos.len() {
            let (a, r) = (hits.collided(i), ref_hits.collided(i));
            t.collisions += u64::from(r);
            t.misses += u64::from(r && !a);
            t.extra += u64::from(a && !r);
            if !same_bits(pos[i], ref_pos[i]) || !same_bits(vel[i], ref_vel[i]) {
                t.differ += 1;
                t.unexplained += u64::from(!r);
                first.get_or_insert(i);
            }
        }
        (t, first)
    }
}

/// `Pipeline::step_with` into `hits` (reset to the particle count first).
pub fn accelerated_step<
    S: Scene,
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    dt: f32,
    hits: &mut HitCounts,
) -> Result<StepStats, StepError> {
    hits.reset(pos.len());
    pipeline.step_with(&mut Particles::new(pos, vel)?, dt, &(), hits)
}

/// `reference::step_with` into `hits` (reset to the particle count first).
pub fn reference_step<S: Scene + ?Sized>(
    scene: &S,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
    dt: f32,
    max_bounces: u32,
    hits: &mut HitCounts,
) -> Result<StepStats, StepError> {
    hits.reset(pos.len());
    reference::step_with(
        scene,
        &(),
        &mut Particles::new(pos, vel)?,
        dt,
        &Settings::default().with_max_bounces(max_bounces),
        &(),
        hits,
    )
}

/// Panic unless a step counted every one of its `n` particles exactly once.
pub fn assert_accounted(what: &str, n: usize, s: &StepStats) {
    assert_eq!(s.particles, n as u64, "{what}: particles counted {s:?}");
    assert_eq!(s.accounted(), s.particles, "{what}: categories {s:?}");
}
