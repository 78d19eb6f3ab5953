//! Errors returned by constructors and by the step functions.
//!
//! Every fallible operation of the public API returns one of these small `Copy` enums; none of
//! them panics on any input. Each error implements [`core::fmt::Display`] and
//! [`core::error::Error`].

use core::fmt;

/// A shape, material, grid or window that cannot be built from the given parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeError {
    /// A parameter is NaN or infinite where a finite value is required.
    NonFinite,
    /// A normal or axis vector has zero (or denormal) length.
    ZeroNormal,
    /// A radius, half-extent or size is negative or zero.
    NonPositiveSize,
    /// A box whose `min` is not below its `max` on every axis.
    InvertedBox,
    /// A restitution outside `[0, 1]` or a negative friction.
    InvalidMaterial,
    /// A slice's length does not match the dimensions given with it (a height field's
    /// samples), or there are too few elements (fewer than 2 × 2 samples, no triangle).
    SizeMismatch,
    /// A triangle refers to a vertex index beyond the vertex slice.
    IndexOutOfRange,
    /// Caller-provided storage (a mesh's node array) is shorter than required.
    StorageTooSmall,
}

impl fmt::Display for ShapeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ShapeError::NonFinite => "a shape parameter is NaN or infinite",
            ShapeError::ZeroNormal => "a normal or axis has zero length",
            ShapeError::NonPositiveSize => "a radius or extent is not strictly positive",
            ShapeError::InvertedBox => "a box has min >= max on some axis",
            ShapeError::InvalidMaterial => {
                "restitution must lie in [0, 1] and friction must be >= 0 (both finite)"
            }
            ShapeError::SizeMismatch => {
                "a slice's length does not match its stated dimensions, or it is too short"
            }
            ShapeError::IndexOutOfRange => "a triangle refers to a vertex beyond the vertex slice",
            ShapeError::StorageTooSmall => "the caller-provided node storage is too short",
        })
    }
}

impl core::error::Error for ShapeError {}

/// Grid bounds, direction window or settings that cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// The world bounds are non-finite or empty on some axis.
    InvalidBounds,
    /// The direction window is non-finite, or its half-angles are out of range.
    InvalidWindow,
    /// The number of sampled rays per cone is zero or above [`crate::MAX_RAYS`].
    InvalidRays,
    /// The error factor is not finite or not in `[0, 1)`.
    InvalidErrorFactor,
    /// `max_bounces` is zero.
    InvalidBounces,
    /// The scene holds more objects than [`crate::MAX_OBJECTS`].
    TooManyObjects,
    /// The caller's position table is shorter than the grid's number of position cells.
    StorageTooSmall,
    /// The largest particle radius is negative or not finite.
    InvalidRadius,
    /// A particle radius above zero was asked for, but an object's shape cannot grow by a
    /// radius ([`crate::shape::Shape::supports_radius`]).
    RadiusUnsupported,
    /// The kinematic table is shorter than the grid's number of position cells.
    KinematicStorageTooSmall,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ConfigError::InvalidBounds => "grid bounds must be finite with min < max on every axis",
            ConfigError::InvalidWindow => {
                "direction window must have a finite non-zero base and half-angles in (0, pi] x (0, pi/2]"
            }
            ConfigError::InvalidRays => "rays per cone must be between 1 and MAX_RAYS",
            ConfigError::InvalidErrorFactor => "error factor must be finite and in [0, 1)",
            ConfigError::InvalidBounces => "max_bounces must be at least 1",
            ConfigError::TooManyObjects => "the scene has more objects than MAX_OBJECTS",
            ConfigError::StorageTooSmall => {
                "the position table is shorter than the grid's number of position cells"
            }
            ConfigError::InvalidRadius => "the largest particle radius must be finite and >= 0",
            ConfigError::RadiusUnsupported => {
                "a particle radius needs shapes that support it (Shape::supports_radius)"
            }
            ConfigError::KinematicStorageTooSmall => {
                "the kinematic table is shorter than the grid's number of position cells"
            }
        })
    }
}

impl core::error::Error for ConfigError {}

/// A step that could not run. Nothing was changed when a step returns an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepError {
    /// `dt` is zero, negative, NaN or infinite.
    InvalidDt,
    /// The position, velocity, radius or lifetime slices have different lengths.
    LengthMismatch,
    /// A particle radius is negative, not finite, or above the largest radius the pipeline
    /// was built for ([`crate::Settings::with_max_radius`]), or the scene's shapes cannot grow
    /// by a radius.
    InvalidRadius,
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            StepError::InvalidDt => "dt must be finite and strictly positive",
            StepError::LengthMismatch => "the particle slices differ in length",
            StepError::InvalidRadius => {
                "a particle radius is negative, non-finite, above the pipeline's maximum, or unsupported by the scene"
            }
        })
    }
}

impl core::error::Error for StepError {}
