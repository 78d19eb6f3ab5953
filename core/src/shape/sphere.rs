//! Solid sphere.

use super::{finite3, RayHit, Shape};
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
    /// `b = w · dir`, with the origin inside or the ray approaching.
    #[inline(never)]
    fn cast_approaching(&self, w: Vec3, c: f32, b: f32, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if c <= 0.0 {
            // Inside or on the surface.
            let normal = w.try_normalize().unwrap_or(Vec3::Y);
            return Some(RayHit { toi: 0.0, normal });
        }
        if !(b < 0.0) {
            return None; // NaN input
        }
        // Scale the direction to unit magnitude so that |dir|² cannot overflow (tunnelling
        // particles) or underflow; times of impact are rescaled at the end.
        let m = dir.abs().max_element();
        if !(m > 0.0) || !m.is_finite() {
            return None;
        }
        let u = dir / m;
        let bu = b / m;
        let a = u.length_squared();
        let disc = bu * bu - a * c;
        if !(disc >= 0.0) {
            return None;
        }
        // Smaller root in the cancellation-free form c / (-b + sqrt(disc)), in units of u.
        let toi = (c / (libm::sqrtf(disc) - bu)) / m;
        if !(toi <= max_toi) {
            return None;
        }
        let normal = (w + dir * toi).try_normalize().unwrap_or(-u.normalize_or(Vec3::Y));
        Some(RayHit { toi, normal })
    }
}

impl Shape for Sphere {
    #[inline(always)]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        let w = origin - self.center;
        let c = w.length_squared() - self.radius * self.radius;
        let b = w.dot(dir);
        if c > 0.0 {
            // Outside: the common misses are decided inline.
            if b >= 0.0 {
                return None; // not approaching
            }
            let a = dir.length_squared();
            if a.is_finite() && a > 0.0 {
                if b * b < a * c {
                    return None; // the line passes beside the sphere
                }
                // f(t) = a t² + 2 b t + c > 0 at t = T with the vertex beyond T: both roots
                // lie beyond the end of the segment.
                let t = max_toi;
                if -b > a * t && (a * t + 2.0 * b) * t + c > 0.0 {
                    return None;
                }
            }
        }
        self.cast_approaching(w, c, b, dir, max_toi)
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

    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        cone.sphere_distance_bound(self.center, self.radius)
    }
}
