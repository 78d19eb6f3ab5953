//! User shapes from a signed distance function, ray cast by sphere tracing.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::geom::{cast_radius, checked_hit, slab_interval, unit_scale};
use super::{RayHit, Shape};
use crate::aabb::Aabb;
use crate::ShapeError;
use glam::Vec3;

/// A solid described by a signed distance function, in the shape's frame (world units).
///
/// `distance(p)` must be negative inside the solid, positive outside, zero on the surface,
/// and must never exceed the true distance from `p` to the surface (a *bound* such as the
/// usual smooth unions and displaced shapes is fine: it makes tracing take more steps, never
/// miss). `bounds()` must contain the whole solid; it is what culling uses. Both must be
/// deterministic.
///
/// ```
/// use pentagrid::shape::{Sdf, Shape, SphereTraced};
/// use pentagrid::Aabb;
/// use glam::Vec3;
///
/// /// A torus around the Y axis.
/// struct Torus { major: f32, minor: f32 }
///
/// impl Sdf for Torus {
///     fn distance(&self, p: Vec3) -> f32 {
///         let q = glam::Vec2::new(glam::Vec2::new(p.x, p.z).length() - self.major, p.y);
///         q.length() - self.minor
///     }
///     fn bounds(&self) -> Aabb {
///         let r = self.major + self.minor;
///         Aabb::new(Vec3::new(-r, -self.minor, -r), Vec3::new(r, self.minor, r))
///     }
/// }
///
/// let torus = SphereTraced::new(Torus { major: 2.0, minor: 0.5 }, 1e-5)?;
/// let hit = torus.cast_local_ray(Vec3::new(2.0, 3.0, 0.0), Vec3::NEG_Y, 10.0).unwrap();
/// assert!((hit.toi - 2.5).abs() < 1e-4);
/// assert!((hit.normal - Vec3::Y).length() < 1e-3);
/// // Through the hole: a miss.
/// assert!(torus.cast_local_ray(Vec3::new(0.0, 3.0, 0.0), Vec3::NEG_Y, 10.0).is_none());
/// # Ok::<(), pentagrid::ShapeError>(())
/// ```
pub trait Sdf {
    /// Signed distance from `p` to the surface (negative inside), or a lower bound of its
    /// magnitude with the right sign.
    fn distance(&self, p: Vec3) -> f32;

    /// A box containing the solid.
    fn bounds(&self) -> Aabb;
}

impl<F: Sdf + ?Sized> Sdf for &F {
    #[inline]
    fn distance(&self, p: Vec3) -> f32 {
        (**self).distance(p)
    }
    #[inline]
    fn bounds(&self) -> Aabb {
        (**self).bounds()
    }
}

/// An [`Sdf`] as a [`Shape`], ray cast by sphere tracing.
///
/// # Ray cast
/// An origin with `distance <= 0` is inside: `toi = 0`, with the normalised gradient (central
/// differences of step `tolerance`) as the outward normal. Otherwise the ray is clipped to
/// [`Sdf::bounds`] (grown by `tolerance`) and marched: each step advances by the distance at
/// the current point, until that distance is below `tolerance` (a hit there, normal from the
/// gradient), the ray leaves the bounds or passes `max_toi` (a miss), or
/// [`max_steps`](SphereTraced::with_max_steps) steps are used up (a miss).
///
/// # Tolerance
/// A reported hit point lies within `tolerance` (world units) of the surface, on the outside,
/// before the true entry for a non-grazing ray; a ray that passes within `tolerance` of the
/// surface without entering may be reported as a hit. Cost: one distance evaluation per step
/// plus six for the normal; steps grow like `log(1 / tolerance)` for rays that hit a smooth
/// surface head-on, and more for grazing rays.
///
/// # Culling
/// Sampled culling uses the ray cast, so it works with no extra code; conservative culling
/// uses the [`Shape`] trait's default bounds from the [`Sdf::bounds`] box, which are sound
/// when the box contains the solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereTraced<F> {
    sdf: F,
    tolerance: f32,
    max_steps: u32,
    bounds: Aabb,
}

impl<F: Sdf> SphereTraced<F> {
    /// Default step limit.
    pub const DEFAULT_MAX_STEPS: u32 = 256;

    /// Wrap `sdf` with a hit tolerance in world units (finite, strictly positive). Its
    /// bounds must be finite with `min <= max` on every axis.
    pub fn new(sdf: F, tolerance: f32) -> Result<Self, ShapeError> {
        if !tolerance.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        if !(tolerance > 0.0) {
            return Err(ShapeError::NonPositiveSize);
        }
        let b = sdf.bounds();
        if !b.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        if !b.min.cmple(b.max).all() {
            return Err(ShapeError::InvertedBox);
        }
        Ok(SphereTraced {
            sdf,
            tolerance,
            max_steps: Self::DEFAULT_MAX_STEPS,
            bounds: b,
        })
    }

    /// The same shape with at most `steps` (at least 1) marching steps per ray.
    #[must_use]
    pub fn with_max_steps(mut self, steps: u32) -> Self {
        self.max_steps = steps.max(1);
        self
    }

    /// The distance function.
    #[inline]
    #[must_use]
    pub fn sdf(&self) -> &F {
        &self.sdf
    }

    /// The hit tolerance, in world units.
    #[inline]
    #[must_use]
    pub fn tolerance(&self) -> f32 {
        self.tolerance
    }

    /// The outward normal at `p`: the normalised central-difference gradient.
    fn gradient(&self, p: Vec3, fallback: Vec3) -> Vec3 {
        let h = self.tolerance;
        let g = Vec3::new(
            self.sdf.distance(p + Vec3::X * h) - self.sdf.distance(p - Vec3::X * h),
            self.sdf.distance(p + Vec3::Y * h) - self.sdf.distance(p - Vec3::Y * h),
            self.sdf.distance(p + Vec3::Z * h) - self.sdf.distance(p - Vec3::Z * h),
        );
        if g.is_finite() {
            g.try_normalize().unwrap_or(fallback)
        } else {
            fallback
        }
    }
}

impl<F: Sdf> SphereTraced<F> {
    /// Sphere tracing of the field minus `radius` (`>= 0`): the ray cast for 0, the sphere
    /// cast otherwise. `x - 0.0 == x` for every `x`, so the ray cast's bits do not depend on
    /// sharing this code.
    #[inline]
    fn trace(&self, origin: Vec3, dir: Vec3, max_toi: f32, radius: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        match self.march(origin, dir, max_toi, radius) {
            // An origin outside but within the tolerance band, moving out of it: the segment
            // may still end inside further on (a saddle, a concave part).
            Some(h) if h.toi == 0.0 && !(h.normal.dot(dir) < 0.0) => {
                let d0 = self.sdf.distance(origin) - radius;
                if d0 > 0.0 {
                    self.end_inside(origin, dir, max_toi, radius).or(Some(h))
                } else {
                    Some(h)
                }
            }
            Some(h) => Some(h),
            None => self.end_inside(origin, dir, max_toi, radius),
        }
    }

    /// The end-point rule, and the march's misses: a segment from an outside origin whose
    /// rounded end point `origin + dir * max_toi` (as a particle computes it) is inside
    /// (distance `<= radius`) although the march found no entry (it stopped short, ran out
    /// of steps, or stopped at an origin within the tolerance) enters somewhere: the entry is
    /// found by bisection on the sign of the distance (at most 64 evaluations), with the
    /// gradient there as the normal; when that normal does not face the motion (a graze), or
    /// the bisection does not close in, the hit is at `max_toi` (an end-point hit, with the
    /// gradient at the end point). One distance evaluation for a segment that misses.
    fn end_inside(&self, origin: Vec3, dir: Vec3, max_toi: f32, radius: f32) -> Option<RayHit> {
        if !(max_toi > 0.0) || !max_toi.is_finite() {
            return None;
        }
        let end = origin + dir * max_toi;
        if !end.is_finite() || !(self.sdf.distance(end) - radius <= 0.0) {
            return None;
        }
        let fallback = -dir.normalize_or(Vec3::Y);
        if self.sdf.distance(origin) - radius > 0.0 {
            let (mut lo, mut hi) = (0.0_f32, max_toi);
            for _ in 0..64 {
                let mid = lo + (hi - lo) * 0.5;
                if !(mid > lo && mid < hi) {
                    break;
                }
                if self.sdf.distance(origin + dir * mid) - radius <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            if hi < max_toi {
                let n = self.gradient(origin + dir * hi, fallback);
                if n.dot(dir) < 0.0 {
                    return checked_hit(hi, n, -dir, max_toi);
                }
            }
        }
        let n = self.gradient(end, fallback);
        checked_hit(max_toi, n, -dir, max_toi)
    }

    /// The sphere-tracing march itself (see [`SphereTraced`]).
    #[inline]
    fn march(&self, origin: Vec3, dir: Vec3, max_toi: f32, radius: f32) -> Option<RayHit> {
        let d0 = self.sdf.distance(origin) - radius;
        if d0.is_nan() {
            return None;
        }
        if d0 <= 0.0 {
            let n = self.gradient(origin, -dir.normalize_or(Vec3::Y));
            return Some(RayHit {
                toi: 0.0,
                normal: n,
            });
        }
        let (u, m) = unit_scale(dir)?;
        let len = u.length(); // in [1, √3]
                              // Clip to the bounds grown by the tolerance (units of u).
        let b = self.bounds.padded(self.tolerance + radius);
        let (mut lo, mut hi) = (0.0_f32, max_toi * m);
        for i in 0..3 {
            let (t0, t1) = slab_interval(origin[i], u[i], b.min[i], b.max[i])?;
            lo = lo.max(t0);
            hi = hi.min(t1);
        }
        if !(lo <= hi) {
            return None;
        }
        let mut t = lo;
        let mut d = if lo == 0.0 {
            d0
        } else {
            self.sdf.distance(origin + u * t) - radius
        };
        for _ in 0..self.max_steps {
            if d.is_nan() {
                return None;
            }
            if d < self.tolerance {
                let p = origin + u * t;
                let n = self.gradient(p, -u / len);
                return checked_hit((t / m).min(max_toi), n, -dir, max_toi);
            }
            t += d / len;
            if !(t <= hi) {
                return None;
            }
            d = self.sdf.distance(origin + u * t) - radius;
        }
        None
    }
}

impl<F: Sdf> Shape for SphereTraced<F> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.trace(origin, dir, max_toi, 0.0)
    }

    /// Sphere tracing of `distance(p) - radius`, the field of the solid grown by `radius`
    /// (exact where `distance` is the true distance outside the solid; a field that is only
    /// a bound there may report the grown solid larger, never smaller), clipped to the bounds
    /// grown by `radius` and the tolerance; the normal is the field's gradient there. A
    /// negative or NaN `radius` is 0.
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
        self.trace(origin, dir, max_toi, r)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        self.bounds
    }
}
