//! Differential and by-construction tests of the capsule, cylinder, height field, triangle
//! mesh, CSG and sphere-traced SDF shapes.
//!
//! # Against parry3d and an f64 model
//! `Capsule`, `Cylinder`, `HeightField` and `TriMesh` (both modes) are compared ray by ray
//! with parry3d's `cast_ray_and_get_normal` (`solid = true`) and with an independent f64
//! evaluation of the same solid (analytic for the capsule and cylinder, brute force over
//! every face for the height field and the mesh). Seeded random rays of five kinds: aimed at
//! the shape, grazing it (tangent to the surface, at rims, exactly through mesh edges and
//! vertices), starting inside it, along the axes, and unconstrained; direction lengths over
//! four decades, half of them with a finite `max_toi`.
//!
//! Parry is compared where it models the same thing: its height field and triangle mesh are
//! surfaces, not solids, so rays that start inside them (and height-field rays that enter
//! through a side wall or the bottom) are compared with the f64 model only.
//!
//! # Tolerances
//! - time of impact, as a travelled length `toi |dir|`: within `1e-4` of the hit distance
//!   plus `1e-5` of the ray's coordinate scale;
//! - normals: every component within `1e-3`, compared when both tois are non-zero;
//! - an origin inside the solid must give `toi = 0` on both sides.
//!
//! A disagreement is *excused* (counted) when the f64 answer itself changes under
//! perturbations of relative size `1e-5` of the ray (hit/miss flips, the entered face
//! changes, or the toi or normal moves by more than the difference): f32 rounding decides
//! those. Against parry, a ray passing within `1e-5` (relative) of a mesh edge is also
//! excused: parry's triangle test is not watertight there, pentagrid's is (and must then
//! agree with the f64 model). Every other disagreement fails; excused ones must stay below
//! 2% of the rays against the f64 model and 3% against parry (they are 0.1–2%, nearly all
//! from the deliberately grazing and edge-aimed rays; parry is not watertight at edges).
//! Parry casts rays on cylinders by GJK, not analytically: against it the cylinder gets an extra `1e-3` of the scale on the toi and `3e-2` on the normal, and
//! up to 3% of rays where parry is off while pentagrid matches the f64 model (5% excused).
//! Parry 0.31's height-field walk misses a few entries that pentagrid and the f64 brute force
//! agree on: up to 1% of the compared rays, counted.
//!
//! # By construction
//! CSG trees are checked against a brute-force point-membership march along each ray;
//! sphere-traced SDFs against the analytic sphere and box.

use glam::{DVec3, Quat, Vec2, Vec3};
use parry3d::math::{Pose, Rotation as PRot, Vector as PVec};
use parry3d::query::{Ray, RayCast};
use pentagrid::shape::{
    BvhNode, Capsule, Cuboid, Cylinder, Difference, HeightField, Intersection, MeshMode, Obb,
    RayHit, RaySpans, Sdf, Shape, Sphere, SphereTraced, Transformed, TriMesh, Union,
};
use pentagrid::Aabb;
use pentagrid_tests::cases::CapsuleCase;
use pentagrid_tests::differential::{
    ball64, band, d3, gv, pick_kind, pv, seg_closest64, segment, slab64, valid_hit, BallSdf, Band,
    BoxSdf, Exact, Judge, Kind, Outcome, INSIDE,
};
use pentagrid_tests::{axis_direction, log_uniform, point_in, random_rotation, unit_vector, Rng};
use std::time::Instant;

/// Largest fraction of excused disagreements with the f64 model (a quarter of the rays are
/// deliberately grazing or aimed exactly at edges and vertices).
const MAX_EXCUSED_F64: f64 = 2e-2;
/// Largest fraction of excused disagreements with parry (but see `Case::parry_excused`).
const MAX_EXCUSED_PARRY: f64 = 3e-2;

// ---------------------------------------------------------------------------------------
// The run loop (the shared harness is `pentagrid_tests::differential`)

/// A shape under test.
trait Case {
    fn name(&self) -> String;
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit>;
    /// Parry's answer, or `None` when parry does not model this ray (see the module docs).
    fn parry(
        &self,
        o: Vec3,
        d: Vec3,
        max: f32,
        exact: &Option<Exact>,
    ) -> Option<Option<(f32, Vec3)>>;
    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact>;
    fn scale(&self) -> f64;
    /// Origin, unit direction and a typical distance.
    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32);
    /// Extra tolerance against parry for its algorithm's own error: travelled length (as a
    /// fraction of the coordinate scale) and normal components.
    fn parry_slack(&self) -> (f64, f64) {
        (0.0, 0.0)
    }
    /// Largest fraction of rays where parry may disagree while pentagrid agrees with the f64
    /// model (parry's own errors; see the test's docs).
    fn parry_defects(&self) -> f64 {
        0.0
    }
    /// Largest fraction of excused disagreements with parry.
    fn parry_excused(&self) -> f64 {
        MAX_EXCUSED_PARRY
    }
}

#[derive(Debug, Default)]
struct Tally {
    rays: usize,
    per_kind: [usize; 5],
    hits: usize,
    inside_hits: usize,
    parry_compared: usize,
    excused_f64: usize,
    excused_parry: usize,
    excused_edge: usize,
    parry_off: usize,
    failures: Vec<String>,
}

fn run<C: Case>(cases: &[C], rays: usize, seed: u64) -> Tally {
    let mut rng = Rng::new(seed);
    let mut t = Tally::default();
    let name = cases[0].name();
    for i in 0..rays {
        let c = &cases[i % cases.len()];
        let kind = pick_kind(&mut rng);
        let (o, u, dist) = c.ray(&mut rng, kind);
        let (d, max) = segment(&mut rng, o, u, dist, (1e-2, 1e2));
        t.rays += 1;
        t.per_kind[kind as usize] += 1;
        let scale = c.scale().max(o.abs().max_element() as f64).max(1.0);
        let (o64, d64, max64) = (d3(o), d3(d), max as f64);
        let dl = d64.length();
        let exact = c.exact(o64, d64, max64);
        let pg = c.pentagrid(o, d, max);
        if let Some(h) = pg {
            t.hits += 1;
            t.inside_hits += usize::from(h.toi == 0.0);
            if !valid_hit(&h, max) {
                t.failures.push(format!(
                    "{name}: invalid hit {h:?} o={o:?} d={d:?} max={max}"
                ));
            }
        }
        let a = pg.map(|h| (h.toi as f64, d3(h.normal)));
        let e = exact.map(|h| (h.toi, h.normal));
        let pp = c.parry(o, d, max, &exact);
        let mut judge = Judge::new(a, e, dl, scale, || {
            band(
                |o, d, m, _| c.exact(o, d, m),
                &exact,
                (o64, d64, max64),
                None,
                scale,
            )
        });
        let detail = |what: &str, against: &str, bb: &Band| {
            format!(
                "{name}: {what} differs from {against}: o={o:?} d={d:?} max={max} ({kind:?}) pentagrid={pg:?} \
                 parry={pp:?} f64={exact:?} band={bb:?}"
            )
        };
        match judge.vs_f64() {
            Outcome::Agree => {}
            Outcome::Excused(..) => t.excused_f64 += 1,
            Outcome::Fail(what, bb) => t.failures.push(detail(what, "f64", &bb)),
            other => unreachable!("{other:?}"),
        }
        if let Some(p) = pp {
            t.parry_compared += 1;
            let p = p.map(|(t, n)| (t as f64, d3(n)));
            let (st, sn) = c.parry_slack();
            let edge = Some(exact.is_some_and(|x| x.edge));
            match judge.vs_parry(
                p,
                (st * scale, sn),
                (0.0, 0.0),
                edge,
                c.parry_defects() > 0.0,
            ) {
                Outcome::Agree => {}
                Outcome::Excused(..) => t.excused_parry += 1,
                // Through (or within rounding of) an edge, where parry is not watertight.
                Outcome::Edge(_) => t.excused_edge += 1,
                Outcome::Off(_) => t.parry_off += 1,
                Outcome::Fail(what, bb) => t.failures.push(detail(what, "parry", &bb)),
            }
        }
    }
    println!(
        "{name}: {} rays (aimed {}, grazing {}, inside {}, axis {}, random {}); {} hits ({} from inside); \
         {} compared with parry; excused: {} vs f64, {} vs parry, {} vs parry at mesh edges; parry off \
         where pentagrid matches f64: {}; failures: {}",
        t.rays,
        t.per_kind[0],
        t.per_kind[1],
        t.per_kind[2],
        t.per_kind[3],
        t.per_kind[4],
        t.hits,
        t.inside_hits,
        t.parry_compared,
        t.excused_f64,
        t.excused_parry,
        t.excused_edge,
        t.parry_off,
        t.failures.len()
    );
    assert!(t.rays >= 10_000);
    let off = t.parry_off as f64 / t.parry_compared.max(1) as f64;
    assert!(
        off <= cases[0].parry_defects(),
        "{name}: parry off on {} rays",
        t.parry_off
    );
    assert!(
        t.failures.is_empty(),
        "{} failures, the first ones:\n{}",
        t.failures.len(),
        t.failures[..t.failures.len().min(8)].join("\n")
    );
    assert!(
        t.hits > t.rays / 5 && t.hits < t.rays * 95 / 100,
        "{name}: {} hits of {}",
        t.hits,
        t.rays
    );
    let f64_frac = t.excused_f64 as f64 / t.rays as f64;
    assert!(
        f64_frac < MAX_EXCUSED_F64,
        "{name}: {} excused vs f64",
        t.excused_f64
    );
    let parry_frac = (t.excused_parry + t.excused_edge) as f64 / t.parry_compared.max(1) as f64;
    assert!(
        parry_frac < cases[0].parry_excused(),
        "{name}: {} excused vs parry",
        t.excused_parry + t.excused_edge
    );
    assert!(
        t.parry_compared >= t.rays / 2,
        "{name}: only {} compared with parry",
        t.parry_compared
    );
    t
}

/// A relative offset from a tangent: `[1e-6, 1e-1]`, either side.
fn graze(rng: &mut Rng) -> f32 {
    let s = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    s * log_uniform(rng, 1e-6, 1e-1)
}

/// A ray from outside towards `target`, with a unit direction.
fn toward(rng: &mut Rng, target: Vec3, reach: f32) -> (Vec3, Vec3, f32) {
    let u = unit_vector(rng);
    let dist = log_uniform(rng, 0.01, 3.0) * reach;
    (target - u * dist, u, dist)
}

/// Generic rays for a shape with a surface sampler and a membership test.
fn generic_ray(
    rng: &mut Rng,
    kind: Kind,
    bbox: &Aabb,
    surface: &dyn Fn(&mut Rng) -> (Vec3, Vec3),
    inside: &dyn Fn(Vec3) -> bool,
) -> (Vec3, Vec3, f32) {
    let size = (bbox.max - bbox.min).max_element();
    match kind {
        Kind::Aimed => {
            let (p, n) = surface(rng);
            let target = p - n * (size * 0.05 * rng.range(-0.2, 1.0));
            toward(rng, target, size)
        }
        Kind::Grazing | Kind::Extreme => {
            // Tangent to the surface at a sampled point, moved in or out by a tiny amount.
            let (p, n) = surface(rng);
            let u = (unit_vector(rng) - n * unit_vector(rng).dot(n))
                .cross(n)
                .normalize_or(n.any_orthogonal_vector());
            let target = p + n * (graze(rng) * size);
            let dist = size * log_uniform(rng, 0.05, 3.0);
            (target - u * dist, u, dist)
        }
        Kind::Inside => {
            for _ in 0..200 {
                let p = point_in(rng, bbox);
                if inside(p) {
                    return (p, unit_vector(rng), size);
                }
            }
            toward(rng, bbox.center(), size)
        }
        Kind::Axis => {
            let u = axis_direction(rng);
            let target = point_in(rng, &bbox.padded(size * 0.1));
            let dist = size * log_uniform(rng, 0.05, 3.0);
            (target - u * dist, u, dist)
        }
        Kind::Random => {
            let o = point_in(rng, &bbox.padded(size));
            (o, unit_vector(rng), size)
        }
    }
}

// ---------------------------------------------------------------------------------------
// Capsule

/// The interval of a line in an infinite cylinder of radius `r` around axis `a + s e`.
fn side64(a: DVec3, e: DVec3, r: f64, o: DVec3, d: DVec3) -> Option<(f64, f64)> {
    let w = o - a;
    let wr = w - e * w.dot(e);
    let dr = d - e * d.dot(e);
    let (qa, qb, qc) = (dr.length_squared(), wr.dot(dr), wr.length_squared() - r * r);
    if qa < 1e-30 {
        return if qc <= 0.0 {
            Some((f64::NEG_INFINITY, f64::INFINITY))
        } else {
            None
        };
    }
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-qb - s) / qa, (-qb + s) / qa))
}

impl Case for CapsuleCase {
    fn name(&self) -> String {
        "Capsule".into()
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }
    fn parry(&self, o: Vec3, d: Vec3, max: f32, _: &Option<Exact>) -> Option<Option<(f32, Vec3)>> {
        let h =
            self.parry
                .cast_ray_and_get_normal(&Pose::IDENTITY, &Ray::new(pv(o), pv(d)), max, true);
        Some(h.map(|h| (h.time_of_impact, gv(h.normal))))
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let (a, b, r) = (
            d3(self.shape.a()),
            d3(self.shape.b()),
            self.shape.radius() as f64,
        );
        if (o - seg_closest64(a, b, o)).length() <= r {
            return Some(Exact::inside());
        }
        let mut best: Option<(f64, u64)> = None;
        let mut take = |iv: Option<(f64, f64)>, face: u64| {
            if let Some((t0, t1)) = iv {
                if t0 <= t1 && t1 >= 0.0 && best.is_none_or(|(bt, _)| t0 < bt) {
                    best = Some((t0, face));
                }
            }
        };
        take(ball64(o - a, d, r), 0);
        take(ball64(o - b, d, r), 1);
        if let Some(e) = (b - a).try_normalize() {
            if let (Some(s), Some(l)) = (
                side64(a, e, r, o, d),
                slab64((o - a).dot(e), d.dot(e), 0.0, (b - a).length()),
            ) {
                take(Some((s.0.max(l.0), s.1.min(l.1))), 2);
            }
        }
        let (t, face) = best?;
        if t > max {
            return None;
        }
        let p = o + d * t;
        Some(Exact {
            toi: t,
            normal: (p - seg_closest64(a, b, p)).normalize(),
            piece: face,
            edge: false,
        })
    }
    fn scale(&self) -> f64 {
        self.shape
            .a()
            .abs()
            .max(self.shape.b().abs())
            .max_element()
            .max(self.shape.radius()) as f64
    }
    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let s = self.shape;
        let surface = |rng: &mut Rng| {
            let q = s.a().lerp(s.b(), rng.unit());
            let n = unit_vector(rng);
            (q + n * s.radius(), n)
        };
        generic_ray(rng, kind, &s.local_aabb(), &surface, &|p| s.contains(p))
    }
}

// ---------------------------------------------------------------------------------------
// Cylinder

struct CylinderCase {
    shape: Cylinder,
    parry: parry3d::shape::Cylinder,
    pose: Pose,
}

impl CylinderCase {
    fn random(rng: &mut Rng) -> CylinderCase {
        let c = Vec3::new(
            rng.symmetric(10.0),
            rng.symmetric(10.0),
            rng.symmetric(10.0),
        );
        let half = log_uniform(rng, 0.05, 4.0);
        let r = log_uniform(rng, 0.05, 3.0);
        // Axis-aligned for a third of them (exact caps), random otherwise.
        let q = if rng.unit() < 0.33 {
            Quat::IDENTITY
        } else {
            random_rotation(rng)
        };
        let e = q * Vec3::Y;
        let shape = Cylinder::new(c - e * half, c + e * half, r).unwrap();
        CylinderCase {
            shape,
            parry: parry3d::shape::Cylinder::new(half, r),
            pose: Pose::from_parts(pv(c), PRot::from_array(q.to_array())),
        }
    }
}

impl Case for CylinderCase {
    fn name(&self) -> String {
        "Cylinder".into()
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }
    fn parry(&self, o: Vec3, d: Vec3, max: f32, _: &Option<Exact>) -> Option<Option<(f32, Vec3)>> {
        let h = self
            .parry
            .cast_ray_and_get_normal(&self.pose, &Ray::new(pv(o), pv(d)), max, true);
        Some(h.map(|h| (h.time_of_impact, gv(h.normal))))
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let (a, b, r) = (
            d3(self.shape.a()),
            d3(self.shape.b()),
            self.shape.radius() as f64,
        );
        let e = (b - a).normalize();
        let len = (b - a).length();
        let (h, rad) = ((o - a).dot(e), ((o - a) - e * (o - a).dot(e)).length());
        if h >= 0.0 && h <= len && rad <= r {
            return Some(Exact::inside());
        }
        let s = side64(a, e, r, o, d)?;
        let l = slab64((o - a).dot(e), d.dot(e), 0.0, len)?;
        let (t0, t1) = (s.0.max(l.0), s.1.min(l.1));
        if t0 > t1 || t1 < 0.0 || t0 > max {
            return None;
        }
        let p = o + d * t0;
        let (normal, face) = if l.0 >= s.0 {
            if d.dot(e) > 0.0 {
                (-e, 0)
            } else {
                (e, 1)
            }
        } else {
            let w = p - a;
            ((w - e * w.dot(e)).normalize(), 2)
        };
        Some(Exact {
            toi: t0.max(0.0),
            normal,
            piece: face,
            edge: false,
        })
    }
    fn scale(&self) -> f64 {
        self.shape
            .a()
            .abs()
            .max(self.shape.b().abs())
            .max_element()
            .max(self.shape.radius()) as f64
    }
    /// Parry casts rays on cylinders by GJK (an iterative support-map method with a
    /// tolerance), not analytically.
    fn parry_slack(&self) -> (f64, f64) {
        (1e-3, 3e-2)
    }
    fn parry_defects(&self) -> f64 {
        0.03
    }
    fn parry_excused(&self) -> f64 {
        0.05
    }
    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let s = self.shape;
        let e = (s.b() - s.a()).normalize();
        let (b1, b2) = e.any_orthonormal_pair();
        let surface = |rng: &mut Rng| {
            let ang = rng.range(0.0, core::f32::consts::TAU);
            let radial = b1 * ang.cos() + b2 * ang.sin();
            match rng.next_u64() % 4 {
                // Side.
                0 | 1 => (s.a().lerp(s.b(), rng.unit()) + radial * s.radius(), radial),
                // A cap.
                2 => {
                    let (c, n) = if rng.unit() < 0.5 {
                        (s.a(), -e)
                    } else {
                        (s.b(), e)
                    };
                    (c + radial * (s.radius() * rng.unit().sqrt()), n)
                }
                // A rim, with a diagonal normal.
                _ => {
                    let (c, n) = if rng.unit() < 0.5 {
                        (s.a(), -e)
                    } else {
                        (s.b(), e)
                    };
                    (c + radial * s.radius(), (n + radial).normalize())
                }
            }
        };
        generic_ray(rng, kind, &s.local_aabb(), &surface, &|p| s.contains(p))
    }
}

// ---------------------------------------------------------------------------------------
// Height field

struct HeightCase {
    heights: Vec<f32>,
    nx: usize,
    nz: usize,
    origin: Vec3,
    cell: Vec2,
    depth: f32,
    parry: parry3d::shape::HeightField,
    pose: Pose,
}

impl HeightCase {
    fn random(rng: &mut Rng) -> HeightCase {
        // Power-of-two cells and counts, so that parry's vertices (scaled from a unit square)
        // are bit-identical to pentagrid's.
        let nx = [5usize, 9, 17][(rng.next_u64() % 3) as usize];
        let nz = [5usize, 9, 17][(rng.next_u64() % 3) as usize];
        let cell = Vec2::new(
            [0.25f32, 0.5, 1.0, 2.0][(rng.next_u64() % 4) as usize],
            [0.25f32, 0.5, 1.0, 2.0][(rng.next_u64() % 4) as usize],
        );
        let origin = Vec3::new(rng.symmetric(8.0), rng.symmetric(3.0), rng.symmetric(8.0));
        let amp = log_uniform(rng, 0.1, 4.0);
        let (fx, fz, ph) = (
            rng.range(0.2, 1.5),
            rng.range(0.2, 1.5),
            rng.range(0.0, 6.0),
        );
        let heights: Vec<f32> = (0..nx * nz)
            .map(|k| {
                let (ix, iz) = ((k % nx) as f32, (k / nx) as f32);
                amp * ((ix * fx + ph).sin() * (iz * fz).cos() + 0.3 * rng.symmetric(1.0))
            })
            .collect();
        let size = Vec2::new((nx - 1) as f32 * cell.x, (nz - 1) as f32 * cell.y);
        let grid = parry3d::utils::Array2::from_fn(nz, nx, |i, j| heights[i * nx + j]);
        let parry = parry3d::shape::HeightField::new(grid, PVec::new(size.x, 1.0, size.y));
        let center = origin + Vec3::new(size.x * 0.5, 0.0, size.y * 0.5);
        let depth = log_uniform(rng, 0.1, 3.0);
        HeightCase {
            heights,
            nx,
            nz,
            origin,
            cell,
            depth,
            parry,
            pose: Pose::from_translation(pv(center)),
        }
    }

    fn shape(&self) -> HeightField<'_> {
        HeightField::new(
            &self.heights,
            self.nx,
            self.nz,
            self.origin,
            self.cell,
            self.depth,
        )
        .unwrap()
    }

    fn h(&self, ix: usize, iz: usize) -> f64 {
        self.heights[iz * self.nx + ix] as f64
    }

    fn size(&self) -> (f64, f64) {
        (
            (self.nx - 1) as f64 * self.cell.x as f64,
            (self.nz - 1) as f64 * self.cell.y as f64,
        )
    }

    fn floor(&self) -> f64 {
        let lo = self.heights.iter().fold(f32::INFINITY, |m, &h| m.min(h));
        (lo - self.depth) as f64
    }

    /// Surface height at local `(x, z)`, f64.
    fn h64(&self, x: f64, z: f64) -> f64 {
        let (cx, cz) = (self.cell.x as f64, self.cell.y as f64);
        let ix = ((x / cx).floor() as usize).min(self.nx - 2);
        let iz = ((z / cz).floor() as usize).min(self.nz - 2);
        let (fx, fz) = (x / cx - ix as f64, z / cz - iz as f64);
        let (h10, h01) = (self.h(ix + 1, iz), self.h(ix, iz + 1));
        if fx + fz <= 1.0 {
            let h00 = self.h(ix, iz);
            h00 + (h10 - h00) * fx + (h01 - h00) * fz
        } else {
            let h11 = self.h(ix + 1, iz + 1);
            h11 - (h11 - h01) * (1.0 - fx) - (h11 - h10) * (1.0 - fz)
        }
    }

    fn inside64(&self, l: DVec3) -> bool {
        let (sx, sz) = self.size();
        l.x >= 0.0
            && l.x <= sx
            && l.z >= 0.0
            && l.z <= sz
            && l.y >= self.floor()
            && l.y <= self.h64(l.x, l.z)
    }

    /// The top triangles of cell (ix, iz), local f64 coordinates.
    fn triangles(&self, ix: usize, iz: usize) -> [[DVec3; 3]; 2] {
        let (cx, cz) = (self.cell.x as f64, self.cell.y as f64);
        let p = |i: usize, k: usize| DVec3::new(i as f64 * cx, self.h(i, k), k as f64 * cz);
        let (p00, p10, p01, p11) = (p(ix, iz), p(ix + 1, iz), p(ix, iz + 1), p(ix + 1, iz + 1));
        [[p00, p10, p01], [p11, p01, p10]]
    }
}

/// Möller–Trumbore in f64 (inclusive edges): `t` and the smallest barycentric coordinate.
fn tri64(o: DVec3, d: DVec3, [a, b, c]: [DVec3; 3]) -> Option<(f64, f64)> {
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if u < 0.0 || v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    Some((t, u.min(v).min(1.0 - u - v)))
}

impl Case for HeightCase {
    fn name(&self) -> String {
        "HeightField".into()
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape().cast_local_ray(o, d, max)
    }
    fn parry(
        &self,
        o: Vec3,
        d: Vec3,
        max: f32,
        exact: &Option<Exact>,
    ) -> Option<Option<(f32, Vec3)>> {
        // Parry's field is a surface: compare misses and entries through the top only.
        match exact {
            Some(e) if e.piece >= 1 << 32 => return None,
            _ => {}
        }
        let h = self
            .parry
            .cast_ray_and_get_normal(&self.pose, &Ray::new(pv(o), pv(d)), max, true);
        Some(h.map(|h| (h.time_of_impact, gv(h.normal))))
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        let l = o - d3(self.origin);
        if self.inside64(l) {
            return Some(Exact::inside());
        }
        let (sx, sz) = self.size();
        let floor = self.floor();
        let mut best: Option<(f64, DVec3, u64, bool)> = None;
        let mut take = |t: f64, n: DVec3, face: u64, edge: bool| {
            if t >= 0.0 && t <= max && best.is_none_or(|b| t < b.0) {
                best = Some((t, n, face, edge));
            }
        };
        for iz in 0..self.nz - 1 {
            for ix in 0..self.nx - 1 {
                for (k, tri) in self.triangles(ix, iz).into_iter().enumerate() {
                    if let Some((t, m)) = tri64(l, d, tri) {
                        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
                        let n = if n.y < 0.0 { -n } else { n };
                        if d.dot(n) < 0.0 {
                            take(t, n, ((iz * self.nx + ix) * 2 + k) as u64, m < 1e-5);
                        }
                    }
                }
            }
        }
        // Side walls (x = 0, x = sx, z = 0, z = sz) and the bottom.
        let walls = [
            (0usize, 0.0, -1.0),
            (0, sx, 1.0),
            (2, 0.0, -1.0),
            (2, sz, 1.0),
        ];
        for (w, &(axis, at, sign)) in walls.iter().enumerate() {
            if d[axis] == 0.0 || d[axis] * sign >= 0.0 {
                continue;
            }
            let t = (at - l[axis]) / d[axis];
            let p = l + d * t;
            let other = if axis == 0 { p.z } else { p.x };
            let extent = if axis == 0 { sz } else { sx };
            if other < 0.0 || other > extent {
                continue;
            }
            let (x, z) = if axis == 0 { (at, p.z) } else { (p.x, at) };
            if p.y >= floor && p.y <= self.h64(x, z) {
                let mut n = DVec3::ZERO;
                n[axis] = sign;
                take(t, n, (1 << 32) + w as u64, false);
            }
        }
        if d.y > 0.0 {
            let t = (floor - l.y) / d.y;
            let p = l + d * t;
            if p.x >= 0.0 && p.x <= sx && p.z >= 0.0 && p.z <= sz {
                take(t, DVec3::NEG_Y, (1 << 32) + 4, false);
            }
        }
        best.map(|(toi, normal, face, edge)| Exact {
            toi,
            normal,
            piece: face,
            edge,
        })
    }
    fn scale(&self) -> f64 {
        let (sx, sz) = self.size();
        (self.origin.abs().max_element() as f64).max(sx).max(sz)
    }
    /// Parry's height-field cell walk misses some entries that the brute-force f64 model and
    /// pentagrid agree on (rays entering the field's box far from the origin).
    fn parry_defects(&self) -> f64 {
        0.01
    }
    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let s = self.shape();
        let bbox = s.local_aabb();
        let (sx, sz) = self.size();
        let surface = |rng: &mut Rng| {
            let (x, z) = (rng.range(0.0, sx as f32), rng.range(0.0, sz as f32));
            let y = self.h64(x as f64, z as f64) as f32;
            // Normal from the f64 plane of the surface (finite differences across the cell).
            let e = 1e-3 * self.cell.x.min(self.cell.y) as f64;
            let (x64, z64) = ((x as f64).clamp(e, sx - e), (z as f64).clamp(e, sz - e));
            let gx = (self.h64(x64 + e, z64) - self.h64(x64 - e, z64)) / (2.0 * e);
            let gz = (self.h64(x64, z64 + e) - self.h64(x64, z64 - e)) / (2.0 * e);
            (
                self.origin + Vec3::new(x, y, z),
                Vec3::new(-gx as f32, 1.0, -gz as f32).normalize(),
            )
        };
        let r = generic_ray(rng, kind, &bbox, &surface, &|p| s.contains(p));
        if kind == Kind::Grazing && rng.unit() < 0.3 {
            // Exactly at a sample, a cell edge or a diagonal, from above.
            let (ix, iz) = (
                (rng.next_u64() as usize) % self.nx,
                (rng.next_u64() as usize) % self.nz,
            );
            let mut p = Vec3::new(
                ix as f32 * self.cell.x,
                self.heights[iz * self.nx + ix],
                iz as f32 * self.cell.y,
            );
            if rng.unit() < 0.5 && ix + 1 < self.nx {
                p.x += self.cell.x * 0.5;
            }
            let u = (unit_vector(rng) - Vec3::Y * 1.5).normalize();
            let dist = (sx as f32) * log_uniform(rng, 0.05, 2.0);
            return (self.origin + p - u * dist, u, dist);
        }
        r
    }
}

// ---------------------------------------------------------------------------------------
// Triangle mesh

/// A closed torus of `2 * rings * sides` triangles (major radius 2, minor 0.7, bumpy).
fn torus(rings: usize, sides: usize, rng: &mut Rng) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for i in 0..rings {
        let a = i as f32 / rings as f32 * core::f32::consts::TAU;
        for j in 0..sides {
            let b = j as f32 / sides as f32 * core::f32::consts::TAU;
            let minor = 0.7 * (1.0 + 0.08 * rng.symmetric(1.0));
            let r = 2.0 + minor * b.cos();
            v.push(Vec3::new(r * a.cos(), minor * b.sin(), r * a.sin()));
        }
    }
    let mut t = Vec::new();
    for i in 0..rings {
        for j in 0..sides {
            let k = |i: usize, j: usize| ((i % rings) * sides + (j % sides)) as u32;
            t.push([k(i, j), k(i + 1, j), k(i + 1, j + 1)]);
            t.push([k(i, j), k(i + 1, j + 1), k(i, j + 1)]);
        }
    }
    (v, t)
}

/// An open random terrain of `2 * nx * nz` triangles over `[-5, 5]²`.
fn terrain(nx: usize, nz: usize, rng: &mut Rng) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for iz in 0..=nz {
        for ix in 0..=nx {
            let (x, z) = (
                ix as f32 / nx as f32 * 10.0 - 5.0,
                iz as f32 / nz as f32 * 10.0 - 5.0,
            );
            v.push(Vec3::new(
                x,
                (x * 0.7).sin() * (z * 0.5).cos() + 0.1 * rng.symmetric(1.0),
                z,
            ));
        }
    }
    let mut t = Vec::new();
    let k = |ix: usize, iz: usize| (iz * (nx + 1) + ix) as u32;
    for iz in 0..nz {
        for ix in 0..nx {
            t.push([k(ix, iz), k(ix + 1, iz), k(ix, iz + 1)]);
            t.push([k(ix + 1, iz), k(ix + 1, iz + 1), k(ix, iz + 1)]);
        }
    }
    (v, t)
}

struct MeshCase<'a> {
    label: &'static str,
    shape: TriMesh<'a>,
    parry: &'a parry3d::shape::TriMesh,
    /// f64 copies of the triangles.
    tris: Vec<[DVec3; 3]>,
    bbox: Aabb,
}

impl<'a> MeshCase<'a> {
    fn new(
        label: &'static str,
        shape: TriMesh<'a>,
        parry: &'a parry3d::shape::TriMesh,
    ) -> MeshCase<'a> {
        let v = shape.vertices();
        let tris = shape
            .indices()
            .iter()
            .map(|t| t.map(|k| d3(v[k as usize])))
            .collect();
        MeshCase {
            label,
            shape,
            parry,
            tris,
            bbox: shape.local_aabb(),
        }
    }

    fn inside64(&self, p: DVec3) -> bool {
        // Parity along a fixed, generic direction.
        let d = DVec3::new(0.573_1, 0.271_3, 0.773_9).normalize();
        self.tris
            .iter()
            .filter(|t| tri64(p, d, **t).is_some_and(|(t, _)| t > 0.0))
            .count()
            % 2
            == 1
    }
}

impl Case for MeshCase<'_> {
    fn name(&self) -> String {
        format!(
            "TriMesh ({}, {:?}, {} triangles)",
            self.label,
            self.shape.mode(),
            self.shape.len()
        )
    }
    fn pentagrid(&self, o: Vec3, d: Vec3, max: f32) -> Option<RayHit> {
        self.shape.cast_local_ray(o, d, max)
    }
    fn parry(
        &self,
        o: Vec3,
        d: Vec3,
        max: f32,
        exact: &Option<Exact>,
    ) -> Option<Option<(f32, Vec3)>> {
        if exact.is_some_and(|e| e.piece == INSIDE) {
            return None; // parry's mesh is a shell
        }
        let h =
            self.parry
                .cast_ray_and_get_normal(&Pose::IDENTITY, &Ray::new(pv(o), pv(d)), max, true);
        Some(h.map(|h| (h.time_of_impact, gv(h.normal))))
    }
    fn exact(&self, o: DVec3, d: DVec3, max: f64) -> Option<Exact> {
        if self.shape.mode() == MeshMode::Solid && self.inside64(o) {
            return Some(Exact::inside());
        }
        let mut best: Option<(f64, usize, f64)> = None;
        for (i, t) in self.tris.iter().enumerate() {
            if let Some((toi, m)) = tri64(o, d, *t) {
                if toi >= 0.0 && toi <= max && best.is_none_or(|b| toi < b.0) {
                    best = Some((toi, i, m));
                }
            }
        }
        let (toi, i, m) = best?;
        let t = self.tris[i];
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        let n = if n.dot(d) > 0.0 { -n } else { n };
        Some(Exact {
            toi,
            normal: n,
            piece: i as u64,
            edge: m < 1e-5,
        })
    }
    fn scale(&self) -> f64 {
        self.bbox.min.abs().max(self.bbox.max.abs()).max_element() as f64
    }
    fn ray(&self, rng: &mut Rng, kind: Kind) -> (Vec3, Vec3, f32) {
        let v = self.shape.vertices();
        let idx = self.shape.indices();
        let size = (self.bbox.max - self.bbox.min).max_element();
        let pick =
            |rng: &mut Rng| idx[(rng.next_u64() as usize) % idx.len()].map(|k| v[k as usize]);
        match kind {
            Kind::Aimed => {
                let [a, b, c] = pick(rng);
                let (r1, r2) = (rng.unit(), rng.unit());
                let (s, t) = if r1 + r2 > 1.0 {
                    (1.0 - r1, 1.0 - r2)
                } else {
                    (r1, r2)
                };
                toward(rng, a + (b - a) * s + (c - a) * t, size)
            }
            Kind::Grazing | Kind::Extreme => {
                // Exactly through a vertex or an edge's midpoint (watertightness), or skimming.
                let [a, b, c] = pick(rng);
                let target = match rng.next_u64() % 3 {
                    0 => a,
                    1 => (a + b) * 0.5,
                    _ => {
                        let n = (b - a).cross(c - a).normalize_or(Vec3::Y);
                        let u = (b - a).normalize_or(Vec3::X);
                        let p = (a + b + c) / 3.0 + n * (graze(rng) * size * 0.01);
                        let dist = size * log_uniform(rng, 0.05, 2.0);
                        return (p - u * dist, u, dist);
                    }
                };
                toward(rng, target, size)
            }
            Kind::Inside => {
                if self.shape.mode() == MeshMode::Solid {
                    for _ in 0..100 {
                        let p = point_in(rng, &self.bbox);
                        if self.shape.contains(p) {
                            return (p, unit_vector(rng), size);
                        }
                    }
                }
                (point_in(rng, &self.bbox), unit_vector(rng), size)
            }
            Kind::Axis => {
                let u = axis_direction(rng);
                let target = point_in(rng, &self.bbox);
                let dist = size * log_uniform(rng, 0.05, 2.0);
                (target - u * dist, u, dist)
            }
            Kind::Random => (
                point_in(rng, &self.bbox.padded(size)),
                unit_vector(rng),
                size,
            ),
        }
    }
}

// ---------------------------------------------------------------------------------------
// The differential tests

#[test]
fn capsule_matches_parry() {
    let mut rng = Rng::new(0x5EED_C001);
    let cases: Vec<_> = (0..60).map(|_| CapsuleCase::random(&mut rng)).collect();
    run(&cases, 25_000, 0x5EED_C002);
}

#[test]
fn cylinder_matches_parry() {
    let mut rng = Rng::new(0x5EED_C101);
    let cases: Vec<_> = (0..60).map(|_| CylinderCase::random(&mut rng)).collect();
    run(&cases, 25_000, 0x5EED_C102);
}

#[test]
fn height_field_matches_parry() {
    let mut rng = Rng::new(0x5EED_C201);
    let cases: Vec<_> = (0..24).map(|_| HeightCase::random(&mut rng)).collect();
    run(&cases, 20_000, 0x5EED_C202);
}

fn build_mesh<'a>(
    v: &'a [Vec3],
    t: &'a [[u32; 3]],
    nodes: &'a mut Vec<BvhNode>,
    mode: MeshMode,
) -> TriMesh<'a> {
    nodes.resize(TriMesh::nodes_needed(t.len()), BvhNode::EMPTY);
    TriMesh::new(v, t, nodes, mode).unwrap()
}

#[test]
fn tri_mesh_matches_parry() {
    let mut rng = Rng::new(0x5EED_C301);
    let (tv, tt) = torus(50, 100, &mut rng);
    let (gv_, gt) = terrain(50, 100, &mut rng);
    assert_eq!((tt.len(), gt.len()), (10_000, 10_000));
    let parry_torus =
        parry3d::shape::TriMesh::new(tv.iter().copied().map(pv).collect(), tt.clone()).unwrap();
    let parry_terrain =
        parry3d::shape::TriMesh::new(gv_.iter().copied().map(pv).collect(), gt.clone()).unwrap();
    let (mut n1, mut n2, mut n3) = (Vec::new(), Vec::new(), Vec::new());
    let solid = build_mesh(&tv, &tt, &mut n1, MeshMode::Solid);
    let shell = build_mesh(&tv, &tt, &mut n2, MeshMode::TwoSided);
    let ground = build_mesh(&gv_, &gt, &mut n3, MeshMode::TwoSided);
    run(
        &[MeshCase::new("torus", solid, &parry_torus)],
        10_000,
        0x5EED_C302,
    );
    run(
        &[MeshCase::new("torus", shell, &parry_torus)],
        10_000,
        0x5EED_C303,
    );
    run(
        &[MeshCase::new("terrain", ground, &parry_terrain)],
        10_000,
        0x5EED_C304,
    );
}

/// The cost of one ray cast on a 10,000-triangle mesh, pentagrid and parry, printed.
#[test]
fn tri_mesh_cast_cost() {
    let mut rng = Rng::new(0x5EED_C401);
    let (v, t) = torus(50, 100, &mut rng);
    let parry =
        parry3d::shape::TriMesh::new(v.iter().copied().map(pv).collect(), t.clone()).unwrap();
    let mut nodes = Vec::new();
    let t0 = Instant::now();
    let solid = build_mesh(&v, &t, &mut nodes, MeshMode::Solid);
    let build = t0.elapsed();
    let mut nodes2 = Vec::new();
    let shell = build_mesh(&v, &t, &mut nodes2, MeshMode::TwoSided);
    // Rays from a shell around the torus towards random points near it (about half hit),
    // and short particle-like segments near the surface.
    let rays: Vec<(Vec3, Vec3, f32)> = (0..20_000)
        .map(|i| {
            let target = Vec3::new(rng.symmetric(3.0), rng.symmetric(1.0), rng.symmetric(3.0));
            if i % 2 == 0 {
                let o = unit_vector(&mut rng) * 6.0;
                (o, target - o, f32::INFINITY)
            } else {
                let o = target + unit_vector(&mut rng) * 0.1;
                (o, unit_vector(&mut rng) * 0.05, 1.0)
            }
        })
        .collect();
    let time = |f: &dyn Fn(Vec3, Vec3, f32) -> bool| {
        let mut best = f64::INFINITY;
        let mut hits = 0;
        for _ in 0..5 {
            let t0 = Instant::now();
            hits = rays
                .iter()
                .filter(|&&(o, d, m)| f(std::hint::black_box(o), d, m))
                .count();
            best = best.min(t0.elapsed().as_secs_f64() * 1e9 / rays.len() as f64);
        }
        (best, hits)
    };
    let (ns_solid, hits_solid) = time(&|o, d, m| solid.cast_local_ray(o, d, m).is_some());
    let (ns_shell, hits_shell) = time(&|o, d, m| shell.cast_local_ray(o, d, m).is_some());
    let (ns_parry, hits_parry) = time(&|o, d, m| {
        parry
            .cast_ray_and_get_normal(&Pose::IDENTITY, &Ray::new(pv(o), pv(d)), m, true)
            .is_some()
    });
    println!(
        "TriMesh cast cost, 10,000 triangles ({} rays, best of 5): solid {ns_solid:.0} ns/ray ({hits_solid} hits), \
         two-sided {ns_shell:.0} ns/ray ({hits_shell} hits), parry {ns_parry:.0} ns/ray ({hits_parry} hits); \
         BVH build {:.2} ms",
        rays.len(),
        build.as_secs_f64() * 1e3
    );
    assert!(hits_shell > rays.len() / 10);
    // O(log n), like parry's BVH: a ratio to parry's time measured in the same run, so that
    // a loaded machine slows both alike (the solid mode adds a parity ray from inside the box).
    if !cfg!(debug_assertions) {
        assert!(
            ns_solid < 4.0 * ns_parry && ns_shell < 3.0 * ns_parry,
            "solid {ns_solid} ns, two-sided {ns_shell} ns, parry {ns_parry} ns"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Mesh bounds and construction

#[test]
fn tri_mesh_bounds_are_sound() {
    let mut rng = Rng::new(0x5EED_C501);
    let (v, t) = torus(20, 30, &mut rng);
    let mut nodes = Vec::new();
    let mesh = build_mesh(&v, &t, &mut nodes, MeshMode::Solid);
    let tris: Vec<[DVec3; 3]> = t.iter().map(|t| t.map(|k| d3(v[k as usize]))).collect();
    for _ in 0..2_000 {
        let c = Vec3::new(rng.symmetric(4.0), rng.symmetric(2.0), rng.symmetric(4.0));
        let h = Vec3::splat(log_uniform(&mut rng, 0.01, 1.0));
        let region = Aabb::new(c - h, c + h);
        let lb = mesh.distance_lower_bound(&region) as f64;
        // Brute force: distance from sampled points of the region to sampled surface points
        // is an upper bound of the true distance; the bound must not exceed the true one, so
        // check it against the distance from the region's corners to every triangle vertex
        // minus nothing — a coarse but valid over-estimate is the nearest vertex from the box.
        let mut d_true = f64::INFINITY;
        for tri in &tris {
            for p in tri {
                let q = p.clamp(d3(region.min), d3(region.max));
                d_true = d_true.min((*p - q).length());
            }
        }
        let inside = (0..8).any(|i| mesh.contains(region.corner(i)));
        if inside {
            assert_eq!(
                lb, 0.0,
                "region {region:?} reaches inside but the bound is {lb}"
            );
        }
        assert!(
            lb <= d_true + 1e-6,
            "bound {lb} above the vertex distance {d_true} for {region:?}"
        );
    }
    // Errors.
    let mut small = vec![BvhNode::EMPTY; TriMesh::nodes_needed(t.len()) - 1];
    assert_eq!(
        TriMesh::new(&v, &t, &mut small, MeshMode::Solid).err(),
        Some(pentagrid::ShapeError::StorageTooSmall)
    );
    let bad = [[0u32, 1, v.len() as u32]];
    let mut n = [BvhNode::EMPTY; 1];
    assert_eq!(
        TriMesh::new(&v, &bad, &mut n, MeshMode::TwoSided).err(),
        Some(pentagrid::ShapeError::IndexOutOfRange)
    );
    assert_eq!(
        TriMesh::new(&v, &[], &mut n, MeshMode::TwoSided).err(),
        Some(pentagrid::ShapeError::SizeMismatch)
    );
    let nan = [Vec3::ZERO, Vec3::X, Vec3::new(f32::NAN, 0.0, 0.0)];
    assert_eq!(
        TriMesh::new(&nan, &[[0, 1, 2]], &mut n, MeshMode::TwoSided).err(),
        Some(pentagrid::ShapeError::NonFinite)
    );
    // Deterministic build: the same nodes twice.
    let mut again = Vec::new();
    build_mesh(&v, &t, &mut again, MeshMode::Solid);
    assert_eq!(nodes, again);
}

// ---------------------------------------------------------------------------------------
// CSG against point membership

/// Point membership of a solid, for the brute-force check.
trait Member {
    fn inside(&self, p: Vec3) -> bool;
}

impl Member for Sphere {
    fn inside(&self, p: Vec3) -> bool {
        (p - self.center()).length_squared() <= self.radius() * self.radius()
    }
}

impl Member for Cuboid {
    fn inside(&self, p: Vec3) -> bool {
        ((p - self.center()).abs() - self.half_extents()).max_element() <= 0.0
    }
}

impl Member for Capsule {
    fn inside(&self, p: Vec3) -> bool {
        self.contains(p)
    }
}

impl Member for Cylinder {
    fn inside(&self, p: Vec3) -> bool {
        self.contains(p)
    }
}

impl<S: Member + Shape> Member for Transformed<S> {
    fn inside(&self, p: Vec3) -> bool {
        self.shape().inside(self.to_local(p))
    }
}

impl<A: Member + RaySpans, B: Member + RaySpans> Member for Union<A, B> {
    fn inside(&self, p: Vec3) -> bool {
        self.a().inside(p) || self.b().inside(p)
    }
}

impl<A: Member + RaySpans, B: Member + RaySpans> Member for Intersection<A, B> {
    fn inside(&self, p: Vec3) -> bool {
        self.a().inside(p) && self.b().inside(p)
    }
}

impl<A: Member + RaySpans, B: Member + RaySpans> Member for Difference<A, B> {
    fn inside(&self, p: Vec3) -> bool {
        self.a().inside(p) && !self.b().inside(p)
    }
}

/// A tree of every operation over every convex kind, nested two levels.
type Tree = Difference<Union<Sphere, Transformed<Cylinder>>, Intersection<Capsule, Obb>>;
type Tree2 = Union<Intersection<Cuboid, Sphere>, Difference<Cylinder, Union<Sphere, Capsule>>>;

fn random_tree(rng: &mut Rng) -> Tree {
    let c = Vec3::new(rng.symmetric(2.0), rng.symmetric(2.0), rng.symmetric(2.0));
    let s = |rng: &mut Rng| log_uniform(rng, 0.3, 1.5);
    let p = |rng: &mut Rng| c + unit_vector(rng) * rng.range(0.0, 1.0);
    let sphere = Sphere::new(p(rng), s(rng)).unwrap();
    let cyl = Transformed::new(
        Cylinder::new(
            Vec3::new(0.0, -s(rng), 0.0),
            Vec3::new(0.0, s(rng), 0.0),
            s(rng) * 0.6,
        )
        .unwrap(),
        random_rotation(rng),
        p(rng),
    )
    .unwrap();
    let a = p(rng);
    let cap = Capsule::new(a, a + unit_vector(rng) * s(rng), s(rng) * 0.5).unwrap();
    let obb = Obb::oriented(
        p(rng),
        Vec3::new(s(rng), s(rng), s(rng)) * 0.6,
        random_rotation(rng),
    )
    .unwrap();
    Difference::new(Union::new(sphere, cyl), Intersection::new(cap, obb))
}

fn random_tree2(rng: &mut Rng) -> Tree2 {
    let c = Vec3::new(rng.symmetric(2.0), rng.symmetric(2.0), rng.symmetric(2.0));
    let s = |rng: &mut Rng| log_uniform(rng, 0.3, 1.5);
    let p = |rng: &mut Rng| c + unit_vector(rng) * rng.range(0.0, 1.0);
    let h = Vec3::new(s(rng), s(rng), s(rng));
    let cube = Cuboid::new(p(rng), h).unwrap();
    let ball = Sphere::new(p(rng), s(rng)).unwrap();
    let a = p(rng);
    let cyl = Cylinder::new(a, a + unit_vector(rng) * s(rng) * 2.0, s(rng) * 0.7).unwrap();
    let hole = Sphere::new(p(rng), s(rng) * 0.6).unwrap();
    let b = p(rng);
    let cap = Capsule::new(b, b + unit_vector(rng) * s(rng), s(rng) * 0.3).unwrap();
    Union::new(
        Intersection::new(cube, ball),
        Difference::new(cyl, Union::new(hole, cap)),
    )
}

/// March `o + t d`, `t ∈ [0, t_end]`, in `steps` steps: the first sample inside.
fn march<S: Member>(s: &S, o: Vec3, d: Vec3, t_end: f32, steps: usize) -> Option<f32> {
    (0..=steps)
        .map(|i| t_end * i as f32 / steps as f32)
        .find(|&t| s.inside(o + d * t))
}

fn csg_check<S: Member + Shape + RaySpans>(name: &str, make: impl Fn(&mut Rng) -> S, seed: u64) {
    const RAYS: usize = 12_000;
    const STEPS: usize = 4_000;
    let mut rng = Rng::new(seed);
    let shapes: Vec<S> = (0..40).map(|_| make(&mut rng)).collect();
    let (mut hits, mut inside, mut excused, mut spans_checked) = (0, 0, 0, 0);
    let mut failures = Vec::new();
    for i in 0..RAYS {
        let s = &shapes[i % shapes.len()];
        let b = s.local_aabb();
        let size = (b.max - b.min).max_element();
        let o = if i % 5 == 0 {
            point_in(&mut rng, &b) // often inside
        } else {
            point_in(&mut rng, &b.padded(size))
        };
        let target = point_in(&mut rng, &b);
        let d = (target - o).normalize_or(Vec3::X) * log_uniform(&mut rng, 0.1, 10.0);
        let t_end = 2.0 * size / d.length();
        let max = if i % 2 == 0 {
            t_end
        } else {
            t_end * rng.range(0.1, 1.0)
        };
        let step = max / STEPS as f32;
        let got = s.cast_local_ray(o, d, max);
        let want = march(s, o, d, max, STEPS);
        hits += usize::from(got.is_some());
        inside += usize::from(got.is_some_and(|h| h.toi == 0.0));
        // The first sample inside must lie within one step after the reported entry.
        let ok = match (got, want) {
            (None, None) => true,
            (Some(h), Some(t)) => {
                let slack = step * 0.01 + t.abs() * 1e-6;
                h.toi <= t + slack
                    && h.toi >= t - step - slack
                    && (h.toi == 0.0 || h.normal.dot(d) <= 1e-4)
            }
            (Some(h), None) => {
                // A span thinner than a step that the march stepped over: its midpoint (or a
                // point just after the entry) must be inside.
                let first = s.ray_spans(o, d, 0.0, max).first().copied();
                let thin = first.is_some_and(|sp| sp.enter == h.toi && sp.exit - sp.enter < step);
                let mid = first.map_or(h.toi, |sp| (sp.enter + sp.exit) * 0.5);
                let p = o + d * h.toi;
                let ok = thin
                    && (s.inside(o + d * mid)
                        || (0..=8).any(|k| s.inside(p + d * (step * k as f32 / 8.0))));
                // An end-point hit (the rounded end point inside by the shape's own spans)
                // where membership, a rounding away, says outside.
                let end = o + d * max;
                let eps = 1e-5 * size.max(1.0);
                let end_point = h.toi == max
                    && (0..3).any(|k| {
                        let mut e = Vec3::ZERO;
                        e[k] = eps;
                        s.inside(end + e) || s.inside(end - e)
                    });
                let ok = ok || end_point;
                if ok {
                    excused += 1;
                }
                ok
            }
            (None, Some(t)) => {
                // Only a sample right at a boundary (within rounding) may be missed.
                let p = o + d * t;
                let eps = 1e-5 * size.max(1.0);
                let flaky = (0..3).any(|k| {
                    let mut e = Vec3::ZERO;
                    e[k] = eps;
                    !s.inside(p + e) || !s.inside(p - e)
                });
                if flaky {
                    excused += 1;
                }
                flaky
            }
        };
        if !ok {
            failures.push(format!(
                "{name}: o={o:?} d={d:?} max={max}: cast {got:?}, march {want:?}"
            ));
        }
        // The spans agree with membership at their midpoints and just outside their ends.
        let l = s.ray_spans(o, d, 0.0, max);
        for sp in l.as_slice() {
            if sp.exit - sp.enter > 4.0 * step {
                spans_checked += 1;
                let mid = (sp.enter + sp.exit) * 0.5;
                if !s.inside(o + d * mid) {
                    failures.push(format!(
                        "{name}: span {sp:?} midpoint outside, o={o:?} d={d:?}"
                    ));
                }
            }
        }
    }
    println!(
        "{name}: {RAYS} rays marched in {STEPS} steps; {hits} hits ({inside} from inside); {spans_checked} span \
         midpoints checked; {excused} excused (thinner than a step or on a boundary); failures: {}",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{}",
        failures[..failures.len().min(8)].join("\n")
    );
    assert!(
        hits > RAYS / 5 && inside > RAYS / 50,
        "{hits} hits, {inside} inside"
    );
    assert!(excused * 500 < RAYS, "{excused} excused");
}

#[test]
fn csg_matches_point_membership() {
    csg_check(
        "Difference<Union<Sphere, Transformed<Cylinder>>, Intersection<Capsule, Obb>>",
        random_tree,
        0x5EED_C601,
    );
    csg_check(
        "Union<Intersection<Cuboid, Sphere>, Difference<Cylinder, Union<Sphere, Capsule>>>",
        random_tree2,
        0x5EED_C602,
    );
}

#[test]
fn csg_nested_deeply_and_truncated_span_lists() {
    // A row of 40 balls, unioned in a left-leaning tree: more spans than a list holds, so the
    // cast must resume past truncated lists to find entries far along the ray.
    type U2 = Union<Sphere, Sphere>;
    type U4 = Union<U2, U2>;
    type U8 = Union<U4, U4>;
    type U16 = Union<U8, U8>;
    type U32 = Union<U16, U16>;
    let ball = |i: usize| Sphere::new(Vec3::new(i as f32 * 3.0, 0.0, 0.0), 1.0).unwrap();
    let u2 = |i: usize| Union::new(ball(i), ball(i + 1));
    let u4 = |i: usize| Union::new(u2(i), u2(i + 2));
    let u8 = |i: usize| Union::new(u4(i), u4(i + 4));
    let u16 = |i: usize| Union::new(u8(i), u8(i + 8));
    let row: U32 = Union::new(u16(0), u16(16));
    // Subtract every ball but the last: the first entry is into ball 31 only.
    let holes = Union::new(
        u16(0),
        Union::new(u8(16), Union::new(u4(24), Union::new(u2(28), ball(30)))),
    );
    let last = Difference::new(row, holes);
    let h = last
        .cast_local_ray(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, 1000.0)
        .unwrap();
    assert!((h.toi - (31.0 * 3.0 - 1.0 + 5.0)).abs() < 1e-3, "{h:?}");
    assert!((h.normal - Vec3::NEG_X).length() < 1e-4);
    let spans = row.ray_spans(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, 0.0, 1000.0);
    assert_eq!(spans.len(), pentagrid::shape::MAX_SPANS);
    assert!(spans.complete_until() < 1000.0);
}

// ---------------------------------------------------------------------------------------
// Sphere-traced SDFs against the analytic shapes

fn sdf_check<F: Sdf, S: Shape>(name: &str, make: impl Fn(&mut Rng) -> (F, S, f32), seed: u64) {
    const RAYS: usize = 12_000;
    const TOL: f32 = 1e-4;
    let mut rng = Rng::new(seed);
    let (mut hits, mut excused, mut worst) = (0usize, 0usize, 0.0f32);
    let mut failures = Vec::new();
    for i in 0..RAYS {
        let (sdf, exact, size) = make(&mut rng);
        let traced = SphereTraced::new(sdf, TOL).unwrap();
        let b = exact.local_aabb();
        let o = if i % 6 == 0 {
            point_in(&mut rng, &b)
        } else {
            point_in(&mut rng, &b.padded(2.0 * size))
        };
        let target = point_in(&mut rng, &b.padded(0.1 * size));
        let u = (target - o).normalize_or(Vec3::Y);
        let d = u * log_uniform(&mut rng, 0.1, 10.0);
        let max = if i % 2 == 0 {
            f32::INFINITY
        } else {
            4.0 * size / d.length() * rng.unit()
        };
        let got = traced.cast_local_ray(o, d, max);
        let want = exact.cast_local_ray(o, d, max);
        hits += usize::from(want.is_some());
        let dl = d.length();
        match (got, want) {
            (None, None) => {}
            (Some(g), Some(w)) => {
                let err = (g.toi - w.toi).abs() * dl;
                // Before the surface by at most the tolerance over the incidence cosine.
                let cos = (-w.normal.dot(u)).max(0.0);
                let allowed = 2.0 * TOL / cos.max(1e-3) + 1e-5 * size;
                if err > allowed && cos > 0.05 {
                    failures.push(format!(
                        "{name}: toi {} vs {} (cos {cos}) o={o:?} d={d:?}",
                        g.toi, w.toi
                    ));
                } else if cos <= 0.05 {
                    excused += usize::from(err > allowed);
                }
                if g.toi > 0.0 && w.toi > 0.0 && cos > 0.05 {
                    let nd = (g.normal - w.normal).length();
                    // Central differences blur the gradient within the tolerance of an edge.
                    if nd > 1e-2 {
                        let near_edge = (g.normal - w.normal).length() < 1.5
                            && excuse_edge(&exact, o + d * w.toi);
                        if near_edge {
                            excused += 1;
                        } else {
                            failures.push(format!(
                                "{name}: normal {:?} vs {:?} o={o:?} d={d:?}",
                                g.normal, w.normal
                            ));
                        }
                    }
                    worst = worst.max(err);
                }
            }
            (g, w) => {
                // Only grazing rays (passing within a few tolerances of the surface) may differ,
                // or segments that end within the tolerance of the surface.
                let h = g.or(w).unwrap();
                let cos = (-h.normal.dot(u)).abs();
                let end_near =
                    max.is_finite() && (h.toi - max).abs() * dl < 4.0 * TOL / cos.max(1e-3);
                if cos < 0.05 || end_near {
                    excused += 1;
                } else {
                    failures.push(format!(
                        "{name}: traced {g:?} vs exact {w:?} o={o:?} d={d:?} max={max}"
                    ));
                }
            }
        }
    }
    println!(
        "{name}: {RAYS} rays, {hits} exact hits; worst non-grazing toi error {worst:.2e}; {excused} excused \
         (grazing within the tolerance, or the gradient at an edge); failures: {}",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{}",
        failures[..failures.len().min(8)].join("\n")
    );
    assert!(excused * 100 < RAYS, "{excused} excused");
    assert!(hits > RAYS / 5);
}

/// Whether `p` is within a few tolerances of an edge of the exact box (anything, for others).
fn excuse_edge<S: Shape>(s: &S, p: Vec3) -> bool {
    let b = s.local_aabb();
    let near = |v: f32, lo: f32, hi: f32| (v - lo).abs() < 1e-3 || (v - hi).abs() < 1e-3;
    (0..3).filter(|&k| near(p[k], b.min[k], b.max[k])).count() >= 2
}

#[test]
fn sdf_matches_analytic_sphere_and_box() {
    sdf_check(
        "SphereTraced<ball>",
        |rng| {
            let c = Vec3::new(rng.symmetric(5.0), rng.symmetric(5.0), rng.symmetric(5.0));
            let r = log_uniform(rng, 0.2, 3.0);
            (BallSdf { c, r }, Sphere::new(c, r).unwrap(), r)
        },
        0x5EED_C701,
    );
    sdf_check(
        "SphereTraced<box>",
        |rng| {
            let c = Vec3::new(rng.symmetric(5.0), rng.symmetric(5.0), rng.symmetric(5.0));
            let h = Vec3::new(
                log_uniform(rng, 0.2, 2.0),
                log_uniform(rng, 0.2, 2.0),
                log_uniform(rng, 0.2, 2.0),
            );
            (BoxSdf { c, h }, Cuboid::new(c, h).unwrap(), h.max_element())
        },
        0x5EED_C702,
    );
}

// ---------------------------------------------------------------------------------------
// Known answers, bounds and bad input

#[test]
fn known_answers_and_bounds() {
    use pentagrid::cone::Cone;
    // Capsule: the cone bound never exceeds the distance to any point inside the cone.
    let cap = Capsule::new(Vec3::new(-2.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0), 0.5).unwrap();
    let cyl = Cylinder::new(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0), 0.8).unwrap();
    let mut rng = Rng::new(0x5EED_C801);
    for _ in 0..5_000 {
        let region = {
            let c = Vec3::new(rng.symmetric(6.0), rng.symmetric(6.0), rng.symmetric(6.0));
            let h = Vec3::splat(log_uniform(&mut rng, 0.01, 1.0));
            Aabb::new(c - h, c + h)
        };
        let axis = unit_vector(&mut rng);
        let cone = Cone::enclosing(&region, axis, log_uniform(&mut rng, 0.02, 1.2));
        for (name, s) in [
            ("capsule", &cap as &dyn Shape),
            ("cylinder", &cyl as &dyn Shape),
        ] {
            // Rays from the apex inside the cone: a hit must be no nearer than the bound.
            let bound = s.cone_distance_bound(&cone);
            let lb = s.distance_lower_bound(&region);
            for j in 0..16 {
                let u = cone.sample_direction(j, 16);
                if let Some(h) = s.cast_local_ray(cone.apex, u, f32::INFINITY) {
                    let b = bound.unwrap_or_else(|| {
                        panic!("{name}: cone {cone:?} reaches the shape, bound None")
                    });
                    assert!(
                        b <= h.toi * (1.0 + 1e-5) + 1e-5,
                        "{name}: bound {b} beyond a hit at {}",
                        h.toi
                    );
                }
            }
            // Points of the region: none closer than the position bound.
            for _ in 0..4 {
                let p = point_in(&mut rng, &region);
                let inside_hit = s.cast_local_ray(p, Vec3::X, 0.0).is_some();
                if inside_hit {
                    assert_eq!(lb, 0.0, "{name}: region {region:?} reaches inside");
                }
            }
        }
    }
    // Height field known answers and errors.
    let heights = [0.0, 1.0, 2.0, 0.0, 1.0, 2.0];
    let hf = HeightField::new(&heights, 3, 2, Vec3::ZERO, Vec2::ONE, 1.0).unwrap();
    let h = hf
        .cast_local_ray(Vec3::new(-1.0, -0.5, 0.5), Vec3::X, 10.0)
        .unwrap();
    assert_eq!((h.toi, h.normal), (1.0, Vec3::NEG_X)); // the side wall
    let h = hf
        .cast_local_ray(Vec3::new(-1.0, 0.5, 0.5), Vec3::X, 10.0)
        .unwrap();
    assert!((h.toi - 1.5).abs() < 1e-6, "{h:?}"); // over the wall, onto the ramp
    let h = hf
        .cast_local_ray(Vec3::new(0.5, -5.0, 0.5), Vec3::Y, 10.0)
        .unwrap();
    assert_eq!((h.toi, h.normal), (4.0, Vec3::NEG_Y)); // the bottom
    assert!(hf
        .cast_local_ray(Vec3::new(-1.0, 0.5, 0.5), Vec3::NEG_X, 10.0)
        .is_none());
    assert_eq!(
        hf.cast_local_ray(Vec3::new(1.5, 0.0, 0.5), Vec3::Y, 1.0)
            .unwrap()
            .toi,
        0.0
    );
    assert!(HeightField::new(&heights, 3, 2, Vec3::ZERO, Vec2::new(1.0, 0.0), 1.0).is_err());
    assert!(HeightField::new(&heights, 3, 2, Vec3::ZERO, Vec2::ONE, 0.0).is_err());
    assert!(
        HeightField::new(&[0.0, f32::NAN, 0.0, 0.0], 2, 2, Vec3::ZERO, Vec2::ONE, 1.0).is_err()
    );
    // Never NaN out, never a panic.
    let nan = Vec3::splat(f32::NAN);
    let shapes: [&dyn Shape; 4] = [
        &cap,
        &cyl,
        &hf,
        &Union::new(cap, Sphere::new(Vec3::ZERO, 1.0).unwrap()),
    ];
    for s in shapes {
        for (o, d, m) in [
            (nan, Vec3::X, 1.0),
            (Vec3::new(5.0, 5.0, 5.0), nan, 1.0),
            (Vec3::new(5.0, 5.0, 5.0), -Vec3::ONE, f32::NAN),
            (Vec3::new(5.0, 5.0, 5.0), Vec3::ZERO, 1.0),
            (Vec3::new(5.0, 5.0, 5.0), -Vec3::ONE * 1e30, f32::INFINITY),
            (Vec3::splat(1e30), -Vec3::ONE, f32::INFINITY),
        ] {
            if let Some(h) = s.cast_local_ray(o, d, m) {
                assert!(h.toi.is_finite() && h.normal.is_finite(), "{h:?}");
            }
        }
    }
}
