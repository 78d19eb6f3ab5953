//! Solid capsule: the points within a radius of a segment.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::csg::{convex_spans, RaySpans, SpanList};
use super::geom::{
    ball_roots, cast_radius, center_bound, checked_hit, closest_on_segment, pad_box, slab_interval,
    unit_scale,
};
use super::{finite3, RayHit, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::Vec3;

/// A solid capsule: every point within `radius` of the segment from `a` to `b` (world units,
/// in the shape's frame). A zero-length segment is allowed (a ball).
///
/// Ray casts are analytic (the hull of two ball intervals and a cylinder-side interval):
/// O(1), two square roots.
///
/// ```
/// use pentagrid::shape::{Capsule, Shape};
/// use glam::Vec3;
/// let c = Capsule::new(Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 3.0, 0.0), 0.5)?;
/// // Falling onto the top cap.
/// let hit = c.cast_local_ray(Vec3::new(0.0, 5.0, 0.0), Vec3::new(0.0, -1.0, 0.0), 10.0).unwrap();
/// assert!((hit.toi - 1.5).abs() < 1e-6);
/// assert_eq!(hit.normal, Vec3::Y);
/// // From the side, onto the cylindrical part.
/// let hit = c.cast_local_ray(Vec3::new(-2.0, 2.0, 0.0), Vec3::X, 10.0).unwrap();
/// assert!((hit.toi - 1.5).abs() < 1e-6);
/// assert!(Capsule::new(Vec3::ZERO, Vec3::Y, 0.0).is_err());
/// # Ok::<(), pentagrid::ShapeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    a: Vec3,
    b: Vec3,
    radius: f32,
}

impl Capsule {
    /// A capsule around the segment `a`–`b`; the radius must be finite and strictly positive,
    /// the end points finite.
    pub fn new(a: Vec3, b: Vec3, radius: f32) -> Result<Capsule, ShapeError> {
        let a = finite3(a)?;
        let b = finite3(b)?;
        if !radius.is_finite() || !(b - a).is_finite() {
            return Err(ShapeError::NonFinite);
        }
        if radius <= 0.0 {
            return Err(ShapeError::NonPositiveSize);
        }
        Ok(Capsule { a, b, radius })
    }

    /// First end point of the segment.
    #[inline]
    #[must_use]
    pub fn a(&self) -> Vec3 {
        self.a
    }

    /// Second end point of the segment.
    #[inline]
    #[must_use]
    pub fn b(&self) -> Vec3 {
        self.b
    }

    /// The radius.
    #[inline]
    #[must_use]
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Distance from `p` to the segment, and the outward direction there (unnormalised).
    #[inline]
    fn axis_offset(&self, p: Vec3) -> Vec3 {
        let (_, q) = closest_on_segment(self.a, self.b - self.a, p);
        p - q
    }

    /// Whether `p` lies in the closed solid.
    #[inline]
    #[must_use]
    pub fn contains(&self, p: Vec3) -> bool {
        self.axis_offset(p).length_squared() <= self.radius * self.radius
    }

    /// Outward normal at (or nearest to) `p`.
    #[inline]
    fn normal_at(&self, p: Vec3, fallback: Vec3) -> Vec3 {
        let n = self.axis_offset(p);
        n.try_normalize().unwrap_or_else(|| {
            // On the axis: any direction perpendicular to it.
            let ab = self.b - self.a;
            ab.try_normalize()
                .map_or(fallback, |e| e.any_orthonormal_vector())
        })
    }

    /// The interval of the whole line `origin + t dir` (units of `dir`) inside the solid,
    /// with the outward normals at both ends.
    fn line_interval(&self, origin: Vec3, dir: Vec3) -> Option<(f32, Vec3, f32, Vec3)> {
        let (u, m) = unit_scale(dir)?;
        let r2 = self.radius * self.radius;
        let ab = self.b - self.a;
        let wa = origin - self.a;
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        let mut take = |iv: Option<(f32, f32)>| {
            if let Some((t0, t1)) = iv {
                lo = lo.min(t0);
                hi = hi.max(t1);
            }
        };
        take(ball_roots(wa, u, r2));
        take(ball_roots(origin - self.b, u, r2));
        if let Some(e) = ab.try_normalize() {
            // The cylinder side, restricted to the segment's axial range.
            let (wa_e, u_e) = (wa.dot(e), u.dot(e));
            let wr = wa - e * wa_e;
            let ur = u - e * u_e;
            // The radial problem is a ball's in the plane across the axis.
            let side = ball_roots(wr, ur, r2);
            let slab = slab_interval(wa_e, u_e, 0.0, ab.length());
            if let (Some((s0, s1)), Some((a0, a1))) = (side, slab) {
                let (t0, t1) = (s0.max(a0), s1.min(a1));
                if t0 <= t1 {
                    take(Some((t0, t1)));
                }
            }
        }
        if !(lo <= hi) {
            return None;
        }
        let (t0, t1) = (lo / m, hi / m);
        let n0 = self.normal_at(origin + dir * t0, -u);
        let n1 = self.normal_at(origin + dir * t1, u);
        Some((t0, n0, t1, n1))
    }

    /// The bounding box of the segment.
    #[inline]
    fn segment_box(&self) -> (Vec3, Vec3) {
        (self.a.min(self.b), self.a.max(self.b))
    }
}

impl Shape for Capsule {
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let r2 = self.radius * self.radius;
        let off = self.axis_offset(origin);
        if off.length_squared() <= r2 {
            return Some(RayHit {
                toi: 0.0,
                normal: self.normal_at(origin, Vec3::Y),
            });
        }
        let hit = self.line_interval(origin, dir).and_then(|(t0, n0, t1, _)| {
            if t1 < 0.0 {
                return None;
            }
            // Rounding may put an origin the distance test calls outside just past the entry.
            checked_hit(t0.max(0.0), n0, -dir, max_toi)
        });
        if hit.is_some() || !max_toi.is_finite() {
            return hit;
        }
        // A segment whose end point (as a particle computes it) is inside must hit.
        let end = origin + dir * max_toi;
        if max_toi >= 0.0 && self.contains(end) {
            return checked_hit(max_toi, self.normal_at(end, -dir), -dir, max_toi);
        }
        None
    }

    /// The capsule of radius `self.radius + radius` around the same segment with this ray
    /// query. A negative or NaN `radius` is 0.
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        let r = cast_radius(radius);
        if r == 0.0 {
            return self.cast_local_ray(origin, dir, max_toi);
        }
        let grown = Capsule {
            a: self.a,
            b: self.b,
            radius: self.radius + r,
        };
        grown.cast_local_ray(origin, dir, max_toi)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        let (lo, hi) = self.segment_box();
        pad_box(lo - Vec3::splat(self.radius), hi + Vec3::splat(self.radius))
    }

    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let by_box = self.local_aabb().distance_to_aabb(region);
        let c = region.center();
        let by_center = center_bound(self.axis_offset(c).length() - self.radius, region);
        let d = by_box.max(by_center);
        if d.is_finite() {
            d
        } else {
            0.0
        }
    }

    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        // Cover the capsule by balls around pieces of the segment.
        let ab = self.b - self.a;
        let len = ab.length();
        let k = pieces(len, self.radius);
        let half = len / (2.0 * k as f32);
        let radius = (half + self.radius) * (1.0 + 1.0e-6);
        let mut best: Option<f32> = None;
        for i in 0..k {
            let c = self.a + ab * ((2 * i + 1) as f32 / (2 * k) as f32);
            if let Some(m) = cone.sphere_distance_bound(c, radius) {
                best = Some(best.map_or(m, |b: f32| b.min(m)));
            }
        }
        best.map(|m| m.max(0.0))
    }
}

/// Number of balls (1 to 8) covering a segment of length `len` thickened by `radius`.
#[inline]
pub(crate) fn pieces(len: f32, radius: f32) -> u32 {
    let k = len / radius;
    if k >= 8.0 {
        8
    } else if k >= 1.0 {
        k as u32 + 1
    } else {
        1
    }
}

impl RaySpans for Capsule {
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        convex_spans(
            self,
            self.line_interval(origin, dir),
            origin,
            dir,
            t_min,
            t_max,
        )
    }
}
