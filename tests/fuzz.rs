//! Fuzzing the public step API with proptest: arbitrary particles (NaN, infinite, huge,
//! denormal and signed-zero components included), scenes of every kind of `AnyShape` (none,
//! one, or a mixture of up to eight), grids (four dimension sets, random bounds, full and
//! partial direction windows, both conversions), settings (sampled with 1 to 64 rays and any
//! error factor, conservative; 1 to 8 bounces; nearest shortcut on or off), table
//! capacities down to zero, and time steps from 1e-30 to 100 (and invalid ones).
//!
//! Properties, every step of every case:
//! - no panic; an invalid `dt` is `StepError::InvalidDt` and changes nothing;
//! - `stats.particles` is the particle count and `stats.accounted() == stats.particles`,
//!   for the pipeline and for the reference;
//! - no NaN appears in a particle that was finite (position and velocity, both paths),
//!   including particles whose position, speed or travel is within a factor 1024 of
//!   `f32::MAX`, where `v dt`, the response's `v · n` or the push-out after a hit can
//!   overflow (the core then stops the particle at its last finite point; see
//!   `extremes::overflowing_values_never_produce_nan`); those particle-steps are counted and
//!   printed;
//! - conservative culling: the pipeline's bits and collided particles are the reference's;
//!   sampled: every particle whose bits differ is one the reference saw collide.
//!
//! Seeded (fixed ChaCha seed), so every run tries the same inputs. The number of cases is
//! `PENTAGRID_FUZZ_CASES` (default 512); see `docs/robustness.md`, "Fuzzing", for a long run.

use glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Capsule, Cuboid, Cylinder, HalfSpace, Obb, Sphere};
use pentagrid::{
    Aabb, Collider, Conversion, Culling, DirectionWindow, Grid, Pipeline, Response, Settings,
    StepError,
};
use pentagrid_tests::{accelerated_step, reference_step, same_bits, HeapStorage, HitCounts, Tally};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::cell::Cell;
use std::f32::consts::{FRAC_PI_2, PI};
use std::time::Instant;

const DEFAULT_CASES: u32 = 512;

fn cases() -> u32 {
    match std::env::var("PENTAGRID_FUZZ_CASES") {
        Ok(s) => s
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("PENTAGRID_FUZZ_CASES={s:?} is not a number")),
        Err(_) => DEFAULT_CASES,
    }
}

/// A float as a particle component: mostly ordinary, sometimes anything at all.
fn component(scale: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        12 => -scale..scale,
        2 => prop::num::f32::ANY,
        2 => prop::sample::select(vec![
            0.0,
            -0.0,
            f32::from_bits(1),
            -f32::from_bits(1),
            f32::MIN_POSITIVE,
            1e-30,
            1e30,
            -1e30,
            f32::MAX,
            -f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
        ]),
    ]
}

fn vec3(lo: f32, hi: f32) -> impl Strategy<Value = Vec3> {
    [lo..hi, lo..hi, lo..hi].prop_map(Vec3::from_array)
}

/// Log-uniform in `[10^lo, 10^hi]`.
fn log(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    (lo..=hi).prop_map(|e| 10f32.powf(e))
}

fn shape() -> impl Strategy<Value = AnyShape> {
    let c = || vec3(-12.0, 12.0);
    let h = || [log(-4.0, 0.7), log(-4.0, 0.7), log(-4.0, 0.7)].prop_map(Vec3::from_array);
    let q = [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0]
        .prop_map(|[x, y, z, w]| Quat::from_xyzw(x, y, z, w));
    prop_oneof![
        (c(), log(-3.0, 0.7)).prop_filter_map("sphere", |(c, r)| Sphere::new(c, r)
            .ok()
            .map(AnyShape::Sphere)),
        (c(), vec3(-1.0, 1.0)).prop_filter_map("plane", |(p, n)| HalfSpace::new(p, n)
            .ok()
            .map(AnyShape::HalfSpace)),
        (c(), h()).prop_filter_map("cuboid", |(c, h)| Cuboid::new(c, h)
            .ok()
            .map(AnyShape::Cuboid)),
        (c(), h(), q).prop_filter_map("obb", |(c, h, q)| Obb::oriented(c, h, q)
            .ok()
            .map(AnyShape::Obb)),
        (c(), vec3(-5.0, 5.0), log(-3.0, 0.5)).prop_filter_map("capsule", |(a, d, r)| {
            Capsule::new(a, a + d, r).ok().map(AnyShape::Capsule)
        }),
        (c(), vec3(-5.0, 5.0), log(-3.0, 0.5)).prop_filter_map("cylinder", |(a, d, r)| {
            Cylinder::new(a, a + d, r).ok().map(AnyShape::Cylinder)
        }),
    ]
}

fn collider() -> impl Strategy<Value = Collider<AnyShape>> {
    (
        shape(),
        0.0f32..=1.0,
        prop_oneof![Just(0.0f32), 0.0f32..2.0],
    )
        .prop_map(|(s, e, mu)| Collider::new(s, Response::new(e, mu).unwrap()))
}

#[derive(Debug, Clone, Copy)]
enum Dims {
    /// 4x4x4 x 8x4.
    Small,
    /// 8x8x8 x 16x8.
    Medium,
    /// 1x1x1 x 1x1: one cell of everything.
    One,
    /// 3x5x2 x 7x3.
    Odd,
}

#[derive(Debug, Clone)]
struct GridSpec {
    dims: Dims,
    min: Vec3,
    size: Vec3,
    base: Vec3,
    /// `None`: the whole sphere.
    halves: Option<(f32, f32)>,
    fast: bool,
}

fn grid_spec() -> impl Strategy<Value = GridSpec> {
    let dims = prop_oneof![
        Just(Dims::Small),
        Just(Dims::Medium),
        Just(Dims::One),
        Just(Dims::Odd)
    ];
    let halves = prop_oneof![
        Just(None),
        (log(-3.0, 0.0), log(-3.0, 0.0))
            .prop_map(|(a, e)| Some(((PI * a).min(PI), (FRAC_PI_2 * e).min(FRAC_PI_2)))),
    ];
    (
        dims,
        vec3(-14.0, 0.0),
        [log(-1.0, 1.5), log(-1.0, 1.5), log(-1.0, 1.5)].prop_map(Vec3::from_array),
        vec3(-1.0, 1.0).prop_filter("base", |b| b.length() > 1e-3),
        halves,
        any::<bool>(),
    )
        .prop_map(|(dims, min, size, base, halves, fast)| GridSpec {
            dims,
            min,
            size,
            base,
            halves,
            fast,
        })
}

fn settings() -> impl Strategy<Value = Settings> {
    let culling = prop_oneof![
        Just(Culling::Conservative),
        (1u32..=64, prop_oneof![Just(0.0f32), 0.0f32..0.99])
            .prop_map(|(rays, error_factor)| Culling::Sampled { rays, error_factor }),
    ];
    (culling, 1u32..=8, any::<bool>())
        .prop_map(|(c, b, n)| Settings::new(c, b).unwrap().with_nearest_shortcut(n))
}

fn dt() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => log(-4.0, 0.0),
        1 => prop::sample::select(vec![1.0 / 60.0, 1e-30, f32::from_bits(1), 10.0, 100.0]),
        1 => prop::sample::select(vec![0.0, -0.0, -1.0, f32::NAN, f32::INFINITY, -f32::INFINITY]),
    ]
}

#[derive(Debug, Clone)]
struct Case {
    scene: Vec<Collider<AnyShape>>,
    grid: GridSpec,
    settings: Settings,
    /// Cell-table slots and pool entries.
    capacity: (usize, usize),
    particles: Vec<(Vec3, Vec3)>,
    dts: Vec<f32>,
}

fn case() -> impl Strategy<Value = Case> {
    let particle = (
        [component(16.0), component(16.0), component(16.0)].prop_map(Vec3::from_array),
        [component(200.0), component(200.0), component(200.0)].prop_map(Vec3::from_array),
    );
    (
        prop::collection::vec(collider(), 0..=8),
        grid_spec(),
        settings(),
        (
            prop::sample::select(vec![0usize, 1, 16, 4096]),
            prop::sample::select(vec![0usize, 1, 64, 8192]),
        ),
        prop::collection::vec(particle, 1..=96),
        prop::collection::vec(dt(), 1..=4),
    )
        .prop_map(|(scene, grid, settings, capacity, particles, dts)| Case {
            scene,
            grid,
            settings,
            capacity,
            particles,
            dts,
        })
}

#[derive(Default)]
struct Counts {
    cases: Cell<u64>,
    conservative: Cell<u64>,
    steps: Cell<u64>,
    invalid_dt: Cell<u64>,
    particle_steps: Cell<u64>,
    non_finite: Cell<u64>,
    overflowing: Cell<u64>,
    collisions: Cell<u64>,
    sampled_misses: Cell<u64>,
}

fn bump(c: &Cell<u64>, n: u64) {
    c.set(c.get() + n);
}

fn finite(p: Vec3, v: Vec3) -> bool {
    p.is_finite() && v.is_finite()
}

/// Whether the particle is near the `f32` limit: its position, speed or travel within a
/// factor 1024 of `f32::MAX` (or beyond), where `v dt`, `v · n` or the push-out
/// `x + n skin(x)` can overflow.
fn overflows(p: Vec3, v: Vec3, dt: f32) -> bool {
    let limit = f64::from(f32::MAX) / 1024.0;
    let speed = v.as_dvec3().length();
    f64::from(p.abs().max_element()) >= limit || speed >= limit || speed * f64::from(dt) >= limit
}

fn check<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    c: &Case,
    counts: &Counts,
) -> Result<(), TestCaseError> {
    let bounds = Aabb::new(c.grid.min, c.grid.min + c.grid.size);
    let window = match c.grid.halves {
        None => DirectionWindow::full(c.grid.base),
        Some((a, e)) => DirectionWindow::around(c.grid.base, a, e),
    }
    .map_err(|e| TestCaseError::fail(format!("window: {e:?}")))?;
    let conversion = if c.grid.fast {
        Conversion::Fast
    } else {
        Conversion::Precise
    };
    let grid = Grid::<NX, NY, NZ, NU, NV>::new(bounds, window, conversion)
        .map_err(|e| TestCaseError::fail(format!("grid: {e:?}")))?;
    let scene: &[Collider<AnyShape>] = &c.scene;
    let mut storage = HeapStorage::new(
        Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS,
        c.capacity.0,
        c.capacity.1,
    );
    let mut pipeline = Pipeline::new(grid, scene, c.settings, storage.as_storage())
        .map_err(|e| TestCaseError::fail(format!("pipeline: {e:?}")))?;
    let conservative = c.settings.culling() == Culling::Conservative;
    let bounces = c.settings.max_bounces();
    bump(&counts.cases, 1);
    bump(&counts.conservative, u64::from(conservative));
    let n = c.particles.len();
    let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = c.particles.iter().copied().unzip();
    let (mut hits, mut ref_hits) = (HitCounts::default(), HitCounts::default());
    for (step, &dt) in c.dts.iter().enumerate() {
        let (p0, v0) = (pos.clone(), vel.clone());
        let (mut ap, mut av) = (pos.clone(), vel.clone());
        let stepped = accelerated_step(&mut pipeline, &mut ap, &mut av, dt, &mut hits);
        let reference = reference_step(scene, &mut pos, &mut vel, dt, bounces, &mut ref_hits);
        if !(dt.is_finite() && dt > 0.0) {
            bump(&counts.invalid_dt, 1);
            prop_assert_eq!(stepped.unwrap_err(), StepError::InvalidDt);
            prop_assert_eq!(reference.unwrap_err(), StepError::InvalidDt);
            for i in 0..n {
                prop_assert!(same_bits(ap[i], p0[i]) && same_bits(av[i], v0[i]));
                prop_assert!(same_bits(pos[i], p0[i]) && same_bits(vel[i], v0[i]));
            }
            continue;
        }
        let s = stepped.map_err(|e| TestCaseError::fail(format!("step {step}: {e:?}")))?;
        let r = reference.map_err(|e| TestCaseError::fail(format!("reference: {e:?}")))?;
        bump(&counts.steps, 1);
        bump(&counts.particle_steps, n as u64);
        bump(&counts.collisions, ref_hits.count() as u64);
        prop_assert_eq!(s.particles, n as u64, "step {}: {:?}", step, s);
        prop_assert_eq!(s.accounted(), s.particles, "step {}: {:?}", step, s);
        prop_assert_eq!(r.particles, n as u64);
        prop_assert_eq!(r.accounted(), r.particles, "reference: {:?}", r);
        for i in 0..n {
            if !finite(p0[i], v0[i]) {
                bump(&counts.non_finite, 1);
                continue;
            }
            if overflows(p0[i], v0[i], dt) {
                bump(&counts.overflowing, 1);
            }
            for (what, p, v) in [("pipeline", ap[i], av[i]), ("reference", pos[i], vel[i])] {
                prop_assert!(
                    !p.is_nan() && !v.is_nan(),
                    "step {}, {}: NaN from finite particle #{} p={:?} v={:?} dt={}: p={:?} v={:?}",
                    step,
                    what,
                    i,
                    p0[i],
                    v0[i],
                    dt,
                    p,
                    v
                );
            }
        }
        let (t, first) = Tally::compare(&ap, &av, &hits, &pos, &vel, &ref_hits);
        if conservative {
            if let Some(i) = first {
                return Err(TestCaseError::fail(format!(
                    "step {step}: conservative differs from the reference at #{i}: from p={:?} \
                     v={:?} dt={dt}: accelerated p={:?} v={:?} (hit {}), reference p={:?} \
                     v={:?} (hit {}); {t:?}",
                    p0[i],
                    v0[i],
                    ap[i],
                    av[i],
                    hits.collided(i),
                    pos[i],
                    vel[i],
                    ref_hits.collided(i)
                )));
            }
            prop_assert_eq!((t.misses, t.extra), (0, 0));
        } else {
            prop_assert_eq!(t.unexplained, 0, "step {}: {:?}", step, t);
            bump(&counts.sampled_misses, t.misses);
            // Continue from the reference's state (already in `pos`, `vel`).
        }
    }
    Ok(())
}

#[test]
fn step_api_never_panics_counts_everything_and_conservative_never_misses() {
    let cases = cases();
    let config = Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        failure_persistence: None,
        max_global_rejects: cases.saturating_mul(64).max(1024),
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[0x5e; 32]),
    );
    let counts = Counts::default();
    let start = Instant::now();
    let result = runner.run(&case(), |c| match c.grid.dims {
        Dims::Small => check::<4, 4, 4, 8, 4>(&c, &counts),
        Dims::Medium => check::<8, 8, 8, 16, 8>(&c, &counts),
        Dims::One => check::<1, 1, 1, 1, 1>(&c, &counts),
        Dims::Odd => check::<3, 5, 2, 7, 3>(&c, &counts),
    });
    eprintln!(
        "fuzz: {cases} cases asked, {} inputs tried ({} conservative), {} steps ({} with an \
         invalid dt), {} particle-steps ({} non-finite, {} near f32::MAX), {} \
         collisions (reference), {} sampled misses; {:.1} s",
        counts.cases.get(),
        counts.conservative.get(),
        counts.steps.get(),
        counts.invalid_dt.get(),
        counts.particle_steps.get(),
        counts.non_finite.get(),
        counts.overflowing.get(),
        counts.collisions.get(),
        counts.sampled_misses.get(),
        start.elapsed().as_secs_f64()
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(counts.cases.get() >= u64::from(cases));
    assert!(counts.collisions.get() > 0 && counts.conservative.get() > 0);
}
