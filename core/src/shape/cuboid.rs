//! Solid axis-aligned box.

use super::{finite3, segment_misses_box, RayHit, Shape};
use crate::aabb::Aabb;
use crate::ShapeError;
use glam::Vec3;

/// A solid axis-aligned box of `half_extents` around `center`. Rotate it with
/// [`Transformed`](super::Transformed) (see [`Obb`](super::Obb)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cuboid {
    center: Vec3,
    half: Vec3,
    /// `center - half` and `center + half`: the box the containment tests use.
    bounds: Aabb,
}

impl Cuboid {
    /// A box from its centre and strictly positive half-extents.
    ///
    /// ```
    /// use pentagrid::shape::Cuboid;
    /// use glam::Vec3;
    /// assert!(Cuboid::new(Vec3::ZERO, Vec3::ONE).is_ok());
    /// assert!(Cuboid::new(Vec3::ZERO, Vec3::new(1.0, 0.0, 1.0)).is_err());
    /// ```
    pub fn new(center: Vec3, half_extents: Vec3) -> Result<Cuboid, ShapeError> {
        let center = finite3(center)?;
        let half = finite3(half_extents)?;
        if !half.cmpgt(Vec3::ZERO).all() {
            return Err(ShapeError::NonPositiveSize);
        }
        let bounds = Aabb::new(center - half, center + half);
        if !bounds.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        Ok(Cuboid {
            center,
            half,
            bounds,
        })
    }

    /// A box from its two corners; `min < max` on every axis.
    ///
    /// ```
    /// use pentagrid::{shape::Cuboid, ShapeError};
    /// use glam::Vec3;
    /// assert_eq!(Cuboid::from_corners(Vec3::ONE, Vec3::ZERO), Err(ShapeError::InvertedBox));
    /// ```
    pub fn from_corners(min: Vec3, max: Vec3) -> Result<Cuboid, ShapeError> {
        let min = finite3(min)?;
        let max = finite3(max)?;
        if !min.cmplt(max).all() {
            return Err(ShapeError::InvertedBox);
        }
        Cuboid::new((min + max) * 0.5, (max - min) * 0.5)
    }

    /// The centre.
    #[inline]
    #[must_use]
    pub fn center(&self) -> Vec3 {
        self.center
    }

    /// Half of the size on each axis.
    #[inline]
    #[must_use]
    pub fn half_extents(&self) -> Vec3 {
        self.half
    }
}

impl Shape for Cuboid {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        // Containment is decided on the world corners (`bounds`), the slabs on the centred
        // frame; the end-point rule below makes the two agree where it matters.
        let b = &self.bounds;
        if max_toi.is_finite() && segment_misses_box(origin, dir * max_toi, b) {
            return None; // the common case, inline
        }
        let o = origin - self.center;
        if b.contains(origin) {
            // Inside or on the boundary: outward normal of the nearest face.
            let (axis, _) = min_axis(self.half - o.abs());
            let mut normal = Vec3::ZERO;
            normal[axis] = if o[axis] < 0.0 { -1.0 } else { 1.0 };
            return Some(RayHit { toi: 0.0, normal });
        }
        if max_toi.is_finite() {
            // A segment whose end point (as a particle computes it) is inside must hit.
            let end = origin + dir * max_toi;
            if b.contains(end) {
                if let Some(hit) = self.slabs(o, dir, max_toi) {
                    return Some(hit);
                }
                let e = end - self.center;
                let (axis, _) = min_axis(self.half - e.abs());
                let mut normal = Vec3::ZERO;
                normal[axis] = if e[axis] < 0.0 { -1.0 } else { 1.0 };
                return Some(RayHit {
                    toi: max_toi,
                    normal,
                });
            }
        }
        self.slabs(o, dir, max_toi)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        self.bounds
    }

    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        self.bounds.distance_to_aabb(region)
    }
}

impl Cuboid {
    /// Slab test for an origin `o` (relative to the centre) outside the box.
    #[inline]
    fn slabs(&self, o: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        let h = self.half;
        let mut t_enter = 0.0_f32;
        let mut t_exit = max_toi;
        let mut enter_axis = usize::MAX;
        for i in 0..3 {
            let (oi, di, hi) = (o[i], dir[i], h[i]);
            if di == 0.0 {
                if oi.abs() > hi {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / di;
            let (near, far) = if di > 0.0 {
                ((-hi - oi) * inv, (hi - oi) * inv)
            } else {
                ((hi - oi) * inv, (-hi - oi) * inv)
            };
            if near > t_enter {
                t_enter = near;
                enter_axis = i;
            }
            if far < t_exit {
                t_exit = far;
            }
            if !(t_enter <= t_exit) {
                return None;
            }
        }
        if enter_axis == usize::MAX {
            return None; // outside, but no slab boundary crossed ahead (NaN input)
        }
        if t_enter > max_toi {
            return None;
        }
        let mut normal = Vec3::ZERO;
        normal[enter_axis] = if dir[enter_axis] > 0.0 { -1.0 } else { 1.0 };
        Some(RayHit {
            toi: t_enter,
            normal,
        })
    }
}

/// Index and value of the smallest component (ties to the lowest index).
#[inline]
fn min_axis(v: Vec3) -> (usize, f32) {
    let mut axis = 0;
    if v.y < v[axis] {
        axis = 1;
    }
    if v.z < v[axis] {
        axis = 2;
    }
    (axis, v[axis])
}
