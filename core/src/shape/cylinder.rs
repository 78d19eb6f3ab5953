//! Solid cylinder with flat caps.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::capsule::pieces;
use super::csg::{convex_spans, RaySpans, SpanList};
use super::geom::{ball_roots, center_bound, checked_hit, pad_box, slab_interval, unit_scale};
use super::{finite3, RayHit, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::Vec3;

/// A solid circular cylinder of `radius` around the axis segment from `a` to `b`, with flat
/// caps through `a` and `b` perpendicular to the axis (world units, in the shape's frame).
///
/// Ray casts are analytic (a slab along the axis intersected with the infinite cylinder):
/// O(1), one square root.
///
/// ```
/// use pentagrid::shape::{Cylinder, Shape};
/// use glam::Vec3;
/// let c = Cylinder::new(Vec3::ZERO, Vec3::new(0.0, 2.0, 0.0), 1.0)?;
/// // Onto the flat top cap.
/// let hit = c.cast_local_ray(Vec3::new(0.5, 5.0, 0.0), Vec3::NEG_Y, 10.0).unwrap();
/// assert_eq!((hit.toi, hit.normal), (3.0, Vec3::Y));
/// // Onto the side.
/// let hit = c.cast_local_ray(Vec3::new(0.0, 1.0, -4.0), Vec3::Z, 10.0).unwrap();
/// assert!((hit.toi - 3.0).abs() < 1e-6);
/// assert!(Cylinder::new(Vec3::ZERO, Vec3::ZERO, 1.0).is_err());
/// # Ok::<(), pentagrid::ShapeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    a: Vec3,
    b: Vec3,
    radius: f32,
    /// Unit axis from `a` to `b`.
    axis: Vec3,
    /// Distance from `a` to `b`.
    length: f32,
}

impl Cylinder {
    /// A cylinder around the axis `a`–`b`. The radius must be finite and strictly positive;
    /// `a` and `b` finite and distinct ([`ShapeError::ZeroNormal`] when the axis has zero or
    /// denormal length).
    pub fn new(a: Vec3, b: Vec3, radius: f32) -> Result<Cylinder, ShapeError> {
        let a = finite3(a)?;
        let b = finite3(b)?;
        let ab = b - a;
        if !radius.is_finite() || !ab.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        if radius <= 0.0 {
            return Err(ShapeError::NonPositiveSize);
        }
        let axis = ab.try_normalize().ok_or(ShapeError::ZeroNormal)?;
        let length = ab.length();
        if !(length > 0.0) || !length.is_finite() {
            return Err(ShapeError::ZeroNormal);
        }
        Ok(Cylinder {
            a,
            b,
            radius,
            axis,
            length,
        })
    }

    /// Unit axis from `a` to `b`.
    #[inline]
    pub(crate) fn unit_axis(&self) -> Vec3 {
        self.axis
    }

    /// Distance from `a` to `b`.
    #[inline]
    pub(crate) fn length(&self) -> f32 {
        self.length
    }

    /// Centre of the first cap.
    #[inline]
    #[must_use]
    pub fn a(&self) -> Vec3 {
        self.a
    }

    /// Centre of the second cap.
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

    /// Axial coordinate (from `a`) and radial offset of `p`.
    #[inline]
    fn split(&self, p: Vec3) -> (f32, Vec3) {
        let w = p - self.a;
        let h = w.dot(self.axis);
        (h, w - self.axis * h)
    }

    /// Whether `p` lies in the closed solid.
    #[inline]
    #[must_use]
    pub fn contains(&self, p: Vec3) -> bool {
        let (h, r) = self.split(p);
        h >= 0.0 && h <= self.length && r.length_squared() <= self.radius * self.radius
    }

    /// Outward normal of the boundary nearest to `p` (an inside point).
    fn nearest_normal(&self, p: Vec3) -> Vec3 {
        let (h, r) = self.split(p);
        let rl = r.length();
        let to_side = self.radius - rl;
        let (to_a, to_b) = (h, self.length - h);
        if to_side <= to_a && to_side <= to_b {
            if let Some(n) = r.try_normalize() {
                return n;
            }
        }
        if to_a <= to_b {
            -self.axis
        } else {
            self.axis
        }
    }

    /// Outward normal of the side at `p`.
    #[inline]
    fn side_normal(&self, p: Vec3, fallback: Vec3) -> Vec3 {
        let (_, r) = self.split(p);
        r.try_normalize().unwrap_or(fallback)
    }

    /// The interval of the whole line `origin + t dir` (units of `dir`) inside the solid,
    /// with the outward normals at both ends.
    fn line_interval(&self, origin: Vec3, dir: Vec3) -> Option<(f32, Vec3, f32, Vec3)> {
        let (u, m) = unit_scale(dir)?;
        let e = self.axis;
        let w = origin - self.a;
        let (w_e, u_e) = (w.dot(e), u.dot(e));
        let wr = w - e * w_e;
        let ur = u - e * u_e;
        let r2 = self.radius * self.radius;
        let c = wr.length_squared() - r2;
        let a = ur.length_squared();
        let side = if a > 0.0 {
            // The radial problem is a ball's in the plane across the axis.
            ball_roots(wr, ur, r2)?
        } else if c <= 0.0 {
            (f32::NEG_INFINITY, f32::INFINITY)
        } else {
            return None;
        };
        let slab = slab_interval(w_e, u_e, 0.0, self.length)?;
        let (cap_in, cap_out) = if u_e > 0.0 { (-e, e) } else { (e, -e) };
        let (t0, n0) = if slab.0 >= side.0 {
            (slab.0, cap_in)
        } else {
            (side.0, self.side_normal(origin + u * side.0, -u))
        };
        let (t1, n1) = if slab.1 <= side.1 {
            (slab.1, cap_out)
        } else {
            (side.1, self.side_normal(origin + u * side.1, u))
        };
        if !(t0 <= t1) {
            return None;
        }
        Some((t0 / m, n0, t1 / m, n1))
    }
}

impl Shape for Cylinder {
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        if self.contains(origin) {
            return Some(RayHit {
                toi: 0.0,
                normal: self.nearest_normal(origin),
            });
        }
        let hit = self.line_interval(origin, dir).and_then(|(t0, n0, t1, _)| {
            if t1 < 0.0 {
                return None;
            }
            checked_hit(t0.max(0.0), n0, -dir, max_toi)
        });
        if hit.is_some() || !max_toi.is_finite() {
            return hit;
        }
        // A segment whose end point (as a particle computes it) is inside must hit.
        let end = origin + dir * max_toi;
        if max_toi >= 0.0 && self.contains(end) {
            return checked_hit(max_toi, self.nearest_normal(end), -dir, max_toi);
        }
        None
    }

    fn local_aabb(&self) -> Aabb {
        let e = self.axis;
        let ext = (Vec3::ONE - e * e).max(Vec3::ZERO);
        let ext =
            Vec3::new(libm::sqrtf(ext.x), libm::sqrtf(ext.y), libm::sqrtf(ext.z)) * self.radius;
        pad_box(self.a.min(self.b) - ext, self.a.max(self.b) + ext)
    }

    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let by_box = self.local_aabb().distance_to_aabb(region);
        let (h, r) = self.split(region.center());
        let axial = (-h).max(h - self.length).max(0.0);
        let radial = (r.length() - self.radius).max(0.0);
        let by_center = center_bound(libm::sqrtf(axial * axial + radial * radial), region);
        let d = by_box.max(by_center);
        if d.is_finite() {
            d
        } else {
            0.0
        }
    }

    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        // Cover the cylinder by balls around pieces of the axis.
        let k = pieces(self.length, self.radius);
        let half = self.length / (2.0 * k as f32);
        let radius = libm::sqrtf(half * half + self.radius * self.radius) * (1.0 + 1.0e-6);
        let ab = self.b - self.a;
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

impl RaySpans for Cylinder {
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
