//! Axis-aligned bounding boxes: the bounding volume every shape reports, and the region a
//! position cell covers.

use glam::Vec3;

/// An axis-aligned box `[min, max]` in world units. It may be unbounded (infinite components)
/// when it bounds an unbounded shape such as a half-space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box that contains everything.
    pub const EVERYTHING: Aabb = Aabb {
        min: Vec3::splat(f32::NEG_INFINITY),
        max: Vec3::splat(f32::INFINITY),
    };

    /// A box from two corners (not validated: see [`crate::shape::Cuboid`] for a checked shape).
    #[inline]
    #[must_use]
    pub const fn new(min: Vec3, max: Vec3) -> Aabb {
        Aabb { min, max }
    }

    /// Centre of a bounded box.
    #[inline]
    #[must_use]
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Half of the size on each axis.
    #[inline]
    #[must_use]
    pub fn half_extents(&self) -> Vec3 {
        (self.max - self.min) * 0.5
    }

    /// Whether every component of both corners is finite.
    #[inline]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }

    /// The box grown by `margin` on every side.
    #[inline]
    #[must_use]
    pub fn padded(&self, margin: f32) -> Aabb {
        Aabb {
            min: self.min - Vec3::splat(margin),
            max: self.max + Vec3::splat(margin),
        }
    }

    /// Corner `i` (bit 0 picks x, bit 1 y, bit 2 z from `max`).
    #[inline]
    #[must_use]
    pub fn corner(&self, i: usize) -> Vec3 {
        Vec3::new(
            if i & 1 == 0 { self.min.x } else { self.max.x },
            if i & 2 == 0 { self.min.y } else { self.max.y },
            if i & 4 == 0 { self.min.z } else { self.max.z },
        )
    }

    /// Euclidean distance between the two boxes (0 when they overlap). Exact up to rounding;
    /// infinite boxes are handled (the gap on an unbounded axis is 0).
    #[inline]
    #[must_use]
    pub fn distance_to_aabb(&self, other: &Aabb) -> f32 {
        let gap = (other.min - self.max)
            .max(self.min - other.max)
            .max(Vec3::ZERO);
        let gap = Vec3::select(gap.cmpeq(gap), gap, Vec3::ZERO); // NaN from inf - inf -> 0
        gap.length()
    }

    /// Euclidean distance from `p` to the box (0 inside).
    #[inline]
    #[must_use]
    pub fn distance_to_point(&self, p: Vec3) -> f32 {
        let gap = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        gap.length()
    }

    /// Whether `p` lies in the closed box.
    #[inline]
    #[must_use]
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }
}
