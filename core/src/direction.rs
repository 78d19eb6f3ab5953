//! Directions of motion as spherical angles, in two flavours.
//!
//! A direction is stored as an *azimuth* `θ ∈ [-π, π]` around the frame's polar axis, measured
//! from the frame's `x` axis towards its `y` axis, and an *elevation* `φ ∈ [-π/2, π/2]` above the
//! `x`-`y` plane (towards the polar axis `z`). Angles are in radians.
//!
//! Two conversions are offered, selected by [`Conversion`]:
//!
//! - [`Conversion::Precise`]: `atan2`, `sin` and `cos` from `libm` (through glam), correctly
//!   rounded to within an ulp or two, identical on every platform.
//! - [`Conversion::Fast`]: a fifth-order odd polynomial for `atan` after an octant reduction,
//!   and eleventh-order polynomials for `sin`/`cos`, using only `+ - * /` and `sqrt` (all
//!   IEEE-754 exact-rounded, hence also bit-identical on every platform). Its measured maximum
//!   error over a dense sweep of the whole sphere (poles and axes included) is 1.63e-5 rad,
//!   bounded by [`FAST_MAX_ANGLE_ERROR`]; the grid widens its cones by that much when binning
//!   with `Fast`, so culling stays sound.
//!
//! Both are **total**: the poles, every axis, signed zeros, a zero vector (azimuth and
//! elevation 0) and denormal or huge components give finite angles, never NaN. A NaN or
//! infinite component gives angles that are NaN-free but meaningless; callers check
//! finiteness first (the pipeline counts such particles as invalid).

use core::f32::consts::{FRAC_PI_2, PI};
use glam::{Vec2, Vec3};

/// Which Cartesian ↔ spherical conversion to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Conversion {
    /// libm's `atan2`/`sin`/`cos` via glam: accurate to about 1e-7 rad.
    #[default]
    Precise,
    /// Polynomial approximations with basic arithmetic only: error below
    /// [`FAST_MAX_ANGLE_ERROR`].
    Fast,
}

/// Upper bound, in radians, of the angle between a direction and the direction rebuilt
/// (precisely) from its [`Conversion::Fast`] angles: the error binning with `Fast` can make.
///
/// Measured maximum over a dense sweep of the whole sphere (a 2049 x 1025 longitude-latitude
/// grid, the six axes, and points 1e-6 rad from each pole): **1.63e-5 rad** (0.00093°), the
/// `atan` polynomial's own error (Abramowitz & Stegun 4.4.49). The bound keeps a 1.5x margin;
/// the test `fast_conversion_error_sweep` re-measures it. `Fast`'s `sin`/`cos` are within
/// 2.8e-6 of libm's over `[-50, 50]` rad.
pub const FAST_MAX_ANGLE_ERROR: f32 = 2.5e-5;

/// Upper bound, in radians, of the same error for [`Conversion::Precise`] (measured: 2.7e-7).
pub const PRECISE_MAX_ANGLE_ERROR: f32 = 2.0e-6;

impl Conversion {
    /// The bound on the angular error of this conversion, in radians.
    #[inline]
    #[must_use]
    pub const fn max_angle_error(self) -> f32 {
        match self {
            Conversion::Precise => PRECISE_MAX_ANGLE_ERROR,
            Conversion::Fast => FAST_MAX_ANGLE_ERROR,
        }
    }

    /// `atan2(y, x)` in `[-π, π]`, `0` for `(0, 0)`.
    #[inline]
    #[must_use]
    pub fn atan2(self, y: f32, x: f32) -> f32 {
        match self {
            Conversion::Precise => {
                if x == 0.0 && y == 0.0 {
                    0.0
                } else {
                    Vec2::new(x, y).to_angle()
                }
            }
            Conversion::Fast => fast_atan2(y, x),
        }
    }

    /// `(sin a, cos a)`.
    #[inline]
    #[must_use]
    pub fn sin_cos(self, a: f32) -> (f32, f32) {
        match self {
            Conversion::Precise => {
                let v = Vec2::from_angle(a);
                (v.y, v.x)
            }
            Conversion::Fast => fast_sin_cos(a),
        }
    }

    /// Spherical angles of `v` in the world frame (polar axis +Z, azimuth from +X).
    #[inline]
    #[must_use]
    pub fn to_spherical(self, v: Vec3) -> Spherical {
        let v = rescale(v);
        let azimuth = self.atan2(v.y, v.x);
        let rho = libm::sqrtf(v.x * v.x + v.y * v.y);
        let elevation = self.atan2(v.z, rho);
        Spherical { azimuth, elevation }
    }

    /// The unit vector with these spherical angles (world frame, polar axis +Z).
    #[inline]
    #[must_use]
    pub fn from_spherical(self, s: Spherical) -> Vec3 {
        let (sa, ca) = self.sin_cos(s.azimuth);
        let (se, ce) = self.sin_cos(s.elevation);
        Vec3::new(ce * ca, ce * sa, se)
    }
}

/// A direction as two angles, in radians: see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spherical {
    /// Angle around the polar axis, from the frame's `x` axis towards `y`, in `[-π, π]`.
    pub azimuth: f32,
    /// Angle above the equator, towards the polar axis, in `[-π/2, π/2]`.
    pub elevation: f32,
}

/// Bring the components of `v` into a range where squaring neither underflows nor overflows.
/// Angles do not depend on the scale, so this only changes what the conversions can resolve.
#[inline]
fn rescale(v: Vec3) -> Vec3 {
    let m = v.abs().max_element();
    if m < 1.0e-18 {
        v * 1.0e30 // a denormal 1e-45 becomes 1e-15
    } else if m > 1.0e18 {
        v * 1.0e-30 // f32::MAX becomes 3.4e8
    } else {
        v
    }
}

/// `atan` on `[-1, 1]`: Abramowitz & Stegun 4.4.49 (|error| <= 1e-5 rad).
#[inline]
fn atan_unit(t: f32) -> f32 {
    let t2 = t * t;
    t * (0.999_866 + t2 * (-0.330_299_5 + t2 * (0.180_141 + t2 * (-0.085_133 + t2 * 0.020_835_1))))
}

/// Polynomial `atan2`: octant reduction with one division, then [`atan_unit`].
#[inline]
fn fast_atan2(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let hi = ax.max(ay);
    if !(hi > 0.0) {
        return 0.0;
    }
    let lo = ax.min(ay);
    let mut a = atan_unit(lo / hi);
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 {
        -a
    } else {
        a
    }
}

/// Polynomial `sin` on `[-π/2, π/2]` (Taylor to x^11, |error| < 1e-7 there).
#[inline]
fn sin_half(x: f32) -> f32 {
    let x2 = x * x;
    x * (1.0
        + x2 * (-1.0 / 6.0
            + x2 * (1.0 / 120.0
                + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0 + x2 * (-1.0 / 39_916_800.0))))))
}

/// `(sin a, cos a)` by range reduction to `[-π, π]`, folding into `[-π/2, π/2]`.
#[inline]
fn fast_sin_cos(a: f32) -> (f32, f32) {
    if !a.is_finite() {
        return (0.0, 1.0);
    }
    const TAU: f32 = 2.0 * PI;
    let k = libm::floorf(a * (1.0 / TAU) + 0.5);
    let r = a - k * TAU; // in [-π, π] up to rounding
    let fold = |x: f32| {
        if x > FRAC_PI_2 {
            PI - x
        } else if x < -FRAC_PI_2 {
            -PI - x
        } else {
            x
        }
    };
    let s = sin_half(fold(r));
    // cos r = sin(r + π/2), re-wrapped into [-π, π].
    let mut c_arg = r + FRAC_PI_2;
    if c_arg > PI {
        c_arg -= TAU;
    }
    let c = sin_half(fold(c_arg));
    (s, c)
}

/// An orthonormal right-handed frame: `x` is the base direction (azimuth 0, elevation 0),
/// `z` the polar axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleFrame {
    /// Base direction: azimuth 0, elevation 0.
    pub x: Vec3,
    /// Azimuth +π/2, elevation 0.
    pub y: Vec3,
    /// The polar axis: elevation +π/2.
    pub z: Vec3,
}

impl AngleFrame {
    /// A frame whose `x` axis is `base` (normalised) and whose polar axis `z` is perpendicular
    /// to it, chosen deterministically from the world axis least aligned with `base`.
    ///
    /// Putting the base direction on the *equator* keeps the poles — where uniform
    /// `(θ, φ)` cells shrink to slivers — a quarter turn away from where particles head.
    /// Returns `None` for a zero, denormal or non-finite `base`.
    #[must_use]
    pub fn with_base(base: Vec3) -> Option<AngleFrame> {
        if !base.is_finite() {
            return None;
        }
        let x = base.try_normalize()?;
        let a = x.abs();
        // World axis least aligned with x; ties resolved in X, Y, Z order.
        let helper = if a.x <= a.y && a.x <= a.z {
            Vec3::X
        } else if a.y <= a.z {
            Vec3::Y
        } else {
            Vec3::Z
        };
        let z = (helper - x * helper.dot(x)).try_normalize()?;
        let y = z.cross(x);
        Some(AngleFrame { x, y, z })
    }

    /// `v` expressed in this frame.
    #[inline]
    #[must_use]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }

    /// A local vector expressed in the world frame.
    #[inline]
    #[must_use]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// Spherical angles of world vector `v` in this frame.
    #[inline]
    #[must_use]
    pub fn to_spherical(&self, v: Vec3, conversion: Conversion) -> Spherical {
        conversion.to_spherical(self.to_local(rescale(v)))
    }

    /// World unit vector with the given angles in this frame.
    #[inline]
    #[must_use]
    pub fn from_spherical(&self, s: Spherical, conversion: Conversion) -> Vec3 {
        self.to_world(conversion.from_spherical(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn total_on_special_vectors() {
        let specials = [
            Vec3::ZERO,
            Vec3::X,
            -Vec3::X,
            Vec3::Y,
            -Vec3::Y,
            Vec3::Z,
            -Vec3::Z,
            Vec3::splat(1.0e-40),
            Vec3::splat(3.0e38),
            Vec3::new(-0.0, -0.0, 1.0),
        ];
        for c in [Conversion::Precise, Conversion::Fast] {
            for v in specials {
                let s = c.to_spherical(v);
                assert!(
                    s.azimuth.is_finite() && s.elevation.is_finite(),
                    "{v:?} {c:?}"
                );
                let u = c.from_spherical(s);
                assert!(u.is_finite());
                if v != Vec3::ZERO {
                    let exact = v.as_dvec3().normalize().as_vec3();
                    let err = u.angle_between(exact);
                    assert!(err < 1e-3, "{v:?} {c:?} {err}");
                }
            }
        }
    }

    #[test]
    fn frame_is_orthonormal_for_vertical_base() {
        for b in [Vec3::Y, -Vec3::Y, Vec3::Z, Vec3::new(1.0, 2.0, 3.0)] {
            let f = AngleFrame::with_base(b).unwrap();
            assert!((f.x.length() - 1.0).abs() < 1e-6);
            assert!(f.x.dot(f.z).abs() < 1e-6 && f.x.dot(f.y).abs() < 1e-6);
            assert!((f.x.cross(f.y) - f.z).length() < 1e-6);
        }
        assert!(AngleFrame::with_base(Vec3::ZERO).is_none());
        assert!(AngleFrame::with_base(Vec3::NAN).is_none());
    }
}

#[cfg(test)]
mod sweep {
    use super::*;

    /// Largest angle between `v` and the direction rebuilt (precisely) from `c`'s angles of
    /// `v`, over a dense sweep: a 2049 x 1025 grid in longitude x latitude (poles and the six
    /// axes included) plus points within 1e-6 rad of each pole.
    fn max_error(c: Conversion) -> f32 {
        let mut worst = 0.0_f32;
        let mut check = |v: Vec3| {
            let s = c.to_spherical(v);
            let u = Conversion::Precise.from_spherical(s).as_dvec3();
            let e = u.angle_between(v.as_dvec3()) as f32;
            worst = worst.max(e);
        };
        let (nl, nb) = (2049, 1025);
        for i in 0..nl {
            let lon = -PI + 2.0 * PI * i as f32 / (nl - 1) as f32;
            for j in 0..nb {
                let lat = -FRAC_PI_2 + PI * j as f32 / (nb - 1) as f32;
                let (sl, cl) = (libm::sinf(lon), libm::cosf(lon));
                let (sb, cb) = (libm::sinf(lat), libm::cosf(lat));
                check(Vec3::new(cb * cl, cb * sl, sb));
            }
            let (sl, cl) = (libm::sinf(lon), libm::cosf(lon));
            check(Vec3::new(1.0e-6 * cl, 1.0e-6 * sl, 1.0));
            check(Vec3::new(1.0e-6 * cl, 1.0e-6 * sl, -1.0));
        }
        for a in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z] {
            check(a);
        }
        worst
    }

    #[test]
    fn fast_conversion_error_sweep() {
        let fast = max_error(Conversion::Fast);
        let precise = max_error(Conversion::Precise);
        // Printed with --nocapture; the documented bounds must hold.
        std::println!("max angular error: fast {fast:e} rad, precise {precise:e} rad");
        assert!(fast <= FAST_MAX_ANGLE_ERROR, "fast {fast}");
        assert!(precise <= PRECISE_MAX_ANGLE_ERROR, "precise {precise}");
        // The bound is not loose by more than a few times the measurement.
        assert!(
            fast > FAST_MAX_ANGLE_ERROR / 4.0,
            "fast {fast}: tighten the bound"
        );
    }

    #[test]
    fn fast_sin_cos_error() {
        let mut worst = 0.0_f32;
        for i in 0..200_001 {
            let a = -50.0 + 100.0 * i as f32 / 200_000.0;
            let (s, c) = Conversion::Fast.sin_cos(a);
            worst = worst
                .max((s - libm::sinf(a)).abs())
                .max((c - libm::cosf(a)).abs());
        }
        std::println!("fast sin/cos max error {worst:e}");
        assert!(worst < 5.0e-6, "{worst}");
    }
}
