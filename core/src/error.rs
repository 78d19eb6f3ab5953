//! Errors returned by constructors and by the step functions.
//!
//! Every fallible operation of the public API returns one of these small `Copy` enums; none of
//! them panics on any input. Each error implements [`core::fmt::Display`] and
//! [`core::error::Error`].

use core::fmt;

/// A shape, material, grid or window that cannot be built from the given parameters.
///
/// The material variants name the parameter and the [`crate::Response`] call that refused it;
/// the shape variants name the condition (a shape constructor has few parameters of each
/// kind, and its docs say which ones are checked).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeError {
    /// A shape parameter (a point, extent, radius or rotation) is NaN or infinite.
    NonFinite,
    /// A normal or axis vector has zero (or denormal) length.
    ZeroNormal,
    /// A radius, half-extent or size is negative or zero.
    NonPositiveSize,
    /// A box whose `min` is not below its `max` on every axis.
    InvertedBox,
    /// `restitution` is NaN, infinite or outside `[0, 1]` ([`crate::Response::new`]).
    InvalidRestitution,
    /// `friction` is NaN, infinite or negative ([`crate::Response::new`],
    /// [`crate::Response::slide`]).
    InvalidFriction,
    /// `dampen` is NaN, infinite or outside `[0, 1]` ([`crate::Response::with_dampen`]).
    InvalidDampen,
    /// The lifetime loss is NaN, infinite or negative
    /// ([`crate::Response::with_lifetime_loss`]).
    InvalidLifetimeLoss,
    /// The kill speeds are not `0 <= min <= max` with `min` finite (NaN included)
    /// ([`crate::Response::with_kill_speeds`]).
    InvalidKillSpeeds,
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
            ShapeError::NonFinite => "shape constructor: a point, extent, radius or rotation is NaN or infinite",
            ShapeError::ZeroNormal => "shape constructor: a normal or axis has zero length",
            ShapeError::NonPositiveSize => {
                "shape constructor: a radius, half-extent or size is not strictly positive"
            }
            ShapeError::InvertedBox => "shape constructor: a box has min >= max on some axis",
            ShapeError::InvalidRestitution => {
                "Response::new: restitution must be finite and in [0, 1]"
            }
            ShapeError::InvalidFriction => {
                "Response::new / Response::slide: friction must be finite and >= 0"
            }
            ShapeError::InvalidDampen => "Response::with_dampen: dampen must be finite and in [0, 1]",
            ShapeError::InvalidLifetimeLoss => {
                "Response::with_lifetime_loss: seconds must be finite and >= 0"
            }
            ShapeError::InvalidKillSpeeds => {
                "Response::with_kill_speeds: speeds must satisfy 0 <= min <= max, min finite (max may be infinite)"
            }
            ShapeError::SizeMismatch => {
                "shape constructor: a slice's length does not match its stated dimensions, or it is too short"
            }
            ShapeError::IndexOutOfRange => {
                "shape constructor: a triangle refers to a vertex beyond the vertex slice"
            }
            ShapeError::StorageTooSmall => {
                "shape constructor: the caller-provided node storage is too short"
            }
        })
    }
}

impl core::error::Error for ShapeError {}

/// Grid bounds, direction window or settings that cannot be used.
///
/// `max_bounces = 0` is no error anywhere: [`crate::Settings`], the reference and the direct
/// step all take it as 1 (one hit resolved per particle per step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// The world bounds are non-finite or empty on some axis ([`crate::Grid::new`]).
    InvalidBounds,
    /// The direction window is non-finite, or its half-angles are out of range
    /// ([`crate::DirectionWindow::around`],
    /// [`crate::DirectionWindow::full`]).
    InvalidWindow,
    /// `rays` per cone is zero or above [`crate::MAX_RAYS`] ([`crate::Settings::sampled`],
    /// [`crate::Settings::new`]).
    InvalidRays,
    /// `error_factor` is not finite or not in `[0, 1)` ([`crate::Settings::sampled`],
    /// [`crate::Settings::new`]).
    InvalidErrorFactor,
    /// The scene holds more objects than [`crate::MAX_OBJECTS`] (pipeline construction).
    TooManyObjects,
    /// The caller's position table is shorter than the grid's number of position cells
    /// (pipeline construction).
    StorageTooSmall,
    /// The largest particle radius is negative or not finite
    /// ([`crate::Settings::with_max_radius`]).
    InvalidMaxRadius,
    /// A particle radius above zero was asked for, but an object's shape cannot grow by a
    /// radius ([`crate::shape::Shape::supports_radius`]): pipeline construction with
    /// [`crate::Settings::with_max_radius`] above 0. The step functions without a pipeline
    /// report the same condition as [`StepError::RadiusUnsupported`].
    RadiusUnsupported,
    /// The kinematic table is shorter than the grid's number of position cells (pipeline
    /// construction).
    KinematicStorageTooSmall,
}

/// The text of the radius-unsupported condition, shared by [`ConfigError::RadiusUnsupported`]
/// and [`StepError::RadiusUnsupported`].
const RADIUS_UNSUPPORTED: &str =
    "a particle radius above 0 needs every shape to support it (Shape::supports_radius)";

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ConfigError::InvalidBounds => {
                "Grid::new: bounds must be finite with min < max on every axis"
            }
            ConfigError::InvalidWindow => {
                "DirectionWindow::around: the base must be finite and non-zero, the half-angles in (0, pi] x (0, pi/2]"
            }
            ConfigError::InvalidRays => "Settings::sampled: rays must be between 1 and MAX_RAYS (1024)",
            ConfigError::InvalidErrorFactor => {
                "Settings::sampled: error_factor must be finite and in [0, 1)"
            }
            ConfigError::TooManyObjects => {
                "pipeline construction: the scene has more objects than MAX_OBJECTS (65535)"
            }
            ConfigError::StorageTooSmall => {
                "pipeline construction: the position table is shorter than the grid's number of position cells"
            }
            ConfigError::InvalidMaxRadius => {
                "Settings::with_max_radius: radius must be finite and >= 0"
            }
            ConfigError::RadiusUnsupported => RADIUS_UNSUPPORTED,
            ConfigError::KinematicStorageTooSmall => {
                "pipeline construction: the kinematic table is shorter than the grid's number of position cells"
            }
        })
    }
}

impl core::error::Error for ConfigError {}

/// A step, or a particle view, that could not be used. Nothing was changed when a step
/// returns an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepError {
    /// `dt` is zero, negative, NaN or infinite (every step function).
    InvalidDt,
    /// The position, velocity, radius or lifetime slices have different lengths
    /// ([`crate::Particles`]' constructors, every step function).
    LengthMismatch,
    /// A particle radius is negative or not finite ([`crate::Particles::with_radius`],
    /// [`crate::Particles::with_radii`]).
    InvalidRadius,
    /// A particle radius is above the largest radius the pipeline was built for
    /// ([`crate::Settings::with_max_radius`]; a pipeline's step).
    RadiusAboveMax,
    /// A particle has a radius above 0 and an object's shape cannot grow by a radius
    /// ([`crate::shape::Shape::supports_radius`]): the step functions without a pipeline
    /// (the reference, the direct step). A pipeline refuses the same condition when it is
    /// built, as [`ConfigError::RadiusUnsupported`].
    RadiusUnsupported,
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            StepError::InvalidDt => "step: dt must be finite and strictly positive",
            StepError::LengthMismatch => {
                "particles: the position, velocity, radius and life slices differ in length"
            }
            StepError::InvalidRadius => {
                "Particles::with_radius / with_radii: a radius must be finite and >= 0"
            }
            StepError::RadiusAboveMax => {
                "pipeline step: a particle radius is above the pipeline's Settings::max_radius"
            }
            StepError::RadiusUnsupported => RADIUS_UNSUPPORTED,
        })
    }
}

impl core::error::Error for StepError {}
