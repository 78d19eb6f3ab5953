//! Constructive solid geometry: union, intersection and difference of solids, exact through
//! interval logic on the spans a ray spends inside each operand.
//!
//! [`Shape::cast_local_ray`] only reports where a ray first enters a solid; a boolean
//! combination needs every interval. [`RaySpans`] provides them as a [`SpanList`], a sorted
//! list of disjoint closed intervals `[enter, exit]` with the outward normals at both ends,
//! held in a fixed-capacity [`heapless::Vec`] ([`MAX_SPANS`]; no allocation). It is implemented for the
//! convex built-ins ([`Sphere`], [`Cuboid`], [`HalfSpace`], [`Capsule`](super::Capsule),
//! [`Cylinder`](super::Cylinder)), for [`Transformed`] of any of them, and for the CSG nodes
//! themselves, so that they nest: `Difference<Union<Sphere, Cuboid>, Transformed<Cylinder>>`.
//!
//! # Exactness
//! The result's spans are computed by merging the operands' span boundaries in order, so the
//! first entry of a CSG solid is exact up to the rounding of the operands' own ray casts.
//! When a list would exceed [`MAX_SPANS`], the later spans are dropped and the list records
//! up to which `t` it is still exact ([`SpanList::complete_until`]); the CSG ray cast then
//! continues from there, so even very deep trees give the exact first entry.
//!
//! Results are *regularised*: a zero-length span (solids that only touch, coincident
//! surfaces such as `A − A`) has no volume and is dropped.
//!
//! # Normals
//! An entry through an operand's surface has that operand's outward normal; an entry through
//! the subtrahend of a difference (leaving the hole) has the reversed normal. When the origin
//! is inside the result (`toi = 0`), the normal is that of the nearest boundary of the operand
//! whose span contains the origin — the nearest boundary of the combination when it belongs
//! to that operand, an approximation otherwise.
//!
//! # Costs
//! One [`RaySpans::ray_spans`] per operand per cast, and a merge linear in the number of
//! spans: a CSG tree of `k` convex leaves costs about `k` of their ray casts.
//!
//! # Bounds
//! Bounding boxes: union of the boxes, intersection of the boxes, the minuend's box.
//! Position and cone bounds: the minimum of the operands' bounds for a union, the maximum for
//! an intersection (`None` if either operand's cone bound is), the minuend's for a difference.
//! All are sound when the operands' bounds are.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::{Cuboid, HalfSpace, RayHit, Shape, Sphere, Transformed};
use crate::aabb::Aabb;
use crate::cone::Cone;
use glam::Vec3;

/// Capacity of a [`SpanList`].
pub const MAX_SPANS: usize = 16;

/// How many times a CSG ray cast continues past a truncated span list before it gives up
/// (reports a miss). Only trees with more than `MAX_SPANS × MAX_RESUMES` spans along one ray
/// can reach it.
const MAX_RESUMES: u32 = 64;

/// A closed interval `[enter, exit]` of a ray inside a solid, in units of the ray's
/// direction, with the solid's outward unit normals at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    /// Where the ray enters (or `t_min` if it is already inside there).
    pub enter: f32,
    /// Where the ray leaves (or `t_max` if it is still inside there; may be infinite).
    pub exit: f32,
    /// Outward normal at `enter` (for an entry clipped at `t_min`: of the nearest boundary).
    pub enter_normal: Vec3,
    /// Outward normal at `exit`.
    pub exit_normal: Vec3,
}

/// A sorted list of disjoint spans, at most [`MAX_SPANS`] of them, exact for
/// `t < complete_until()`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpanList {
    items: heapless::Vec<Span, MAX_SPANS>,
    complete: f32,
}

impl SpanList {
    /// An empty list, exact up to `complete_until` (normally the query's `t_max`).
    #[inline]
    #[must_use]
    pub const fn empty(complete_until: f32) -> SpanList {
        SpanList {
            items: heapless::Vec::new(),
            complete: complete_until,
        }
    }

    /// Append a span after the last one, with [`heapless::Vec::push`]'s convention: `Ok`
    /// when it was stored, else the span back in `Err`. Spans must be pushed in order, not
    /// overlapping the previous one (touching is fine), with `enter <= exit`; an
    /// out-of-order, inverted or NaN span is ignored (`Err`). When the list is full the span
    /// is dropped (`Err`) and the list becomes exact only before `span.enter` (see
    /// [`SpanList::complete_until`]).
    ///
    /// ```
    /// use pentagrid::shape::{Span, SpanList};
    /// use glam::Vec3;
    /// let span = |enter, exit| Span { enter, exit, enter_normal: -Vec3::X, exit_normal: Vec3::X };
    /// let mut list = SpanList::empty(10.0);
    /// assert_eq!(list.push(span(1.0, 2.0)), Ok(()));
    /// assert_eq!(list.push(span(1.5, 3.0)), Err(span(1.5, 3.0))); // overlaps the last one
    /// assert_eq!((list.len(), list.complete_until()), (1, 10.0));
    /// ```
    pub fn push(&mut self, span: Span) -> Result<(), Span> {
        if !(span.enter <= span.exit) || !(span.enter <= self.complete) {
            return Err(span);
        }
        if let Some(last) = self.last() {
            if !(span.enter >= last.exit) {
                return Err(span);
            }
        }
        self.items
            .push(span)
            .inspect_err(|s| self.complete = s.enter)
    }

    /// Number of spans.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there is no span.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The spans, in increasing `t`.
    #[inline]
    #[must_use]
    pub fn as_slice(&self) -> &[Span] {
        &self.items
    }

    /// The first span.
    #[inline]
    #[must_use]
    pub fn first(&self) -> Option<&Span> {
        self.as_slice().first()
    }

    /// The last span.
    #[inline]
    #[must_use]
    pub fn last(&self) -> Option<&Span> {
        self.as_slice().last()
    }

    /// The list describes the solid exactly for `t < complete_until()`: the query's `t_max`
    /// unless spans were dropped for lack of capacity.
    #[inline]
    #[must_use]
    pub fn complete_until(&self) -> f32 {
        self.complete
    }

    /// Whether `t` lies in one of the spans.
    #[must_use]
    pub fn contains(&self, t: f32) -> bool {
        self.as_slice().iter().any(|s| s.enter <= t && t <= s.exit)
    }
}

/// Every interval of a ray inside a solid: what CSG needs beyond [`Shape`].
pub trait RaySpans: Shape {
    /// The spans of `origin + t dir`, `t ∈ [t_min, t_max]` (`0 <= t_min`), inside the solid,
    /// clipped to that range, in the shape's local frame. A span that contains `t_min` starts
    /// at `t_min` with the outward normal of the boundary nearest to that point.
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList;
}

impl<S: RaySpans + ?Sized> RaySpans for &S {
    #[inline]
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        (**self).ray_spans(origin, dir, t_min, t_max)
    }
}

/// The span list of a convex solid whose whole-line interval is `interval` (enter, its
/// normal, exit, its normal; units of `dir`).
pub(crate) fn convex_spans<S: Shape + ?Sized>(
    shape: &S,
    interval: Option<(f32, Vec3, f32, Vec3)>,
    origin: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
) -> SpanList {
    let mut list = SpanList::empty(t_max);
    let Some((t0, n0, t1, n1)) = interval else {
        return list;
    };
    if !(t1 >= t_min) || !(t0 <= t_max) {
        return list;
    }
    let (enter, enter_normal) = if t0 >= t_min {
        (t0, n0)
    } else {
        // Inside at t_min: the nearest boundary there.
        let p = origin + dir * t_min;
        let n = shape.cast_local_ray(p, dir, 0.0).map_or(n0, |h| h.normal);
        (t_min, n)
    };
    // The first push into an empty list: refused only for an inverted or NaN span, which
    // leaves the list empty (no span), as it should.
    let _ = list.push(Span {
        enter,
        exit: t1.min(t_max),
        enter_normal,
        exit_normal: n1,
    });
    list
}

/// The boolean operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Union,
    Intersection,
    Difference,
}

impl Op {
    #[inline]
    fn apply(self, a: bool, b: bool) -> bool {
        match self {
            Op::Union => a || b,
            Op::Intersection => a && b,
            Op::Difference => a && !b,
        }
    }
}

/// Boundary `k` of a list: span `k / 2`, its enter (even) or exit (odd).
#[inline]
fn boundary(l: &SpanList, k: usize) -> Option<(f32, bool, Vec3)> {
    let s = l.as_slice().get(k / 2)?;
    Some(if k.is_multiple_of(2) {
        (s.enter, true, s.enter_normal)
    } else {
        (s.exit, false, s.exit_normal)
    })
}

/// The spans of `op(a, b)` on `[t_min, t_max]`: a merge of both lists' boundaries in
/// increasing `t` (at equal `t`, entries before exits, `a` before `b`).
fn combine(a: &SpanList, b: &SpanList, op: Op, t_min: f32, t_max: f32) -> SpanList {
    let complete = a.complete.min(b.complete);
    let mut out = SpanList::empty(complete);
    let (mut ia, mut ib) = (0usize, 0usize);
    let (mut in_a, mut in_b) = (false, false);
    let mut open: Option<(f32, Vec3)> = None;
    let flip_b = op == Op::Difference;
    loop {
        let ea = boundary(a, ia).filter(|e| e.0 <= complete);
        let eb = boundary(b, ib).filter(|e| e.0 <= complete);
        let take_a = match (ea, eb) {
            (None, None) => break,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (Some(x), Some(y)) => x.0 < y.0 || (x.0 == y.0 && (x.1 || !y.1)),
        };
        let (t, _, normal) = if take_a {
            ia += 1;
            let e = ea.unwrap_or((0.0, false, Vec3::ZERO));
            in_a = e.1;
            e
        } else {
            ib += 1;
            let e = eb.unwrap_or((0.0, false, Vec3::ZERO));
            in_b = e.1;
            (e.0, e.1, if flip_b { -e.2 } else { e.2 })
        };
        let inside = op.apply(in_a, in_b);
        match (open, inside) {
            (None, true) => open = Some((t, normal)),
            (Some((t0, n0)), false) => {
                open = None;
                // Regularised: a zero-length span (touching solids, coincident surfaces such
                // as `A − A`) has no volume and is dropped, unless the query itself is a point.
                if t > t0 || !(t_max > t_min) {
                    let span = Span {
                        enter: t0,
                        exit: t,
                        enter_normal: n0,
                        exit_normal: normal,
                    };
                    if out.push(span).is_err() && out.complete < complete {
                        return out;
                    }
                }
            }
            _ => {}
        }
    }
    if let Some((t0, n0)) = open {
        // Still inside where the operands stop being exact: the span runs to there.
        // A span the list cannot take is left out; a full list has moved `complete_until`
        // to its start, so the list stays exact.
        let _ = out.push(Span {
            enter: t0,
            exit: complete,
            enter_normal: n0,
            exit_normal: Vec3::ZERO,
        });
    }
    out
}

/// First entry of a CSG solid from its spans, resuming past truncated lists; then, for a
/// segment, the end-point rule ([`end_inside`]).
fn first_entry<S: RaySpans + ?Sized>(
    s: &S,
    origin: Vec3,
    dir: Vec3,
    max_toi: f32,
) -> Option<RayHit> {
    if !(max_toi >= 0.0) {
        return None; // a NaN or negative limit: no hit (the ray semantics)
    }
    let mut t_min = 0.0_f32;
    for _ in 0..MAX_RESUMES {
        let l = s.ray_spans(origin, dir, t_min, max_toi);
        if let Some(f) = l.first() {
            if f.enter < l.complete_until() || l.complete_until() >= max_toi {
                return hit(f, dir, max_toi).or_else(|| end_inside(s, origin, dir, max_toi));
            }
        }
        let c = l.complete_until();
        if !(c < max_toi) || !(c > t_min) {
            break;
        }
        t_min = c;
    }
    end_inside(s, origin, dir, max_toi)
}

/// The end-point rule: when the segment's rounded end point `origin + dir * max_toi` (as a
/// particle computes it) lies in the solid although no entry was found (its spans, from the
/// operands' own roots, say the segment stops short), a hit at `max_toi`. Its normal is that
/// of the surface the segment crossed to get there, found by the span query back along the
/// segment from the end point (the nearest boundary of the operand holding the end point may
/// belong to another surface than the one it lies just behind: a box's face inside a
/// subtracted sphere), else back along the motion: the first of these that the step's
/// push-out ([`crate::response::skin`]) takes out of the solid. One span query, back from the
/// end point, for segments that miss; two more when it is inside.
fn end_inside<S: RaySpans + ?Sized>(
    s: &S,
    origin: Vec3,
    dir: Vec3,
    max_toi: f32,
) -> Option<RayHit> {
    if !(max_toi > 0.0) || !max_toi.is_finite() {
        return None;
    }
    let end = origin + dir * max_toi;
    if !end.is_finite() {
        return None;
    }
    // Inside at the end point: the spans back along the segment start there. (A point query,
    // `t_min = t_max`, keeps zero-length spans and would call a point of a difference's hole
    // inside.)
    let inside_at = |x: Vec3| {
        let back = s.ray_spans(x, -dir, 0.0, max_toi);
        back.first()
            .filter(|b| b.enter == 0.0 && b.exit > 0.0)
            .map(|b| (b.exit < back.complete_until()).then_some(b.exit_normal))
    };
    let crossed = inside_at(end)?;
    // The first candidate that a push-out by the step's skin takes out of the solid.
    let push = crate::response::skin(end);
    let back = dir.try_normalize().map(|u| -u);
    let normal = [crossed, back]
        .into_iter()
        .flatten()
        .find(|n| n.is_finite() && inside_at(end + *n * push).is_none())
        .or(crossed)
        .or(back)?;
    super::geom::checked_hit(max_toi, normal, -dir, max_toi)
}

/// The earlier of two shapes' sphere casts (`a` on a tie). Regularisation does not apply: a
/// ball that only touches an operand hits it.
fn earliest_sphere<A: Shape + ?Sized, B: Shape + ?Sized>(
    a: &A,
    b: &B,
    origin: Vec3,
    dir: Vec3,
    max_toi: f32,
    radius: f32,
) -> Option<RayHit> {
    let ha = a.cast_local_sphere(origin, dir, max_toi, radius);
    if ha.is_some_and(|h| h.toi == 0.0) {
        return ha;
    }
    let hb = b.cast_local_sphere(origin, dir, max_toi, radius);
    match (ha, hb) {
        (Some(x), Some(y)) => Some(if y.toi < x.toi { y } else { x }),
        (x, y) => x.or(y),
    }
}

#[inline]
fn hit(f: &Span, dir: Vec3, max_toi: f32) -> Option<RayHit> {
    super::geom::checked_hit(f.enter, f.enter_normal, -dir, max_toi.max(0.0))
}

macro_rules! csg_node {
    ($(#[$doc:meta])* $name:ident, $op:expr, $what:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name<A, B> {
            a: A,
            b: B,
        }

        impl<A: RaySpans, B: RaySpans> $name<A, B> {
            #[doc = concat!("The ", $what, " of `a` and `b` (both in this node's frame). Infallible: any two ")]
            #[doc = "span-providing shapes combine."]
            #[inline]
            #[must_use]
            pub const fn new(a: A, b: B) -> Self {
                $name { a, b }
            }

            /// The first operand.
            #[inline]
            #[must_use]
            pub fn a(&self) -> &A {
                &self.a
            }

            /// The second operand.
            #[inline]
            #[must_use]
            pub fn b(&self) -> &B {
                &self.b
            }
        }

        impl<A: RaySpans, B: RaySpans> RaySpans for $name<A, B> {
            fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
                let sa = self.a.ray_spans(origin, dir, t_min, t_max);
                if $op != Op::Union && sa.is_empty() && sa.complete_until() >= t_max {
                    return sa; // nothing of `a`: nothing of an intersection or difference
                }
                let sb = self.b.ray_spans(origin, dir, t_min, t_max);
                combine(&sa, &sb, $op, t_min, t_max)
            }
        }

        impl<A: RaySpans, B: RaySpans> Shape for $name<A, B> {
            #[inline]
            fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
                first_entry(self, origin, dir, max_toi)
            }

            /// A union: the earliest of the operands' sphere casts (the union grown by a ball
            /// is the union of the grown operands). An intersection or a difference: the ray
            /// cast, ignoring the radius (not supported). A negative or NaN `radius` is 0.
            #[inline]
            fn cast_local_sphere(
                &self,
                origin: Vec3,
                dir: Vec3,
                max_toi: f32,
                radius: f32,
            ) -> Option<RayHit> {
                let r = super::geom::cast_radius(radius);
                if r == 0.0 || $op != Op::Union {
                    return self.cast_local_ray(origin, dir, max_toi);
                }
                earliest_sphere(&self.a, &self.b, origin, dir, max_toi, r)
            }

            #[inline]
            fn supports_radius(&self) -> bool {
                $op == Op::Union && self.a.supports_radius() && self.b.supports_radius()
            }

            fn local_aabb(&self) -> Aabb {
                let (x, y) = (self.a.local_aabb(), self.b.local_aabb());
                match $op {
                    Op::Union => Aabb::new(x.min.min(y.min), x.max.max(y.max)),
                    Op::Intersection => Aabb::new(x.min.max(y.min), x.max.min(y.max)),
                    Op::Difference => x,
                }
            }

            fn distance_lower_bound(&self, region: &Aabb) -> f32 {
                let da = self.a.distance_lower_bound(region);
                match $op {
                    Op::Union => da.min(self.b.distance_lower_bound(region)),
                    Op::Intersection => da.max(self.b.distance_lower_bound(region)),
                    Op::Difference => da,
                }
            }

            fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
                let ca = self.a.cone_distance_bound(cone);
                match $op {
                    Op::Union => match (ca, self.b.cone_distance_bound(cone)) {
                        (Some(x), Some(y)) => Some(x.min(y)),
                        (x, y) => x.or(y),
                    },
                    Op::Intersection => Some(ca?.max(self.b.cone_distance_bound(cone)?)),
                    Op::Difference => ca,
                }
            }
        }
    };
}

csg_node!(
    /// The solid `A ∪ B`: points in either operand.
    ///
    /// ```
    /// use pentagrid::shape::{Shape, Sphere, Union};
    /// use glam::Vec3;
    /// let u = Union::new(Sphere::new(Vec3::ZERO, 1.0)?, Sphere::new(Vec3::new(1.5, 0.0, 0.0), 1.0)?);
    /// let hit = u.cast_local_ray(Vec3::new(5.0, 0.0, 0.0), Vec3::NEG_X, 10.0).unwrap();
    /// assert!((hit.toi - 2.5).abs() < 1e-6);
    /// assert_eq!(hit.normal, Vec3::X);
    /// # Ok::<(), pentagrid::ShapeError>(())
    /// ```
    Union,
    Op::Union,
    "union"
);

csg_node!(
    /// The solid `A ∩ B`: points in both operands.
    ///
    /// ```
    /// use pentagrid::shape::{Cuboid, Intersection, Shape, Sphere};
    /// use glam::Vec3;
    /// // A ball with its top sliced off at y = 0.5.
    /// let lens = Intersection::new(
    ///     Sphere::new(Vec3::ZERO, 1.0)?,
    ///     Cuboid::from_corners(Vec3::splat(-2.0), Vec3::new(2.0, 0.5, 2.0))?,
    /// );
    /// let hit = lens.cast_local_ray(Vec3::new(0.0, 3.0, 0.0), Vec3::NEG_Y, 10.0).unwrap();
    /// assert_eq!((hit.toi, hit.normal), (2.5, Vec3::Y));
    /// # Ok::<(), pentagrid::ShapeError>(())
    /// ```
    Intersection,
    Op::Intersection,
    "intersection"
);

csg_node!(
    /// The solid `A − B`: points of `A` not in the interior of `B`.
    ///
    /// ```
    /// use pentagrid::shape::{Cuboid, Difference, Shape, Sphere};
    /// use glam::Vec3;
    /// // A box with a spherical bite taken out of its top.
    /// let bitten = Difference::new(
    ///     Cuboid::new(Vec3::ZERO, Vec3::ONE)?,
    ///     Sphere::new(Vec3::new(0.0, 1.0, 0.0), 0.5)?,
    /// );
    /// let hit = bitten.cast_local_ray(Vec3::new(0.0, 3.0, 0.0), Vec3::NEG_Y, 10.0).unwrap();
    /// assert!((hit.toi - 2.5).abs() < 1e-6);
    /// assert!((hit.normal - Vec3::Y).length() < 1e-6); // the inside of the bite faces up
    /// # Ok::<(), pentagrid::ShapeError>(())
    /// ```
    Difference,
    Op::Difference,
    "difference"
);

// ---------------------------------------------------------------------------------------
// Spans of the convex built-ins.

impl RaySpans for Sphere {
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        let iv = super::geom::unit_scale(dir).and_then(|(u, m)| {
            let w = origin - self.center();
            let (t0, t1) = super::geom::ball_roots(w, u, self.radius() * self.radius())?;
            let n0 = (w + u * t0).try_normalize().unwrap_or(-u);
            let n1 = (w + u * t1).try_normalize().unwrap_or(u);
            Some((t0 / m, n0, t1 / m, n1))
        });
        convex_spans(self, iv, origin, dir, t_min, t_max)
    }
}

impl RaySpans for Cuboid {
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        let o = origin - self.center();
        let h = self.half_extents();
        let mut lo = f32::NEG_INFINITY;
        let mut hi = f32::INFINITY;
        let (mut n0, mut n1) = (Vec3::ZERO, Vec3::ZERO);
        let mut ok = true;
        for i in 0..3 {
            match super::geom::slab_interval(o[i], dir[i], -h[i], h[i]) {
                None => ok = false,
                Some((a, b)) => {
                    let mut e = Vec3::ZERO;
                    e[i] = if dir[i] > 0.0 { 1.0 } else { -1.0 };
                    if a > lo {
                        lo = a;
                        n0 = -e;
                    }
                    if b < hi {
                        hi = b;
                        n1 = e;
                    }
                }
            }
        }
        let iv = if ok && lo <= hi && lo.is_finite() && hi.is_finite() {
            Some((lo, n0, hi, n1))
        } else {
            None
        };
        convex_spans(self, iv, origin, dir, t_min, t_max)
    }
}

impl RaySpans for HalfSpace {
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        let n = self.normal();
        let s0 = self.signed_distance(origin);
        let rate = n.dot(dir);
        let iv = if rate == 0.0 {
            (s0 <= 0.0).then_some((f32::NEG_INFINITY, n, f32::INFINITY, n))
        } else {
            let t = s0 / -rate;
            if t.is_nan() {
                None
            } else if rate < 0.0 {
                Some((t, n, f32::INFINITY, n))
            } else {
                Some((f32::NEG_INFINITY, n, t, n))
            }
        };
        convex_spans(self, iv, origin, dir, t_min, t_max)
    }
}

impl<S: RaySpans> RaySpans for Transformed<S> {
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        let o = self.to_local(origin);
        let d = self.rotation().conjugate() * dir;
        let mut l = self.shape().ray_spans(o, d, t_min, t_max);
        let r = self.rotation();
        for s in &mut l.items {
            s.enter_normal = r * s.enter_normal;
            s.exit_normal = r * s.exit_normal;
        }
        l
    }
}
