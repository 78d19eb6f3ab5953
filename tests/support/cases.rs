//! The random shapes of the shape tests (`shapes_vs_parry`, `shapes_more`, `sphere_cast`):
//! each pentagrid shape with its parry3d counterpart (and pose) and the parameters the f64
//! models need. Each test file implements its own comparison trait for them; the instances,
//! drawn in the same order from the same seeds, are the same in every file.

use glam::{Quat, Vec3};
use parry3d::math::{Pose, Vector as PVec};
use pentagrid::shape::{Capsule, Cuboid, HalfSpace, Obb, Sphere};

use crate::differential::{pq, pv, random_half_extents};
use crate::{axis_direction, log_uniform, random_rotation, unit_vector, Rng};

/// A point with coordinates uniform in `[-10, 10]`.
fn position(rng: &mut Rng) -> Vec3 {
    Vec3::new(
        rng.symmetric(10.0),
        rng.symmetric(10.0),
        rng.symmetric(10.0),
    )
}

/// A sphere, centre in `[-10, 10]³`, radius log-uniform in `[0.1, 5]`.
pub struct SphereCase {
    pub shape: Sphere,
    pub parry: parry3d::shape::Ball,
    pub pose: Pose,
}

impl SphereCase {
    #[must_use]
    pub fn random(rng: &mut Rng) -> SphereCase {
        let c = position(rng);
        let r = log_uniform(rng, 0.1, 5.0);
        SphereCase {
            shape: Sphere::new(c, r).unwrap(),
            parry: parry3d::shape::Ball::new(r),
            pose: Pose::from_translation(pv(c)),
        }
    }
}

/// A half-space through a point in `[-10, 10]³`, its normal along an axis one time in four.
pub struct PlaneCase {
    pub shape: HalfSpace,
    pub point: Vec3,
    /// The shape's (normalised) normal.
    pub normal: Vec3,
    pub parry: parry3d::shape::HalfSpace,
    pub pose: Pose,
}

impl PlaneCase {
    #[must_use]
    pub fn random(rng: &mut Rng) -> PlaneCase {
        let point = position(rng);
        let normal = if rng.unit() < 0.25 {
            axis_direction(rng)
        } else {
            unit_vector(rng)
        };
        let shape = HalfSpace::new(point, normal).unwrap();
        // parry's half-space is `n · x <= 0` in its local frame: local normal +Y, rotated onto
        // the world normal and moved to the point.
        let rot = Quat::from_rotation_arc(Vec3::Y, shape.normal());
        PlaneCase {
            shape,
            point,
            normal: shape.normal(),
            parry: parry3d::shape::HalfSpace::new(PVec::Y),
            pose: Pose::from_parts(pv(point), pq(rot)),
        }
    }
}

/// An axis-aligned box, centre in `[-10, 10]³`, half-extents from
/// [`random_half_extents`].
pub struct CuboidCase {
    pub shape: Cuboid,
    pub parry: parry3d::shape::Cuboid,
    pub pose: Pose,
}

impl CuboidCase {
    #[must_use]
    pub fn random(rng: &mut Rng) -> CuboidCase {
        let c = position(rng);
        let h = random_half_extents(rng);
        CuboidCase {
            shape: Cuboid::new(c, h).unwrap(),
            parry: parry3d::shape::Cuboid::new(pv(h)),
            pose: Pose::from_translation(pv(c)),
        }
    }
}

/// An oriented box: as [`CuboidCase`], rotated about y or x (one time in four each) or
/// uniformly.
pub struct ObbCase {
    pub shape: Obb,
    pub center: Vec3,
    pub half: Vec3,
    /// The shape's (normalised) rotation.
    pub rotation: Quat,
    pub parry: parry3d::shape::Cuboid,
    pub pose: Pose,
}

impl ObbCase {
    #[must_use]
    pub fn random(rng: &mut Rng) -> ObbCase {
        let center = position(rng);
        let half = random_half_extents(rng);
        // Some rotations about a single axis, the rest uniform.
        let rotation = match rng.next_u64() % 4 {
            0 => Quat::from_rotation_y(rng.symmetric(3.1)),
            1 => Quat::from_rotation_x(rng.symmetric(3.1)),
            _ => random_rotation(rng),
        };
        let shape = Obb::oriented(center, half, rotation).unwrap();
        ObbCase {
            shape,
            center,
            half,
            rotation: shape.rotation(),
            parry: parry3d::shape::Cuboid::new(pv(half)),
            pose: Pose::from_parts(pv(center), pq(shape.rotation())),
        }
    }
}

/// A capsule from a point in `[-10, 10]³`, of length log-uniform in `[0.05, 8]` (zero, a
/// ball, one time in ten), radius log-uniform in `[0.05, 3]`.
pub struct CapsuleCase {
    pub shape: Capsule,
    pub parry: parry3d::shape::Capsule,
}

impl CapsuleCase {
    #[must_use]
    pub fn random(rng: &mut Rng) -> CapsuleCase {
        let a = position(rng);
        let len = if rng.unit() < 0.1 {
            0.0
        } else {
            log_uniform(rng, 0.05, 8.0)
        };
        let b = a + unit_vector(rng) * len;
        let r = log_uniform(rng, 0.05, 3.0);
        CapsuleCase {
            shape: Capsule::new(a, b, r).unwrap(),
            parry: parry3d::shape::Capsule::new(pv(a), pv(b), r),
        }
    }
}
