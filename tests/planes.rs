//! Separating planes (`Shape::separating_plane`) and the pipeline's plane table
//! (`Storage::with_planes`).
//!
//! A plane must hold the whole solid behind it: checked for every built-in shape on random
//! regions by sampling points of the solid (a point is in the solid when a ray from it hits at
//! `t = 0`). The pipeline with the plane table must give the same bits and the same counts as
//! without it, except for the exact tests it saves, which are counted in `plane_culled`.

use glam::{Quat, Vec3};
use pentagrid::shape::{
    Capsule, Cuboid, Cylinder, HalfSpace, Obb, Plane, Shape, Sphere, Transformed, Union,
};
use pentagrid::{Aabb, Conversion, DirectionWindow, Grid, Particles, Pipeline, Settings};
use pentagrid_tests::{
    first_difference, log_uniform, point_in, random_particles, random_rotation, unit_vector,
    Counts, HeapStorage, MixedScene, Rng,
};

/// Regions per shape.
const REGIONS: usize = 2_000;
/// Points sampled per region.
const POINTS: usize = 64;

/// A random box of side up to 4 somewhere in `[-10, 10]^3`.
fn random_region(rng: &mut Rng) -> Aabb {
    let c = point_in(rng, &Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0)));
    let h = Vec3::new(
        log_uniform(rng, 0.05, 2.0),
        log_uniform(rng, 0.05, 2.0),
        log_uniform(rng, 0.05, 2.0),
    );
    Aabb::new(c - h, c + h)
}

/// Whether `x` is in the solid (a ray from it hits at `t = 0`).
fn inside<S: Shape>(shape: &S, x: Vec3) -> bool {
    shape
        .cast_local_ray(x, Vec3::Y, 1.0)
        .is_some_and(|h| h.toi == 0.0)
}

/// Check `shape`'s planes over random regions; returns (planes given, solid points checked).
fn check_shape<S: Shape>(name: &str, shape: &S, sample_box: &Aabb, rng: &mut Rng) -> (u32, u64) {
    let (mut planes, mut points) = (0, 0u64);
    for _ in 0..REGIONS {
        let region = random_region(rng);
        let Some(Plane { normal, offset }) = shape.separating_plane(&region) else {
            continue;
        };
        planes += 1;
        assert!(
            normal.is_finite() && (normal.length() - 1.0).abs() < 1e-4 && offset.is_finite(),
            "{name}: plane {normal:?} {offset} for {region:?}"
        );
        for _ in 0..POINTS {
            let x = point_in(rng, sample_box);
            if inside(shape, x) {
                points += 1;
                let tol = 1e-4 * (1.0 + offset.abs() + x.abs().max_element());
                assert!(
                    normal.dot(x) <= offset + tol,
                    "{name}: solid point {x:?} in front of {normal:?} · x = {offset} \
                     (region {region:?})"
                );
            }
        }
    }
    (planes, points)
}

#[test]
fn every_shape_lies_behind_its_planes() {
    let mut rng = Rng::new(0x9_1A7E);
    let mut total = (0u32, 0u64);
    let mut add = |r: (u32, u64)| {
        total.0 += r.0;
        total.1 += r.1;
        r
    };
    let sphere = Sphere::new(Vec3::new(1.0, -2.0, 0.5), 2.5).unwrap();
    let b = Aabb::new(Vec3::new(-1.5, -4.5, -2.0), Vec3::new(3.5, 0.5, 3.0));
    let r = add(check_shape("sphere", &sphere, &b, &mut rng));
    assert!(r.0 > 1_000 && r.1 > 10_000, "sphere: {r:?}");

    let ground = HalfSpace::new(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.2, 1.0, -0.1)).unwrap();
    let b = Aabb::new(Vec3::splat(-12.0), Vec3::splat(12.0));
    let r = add(check_shape("half-space", &ground, &b, &mut rng));
    assert_eq!(r.0, REGIONS as u32, "a half-space always has its plane");

    let cuboid = Cuboid::new(Vec3::new(-2.0, 1.0, 0.0), Vec3::new(1.0, 0.2, 3.0)).unwrap();
    let b = Aabb::new(Vec3::new(-3.5, 0.5, -3.5), Vec3::new(-0.5, 1.5, 3.5));
    let r = add(check_shape("cuboid", &cuboid, &b, &mut rng));
    assert!(r.0 > 1_000, "cuboid: {r:?}");

    for k in 0..8 {
        let q = random_rotation(&mut rng);
        let obb = Obb::oriented(
            Vec3::new(0.5 * k as f32, 0.0, -1.0),
            Vec3::new(2.0, 0.3, 1.0),
            q,
        )
        .unwrap();
        let b = Aabb::new(Vec3::new(-3.0, -3.0, -4.0), Vec3::new(6.5, 3.0, 2.0));
        add(check_shape("oriented box", &obb, &b, &mut rng));
        let capsule = Capsule::new(
            Vec3::ZERO,
            unit_vector(&mut rng) * 3.0,
            0.4 + 0.1 * k as f32,
        )
        .unwrap();
        let b = Aabb::new(Vec3::splat(-4.5), Vec3::splat(4.5));
        add(check_shape("capsule", &capsule, &b, &mut rng));
        let cylinder = Cylinder::new(Vec3::ZERO, unit_vector(&mut rng) * 3.0, 0.7).unwrap();
        add(check_shape("cylinder", &cylinder, &b, &mut rng));
        let turned =
            Transformed::new(sphere, q, Vec3::new(0.0, 3.0 * k as f32 - 9.0, 0.0)).unwrap();
        let b = Aabb::new(Vec3::splat(-14.0), Vec3::splat(14.0));
        add(check_shape("transformed sphere", &turned, &b, &mut rng));
    }
    let union = Union::new(
        Sphere::new(Vec3::new(-2.0, 0.0, 0.0), 1.0).unwrap(),
        Cuboid::new(Vec3::new(2.0, 0.0, 0.0), Vec3::ONE).unwrap(),
    );
    let b = Aabb::new(Vec3::new(-3.5, -1.5, -1.5), Vec3::new(3.5, 1.5, 1.5));
    add(check_shape("union", &union, &b, &mut rng));
    let turned_box = Obb::oriented(
        Vec3::ZERO,
        Vec3::new(3.0, 0.1, 3.0),
        Quat::from_rotation_z(0.3),
    )
    .unwrap();
    let b = Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0));
    add(check_shape("thin oriented box", &turned_box, &b, &mut rng));
    eprintln!(
        "planes: {} planes checked against {} points of their solids",
        total.0, total.1
    );
    assert!(total.1 > 100_000, "{total:?}");
}

/// An oriented box's plane is one of its faces (not its world box's), where that one is
/// the better.
#[test]
fn an_oriented_box_gives_a_face_plane() {
    let q = Quat::from_rotation_z(0.5);
    let obb = Obb::oriented(Vec3::ZERO, Vec3::new(4.0, 0.2, 4.0), q).unwrap();
    let up = q * Vec3::Y;
    // A region straight above the slab's upper face.
    let c = up * 2.0;
    let region = Aabb::new(c - Vec3::splat(0.1), c + Vec3::splat(0.1));
    let p = obb.separating_plane(&region).unwrap();
    assert!((p.normal - up).length() < 1e-5, "{p:?}");
    assert!((p.offset - 0.2).abs() < 1e-5, "{p:?}");
}

type G = Grid<16, 16, 16, 16, 8>;

/// The pipeline with and without the plane table, from identical states over a mixed scene:
/// the same bits, the same categories; fewer exact tests with it.
#[test]
fn the_plane_table_saves_tests_and_changes_no_bit() {
    let region = Aabb::new(Vec3::splat(-8.0), Vec3::splat(8.0));
    let mut rng = Rng::new(0xB1A7E5);
    let mut saved = 0u64;
    let mut compared = 0u64;
    for scene_seed in 0..6 {
        let mixed = MixedScene::random(
            &mut Rng::new(scene_seed),
            &region,
            Counts {
                spheres: 6,
                cuboids: 4,
                obbs: 4,
                planes: 2,
            },
        );
        let scene = mixed.scene();
        let grid = G::new(
            region,
            DirectionWindow::full(Vec3::Y).unwrap(),
            Conversion::Fast,
        )
        .unwrap();
        let settings = if scene_seed % 2 == 0 {
            Settings::default()
        } else {
            Settings::sampled(8, 0.1, 4).unwrap()
        };
        let mut with = HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 17);
        let mut without = HeapStorage::new(G::POSITION_CELLS, 1 << 14, 1 << 17);
        let mut a = Pipeline::new(grid, &scene, settings, with.as_storage()).unwrap();
        let mut b = Pipeline::new(grid, &scene, settings, without.without_planes()).unwrap();
        let (mut pa, mut va) = random_particles(&mut rng, 20_000, &region, (0.5, 40.0));
        let (mut pb, mut vb) = (pa.clone(), va.clone());
        for step in 0..20 {
            let sa = a
                .step(&mut Particles::new(&mut pa, &mut va).unwrap(), 1.0 / 60.0)
                .unwrap();
            let sb = b
                .step(&mut Particles::new(&mut pb, &mut vb).unwrap(), 1.0 / 60.0)
                .unwrap();
            assert_eq!(
                first_difference(&pa, &va, &pb, &vb),
                None,
                "scene {scene_seed} step {step}"
            );
            assert_eq!(sb.plane_culled, 0);
            assert_eq!(
                sa.object_tests + sa.plane_culled,
                sb.object_tests,
                "{sa:?} {sb:?}"
            );
            let strip = |mut s: pentagrid::StepStats| {
                s.object_tests = 0;
                s.plane_culled = 0;
                s
            };
            assert_eq!(strip(sa), strip(sb), "scene {scene_seed} step {step}");
            saved += sa.plane_culled;
            compared += sa.particles;
        }
    }
    eprintln!("planes: {compared} particle-steps, {saved} exact tests saved, 0 bit differences");
    assert!(saved > 1_000, "{saved}");
}
