//! Property test of the key soundness fact of the 5-D grid: a particle binned to a 5-D cell
//! stays inside that cell's cone for its whole straight-line motion.
//!
//! Guards: for random grid bounds (skewed cells included), direction windows (the full sphere
//! and windows around random, axis-aligned and vertical base directions, from very narrow to
//! the widest allowed), both conversions (`Precise`, `Fast`) and several grid dimensions (the
//! paper's 16x16x16 x 32x16, a narrow-direction 4x4x4 x 256x128, a coarse 2x2x2 x 2x1 and an
//! odd-sized 5x3x7 x 9x5), every particle whose position and velocity both get a cell has
//! `cone.contains(p + t v)` for `t` from 0 to far beyond the grid (up to 10^4 grid
//! diagonals), and `|p - apex| <= cone.far_distance(cell box)`, the two facts the pipeline's
//! culling bound rests on; and, for half-spaces of many orientations (tight ones included),
//! and spheres around the cell, that the particle approaches each at most at the rate
//! `Shape::approach_rate` reports for the cell, the fact the per-particle test of the 5-D
//! cells rests on.
//!
//! Cones with a half-angle of at least 90° (below π) are not convex; the pipeline never uses
//! them to cull (it falls back to the position bound, see `Cone::is_wide`), so containment is
//! not asserted for them; they are counted. A half-angle of π contains everything and is
//! checked like the others.
//!
//! Seeded: each grid runs 2,000 proptest cases from a fixed ChaCha seed.

use glam::Vec3;
use pentagrid::direction::Spherical;
use pentagrid::shape::{HalfSpace, Shape, Sphere};
use pentagrid::{Aabb, Conversion, DirectionWindow, Grid, PaperGrid};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::cell::Cell;
use std::f32::consts::{FRAC_PI_2, PI};
use std::marker::PhantomData;

const CASES: u32 = 2_000;

/// What a rate may be below the f64 approach: the few ulps by which an f32 unit vector is
/// not of length 1 (the pipeline's margin of `1e-5` of the travel covers far more).
const SLACK: f64 = 1.0e-6;

#[derive(Debug, Clone)]
enum Base {
    Random([f32; 3]),
    /// +Y (rising smoke) or -Y (falling rain).
    Vertical(bool),
    /// One of the six axis directions.
    Axis(u8),
}

impl Base {
    fn vector(&self) -> Vec3 {
        match self {
            Base::Random(v) => Vec3::from_array(*v),
            Base::Vertical(up) => {
                if *up {
                    Vec3::Y
                } else {
                    Vec3::NEG_Y
                }
            }
            Base::Axis(k) => axis(*k),
        }
    }
}

fn axis(k: u8) -> Vec3 {
    [
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::Z,
        Vec3::NEG_Z,
    ][k as usize % 6]
}

#[derive(Debug, Clone)]
struct Window {
    base: Base,
    /// `None`: the full sphere.
    halves: Option<(f32, f32)>,
}

#[derive(Debug, Clone)]
enum Direction {
    /// Angles in the window's frame, as fractions of the window's half-widths (so
    /// mostly inside it, the edges included).
    InWindow(f32, f32),
    /// Any direction (normalised from these components).
    Any([f32; 3]),
    /// Exactly along an axis.
    Axis(u8),
}

#[derive(Debug, Clone)]
struct Particle {
    /// Position as a fraction of the bounds on each axis.
    frac: [f32; 3],
    direction: Direction,
    /// Speed is `10^speed_exp`.
    speed_exp: f32,
}

#[derive(Debug, Clone)]
struct Case {
    min: [f32; 3],
    size: [f32; 3],
    window: Window,
    fast: bool,
    particles: Vec<Particle>,
}

fn nonzero3() -> impl Strategy<Value = [f32; 3]> {
    [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0]
        .prop_filter("non-degenerate", |v| Vec3::from_array(*v).length() > 1e-3)
}

fn base() -> impl Strategy<Value = Base> {
    prop_oneof![
        2 => nonzero3().prop_map(Base::Random),
        1 => any::<bool>().prop_map(Base::Vertical),
        1 => (0u8..6).prop_map(Base::Axis),
    ]
}

fn window() -> impl Strategy<Value = Window> {
    // Half-widths on a log scale, from 0.001 rad to the largest allowed.
    let az = (-3.0f32..=0.0).prop_map(|e| (PI * 10f32.powf(e)).min(PI));
    let el = (-3.0f32..=0.0).prop_map(|e| (FRAC_PI_2 * 10f32.powf(e)).min(FRAC_PI_2));
    prop_oneof![
        1 => base().prop_map(|base| Window { base, halves: None }),
        2 => (base(), az, el).prop_map(|(base, a, e)| Window { base, halves: Some((a, e)) }),
    ]
}

fn fraction() -> impl Strategy<Value = f32> {
    prop_oneof![8 => 0.0f32..1.0, 1 => Just(0.0f32), 1 => Just(0.999_999f32)]
}

fn particle() -> impl Strategy<Value = Particle> {
    let edge = prop_oneof![4 => -1.0f32..=1.0, 1 => Just(1.0f32), 1 => Just(-1.0f32)];
    let direction = prop_oneof![
        4 => (edge.clone(), edge).prop_map(|(a, e)| Direction::InWindow(a, e)),
        2 => nonzero3().prop_map(Direction::Any),
        1 => (0u8..6).prop_map(Direction::Axis),
    ];
    (
        [fraction(), fraction(), fraction()],
        direction,
        -3.0f32..3.0,
    )
        .prop_map(|(frac, direction, speed_exp)| Particle {
            frac,
            direction,
            speed_exp,
        })
}

fn case() -> impl Strategy<Value = Case> {
    (
        [-100.0f32..100.0, -100.0f32..100.0, -100.0f32..100.0],
        [-1.0f32..2.5, -1.0f32..2.5, -1.0f32..2.5],
        window(),
        any::<bool>(),
        prop::collection::vec(particle(), 1..12),
    )
        .prop_map(|(min, size_exp, window, fast, particles)| Case {
            min,
            size: size_exp.map(|e| 10f32.powf(e)),
            window,
            fast,
            particles,
        })
}

#[derive(Default)]
struct Counts {
    particles: Cell<u64>,
    binned: Cell<u64>,
    wide: Cell<u64>,
    points: Cell<u64>,
    windows: Cell<u64>,
    rates: Cell<u64>,
}

/// The six axes and directions tilted from `d` (unit) by growing angles, so that the rate
/// bounds are probed where they are tight.
fn normals_around(d: Vec3) -> Vec<Vec3> {
    let (b1, b2) = d.any_orthonormal_pair();
    let mut normals: Vec<Vec3> = (0..6).map(axis).collect();
    for tilt in [0.0f32, 0.05, 0.2, 0.5, 1.0, 3.0] {
        normals.push((d + b1 * tilt).normalize());
        normals.push((d - b2 * tilt).normalize());
    }
    normals
}

fn bump(c: &Cell<u64>, n: u64) {
    c.set(c.get() + n);
}

fn check<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    _grid: PhantomData<Grid<NX, NY, NZ, NU, NV>>,
    name: &str,
    seed: u8,
) {
    let config = Config {
        cases: CASES,
        rng_algorithm: RngAlgorithm::ChaCha,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    );
    let counts = Counts::default();
    let result = runner.run(&case(), |c| {
        let min = Vec3::from_array(c.min);
        let bounds = Aabb::new(min, min + Vec3::from_array(c.size));
        let base = c.window.base.vector();
        let window = match c.window.halves {
            None => DirectionWindow::full(base),
            Some((a, e)) => DirectionWindow::around(base, a, e),
        }
        .map_err(|e| TestCaseError::fail(format!("window: {e:?}")))?;
        bump(&counts.windows, u64::from(c.window.halves.is_some()));
        let conversion = if c.fast {
            Conversion::Fast
        } else {
            Conversion::Precise
        };
        let grid = Grid::<NX, NY, NZ, NU, NV>::new(bounds, window, conversion)
            .map_err(|e| TestCaseError::fail(format!("grid: {e:?}")))?;
        let diag = (bounds.max - bounds.min).length();
        for q in &c.particles {
            bump(&counts.particles, 1);
            let p = bounds.min + (bounds.max - bounds.min) * Vec3::from_array(q.frac);
            let u = match q.direction {
                Direction::InWindow(a, e) => window.frame().from_spherical(
                    Spherical {
                        azimuth: a * window.azimuth_half(),
                        elevation: e * window.elevation_half(),
                    },
                    Conversion::Precise,
                ),
                Direction::Any(v) => Vec3::from_array(v).normalize(),
                Direction::Axis(k) => axis(k),
            };
            let v = u * 10f32.powf(q.speed_exp);
            let (Some(pc), Some(dc)) = (grid.position_cell(p), grid.direction_cell(v)) else {
                continue;
            };
            bump(&counts.binned, 1);
            let key = Grid::<NX, NY, NZ, NU, NV>::key(pc, dc);
            let cone = grid.cone(key);
            let cell = grid.cell_box(pc);
            prop_assert!(
                cone.apex.is_finite() && cone.axis.is_finite(),
                "non-finite cone {cone:?} for cell {pc} x {dc}"
            );
            prop_assert!(cell.contains(p), "p={p:?} is outside its cell box {cell:?}");
            let far = cone.far_distance(&cell);
            let reach = (p - cone.apex).length();
            prop_assert!(
                reach <= far * (1.0 + 1e-6),
                "|p - apex| = {reach} > far_distance {far}: p={p:?} cone={cone:?}"
            );
            // The approach rate a half-space reports for the cell's directions bounds how
            // fast this particle closes its signed distance: `-n · u <= w` for every normal
            // (the axes, the particle's own reverse direction and normals tilted from it, so
            // that the bound is probed where it is tight), with the unit `u` in f64.
            let unit = v.as_dvec3().normalize();
            for n in normals_around(-u) {
                let Ok(plane) = HalfSpace::new(Vec3::ZERO, n) else {
                    continue;
                };
                let w = plane.approach_rate(&cell, cone.axis, cone.half_angle);
                let approach = -plane.normal().as_dvec3().normalize().dot(unit);
                bump(&counts.rates, 1);
                prop_assert!(
                    (0.0..=1.0).contains(&w) && approach <= f64::from(w) + SLACK,
                    "approach {approach} above the rate {w}: n={n:?} v={v:?} cell {pc} x {dc} \
                     cone={cone:?}"
                );
            }
            // A sphere's rate: the particle closes on the tangent plane at the sphere's point
            // nearest it at most at `w`, i.e. `(c - p) · u / |c - p| <= w`, for spheres in
            // every direction from the cell, just outside its bounding ball and further.
            let half = cell.half_extents().length();
            for (j, n) in normals_around(u).into_iter().enumerate() {
                let far = half * [1.001, 1.1, 2.0, 10.0][j % 4];
                let c = cell.center() + n * far;
                let Ok(sphere) = Sphere::new(c, half * 0.5) else {
                    continue;
                };
                let w = sphere.approach_rate(&cell, cone.axis, cone.half_angle);
                let to_c = (c.as_dvec3() - p.as_dvec3()).normalize();
                let approach = to_c.dot(unit);
                bump(&counts.rates, 1);
                prop_assert!(
                    (0.0..=1.0).contains(&w) && approach <= f64::from(w) + SLACK,
                    "sphere approach {approach} above the rate {w}: c={c:?} p={p:?} v={v:?} \
                     cell {pc} x {dc} cone={cone:?}"
                );
            }
            if cone.is_wide() && cone.half_angle < PI {
                bump(&counts.wide, 1);
                continue;
            }
            // Travelled lengths from 0 to 10^4 grid diagonals, four per decade.
            let speed = v.length();
            for k in 0..=41 {
                let travel = if k == 0 {
                    0.0
                } else {
                    diag * 10f32.powf((k - 1) as f32 * 0.25 - 6.0)
                };
                let t = travel / speed;
                let x = p + v * t;
                bump(&counts.points, 1);
                prop_assert!(
                    cone.contains(x),
                    "left the cone after t={t} (travel {travel}): p={p:?} v={v:?} x={x:?} \
                     cell {pc} x {dc} cone={cone:?} angle from axis {} rad",
                    (x - cone.apex).angle_between(cone.axis)
                );
            }
        }
        Ok(())
    });
    println!(
        "{name}: {CASES} cases ({} with a windowed direction range), {} particles, {} binned \
         to a 5-D cell, {} in wide cones, {} points checked inside their cone, {} approach \
         rates checked",
        counts.windows.get(),
        counts.particles.get(),
        counts.binned.get(),
        counts.wide.get(),
        counts.points.get(),
        counts.rates.get()
    );
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    // The property must have been exercised, not skipped.
    assert!(
        counts.binned.get() > u64::from(CASES),
        "{name}: too few binned particles"
    );
}

#[test]
fn paper_grid_cones_contain_their_particles() {
    check(PhantomData::<PaperGrid>, "16x16x16 x 32x16 (PaperGrid)", 1);
}

#[test]
fn narrow_direction_grid_cones_contain_their_particles() {
    check(PhantomData::<Grid<4, 4, 4, 256, 128>>, "4x4x4 x 256x128", 2);
}

#[test]
fn coarse_grid_cones_contain_their_particles() {
    check(PhantomData::<Grid<2, 2, 2, 2, 1>>, "2x2x2 x 2x1", 3);
}

#[test]
fn odd_sized_grid_cones_contain_their_particles() {
    check(PhantomData::<Grid<5, 3, 7, 9, 5>>, "5x3x7 x 9x5", 4);
}
