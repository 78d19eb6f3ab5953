//! Differential tests of the built-in shapes' ray queries (`Shape::cast_local_ray`) against
//! parry3d's `cast_ray_and_get_normal` with `solid = true`, and against an independent f64
//! evaluation of the same ray.
//!
//! Guards: hit/miss, time of impact and normal of `Sphere`, `HalfSpace`, `Cuboid` and `Obb`
//! (`Transformed<Cuboid>` built by `Obb::oriented`) for seeded random rays of five kinds:
//! aimed at the shape, grazing it (silhouette, edges, skimming faces, near-parallel to a
//! plane), starting inside it, along the axes, and unconstrained. Direction lengths range
//! over four decades and half the rays have a finite `max_toi`.
//!
//! # Tolerances
//! - time of impact, as a travelled length `toi * |dir|`: within `1e-4` of the hit distance
//!   plus `1e-5` of the ray's coordinate scale (`max(|origin|, |shape position|, shape size,
//!   1)`);
//! - normals: every component within `1e-3`, compared only when both tois are non-zero (at
//!   `toi = 0` the origin is inside and the normal is not comparable);
//! - an origin inside or on the solid must give `toi = 0` on both sides.
//!
//! # The near-grazing band
//! A ray is *near-grazing* when its exact (f64) answer changes under a perturbation of
//! relative size `1e-5` (about 80 ulps) of its origin (by `1e-5` of the coordinate scale
//! along each axis), of its direction (by `1e-5 |dir|` along each axis) or of `max_toi`:
//! hit/miss or inside/outside flips, or the entered face changes. For those rays f32
//! rounding legitimately decides the answer, so a disagreement there is *excused* and
//! counted. Likewise a toi or normal difference beyond the tolerance is excused when it is
//! within the tolerance widened by the exact answer's own spread under those perturbations
//! (an ill-conditioned ray). Every other disagreement fails the test, and the excused ones
//! must stay below 0.1% of the rays of each shape. Run with `--nocapture` to see the counts.

use glam::{DVec3, Quat, Vec3};
use parry3d::math::{Pose, Vector as PVec};
use parry3d::query::{Ray, RayCast};
use pentagrid::shape::{Cuboid, HalfSpace, Obb, RayHit, Shape, Sphere};
use pentagrid_tests::cases::{CuboidCase, ObbCase, PlaneCase, SphereCase};
use pentagrid_tests::differential::{
    band, dq, gv, pv, segment, valid_hit, Band, Exact, Kind, NORMAL_TOL, PERTURB, TOI_ABS, TOI_REL,
};
use pentagrid_tests::{axis_direction, log_uniform, unit_vector, Rng};

/// Rays per shape kind.
const RAYS: usize = 50_000;
/// Random shape instances per kind (the rays are spread over them).
const INSTANCES: usize = 50;
/// Largest allowed fraction of excused (band) disagreements.
const MAX_EXCUSED: f64 = 1e-3;
/// Rounding the tolerance allows for beyond the stated one: the exact answer's sensitivity to
/// an 8-ulp perturbation of the input (its spread under the `PERTURB` perturbations, scaled).
const CONDITION: f64 = 8.0 * f32::EPSILON as f64 / PERTURB;
/// Relative offsets from the exact tangent of grazing rays: `[1e-4, 1e-1]` for the regular
/// ones, `[1e-7, 1e-4]` for the few *sub-resolution* ones (f32 resolves about 1e-7 of a
/// coordinate, and less after the shapes' arithmetic), whose answer rounding decides.
fn graze(rng: &mut Rng, kind: Kind) -> f32 {
    let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    sign * if kind == Kind::Extreme {
        log_uniform(rng, 1e-7, 1e-4)
    } else {
        log_uniform(rng, 1e-4, 1e-1)
    }
}

const KINDS: [Kind; 6] = [
    Kind::Aimed,
    Kind::Grazing,
    Kind::Extreme,
    Kind::Inside,
    Kind::Axis,
    Kind::Random,
];

fn pick_kind(rng: &mut Rng) -> Kind {
    match rng.next_u64() % 100 {
        0..=29 => Kind::Aimed,
        30..=53 => Kind::Grazing,
        54..=55 => Kind::Extreme,
        56..=69 => Kind::Inside,
        70..=84 => Kind::Axis,
        _ => Kind::Random,
    }
}

/// A shape under test, with its parry counterpart and an f64 model.
trait Subject {
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit>;
    fn parry(&self, o: Vec3, d: Vec3, max: f32) -> Option<(f32, Vec3)>;
    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact>;
    /// Magnitude of the shape's position and size.
    fn scale(&self) -> f64;
    /// A unit-direction ray of the given kind: origin, direction, a typical distance.
    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32);
    /// The shape, for failure messages.
    fn describe(&self) -> String;
    /// A-priori rounding error of a textbook f32 algorithm for this shape, beyond the
    /// problem's own conditioning (parry's, and possibly pentagrid's): allowed in both
    /// comparisons.
    fn algorithm_error(&self, _o: DVec3, _d: DVec3) -> AlgorithmError {
        AlgorithmError::default()
    }
}

/// See [`Subject::algorithm_error`].
#[derive(Debug, Clone, Copy, Default)]
struct AlgorithmError {
    /// The f32 algorithm may flip hit/miss.
    flips: bool,
    /// Bound on the error of the travelled length `toi |dir|`.
    toi: f64,
    /// Bound on the error of a normal component.
    normal: f64,
}

// ---------------------------------------------------------------------------------------
// Sphere

impl Subject for SphereCase {
    /// The discriminant `b² − a c` of the ray's quadratic, as parry computes it in f32,
    /// cancels when the sphere is small and far (`|w| >> r`): its error
    /// is about `ε |w|²` in `r² − dist²`, hence `ε |w|² / (2 h)` in the travelled length, `h`
    /// the half-chord.
    fn algorithm_error(&self, o: DVec3, d: DVec3) -> AlgorithmError {
        let c = self.shape.center().as_dvec3();
        let r = self.shape.radius() as f64;
        let w = o - c;
        let a = d.length_squared();
        let b = w.dot(d);
        let h2 = r * r - (w.length_squared() - b * b / a);
        let noise = 8.0 * f32::EPSILON as f64 * w.length_squared();
        let toi = noise / (2.0 * h2.abs().sqrt().max(1e-30));
        AlgorithmError {
            flips: h2.abs() <= noise,
            toi,
            normal: toi / r,
        }
    }

    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }

    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }

    fn parry(&self, o: Vec3, d: Vec3, max: f32) -> Option<(f32, Vec3)> {
        self.parry
            .cast_ray_and_get_normal(&self.pose, &Ray::new(pv(o), pv(d)), max, true)
            .map(|h| (h.time_of_impact, gv(h.normal)))
    }

    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let c = self.shape.center().as_dvec3();
        let r = self.shape.radius() as f64;
        let w = o - c;
        let cc = w.length_squared() - r * r;
        if cc <= 0.0 {
            return Some(Exact::inside());
        }
        let b = w.dot(d);
        if b >= 0.0 {
            return None;
        }
        let disc = b * b - d.length_squared() * cc;
        if disc < 0.0 {
            return None;
        }
        let toi = cc / (disc.sqrt() - b);
        if toi > max {
            return None;
        }
        Some(Exact {
            toi,
            normal: (w + d * toi).normalize(),
            piece: 0,
            edge: false,
        })
    }

    fn scale(&self) -> f64 {
        self.shape
            .center()
            .abs()
            .max_element()
            .max(self.shape.radius()) as f64
    }

    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let (c, r) = (self.shape.center(), self.shape.radius());
        match kind {
            Kind::Aimed => {
                let target = c + unit_vector(rng) * r * rng.range(0.0, 1.2);
                let u = unit_vector(rng);
                let dist = r + log_uniform(rng, 0.01, 30.0);
                (target - u * dist, u, dist)
            }
            Kind::Grazing | Kind::Extreme => {
                // Aim at a point of the silhouette, moved in or out by a tiny relative amount.
                let u = unit_vector(rng);
                let (b1, b2) = u.any_orthonormal_pair();
                let a = rng.range(0.0, core::f32::consts::TAU);
                let e = b1 * a.cos() + b2 * a.sin();
                let target = c + e * (r * (1.0 + graze(rng, kind)));
                let dist = r * (1.5 + log_uniform(rng, 0.01, 10.0));
                (target - u * dist, u, dist)
            }
            Kind::Inside => {
                let o = c + unit_vector(rng) * r * rng.unit().cbrt() * 0.999;
                (o, unit_vector(rng), r)
            }
            Kind::Axis => {
                let u = axis_direction(rng);
                let off = Vec3::new(rng.symmetric(1.2), rng.symmetric(1.2), rng.symmetric(1.2));
                let dist = 2.0 * r + rng.range(0.0, 20.0);
                (c + off * r - u * dist, u, dist)
            }
            Kind::Random => {
                let o = Vec3::new(
                    rng.symmetric(20.0),
                    rng.symmetric(20.0),
                    rng.symmetric(20.0),
                );
                (o, unit_vector(rng), o.distance(c))
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// HalfSpace

impl Subject for PlaneCase {
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }

    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }

    fn parry(&self, o: Vec3, d: Vec3, max: f32) -> Option<(f32, Vec3)> {
        self.parry
            .cast_ray_and_get_normal(&self.pose, &Ray::new(pv(o), pv(d)), max, true)
            .map(|h| (h.time_of_impact, gv(h.normal)))
    }

    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let n = self.normal.as_dvec3().normalize();
        let s0 = n.dot(o - self.point.as_dvec3());
        if s0 <= 0.0 {
            return Some(Exact::inside());
        }
        let rate = n.dot(d);
        if rate >= 0.0 {
            return None;
        }
        let toi = s0 / -rate;
        if toi > max {
            return None;
        }
        Some(Exact {
            toi,
            normal: n,
            piece: 0,
            edge: false,
        })
    }

    fn scale(&self) -> f64 {
        self.point.abs().max_element() as f64
    }

    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let n = self.normal;
        let (t1, t2) = n.any_orthonormal_pair();
        let along = t1 * rng.symmetric(20.0) + t2 * rng.symmetric(20.0);
        match kind {
            Kind::Aimed => {
                let h = log_uniform(rng, 1e-3, 30.0);
                let mut u = unit_vector(rng);
                if u.dot(n) > 0.0 {
                    u = -u;
                }
                (self.point + along + n * h, u, h)
            }
            Kind::Grazing | Kind::Extreme => {
                // Nearly parallel to the plane, mostly towards it.
                let a = rng.range(0.0, core::f32::consts::TAU);
                let t = t1 * a.cos() + t2 * a.sin();
                let tilt = graze(rng, kind).abs() * if rng.unit() < 0.7 { -1.0 } else { 1.0 };
                let u = (t + n * tilt).normalize();
                let h = log_uniform(rng, 1e-3, 10.0);
                (self.point + along + n * h, u, h / tilt.abs())
            }
            Kind::Inside => {
                let h = log_uniform(rng, 1e-3, 30.0);
                (self.point + along - n * h, unit_vector(rng), h)
            }
            Kind::Axis => {
                let h = rng.symmetric(20.0);
                (self.point + along + n * h, axis_direction(rng), h.abs())
            }
            Kind::Random => {
                let o = Vec3::new(
                    rng.symmetric(20.0),
                    rng.symmetric(20.0),
                    rng.symmetric(20.0),
                );
                (o, unit_vector(rng), self.shape.signed_distance(o).abs())
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Boxes (axis-aligned and oriented share the local-frame ray generator and f64 model)

/// Exact slab test of a box `[-h, h]` in its own frame.
fn exact_box(h: DVec3, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
    if (0..3).all(|i| o[i].abs() <= h[i]) {
        return Some(Exact::inside());
    }
    let (mut t0, mut t1) = (0.0_f64, max);
    let mut face = None;
    for i in 0..3 {
        if d[i] == 0.0 {
            if o[i].abs() > h[i] {
                return None;
            }
            continue;
        }
        let (lo, hi) = if d[i] > 0.0 {
            (-h[i], h[i])
        } else {
            (h[i], -h[i])
        };
        let near = (lo - o[i]) / d[i];
        let far = (hi - o[i]) / d[i];
        if near > t0 {
            t0 = near;
            face = Some(i);
        }
        t1 = t1.min(far);
    }
    let i = face?;
    if t0 > t1 {
        return None;
    }
    let mut normal = DVec3::ZERO;
    normal[i] = if d[i] > 0.0 { -1.0 } else { 1.0 };
    Some(Exact {
        toi: t0,
        normal,
        piece: (2 * i + usize::from(d[i] > 0.0)) as u64,
        edge: false,
    })
}

/// A ray in the frame of the box `[-h, h]`: origin, unit direction, typical distance.
fn box_ray(h: Vec3, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
    let size = h.length();
    let sign = |rng: &mut Rng| if rng.unit() < 0.5 { -1.0_f32 } else { 1.0 };
    match kind {
        Kind::Aimed => {
            let target = h * Vec3::new(rng.symmetric(1.2), rng.symmetric(1.2), rng.symmetric(1.2));
            let u = unit_vector(rng);
            let dist = size + log_uniform(rng, 0.01, 30.0);
            (target - u * dist, u, dist)
        }
        Kind::Grazing | Kind::Extreme if rng.unit() < 0.5 => {
            // Through a point of an edge, in a direction that only touches the box there
            // (it leaves one face's plane as it crosses the other's), moved off the edge by
            // a tiny amount.
            let i = (rng.next_u64() % 3) as usize;
            let j = (i + 1 + (rng.next_u64() % 2) as usize) % 3;
            let k = 3 - i - j;
            let (si, sj) = (sign(rng), sign(rng));
            let mut e = Vec3::ZERO;
            e[i] = si * h[i];
            e[j] = sj * h[j];
            e[k] = rng.symmetric(h[k]);
            let (mut n1, mut n2) = (Vec3::ZERO, Vec3::ZERO);
            n1[i] = si;
            n2[j] = sj;
            let mut ek = Vec3::ZERO;
            ek[k] = 1.0;
            let u =
                (-n1 * rng.range(0.05, 1.0) + n2 * rng.range(0.05, 1.0) + ek * rng.symmetric(1.0))
                    .normalize();
            let off = graze(rng, kind).abs() * 0.1 * size;
            let shift = match rng.next_u64() % 3 {
                0 => n1 * sign(rng),
                1 => n2 * sign(rng),
                _ => (n1 + n2) * sign(rng),
            };
            let target = e + shift * off;
            let dist = 2.0 * size + log_uniform(rng, 0.01, 20.0);
            (target - u * dist, u, dist)
        }
        Kind::Grazing | Kind::Extreme => {
            // Skimming a face: nearly parallel to it, just above or just below its plane.
            let i = (rng.next_u64() % 3) as usize;
            let s = sign(rng);
            let mut n = Vec3::ZERO;
            n[i] = s;
            let mut p = h * Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
            p[i] = s * h[i] * (1.0 + 0.1 * graze(rng, kind));
            let (t1, t2) = n.any_orthonormal_pair();
            let a = rng.range(0.0, core::f32::consts::TAU);
            let tilt = 0.1 * graze(rng, kind);
            let u = (t1 * a.cos() + t2 * a.sin() + n * tilt).normalize();
            let dist = 2.0 * size + log_uniform(rng, 0.01, 20.0);
            (p - u * dist, u, dist)
        }
        Kind::Inside => {
            let o = h * Vec3::new(
                rng.symmetric(0.999),
                rng.symmetric(0.999),
                rng.symmetric(0.999),
            );
            (o, unit_vector(rng), size)
        }
        Kind::Axis => {
            let u = axis_direction(rng);
            let target = h * Vec3::new(rng.symmetric(1.3), rng.symmetric(1.3), rng.symmetric(1.3));
            let dist = 2.0 * size + rng.range(0.0, 20.0);
            (target - u * dist, u, dist)
        }
        Kind::Random => {
            let o = Vec3::new(
                rng.symmetric(20.0),
                rng.symmetric(20.0),
                rng.symmetric(20.0),
            );
            (o, unit_vector(rng), o.length())
        }
    }
}

impl Subject for CuboidCase {
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }

    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }

    fn parry(&self, o: Vec3, d: Vec3, max: f32) -> Option<(f32, Vec3)> {
        self.parry
            .cast_ray_and_get_normal(&self.pose, &Ray::new(pv(o), pv(d)), max, true)
            .map(|h| (h.time_of_impact, gv(h.normal)))
    }

    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let c = self.shape.center().as_dvec3();
        exact_box(self.shape.half_extents().as_dvec3(), o - c, d, max)
    }

    fn scale(&self) -> f64 {
        let s = self.shape;
        s.center()
            .abs()
            .max_element()
            .max(s.half_extents().max_element()) as f64
    }

    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let (o, u, dist) = box_ray(self.shape.half_extents(), rng, kind);
        if kind == Kind::Random {
            return (o, u, dist);
        }
        (o + self.shape.center(), u, dist)
    }
}

impl Subject for ObbCase {
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }

    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }

    fn parry(&self, o: Vec3, d: Vec3, max: f32) -> Option<(f32, Vec3)> {
        self.parry
            .cast_ray_and_get_normal(&self.pose, &Ray::new(pv(o), pv(d)), max, true)
            .map(|h| (h.time_of_impact, gv(h.normal)))
    }

    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let q = dq(self.rotation);
        let inv = q.inverse();
        let lo = inv * (o - self.center.as_dvec3());
        let ld = inv * d;
        exact_box(self.half.as_dvec3(), lo, ld, max).map(|h| Exact {
            normal: q * h.normal,
            ..h
        })
    }

    fn scale(&self) -> f64 {
        self.center.abs().max_element().max(self.half.max_element()) as f64
    }

    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        if kind == Kind::Random {
            return box_ray(self.half, rng, kind);
        }
        let (o, u, dist) = box_ray(self.half, rng, kind);
        let (o, mut u) = (
            self.rotation * o + self.center,
            (self.rotation * u).normalize(),
        );
        if kind == Kind::Axis && rng.unit() < 0.5 {
            // Along a world axis instead of a box axis, through the same point.
            let target = o + u * dist;
            u = axis_direction(rng);
            return (target - u * dist, u, dist);
        }
        (o, u, dist)
    }
}

// ---------------------------------------------------------------------------------------
// The comparison (the band is `pentagrid_tests::differential::band`)

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    Agree,
    /// A disagreement inside the near-grazing band (or within the widened tolerance).
    Excused,
    Fail(&'static str),
}

/// Compare an f32 answer (pentagrid) with another (parry, or the f64 model): toi and, when
/// both are entering hits, the normal.
fn compare(
    a: Option<(f64, DVec3)>,
    b: Option<(f64, DVec3)>,
    dl: f64,
    scale: f64,
    band: &Band,
    algorithm: &AlgorithmError,
) -> Verdict {
    match (a, b) {
        (None, None) => Verdict::Agree,
        (Some(_), None) | (None, Some(_)) => {
            if band.flips || algorithm.flips {
                Verdict::Excused
            } else {
                Verdict::Fail("hit/miss")
            }
        }
        (Some((ta, na)), Some((tb, nb))) => {
            let mut verdict = Verdict::Agree;
            let tol = TOI_REL * ta.max(tb) * dl
                + TOI_ABS * scale
                + CONDITION * band.toi_spread
                + algorithm.toi;
            let diff = (ta - tb).abs() * dl;
            if diff > tol {
                if band.flips || algorithm.flips || diff <= tol + band.toi_spread {
                    verdict = Verdict::Excused;
                } else {
                    return Verdict::Fail("time of impact");
                }
            }
            if ta > 0.0 && tb > 0.0 {
                let nd = (na - nb).abs().max_element();
                if nd > NORMAL_TOL + CONDITION * band.normal_spread + algorithm.normal {
                    if band.near_grazing()
                        || nd <= NORMAL_TOL + band.normal_spread + algorithm.normal
                    {
                        verdict = Verdict::Excused;
                    } else {
                        return Verdict::Fail("normal");
                    }
                }
            }
            verdict
        }
    }
}

#[derive(Debug, Default)]
struct Tally {
    rays: usize,
    per_kind: [usize; 6],
    hits: usize,
    inside_hits: usize,
    finite_max: usize,
    band: usize,
    /// Excused disagreements on regular rays, against parry and against the f64 model.
    excused: [usize; 2],
    /// Excused disagreements on sub-resolution rays (`Kind::Extreme`).
    excused_extreme: [usize; 2],
    failures: Vec<String>,
}

/// Direction lengths of the regular comparison: four decades.
const LENGTHS: (f32, f32) = (1e-2, 1e2);
/// Direction lengths of the extreme-scale comparison: from where `|dir|²` underflows to
/// where `|dir| · |origin|` overflows.
const EXTREME_LENGTHS: (f32, f32) = (1e-20, 1e38);

/// Compare `RAYS` rays on `INSTANCES` random shapes from `make`, with direction lengths
/// log-uniform in `lengths`, against the f64 model and, if `with_parry`, against parry.
fn run<S: Subject>(
    name: &str,
    seed: u64,
    make: impl Fn(&mut Rng) -> S,
    lengths: (f32, f32),
    with_parry: bool,
) {
    let mut rng = Rng::new(seed);
    let shapes: Vec<S> = (0..INSTANCES).map(|_| make(&mut rng)).collect();
    let show_excused = std::env::var_os("SHOW_EXCUSED").is_some();
    let mut t = Tally::default();
    for i in 0..RAYS {
        let s = &shapes[i % INSTANCES];
        let kind = pick_kind(&mut rng);
        let (o, u, dist) = s.ray(&mut rng, kind);
        let (d, max) = segment(&mut rng, o, u, dist, lengths);
        t.rays += 1;
        t.per_kind[KINDS.iter().position(|k| *k == kind).unwrap()] += 1;
        t.finite_max += usize::from(max.is_finite());

        let scale = s.scale().max(o.abs().max_element() as f64).max(1.0);
        let (o64, d64, max64) = (o.as_dvec3(), d.as_dvec3(), max as f64);
        let exact = s.exact(o64, d64, max64);
        let b = band(
            |o, d, m, _| s.exact(o, d, m),
            &exact,
            (o64, d64, max64),
            None,
            scale,
        );
        t.band += usize::from(b.near_grazing());

        let pg = s.pentagrid(o, d, max);
        let pp = if with_parry { s.parry(o, d, max) } else { None };
        if let Some(h) = pg {
            t.hits += 1;
            t.inside_hits += usize::from(h.toi == 0.0);
            if !valid_hit(&h, max) {
                t.failures.push(format!(
                    "{name}: invalid hit {h:?} for o={o:?} d={d:?} max={max} ({kind:?})"
                ));
            }
        }
        let a = pg.map(|h| (h.toi as f64, h.normal.as_dvec3()));
        let dl = d64.length();
        let alg = s.algorithm_error(o64, d64);
        let vs_parry = compare(
            a,
            pp.map(|(t, n)| (t as f64, n.as_dvec3())),
            dl,
            scale,
            &b,
            &alg,
        );
        let vs_exact = compare(a, exact.map(|h| (h.toi, h.normal)), dl, scale, &b, &alg);
        let vs_parry = if with_parry { vs_parry } else { Verdict::Agree };
        for (j, (against, v)) in [("parry", vs_parry), ("f64", vs_exact)]
            .into_iter()
            .enumerate()
        {
            let detail = || {
                format!(
                    "o={o:?} d={d:?} max={max} ({kind:?}) pentagrid={pg:?} parry={pp:?} \
                     f64={exact:?} band={b:?} shape={}",
                    s.describe()
                )
            };
            match v {
                Verdict::Agree => {}
                Verdict::Excused => {
                    if kind == Kind::Extreme {
                        t.excused_extreme[j] += 1;
                    } else {
                        t.excused[j] += 1;
                    }
                    if show_excused {
                        println!("{name}: excused vs {against}: {}", detail());
                    }
                }
                Verdict::Fail(what) => t.failures.push(format!(
                    "{name}: {what} differs from {against}: {}",
                    detail()
                )),
            }
        }
    }
    let regular = t.rays - t.per_kind[2];
    println!(
        "{name}: {} rays (aimed {}, grazing {}, sub-resolution {}, inside {}, axis {}, random {}; \
         finite max_toi {}); {} hits ({} from inside); {} near-grazing; excused disagreements \
         on the {regular} regular rays: {} vs parry, {} vs f64; on sub-resolution rays: {} vs \
         parry, {} vs f64; failures: {}",
        t.rays,
        t.per_kind[0],
        t.per_kind[1],
        t.per_kind[2],
        t.per_kind[3],
        t.per_kind[4],
        t.per_kind[5],
        t.finite_max,
        t.hits,
        t.inside_hits,
        t.band,
        t.excused[0],
        t.excused[1],
        t.excused_extreme[0],
        t.excused_extreme[1],
        t.failures.len()
    );
    assert!(t.rays >= 10_000, "{name}: only {} rays", t.rays);
    assert!(
        t.failures.is_empty(),
        "{} failures, the first ones:\n{}",
        t.failures.len(),
        t.failures[..t.failures.len().min(10)].join("\n")
    );
    // The generators must produce both outcomes in quantity, or the comparison means little.
    assert!(
        t.hits > t.rays / 5 && t.hits < t.rays * 9 / 10,
        "{name}: {} hits of {}",
        t.hits,
        t.rays
    );
    assert!(
        t.inside_hits > t.rays / 20,
        "{name}: {} inside hits",
        t.inside_hits
    );
    assert!(
        t.band > t.rays / 100,
        "{name}: only {} near-grazing rays",
        t.band
    );
    for (what, n) in [("parry", t.excused[0]), ("f64", t.excused[1])] {
        let frac = n as f64 / regular as f64;
        assert!(
            frac < MAX_EXCUSED,
            "{name}: {n} excused disagreements with {what} ({:.3}%) exceed {}%",
            frac * 100.0,
            MAX_EXCUSED * 100.0
        );
    }
}

#[test]
fn sphere_matches_parry() {
    run("Sphere", 0x5EED_0001, SphereCase::random, LENGTHS, true);
}

#[test]
fn half_space_matches_parry() {
    run("HalfSpace", 0x5EED_0002, PlaneCase::random, LENGTHS, true);
}

#[test]
fn cuboid_matches_parry() {
    run("Cuboid", 0x5EED_0003, CuboidCase::random, LENGTHS, true);
}

#[test]
fn obb_matches_parry() {
    run("Obb", 0x5EED_0004, ObbCase::random, LENGTHS, true);
}

// Direction lengths from 1e-20 to 1e38 (a particle's `v dt` can be anything finite): the
// same rays against the f64 model only (parry's own arithmetic overflows there).

#[test]
fn sphere_extreme_direction_lengths_match_f64() {
    run(
        "Sphere, extreme |dir|",
        0x5EED_0011,
        SphereCase::random,
        EXTREME_LENGTHS,
        false,
    );
}

#[test]
fn half_space_extreme_direction_lengths_match_f64() {
    run(
        "HalfSpace, extreme |dir|",
        0x5EED_0012,
        PlaneCase::random,
        EXTREME_LENGTHS,
        false,
    );
}

#[test]
fn cuboid_extreme_direction_lengths_match_f64() {
    run(
        "Cuboid, extreme |dir|",
        0x5EED_0013,
        CuboidCase::random,
        EXTREME_LENGTHS,
        false,
    );
}

#[test]
fn obb_extreme_direction_lengths_match_f64() {
    run(
        "Obb, extreme |dir|",
        0x5EED_0014,
        ObbCase::random,
        EXTREME_LENGTHS,
        false,
    );
}

/// Exact cases where the answer is known in closed form, so that the random comparison
/// above cannot pass with all three models wrong in the same way.
#[test]
fn known_answers() {
    let s = Sphere::new(Vec3::new(0.0, 5.0, 0.0), 1.0).unwrap();
    let h = s
        .cast_local_ray(Vec3::ZERO, Vec3::new(0.0, 2.0, 0.0), f32::INFINITY)
        .unwrap();
    assert_eq!(h.toi, 2.0);
    assert_eq!(h.normal, Vec3::NEG_Y);
    assert!(s
        .cast_local_ray(Vec3::ZERO, Vec3::new(0.0, 2.0, 0.0), 1.999)
        .is_none());
    assert!(s
        .cast_local_ray(Vec3::ZERO, Vec3::NEG_Y, f32::INFINITY)
        .is_none());
    assert_eq!(
        s.cast_local_ray(Vec3::new(0.0, 5.5, 0.0), Vec3::X, 1.0)
            .unwrap()
            .toi,
        0.0
    );

    let b = Cuboid::from_corners(Vec3::splat(-1.0), Vec3::splat(1.0)).unwrap();
    let h = b
        .cast_local_ray(Vec3::new(-3.0, 0.5, 0.25), Vec3::X, 10.0)
        .unwrap();
    assert_eq!((h.toi, h.normal), (2.0, Vec3::NEG_X));
    let h = b
        .cast_local_ray(Vec3::new(0.0, 0.0, 4.0), Vec3::new(0.0, 0.0, -0.5), 10.0)
        .unwrap();
    assert_eq!((h.toi, h.normal), (6.0, Vec3::Z));
    // On a face, moving along it: on the solid, so toi 0.
    assert_eq!(
        b.cast_local_ray(Vec3::new(1.0, 0.0, 0.0), Vec3::Y, 1.0)
            .unwrap()
            .toi,
        0.0
    );
    // Parallel to a face, just outside its plane: a miss.
    assert!(b
        .cast_local_ray(Vec3::new(-3.0, 1.0001, 0.0), Vec3::X, 10.0)
        .is_none());

    // The solid is closed: touching its boundary is a hit.
    let unit = Sphere::new(Vec3::ZERO, 1.0).unwrap();
    assert_eq!(
        unit.cast_local_ray(Vec3::X, Vec3::X, 1.0).map(|h| h.toi),
        Some(0.0),
        "origin on the surface"
    );
    let h = b.cast_local_ray(Vec3::new(-2.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), 10.0);
    assert_eq!(h.map(|h| h.toi), Some(1.0), "a ray touching an edge only");
    let h = b.cast_local_ray(Vec3::new(-3.0, 1.0, 0.0), Vec3::X, 10.0);
    assert_eq!(h.map(|h| h.toi), Some(2.0), "a ray along a face's plane");
    assert_eq!(
        b.cast_local_ray(Vec3::new(-3.0, 0.0, 0.0), Vec3::X, 2.0)
            .map(|h| h.toi),
        Some(2.0),
        "ends on a face"
    );
    assert_eq!(
        unit.cast_local_ray(Vec3::new(-3.0, 0.0, 0.0), Vec3::X, 2.0)
            .map(|h| h.toi),
        Some(2.0),
        "ends on the sphere"
    );
    assert_eq!(
        unit.cast_local_ray(Vec3::new(-3.0, 0.0, 0.0), Vec3::X, 1.999)
            .map(|h| h.toi),
        None
    );

    let g = HalfSpace::new(Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.0, 3.0, 0.0)).unwrap();
    let h = g.cast_local_ray(Vec3::new(1.0, 3.0, 1.0), Vec3::new(0.0, -0.5, 0.0), 2.0);
    assert_eq!(
        h.map(|h| h.toi),
        Some(2.0),
        "a segment ending exactly on the plane"
    );
    let h = g
        .cast_local_ray(
            Vec3::new(7.0, 6.0, -1.0),
            Vec3::new(0.0, -2.0, 0.0),
            f32::INFINITY,
        )
        .unwrap();
    assert_eq!((h.toi, h.normal), (2.0, Vec3::Y));
    let h = g
        .cast_local_ray(Vec3::new(7.0, 6.0, -1.0), Vec3::new(0.0, -2.0, 0.0), 4.0)
        .unwrap();
    assert_eq!((h.toi, h.normal), (2.0, Vec3::Y));
    assert!(g
        .cast_local_ray(Vec3::new(7.0, 6.0, -1.0), Vec3::X, f32::INFINITY)
        .is_none());
    assert_eq!(
        g.cast_local_ray(Vec3::new(0.0, 1.0, 0.0), Vec3::Y, 1.0)
            .unwrap()
            .toi,
        0.0
    );

    let o = Obb::oriented(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::new(1.0, 2.0, 1.0),
        Quat::from_rotation_z(core::f32::consts::FRAC_PI_2),
    )
    .unwrap();
    // Rotated a quarter turn about Z: the long axis now lies along X.
    let h = o
        .cast_local_ray(Vec3::new(-5.0, 0.0, 5.0), Vec3::X, f32::INFINITY)
        .unwrap();
    assert!((h.toi - 3.0).abs() < 1e-5, "{h:?}");
    assert!((h.normal - Vec3::NEG_X).length() < 1e-5, "{h:?}");
    let h = o
        .cast_local_ray(Vec3::new(0.0, -5.0, 5.0), Vec3::Y, f32::INFINITY)
        .unwrap();
    assert!((h.toi - 4.0).abs() < 1e-5, "{h:?}");
}

/// A ray far from a sphere with a finite direction so long that `w · dir` overflows: the
/// line passes 19 units from the centre, so it is a miss (parry agrees), never a hit at
/// `toi = 0` as if the origin were inside.
#[test]
fn sphere_miss_with_a_huge_direction() {
    let s = SphereCase {
        shape: Sphere::new(Vec3::new(9.0, 3.0, -9.0), 2.0).unwrap(),
        parry: parry3d::shape::Ball::new(2.0),
        pose: Pose::from_translation(PVec::new(9.0, 3.0, -9.0)),
    };
    let o = Vec3::new(-8.350258, 6.495287, 0.6593151);
    for scale in [1e30f32, 1e36, 3.4e37] {
        let d = Vec3::new(1.0, -1.0, 1.0) * scale;
        for max in [1.0, f32::INFINITY] {
            assert_eq!(s.parry(o, d, max), None);
            assert_eq!(s.exact(o.as_dvec3(), d.as_dvec3(), max as f64), None);
            assert_eq!(
                s.pentagrid(o, d, max),
                None,
                "|dir| = {scale} x sqrt 3, max_toi {max}"
            );
        }
    }
}
