//! The differential harness of the shape tests (`shapes_vs_parry`, `shapes_more`,
//! `sphere_cast`): conversions to parry3d's and glam's f64 types, the f64 answer of one ray,
//! the kinds of generated rays, the perturbation band that tells an ill-conditioned ray from a
//! wrong answer, the comparison with its tolerances, small f64 models (balls, slabs,
//! segments) and two exact signed distance functions.
//!
//! Each test file keeps its ray generators and its run loop (what it counts and asserts);
//! what they share is here, once: the segment drawn for a generated ray, the validity of a
//! hit, and the judgement of a disagreement against the f64 model and against parry
//! ([`Judge`]). Their random shapes are in [`crate::cases`].

use glam::{DQuat, DVec3, Quat, Vec3};
use parry3d::math::{Rotation as PRot, Vector as PVec};
use pentagrid::shape::{RayHit, Sdf};
use pentagrid::Aabb;

use crate::{log_uniform, Rng};

/// Relative tolerance on the travelled length `toi |dir|`.
pub const TOI_REL: f64 = 1e-4;
/// Absolute tolerance on the travelled length, as a fraction of the ray's coordinate scale.
pub const TOI_ABS: f64 = 1e-5;
/// Tolerance on each normal component.
pub const NORMAL_TOL: f64 = 1e-3;
/// Relative size of the perturbations that probe a ray's conditioning.
pub const PERTURB: f64 = 1e-5;

/// A glam vector as parry's.
#[must_use]
pub fn pv(v: Vec3) -> PVec {
    PVec::from_array(v.to_array())
}

/// A parry vector as glam's.
#[must_use]
pub fn gv(v: PVec) -> Vec3 {
    Vec3::from_array(v.to_array())
}

/// A glam rotation as parry's.
#[must_use]
pub fn pq(q: Quat) -> PRot {
    PRot::from_array(q.to_array())
}

/// A rotation in f64, normalised there.
#[must_use]
pub fn dq(q: Quat) -> DQuat {
    DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64).normalize()
}

/// A vector in f64.
#[must_use]
pub fn d3(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// The f64 answer for one ray (or one cast ball).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exact {
    /// Time of impact, in units of the direction vector.
    pub toi: f64,
    /// Outward unit normal (zero for an inside origin).
    pub normal: DVec3,
    /// Which face or piece was entered (0 for a smooth shape); [`INSIDE`] for an inside
    /// origin.
    pub piece: u64,
    /// The ray passes within `1e-5` (relative) of an edge of the entered triangle.
    pub edge: bool,
}

/// [`Exact::piece`] of an inside origin.
pub const INSIDE: u64 = u64::MAX;

impl Exact {
    /// An inside origin: `toi = 0`, no normal.
    #[must_use]
    pub fn inside() -> Exact {
        Exact {
            toi: 0.0,
            normal: DVec3::ZERO,
            piece: INSIDE,
            edge: false,
        }
    }

    /// An entering hit through `piece`.
    #[must_use]
    pub fn hit(toi: f64, normal: DVec3, piece: u64) -> Exact {
        Exact {
            toi,
            normal,
            piece,
            edge: false,
        }
    }
}

/// The kinds of generated rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// From outside, at a point of the surface (or just inside it).
    Aimed,
    /// Tangent to the surface, moved in or out by a small relative amount.
    Grazing,
    /// From inside the solid (for a cast ball: overlapping it).
    Inside,
    /// Along one of the six axis directions.
    Axis,
    /// Unconstrained.
    Random,
    /// Grazing closer than f32 can resolve (`shapes_vs_parry` only).
    Extreme,
}

/// A kind of ray: aimed 35%, grazing 25%, inside 15%, axis 13%, random 12%.
pub fn pick_kind(rng: &mut Rng) -> Kind {
    match rng.next_u64() % 100 {
        0..=34 => Kind::Aimed,
        35..=59 => Kind::Grazing,
        60..=74 => Kind::Inside,
        75..=87 => Kind::Axis,
        _ => Kind::Random,
    }
}

/// How the exact answer of a ray reacts to perturbations.
#[derive(Debug, Clone, Copy, Default)]
pub struct Band {
    /// Hit/miss or inside/outside changes: rounding may legitimately flip the answer.
    pub flips: bool,
    /// The entered face or piece changes: the normal is ambiguous.
    pub piece: bool,
    /// Largest change of the travelled length `toi |dir|` among perturbed hits.
    pub toi_spread: f64,
    /// Largest change of a normal component among perturbed entering hits.
    pub normal_spread: f64,
}

impl Band {
    /// Whether the ray is within rounding of a flip or of another face.
    #[must_use]
    pub fn near_grazing(&self) -> bool {
        self.flips || self.piece
    }
}

/// 0 for a miss, 1 for an inside origin, 2 for an entering hit.
#[must_use]
pub fn class(h: &Option<Exact>) -> u8 {
    match h {
        None => 0,
        Some(h) if h.piece == INSIDE => 1,
        Some(_) => 2,
    }
}

/// The band of the f64 answer `base` of the ray `o + t d`, `t <= max`: `exact(o, d, max, r)`
/// re-evaluated with the origin moved by `PERTURB * scale` and the direction by
/// `PERTURB |d|` along each axis, and `max` (when finite) and the radius `r` (when given)
/// scaled by `1 ± PERTURB`.
pub fn band(
    exact: impl Fn(DVec3, DVec3, f64, f64) -> Option<Exact>,
    base: &Option<Exact>,
    (o, d, max): (DVec3, DVec3, f64),
    r: Option<f64>,
    scale: f64,
) -> Band {
    let mut b = Band::default();
    let dl = d.length();
    let r0 = r.unwrap_or(0.0);
    let mut probe = |h: Option<Exact>| {
        if class(&h) != class(base) {
            b.flips = true;
        }
        if let (Some(x), Some(y)) = (h, *base) {
            b.toi_spread = b.toi_spread.max((x.toi - y.toi).abs() * dl);
            if x.piece != INSIDE && y.piece != INSIDE {
                b.piece |= x.piece != y.piece;
                b.normal_spread = b
                    .normal_spread
                    .max((x.normal - y.normal).abs().max_element());
            }
        }
    };
    for k in 0..3 {
        for sgn in [-1.0, 1.0] {
            let mut e = DVec3::ZERO;
            e[k] = sgn;
            probe(exact(o + e * (PERTURB * scale), d, max, r0));
            probe(exact(o, d + e * (PERTURB * dl), max, r0));
        }
    }
    if let Some(r) = r {
        probe(exact(o, d, max, r * (1.0 - PERTURB)));
        probe(exact(o, d, max, r * (1.0 + PERTURB)));
    }
    if max.is_finite() {
        probe(exact(o, d, max * (1.0 - PERTURB), r0));
        probe(exact(o, d, max * (1.0 + PERTURB), r0));
    }
    b
}

/// The outcome of one comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Within the tolerances.
    Agree,
    /// Differs beyond the tolerance (which quantity): look at the band.
    Differs(&'static str),
}

/// Compare two answers `(toi, normal)` of a ray with direction length `dl`: hit/miss,
/// inside/outside, the travelled length within `TOI_REL` of it plus `TOI_ABS * scale` plus
/// `slack`, and (both entering) each normal component within `NORMAL_TOL + normal_slack`.
#[must_use]
pub fn compare(
    a: Option<(f64, DVec3)>,
    b: Option<(f64, DVec3)>,
    dl: f64,
    scale: f64,
    slack: f64,
    normal_slack: f64,
) -> Verdict {
    match (a, b) {
        (None, None) => Verdict::Agree,
        (Some(_), None) | (None, Some(_)) => Verdict::Differs("hit/miss"),
        (Some((ta, na)), Some((tb, nb))) => {
            if (ta == 0.0) != (tb == 0.0) && (ta.max(tb) * dl > TOI_ABS * scale + slack) {
                return Verdict::Differs("inside/outside");
            }
            let tol = TOI_REL * ta.max(tb) * dl + TOI_ABS * scale + slack;
            if (ta - tb).abs() * dl > tol {
                return Verdict::Differs("time of impact");
            }
            if ta > 0.0 && tb > 0.0 && (na - nb).abs().max_element() > NORMAL_TOL + normal_slack {
                return Verdict::Differs("normal");
            }
            Verdict::Agree
        }
    }
}

/// Whether the band explains a difference between `a` and `b` (with the comparison's own
/// slack on the travelled length and the normal): a flip, agreement within twice the
/// band's spread, or a changed piece with only the normal off.
#[must_use]
pub fn excused(
    a: Option<(f64, DVec3)>,
    b: Option<(f64, DVec3)>,
    dl: f64,
    scale: f64,
    band: &Band,
    slack: (f64, f64),
) -> bool {
    if band.flips {
        return true;
    }
    let spread = band.toi_spread.max(band.normal_spread);
    match compare(
        a,
        b,
        dl,
        scale,
        slack.0 + 2.0 * spread,
        slack.1 + 2.0 * spread,
    ) {
        Verdict::Agree => true,
        Verdict::Differs(what) => band.piece && what == "normal",
    }
}

/// The segment of a generated ray from `o` along the unit `u` (`dist` a typical distance to
/// the shape): the direction `u` scaled by a length log-uniform in `lengths`, and `max_toi`,
/// infinite for half the rays, else up to twice `max(dist, 1e-3)` in units of the
/// direction. Panics if the generator gave a non-finite origin or an unusable direction.
pub fn segment(rng: &mut Rng, o: Vec3, u: Vec3, dist: f32, lengths: (f32, f32)) -> (Vec3, f32) {
    let d = u * log_uniform(rng, lengths.0, lengths.1);
    let max = if rng.unit() < 0.5 {
        f32::INFINITY
    } else {
        (dist.max(1e-3) / d.length()) * rng.range(0.0, 2.0)
    };
    assert!(
        o.is_finite() && d.is_finite() && d != Vec3::ZERO,
        "generator: {o:?} {d:?}"
    );
    (d, max)
}

/// Whether a hit is well formed: a finite `toi` in `[0, max]` and a unit normal (within
/// `1e-5`).
#[must_use]
pub fn valid_hit(h: &RayHit, max: f32) -> bool {
    h.toi.is_finite()
        && h.toi >= 0.0
        && h.toi <= max.max(0.0)
        && (h.normal.length() - 1.0).abs() < 1e-5
}

/// The judgement of one ray's disagreements: pentagrid's answer `a` and the f64 model's `e`
/// (`(toi, normal)`), the direction length and the coordinate scale, and the ray's [`Band`],
/// computed on the first disagreement (or request) only.
pub struct Judge<F: Fn() -> Band> {
    a: Option<(f64, DVec3)>,
    e: Option<(f64, DVec3)>,
    dl: f64,
    scale: f64,
    band: Option<Band>,
    make_band: F,
}

/// What [`Judge`] concluded; each but `Agree` carries the band.
#[derive(Debug, Clone, Copy)]
pub enum Outcome {
    /// Within the tolerances.
    Agree,
    /// A disagreement (in which quantity) that the band explains.
    Excused(&'static str, Band),
    /// parry disagrees at (or within rounding of) a mesh edge, where it is not watertight,
    /// and pentagrid is right.
    Edge(Band),
    /// parry is off where pentagrid matches the f64 model (parry's own error).
    Off(Band),
    /// A failure: which quantity differs.
    Fail(&'static str, Band),
}

impl<F: Fn() -> Band> Judge<F> {
    /// A judge of pentagrid's `a` against the f64 model's `e`, with the band from `make_band`.
    pub fn new(
        a: Option<(f64, DVec3)>,
        e: Option<(f64, DVec3)>,
        dl: f64,
        scale: f64,
        make_band: F,
    ) -> Self {
        Judge {
            a,
            e,
            dl,
            scale,
            band: None,
            make_band,
        }
    }

    /// The band (computed once).
    pub fn band(&mut self) -> Band {
        if self.band.is_none() {
            self.band = Some((self.make_band)());
        }
        self.band.unwrap_or_default()
    }

    /// Pentagrid against the f64 model: agreement, a difference the band excuses, or a
    /// failure.
    pub fn vs_f64(&mut self) -> Outcome {
        let (a, e, dl, scale) = (self.a, self.e, self.dl, self.scale);
        match compare(a, e, dl, scale, 0.0, 0.0) {
            Verdict::Agree => Outcome::Agree,
            Verdict::Differs(what) => {
                let b = self.band();
                if excused(a, e, dl, scale, &b, (0.0, 0.0)) {
                    Outcome::Excused(what, b)
                } else {
                    Outcome::Fail(what, b)
                }
            }
        }
    }

    /// Pentagrid against parry's `p`, within `slack` (travelled length, normal) more than the
    /// tolerance. A difference is excused when the band explains it (with `band_slack`), or
    /// when pentagrid, off the f64 model too, is excused against it (the ray is
    /// ill-conditioned, and parry's own error adds to it). With `edge` (`Some`: whether the
    /// f64 answer passes near a mesh edge), an edge or a changed piece excuses parry where
    /// pentagrid is right ([`Outcome::Edge`]); with `off_allowed`, parry may be off where
    /// pentagrid matches the f64 model ([`Outcome::Off`]). Anything else fails.
    pub fn vs_parry(
        &mut self,
        p: Option<(f64, DVec3)>,
        slack: (f64, f64),
        band_slack: (f64, f64),
        edge: Option<bool>,
        off_allowed: bool,
    ) -> Outcome {
        let (a, e, dl, scale) = (self.a, self.e, self.dl, self.scale);
        let Verdict::Differs(what) = compare(a, p, dl, scale, slack.0, slack.1) else {
            return Outcome::Agree;
        };
        let b = self.band();
        let pentagrid_exact = compare(a, e, dl, scale, 0.0, 0.0) == Verdict::Agree;
        let pentagrid_ok = pentagrid_exact || excused(a, e, dl, scale, &b, (0.0, 0.0));
        if excused(a, p, dl, scale, &b, band_slack) {
            Outcome::Excused(what, b)
        } else if edge.is_some_and(|near| near || b.piece) && pentagrid_ok {
            Outcome::Edge(b)
        } else if !pentagrid_exact && pentagrid_ok {
            Outcome::Excused(what, b)
        } else if off_allowed && pentagrid_exact {
            Outcome::Off(b)
        } else {
            Outcome::Fail(what, b)
        }
    }
}

/// Half-extents log-uniform in `[0.05, 5]`, one in five a thin plate (one axis 0.01).
pub fn random_half_extents(rng: &mut Rng) -> Vec3 {
    let mut h = Vec3::new(
        log_uniform(rng, 0.05, 5.0),
        log_uniform(rng, 0.05, 5.0),
        log_uniform(rng, 0.05, 5.0),
    );
    if rng.unit() < 0.2 {
        h[(rng.next_u64() % 3) as usize] = 0.01; // a thin plate
    }
    h
}

/// Roots of `|w + t d|² = r²` (the whole line inside when `d = 0` and `|w| <= r`).
#[must_use]
pub fn ball64(w: DVec3, d: DVec3, r: f64) -> Option<(f64, f64)> {
    let (a, b, c) = (d.length_squared(), w.dot(d), w.length_squared() - r * r);
    let disc = b * b - a * c;
    if disc < 0.0 || a == 0.0 {
        return if c <= 0.0 {
            Some((f64::NEG_INFINITY, f64::INFINITY))
        } else {
            None
        };
    }
    let s = disc.sqrt();
    Some(((-b - s) / a, (-b + s) / a))
}

/// The `t` interval of the line `oa + t da` in `[lo, hi]`.
#[must_use]
pub fn slab64(oa: f64, da: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    if da == 0.0 {
        return (oa >= lo && oa <= hi).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let (t0, t1) = ((lo - oa) / da, (hi - oa) / da);
    Some((t0.min(t1), t0.max(t1)))
}

/// The intersection of two intervals.
#[must_use]
pub fn intersect(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    let (a, b) = (a?, b?);
    let iv = (a.0.max(b.0), a.1.min(b.1));
    (iv.0 <= iv.1).then_some(iv)
}

/// The point of the segment `a`–`b` closest to `p`.
#[must_use]
pub fn seg_closest64(a: DVec3, b: DVec3, p: DVec3) -> DVec3 {
    let ab = b - a;
    let l2 = ab.length_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a + ab * s
}

/// A ball as a signed distance function (exact).
#[derive(Debug, Clone, Copy)]
pub struct BallSdf {
    /// Centre.
    pub c: Vec3,
    /// Radius.
    pub r: f32,
}

impl Sdf for BallSdf {
    fn distance(&self, p: Vec3) -> f32 {
        (p - self.c).length() - self.r
    }
    fn bounds(&self) -> Aabb {
        Aabb::new(self.c - Vec3::splat(self.r), self.c + Vec3::splat(self.r))
    }
}

/// A box as a signed distance function (exact).
#[derive(Debug, Clone, Copy)]
pub struct BoxSdf {
    /// Centre.
    pub c: Vec3,
    /// Half-extents.
    pub h: Vec3,
}

impl Sdf for BoxSdf {
    fn distance(&self, p: Vec3) -> f32 {
        let q = (p - self.c).abs() - self.h;
        q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
    }
    fn bounds(&self) -> Aabb {
        Aabb::new(self.c - self.h, self.c + self.h)
    }
}
