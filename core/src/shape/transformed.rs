//! A shape placed by a rigid transform.

use super::geom::{cast_radius, pad_box};
use super::{segment_misses_box, RayHit, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::{Quat, Vec3};

use super::Cuboid;

/// `shape` rotated by `rotation` and then moved by `translation`: world = R * local + t.
/// The ray and the cone are brought into the shape's frame; normals are rotated back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transformed<S> {
    shape: S,
    rotation: Quat,
    inverse: Quat,
    translation: Vec3,
    /// World box of the placed shape.
    bounds: Aabb,
    /// `bounds` grown by a few ulps, for the cheap rejections: `bounds` is rounded to the
    /// nearest float and may leave a rounding of the shape outside, which far from the origin
    /// is as much as a particle's end point moves by rounding.
    reject: Aabb,
}

/// An oriented box: a [`Cuboid`] centred at the origin, rotated and moved.
pub type Obb = Transformed<Cuboid>;

impl<S: Shape> Transformed<S> {
    /// Place `shape`. The rotation is normalised; a non-finite or zero quaternion, or a
    /// non-finite translation, is an error.
    pub fn new(shape: S, rotation: Quat, translation: Vec3) -> Result<Self, ShapeError> {
        if !rotation.is_finite() || !translation.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        // Scale to a unit largest component first (see `HalfSpace::new`), then normalise.
        let m = glam::Vec4::from(rotation).abs().max_element();
        if !(m > 0.0) {
            return Err(ShapeError::ZeroNormal);
        }
        let scaled = rotation / m;
        let len = scaled.length();
        if !(len > 0.0) || !len.is_finite() {
            return Err(ShapeError::ZeroNormal);
        }
        let rotation = scaled / len;
        let mut t = Transformed {
            shape,
            rotation,
            inverse: rotation.conjugate(),
            translation,
            bounds: Aabb::EVERYTHING,
            reject: Aabb::EVERYTHING,
        };
        t.bounds = t.world_aabb();
        t.reject = if t.bounds.is_finite() {
            pad_box(t.bounds.min, t.bounds.max)
        } else {
            t.bounds
        };
        Ok(t)
    }

    /// The shape in its own frame.
    #[inline]
    #[must_use]
    pub fn shape(&self) -> &S {
        &self.shape
    }

    /// Rotation from the local frame to the world.
    #[inline]
    #[must_use]
    pub fn rotation(&self) -> Quat {
        self.rotation
    }

    /// Translation from the local frame to the world.
    #[inline]
    #[must_use]
    pub fn translation(&self) -> Vec3 {
        self.translation
    }

    /// A world point in the shape's frame.
    #[inline]
    #[must_use]
    pub fn to_local(&self, p: Vec3) -> Vec3 {
        self.inverse * (p - self.translation)
    }

    /// A world direction in the shape's frame (the inverse rotation applied, as the ray
    /// queries do).
    #[inline]
    pub(crate) fn to_local_dir(&self, v: Vec3) -> Vec3 {
        self.inverse * v
    }

    /// The end-point rule in the world (see the [ray semantics](super#ray-semantics-solid-shapes)),
    /// once the inner shape found no hit for the local segment `o + t d`: the particle ends at
    /// the *world* end point `origin + dir * max_toi`, whose rounding (half an ulp of the
    /// world coordinates) the local segment, in small local coordinates, does not share. So
    /// the world end point is brought into the frame and the inner shape tests the short
    /// segment from the local end point to it (a crossing, or its own end-point rule); any
    /// hit there is a hit at `max_toi`. Costs one short inner cast, only for segments that
    /// reach the padded bounds and miss.
    fn end_hit(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        o: Vec3,
        d: Vec3,
        radius: f32,
    ) -> Option<RayHit> {
        if !max_toi.is_finite() {
            return None;
        }
        let from = o + d * max_toi;
        let gap = self.to_local(origin + dir * max_toi) - from;
        if gap == Vec3::ZERO || !gap.is_finite() {
            return None;
        }
        let h = self.shape.cast_local_sphere(from, gap, 1.0, radius)?;
        Some(RayHit {
            toi: max_toi,
            normal: h.normal,
        })
    }

    /// The world box that contains the shape's (rotated) local box.
    fn world_aabb(&self) -> Aabb {
        let b = self.shape.local_aabb();
        if !b.is_finite() {
            return Aabb::EVERYTHING;
        }
        let c = self.rotation * b.center() + self.translation;
        rotated_box(c, b.half_extents(), self.rotation)
    }
}

/// The axis-aligned box holding a box of half-extents `h` centred at `c` and turned by
/// `rotation`.
fn rotated_box(c: Vec3, h: Vec3, rotation: Quat) -> Aabb {
    let m = glam::Mat3::from_quat(rotation);
    let e = m.x_axis.abs() * h.x + m.y_axis.abs() * h.y + m.z_axis.abs() * h.z;
    Aabb::new(c - e, c + e)
}

impl Obb {
    /// An oriented box of `half_extents` centred at `center`, rotated by `rotation`.
    ///
    /// ```
    /// use pentagrid::shape::Obb;
    /// use glam::{Quat, Vec3};
    /// let b = Obb::oriented(Vec3::ZERO, Vec3::ONE, Quat::from_rotation_y(0.5)).unwrap();
    /// assert_eq!(b.translation(), Vec3::ZERO);
    /// ```
    pub fn oriented(center: Vec3, half_extents: Vec3, rotation: Quat) -> Result<Obb, ShapeError> {
        Transformed::new(Cuboid::new(Vec3::ZERO, half_extents)?, rotation, center)
    }
}

impl<S: Shape> Shape for Transformed<S> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        if max_toi.is_finite() && segment_misses_box(origin, dir * max_toi, &self.reject) {
            return None;
        }
        let o = self.to_local(origin);
        let d = self.inverse * dir;
        self.shape
            .cast_local_ray(o, d, max_toi)
            .or_else(|| self.end_hit(origin, dir, max_toi, o, d, 0.0))
            .map(|h| RayHit {
                toi: h.toi,
                normal: self.rotation * h.normal,
            })
    }

    /// The centre and direction brought into the shape's frame, where the inner shape's sphere
    /// cast answers (a rigid motion keeps distances, so the grown solid moves with the shape);
    /// the normal is rotated back. The world box that rejects segments grows by `radius`. A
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
        if r == 0.0 || !(max_toi >= 0.0) {
            return self.cast_local_ray(origin, dir, max_toi);
        }
        if max_toi.is_finite() && self.bounds.is_finite() {
            let b = &self.bounds;
            let reach = pad_box(b.min - Vec3::splat(r), b.max + Vec3::splat(r));
            if segment_misses_box(origin, dir * max_toi, &reach) {
                return None;
            }
        }
        let o = self.to_local(origin);
        let d = self.inverse * dir;
        self.shape
            .cast_local_sphere(o, d, max_toi, r)
            .or_else(|| self.end_hit(origin, dir, max_toi, o, d, r))
            .map(|h| RayHit {
                toi: h.toi,
                normal: self.rotation * h.normal,
            })
    }

    /// Whether the inner shape's sphere cast is exact.
    #[inline]
    fn supports_radius(&self) -> bool {
        self.shape.supports_radius()
    }

    /// The exact tests' own first rejection: the segment's box is disjoint from the world box
    /// that rejects segments (grown by the radius, as the sphere cast's).
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let r = cast_radius(radius);
        if r == 0.0 {
            segment_misses_box(origin, d, &self.reject)
        } else if self.bounds.is_finite() {
            let b = &self.bounds;
            segment_misses_box(
                origin,
                d,
                &pad_box(b.min - Vec3::splat(r), b.max + Vec3::splat(r)),
            )
        } else {
            false
        }
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(16)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        self.bounds
    }

    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        self.bounds.distance_to_aabb(region)
    }

    /// The inner shape's plane against the local box that holds the region, carried to the
    /// world (a face plane for an oriented box), or the world boxes' plane when that one is
    /// further from the region.
    fn separating_plane(&self, region: &Aabb) -> Option<super::Plane> {
        let world = super::Plane::between_boxes(&self.bounds, region);
        let local = if region.is_finite() {
            let c = self.to_local(region.center());
            let boxed = rotated_box(c, region.half_extents(), self.inverse);
            self.shape.separating_plane(&boxed).and_then(|p| {
                let normal = (self.rotation * p.normal).try_normalize()?;
                let offset = p.offset + normal.dot(self.translation);
                offset
                    .is_finite()
                    .then_some(super::Plane { normal, offset })
            })
        } else {
            None
        };
        // Keep the plane the region's nearest corner is furthest in front of.
        let gap = |p: &super::Plane| {
            let corner = Vec3::select(p.normal.cmpge(Vec3::ZERO), region.min, region.max);
            p.normal.dot(corner) - p.offset
        };
        match (world, local) {
            (Some(w), Some(l)) => Some(if gap(&l) >= gap(&w) { l } else { w }),
            (w, l) => l.or(w),
        }
    }

    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        let local = Cone {
            apex: self.to_local(cone.apex),
            axis: self.inverse * cone.axis,
            ..*cone
        };
        self.shape.cone_distance_bound(&local)
    }
}
