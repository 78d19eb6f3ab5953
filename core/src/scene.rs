//! Scenes: the objects particles collide with, by static dispatch.
//!
//! A [`Scene`] is an indexed collection of objects, each a [`Collider`]: a [`Shape`] and its
//! [`Response`]. It is implemented for slices and arrays of one collider type and for tuples
//! of scenes, so a scene made only of spheres (`[Collider<Sphere>; N]`) compiles only sphere
//! code into the hot loop, and a mixed scene is a tuple such as
//! `([Collider<Sphere>; 1], [Collider<HalfSpace>; 1])`. Object indices run through the tuple's
//! members in order. For scenes assembled at run time from many kinds of shapes, a slice of
//! [`Collider<AnyShape>`](crate::shape::AnyShape) dispatches with one `match` per test.

use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::response::Response;
use crate::shape::{RayHit, Shape};
use glam::Vec3;

/// A shape with its response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collider<S> {
    /// The solid.
    pub shape: S,
    /// What a hit does to a particle.
    pub response: Response,
}

impl<S: Shape> Collider<S> {
    /// A collider.
    #[inline]
    #[must_use]
    pub const fn new(shape: S, response: Response) -> Self {
        Collider { shape, response }
    }
}

/// An indexed set of objects. Every method must accept any `object < self.len()`; indices at
/// or above `len()` must not panic (the provided implementations answer "no hit").
pub trait Scene {
    /// Number of objects.
    fn len(&self) -> usize;

    /// Whether the scene has no objects.
    #[inline]
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// [`Shape::cast_local_ray`] of object `object`.
    fn cast_ray(&self, object: usize, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit>;

    /// [`Shape::distance_lower_bound`] of object `object`.
    fn distance_lower_bound(&self, object: usize, region: &Aabb) -> f32;

    /// [`Shape::cone_distance_bound`] of object `object`.
    fn cone_distance_bound(&self, object: usize, cone: &Cone) -> Option<f32>;

    /// The response of object `object`.
    fn response(&self, object: usize) -> Response;

    /// Test the segment `origin + t dir`, `t ∈ [0, 1]`, against every object in index order,
    /// keeping in `best` the earliest hit into a surface (see [`keep_earliest`]); object `k`
    /// is reported as `base + k`. Returns the number of objects tested. The default loops over
    /// [`Scene::cast_ray`]; collections override it to iterate without index dispatch.
    #[inline]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        for k in 0..self.len() {
            if let Some(h) = self.cast_ray(k, origin, dir, 1.0) {
                keep_earliest(best, base + k, h, dir);
            }
        }
        self.len() as u32
    }
}

/// Keep `hit` of `object` in `best` if the segment moves into the surface there
/// (`dir · normal < 0`) and it is strictly earlier than the current best. Visiting objects in
/// index order therefore resolves ties to the lowest index — the rule both paths share.
#[inline(always)]
pub fn keep_earliest(best: &mut Option<(usize, RayHit)>, object: usize, hit: RayHit, dir: Vec3) {
    if hit.normal.dot(dir) < 0.0 && best.is_none_or(|(_, b)| hit.toi < b.toi) {
        *best = Some((object, hit));
    }
}

impl<S: Shape> Scene for [Collider<S>] {
    #[inline]
    fn len(&self) -> usize {
        <[Collider<S>]>::len(self)
    }
    #[inline]
    fn cast_ray(&self, object: usize, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.get(object)?.shape.cast_local_ray(origin, dir, max_toi)
    }
    #[inline]
    fn distance_lower_bound(&self, object: usize, region: &Aabb) -> f32 {
        self.get(object)
            .map_or(f32::INFINITY, |c| c.shape.distance_lower_bound(region))
    }
    #[inline]
    fn cone_distance_bound(&self, object: usize, cone: &Cone) -> Option<f32> {
        self.get(object)?.shape.cone_distance_bound(cone)
    }
    #[inline]
    fn response(&self, object: usize) -> Response {
        self.get(object)
            .map_or_else(Response::default, |c| c.response)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        for (k, c) in self.iter().enumerate() {
            if let Some(h) = c.shape.cast_local_ray(origin, dir, 1.0) {
                keep_earliest(best, base + k, h, dir);
            }
        }
        <[Collider<S>]>::len(self) as u32
    }
}

impl<S: Shape, const N: usize> Scene for [Collider<S>; N] {
    #[inline]
    fn len(&self) -> usize {
        N
    }
    #[inline]
    fn cast_ray(&self, object: usize, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.as_slice().cast_ray(object, origin, dir, max_toi)
    }
    #[inline]
    fn distance_lower_bound(&self, object: usize, region: &Aabb) -> f32 {
        self.as_slice().distance_lower_bound(object, region)
    }
    #[inline]
    fn cone_distance_bound(&self, object: usize, cone: &Cone) -> Option<f32> {
        self.as_slice().cone_distance_bound(object, cone)
    }
    #[inline]
    fn response(&self, object: usize) -> Response {
        self.as_slice().response(object)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        self.as_slice().sweep(base, origin, dir, best)
    }
}

impl<T: Scene + ?Sized> Scene for &T {
    #[inline]
    fn len(&self) -> usize {
        (**self).len()
    }
    #[inline]
    fn cast_ray(&self, object: usize, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        (**self).cast_ray(object, origin, dir, max_toi)
    }
    #[inline]
    fn distance_lower_bound(&self, object: usize, region: &Aabb) -> f32 {
        (**self).distance_lower_bound(object, region)
    }
    #[inline]
    fn cone_distance_bound(&self, object: usize, cone: &Cone) -> Option<f32> {
        (**self).cone_distance_bound(object, cone)
    }
    #[inline]
    fn response(&self, object: usize) -> Response {
        (**self).response(object)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        (**self).sweep(base, origin, dir, best)
    }
}

macro_rules! tuple_scene {
    ($($name:ident $idx:tt),+) => {
        impl<$($name: Scene),+> Scene for ($($name,)+) {
            #[inline]
            fn len(&self) -> usize {
                0 $(+ self.$idx.len())+
            }
            #[inline]
            fn cast_ray(&self, object: usize, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.cast_ray(o, origin, dir, max_toi); }
                    o -= n;
                )+
                let _ = o;
                None
            }
            #[inline]
            fn distance_lower_bound(&self, object: usize, region: &Aabb) -> f32 {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.distance_lower_bound(o, region); }
                    o -= n;
                )+
                let _ = o;
                f32::INFINITY
            }
            #[inline]
            fn cone_distance_bound(&self, object: usize, cone: &Cone) -> Option<f32> {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.cone_distance_bound(o, cone); }
                    o -= n;
                )+
                let _ = o;
                None
            }
            #[inline]
            fn response(&self, object: usize) -> Response {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.response(o); }
                    o -= n;
                )+
                let _ = o;
                Response::default()
            }
            #[inline]
            fn sweep(&self, base: usize, origin: Vec3, dir: Vec3, best: &mut Option<(usize, RayHit)>) -> u32 {
                let mut b = base;
                let mut tests = 0;
                $(
                    tests += self.$idx.sweep(b, origin, dir, best);
                    b += self.$idx.len();
                )+
                let _ = b;
                tests
            }
        }
    };
}

tuple_scene!(A 0);
tuple_scene!(A 0, B 1);
tuple_scene!(A 0, B 1, C 2);
tuple_scene!(A 0, B 1, C 2, D 3);
tuple_scene!(A 0, B 1, C 2, D 3, E 4);
tuple_scene!(A 0, B 1, C 2, D 3, E 4, F 5);
