//! The bounding-volume-hierarchy baseline the game and dense scenes are compared against, in
//! `pentagrid bench` and the criterion benches (parry3d is a dependency of the program only).
//!
//! The game scene's 64 objects become parry3d shapes (balls, cuboids with poses, a
//! half-space, a triangle mesh) in one parry `Bvh` over their boxes, built once. Each
//! particle's step is one ray cast of its segment `p + t v dt`, `t ∈ [0, 1]`, through the
//! hierarchy, keeping the nearest hit into a surface; then the same response as the core's
//! (push-out by `skin`, `Response::reflect`, the rest of the step swept again, up to
//! `MAX_BOUNCES` hits), so the work per particle is the work a game would do with a BVH.

use glam::Vec3;
use parry3d::bounding_volume::Aabb as PAabb;
use parry3d::math::{Pose, Rotation as PRot, Vector as PVec};
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Ball, Cuboid, HalfSpace, Shape as _, TriMesh};
use pentagrid::response::skin;
use pentagrid::shape::Shape as _;
use pentagrid::Response;
use pentagrid_scenarios::game::{GameScene, Rock};
use std::cell::Cell;

fn pv(v: Vec3) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

fn gv(v: PVec) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// One object in parry's terms.
#[derive(Debug)]
enum Solid {
    Ball(Ball),
    Cuboid(Cuboid),
    HalfSpace(HalfSpace),
    Mesh(Box<TriMesh>),
}

impl Solid {
    /// Solid ray cast with normal (parry's `solid = true`).
    #[inline]
    fn cast(&self, pose: &Pose, ray: &Ray, max: f32) -> Option<(f32, PVec)> {
        let h = match self {
            Solid::Ball(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            Solid::Cuboid(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            Solid::HalfSpace(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            Solid::Mesh(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
        }?;
        Some((h.time_of_impact, h.normal))
    }
}

/// The game scene as a parry `Bvh` of parry shapes, with the objects' responses.
#[derive(Debug)]
pub struct BvhScene {
    bvh: Bvh,
    objects: Vec<(Pose, Solid)>,
    responses: Vec<Response>,
}

/// Extent of the ground's (unbounded) half-space in the hierarchy: far beyond the world.
const FAR: f32 = 1.0e4;

impl BvhScene {
    /// The parry twin of `scene` (the rock's triangles from `rock`).
    ///
    /// # Panics
    /// If the rock's triangles do not make a parry mesh (never for [`Rock::new`]).
    #[must_use]
    pub fn new(scene: &GameScene<'_>, rock: &Rock) -> BvhScene {
        let mut objects = Vec::new();
        let mut responses = Vec::new();
        let ground = &scene.0[0];
        let n = ground.shape.normal();
        let rot = PRot::from_rotation_arc(PVec::Y, pv(n));
        objects.push((
            Pose::from_parts(pv(n * ground.shape.offset()), rot),
            Solid::HalfSpace(HalfSpace::new(PVec::Y)),
        ));
        responses.push(ground.response);
        for c in &scene.1 {
            objects.push((
                Pose::from_translation(pv(c.shape.center())),
                Solid::Ball(Ball::new(c.shape.radius())),
            ));
            responses.push(c.response);
        }
        for c in &scene.2 {
            objects.push((
                Pose::from_translation(pv(c.shape.center())),
                Solid::Cuboid(Cuboid::new(pv(c.shape.half_extents()))),
            ));
            responses.push(c.response);
        }
        for c in &scene.3 {
            let q = c.shape.rotation();
            objects.push((
                Pose::from_parts(
                    pv(c.shape.translation()),
                    PRot::from_xyzw(q.x, q.y, q.z, q.w),
                ),
                Solid::Cuboid(Cuboid::new(pv(c.shape.shape().half_extents()))),
            ));
            responses.push(c.response);
        }
        let mesh = TriMesh::new(
            rock.vertices.iter().map(|&v| pv(v)).collect(),
            rock.indices.clone(),
        )
        .expect("valid mesh");
        objects.push((Pose::IDENTITY, Solid::Mesh(Box::new(mesh))));
        responses.push(scene.4[0].response);
        let boxes: Vec<PAabb> = objects
            .iter()
            .map(|(pose, s)| match s {
                // The half-space's box, clipped far outside the world.
                Solid::HalfSpace(_) => {
                    let b = scene.0[0].shape.local_aabb();
                    PAabb::new(
                        pv(b.min.max(Vec3::splat(-FAR))),
                        pv(b.max.min(Vec3::splat(FAR))),
                    )
                }
                Solid::Ball(b) => b.compute_aabb(pose),
                Solid::Cuboid(b) => b.compute_aabb(pose),
                Solid::Mesh(m) => m.compute_aabb(pose),
            })
            .collect();
        BvhScene {
            bvh: Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes),
            objects,
            responses,
        }
    }

    /// Nearest hit into a surface of the segment `p + t d`, `t ∈ [0, 1]`: object, time,
    /// normal.
    #[inline]
    fn cast(&self, p: Vec3, d: Vec3) -> Option<(usize, f32, Vec3)> {
        let ray = Ray::new(pv(p), pv(d));
        let normal = Cell::new(PVec::ZERO);
        let (k, toi) = self.bvh.cast_ray(&ray, 1.0, |leaf, best| {
            let (pose, solid) = &self.objects[leaf as usize];
            let (toi, n) = solid.cast(pose, &ray, best)?;
            // Only hits into a surface, as the core's exact test.
            if n.dot(ray.dir) < 0.0 && toi < best {
                normal.set(n);
                Some(toi)
            } else {
                None
            }
        })?;
        Some((k as usize, toi, gv(normal.get())))
    }

    /// One step of every particle of the slices: a ray cast per segment, the core's
    /// response. Returns how many particles hit something.
    pub fn step(
        &self,
        position: &mut [Vec3],
        velocity: &mut [Vec3],
        dt: f32,
        max_bounces: u32,
    ) -> u64 {
        let mut collisions = 0;
        for (pos, vel) in position.iter_mut().zip(velocity.iter_mut()) {
            let (mut p, mut v) = (*pos, *vel);
            let mut remaining = dt;
            let mut hits = 0;
            loop {
                let d = v * remaining;
                let Some((k, toi, n)) = self.cast(p, d) else {
                    p += d;
                    break;
                };
                let x = p + d * toi;
                p = x + n * skin(x);
                v = self.responses[k].reflect(v, n);
                hits += 1;
                remaining *= 1.0 - toi;
                if hits >= max_bounces || remaining <= 0.0 || remaining.is_nan() {
                    break;
                }
            }
            collisions += u64::from(hits > 0);
            *pos = p;
            *vel = v;
        }
        collisions
    }
}
