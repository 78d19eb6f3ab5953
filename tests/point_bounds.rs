//! The per-particle bounds of the 5-D cells' lists: `Shape::point_distance_bound` never
//! exceeds the true distance from the point to the solid, computed in f64, for spheres (small
//! and huge radii, near and far from the origin), half-spaces of random orientation and
//! offset, and the default (bounding-box) bound of a box, a capsule and a transformed shape;
//! and a ray that hits the solid from the point travels at least that far (the exact test and
//! the bound agree, rounding included).
//!
//! Seeded (SplitMix64): the same cases on every run.

use glam::{DVec3, Quat, Vec3};
use pentagrid::shape::{Capsule, Cuboid, HalfSpace, Shape, Sphere, Transformed};
use pentagrid_scenarios::scenario::Rng;

const CASES: usize = 20_000;

fn point(rng: &mut Rng, scale: f32) -> Vec3 {
    Vec3::new(
        rng.symmetric(scale),
        rng.symmetric(scale),
        rng.symmetric(scale),
    )
}

fn unit(rng: &mut Rng) -> Vec3 {
    loop {
        let v = point(rng, 1.0);
        if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
            return v.normalize();
        }
    }
}

/// The ray from `p` along unit `u` never enters the solid before travelling `bound - slack`.
fn check_rays(shape: &dyn Shape, p: Vec3, bound: f32, slack: f32, rng: &mut Rng, what: &str) {
    for _ in 0..4 {
        let u = unit(rng);
        if let Some(h) = shape.cast_local_ray(p, u, f32::INFINITY) {
            assert!(
                h.toi >= bound - slack,
                "{what}: a ray from {p:?} along {u:?} hits at {} < bound {bound}",
                h.toi
            );
        }
    }
}

#[test]
fn sphere_point_bounds_are_below_the_distance() {
    let mut rng = Rng::new(11);
    for i in 0..CASES {
        let scale = [1.0, 100.0, 1.0e4, 1.0e6][i % 4];
        let c = point(&mut rng, scale);
        let r = [0.01, 1.0, 2.5, 1.0e3, 1.0e6][i % 5];
        let sphere = Sphere::new(c, r).unwrap();
        // Points around the surface, inside and out.
        let p = c + unit(&mut rng) * (r * rng.range(0.5, 1.5)) + point(&mut rng, 0.01);
        let bound = sphere.point_distance_bound(p);
        let truth = (p.as_dvec3() - c.as_dvec3()).length() - f64::from(r);
        assert!(
            f64::from(bound) <= truth.max(0.0),
            "sphere c={c:?} r={r}: bound {bound} above the distance {truth} from {p:?}"
        );
        check_rays(&sphere, p, bound, 0.0, &mut rng, "sphere");
    }
}

#[test]
fn half_space_point_bounds_are_below_the_distance() {
    let mut rng = Rng::new(12);
    for i in 0..CASES {
        let scale = [1.0, 100.0, 1.0e4, 1.0e5][i % 4];
        let n = unit(&mut rng);
        let on = point(&mut rng, scale);
        let plane = HalfSpace::new(on, n).unwrap();
        let p = on + point(&mut rng, 2.0);
        let bound = plane.point_distance_bound(p);
        let nd = plane.normal().as_dvec3();
        let truth = nd.dot(p.as_dvec3()) - nd.dot(on.as_dvec3());
        // Against the f64 plane through the stored offset, as the exact test sees it. The
        // shape covers the rounding in the magnitude of the offset; the part in the
        // magnitude of `p` (a few ulps of `|p|`) is the pipeline's margin, allowed here.
        let stored = nd.dot(p.as_dvec3()) - f64::from(plane.offset());
        let of_p = 1.0e-6 * p.as_dvec3().length();
        let slack = of_p + 1.0e-6 * on.as_dvec3().length();
        assert!(
            f64::from(bound) <= truth.max(0.0) + slack
                && f64::from(bound) <= stored.max(0.0) + of_p,
            "half-space n={n:?} through {on:?}: bound {bound} above {truth} / {stored} at {p:?}"
        );
        check_rays(&plane, p, bound, of_p as f32, &mut rng, "half-space");
    }
}

#[test]
fn default_point_bounds_are_below_the_distance() {
    let mut rng = Rng::new(13);
    for _ in 0..CASES / 4 {
        let c = point(&mut rng, 20.0);
        let h = Vec3::new(
            rng.range(0.1, 3.0),
            rng.range(0.1, 3.0),
            rng.range(0.1, 3.0),
        );
        let cuboid = Cuboid::new(c, h).unwrap();
        let capsule = Capsule::new(c - h, c + h, rng.range(0.1, 2.0)).unwrap();
        let turned = Transformed::new(
            Cuboid::new(Vec3::ZERO, h).unwrap(),
            Quat::from_axis_angle(unit(&mut rng), rng.range(0.0, 3.0)),
            c,
        )
        .unwrap();
        let p = c + point(&mut rng, 8.0);
        let shapes: [(&dyn Shape, &str); 3] = [
            (&cuboid, "box"),
            (&capsule, "capsule"),
            (&turned, "turned box"),
        ];
        for (shape, what) in shapes {
            let bound = shape.point_distance_bound(p);
            let b = shape.local_aabb();
            let gap = (b.min.as_dvec3() - p.as_dvec3())
                .max(p.as_dvec3() - b.max.as_dvec3())
                .max(DVec3::ZERO);
            assert!(
                f64::from(bound) <= gap.length() * (1.0 + 1e-6),
                "{what}: bound {bound} above the bounding box's distance {}",
                gap.length()
            );
            check_rays(shape, p, bound, 0.0, &mut rng, what);
        }
    }
}
