//! Small geometric helpers shared by the shapes (crate-private).
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::RayHit;
use glam::Vec3;

/// `dir` scaled so that its largest component has magnitude 1, and the scale `m`
/// (`dir = u * m`). Times in units of `u` are divided by `m` to get times in units of `dir`.
/// `None` for a zero, denormal-only or non-finite direction.
#[inline]
pub(crate) fn unit_scale(dir: Vec3) -> Option<(Vec3, f32)> {
    let m = dir.abs().max_element();
    if m > 0.0 && m.is_finite() {
        Some((dir / m, m))
    } else {
        None
    }
}

/// A hit at `toi`, checked: `toi` within `[0, max_toi]` and finite, a finite unit normal
/// (`fallback` when `normal` cannot be normalised).
#[inline]
pub(crate) fn checked_hit(toi: f32, normal: Vec3, fallback: Vec3, max_toi: f32) -> Option<RayHit> {
    if !(toi >= 0.0 && toi <= max_toi && toi.is_finite()) {
        return None;
    }
    let normal = normal
        .try_normalize()
        .or_else(|| fallback.try_normalize())
        .unwrap_or(Vec3::Y);
    Some(RayHit { toi, normal })
}

/// Parameter `s ∈ [0, 1]` of the point of the segment `a + s ab` closest to `p`, and that
/// point.
#[inline]
pub(crate) fn closest_on_segment(a: Vec3, ab: Vec3, p: Vec3) -> (f32, Vec3) {
    let l2 = ab.length_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = if s.is_nan() { 0.0 } else { s };
    (s, a + ab * s)
}

/// Both roots of `|w + t u|² = r2` in `t` (in units of `u`), ascending, or `None` when the
/// line misses the ball (or `u = 0`): [`ball_roots_near`], whose discriminant does not cancel
/// when the origin is far from a small ball (`|w|² - r2` loses `r2` once `|w|` is large: a
/// ray from 116,000 units away then "touched" a ball 14 units off its line).
#[inline]
pub(crate) fn ball_roots(w: Vec3, u: Vec3, r2: f32) -> Option<(f32, f32)> {
    ball_roots_near(w, u, r2)
}

/// The `t` interval (units of `u`) where the line `o + t u` lies in the slab
/// `lo <= x·axis <= hi`, given `oa = o · axis` and `ua = u · axis`; `None` if it never does.
#[inline]
pub(crate) fn slab_interval(oa: f32, ua: f32, lo: f32, hi: f32) -> Option<(f32, f32)> {
    if ua == 0.0 {
        return if oa >= lo && oa <= hi {
            Some((f32::NEG_INFINITY, f32::INFINITY))
        } else {
            None
        };
    }
    let t0 = (lo - oa) / ua;
    let t1 = (hi - oa) / ua;
    let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
    if t0 <= t1 {
        Some((t0, t1))
    } else {
        None // NaN
    }
}

/// A sound lower bound on the distance from `region` to a solid, from the distance `d` of the
/// region's centre to the solid: `d - |half diagonal|`, never negative, 0 for NaN.
#[inline]
pub(crate) fn center_bound(d: f32, region: &crate::aabb::Aabb) -> f32 {
    let b = d - region.half_extents().length();
    if b > 0.0 {
        b
    } else {
        0.0
    }
}

/// The box grown by a few ulps of its largest coordinate, so that rounding in a caller's
/// arithmetic cannot leave a point of the solid outside.
#[inline]
pub(crate) fn pad_box(min: Vec3, max: Vec3) -> crate::aabb::Aabb {
    let m = min.abs().max(max.abs()).max_element();
    let pad = m * 4.0e-7 + f32::MIN_POSITIVE;
    crate::aabb::Aabb::new(min - Vec3::splat(pad), max + Vec3::splat(pad))
}

/// The radius a sphere cast uses: `radius` when it is above zero (`+inf` included), else 0. A
/// negative or NaN radius is a point.
#[inline(always)]
pub(crate) fn cast_radius(radius: f32) -> f32 {
    if radius > 0.0 {
        radius
    } else {
        0.0
    }
}

/// `v` normalised after scaling it to a unit largest component (so that tiny and huge vectors
/// normalise too), or `fallback` for a zero or non-finite `v`.
#[inline]
pub(crate) fn unit_or(v: Vec3, fallback: Vec3) -> Vec3 {
    let m = v.abs().max_element();
    if m > 0.0 && m.is_finite() {
        (v / m).try_normalize().unwrap_or(fallback)
    } else {
        fallback
    }
}

/// Both roots of `|w + t v|² = r2` in `t`, ascending, or `None` when the line misses the ball
/// (or `v = 0`). The discriminant is taken from the line's distance to the centre,
/// `a (r2 - |w - v (w·v)/a|²)`, rather than `b² - a c`, which cancels when the line passes
/// close to the centre of a small ball (a small radius).
#[inline]
pub(crate) fn ball_roots_near(w: Vec3, v: Vec3, r2: f32) -> Option<(f32, f32)> {
    let a = v.length_squared();
    if !(a > 0.0) {
        return None;
    }
    let b = w.dot(v);
    let perp = w - v * (b / a);
    let disc = a * (r2 - perp.length_squared());
    if !(disc >= 0.0) {
        return None;
    }
    let c = w.length_squared() - r2;
    let q = -(b + libm::copysignf(libm::sqrtf(disc), b));
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (r0, r1) = (q / a, c / q);
    if r0 <= r1 {
        Some((r0, r1))
    } else {
        Some((r1, r0))
    }
}
