//! Solid sphere.

use super::geom::cast_radius;
use super::{finite3, RayHit, Segments, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::Vec3;

/// A solid ball of `radius` around `center` (world units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    center: Vec3,
    radius: f32,
}

impl Sphere {
    /// A sphere; the radius must be finite and strictly positive.
    ///
    /// ```
    /// use pentagrid::shape::Sphere;
    /// use glam::Vec3;
    /// assert!(Sphere::new(Vec3::ZERO, 1.0).is_ok());
    /// assert!(Sphere::new(Vec3::ZERO, -1.0).is_err());
    /// assert!(Sphere::new(Vec3::ZERO, f32::NAN).is_err());
    /// ```
    pub fn new(center: Vec3, radius: f32) -> Result<Sphere, ShapeError> {
        let center = finite3(center)?;
        if !radius.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        if radius <= 0.0 {
            return Err(ShapeError::NonPositiveSize);
        }
        Ok(Sphere { center, radius })
    }

    /// The centre.
    #[inline]
    #[must_use]
    pub fn center(&self) -> Vec3 {
        self.center
    }

    /// The radius.
    #[inline]
    #[must_use]
    pub fn radius(&self) -> f32 {
        self.radius
    }
}

impl Sphere {
    /// The rest of [`Shape::cast_local_ray`]: `w = origin - center`, `c = |w|² - r²`,
    /// `b = w · dir`, `end` the same quantity at the segment's end (infinite for a ray).
    #[inline(never)]
    fn cast_approaching(
        &self,
        w: Vec3,
        c: f32,
        b: f32,
        dir: Vec3,
        max_toi: f32,
        end: f32,
    ) -> Option<RayHit> {
        if c <= 0.0 {
            // Inside or on the surface.
            let normal = w.try_normalize().unwrap_or(Vec3::Y);
            return Some(RayHit { toi: 0.0, normal });
        }
        let ends_inside = end <= 0.0;
        // Scale the direction to unit magnitude so that |dir|² cannot overflow (tunnelling
        // particles) or underflow; times of impact are rescaled at the end.
        let m = dir.abs().max_element();
        let root = if b < 0.0 && m > 0.0 && m.is_finite() {
            let u = dir / m;
            // From the scaled direction, not b / m: w · dir itself may have overflowed.
            let bu = w.dot(u);
            let disc = bu * bu - u.length_squared() * c;
            if bu < 0.0 && disc >= 0.0 {
                // Smaller root, cancellation-free: c / (-b + sqrt(disc)), in units of u.
                Some((c / (libm::sqrtf(disc) - bu)) / m)
            } else {
                None
            }
        } else {
            None
        };
        let toi = match root {
            Some(t) if t <= max_toi => t,
            // Rounding put the end inside although the roots say otherwise: enter at the end.
            _ if ends_inside => max_toi,
            _ => return None,
        };
        if !(toi >= 0.0 && toi.is_finite()) {
            return None; // a root beyond f32 (a tiny direction on an unbounded ray)
        }
        let normal = (w + dir * toi)
            .try_normalize()
            .unwrap_or(-dir.normalize_or(Vec3::Y));
        Some(RayHit { toi, normal })
    }
}

impl Shape for Sphere {
    #[inline(always)]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let w = origin - self.center;
        let r2 = self.radius * self.radius;
        let c = w.length_squared() - r2;
        let b = w.dot(dir);
        if c > 0.0 && max_toi.is_finite() {
            // Outside, with a segment: decide on the end point actually reached (the same
            // expression a particle's final position uses), so that no segment ends inside.
            let end = ((origin + dir * max_toi) - self.center).length_squared() - r2;
            if end > 0.0 {
                if b >= 0.0 {
                    return None; // not approaching
                }
                let a = dir.length_squared();
                // The line passes beside the sphere, or its closest approach is beyond the
                // end (and the end is outside): no entry within the segment.
                if a.is_finite() && (b * b < a * c || -b > a * max_toi) {
                    return None;
                }
            }
            return self.cast_approaching(w, c, b, dir, max_toi, end);
        }
        self.cast_approaching(w, c, b, dir, max_toi, f32::INFINITY)
    }

    /// The sphere of radius `self.radius + radius` (the ball grown by a sphere of `radius`)
    /// with this ray query. A negative or NaN `radius` is 0; an infinite one fills space.
    #[inline]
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
        let grown = Sphere {
            center: self.center,
            radius: self.radius + r,
        };
        grown.cast_local_ray(origin, dir, max_toi)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection (outside at both ends, and not approaching, or
    /// passing beside, or approaching beyond the end), on the same expressions, without
    /// branches.
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let r = cast_radius(radius);
        let rad = if r == 0.0 {
            self.radius
        } else {
            self.radius + r
        };
        let r2 = rad * rad;
        let w = origin - self.center;
        let c = w.length_squared() - r2;
        let b = w.dot(d);
        let end = ((origin + d) - self.center).length_squared() - r2;
        let a = d.length_squared();
        (c > 0.0) & (end > 0.0) & ((b >= 0.0) | (a.is_finite() & ((b * b < a * c) | (-b > a))))
    }

    /// [`Sphere::misses_segment`] over the lanes with no branch (`radius + 0` is `radius`,
    /// so the grown radius is the lane screen's in every lane, and so are the answers), which
    /// compiles to vector instructions.
    #[inline(always)]
    fn misses_segments(&self, s: &Segments, clear: &mut [bool; Segments::LANES]) {
        let c = self.center;
        for (j, clear) in clear.iter_mut().enumerate() {
            let r = s.radius[j];
            let rad = self.radius + if r > 0.0 { r } else { 0.0 };
            let r2 = rad * rad;
            let (wx, wy, wz) = (s.x[j] - c.x, s.y[j] - c.y, s.z[j] - c.z);
            let (dx, dy, dz) = (s.dx[j], s.dy[j], s.dz[j]);
            let cc = ((wx * wx + wy * wy) + wz * wz) - r2;
            let b = (wx * dx + wy * dy) + wz * dz;
            let (ex, ey, ez) = (
                (s.x[j] + dx) - c.x,
                (s.y[j] + dy) - c.y,
                (s.z[j] + dz) - c.z,
            );
            let end = ((ex * ex + ey * ey) + ez * ez) - r2;
            let a = (dx * dx + dy * dy) + dz * dz;
            let finite = (a.to_bits() & 0x7F80_0000) != 0x7F80_0000;
            *clear &=
                (cc > 0.0) & (end > 0.0) & ((b >= 0.0) | (finite & ((b * b < a * cc) | (-b > a))));
        }
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(24)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::new(
            self.center - Vec3::splat(self.radius),
            self.center + Vec3::splat(self.radius),
        )
    }

    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        (region.distance_to_point(self.center) - self.radius).max(0.0)
    }

    /// The tangent plane facing the region's point nearest the centre (every point of a box
    /// is at least as far along that direction as its nearest point); `None` if the region
    /// holds the centre.
    #[inline]
    fn separating_plane(&self, region: &Aabb) -> Option<super::Plane> {
        let q = self.center.clamp(region.min, region.max);
        let normal = (q - self.center).try_normalize()?;
        let offset = normal.dot(self.center) + self.radius;
        offset
            .is_finite()
            .then_some(super::Plane { normal, offset })
    }

    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        cone.sphere_distance_bound(self.center, self.radius)
    }

    /// `|p - centre| - radius`, lowered by `1e-5 · (|p - centre| + radius)` (the rounding
    /// of the length and of the exact test, which works in the same magnitudes).
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        let w = (p - self.center).length();
        (w - self.radius) - (w + self.radius) * 1.0e-5
    }

    /// With `n_p` the outward unit normal at the point nearest `p`, the ball lies behind
    /// the tangent plane `n_p · (x - c) <= R`, and along `p + t u` that plane's distance
    /// `|p - c| - R + t n_p · u` falls at the rate `-n_p · u`. For `p` in the region (centre
    /// `b`, half-diagonal `h < |c - b|`) the direction from `p` to the centre is within
    /// `δ = asin(h / |c - b|)` of `c - b`, so `-n_p · u <= cos(max(0, γ - α - δ))`, `γ` the
    /// angle between the axis and `c - b`: 1 when the region's directions to the centre
    /// meet the cone, 0 past 90°. A ball of radius `r` touches only if `|x - c| <= R + r`,
    /// hence `n_p · (x - c) <= R + r`: `t w >= |p - c| - R - r`. Angles come from `atan2`
    /// (accurate at small angles) and are widened by [`crate::cone::ANGLE_SLACK`]; the cosine
    /// is raised as the half-space's is.
    fn approach_rate(&self, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        let conv = crate::Conversion::Precise;
        let b = region.center();
        let h = region.half_extents().length() * (1.0 + 1.0e-5);
        let w = self.center - b;
        let dist = w.length();
        if !(dist > h * (1.0 + 1.0e-4)) || !b.is_finite() || !h.is_finite() {
            return 1.0;
        }
        let gamma = conv.atan2(axis.cross(w).length(), axis.dot(w));
        let delta = conv.atan2(h, libm::sqrtf((dist - h) * (dist + h)));
        let theta = gamma - half_angle.max(0.0) - delta - 2.0 * crate::cone::ANGLE_SLACK;
        if !(theta > 0.0) {
            return 1.0;
        }
        if theta >= core::f32::consts::FRAC_PI_2 {
            return 0.0;
        }
        let (_, cos) = conv.sin_cos(theta);
        ((cos + 1.0e-6) * (1.0 + 2.0e-5)).clamp(0.0, 1.0)
    }
}
