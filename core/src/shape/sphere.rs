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

impl Shape for Sphere {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        let w = origin - self.center;
        let c = w.length_squared() - self.radius * self.radius;
        if c <= 0.0 {
            // Inside or on the surface.
            let normal = w.try_normalize().unwrap_or(Vec3::Y);
            return Some(RayHit { toi: 0.0, normal });
        }
        let b = w.dot(dir);
        if !(b < 0.0) {
            return None; // moving away (or NaN)
        }
        let a = dir.length_squared();
        let disc = b * b - a * c;
        if !(disc >= 0.0) {
            return None;
        }
        // Smaller root in the cancellation-free form c / (-b + sqrt(disc)).
        let toi = c / (libm::sqrtf(disc) - b);
        if !(toi <= max_toi) {
            return None;
        }
        let normal = (w + dir * toi).try_normalize().unwrap_or(-dir.normalize_or(Vec3::Y));
        Some(RayHit { toi, normal })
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
