//! Scenes built at run time from the core's built-in shapes.
//!
//! A [`PgScene`] is a list of colliders (a shape, its response and its collision layers) in
//! the order they were added: that order is the object numbering of hit events (the
//! `out_object` index each `pg_scene_add_*` call returns) and decides exact ties in time of
//! impact, as in the core. It holds the core's `Collider<AnyShape>`s, so a pipeline over it
//! is the core's pipeline over a slice of them.

use crate::{guard, non_null, shape_status, write_out, PgQuat, PgStatus, PgVec3};
use crate::{PG_ERR_INVALID_ENUM, PG_ERR_OUT_OF_MEMORY, PG_ERR_TOO_MANY_OBJECTS};
use glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Capsule, Cuboid, Cylinder, HalfSpace, Obb, Sphere};
use pentagrid::{Collider, Response, ShapeError, MAX_OBJECTS};

/// What a contact does: one of the `PG_CONTACT_*` values.
pub type PgContact = u32;
/// Reflect with restitution and friction.
pub const PG_CONTACT_BOUNCE: PgContact = 0;
/// Lose the normal velocity and keep sliding, with friction (restitution is ignored).
pub const PG_CONTACT_SLIDE: PgContact = 1;
/// Stop on the surface (restitution and friction are ignored).
pub const PG_CONTACT_STICK: PgContact = 2;
/// Stop and die: velocity and life set to 0 (restitution and friction are ignored).
pub const PG_CONTACT_KILL: PgContact = 3;

/// How an object responds to hits, and which particles it collides with. Start from
/// [`pg_material_default`] and change the fields you need.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PgMaterial {
    /// A `PG_CONTACT_*` value.
    pub contact: PgContact,
    /// Bounce only: fraction of the normal speed kept, in `[0, 1]`.
    pub restitution: f32,
    /// Bounce and slide: friction coefficient, `>= 0`.
    pub friction: f32,
    /// Fraction of the speed lost after each bounce or slide, in `[0, 1]`.
    pub dampen: f32,
    /// Seconds of life each contact removes, `>= 0` (with a step's `life` array).
    pub lifetime_loss: f32,
    /// Hits slower than this (relative speed, units per second, `>= 0`) kill the particle.
    pub min_kill_speed: f32,
    /// Hits faster than this kill the particle (`>= min_kill_speed`; may be `INFINITY`).
    pub max_kill_speed: f32,
    /// Collision layers: particles whose mask shares no bit with them pass through.
    pub layers: u32,
}

/// The default material: bounce, restitution 0.5, no friction, no dampen, no lifetime loss,
/// never kills, every layer (the core's `Response::default()`).
#[no_mangle]
pub extern "C" fn pg_material_default() -> PgMaterial {
    PgMaterial {
        contact: PG_CONTACT_BOUNCE,
        restitution: 0.5,
        friction: 0.0,
        dampen: 0.0,
        lifetime_loss: 0.0,
        min_kill_speed: 0.0,
        max_kill_speed: f32::INFINITY,
        layers: u32::MAX,
    }
}

impl PgMaterial {
    /// The core's response and layers.
    fn response(&self) -> Result<(Response, u32), PgStatus> {
        let base = match self.contact {
            PG_CONTACT_BOUNCE => Response::new(self.restitution, self.friction),
            PG_CONTACT_SLIDE => Response::slide(self.friction),
            PG_CONTACT_STICK => Ok(Response::stick()),
            PG_CONTACT_KILL => Ok(Response::kill()),
            _ => return Err(PG_ERR_INVALID_ENUM),
        };
        let r = base
            .and_then(|r| r.with_dampen(self.dampen))
            .and_then(|r| r.with_lifetime_loss(self.lifetime_loss))
            .and_then(|r| r.with_kill_speeds(self.min_kill_speed, self.max_kill_speed))
            .map_err(shape_status)?;
        Ok((r, self.layers))
    }
}

/// A scene under construction: an opaque handle ([`pg_scene_new`], [`pg_scene_free`]).
#[derive(Debug, Default)]
pub struct PgScene {
    colliders: Vec<Collider<AnyShape>>,
}

impl PgScene {
    /// The colliders, in object order.
    #[must_use]
    pub fn colliders(&self) -> &[Collider<AnyShape>] {
        &self.colliders
    }
}

/// Create an empty scene into `*out`.
///
/// # Safety
/// `out` must be NULL (an error) or valid for writing a pointer.
#[no_mangle]
pub unsafe extern "C" fn pg_scene_new(out: *mut *mut PgScene) -> PgStatus {
    guard(|| {
        non_null(out)?;
        let scene = Box::into_raw(Box::new(PgScene::default()));
        // SAFETY: `out` is non-NULL and, by the caller's contract, valid for a write.
        unsafe { write_out(out, scene) };
        Ok(())
    })
}

/// Free a scene (NULL is accepted and ignored). Pipelines created from it are unaffected.
///
/// # Safety
/// `scene` must be NULL or a live handle from [`pg_scene_new`], not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn pg_scene_free(scene: *mut PgScene) {
    let _ = guard(|| {
        if !scene.is_null() {
            // SAFETY: by the caller's contract `scene` came from `Box::into_raw` in
            // `pg_scene_new` and is freed only once.
            drop(unsafe { Box::from_raw(scene) });
        }
        Ok(())
    });
}

/// The number of objects in the scene, into `*out`.
///
/// # Safety
/// `scene` must be NULL or a live scene handle; `out` NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn pg_scene_len(scene: *const PgScene, out: *mut usize) -> PgStatus {
    guard(|| {
        non_null(scene)?;
        non_null(out)?;
        // SAFETY: `scene` is a live handle (caller's contract), only read here.
        let n = unsafe { &*scene }.colliders.len();
        // SAFETY: `out` is non-NULL and valid for a write (caller's contract).
        unsafe { write_out(out, n) };
        Ok(())
    })
}

/// Add a shape built by `make` with `material` (NULL: the default) to `scene`.
///
/// # Safety
/// `scene` NULL or a live handle not used elsewhere during the call; `material` NULL or a
/// valid `PgMaterial`; `out_object` NULL or valid for a write.
unsafe fn add(
    scene: *mut PgScene,
    material: *const PgMaterial,
    out_object: *mut u32,
    make: impl FnOnce() -> Result<AnyShape, ShapeError>,
) -> PgStatus {
    guard(|| {
        non_null(scene)?;
        let material = if material.is_null() {
            pg_material_default()
        } else {
            // SAFETY: non-NULL, and a valid `PgMaterial` by the caller's contract (plain
            // data: any bit pattern is a value; the fields are validated below).
            unsafe { material.read() }
        };
        let (response, layers) = material.response()?;
        let shape = make().map_err(shape_status)?;
        // SAFETY: a live handle, not aliased during the call (caller's contract).
        let scene = unsafe { &mut *scene };
        if scene.colliders.len() >= MAX_OBJECTS {
            return Err(PG_ERR_TOO_MANY_OBJECTS);
        }
        scene
            .colliders
            .try_reserve(1)
            .map_err(|_| PG_ERR_OUT_OF_MEMORY)?;
        let index = scene.colliders.len() as u32;
        scene
            .colliders
            .push(Collider::new(shape, response).with_layers(layers));
        if !out_object.is_null() {
            // SAFETY: non-NULL and valid for a write (caller's contract).
            unsafe { write_out(out_object, index) };
        }
        Ok(())
    })
}

/// Add the solid half-space behind the plane through `point` with outward `normal` (any
/// non-zero length). Its object index goes to `*out_object` unless that is NULL.
///
/// # Safety
/// `scene` NULL or a live handle; `material` NULL (the default material) or a valid
/// `PgMaterial`; `out_object` NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn pg_scene_add_half_space(
    scene: *mut PgScene,
    point: PgVec3,
    normal: PgVec3,
    material: *const PgMaterial,
    out_object: *mut u32,
) -> PgStatus {
    // SAFETY: the pointers are forwarded under this function's own contract.
    unsafe {
        add(scene, material, out_object, || {
            HalfSpace::new(point.into(), normal.into()).map(AnyShape::HalfSpace)
        })
    }
}

/// Add a sphere (`radius > 0`). See [`pg_scene_add_half_space`] for the other parameters.
///
/// # Safety
/// As [`pg_scene_add_half_space`].
#[no_mangle]
pub unsafe extern "C" fn pg_scene_add_sphere(
    scene: *mut PgScene,
    center: PgVec3,
    radius: f32,
    material: *const PgMaterial,
    out_object: *mut u32,
) -> PgStatus {
    // SAFETY: the pointers are forwarded under this function's own contract.
    unsafe {
        add(scene, material, out_object, || {
            Sphere::new(center.into(), radius).map(AnyShape::Sphere)
        })
    }
}

/// Add an axis-aligned box from its corners (`min < max` on every axis).
///
/// # Safety
/// As [`pg_scene_add_half_space`].
#[no_mangle]
pub unsafe extern "C" fn pg_scene_add_box(
    scene: *mut PgScene,
    min: PgVec3,
    max: PgVec3,
    material: *const PgMaterial,
    out_object: *mut u32,
) -> PgStatus {
    // SAFETY: the pointers are forwarded under this function's own contract.
    unsafe {
        add(scene, material, out_object, || {
            Cuboid::from_corners(min.into(), max.into()).map(AnyShape::Cuboid)
        })
    }
}

/// Add an oriented box: `half_extents` (each `> 0`) about `center`, rotated by `rotation`.
///
/// # Safety
/// As [`pg_scene_add_half_space`].
#[no_mangle]
pub unsafe extern "C" fn pg_scene_add_oriented_box(
    scene: *mut PgScene,
    center: PgVec3,
    half_extents: PgVec3,
    rotation: PgQuat,
    material: *const PgMaterial,
    out_object: *mut u32,
) -> PgStatus {
    let q = Quat::from_xyzw(rotation.x, rotation.y, rotation.z, rotation.w);
    // SAFETY: the pointers are forwarded under this function's own contract.
    unsafe {
        add(scene, material, out_object, || {
            Obb::oriented(center.into(), half_extents.into(), q).map(AnyShape::Obb)
        })
    }
}

/// Add a capsule: the segment `a`–`b` grown by `radius` (`> 0`).
///
/// # Safety
/// As [`pg_scene_add_half_space`].
#[no_mangle]
pub unsafe extern "C" fn pg_scene_add_capsule(
    scene: *mut PgScene,
    a: PgVec3,
    b: PgVec3,
    radius: f32,
    material: *const PgMaterial,
    out_object: *mut u32,
) -> PgStatus {
    // SAFETY: the pointers are forwarded under this function's own contract.
    unsafe {
        add(scene, material, out_object, || {
            Capsule::new(Vec3::from(a), Vec3::from(b), radius).map(AnyShape::Capsule)
        })
    }
}

/// Add a cylinder with flat caps around the axis `a`–`b` (distinct points), of `radius`
/// (`> 0`).
///
/// # Safety
/// As [`pg_scene_add_half_space`].
#[no_mangle]
pub unsafe extern "C" fn pg_scene_add_cylinder(
    scene: *mut PgScene,
    a: PgVec3,
    b: PgVec3,
    radius: f32,
    material: *const PgMaterial,
    out_object: *mut u32,
) -> PgStatus {
    // SAFETY: the pointers are forwarded under this function's own contract.
    unsafe {
        add(scene, material, out_object, || {
            Cylinder::new(Vec3::from(a), Vec3::from(b), radius).map(AnyShape::Cylinder)
        })
    }
}
