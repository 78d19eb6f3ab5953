//! Cones that enclose every motion starting in a 5-D cell.
//!
//! A 5-D cell is a box `B` of positions times a set `D` of unit directions. If `D` lies within
//! angle `α` of an axis `a`, the circular cone `K = { x : angle(x - q, a) <= α }` with apex
//! `q` is convex, and `K + t u ⊂ K` for every `u ∈ D`, `t >= 0`. So once `B ⊂ K`, every
//! segment `p + t u` with `p ∈ B`, `u ∈ D` stays in `K`: any collision of a particle of the
//! cell happens inside `K`.
//!
//! # The apex push-back (the paper's Figure 2), exactly
//! The apex is `q = c - s a` with `c` the box centre. `B ⊂ K` holds iff the eight corners are
//! in `K` (convexity). A corner at offset `o` from `c` has axial part `h = o · a` and radial
//! part `r = |o - h a|`, and it is inside iff `(s + h) tan α >= r`. So the smallest push-back
//! is `s = max over corners (r / tan α - h)`, computed here with a small relative margin.
//!
//! # Narrow cells
//! `s` grows like `1 / tan α`: a cell of directions 0.01° wide would put the apex ~5,700 cell
//! sizes away and make every distance bound a small difference of large numbers. The
//! half-angle is therefore raised to at least [`MIN_HALF_ANGLE`] (1°): a wider cone still
//! contains every direction of the cell, so this is always sound, and it keeps `s` within 58
//! times the box's half-diagonal. Cones with `α >= 90°` are not convex; the pipeline then
//! falls back to the position bound alone (see [`Cone::is_wide`]).

use crate::aabb::Aabb;
use crate::direction::Conversion;
use core::f32::consts::{FRAC_PI_2, PI};
use glam::Vec3;

/// The smallest half-angle a cell cone is given, in radians (1°). See the module docs.
pub const MIN_HALF_ANGLE: f32 = 0.017_453_292;

/// Extra angle, in radians, added to angular tests to absorb rounding.
pub const ANGLE_SLACK: f32 = 1.0e-5;

/// A circular cone: apex, unit axis and half-angle (radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cone {
    /// The apex.
    pub apex: Vec3,
    /// Unit axis.
    pub axis: Vec3,
    /// Half-angle in radians, in `(0, π]`.
    pub half_angle: f32,
}

impl Cone {
    /// The cone around `axis` (unit) with half-angle `half_angle` whose apex is pushed back
    /// just far enough that `region` lies inside it. `half_angle` is raised to
    /// [`MIN_HALF_ANGLE`]. For a wide cone (`half_angle >= π/2`) the apex is the box centre.
    #[must_use]
    pub fn enclosing(region: &Aabb, axis: Vec3, half_angle: f32) -> Cone {
        let alpha = half_angle.clamp(MIN_HALF_ANGLE, PI);
        let c = region.center();
        if alpha >= FRAC_PI_2 {
            return Cone {
                apex: c,
                axis,
                half_angle: alpha,
            };
        }
        let (sin, cos) = Conversion::Precise.sin_cos(alpha);
        let cot = cos / sin;
        let mut s = 0.0_f32;
        for i in 0..8 {
            let o = region.corner(i) - c;
            let h = o.dot(axis);
            let r = (o - axis * h).length();
            s = s.max(r * cot - h);
        }
        // Relative margin against rounding in the corner terms and the apex position.
        let s = s * (1.0 + 1.0e-5) + region.half_extents().length() * 1.0e-5;
        Cone {
            apex: c - axis * s,
            axis,
            half_angle: alpha,
        }
    }

    /// Whether the cone is at least a half-space wide (not convex: no useful bound).
    #[inline]
    #[must_use]
    pub fn is_wide(&self) -> bool {
        self.half_angle >= FRAC_PI_2
    }

    /// Whether `p` lies in the closed cone (with [`ANGLE_SLACK`]).
    #[must_use]
    pub fn contains(&self, p: Vec3) -> bool {
        let w = p - self.apex;
        if w == Vec3::ZERO {
            return true;
        }
        w.angle_between(self.axis) <= self.half_angle + ANGLE_SLACK
    }

    /// The largest distance from the apex to a point of `region`.
    #[must_use]
    pub fn far_distance(&self, region: &Aabb) -> f32 {
        let mut d = 0.0_f32;
        for i in 0..8 {
            d = d.max(region.corner(i).distance(self.apex));
        }
        d
    }

    /// A lower bound on the distance from the apex to the part of the ball
    /// (`center`, `radius`) inside the cone, or `None` if the cone misses the ball.
    #[must_use]
    pub fn sphere_distance_bound(&self, center: Vec3, radius: f32) -> Option<f32> {
        let w = center - self.apex;
        let dist = w.length();
        if !(dist > radius) {
            return Some(0.0);
        }
        if self.is_wide() {
            return Some(dist - radius);
        }
        let gamma = w.angle_between(self.axis);
        let beta = libm_asin(radius / dist);
        if gamma > self.half_angle + beta + ANGLE_SLACK {
            return None;
        }
        Some(dist - radius)
    }

    /// Sampling direction `j` of `count` (deterministic): ray 0 is the axis, the others follow
    /// a golden-angle spiral over the cap, ending on the rim, so that the rim is always
    /// represented. The pattern depends only on `j`, `count` and the cone.
    #[must_use]
    pub fn sample_direction(&self, j: u32, count: u32) -> Vec3 {
        if count <= 1 || j == 0 {
            return self.axis;
        }
        let (b1, b2) = self.axis.any_orthonormal_pair();
        let alpha = self.half_angle.min(PI);
        let f = j as f32 / (count - 1) as f32; // (0, 1]
                                               // Equal-area spacing in cos(angle) from the axis to the rim.
        let (_, cos_a) = Conversion::Precise.sin_cos(alpha);
        let cos_t = 1.0 - (1.0 - cos_a) * f;
        let sin_t = libm::sqrtf((1.0 - cos_t * cos_t).max(0.0));
        const GOLDEN: f32 = 2.399_963_2; // π (3 - √5)
        let (sp, cp) = Conversion::Precise.sin_cos(GOLDEN * j as f32);
        (self.axis * cos_t + (b1 * cp + b2 * sp) * sin_t).normalize_or(self.axis)
    }
}

/// `asin` via `atan2`, for `x ∈ [0, 1]`.
#[inline]
fn libm_asin(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    Conversion::Precise.atan2(x, libm::sqrtf((1.0 - x * x).max(0.0)))
}
