//! Solid half-space (an infinite plane with a solid side).

use super::geom::cast_radius;
use super::{finite3, RayHit, Segments, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::Vec3;

/// The solid `{ x : normal · x <= offset }`: everything behind a plane. `normal` is unit
/// length and points out of the solid (towards free space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    normal: Vec3,
    offset: f32,
}

impl HalfSpace {
    /// The half-space behind the plane through `point` with outward `normal` (normalised
    /// here; a zero, denormal or non-finite normal is an error).
    ///
    /// ```
    /// use pentagrid::shape::HalfSpace;
    /// use glam::Vec3;
    /// let ground = HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap();
    /// assert_eq!(ground.offset(), 0.0);
    /// assert!(HalfSpace::new(Vec3::ZERO, Vec3::ZERO).is_err());
    /// ```
    pub fn new(point: Vec3, normal: Vec3) -> Result<HalfSpace, ShapeError> {
        let point = finite3(point)?;
        let normal = finite3(normal)?;
        // Scale to a unit largest component first, so that squaring can neither underflow
        // (tiny normals) nor overflow (huge ones).
        let m = normal.abs().max_element();
        if !(m >= f32::MIN_POSITIVE) {
            return Err(ShapeError::ZeroNormal); // zero or denormal
        }
        let normal = (normal / m).try_normalize().ok_or(ShapeError::ZeroNormal)?;
        let offset = normal.dot(point);
        if !offset.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        Ok(HalfSpace { normal, offset })
    }

    /// Outward unit normal.
    #[inline]
    #[must_use]
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// Plane offset: the plane is `normal · x = offset`.
    #[inline]
    #[must_use]
    pub fn offset(&self) -> f32 {
        self.offset
    }

    /// Signed distance of `p` to the plane, positive in free space.
    #[inline]
    #[must_use]
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        self.normal.dot(p) - self.offset
    }
}

impl HalfSpace {
    /// A crossing between signed distances `s0 > 0` at `t = 0` and `s1 <= 0` at `max_toi`.
    #[inline(never)]
    fn crossing(&self, s0: f32, s1: f32, max_toi: f32) -> Option<RayHit> {
        if !(s1 <= 0.0) {
            return None; // NaN
        }
        let toi = (max_toi * (s0 / (s0 - s1))).min(max_toi);
        if !(toi >= 0.0) {
            return None;
        }
        Some(RayHit {
            toi,
            normal: self.normal,
        })
    }

    /// An origin inside (or NaN), or an unbounded ray (whose entry must be finite).
    #[inline(never)]
    fn cast_rest(&self, s0: f32, dir: Vec3) -> Option<RayHit> {
        if s0 <= 0.0 {
            return Some(RayHit {
                toi: 0.0,
                normal: self.normal,
            });
        }
        let rate = self.normal.dot(dir);
        if !(rate < 0.0) || !(s0 > 0.0) {
            return None;
        }
        let toi = s0 / -rate;
        if !(toi >= 0.0 && toi.is_finite()) {
            return None;
        }
        Some(RayHit {
            toi,
            normal: self.normal,
        })
    }
}

impl Shape for HalfSpace {
    #[inline(always)]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let s0 = self.signed_distance(origin);
        if !(s0 <= 0.0) && max_toi.is_finite() {
            // Decide on the end point actually reached, so that a segment whose rounded end
            // lies behind the plane always reports the crossing.
            let s1 = self.signed_distance(origin + dir * max_toi);
            if s1 > 0.0 {
                return None; // the common case, inline
            }
            return self.crossing(s0, s1, max_toi);
        }
        self.cast_rest(s0, dir)
    }

    /// The half-space behind the plane moved out by `radius` (`normal · x <= offset + radius`)
    /// with this ray query; the normal is the plane's. A negative or NaN `radius` is 0.
    #[inline(always)]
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
        let grown = HalfSpace {
            normal: self.normal,
            offset: self.offset + r,
        };
        grown.cast_local_ray(origin, dir, max_toi)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection: in front of the (grown) plane at both ends.
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let r = cast_radius(radius);
        let offset = if r == 0.0 {
            self.offset
        } else {
            self.offset + r
        };
        let s0 = self.normal.dot(origin) - offset;
        let s1 = self.normal.dot(origin + d) - offset;
        (s0 > 0.0) & (s1 > 0.0)
    }

    /// [`HalfSpace::misses_segment`] over the lanes with no branch: the grown offset is
    /// `offset + r` in every lane (with `r = 0` that is `offset` or, for `offset = -0`,
    /// `+0`, which changes only the sign of a zero `s`, not `s > 0`), so the answers are the
    /// lane screen's for every lane, and the loop compiles to vector instructions.
    #[inline(always)]
    fn misses_segments(&self, s: &Segments, clear: &mut [bool; Segments::LANES]) {
        let n = self.normal;
        for (j, clear) in clear.iter_mut().enumerate() {
            let r = s.radius[j];
            let offset = self.offset + if r > 0.0 { r } else { 0.0 };
            let (x, y, z) = (s.x[j], s.y[j], s.z[j]);
            let s0 = ((n.x * x + n.y * y) + n.z * z) - offset;
            let (ex, ey, ez) = (x + s.dx[j], y + s.dy[j], z + s.dz[j]);
            let s1 = ((n.x * ex + n.y * ey) + n.z * ez) - offset;
            *clear &= (s0 > 0.0) & (s1 > 0.0);
        }
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(10)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::EVERYTHING
    }

    #[inline]
    /// Its own boundary (exact: a step in front of it cannot reach the solid).
    fn separating_plane(&self, region: &Aabb) -> Option<super::Plane> {
        let _ = region;
        Some(super::Plane {
            normal: self.normal,
            offset: self.offset,
        })
    }

    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        // The region's corner deepest along -normal.
        let n = self.normal;
        let p = Vec3::select(n.cmpge(Vec3::ZERO), region.min, region.max);
        let d = self.signed_distance(p);
        if d.is_finite() {
            d.max(0.0)
        } else {
            0.0
        }
    }

    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        // A hit needs motion into the surface, `u · normal < 0`. The cone direction closest
        // to -normal makes the angle max(0, gamma - alpha) with it; if even that one moves
        // away from the plane, no particle of the cell can hit, wherever the apex is.
        let gamma = cone.axis.angle_between(-self.normal);
        let closest = (gamma - cone.half_angle - crate::cone::ANGLE_SLACK).max(0.0);
        if closest >= core::f32::consts::FRAC_PI_2 {
            return None;
        }
        let s = self.signed_distance(cone.apex);
        if !(s > 0.0) {
            return Some(0.0);
        }
        let (_, cos) = crate::Conversion::Precise.sin_cos(closest);
        if !(cos > 0.0) {
            return None;
        }
        Some(s / cos)
    }

    /// The signed distance `normal · p - offset`, lowered by `1e-5 · |offset|` (the rounding
    /// of the dot product in the magnitude of the offset; the pipeline adds the part in the
    /// magnitude of `p`).
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        self.signed_distance(p) - self.offset.abs() * 1.0e-5
    }

    /// The largest `-normal · u` over the unit directions `u` within `half_angle` of `axis`:
    /// with `γ` the angle between `axis` and `-normal`, `cos(max(0, γ - α))`, 0 past 90°.
    /// The signed distance changes by exactly `t · normal · u` along `p + t u`, so a ball of
    /// radius `r` that starts at signed distance `s` touches the solid (`s + t normal · u <=
    /// r`) only if `t w >= s - r`. `cos γ` and `sin γ` come from a dot and a cross product
    /// (accurate at small angles, unlike an arc cosine); the result is raised by `1e-6` and
    /// a relative `2e-5`, far more than their rounding and that of `sin α`, `cos α`.
    #[inline]
    fn approach_rate(&self, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        let _ = region; // a plane's rate is the same wherever the particle starts
        let alpha = half_angle.clamp(0.0, core::f32::consts::PI);
        let (sin_a, cos_a) = crate::Conversion::Precise.sin_cos(alpha);
        let cos_g = -self.normal.dot(axis);
        let sin_g = self.normal.cross(axis).length();
        let w = if cos_g >= cos_a {
            1.0 // -normal is within the cone
        } else {
            cos_g * cos_a + sin_g * sin_a // cos(γ - α)
        };
        if !w.is_finite() {
            return 1.0;
        }
        ((w + 1.0e-6) * (1.0 + 2.0e-5)).clamp(0.0, 1.0)
    }
}
