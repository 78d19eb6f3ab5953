//! Solid axis-aligned box.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::geom::{ball_roots_near, cast_radius, checked_hit, pad_box, unit_or, unit_scale};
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
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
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

    /// The ray query against the rounded box: every point within `radius` of the box (the box
    /// grown along each axis alone, the twelve edge cylinders and the eight corner balls).
    /// Exact: the squared distance from the ray to the box is a convex piecewise quadratic in
    /// `t`, whose pieces end where the ray crosses the six face planes; the entry is the
    /// smaller root of the piece where it first falls to `radius²`. Cost: six divisions, the
    /// sort of at most six numbers, and one quadratic (a square root) per piece up to the
    /// entry, at most seven.
    ///
    /// Containment and distances are taken on the world corners, as the ray cast's; a segment
    /// whose end point lies within `radius` of the box hits. A negative or NaN `radius` is 0.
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
        let b = &self.bounds;
        // The rejection box grows by the radius, padded against rounding.
        let reach = pad_box(b.min - Vec3::splat(r), b.max + Vec3::splat(r));
        if max_toi.is_finite() && segment_misses_box(origin, dir * max_toi, &reach) {
            return None;
        }
        let r2 = r * r;
        if b.contains(origin) {
            // Inside the box itself: the outward normal of the nearest face, as the ray cast.
            return self.cast_local_ray(origin, dir, 0.0);
        }
        let off = origin - origin.clamp(b.min, b.max);
        if off.length_squared() <= r2 {
            // Starts touching or overlapping: from the box's closest point to the centre.
            return Some(RayHit {
                toi: 0.0,
                normal: unit_or(off, Vec3::Y),
            });
        }
        let hit = self.rounded_entry(origin, dir, max_toi, r2);
        if hit.is_some() || !max_toi.is_finite() || !(max_toi >= 0.0) {
            return hit;
        }
        // A segment whose end point (as a particle computes it) is within reach must hit.
        let end = origin + dir * max_toi;
        let off = end - end.clamp(b.min, b.max);
        if off.length_squared() <= r2 {
            return checked_hit(max_toi, unit_or(off, -dir), -dir, max_toi);
        }
        None
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The exact tests' own first rejection: the segment's box is disjoint from the box
    /// (grown by the radius and padded, as the sphere cast's).
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let r = cast_radius(radius);
        let b = &self.bounds;
        if r == 0.0 {
            segment_misses_box(origin, d, b)
        } else {
            segment_misses_box(
                origin,
                d,
                &pad_box(b.min - Vec3::splat(r), b.max + Vec3::splat(r)),
            )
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
}

/// Where the line `o + t u` is on one axis of a box `[lo, hi]`: inside for `enter <= t <=
/// exit`, on side `before` (`-1` below, `+1` above) for `t < enter` and on the opposite side
/// for `t > exit`. An axis the line does not move along is inside for all `t` or on one side
/// for all `t` (`enter = exit = +inf`).
#[derive(Clone, Copy)]
struct AxisPass {
    enter: f32,
    exit: f32,
    before: f32,
}

impl AxisPass {
    #[inline]
    fn new(o: f32, u: f32, lo: f32, hi: f32) -> AxisPass {
        if u == 0.0 {
            let before = if o < lo {
                -1.0
            } else if o > hi {
                1.0
            } else {
                return AxisPass {
                    enter: f32::NEG_INFINITY,
                    exit: f32::INFINITY,
                    before: 0.0,
                };
            };
            return AxisPass {
                enter: f32::INFINITY,
                exit: f32::INFINITY,
                before,
            };
        }
        let (t_lo, t_hi) = ((lo - o) / u, (hi - o) / u);
        if u > 0.0 {
            AxisPass {
                enter: t_lo,
                exit: t_hi,
                before: -1.0,
            }
        } else {
            AxisPass {
                enter: t_hi,
                exit: t_lo,
                before: 1.0,
            }
        }
    }

    /// The side the line is on for `t` in `(lo, hi)`, an interval between consecutive crossings:
    /// `-1`, `+1`, or 0 inside the slab.
    #[inline]
    fn side(&self, lo: f32, hi: f32) -> f32 {
        if hi <= self.enter {
            self.before
        } else if lo >= self.exit {
            -self.before
        } else {
            0.0
        }
    }
}

impl Cuboid {
    /// Squared distance from `p` to the box.
    #[inline]
    fn distance_squared(&self, p: Vec3) -> f32 {
        (p - p.clamp(self.bounds.min, self.bounds.max)).length_squared()
    }

    /// First `t` where `origin + t dir`, `t ∈ [0, max_toi]`, comes within `sqrt(r2)` of the box,
    /// for an origin farther than that; the normal points from the box to that point.
    fn rounded_entry(&self, origin: Vec3, dir: Vec3, max_toi: f32, r2: f32) -> Option<RayHit> {
        let (u, m) = unit_scale(dir)?;
        let (lo_b, hi_b) = (self.bounds.min, self.bounds.max);
        let t_end = if max_toi >= 0.0 {
            max_toi * m
        } else {
            return None;
        };
        let axes = [
            AxisPass::new(origin.x, u.x, lo_b.x, hi_b.x),
            AxisPass::new(origin.y, u.y, lo_b.y, hi_b.y),
            AxisPass::new(origin.z, u.z, lo_b.z, hi_b.z),
        ];
        // The crossings strictly inside (0, t_end), ascending (insertion sort; NaN never
        // enters: `t > 0.0` is false for it).
        let mut cuts = [0.0_f32; 6];
        let mut n = 0;
        for a in &axes {
            for t in [a.enter, a.exit] {
                if t > 0.0 && t < t_end {
                    let mut k = n;
                    while k > 0 && cuts[k - 1] > t {
                        cuts[k] = cuts[k - 1];
                        k -= 1;
                    }
                    cuts[k] = t;
                    n += 1;
                }
            }
        }
        // On each piece the squared distance is one quadratic, `|w + t v|²` over the axes
        // outside their slab; it is convex in t and above r2 at t = 0, so the entry lies in the
        // first piece whose quadratic comes within reach inside the piece.
        let mut lo = 0.0_f32;
        // The previous piece's offset, for an entry rounding puts at a piece's start.
        let mut prev = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
        let ends = cuts[..n].iter().map(|&c| (c, false));
        for (hi, last) in ends.chain(core::iter::once((t_end, true))) {
            let mut w = Vec3::ZERO;
            let mut v = Vec3::ZERO;
            let mut sides = Vec3::ZERO;
            for (i, a) in axes.iter().enumerate() {
                let side = a.side(lo, hi);
                sides[i] = side;
                if side > 0.0 {
                    w[i] = origin[i] - hi_b[i];
                    v[i] = u[i];
                } else if side < 0.0 {
                    w[i] = lo_b[i] - origin[i];
                    v[i] = -u[i];
                }
            }
            let t = match ball_roots_near(w, v, r2) {
                // Rounding may put the root a hair before its piece.
                Some((t0, t1)) if t0 <= hi && t1 >= lo => Some(t0.max(lo)),
                // The distance function within reach at an end of the piece where the roots
                // say otherwise (rounding): enter at the first such end.
                _ if lo > 0.0 && self.distance_squared(origin + u * lo) <= r2 => Some(lo),
                _ if !last && self.distance_squared(origin + u * hi) <= r2 => Some(hi),
                _ => None,
            };
            if let Some(t) = t {
                // The offset is `w + t v` on the active axes, pointing out on its side; at a
                // piece's start it may be all but zero (a tiny radius, an entry rounded past
                // the previous piece's end), and the previous piece's offset is the one.
                let here = (w + v * t) * sides;
                let offset = if t == lo && here.length_squared() * 4.0 < r2 {
                    (prev.0 + prev.1 * t) * prev.2
                } else {
                    here
                };
                let normal = unit_or(offset, unit_or(here, -u));
                return checked_hit((t / m).min(max_toi), normal, -dir, max_toi);
            }
            prev = (w, v, sides);
            lo = hi;
        }
        None
    }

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
        if !(t_enter <= max_toi) || !t_enter.is_finite() {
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
