//! Differential and by-construction tests of the sphere casts
//! (`Shape::cast_local_sphere`): a ball of radius `r` whose centre moves along a ray, against
//! the solid grown by `r`.
//!
//! # Against parry3d and an f64 model
//! `Sphere`, `HalfSpace`, `Capsule`, `Cuboid` and `Obb` are compared case by case with
//! parry3d's `query::cast_shapes` (a `Ball` of the same radius moving against the shape, which
//! stays still; stopping at penetration, so an overlapping start is `toi = 0`) and with an
//! independent f64 evaluation of the grown solid: the ball of the summed radii, the moved
//! plane, the capsule of the summed radii, and for boxes the union of the three boxes grown
//! along one axis each, the twelve edge cylinders and the eight corner balls (the earliest
//! entry into any of them; the implementation under test uses a different method). Seeded
//! cases of five kinds: aimed at the grown surface, grazing it (tangent, moved in or out by a
//! tiny relative amount), starting overlapping (inside the shape, or in the shell within `r`
//! of it), along the axes, and unconstrained; direction lengths over four decades, radii
//! log-uniform in `[1e-3, 3]` (one case in twenty in `[1e-6, 1e-3]`), half the cases with a
//! finite `max_toi`.
//!
//! # Tolerances
//! - time of impact, as a travelled length `toi |dir|`: within `1e-4` of the hit distance
//!   plus `1e-5` of the case's coordinate scale (`max(|origin|, shape position and size, r, 1)`);
//! - normals: every component within `1e-3`, compared when both tois are non-zero;
//! - an overlapping start must give `toi = 0` on both sides.
//!
//! A disagreement is *excused* (counted) when the f64 answer itself changes under
//! perturbations of relative size `1e-5` of the case (origin, direction, radius, `max_toi`):
//! hit/miss or overlapping/outside flips, the entered piece of the grown solid changes, or the
//! toi or normal moves by more than the difference. f32 rounding decides those (grazing
//! cases, shallow approaches to a plane, the normal of a tiny ball at an edge). Every other
//! disagreement fails; excused ones must stay below 2% of the cases.
//!
//! Parry casts a ball against a box or a capsule by GJK, not in closed form, and is off by up
//! to a few percent of the scale on some cases: against it those shapes get an extra `1e-3`
//! of the scale on the toi and `3e-2` on the normal components, up to 5% excused cases, and up
//! to 5% of cases where parry is off while pentagrid agrees with the f64 model (counted). The
//! sphere and the half-space, which parry solves in closed form, get none of this. Run with
//! `--nocapture` to see the counts (`SHOW_EXCUSED=1` prints the excused cases).
//!
//! # By construction
//! `SphereTraced` SDF shapes and CSG `Union`s are checked against a brute-force march of the
//! centre along the ray in small steps, testing membership of the grown solid by distance; a
//! zero radius (and a negative or NaN one) gives the ray cast's bits for every shape.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons

use glam::{DVec3, Quat, Vec2, Vec3};
use parry3d::math::{Pose, Vector as PVec};
use parry3d::query::{cast_shapes, ShapeCastOptions};
use pentagrid::shape::{
    AnyShape, BvhNode, Capsule, Cuboid, Cylinder, Difference, HalfSpace, HeightField, Intersection,
    MeshMode, Obb, RayHit, Sdf, Shape, Sphere, SphereTraced, Transformed, TriMesh, Union,
};
use pentagrid::Aabb;
use pentagrid_tests::cases::{CapsuleCase, CuboidCase, ObbCase, PlaneCase, SphereCase};
use pentagrid_tests::differential::{
    ball64, band, dq, gv, intersect, pick_kind, pq, pv, seg_closest64, segment, slab64, valid_hit,
    BallSdf, Band, BoxSdf, Exact, Judge, Kind, Outcome,
};
use pentagrid_tests::{axis_direction, log_uniform, point_in, random_rotation, unit_vector, Rng};

/// Cases per shape kind against parry and the f64 model.
const CASES: usize = 20_000;
/// Random shape instances per kind (the cases are spread over them).
const INSTANCES: usize = 50;
/// Largest allowed fraction of excused disagreements, per comparison.
const MAX_EXCUSED: f64 = 2e-2;
/// Largest allowed fraction of excused disagreements with parry's GJK shape casts.
const MAX_EXCUSED_GJK: f64 = 5e-2;
/// Extra toi tolerance against parry's GJK shape casts, as a fraction of the scale.
const PARRY_TOI_SLACK: f64 = 1e-3;
/// Extra normal tolerance against parry's GJK shape casts, per component.
const PARRY_NORMAL_SLACK: f64 = 3e-2;
/// Largest fraction of cases where parry's GJK answer is off while pentagrid agrees with the
/// f64 model.
const MAX_PARRY_OFF: f64 = 5e-2;

/// within `[0, max]`: an overlapping start if one contains 0.
fn earliest(pieces: &[Option<(f64, f64)>], max: f64) -> Option<(f64, u64)> {
    let mut best: Option<(f64, u64)> = None;
    for (k, iv) in pieces.iter().enumerate() {
        if let Some((t0, t1)) = *iv {
            if t0 <= t1 && t1 >= 0.0 && best.is_none_or(|(bt, _)| t0.max(0.0) < bt) {
                best = Some((t0.max(0.0), k as u64));
            }
        }
    }
    best.filter(|&(t, _)| t <= max)
}

/// A shape under test, with its parry counterpart and an f64 model of the grown solid.
trait Case {
    fn name(&self) -> &'static str;
    /// The shape, for failure messages.
    fn describe(&self) -> String;
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<RayHit>;
    /// Parry's shape, its pose, and whether parry casts a ball against it by GJK.
    fn parry_shape(&self) -> (&dyn parry3d::shape::Shape, Pose, bool);
    fn exact(&self, o: DVec3, d: DVec3, max: f64, r: f64) -> Option<Exact>;
    /// Magnitude of the shape's position and size.
    fn scale(&self) -> f64;
    /// The point of the solid closest to `p` (`p` itself inside).
    fn closest(&self, p: Vec3) -> Vec3;
    /// A box around the interesting part of the shape.
    fn region(&self) -> Aabb;
    /// Whether the surface is a plane (grazing cases tilt towards it).
    fn flat(&self) -> bool {
        false
    }
}

fn parry_cast<C: Case + ?Sized>(c: &C, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<(f32, Vec3)> {
    let (shape, pose, _) = c.parry_shape();
    let ball = parry3d::shape::Ball::new(r);
    let options = ShapeCastOptions {
        max_time_of_impact: max,
        target_distance: 0.0,
        stop_at_penetration: true,
        // Normals at the impact itself (parry otherwise takes, for tois below 1e-4, the
        // contact normal at time 0).
        compute_impact_geometry_on_penetration: false,
    };
    let hit = cast_shapes(
        &pose,
        PVec::ZERO,
        shape,
        &Pose::from_translation(pv(o)),
        pv(d),
        &ball,
        options,
    )
    .expect("parry supports the ball against this shape")?;
    Some((hit.time_of_impact, gv(pose.rotation * hit.normal1)))
}

/// A point of the grown surface and its outward normal, from a random point outside the solid.
fn grown_surface<C: Case + ?Sized>(c: &C, rng: &mut Rng, r: f32) -> (Vec3, Vec3) {
    let b = c.region();
    let size = (b.max - b.min).max_element();
    for _ in 0..100 {
        let x = point_in(rng, &b.padded(0.5 * size));
        let q = c.closest(x);
        if let Some(n) = (x - q).try_normalize() {
            return (q + n * r, n);
        }
    }
    (b.max + Vec3::splat(r), Vec3::ONE.normalize())
}

/// A case of the given kind: origin, unit direction, a typical distance.
fn case_ray<C: Case + ?Sized>(c: &C, rng: &mut Rng, kind: Kind, r: f32) -> (Vec3, Vec3, f32) {
    let b = c.region();
    let size = (b.max - b.min).max_element() + 2.0 * r;
    match kind {
        Kind::Aimed => {
            let (p, n) = grown_surface(c, rng, r);
            let target = p - n * (r.min(size) * rng.range(-0.2, 1.0));
            let u = unit_vector(rng);
            let dist = log_uniform(rng, 0.01, 3.0) * size;
            (target - u * dist, u, dist)
        }
        Kind::Grazing | Kind::Extreme => {
            // Tangent to the grown surface, moved in or out by a tiny relative amount.
            let (p, n) = grown_surface(c, rng, r);
            let mut u = unit_vector(rng)
                .cross(n)
                .normalize_or(n.any_orthogonal_vector());
            if c.flat() {
                // A plane has no tangent that reaches it: tilt towards it (mostly) or away.
                let tilt = log_uniform(rng, 1e-4, 1e-1) * if rng.unit() < 0.7 { -1.0 } else { 1.0 };
                u = (u + n * tilt).normalize();
            }
            let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
            let off = sign * log_uniform(rng, 1e-6, 1e-1);
            let target = p + n * (off * size);
            let dist = log_uniform(rng, 0.05, 3.0) * size;
            (target - u * dist, u, dist)
        }
        Kind::Inside => {
            let o = if rng.unit() < 0.5 {
                // In the shell within r of the solid.
                let (p, n) = grown_surface(c, rng, r);
                p - n * (r * rng.range(0.0, 0.999))
            } else {
                // Near (often inside) the solid itself.
                c.closest(point_in(rng, &b))
            };
            (o, unit_vector(rng), size)
        }
        Kind::Axis => {
            let u = axis_direction(rng);
            let target = point_in(rng, &b.padded(r * 1.2));
            let dist = log_uniform(rng, 0.05, 3.0) * size;
            (target - u * dist, u, dist)
        }
        Kind::Random => {
            let o = point_in(rng, &b.padded(size));
            (o, unit_vector(rng), size)
        }
    }
}

#[derive(Debug, Default)]
struct Tally {
    cases: usize,
    per_kind: [usize; 5],
    hits: usize,
    overlapping: usize,
    excused_f64: usize,
    excused_parry: usize,
    parry_off: usize,
    worst_parry_toi: f64,
    worst_parry_normal: f64,
    failures: Vec<String>,
}

fn run<C: Case>(cases: &[C], seed: u64) -> Tally {
    let mut rng = Rng::new(seed);
    let mut t = Tally::default();
    let name = cases[0].name();
    let show_excused = std::env::var_os("SHOW_EXCUSED").is_some();
    for i in 0..CASES {
        let c = &cases[i % cases.len()];
        let kind = pick_kind(&mut rng);
        let r = if rng.unit() < 0.05 {
            log_uniform(&mut rng, 1e-6, 1e-3)
        } else {
            log_uniform(&mut rng, 1e-3, 3.0)
        };
        let (o, u, dist) = case_ray(c, &mut rng, kind, r);
        let (d, max) = segment(&mut rng, o, u, dist, (1e-2, 1e2));
        t.cases += 1;
        t.per_kind[kind as usize] += 1;
        let scale = c
            .scale()
            .max(o.abs().max_element() as f64)
            .max(r as f64)
            .max(1.0);
        let (o64, d64, max64, r64) = (o.as_dvec3(), d.as_dvec3(), max as f64, r as f64);
        let dl = d64.length();
        let exact = c.exact(o64, d64, max64, r64);
        let pg = c.pentagrid(o, d, max, r);
        if let Some(h) = pg {
            t.hits += 1;
            t.overlapping += usize::from(h.toi == 0.0);
            if !valid_hit(&h, max) {
                t.failures.push(format!(
                    "{name}: invalid hit {h:?} o={o:?} d={d:?} max={max} r={r}"
                ));
            }
        }
        let a = pg.map(|h| (h.toi as f64, h.normal.as_dvec3()));
        let e = exact.map(|h| (h.toi, h.normal));
        let pp = parry_cast(c, o, d, max, r);
        let p = pp.map(|(t, n)| (t as f64, n.as_dvec3()));
        let gjk = c.parry_shape().2;
        let parry_slack = if gjk {
            (PARRY_TOI_SLACK * scale, PARRY_NORMAL_SLACK)
        } else {
            (0.0, 0.0)
        };
        let mut judge = Judge::new(a, e, dl, scale, || {
            band(
                |o, d, m, r| c.exact(o, d, m, r),
                &exact,
                (o64, d64, max64),
                Some(r64),
                scale,
            )
        });
        let detail = |what: &str, against: &str, bb: &Band| {
            format!(
                "{name}: {what} differs from {against}: o={o:?} d={d:?} max={max} r={r} ({kind:?}) \
                 pentagrid={pg:?} parry={pp:?} f64={exact:?} band={bb:?} shape={}",
                c.describe()
            )
        };
        match judge.vs_f64() {
            Outcome::Agree => {}
            Outcome::Excused(what, bb) => {
                t.excused_f64 += 1;
                if show_excused {
                    println!("excused: {}", detail(what, "f64", &bb));
                }
            }
            Outcome::Fail(what, bb) => t.failures.push(detail(what, "f64", &bb)),
            other => unreachable!("{other:?}"),
        }
        if let (Some((ta, na)), Some((tp, np))) = (a, p) {
            if ta > 0.0 && tp > 0.0 {
                t.worst_parry_toi = t.worst_parry_toi.max((ta - tp).abs() * dl / scale);
                let bb = judge.band();
                if !bb.piece && !bb.flips {
                    t.worst_parry_normal = t.worst_parry_normal.max((na - np).abs().max_element());
                }
            }
        }
        match judge.vs_parry(p, parry_slack, parry_slack, None, gjk) {
            Outcome::Agree => {}
            // Explained by the band, or ill-conditioned for the f64 model too: parry's own
            // error adds to it.
            Outcome::Excused(..) => t.excused_parry += 1,
            // GJK's own error: pentagrid agrees with the f64 model.
            Outcome::Off(_) => t.parry_off += 1,
            Outcome::Fail(what, bb) => t.failures.push(detail(what, "parry", &bb)),
            other => unreachable!("{other:?}"),
        }
    }
    println!(
        "{name}: {} cases (aimed {}, grazing {}, overlapping {}, axis {}, random {}); {} hits ({} at \
         t = 0); excused: {} vs f64, {} vs parry; parry (GJK) off where pentagrid matches f64: {}; largest non-zero toi difference from parry {:.1e} \
         of the scale, normal component {:.1e} (off the band); failures: {}",
        t.cases,
        t.per_kind[0],
        t.per_kind[1],
        t.per_kind[2],
        t.per_kind[3],
        t.per_kind[4],
        t.hits,
        t.overlapping,
        t.excused_f64,
        t.excused_parry,
        t.parry_off,
        t.worst_parry_toi,
        t.worst_parry_normal,
        t.failures.len()
    );
    assert!(t.cases >= 10_000);
    assert!(
        t.failures.is_empty(),
        "{} failures, the first ones:\n{}",
        t.failures.len(),
        t.failures[..t.failures.len().min(8)].join("\n")
    );
    assert!(
        t.hits > t.cases / 5 && t.hits < t.cases * 95 / 100,
        "{name}: {} hits of {}",
        t.hits,
        t.cases
    );
    assert!(
        t.overlapping > t.cases / 20,
        "{name}: only {} overlapping starts",
        t.overlapping
    );
    assert!(
        (t.parry_off as f64) <= MAX_PARRY_OFF * t.cases as f64,
        "{name}: parry off on {} cases",
        t.parry_off
    );
    let parry_limit = if cases[0].parry_shape().2 {
        MAX_EXCUSED_GJK
    } else {
        MAX_EXCUSED
    };
    for (what, n, limit) in [
        ("f64", t.excused_f64, MAX_EXCUSED),
        ("parry", t.excused_parry, parry_limit),
    ] {
        assert!(
            (n as f64) < limit * t.cases as f64,
            "{name}: {n} excused disagreements with {what}"
        );
    }
    t
}

// ---------------------------------------------------------------------------------------
// f64 pieces

/// The interval of a line inside the capsule of radius `r` around segment `a`–`b`: the hull
/// of the two end balls and the side cylinder within the segment's slab.
fn capsule64(a: DVec3, b: DVec3, r: f64, o: DVec3, d: DVec3) -> [Option<(f64, f64)>; 3] {
    let mut side = None;
    if let Some(e) = (b - a).try_normalize() {
        let w = o - a;
        let (wr, dr) = (w - e * w.dot(e), d - e * d.dot(e));
        let cyl = ball64(wr, dr, r);
        side = intersect(cyl, slab64(w.dot(e), d.dot(e), 0.0, (b - a).length()));
    }
    [ball64(o - a, d, r), ball64(o - b, d, r), side]
}

/// The rounded box `[-h, h]` grown by `r`, in its own frame: three boxes grown along one axis,
/// twelve edge capsules (their cylinders and corner balls).
fn rounded_box64(h: DVec3, r: f64, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
    let q = o - o.clamp(-h, h);
    if q.length() <= r {
        return Some(Exact::inside());
    }
    let mut pieces: Vec<Option<(f64, f64)>> = Vec::with_capacity(3 + 36);
    for k in 0..3 {
        let mut g = h;
        g[k] += r;
        let iv = (0..3).try_fold((f64::NEG_INFINITY, f64::INFINITY), |acc, i| {
            intersect(Some(acc), slab64(o[i], d[i], -g[i], g[i]))
        });
        pieces.push(iv);
    }
    for k in 0..3 {
        // Edges along axis k.
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        for (si, sj) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let mut a = DVec3::ZERO;
            a[i] = si * h[i];
            a[j] = sj * h[j];
            let mut b = a;
            a[k] = -h[k];
            b[k] = h[k];
            pieces.extend(capsule64(a, b, r, o, d));
        }
    }
    let (toi, piece) = earliest(&pieces, max)?;
    // Corner balls are shared by three edges: one piece id per corner.
    let piece = if piece >= 3 && (piece - 3) % 3 != 2 {
        let p = o + d * toi;
        1000 + (p.x > 0.0) as u64 + 2 * (p.y > 0.0) as u64 + 4 * (p.z > 0.0) as u64
    } else {
        piece
    };
    let p = o + d * toi;
    Some(Exact::hit(toi, (p - p.clamp(-h, h)).normalize(), piece))
}

// ---------------------------------------------------------------------------------------
// The shapes

impl Case for SphereCase {
    fn name(&self) -> &'static str {
        "Sphere"
    }
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<RayHit> {
        self.shape.cast_local_sphere(o, d, max, r)
    }
    fn parry_shape(&self) -> (&dyn parry3d::shape::Shape, Pose, bool) {
        (
            &self.parry,
            Pose::from_translation(pv(self.shape.center())),
            false,
        )
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64, r: f64) -> Option<Exact> {
        let c = self.shape.center().as_dvec3();
        let big = self.shape.radius() as f64 + r;
        let w = o - c;
        if w.length() <= big {
            return Some(Exact::inside());
        }
        let (toi, _) = earliest(&[ball64(w, d, big)], max)?;
        Some(Exact::hit(toi, (w + d * toi).normalize(), 0))
    }
    fn scale(&self) -> f64 {
        self.shape
            .center()
            .abs()
            .max_element()
            .max(self.shape.radius()) as f64
    }
    fn closest(&self, p: Vec3) -> Vec3 {
        let (c, r) = (self.shape.center(), self.shape.radius());
        let w = p - c;
        if w.length() <= r {
            p
        } else {
            c + w.normalize() * r
        }
    }
    fn region(&self) -> Aabb {
        self.shape.local_aabb()
    }
}

impl Case for PlaneCase {
    fn name(&self) -> &'static str {
        "HalfSpace"
    }
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<RayHit> {
        self.shape.cast_local_sphere(o, d, max, r)
    }
    fn parry_shape(&self) -> (&dyn parry3d::shape::Shape, Pose, bool) {
        (&self.parry, self.pose, false)
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64, r: f64) -> Option<Exact> {
        let n = self.shape.normal().as_dvec3().normalize();
        let s0 = n.dot(o - self.point.as_dvec3()) - r;
        if s0 <= 0.0 {
            return Some(Exact::inside());
        }
        let rate = n.dot(d);
        if rate >= 0.0 {
            return None;
        }
        let toi = s0 / -rate;
        (toi <= max).then_some(Exact::hit(toi, n, 0))
    }
    fn scale(&self) -> f64 {
        self.point.abs().max_element() as f64
    }
    fn closest(&self, p: Vec3) -> Vec3 {
        let s = self.shape.signed_distance(p);
        if s <= 0.0 {
            p
        } else {
            p - self.shape.normal() * s
        }
    }
    fn region(&self) -> Aabb {
        Aabb::new(self.point - Vec3::splat(5.0), self.point + Vec3::splat(5.0))
    }
    fn flat(&self) -> bool {
        true
    }
}

impl Case for CapsuleCase {
    fn name(&self) -> &'static str {
        "Capsule"
    }
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<RayHit> {
        self.shape.cast_local_sphere(o, d, max, r)
    }
    fn parry_shape(&self) -> (&dyn parry3d::shape::Shape, Pose, bool) {
        (&self.parry, Pose::IDENTITY, true)
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64, r: f64) -> Option<Exact> {
        let (a, b) = (self.shape.a().as_dvec3(), self.shape.b().as_dvec3());
        let big = self.shape.radius() as f64 + r;
        if (o - seg_closest64(a, b, o)).length() <= big {
            return Some(Exact::inside());
        }
        let (toi, piece) = earliest(&capsule64(a, b, big, o, d), max)?;
        let p = o + d * toi;
        Some(Exact::hit(
            toi,
            (p - seg_closest64(a, b, p)).normalize(),
            piece,
        ))
    }
    fn scale(&self) -> f64 {
        let s = self.shape;
        s.a().abs().max(s.b().abs()).max_element().max(s.radius()) as f64
    }
    fn closest(&self, p: Vec3) -> Vec3 {
        let s = self.shape;
        let q = seg_closest64(s.a().as_dvec3(), s.b().as_dvec3(), p.as_dvec3()).as_vec3();
        let w = p - q;
        if w.length() <= s.radius() {
            p
        } else {
            q + w.normalize() * s.radius()
        }
    }
    fn region(&self) -> Aabb {
        self.shape.local_aabb()
    }
}

impl Case for CuboidCase {
    fn name(&self) -> &'static str {
        "Cuboid"
    }
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<RayHit> {
        self.shape.cast_local_sphere(o, d, max, r)
    }
    fn parry_shape(&self) -> (&dyn parry3d::shape::Shape, Pose, bool) {
        (
            &self.parry,
            Pose::from_translation(pv(self.shape.center())),
            true,
        )
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64, r: f64) -> Option<Exact> {
        let c = self.shape.center().as_dvec3();
        rounded_box64(self.shape.half_extents().as_dvec3(), r, o - c, d, max)
    }
    fn scale(&self) -> f64 {
        let s = self.shape;
        s.center()
            .abs()
            .max_element()
            .max(s.half_extents().max_element()) as f64
    }
    fn closest(&self, p: Vec3) -> Vec3 {
        let b = self.shape.local_aabb();
        p.clamp(b.min, b.max)
    }
    fn region(&self) -> Aabb {
        self.shape.local_aabb()
    }
}

impl Case for ObbCase {
    fn name(&self) -> &'static str {
        "Obb"
    }
    fn describe(&self) -> String {
        format!("{:?}", self.shape)
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32, r: f32) -> Option<RayHit> {
        self.shape.cast_local_sphere(o, d, max, r)
    }
    fn parry_shape(&self) -> (&dyn parry3d::shape::Shape, Pose, bool) {
        (
            &self.parry,
            Pose::from_parts(pv(self.center), pq(self.rotation)),
            true,
        )
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64, r: f64) -> Option<Exact> {
        let q = dq(self.rotation);
        let inv = q.inverse();
        let (lo, ld) = (inv * (o - self.center.as_dvec3()), inv * d);
        rounded_box64(self.half.as_dvec3(), r, lo, ld, max).map(|h| Exact {
            normal: q * h.normal,
            ..h
        })
    }
    fn scale(&self) -> f64 {
        self.center.abs().max_element().max(self.half.max_element()) as f64
    }
    fn closest(&self, p: Vec3) -> Vec3 {
        let l = self.shape.to_local(p);
        self.rotation * l.clamp(-self.half, self.half) + self.center
    }
    fn region(&self) -> Aabb {
        self.shape.local_aabb()
    }
}

fn instances<C>(seed: u64, make: impl Fn(&mut Rng) -> C) -> Vec<C> {
    let mut rng = Rng::new(seed);
    (0..INSTANCES).map(|_| make(&mut rng)).collect()
}

#[test]
fn sphere_cast_sphere_matches_parry() {
    run(&instances(0x5CA5_0001, SphereCase::random), 0x5CA5_1001);
}

#[test]
fn sphere_cast_half_space_matches_parry() {
    run(&instances(0x5CA5_0002, PlaneCase::random), 0x5CA5_1002);
}

#[test]
fn sphere_cast_capsule_matches_parry() {
    run(&instances(0x5CA5_0003, CapsuleCase::random), 0x5CA5_1003);
}

#[test]
fn sphere_cast_cuboid_matches_parry() {
    run(&instances(0x5CA5_0004, CuboidCase::random), 0x5CA5_1004);
}

#[test]
fn sphere_cast_obb_matches_parry() {
    run(&instances(0x5CA5_0005, ObbCase::random), 0x5CA5_1005);
}

// ---------------------------------------------------------------------------------------
// Sphere-traced SDFs and unions against a brute-force march

/// Distance from a point to a solid (0 inside), for membership of the grown solid.
trait Distance {
    fn distance(&self, p: Vec3) -> f32;
}

impl Distance for Sphere {
    fn distance(&self, p: Vec3) -> f32 {
        ((p - self.center()).length() - self.radius()).max(0.0)
    }
}

impl Distance for Cuboid {
    fn distance(&self, p: Vec3) -> f32 {
        let b = self.local_aabb();
        (p - p.clamp(b.min, b.max)).length()
    }
}

impl Distance for Capsule {
    fn distance(&self, p: Vec3) -> f32 {
        let q = seg_closest64(self.a().as_dvec3(), self.b().as_dvec3(), p.as_dvec3());
        ((p.as_dvec3() - q).length() as f32 - self.radius()).max(0.0)
    }
}

impl Distance for HalfSpace {
    fn distance(&self, p: Vec3) -> f32 {
        self.signed_distance(p).max(0.0)
    }
}

impl<S: Distance + Shape> Distance for Transformed<S> {
    fn distance(&self, p: Vec3) -> f32 {
        self.shape().distance(self.to_local(p))
    }
}

impl<A: Distance + pentagrid::shape::RaySpans, B: Distance + pentagrid::shape::RaySpans> Distance
    for Union<A, B>
{
    fn distance(&self, p: Vec3) -> f32 {
        self.a().distance(p).min(self.b().distance(p))
    }
}

/// A torus around the Y axis as a signed distance function (exact).
struct TorusSdf {
    c: Vec3,
    major: f32,
    minor: f32,
}

impl Sdf for TorusSdf {
    fn distance(&self, p: Vec3) -> f32 {
        let p = p - self.c;
        Vec2::new(Vec2::new(p.x, p.z).length() - self.major, p.y).length() - self.minor
    }
    fn bounds(&self) -> Aabb {
        let e = Vec3::new(self.major + self.minor, self.minor, self.major + self.minor);
        Aabb::new(self.c - e, self.c + e)
    }
}

impl<F: Sdf> Distance for SphereTraced<F> {
    fn distance(&self, p: Vec3) -> f32 {
        self.sdf().distance(p).max(0.0)
    }
}

/// The solid's outward normal grown by any radius at `p` outside it: the direction of the
/// distance function's increase (central differences, in f64 steps of `h`).
fn distance_normal<S: Distance>(s: &S, p: Vec3, h: f32) -> Vec3 {
    let g = Vec3::new(
        s.distance(p + Vec3::X * h) - s.distance(p - Vec3::X * h),
        s.distance(p + Vec3::Y * h) - s.distance(p - Vec3::Y * h),
        s.distance(p + Vec3::Z * h) - s.distance(p - Vec3::Z * h),
    );
    g.normalize_or_zero()
}

/// March the centre along `o + t d`, `t ∈ [0, max]`, in `steps` steps: the first sample
/// within `r` of the solid.
fn march<S: Distance>(s: &S, o: Vec3, d: Vec3, max: f32, r: f32, steps: usize) -> Option<f32> {
    (0..=steps)
        .map(|i| max * i as f32 / steps as f32)
        .find(|&t| s.distance(o + d * t) <= r)
}

/// Sphere casts of `make`'s shapes against the march. `tolerance` is the shape's own hit
/// tolerance (world units; 0 for exact shapes): a hit may come before the grown surface by
/// that much along the surface normal.
fn march_check<S: Distance + Shape>(
    name: &str,
    make: impl Fn(&mut Rng) -> S,
    tolerance: f32,
    seed: u64,
) {
    const RAYS: usize = 12_000;
    const STEPS: usize = 4_000;
    let mut rng = Rng::new(seed);
    let shapes: Vec<S> = (0..40).map(|_| make(&mut rng)).collect();
    let (mut hits, mut inside, mut excused, mut normals) = (0, 0, 0, 0);
    let mut failures = Vec::new();
    for i in 0..RAYS {
        let s = &shapes[i % shapes.len()];
        assert!(s.supports_radius(), "{name}");
        let r = log_uniform(&mut rng, 1e-3, 1.5);
        let b = s.local_aabb();
        let b = if b.is_finite() {
            b
        } else {
            Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0))
        };
        let size = (b.max - b.min).max_element() + 2.0 * r;
        let grown = b.padded(r);
        let o = if i % 5 == 0 {
            point_in(&mut rng, &grown) // often overlapping
        } else {
            point_in(&mut rng, &grown.padded(size))
        };
        let target = point_in(&mut rng, &grown);
        let u = (target - o).normalize_or(Vec3::X);
        let d = u * log_uniform(&mut rng, 0.1, 10.0);
        let t_end = 2.0 * size / d.length();
        let max = if i % 2 == 0 {
            t_end
        } else {
            t_end * rng.range(0.1, 1.0)
        };
        let step = max / STEPS as f32;
        let got = s.cast_local_sphere(o, d, max, r);
        let want = march(s, o, d, max, r, STEPS);
        hits += usize::from(got.is_some());
        inside += usize::from(got.is_some_and(|h| h.toi == 0.0));
        let dl = d.length();
        let eps = 1e-5 * size.max(1.0) + tolerance;
        let ok = match (got, want) {
            (None, None) => true,
            (Some(h), Some(t)) => {
                // The first sample within reach lies within one step after the entry (a hit
                // tolerance allows an earlier entry, by its slant along the ray).
                let p = o + d * h.toi;
                let n = distance_normal(s, p, (0.1 * r).min(1e-3 * size));
                let cos = (-n.dot(u)).max(0.0);
                let early = (tolerance + 1e-5 * size) / dl / cos.max(1e-2);
                let slack = step * 0.01 + t.abs() * 1e-6;
                // Grazing, a hit tolerance allows any entry where the centre is within it of
                // the grown surface.
                let toi_ok = h.toi <= t + slack
                    && if cos >= 0.05 {
                        h.toi >= t - step - slack - early
                    } else {
                        s.distance(p) <= r + eps
                    };
                // Normals where the contact is well defined: not at t = 0, not grazing.
                let normal_ok = h.toi == 0.0
                    || cos < 0.05
                    || n == Vec3::ZERO
                    || (h.normal - n).abs().max_element() < 2e-2;
                normals += usize::from(h.toi > 0.0 && cos >= 0.05);
                toi_ok && normal_ok
            }
            (Some(h), None) => {
                // A chord thinner than a step: the closest approach near the entry is within
                // reach (up to rounding and the tolerance).
                let p = o + d * h.toi;
                let closest = (0..=64)
                    .map(|k| s.distance(p + d * (step * k as f32 / 64.0)))
                    .fold(f32::INFINITY, f32::min);
                let ok = closest <= r + eps;
                excused += usize::from(ok);
                ok
            }
            (None, Some(t)) => {
                // Only a sample right at the grown boundary (within rounding) may be missed.
                let p = o + d * t;
                let ok = s.distance(p) >= r - eps;
                excused += usize::from(ok);
                ok
            }
        };
        if !ok {
            failures.push(format!(
                "{name}: o={o:?} d={d:?} max={max} r={r}: cast {got:?}, march {want:?}"
            ));
        }
    }
    println!(
        "{name}: {RAYS} sphere casts marched in {STEPS} steps; {hits} hits ({inside} at t = 0); \
         {normals} normals compared; {excused} excused (thinner than a step or on the grown \
         boundary); failures: {}",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{}",
        failures[..failures.len().min(8)].join("\n")
    );
    assert!(
        hits > RAYS / 5 && inside > RAYS / 100,
        "{hits} hits, {inside} inside"
    );
    assert!(excused * 200 < RAYS, "{excused} excused");
}

/// Tolerance of the sphere-traced shapes.
const SDF_TOL: f32 = 1e-4;

#[test]
fn sphere_cast_sdf_matches_march() {
    let c = |rng: &mut Rng| Vec3::new(rng.symmetric(3.0), rng.symmetric(3.0), rng.symmetric(3.0));
    march_check(
        "SphereTraced<ball>",
        |rng| {
            let sdf = BallSdf {
                c: c(rng),
                r: log_uniform(rng, 0.2, 2.0),
            };
            SphereTraced::new(sdf, SDF_TOL).unwrap()
        },
        SDF_TOL,
        0x5CA5_2001,
    );
    march_check(
        "SphereTraced<box>",
        |rng| {
            let h = Vec3::new(
                log_uniform(rng, 0.1, 2.0),
                log_uniform(rng, 0.1, 2.0),
                log_uniform(rng, 0.1, 2.0),
            );
            SphereTraced::new(BoxSdf { c: c(rng), h }, SDF_TOL).unwrap()
        },
        SDF_TOL,
        0x5CA5_2002,
    );
    march_check(
        "SphereTraced<torus>",
        |rng| {
            let major = log_uniform(rng, 0.5, 2.0);
            let sdf = TorusSdf {
                c: c(rng),
                major,
                minor: major * rng.range(0.1, 0.6),
            };
            SphereTraced::new(sdf, SDF_TOL).unwrap()
        },
        SDF_TOL,
        0x5CA5_2003,
    );
}

type Nested = Union<Union<Sphere, HalfSpace>, Transformed<Capsule>>;

#[test]
fn sphere_cast_union_matches_march() {
    let c = |rng: &mut Rng| Vec3::new(rng.symmetric(2.0), rng.symmetric(2.0), rng.symmetric(2.0));
    let s = |rng: &mut Rng| log_uniform(rng, 0.2, 1.5);
    march_check(
        "Union<Sphere, Cuboid>",
        |rng| {
            let h = Vec3::new(s(rng), s(rng), s(rng));
            Union::new(
                Sphere::new(c(rng), s(rng)).unwrap(),
                Cuboid::new(c(rng), h).unwrap(),
            )
        },
        0.0,
        0x5CA5_3001,
    );
    march_check(
        "Union<Capsule, Obb>",
        |rng| {
            let a = c(rng);
            let h = Vec3::new(s(rng), s(rng), s(rng)) * 0.6;
            Union::new(
                Capsule::new(a, a + unit_vector(rng) * s(rng) * 2.0, s(rng) * 0.4).unwrap(),
                Obb::oriented(c(rng), h, random_rotation(rng)).unwrap(),
            )
        },
        0.0,
        0x5CA5_3002,
    );
    march_check(
        "Union<Union<Sphere, HalfSpace>, Transformed<Capsule>>",
        |rng| -> Nested {
            let ground = HalfSpace::new(
                Vec3::new(0.0, -2.0 - s(rng), 0.0),
                unit_vector(rng) + Vec3::Y * 3.0,
            )
            .unwrap();
            let cap = Capsule::new(
                Vec3::new(0.0, -s(rng), 0.0),
                Vec3::new(0.0, s(rng), 0.0),
                s(rng) * 0.5,
            )
            .unwrap();
            Union::new(
                Union::new(Sphere::new(c(rng), s(rng)).unwrap(), ground),
                Transformed::new(cap, random_rotation(rng), c(rng)).unwrap(),
            )
        },
        0.0,
        0x5CA5_3003,
    );
}

// ---------------------------------------------------------------------------------------
// A zero radius is the ray cast, bit for bit; bad radii; what is supported

fn same_hit(a: Option<RayHit>, b: Option<RayHit>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(x), Some(y)) => {
            x.toi.to_bits() == y.toi.to_bits() && pentagrid_tests::same_bits(x.normal, y.normal)
        }
        _ => false,
    }
}

/// Random rays near `region`, each with the ray cast and the sphere cast of every radius that
/// means a point: they must agree bit for bit.
fn zero_radius_bits<S: Shape + ?Sized>(name: &str, s: &S, region: &Aabb, rng: &mut Rng) -> usize {
    let size = (region.max - region.min).max_element();
    let mut hits = 0;
    for i in 0..4_000 {
        let o = point_in(rng, &region.padded(size));
        let target = point_in(rng, region);
        let d = (target - o).normalize_or(Vec3::X) * log_uniform(rng, 1e-2, 1e2);
        let max = match i % 4 {
            0 => f32::INFINITY,
            1 => 0.0,
            _ => 3.0 * size / d.length() * rng.unit(),
        };
        let ray = s.cast_local_ray(o, d, max);
        hits += usize::from(ray.is_some());
        for r in [
            0.0,
            -0.0,
            -1.0,
            -f32::MIN_POSITIVE,
            f32::NEG_INFINITY,
            f32::NAN,
        ] {
            let sphere = s.cast_local_sphere(o, d, max, r);
            assert!(
                same_hit(ray, sphere),
                "{name}: radius {r}: ray {ray:?} vs sphere {sphere:?}, o={o:?} d={d:?} max={max}"
            );
        }
    }
    hits
}

#[test]
fn zero_radius_is_the_ray_cast_bit_for_bit() {
    let mut rng = Rng::new(0x5CA5_4001);
    let region = Aabb::new(Vec3::splat(-2.0), Vec3::splat(2.0));
    let sphere = Sphere::new(Vec3::new(0.3, -0.2, 0.1), 1.2).unwrap();
    let plane = HalfSpace::new(Vec3::new(0.0, -0.5, 0.0), Vec3::new(0.2, 1.0, -0.1)).unwrap();
    let cuboid = Cuboid::new(Vec3::new(0.1, 0.2, -0.3), Vec3::new(1.0, 0.5, 0.8)).unwrap();
    let obb = Obb::oriented(
        Vec3::ZERO,
        Vec3::new(1.0, 0.4, 0.7),
        random_rotation(&mut rng),
    )
    .unwrap();
    let capsule = Capsule::new(Vec3::new(-1.0, 0.0, 0.2), Vec3::new(1.0, 0.5, -0.2), 0.4).unwrap();
    let cylinder = Cylinder::new(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.3, 1.0, 0.0), 0.6).unwrap();
    let moved =
        Transformed::new(capsule, random_rotation(&mut rng), Vec3::new(0.2, 0.1, 0.0)).unwrap();
    let traced = SphereTraced::new(
        TorusSdf {
            c: Vec3::ZERO,
            major: 1.2,
            minor: 0.4,
        },
        1e-4,
    )
    .unwrap();
    let union = Union::new(sphere, cuboid);
    let intersection = Intersection::new(sphere, cuboid);
    let difference = Difference::new(cuboid, sphere);
    let heights: Vec<f32> = (0..25).map(|i| ((i * 7) % 5) as f32 * 0.2 - 0.5).collect();
    let field = HeightField::new(
        &heights,
        5,
        5,
        Vec3::new(-2.0, 0.0, -2.0),
        Vec2::splat(1.0),
        1.0,
    )
    .unwrap();
    let vertices = [
        Vec3::new(-1.0, -1.0, -1.0),
        Vec3::new(1.0, -1.0, -1.0),
        Vec3::new(0.0, 1.0, -1.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    let indices = [[0, 1, 2], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
    let mut nodes = [BvhNode::EMPTY; 7];
    let mesh = TriMesh::new(&vertices, &indices, &mut nodes, MeshMode::Solid).unwrap();
    let any = [
        AnyShape::Sphere(sphere),
        AnyShape::HalfSpace(plane),
        AnyShape::Cuboid(cuboid),
        AnyShape::Obb(obb),
        AnyShape::Capsule(capsule),
        AnyShape::Cylinder(cylinder),
    ];
    let mut report = Vec::new();
    let mut check = |name: &str, s: &dyn Shape| {
        let hits = zero_radius_bits(name, s, &region, &mut rng);
        assert!(hits > 200, "{name}: only {hits} hits");
        report.push(format!("{name} {hits}"));
    };
    check("Sphere", &sphere);
    check("HalfSpace", &plane);
    check("Cuboid", &cuboid);
    check("Obb", &obb);
    check("Capsule", &capsule);
    check("Cylinder", &cylinder);
    check("Transformed<Capsule>", &moved);
    check("SphereTraced<torus>", &traced);
    check("Union", &union);
    check("Intersection", &intersection);
    check("Difference", &difference);
    check("HeightField", &field);
    check("TriMesh", &mesh);
    check("&Sphere", &&sphere);
    for (k, a) in any.iter().enumerate() {
        check(&format!("AnyShape #{k}"), a);
    }
    println!(
        "4,000 rays x 6 point radii each, hits per shape: {}",
        report.join(", ")
    );
}

#[test]
fn supports_radius_where_exact() {
    let sphere = Sphere::new(Vec3::ZERO, 1.0).unwrap();
    let cuboid = Cuboid::new(Vec3::ZERO, Vec3::ONE).unwrap();
    let capsule = Capsule::new(Vec3::ZERO, Vec3::Y, 0.5).unwrap();
    let cylinder = Cylinder::new(Vec3::ZERO, Vec3::Y, 0.5).unwrap();
    let plane = HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap();
    let obb = Obb::oriented(Vec3::ZERO, Vec3::ONE, Quat::from_rotation_y(0.3)).unwrap();
    let traced = SphereTraced::new(
        BallSdf {
            c: Vec3::ZERO,
            r: 1.0,
        },
        1e-4,
    )
    .unwrap();
    assert!(sphere.supports_radius() && cuboid.supports_radius() && capsule.supports_radius());
    assert!(plane.supports_radius() && obb.supports_radius() && traced.supports_radius());
    assert!(Union::new(sphere, Union::new(cuboid, capsule)).supports_radius());
    assert!(Transformed::new(capsule, Quat::IDENTITY, Vec3::X)
        .unwrap()
        .supports_radius());
    assert!(AnyShape::Obb(obb).supports_radius() && <&Sphere as Shape>::supports_radius(&&sphere));
    // Not (yet) exact: the default, a point query.
    assert!(!cylinder.supports_radius());
    assert!(!AnyShape::Cylinder(cylinder).supports_radius());
    assert!(!Transformed::new(cylinder, Quat::IDENTITY, Vec3::X)
        .unwrap()
        .supports_radius());
    assert!(!Union::new(sphere, cylinder).supports_radius());
    assert!(!Intersection::new(sphere, cuboid).supports_radius());
    assert!(!Difference::new(cuboid, sphere).supports_radius());
}

/// Closed-form answers for the rounded box and the others, so that the comparisons above
/// cannot pass with every model wrong in the same way.
#[test]
fn known_answers() {
    let b = Cuboid::new(Vec3::ZERO, Vec3::ONE).unwrap();
    let inf = f32::INFINITY;
    let close = |h: Option<RayHit>, toi: f32, n: Vec3| {
        let h = h.unwrap_or_else(|| panic!("expected a hit at {toi}"));
        assert!((h.toi - toi).abs() < 1e-5, "{h:?} vs {toi}");
        assert!((h.normal - n).length() < 1e-5, "{h:?} vs {n:?}");
    };
    // A face.
    close(
        b.cast_local_sphere(Vec3::new(-3.0, 0.2, 0.4), Vec3::X, inf, 0.5),
        1.5,
        Vec3::NEG_X,
    );
    // An edge: the distance to the edge line, less the radius.
    let u = Vec3::new(-1.0, -1.0, 0.0).normalize();
    close(
        b.cast_local_sphere(Vec3::new(3.0, 3.0, 0.5), u, inf, 0.5),
        2.0 * 2f32.sqrt() - 0.5,
        -u,
    );
    // A corner.
    let u = Vec3::splat(-1.0).normalize();
    close(
        b.cast_local_sphere(Vec3::splat(3.0), u * 2.0, inf, 0.5),
        (2.0 * 3f32.sqrt() - 0.5) / 2.0,
        -u,
    );
    // Beside the box, falling past it: the ray misses, the ball meets an edge cylinder
    // (0.3 beside the face, 0.4 above the edge: 0.5 away).
    let o = Vec3::new(1.3, 3.0, 0.2);
    assert!(b.cast_local_ray(o, Vec3::NEG_Y, inf).is_none());
    close(
        b.cast_local_sphere(o, Vec3::NEG_Y, inf, 0.5),
        1.6,
        Vec3::new(0.6, 0.8, 0.0),
    );
    assert!(b.cast_local_sphere(o, Vec3::NEG_Y, inf, 0.29).is_none());
    // Beside a vertical edge, falling past it: a corner ball, at (y - 1)² = 0.25 - 0.18.
    let o = Vec3::new(1.3, 3.0, 1.3);
    let y = 1.0 + 0.07f32.sqrt();
    close(
        b.cast_local_sphere(o, Vec3::NEG_Y, inf, 0.5),
        3.0 - y,
        Vec3::new(0.3, y - 1.0, 0.3) / 0.5,
    );
    assert!(b.cast_local_sphere(o, Vec3::NEG_Y, inf, 0.4).is_none());
    // Overlapping at the start: in the shell, and inside the box.
    close(
        b.cast_local_sphere(Vec3::new(1.2, 0.0, 0.0), Vec3::X, 1.0, 0.5),
        0.0,
        Vec3::X,
    );
    close(
        b.cast_local_sphere(Vec3::new(1.2, 1.2, 0.0), Vec3::X, 1.0, 0.5),
        0.0,
        Vec3::new(1.0, 1.0, 0.0).normalize(),
    );
    close(
        b.cast_local_sphere(Vec3::new(0.0, 0.9, 0.0), Vec3::X, 1.0, 0.5),
        0.0,
        Vec3::Y,
    );
    // A segment that stops short, and one that ends within reach.
    assert!(b
        .cast_local_sphere(Vec3::new(-3.0, 0.0, 0.0), Vec3::X, 1.4, 0.5)
        .is_none());
    close(
        b.cast_local_sphere(Vec3::new(-3.0, 0.0, 0.0), Vec3::X, 1.5, 0.5),
        1.5,
        Vec3::NEG_X,
    );
    // The rejection box grows with the radius.
    let far = Cuboid::new(Vec3::new(10.0, 0.0, 0.0), Vec3::ONE).unwrap();
    close(
        far.cast_local_sphere(Vec3::new(10.0, 4.0, 0.0), Vec3::X, 1.0, 3.0),
        0.0,
        Vec3::Y,
    );
    // A segment entirely outside the box's own bounds meets the ball grown by 3 at x = 9 -
    // sqrt(9 - 2.5²) (it is rejected only if the rejection box grows).
    let dx = (9.0f32 - 6.25).sqrt();
    close(
        far.cast_local_sphere(Vec3::new(5.0, 3.5, 0.0), Vec3::X, 4.0, 3.0),
        4.0 - dx,
        Vec3::new(-dx, 2.5, 0.0) / 3.0,
    );

    let s = Sphere::new(Vec3::new(0.0, 5.0, 0.0), 1.0).unwrap();
    close(
        s.cast_local_sphere(Vec3::ZERO, Vec3::Y * 2.0, inf, 0.5),
        1.75,
        Vec3::NEG_Y,
    );
    let g = HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap();
    close(
        g.cast_local_sphere(Vec3::new(3.0, 4.0, 0.0), Vec3::NEG_Y, inf, 0.5),
        3.5,
        Vec3::Y,
    );
    let c = Capsule::new(Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 3.0, 0.0), 0.5).unwrap();
    close(
        c.cast_local_sphere(Vec3::new(-3.0, 2.0, 0.0), Vec3::X, inf, 0.5),
        2.0,
        Vec3::NEG_X,
    );
    let obb = Obb::oriented(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::new(1.0, 2.0, 1.0),
        Quat::from_rotation_z(core::f32::consts::FRAC_PI_2),
    )
    .unwrap();
    close(
        obb.cast_local_sphere(Vec3::new(-5.0, 0.0, 5.0), Vec3::X, inf, 0.5),
        2.5,
        Vec3::NEG_X,
    );
    let u = Union::new(s, b);
    close(
        u.cast_local_sphere(Vec3::new(0.0, 9.0, 0.0), Vec3::NEG_Y, inf, 0.5),
        2.5,
        Vec3::Y,
    );
    close(
        u.cast_local_sphere(Vec3::new(-4.0, 0.0, 0.0), Vec3::X, inf, 0.5),
        2.5,
        Vec3::NEG_X,
    );
    let t = SphereTraced::new(
        BallSdf {
            c: Vec3::ZERO,
            r: 1.0,
        },
        1e-5,
    )
    .unwrap();
    let h = t
        .cast_local_sphere(Vec3::new(0.0, 0.0, -4.0), Vec3::Z, inf, 0.5)
        .unwrap();
    assert!(
        (h.toi - 2.5).abs() < 1e-4 && (h.normal - Vec3::NEG_Z).length() < 1e-3,
        "{h:?}"
    );
}

/// Non-finite and extreme inputs: no panic, hits within range with unit normals; an infinite
/// radius fills space.
#[test]
fn bad_input_never_panics() {
    let shapes: [&dyn Shape; 6] = [
        &Sphere::new(Vec3::new(1.0, 2.0, 3.0), 1.0).unwrap(),
        &HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        &Cuboid::new(Vec3::ZERO, Vec3::new(1.0, 2.0, 0.5)).unwrap(),
        &Obb::oriented(Vec3::X, Vec3::ONE, Quat::from_rotation_x(0.4)).unwrap(),
        &Capsule::new(Vec3::ZERO, Vec3::Y, 0.5).unwrap(),
        &Union::new(
            Sphere::new(Vec3::ZERO, 1.0).unwrap(),
            Cuboid::new(Vec3::X * 3.0, Vec3::ONE).unwrap(),
        ),
    ];
    let values = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        1e-30,
        3e38,
        -3e38,
        f32::MIN_POSITIVE / 8.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ];
    let vectors: Vec<Vec3> = values
        .iter()
        .flat_map(|&a| {
            [
                Vec3::new(a, 0.5, -0.25),
                Vec3::splat(a),
                Vec3::new(2.0, a, a),
            ]
        })
        .collect();
    let mut calls = 0usize;
    for s in shapes {
        for &o in &vectors {
            for &d in &vectors {
                for &max in &[0.0, 1.0, 1e30, f32::INFINITY, -1.0, f32::NAN] {
                    // A point radius is the ray cast, whatever the ray cast does here.
                    let ray = s.cast_local_ray(o, d, max);
                    for &r in &[-1.0, f32::NAN] {
                        calls += 1;
                        assert!(same_hit(ray, s.cast_local_sphere(o, d, max, r)));
                    }
                    for &r in &[0.5, 1e-30, 3e38, f32::INFINITY] {
                        calls += 1;
                        if let Some(h) = s.cast_local_sphere(o, d, max, r) {
                            // (An infinite `max_toi` may give an infinite toi for a direction
                            // so small that the entry lies beyond f32: the ray casts' rule.)
                            let finite = h.toi.is_finite() || !max.is_finite();
                            assert!(h.toi >= 0.0 && finite, "{h:?} {o} {d} {max} {r}");
                            assert!(
                                (h.normal.length() - 1.0).abs() < 1e-4,
                                "{h:?} {o} {d} {max} {r}"
                            );
                            // (A NaN `max_toi` is no bound for the ray casts.)
                            let within = h.toi == 0.0 || h.toi <= max || max.is_nan();
                            assert!(within, "{h:?} {o} {d} {max} {r}");
                        }
                    }
                }
            }
        }
        // An infinite radius: everything overlaps at t = 0.
        let h = s.cast_local_sphere(Vec3::new(50.0, 60.0, -70.0), Vec3::X, 1.0, f32::INFINITY);
        assert_eq!(h.map(|h| h.toi), Some(0.0));
    }
    println!("{calls} sphere casts with non-finite or extreme input");
}
