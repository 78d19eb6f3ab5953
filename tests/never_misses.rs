//! Conservative culling never misses a collision: over more than ten million particle-steps
//! in six scenes built to stress the culling bounds, `Pipeline::step` in conservative mode —
//! with both `Conversion`s, the nearest-object shortcut on and off — gives exactly the
//! reference's bits (`reference::step`) and the same set of collided particles, every step.
//!
//! Method: each round aims fresh particles at features of the scene's objects (surface points,
//! tangent lines, box edges and corners, cylinder rims, capsule caps, thin plates), with
//! speeds from 1e-3 to 1e3 units/s, so that the step's segment ends just short of the feature,
//! just past it, or far beyond (tunnelling through thin objects); a fifth of the particles
//! start anywhere and head anywhere, for the culling to cull. Every step, the state is
//! copied, the four pipelines and the reference step it, their collided-particle sets (from
//! hit events) and bits are compared, and the run continues from the reference's state.
//! Particles keep bouncing for several steps; two scenes add gravity between steps.
//!
//! Scenes: (1) spheres of radius 0.05 to 3 over a ground plane, mostly grazed; (2) thin axis
//! and oriented plates (thickness 1e-3 to 1e-2) crossed by fast particles; (3) boxes and
//! oriented boxes hit at their edges and corners; (4) capsules and cylinders (rims, caps,
//! sides); (5) a closed elastic room with spheres and boxes inside, gravity, up to 8 bounces
//! per step; (6) a mixture of everything, larger than the grid's bounds, seen through a
//! partial direction window (particles outside the bounds and the window included).
//!
//! The scenes run two at a time on a 2-thread pool. Run with `--nocapture` to see the
//! totals: per scene and configuration (`P`/`F`: `Precise`/`Fast`, `+n`/`-n`: nearest
//! shortcut on/off) the particle-steps, the reference's collisions, the misses, and the
//! particles moved without an exact test (`far` + `culled`), tested against their nearest
//! object only, and sent to every object (`fallbacks`).

use glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Capsule, Cuboid, Cylinder, HalfSpace, Obb, Sphere};
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, Grid, Pipeline, Response, Settings, StepStats,
};
use pentagrid_tests::{
    accelerated_step, assert_accounted, log_uniform, random_rotation, reference_step, unit_vector,
    HeapStorage, HitCounts, Rng, Tally,
};
use rayon::prelude::*;
use std::time::Instant;

/// A geometric description of an object, kept to aim particles at its features.
#[derive(Debug, Clone, Copy)]
enum Body {
    Sphere { c: Vec3, r: f32 },
    Plane { p: Vec3, n: Vec3 },
    Cuboid { c: Vec3, h: Vec3 },
    Obb { c: Vec3, h: Vec3, q: Quat },
    Capsule { a: Vec3, b: Vec3, r: f32 },
    Cylinder { a: Vec3, b: Vec3, r: f32 },
}

impl Body {
    fn shape(&self) -> AnyShape {
        match *self {
            Body::Sphere { c, r } => AnyShape::Sphere(Sphere::new(c, r).unwrap()),
            Body::Plane { p, n } => AnyShape::HalfSpace(HalfSpace::new(p, n).unwrap()),
            Body::Cuboid { c, h } => AnyShape::Cuboid(Cuboid::new(c, h).unwrap()),
            Body::Obb { c, h, q } => AnyShape::Obb(Obb::oriented(c, h, q).unwrap()),
            Body::Capsule { a, b, r } => AnyShape::Capsule(Capsule::new(a, b, r).unwrap()),
            Body::Cylinder { a, b, r } => AnyShape::Cylinder(Cylinder::new(a, b, r).unwrap()),
        }
    }

    /// A point on the surface and the outward normal there (for edges and corners, the
    /// normalised sum of the faces' normals).
    fn feature(&self, rng: &mut Rng) -> (Vec3, Vec3) {
        match *self {
            Body::Sphere { c, r } => {
                let n = unit_vector(rng);
                (c + n * r, n)
            }
            Body::Plane { p, n } => {
                let n = n.normalize();
                let (t1, t2) = n.any_orthonormal_pair();
                (p + t1 * rng.symmetric(8.0) + t2 * rng.symmetric(8.0), n)
            }
            Body::Cuboid { c, h } => {
                let (l, n) = box_feature(rng, h);
                (c + l, n)
            }
            Body::Obb { c, h, q } => {
                let (l, n) = box_feature(rng, h);
                (c + q * l, (q * n).normalize())
            }
            Body::Capsule { a, b, r } => {
                let axis = (b - a).normalize_or(Vec3::Y);
                let (t1, t2) = axis.any_orthonormal_pair();
                if rng.unit() < 0.5 {
                    // Side.
                    let phi = rng.range(0.0, core::f32::consts::TAU);
                    let n = t1 * phi.cos() + t2 * phi.sin();
                    (a + (b - a) * rng.unit() + n * r, n)
                } else {
                    // A cap (a hemisphere around an end point).
                    let (end, out) = if rng.unit() < 0.5 {
                        (a, -axis)
                    } else {
                        (b, axis)
                    };
                    let mut n = unit_vector(rng);
                    if n.dot(out) < 0.0 {
                        n -= out * (2.0 * n.dot(out));
                    }
                    (end + n * r, n)
                }
            }
            Body::Cylinder { a, b, r } => {
                let axis = (b - a).normalize_or(Vec3::Y);
                let (t1, t2) = axis.any_orthonormal_pair();
                let phi = rng.range(0.0, core::f32::consts::TAU);
                let radial = t1 * phi.cos() + t2 * phi.sin();
                match rng.next_u64() % 3 {
                    0 => (a + (b - a) * rng.unit() + radial * r, radial),
                    1 => {
                        // A rim: the edge between the side and a cap.
                        let (end, out) = if rng.unit() < 0.5 {
                            (a, -axis)
                        } else {
                            (b, axis)
                        };
                        (end + radial * r, (radial + out).normalize())
                    }
                    _ => {
                        let (end, out) = if rng.unit() < 0.5 {
                            (a, -axis)
                        } else {
                            (b, axis)
                        };
                        (end + radial * (r * rng.unit().sqrt()), out)
                    }
                }
            }
        }
    }
}

/// A corner (a third of the time), a point on an edge (a third) or on a face of the box of
/// half-extents `h` centred at the origin, and its outward normal.
fn box_feature(rng: &mut Rng, h: Vec3) -> (Vec3, Vec3) {
    let sign = |rng: &mut Rng| if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    let s = Vec3::new(sign(rng), sign(rng), sign(rng));
    let mut l = s * h;
    let mut n = s;
    // 0 free axes: a corner; 1: a point on an edge; 2: a point on a face.
    let free = (rng.next_u64() % 3) as usize;
    let first = (rng.next_u64() % 3) as usize;
    for k in 0..free {
        let axis = (first + k) % 3;
        l[axis] = rng.symmetric(h[axis]);
        n[axis] = 0.0;
    }
    (l, n.normalize())
}

/// How particles are aimed at a scene's features.
#[derive(Debug, Clone, Copy)]
struct Aim {
    /// Share of particles sent along a tangent of the surface (grazing).
    grazing: f32,
    /// Speed range (log-uniform), units per second.
    speed: (f32, f32),
}

/// One particle aimed at a feature of `body`: it starts outside the feature (along a random
/// direction on its outer side) and heads at it, its step ending just short of it, just past
/// it, or anywhere up to three times beyond. Grazing particles move along a tangent that
/// passes within a tiny distance of the feature, inside or outside.
fn aimed(rng: &mut Rng, body: &Body, aim: &Aim, dt: f32) -> (Vec3, Vec3) {
    let (x, n) = body.feature(rng);
    let speed = log_uniform(rng, aim.speed.0, aim.speed.1);
    let travel = speed * dt;
    let scale = x.abs().max_element().max(1.0);
    // How far from the feature the line passes: exactly through it, or off by 1e-7 to 1e-2
    // of the coordinate scale (either side).
    let offset = if rng.unit() < 0.25 {
        0.0
    } else {
        scale * 10f32.powf(rng.range(-7.0, -2.0)) * if rng.unit() < 0.5 { -1.0 } else { 1.0 }
    };
    let f = match rng.next_u64() % 4 {
        0 => 1.0 - 10f32.powf(rng.range(-6.0, -1.0)),
        1 => 1.0 + 10f32.powf(rng.range(-6.0, -1.0)),
        _ => rng.range(0.0, 3.0),
    };
    if rng.unit() < aim.grazing {
        let (t1, t2) = n.any_orthonormal_pair();
        let phi = rng.range(0.0, core::f32::consts::TAU);
        let u = t1 * phi.cos() + t2 * phi.sin();
        let through = x + n * offset;
        (through - u * (travel * f), u * speed)
    } else {
        let mut o = unit_vector(rng);
        if o.dot(n) < 0.0 {
            o -= n * (2.0 * o.dot(n));
        }
        let o = (o + n * 0.05).normalize_or(n);
        let (t1, _) = o.any_orthonormal_pair();
        let through = x + t1 * offset;
        (through + o * (travel * f), -o * speed)
    }
}

/// A test scene: its bodies, responses, how particles are aimed, and its run parameters.
struct Case {
    name: &'static str,
    bodies: Vec<Body>,
    responses: Vec<Response>,
    aim: Aim,
    gravity: Vec3,
    bounces: u32,
    bounds: Aabb,
    window: (Vec3, Option<(f32, f32)>),
    dt: f32,
}

impl Case {
    fn colliders(&self) -> Vec<Collider<AnyShape>> {
        self.bodies
            .iter()
            .zip(&self.responses)
            .map(|(b, r)| Collider::new(b.shape(), *r))
            .collect()
    }
}

fn response(rng: &mut Rng) -> Response {
    Response::new(rng.range(0.2, 1.0), 0.3 * rng.unit()).unwrap()
}

fn responses(rng: &mut Rng, n: usize) -> Vec<Response> {
    (0..n).map(|_| response(rng)).collect()
}

fn random_point(rng: &mut Rng, half: Vec3) -> Vec3 {
    Vec3::new(
        rng.symmetric(half.x),
        rng.symmetric(half.y),
        rng.symmetric(half.z),
    )
}

fn ground() -> Body {
    Body::Plane {
        p: Vec3::new(0.0, -8.0, 0.0),
        n: Vec3::Y,
    }
}

fn bounds() -> Aabb {
    Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0))
}

fn spheres(rng: &mut Rng) -> Case {
    let mut bodies: Vec<Body> = (0..14)
        .map(|_| Body::Sphere {
            c: random_point(rng, Vec3::new(7.0, 6.0, 7.0)),
            r: log_uniform(rng, 0.05, 3.0),
        })
        .collect();
    bodies.push(ground());
    Case {
        name: "grazed spheres",
        responses: responses(rng, bodies.len()),
        bodies,
        aim: Aim {
            grazing: 0.7,
            speed: (1e-3, 1e3),
        },
        gravity: Vec3::ZERO,
        bounces: 4,
        bounds: bounds(),
        window: (Vec3::Y, None),
        dt: 1.0 / 60.0,
    }
}

fn thin_plates(rng: &mut Rng) -> Case {
    let mut bodies = Vec::new();
    for i in 0..12 {
        let mut h = Vec3::new(
            log_uniform(rng, 0.3, 3.0),
            log_uniform(rng, 0.3, 3.0),
            log_uniform(rng, 0.3, 3.0),
        );
        h[i % 3] = log_uniform(rng, 5e-4, 5e-3);
        let c = random_point(rng, Vec3::splat(7.0));
        bodies.push(if i % 2 == 0 {
            Body::Cuboid { c, h }
        } else {
            Body::Obb {
                c,
                h,
                q: random_rotation(rng),
            }
        });
    }
    Case {
        name: "thin plates",
        responses: responses(rng, bodies.len()),
        bodies,
        aim: Aim {
            grazing: 0.2,
            speed: (1.0, 1e3),
        },
        gravity: Vec3::ZERO,
        bounces: 4,
        bounds: bounds(),
        window: (Vec3::X, None),
        dt: 1.0 / 60.0,
    }
}

fn edges_and_corners(rng: &mut Rng) -> Case {
    let mut bodies = Vec::new();
    for i in 0..12 {
        let h = Vec3::new(
            log_uniform(rng, 0.1, 2.0),
            log_uniform(rng, 0.1, 2.0),
            log_uniform(rng, 0.1, 2.0),
        );
        let c = random_point(rng, Vec3::splat(7.0));
        bodies.push(if i % 2 == 0 {
            Body::Cuboid { c, h }
        } else {
            Body::Obb {
                c,
                h,
                q: random_rotation(rng),
            }
        });
    }
    bodies.push(ground());
    Case {
        name: "box edges and corners",
        responses: responses(rng, bodies.len()),
        bodies,
        aim: Aim {
            grazing: 0.3,
            speed: (1e-3, 300.0),
        },
        gravity: Vec3::ZERO,
        bounces: 4,
        bounds: bounds(),
        window: (Vec3::NEG_Y, None),
        dt: 1.0 / 60.0,
    }
}

fn capsules_and_cylinders(rng: &mut Rng) -> Case {
    let mut bodies = Vec::new();
    for i in 0..12 {
        let a = random_point(rng, Vec3::splat(7.0));
        let b = a + unit_vector(rng) * log_uniform(rng, 0.05, 4.0);
        let r = log_uniform(rng, 0.02, 1.5);
        bodies.push(if i % 2 == 0 {
            Body::Capsule { a, b, r }
        } else {
            Body::Cylinder { a, b, r }
        });
    }
    bodies.push(ground());
    Case {
        name: "capsules and cylinders",
        responses: responses(rng, bodies.len()),
        bodies,
        aim: Aim {
            grazing: 0.4,
            speed: (1e-3, 1e3),
        },
        gravity: Vec3::ZERO,
        bounces: 4,
        bounds: bounds(),
        window: (Vec3::new(1.0, 2.0, 3.0), None),
        dt: 1.0 / 60.0,
    }
}

fn bouncing_room(rng: &mut Rng) -> Case {
    let mut bodies = Vec::new();
    for (p, n) in [
        (Vec3::new(0.0, -9.0, 0.0), Vec3::Y),
        (Vec3::new(0.0, 9.0, 0.0), Vec3::NEG_Y),
        (Vec3::new(-9.0, 0.0, 0.0), Vec3::X),
        (Vec3::new(9.0, 0.0, 0.0), Vec3::NEG_X),
        (Vec3::new(0.0, 0.0, -9.0), Vec3::Z),
        (Vec3::new(0.0, 0.0, 9.0), Vec3::NEG_Z),
    ] {
        bodies.push(Body::Plane { p, n });
    }
    for _ in 0..5 {
        bodies.push(Body::Sphere {
            c: random_point(rng, Vec3::splat(6.0)),
            r: log_uniform(rng, 0.3, 2.0),
        });
        bodies.push(Body::Cuboid {
            c: random_point(rng, Vec3::splat(6.0)),
            h: Vec3::new(
                log_uniform(rng, 0.2, 1.5),
                log_uniform(rng, 0.2, 1.5),
                log_uniform(rng, 0.2, 1.5),
            ),
        });
    }
    let elastic = Response::new(1.0, 0.0).unwrap();
    Case {
        name: "elastic room, many bounces",
        responses: vec![elastic; bodies.len()],
        bodies,
        aim: Aim {
            grazing: 0.2,
            speed: (1.0, 600.0),
        },
        gravity: Vec3::new(0.0, -9.81, 0.0),
        bounces: 8,
        bounds: bounds(),
        window: (Vec3::Y, None),
        dt: 1.0 / 30.0,
    }
}

fn mixture(rng: &mut Rng) -> Case {
    let mut bodies = Vec::new();
    for i in 0..18 {
        let c = random_point(rng, Vec3::splat(12.0));
        let h = Vec3::new(
            log_uniform(rng, 0.05, 2.0),
            log_uniform(rng, 0.05, 2.0),
            log_uniform(rng, 0.05, 2.0),
        );
        bodies.push(match i % 6 {
            0 => Body::Sphere {
                c,
                r: log_uniform(rng, 0.05, 2.5),
            },
            1 => Body::Cuboid { c, h },
            2 => Body::Obb {
                c,
                h,
                q: random_rotation(rng),
            },
            3 => Body::Capsule {
                a: c,
                b: c + unit_vector(rng) * 2.0,
                r: h.x,
            },
            4 => Body::Cylinder {
                a: c,
                b: c + unit_vector(rng) * 2.0,
                r: h.y,
            },
            _ => {
                // A wall facing the centre, its solid side beyond 10.5 units.
                let n = unit_vector(rng);
                Body::Plane { p: n * -10.5, n }
            }
        });
    }
    bodies.push(ground());
    Case {
        name: "mixture beyond the bounds, partial window",
        responses: responses(rng, bodies.len()),
        bodies,
        aim: Aim {
            grazing: 0.4,
            speed: (1e-2, 500.0),
        },
        gravity: Vec3::new(0.0, -9.81, 0.0),
        bounces: 4,
        bounds: bounds(),
        window: (Vec3::new(0.3, -1.0, 0.2), Some((1.2, 0.9))),
        dt: 1.0 / 60.0,
    }
}

type TestGrid = Grid<16, 16, 16, 32, 16>;

/// The four conservative configurations: (conversion, nearest shortcut).
const CONFIGS: [(Conversion, bool); 4] = [
    (Conversion::Precise, true),
    (Conversion::Precise, false),
    (Conversion::Fast, true),
    (Conversion::Fast, false),
];

/// Rounds of fresh aimed particles per scene, particles per round, steps per round.
const ROUNDS: usize = 5;
const PARTICLES: usize = 42_000;
const STEPS: usize = 8;

/// Run one scene; returns the reference's totals and each configuration's comparison.
fn run(case: &Case, seed: u64) -> (Tally, [Tally; 4], [StepStats; 4]) {
    let colliders = case.colliders();
    let scene: &[Collider<AnyShape>] = &colliders;
    let window = match case.window.1 {
        None => DirectionWindow::full(case.window.0).unwrap(),
        Some((az, el)) => DirectionWindow::around(case.window.0, az, el).unwrap(),
    };
    let mut storages: Vec<HeapStorage> = (0..CONFIGS.len())
        .map(|_| HeapStorage::new(TestGrid::POSITION_CELLS, 1 << 18, 1 << 21))
        .collect();
    let mut pipelines: Vec<_> = storages
        .iter_mut()
        .zip(CONFIGS)
        .map(|(st, (conversion, shortcut))| {
            let grid = TestGrid::new(case.bounds, window, conversion).unwrap();
            let settings = Settings::conservative(case.bounces)
                .unwrap()
                .with_nearest_shortcut(shortcut);
            Pipeline::new(grid, scene, settings, st.as_storage()).unwrap()
        })
        .collect();
    let mut rng = Rng::new(seed);
    let mut reference_total = Tally::default();
    let mut totals = [Tally::default(); 4];
    let mut stats = [StepStats::default(); 4];
    let (mut ref_hits, mut hits) = (HitCounts::default(), HitCounts::default());
    let (mut ap, mut av) = (Vec::new(), Vec::new());
    for round in 0..ROUNDS {
        let (mut pos, mut vel): (Vec<Vec3>, Vec<Vec3>) = (0..PARTICLES)
            .map(|_| {
                if rng.unit() < 0.2 {
                    // Anywhere, heading anywhere: the particles culling is for.
                    let p = random_point(&mut rng, Vec3::splat(11.0));
                    let v = unit_vector(&mut rng) * log_uniform(&mut rng, 1e-2, 50.0);
                    return (p, v);
                }
                let k = (rng.next_u64() % case.bodies.len() as u64) as usize;
                aimed(&mut rng, &case.bodies[k], &case.aim, case.dt)
            })
            .unzip();
        for step in 0..STEPS {
            let (p0, v0) = (pos.clone(), vel.clone());
            let r = reference_step(
                scene,
                &mut pos,
                &mut vel,
                case.dt,
                case.bounces,
                &mut ref_hits,
            )
            .unwrap();
            assert_accounted(case.name, PARTICLES, &r);
            reference_total.particle_steps += PARTICLES as u64;
            reference_total.collisions += ref_hits.count() as u64;
            for (c, pipeline) in pipelines.iter_mut().enumerate() {
                ap.clone_from(&p0);
                av.clone_from(&v0);
                let s = accelerated_step(pipeline, &mut ap, &mut av, case.dt, &mut hits).unwrap();
                let what = format!(
                    "{}, {:?}, round {round}, step {step}",
                    case.name, CONFIGS[c]
                );
                assert_accounted(&what, PARTICLES, &s);
                let (t, first) = Tally::compare(&ap, &av, &hits, &pos, &vel, &ref_hits);
                if let Some(i) = first {
                    panic!(
                        "{what}: {t:?}; first difference #{i}: from p={:?} v={:?}, \
                         accelerated p={:?} v={:?} (hit {}), reference p={:?} v={:?} (hit {})",
                        p0[i],
                        v0[i],
                        ap[i],
                        av[i],
                        hits.collided(i),
                        pos[i],
                        vel[i],
                        ref_hits.collided(i)
                    );
                }
                assert_eq!((t.misses, t.extra), (0, 0), "{what}: {t:?}");
                assert_eq!(s.collisions, r.collisions, "{what}");
                assert_eq!(s.hits, r.hits, "{what}");
                totals[c].add(&t);
                stats[c].merge(&s);
            }
            // Continue from the reference's state, under gravity.
            for v in &mut vel {
                *v += case.gravity * case.dt;
            }
        }
    }
    (reference_total, totals, stats)
}

#[test]
fn conservative_culling_never_misses() {
    let start = Instant::now();
    let mut rng = Rng::new(0x006e_6576_6572);
    let cases = [
        spheres(&mut rng),
        thin_plates(&mut rng),
        edges_and_corners(&mut rng),
        capsules_and_cylinders(&mut rng),
        bouncing_room(&mut rng),
        mixture(&mut rng),
    ];
    let mut all = Tally::default();
    let mut compared = Tally::default();
    eprintln!(
        "{:<44} {:>12} {:>10} {:>8} {:>7} {:>9} {:>9} {:>9}",
        "scene", "steps", "collided", "misses", "config", "untested", "nearest", "fallback"
    );
    // The scenes are independent: two at a time, on a 2-thread pool.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let results: Vec<_> = pool.install(|| {
        cases
            .par_iter()
            .enumerate()
            .map(|(k, case)| run(case, 1000 + k as u64))
            .collect()
    });
    for (case, (reference, totals, stats)) in cases.iter().zip(results) {
        for (c, (t, s)) in totals.iter().zip(&stats).enumerate() {
            eprintln!(
                "{:<44} {:>12} {:>10} {:>8} {:>7} {:>9} {:>9} {:>9}",
                if c == 0 { case.name } else { "" },
                t.particle_steps,
                t.collisions,
                t.misses,
                format!(
                    "{}{}",
                    if CONFIGS[c].0 == Conversion::Fast {
                        "F"
                    } else {
                        "P"
                    },
                    if CONFIGS[c].1 { "+n" } else { "-n" }
                ),
                s.culled + s.far,
                s.nearest_only,
                s.fallbacks()
            );
            compared.add(t);
        }
        all.add(&reference);
        // Every scene must exercise collisions and culling, or it tests nothing.
        assert!(
            reference.collisions * 50 > reference.particle_steps,
            "{}: too few collisions {reference:?}",
            case.name
        );
        assert!(
            stats
                .iter()
                .all(|s| s.culled > 0 && s.candidates > 0 && s.far > 0),
            "{}: a path unused {stats:?}",
            case.name
        );
    }
    eprintln!(
        "total: {} particle-steps, {} collisions (reference), {} misses; {} accelerated \
         particle-steps compared over 4 configurations, {} bit differences; {:.1} s",
        all.particle_steps,
        all.collisions,
        compared.misses,
        compared.particle_steps,
        compared.differ,
        start.elapsed().as_secs_f64()
    );
    assert!(all.particle_steps >= 10_000_000, "{all:?}");
    assert_eq!(compared.misses, 0);
    assert_eq!(compared.differ, 0);
}
