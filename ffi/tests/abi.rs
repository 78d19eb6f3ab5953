//! The C ABI called as C would: error codes for NULL pointers, bad sizes, unsupported grids
//! and NaN configurations (and that a failed call changes nothing), and steps through the ABI
//! that equal the core's, bit for bit.

use glam::{Quat, Vec3};
use pentagrid::shape::{AnyShape, Capsule, Cuboid, Cylinder, HalfSpace, Obb, Sphere};
use pentagrid::{
    Aabb, Collider, Conversion, DirectionWindow, EventBuffer, FixedStorage, Grid, HitEvent,
    Particles, Pipeline, Response, Settings,
};
use pentagrid_ffi::*;
use std::ffi::CStr;
use std::ptr::{null, null_mut};

fn v(x: f32, y: f32, z: f32) -> PgVec3 {
    PgVec3 { x, y, z }
}

fn new_scene() -> *mut PgScene {
    let mut s = null_mut();
    // SAFETY: `s` is a valid out-pointer.
    assert_eq!(unsafe { pg_scene_new(&mut s) }, PG_OK);
    s
}

/// A scene of every built-in shape (object order: as added).
fn mixed_scene() -> *mut PgScene {
    let s = new_scene();
    let mut bouncy = pg_material_default();
    bouncy.restitution = 0.8;
    bouncy.friction = 0.1;
    let mut slide = pg_material_default();
    slide.contact = PG_CONTACT_SLIDE;
    slide.friction = 0.3;
    slide.dampen = 0.1;
    let mut layered = pg_material_default();
    layered.layers = 1 << 3;
    let q = PgQuat {
        x: 0.0,
        y: 0.247_403_96,
        z: 0.0,
        w: 0.968_912_4,
    };
    // SAFETY: `s` is a live scene; the materials are valid; NULL out-pointers are allowed.
    unsafe {
        assert_eq!(
            pg_scene_add_half_space(s, v(0.0, 0.0, 0.0), v(0.0, 1.0, 0.0), null(), null_mut()),
            PG_OK
        );
        assert_eq!(
            pg_scene_add_sphere(s, v(0.0, 4.0, 0.0), 1.5, &bouncy, null_mut()),
            PG_OK
        );
        assert_eq!(
            pg_scene_add_box(s, v(2.0, 0.5, -1.0), v(3.0, 2.0, 1.0), &slide, null_mut()),
            PG_OK
        );
        assert_eq!(
            pg_scene_add_oriented_box(
                s,
                v(-2.5, 2.0, 0.0),
                v(0.5, 1.0, 0.7),
                q,
                null(),
                null_mut()
            ),
            PG_OK
        );
        assert_eq!(
            pg_scene_add_capsule(
                s,
                v(-1.0, 6.0, -2.0),
                v(1.0, 6.0, -2.0),
                0.4,
                &layered,
                null_mut()
            ),
            PG_OK
        );
        let mut last = 0;
        assert_eq!(
            pg_scene_add_cylinder(
                s,
                v(0.0, 1.0, 2.5),
                v(0.0, 3.0, 2.5),
                0.6,
                null(),
                &mut last
            ),
            PG_OK
        );
        assert_eq!(last, 5);
    }
    s
}

/// The same scene built with the core's types.
fn mixed_colliders() -> Vec<Collider<AnyShape>> {
    let q = Quat::from_xyzw(0.0, 0.247_403_96, 0.0, 0.968_912_4);
    let bouncy = Response::new(0.8, 0.1).unwrap();
    let slide = Response::slide(0.3).unwrap().with_dampen(0.1).unwrap();
    vec![
        Collider::new(
            AnyShape::HalfSpace(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap()),
            Response::default(),
        ),
        Collider::new(
            AnyShape::Sphere(Sphere::new(Vec3::new(0.0, 4.0, 0.0), 1.5).unwrap()),
            bouncy,
        ),
        Collider::new(
            AnyShape::Cuboid(
                Cuboid::from_corners(Vec3::new(2.0, 0.5, -1.0), Vec3::new(3.0, 2.0, 1.0)).unwrap(),
            ),
            slide,
        ),
        Collider::new(
            AnyShape::Obb(
                Obb::oriented(Vec3::new(-2.5, 2.0, 0.0), Vec3::new(0.5, 1.0, 0.7), q).unwrap(),
            ),
            Response::default(),
        ),
        Collider::new(
            AnyShape::Capsule(
                Capsule::new(Vec3::new(-1.0, 6.0, -2.0), Vec3::new(1.0, 6.0, -2.0), 0.4).unwrap(),
            ),
            Response::default(),
        )
        .with_layers(1 << 3),
        Collider::new(
            AnyShape::Cylinder(
                Cylinder::new(Vec3::new(0.0, 1.0, 2.5), Vec3::new(0.0, 3.0, 2.5), 0.6).unwrap(),
            ),
            Response::default(),
        ),
    ]
}

fn config() -> PgPipelineConfig {
    let mut c = pg_pipeline_config_default();
    c.grid = PgGridDims {
        nx: 8,
        ny: 8,
        nz: 8,
        nu: 16,
        nv: 8,
    };
    c.bounds_min = v(-6.0, -1.0, -6.0);
    c.bounds_max = v(6.0, 9.0, 6.0);
    c.cell_slots = 1024;
    c.pool_entries = 4096;
    c
}

fn new_pipeline(scene: *const PgScene, c: &PgPipelineConfig) -> Result<*mut PgPipeline, i32> {
    let mut p = null_mut();
    // SAFETY: `scene` is a live scene, `c` a valid config, `p` a valid out-pointer.
    match unsafe { pg_pipeline_new(scene, c, &mut p) } {
        PG_OK => Ok(p),
        e => {
            assert!(p.is_null(), "a failed pg_pipeline_new wrote its handle");
            Err(e)
        }
    }
}

/// A deterministic spray of particles around the scene.
fn particles(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut state = 0x1234_5678_u32;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        (state >> 8) as f32 / (1u32 << 24) as f32
    };
    (0..n)
        .map(|_| {
            let p = Vec3::new(next() * 10.0 - 5.0, next() * 8.0, next() * 10.0 - 5.0);
            let d = Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 30.0;
            (p, d)
        })
        .unzip()
}

fn floats(v: &mut [Vec3]) -> *mut f32 {
    v.as_mut_ptr().cast()
}

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

#[test]
fn version_and_messages() {
    // SAFETY: the returned strings are static and NUL-terminated.
    let version = unsafe { CStr::from_ptr(pg_version()) };
    assert_eq!(version.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    let unknown = message(12_345);
    assert_eq!(unknown.to_str().unwrap(), "unknown status code");
    let codes = [
        PG_OK,
        PG_ERR_NULL_POINTER,
        PG_ERR_BAD_LENGTH,
        PG_ERR_MISALIGNED,
        PG_ERR_OVERLAP,
        PG_ERR_UNSUPPORTED_GRID,
        PG_ERR_INVALID_ENUM,
        PG_ERR_OUT_OF_MEMORY,
        PG_ERR_PANIC,
        PG_ERR_POISONED,
        PG_ERR_OUT_OF_RANGE,
        PG_ERR_TOO_MANY_OBJECTS,
        PG_ERR_SHAPE_NON_FINITE,
        PG_ERR_SHAPE_ZERO_NORMAL,
        PG_ERR_SHAPE_NON_POSITIVE_SIZE,
        PG_ERR_SHAPE_INVERTED_BOX,
        PG_ERR_INVALID_RESTITUTION,
        PG_ERR_INVALID_FRICTION,
        PG_ERR_INVALID_DAMPEN,
        PG_ERR_INVALID_LIFETIME_LOSS,
        PG_ERR_INVALID_KILL_SPEEDS,
        PG_ERR_SHAPE_SIZE_MISMATCH,
        PG_ERR_SHAPE_INDEX_OUT_OF_RANGE,
        PG_ERR_SHAPE_STORAGE_TOO_SMALL,
        PG_ERR_INVALID_BOUNDS,
        PG_ERR_INVALID_WINDOW,
        PG_ERR_INVALID_RAYS,
        PG_ERR_INVALID_ERROR_FACTOR,
        PG_ERR_STORAGE_TOO_SMALL,
        PG_ERR_INVALID_MAX_RADIUS,
        PG_ERR_RADIUS_UNSUPPORTED,
        PG_ERR_KINEMATIC_STORAGE_TOO_SMALL,
        PG_ERR_INVALID_DT,
        PG_ERR_LENGTH_MISMATCH,
        PG_ERR_INVALID_RADIUS,
        PG_ERR_RADIUS_ABOVE_MAX,
    ];
    let mut texts = std::collections::HashSet::new();
    for c in codes {
        // SAFETY: static and NUL-terminated.
        let text = unsafe { CStr::from_ptr(pg_error_message(c)) };
        assert_ne!(text, unknown, "code {c} has no message");
        assert!(texts.insert(text), "code {c} shares its message");
    }
}

#[test]
fn null_pointers_are_errors() {
    let scene = mixed_scene();
    let c = config();
    let p = new_pipeline(scene, &c).unwrap();
    let (mut pos, mut vel) = particles(4);
    let vp = floats(&mut vel);
    let parts = pg_particles(floats(&mut pos), vp, 4);
    let mut n = 7usize;
    let mut len = 0usize;
    let mut out = null_mut();
    // SAFETY: every pointer is NULL or valid; NULL is what is tested.
    unsafe {
        assert_eq!(pg_scene_new(null_mut()), PG_ERR_NULL_POINTER);
        assert_eq!(pg_scene_len(null(), &mut len), PG_ERR_NULL_POINTER);
        assert_eq!(pg_scene_len(scene, null_mut()), PG_ERR_NULL_POINTER);
        assert_eq!(
            pg_scene_add_sphere(null_mut(), v(0.0, 0.0, 0.0), 1.0, null(), null_mut()),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(pg_pipeline_new(null(), &c, &mut out), PG_ERR_NULL_POINTER);
        assert_eq!(
            pg_pipeline_new(scene, null(), &mut out),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(pg_pipeline_new(scene, &c, null_mut()), PG_ERR_NULL_POINTER);
        assert!(out.is_null());
        assert_eq!(
            pg_pipeline_step(null_mut(), &parts, 0.1, null_mut()),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(
            pg_pipeline_step(p, null(), 0.1, null_mut()),
            PG_ERR_NULL_POINTER
        );
        let no_pos = pg_particles(null_mut(), vp, 4);
        assert_eq!(
            pg_pipeline_step(p, &no_pos, 0.1, null_mut()),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(
            pg_pipeline_step_events(
                p,
                &parts,
                0.1,
                null_mut(),
                0,
                null_mut(),
                null_mut(),
                null_mut()
            ),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(
            pg_pipeline_step_events(
                p,
                &parts,
                0.1,
                null_mut(),
                8,
                &mut n,
                null_mut(),
                null_mut()
            ),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(n, 0);
        assert_eq!(
            pg_pipeline_usage(null(), &mut PgTableUsage::default()),
            PG_ERR_NULL_POINTER
        );
        assert_eq!(pg_pipeline_usage(p, null_mut()), PG_ERR_NULL_POINTER);
        assert_eq!(pg_pipeline_clear_cells(null_mut()), PG_ERR_NULL_POINTER);
        assert_eq!(pg_supported_grid(0, null_mut()), PG_ERR_NULL_POINTER);
        // Zero particles need no arrays.
        let empty = pg_particles(null_mut(), null_mut(), 0);
        let mut stats = PgStepStats::default();
        assert_eq!(pg_pipeline_step(p, &empty, 0.1, &mut stats), PG_OK);
        assert_eq!(stats.particles, 0);
        // Freeing NULL is a no-op.
        pg_scene_free(null_mut());
        pg_pipeline_free(null_mut());
        pg_pipeline_free(p);
        pg_scene_free(scene);
    }
    // The particles were not touched by the failed steps.
    assert_eq!(bits(&pos), bits(&particles(4).0));
}

#[test]
fn bad_sizes_alignment_and_overlap_are_errors() {
    let scene = mixed_scene();
    let mut c = config();
    c.cell_slots = PG_MAX_TABLE_ENTRIES + 1;
    assert_eq!(new_pipeline(scene, &c), Err(PG_ERR_BAD_LENGTH));
    c = config();
    c.pool_entries = u32::MAX;
    assert_eq!(new_pipeline(scene, &c), Err(PG_ERR_BAD_LENGTH));
    let p = new_pipeline(scene, &config()).unwrap();
    let (mut pos, mut vel) = particles(64);
    let before = (bits(&pos), bits(&vel));
    let mut n = 0usize;
    let mut events = vec![
        PgHitEvent {
            particle: 0,
            object: 0,
            bounce: 0,
            fate: 0,
            point: PgVec3::default(),
            normal: PgVec3::default(),
            velocity_before: PgVec3::default(),
            velocity_after: PgVec3::default(),
            time: 0.0,
        };
        4
    ];
    // SAFETY: the arrays are valid for the counts given, or the call is refused before any
    // access (which is what is tested).
    unsafe {
        let (pp, vp) = (floats(&mut pos), floats(&mut vel));
        // More particles than a u32 can index: refused before the arrays are touched.
        let huge = pg_particles(pp, vp, u32::MAX as usize + 1);
        assert_eq!(
            pg_pipeline_step(p, &huge, 0.1, null_mut()),
            PG_ERR_BAD_LENGTH
        );
        let huge = pg_particles(pp, vp, usize::MAX);
        assert_eq!(
            pg_pipeline_step(p, &huge, 0.1, null_mut()),
            PG_ERR_BAD_LENGTH
        );
        // Misaligned arrays.
        let odd = pg_particles(pp.cast::<u8>().add(1).cast(), vp, 8);
        assert_eq!(
            pg_pipeline_step(p, &odd, 0.1, null_mut()),
            PG_ERR_MISALIGNED
        );
        let odd_events = events.as_mut_ptr().cast::<u8>().add(2).cast::<PgHitEvent>();
        let ok = pg_particles(pp, vp, 64);
        assert_eq!(
            pg_pipeline_step_events(p, &ok, 0.1, odd_events, 2, &mut n, null_mut(), null_mut()),
            PG_ERR_MISALIGNED
        );
        // Overlapping arrays: the same, shifted by one particle, and the life array.
        let same = pg_particles(pp, pp, 64);
        assert_eq!(pg_pipeline_step(p, &same, 0.1, null_mut()), PG_ERR_OVERLAP);
        let shifted = pg_particles(pp, pp.add(3), 32);
        assert_eq!(
            pg_pipeline_step(p, &shifted, 0.1, null_mut()),
            PG_ERR_OVERLAP
        );
        let mut with_life = pg_particles(pp, vp, 64);
        with_life.life = vp.add(5);
        assert_eq!(
            pg_pipeline_step(p, &with_life, 0.1, null_mut()),
            PG_ERR_OVERLAP
        );
        // Too many events asked for.
        assert_eq!(
            pg_pipeline_step_events(
                p,
                &ok,
                0.1,
                events.as_mut_ptr(),
                PG_MAX_EVENTS + 1,
                &mut n,
                null_mut(),
                null_mut()
            ),
            PG_ERR_BAD_LENGTH
        );
        pg_pipeline_free(p);
        pg_scene_free(scene);
    }
    assert_eq!((bits(&pos), bits(&vel)), before);
    // Adjacent halves of one array do not overlap.
    let scene = mixed_scene();
    let p = new_pipeline(scene, &config()).unwrap();
    // SAFETY: the two halves are valid for 32 particles each, and disjoint.
    unsafe {
        let base = floats(&mut pos);
        let halves = pg_particles(base, base.add(3 * 32), 32);
        assert_eq!(pg_pipeline_step(p, &halves, 0.1, null_mut()), PG_OK);
        pg_pipeline_free(p);
        pg_scene_free(scene);
    }
}

#[test]
fn supported_and_unsupported_grids() {
    let scene = mixed_scene();
    let count = pg_supported_grid_count();
    assert_eq!(count, 4);
    let mut seen = Vec::new();
    for i in 0..count {
        let mut d = PgGridDims {
            nx: 0,
            ny: 0,
            nz: 0,
            nu: 0,
            nv: 0,
        };
        // SAFETY: `d` is a valid out-pointer.
        assert_eq!(unsafe { pg_supported_grid(i, &mut d) }, PG_OK);
        let mut c = config();
        c.grid = d;
        let p = new_pipeline(scene, &c).unwrap();
        let mut u = PgTableUsage::default();
        // SAFETY: a live pipeline and a valid out-pointer.
        unsafe {
            assert_eq!(pg_pipeline_usage(p, &mut u), PG_OK);
            pg_pipeline_free(p);
        }
        assert_eq!(u.position_cells, (d.nx * d.ny * d.nz) as usize);
        assert_eq!((u.cells_capacity, u.pool_capacity), (1024, 4096));
        seen.push([d.nx, d.ny, d.nz, d.nu, d.nv]);
    }
    assert_eq!(
        seen,
        [
            [8, 8, 8, 16, 8],
            [16, 16, 16, 32, 16],
            [32, 32, 32, 32, 16],
            [32, 32, 32, 64, 32]
        ]
    );
    let mut d = PgGridDims {
        nx: 1,
        ny: 1,
        nz: 1,
        nu: 1,
        nv: 1,
    };
    // SAFETY: `d` is a valid out-pointer.
    assert_eq!(unsafe { pg_supported_grid(4, &mut d) }, PG_ERR_OUT_OF_RANGE);
    assert_eq!(d.nx, 1, "a failed call wrote its out-parameter");
    for bad in [
        [8, 8, 8, 16, 9],
        [16, 16, 16, 16, 16],
        [0, 0, 0, 0, 0],
        [u32::MAX; 5],
    ] {
        let mut c = config();
        c.grid = PgGridDims {
            nx: bad[0],
            ny: bad[1],
            nz: bad[2],
            nu: bad[3],
            nv: bad[4],
        };
        assert_eq!(
            new_pipeline(scene, &c),
            Err(PG_ERR_UNSUPPORTED_GRID),
            "{bad:?}"
        );
    }
    // SAFETY: a live scene.
    unsafe { pg_scene_free(scene) };
}

#[test]
fn nan_and_invalid_configurations_are_errors() {
    type Change = fn(&mut PgPipelineConfig);
    let scene = mixed_scene();
    let nan = f32::NAN;
    let cases: [(Change, i32); 12] = [
        (|c| c.bounds_min.x = f32::NAN, PG_ERR_INVALID_BOUNDS),
        (|c| c.bounds_max.y = f32::INFINITY, PG_ERR_INVALID_BOUNDS),
        (|c| c.bounds_max = c.bounds_min, PG_ERR_INVALID_BOUNDS),
        (|c| c.window_base = PgVec3::default(), PG_ERR_INVALID_WINDOW),
        (|c| c.window_base.z = f32::NAN, PG_ERR_INVALID_WINDOW),
        (|c| c.azimuth_half = f32::NAN, PG_ERR_INVALID_WINDOW),
        (|c| c.elevation_half = 2.0, PG_ERR_INVALID_WINDOW),
        (
            |c| {
                c.culling = PG_CULLING_SAMPLED;
                c.error_factor = f32::NAN;
            },
            PG_ERR_INVALID_ERROR_FACTOR,
        ),
        (
            |c| {
                c.culling = PG_CULLING_SAMPLED;
                c.rays = 0;
            },
            PG_ERR_INVALID_RAYS,
        ),
        (|c| c.max_radius = f32::NAN, PG_ERR_INVALID_MAX_RADIUS),
        (|c| c.conversion = 7, PG_ERR_INVALID_ENUM),
        (|c| c.culling = 2, PG_ERR_INVALID_ENUM),
    ];
    for (i, (change, code)) in cases.iter().enumerate() {
        let mut c = config();
        change(&mut c);
        assert_eq!(new_pipeline(scene, &c), Err(*code), "case {i}");
    }
    // A radius the scene cannot take: the oriented box and the cylinder do not grow by one
    // (whatever the core says of each shape, the pipeline must refuse or accept as it does).
    let mut c = config();
    c.max_radius = 0.1;
    let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
    let core_says = Pipeline::new(
        Grid::<8, 8, 8, 16, 8>::new(
            Aabb::new(Vec3::new(-6.0, -1.0, -6.0), Vec3::new(6.0, 9.0, 6.0)),
            DirectionWindow::full(Vec3::Y).unwrap(),
            Conversion::Precise,
        )
        .unwrap(),
        mixed_colliders().as_slice(),
        Settings::default().with_max_radius(0.1).unwrap(),
        storage.as_storage(),
    )
    .map(|_| ())
    .map_err(|_| PG_ERR_RADIUS_UNSUPPORTED);
    let ffi_says = new_pipeline(scene, &c).map(|p| {
        // SAFETY: a live pipeline.
        unsafe { pg_pipeline_free(p) }
    });
    assert_eq!(ffi_says, core_says);

    // Shapes and materials: NaN parameters are errors and the scene is unchanged.
    let mut len = 0;
    let mut object = 99;
    let mut m = pg_material_default();
    // SAFETY: a live scene and valid pointers.
    unsafe {
        assert_eq!(pg_scene_len(scene, &mut len), PG_OK);
        assert_eq!(len, 6);
        let o = v(0.0, 0.0, 0.0);
        assert_eq!(
            pg_scene_add_sphere(scene, o, nan, null(), &mut object),
            PG_ERR_SHAPE_NON_FINITE
        );
        assert_eq!(
            pg_scene_add_sphere(scene, v(nan, 0.0, 0.0), 1.0, null(), &mut object),
            PG_ERR_SHAPE_NON_FINITE
        );
        assert_eq!(
            pg_scene_add_box(scene, v(1.0, 1.0, 1.0), o, null(), &mut object),
            PG_ERR_SHAPE_INVERTED_BOX
        );
        assert_eq!(
            pg_scene_add_cylinder(scene, o, o, 1.0, null(), &mut object),
            PG_ERR_SHAPE_ZERO_NORMAL
        );
        assert_eq!(
            pg_scene_add_capsule(scene, o, v(1.0, 0.0, 0.0), 0.0, null(), &mut object),
            PG_ERR_SHAPE_NON_POSITIVE_SIZE
        );
        let nan_q = PgQuat {
            x: nan,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        };
        assert_eq!(
            pg_scene_add_oriented_box(scene, o, v(1.0, 1.0, 1.0), nan_q, null(), &mut object),
            PG_ERR_SHAPE_NON_FINITE
        );
        m.restitution = nan;
        assert_eq!(
            pg_scene_add_sphere(scene, o, 1.0, &m, &mut object),
            PG_ERR_INVALID_RESTITUTION
        );
        m = pg_material_default();
        m.friction = -1.0;
        assert_eq!(
            pg_scene_add_sphere(scene, o, 1.0, &m, &mut object),
            PG_ERR_INVALID_FRICTION
        );
        m = pg_material_default();
        m.dampen = 2.0;
        assert_eq!(
            pg_scene_add_sphere(scene, o, 1.0, &m, &mut object),
            PG_ERR_INVALID_DAMPEN
        );
        m = pg_material_default();
        m.lifetime_loss = -1.0;
        assert_eq!(
            pg_scene_add_sphere(scene, o, 1.0, &m, &mut object),
            PG_ERR_INVALID_LIFETIME_LOSS
        );
        m = pg_material_default();
        m.min_kill_speed = 2.0;
        m.max_kill_speed = 1.0;
        assert_eq!(
            pg_scene_add_sphere(scene, o, 1.0, &m, &mut object),
            PG_ERR_INVALID_KILL_SPEEDS
        );
        m = pg_material_default();
        m.contact = 4;
        assert_eq!(
            pg_scene_add_sphere(scene, o, 1.0, &m, &mut object),
            PG_ERR_INVALID_ENUM
        );
        assert_eq!(pg_scene_len(scene, &mut len), PG_OK);
        assert_eq!((len, object), (6, 99));
    }

    // A NaN or non-positive dt.
    let p = new_pipeline(scene, &config()).unwrap();
    let (mut pos, mut vel) = particles(16);
    let before = bits(&vel);
    let parts = pg_particles(floats(&mut pos), floats(&mut vel), 16);
    let mut bad_radius = parts;
    bad_radius.radius = nan;
    // SAFETY: a live pipeline and valid arrays.
    unsafe {
        for dt in [nan, 0.0, -1.0, f32::INFINITY] {
            assert_eq!(
                pg_pipeline_step(p, &parts, dt, null_mut()),
                PG_ERR_INVALID_DT
            );
        }
        assert_eq!(
            pg_pipeline_step(p, &bad_radius, 0.1, null_mut()),
            PG_ERR_INVALID_RADIUS
        );
        bad_radius.radius = 0.5; // above the pipeline's max_radius of 0
        assert_eq!(
            pg_pipeline_step(p, &bad_radius, 0.1, null_mut()),
            PG_ERR_RADIUS_ABOVE_MAX
        );
        pg_pipeline_free(p);
        pg_scene_free(scene);
    }
    assert_eq!(bits(&vel), before);
}

/// The ABI's run-time scene, pipeline and step give the core's bits, events and statistics.
#[test]
fn steps_through_the_abi_equal_the_core() {
    for culling in [PG_CULLING_CONSERVATIVE, PG_CULLING_SAMPLED] {
        for mask in [u32::MAX, 1 << 3, 1] {
            let scene = mixed_scene();
            let mut c = config();
            c.culling = culling;
            c.nearest_shortcut = u32::from(mask != 1);
            c.plane_table = u32::from(mask == u32::MAX);
            let p = new_pipeline(scene, &c).unwrap();
            // SAFETY: a live scene, freed once; the pipeline holds its own copy.
            unsafe { pg_scene_free(scene) };

            let colliders = mixed_colliders();
            let settings = match culling {
                PG_CULLING_SAMPLED => Settings::sampled(16, 0.1, 4).unwrap(),
                _ => Settings::default(),
            }
            .with_nearest_shortcut(mask != 1);
            let grid = Grid::<8, 8, 8, 16, 8>::new(
                Aabb::new(Vec3::new(-6.0, -1.0, -6.0), Vec3::new(6.0, 9.0, 6.0)),
                DirectionWindow::full(Vec3::Y).unwrap(),
                Conversion::Precise,
            )
            .unwrap();
            // The core's storage as the ABI's configuration asks: with the plane table or not.
            if c.plane_table != 0 {
                let mut storage = Box::new(FixedStorage::<512, 1024, 4096, 512>::new());
                let st = storage.as_storage();
                let mut core = Pipeline::new(grid, colliders.as_slice(), settings, st).unwrap();
                compare(p, &mut core, mask);
            } else {
                let mut storage = Box::new(FixedStorage::<512, 1024, 4096>::new());
                let st = storage.as_storage();
                let mut core = Pipeline::new(grid, colliders.as_slice(), settings, st).unwrap();
                compare(p, &mut core, mask);
            }
            // SAFETY: a live pipeline, freed once.
            unsafe { pg_pipeline_free(p) };
        }
    }
}

fn compare<const NX: usize, const NY: usize, const NZ: usize, const NU: usize, const NV: usize>(
    p: *mut PgPipeline,
    core: &mut Pipeline<'_, &[Collider<AnyShape>], NX, NY, NZ, NU, NV>,
    mask: u32,
) {
    let n = 3000;
    let (mut pos, mut vel) = particles(n);
    let (mut pos_c, mut vel_c) = (pos.clone(), vel.clone());
    let mut life = vec![5.0f32; n];
    let mut life_c = life.clone();
    let mut slots = vec![HitEvent::default(); 256];
    let blank = PgHitEvent {
        particle: u32::MAX,
        object: 0,
        bounce: 0,
        fate: 0,
        point: PgVec3::default(),
        normal: PgVec3::default(),
        velocity_before: PgVec3::default(),
        velocity_after: PgVec3::default(),
        time: 0.0,
    };
    let mut events = vec![blank; 256];
    let mut reported = 0;
    for frame in 0..12 {
        let mut parts = pg_particles(floats(&mut pos), floats(&mut vel), n);
        parts.mask = mask;
        parts.life = life.as_mut_ptr();
        let mut stats = PgStepStats::default();
        let (mut count, mut dropped) = (0usize, 0u64);
        // SAFETY: a live pipeline; arrays valid for `n` particles and 256 events.
        let status = unsafe {
            if frame % 2 == 0 {
                pg_pipeline_step(p, &parts, 1.0 / 30.0, &mut stats)
            } else {
                pg_pipeline_step_events(
                    p,
                    &parts,
                    1.0 / 30.0,
                    events.as_mut_ptr(),
                    events.len(),
                    &mut count,
                    &mut dropped,
                    &mut stats,
                )
            }
        };
        assert_eq!(status, PG_OK);
        let mut buffer = EventBuffer::new(&mut slots);
        let core_stats = {
            let mut cp = Particles::new(&mut pos_c, &mut vel_c)
                .unwrap()
                .with_mask(mask)
                .with_life(&mut life_c)
                .unwrap();
            core.step_with(&mut cp, 1.0 / 30.0, &(), &mut buffer)
                .unwrap()
        };
        assert_eq!(stats, PgStepStats::from(core_stats), "frame {frame}");
        assert_eq!(bits(&pos), bits(&pos_c), "positions, frame {frame}");
        assert_eq!(bits(&vel), bits(&vel_c), "velocities, frame {frame}");
        assert_eq!(
            life.iter().map(|l| l.to_bits()).collect::<Vec<_>>(),
            life_c.iter().map(|l| l.to_bits()).collect::<Vec<_>>()
        );
        if frame % 2 == 1 {
            let held: Vec<PgHitEvent> = buffer.sorted().iter().map(PgHitEvent::from).collect();
            assert_eq!(dropped, buffer.dropped());
            assert_eq!(&events[..count], held.as_slice(), "events, frame {frame}");
            assert_eq!(count as u64 + dropped, stats.hits);
            reported += count;
        }
        // Gravity, on both sides alike.
        for (a, b) in vel.iter_mut().zip(vel_c.iter_mut()) {
            a.y -= 9.81 / 30.0;
            b.y -= 9.81 / 30.0;
        }
    }
    assert_ne!(bits(&pos), bits(&particles(n).0), "the particles moved");
    assert!(reported > 0, "hits were reported");
}

#[test]
fn hits_are_reported_and_overflow_counted() {
    let scene = new_scene();
    // SAFETY: a live scene.
    unsafe {
        assert_eq!(
            pg_scene_add_half_space(
                scene,
                v(0.0, 0.0, 0.0),
                v(0.0, 1.0, 0.0),
                null(),
                null_mut()
            ),
            PG_OK
        );
    }
    let p = new_pipeline(scene, &config()).unwrap();
    let n = 10;
    let mut pos: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new(i as f32 * 0.3 - 1.5, 0.5, 0.0))
        .collect();
    let mut vel = vec![Vec3::new(0.0, -10.0, 0.0); n];
    let parts = pg_particles(floats(&mut pos), floats(&mut vel), n);
    let mut events = Vec::with_capacity(4);
    let (mut count, mut dropped) = (0usize, 0u64);
    let mut stats = PgStepStats::default();
    // SAFETY: valid arrays; `events` has room for 4 (uninitialised) events.
    unsafe {
        assert_eq!(
            pg_pipeline_step_events(
                p,
                &parts,
                0.1,
                events.as_mut_ptr(),
                4,
                &mut count,
                &mut dropped,
                &mut stats
            ),
            PG_OK
        );
        events.set_len(count);
        pg_pipeline_free(p);
        pg_scene_free(scene);
    }
    assert_eq!(
        (count, dropped, stats.hits, stats.collisions),
        (4, 6, 10, 10)
    );
    let kept: Vec<u32> = events.iter().map(|e: &PgHitEvent| e.particle).collect();
    assert_eq!(kept, [0, 1, 2, 3], "the lowest particle indices are kept");
    for e in &events {
        assert_eq!((e.object, e.bounce, e.fate), (0, 0, PG_FATE_BOUNCED));
        assert_eq!(e.normal, v(0.0, 1.0, 0.0));
        assert!(e.velocity_after.y > 0.0);
    }
}

#[test]
fn handles_move_between_threads() {
    fn send<T: Send>(_: &T) {}
    let scene = mixed_scene();
    let p = new_pipeline(scene, &config()).unwrap();
    // SAFETY: `p` is a live handle from `pg_pipeline_new`, owned here and freed once.
    let owned = unsafe { Box::from_raw(p) };
    send(&owned);
    let stepped = std::thread::spawn(move || {
        let p = Box::into_raw(owned);
        let (mut pos, mut vel) = particles(100);
        let parts = pg_particles(floats(&mut pos), floats(&mut vel), 100);
        let mut stats = PgStepStats::default();
        // SAFETY: a live pipeline and valid arrays; freed once.
        unsafe {
            assert_eq!(pg_pipeline_step(p, &parts, 0.05, &mut stats), PG_OK);
            pg_pipeline_free(p);
        }
        stats.particles
    })
    .join()
    .unwrap();
    assert_eq!(stepped, 100);
    // SAFETY: a live scene.
    unsafe { pg_scene_free(scene) };
}

/// Free balls through the ABI: zeroed memory to start, the bits of the same steps without
/// balls, `carried` counted, the key written; a ball array overlapping the positions, a
/// misaligned one or a missing key is an error that changes nothing.
#[test]
fn free_balls_through_the_abi_keep_the_bits() {
    let scene = mixed_scene();
    let mut c = config();
    c.strategy = PG_STRATEGY_GRID;
    let with = new_pipeline(scene, &c).unwrap();
    let without = new_pipeline(scene, &c).unwrap();
    // SAFETY: a live scene, freed once; the pipelines hold their own copies.
    unsafe { pg_scene_free(scene) };
    let n = 3_000;
    let (mut pa, mut va) = particles(n);
    // Slow particles, so that balls last several steps.
    for v in &mut va {
        *v *= 0.05;
    }
    let (mut pb, mut vb) = (pa.clone(), va.clone());
    let mut balls = vec![PgFreeBall::default(); n];
    let mut key = 0u64;
    let mut carried = 0;
    for step in 0..20 {
        let plain = pg_particles(floats(&mut pa), floats(&mut va), n);
        let mut carrying = pg_particles(floats(&mut pb), floats(&mut vb), n);
        carrying.balls = balls.as_mut_ptr();
        carrying.clearance_key = &mut key;
        let (mut sa, mut sb) = (PgStepStats::default(), PgStepStats::default());
        // SAFETY: live pipelines; the arrays are valid for `n` particles and disjoint.
        unsafe {
            assert_eq!(
                pg_pipeline_step(without, &plain, 1.0 / 60.0, &mut sa),
                PG_OK
            );
            assert_eq!(
                pg_pipeline_step(with, &carrying, 1.0 / 60.0, &mut sb),
                PG_OK
            );
        }
        assert_eq!(bits(&pa), bits(&pb), "step {step}");
        assert_eq!(bits(&va), bits(&vb), "step {step}");
        assert_eq!((sa.collisions, sa.hits), (sb.collisions, sb.hits));
        assert_eq!(sa.carried, 0);
        carried += sb.carried;
    }
    assert_ne!(key, 0, "the key was not written");
    assert!(carried > 10_000, "balls were used: {carried}");

    // Bad ball arrays: errors, nothing changed.
    let before = (bits(&pb), bits(&vb));
    let mut bad = pg_particles(floats(&mut pb), floats(&mut vb), n);
    bad.balls = pb.as_mut_ptr().cast();
    bad.clearance_key = &mut key;
    // SAFETY: as above; the call must refuse the overlapping arrays before touching them.
    assert_eq!(
        unsafe { pg_pipeline_step(with, &bad, 1.0 / 60.0, null_mut()) },
        PG_ERR_OVERLAP
    );
    bad.balls = balls.as_mut_ptr();
    bad.clearance_key = null_mut();
    // SAFETY: as above.
    assert_eq!(
        unsafe { pg_pipeline_step(with, &bad, 1.0 / 60.0, null_mut()) },
        PG_ERR_NULL_POINTER
    );
    let mut raw = vec![0u8; n * 16 + 4];
    bad.balls = raw.as_mut_ptr().wrapping_add(1).cast();
    bad.clearance_key = &mut key;
    // SAFETY: as above (a misaligned pointer is refused before any access).
    assert_eq!(
        unsafe { pg_pipeline_step(with, &bad, 1.0 / 60.0, null_mut()) },
        PG_ERR_MISALIGNED
    );
    assert_eq!((bits(&pb), bits(&vb)), before);
    // SAFETY: live pipelines, freed once.
    unsafe {
        pg_pipeline_free(with);
        pg_pipeline_free(without);
    }
}
