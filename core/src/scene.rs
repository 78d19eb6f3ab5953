//! Scenes: the objects particles collide with, by static dispatch.
//!
//! A [`Scene`] is an indexed collection of objects, each a [`Collider`]: a [`Shape`] and its
//! [`Response`]. It is implemented for slices and arrays of one collider type and for tuples
//! of scenes, so a scene made only of spheres (`[Collider<Sphere>; N]`) compiles only sphere
//! code into the hot loop, and a mixed scene is a tuple such as
//! `([Collider<Sphere>; 1], [Collider<HalfSpace>; 1])`. Object indices run through the tuple's
//! members in order. For scenes assembled at run time from many kinds of shapes, a slice of
//! [`Collider<AnyShape>`](crate::shape::AnyShape) dispatches with one `match` per test.
//!
//! Each collider has collision *layers* (a 32-bit mask, every layer by default); a particle
//! group's mask ([`crate::Particles::with_mask`]) selects the layers it collides with. The
//! exact test is run with a [`Probe`]: the particle's radius and the group's mask.

use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::response::Response;
use crate::shape::{Plane, RayHit, Segments, Shape};
use glam::Vec3;

/// What the exact test is asked about one particle: its radius (0 for a point) and its
/// group's collision mask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// The particle's radius, `>= 0`.
    pub radius: f32,
    /// Layers the particle collides with.
    pub mask: u32,
}

impl Probe {
    /// A point that collides with every layer.
    pub const POINT: Probe = Probe {
        radius: 0.0,
        mask: u32::MAX,
    };
}

/// A shape with its response and collision layers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collider<S> {
    /// The solid.
    pub shape: S,
    /// What a hit does to a particle.
    pub response: Response,
    /// Collision layers: particles whose mask shares no bit with them pass through.
    pub layers: u32,
}

impl<S: Shape> Collider<S> {
    /// A collider on every layer.
    #[inline]
    #[must_use]
    pub const fn new(shape: S, response: Response) -> Self {
        Collider {
            shape,
            response,
            layers: u32::MAX,
        }
    }

    /// The collider on `layers` only.
    ///
    /// ```
    /// use pentagrid::{reference, shape::HalfSpace, Collider, Particles, Response, Settings};
    /// use glam::Vec3;
    /// const DEBRIS: u32 = 1 << 1;
    /// let floor = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())
    ///     .with_layers(DEBRIS)];
    /// let (mut p, mut v) = ([Vec3::new(0.0, 0.5, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
    /// // Smoke (layer 0) passes through the floor...
    /// let mut smoke = Particles::new(&mut p, &mut v).unwrap().with_mask(1 << 0);
    /// assert_eq!(reference::step(&floor, &mut smoke, 0.1, &Settings::default()).unwrap().collisions, 0);
    /// // ...debris does not.
    /// let (mut p, mut v) = ([Vec3::new(0.0, 0.5, 0.0)], [Vec3::new(0.0, -10.0, 0.0)]);
    /// let mut debris = Particles::new(&mut p, &mut v).unwrap().with_mask(DEBRIS);
    /// assert_eq!(reference::step(&floor, &mut debris, 0.1, &Settings::default()).unwrap().collisions, 1);
    /// ```
    #[inline]
    #[must_use]
    pub const fn with_layers(mut self, layers: u32) -> Self {
        self.layers = layers;
        self
    }

    /// Whether the probe's segment `origin + t d`, `t ∈ [0, 1]`, provably gets no hit from
    /// this collider: the layers do not match, or [`Shape::misses_segment`]. Branch-free.
    #[inline(always)]
    fn misses(&self, origin: Vec3, d: Vec3, probe: Probe) -> bool {
        (self.layers & probe.mask == 0) | self.shape.misses_segment(origin, d, probe.radius)
    }

    /// [`Collider::misses`] for every lane of `segments` (probes of layer mask `mask`),
    /// and-ed into `clear`. One branch for the block (the layers), then the shape's lanes.
    #[inline(always)]
    fn misses_block(&self, segments: &Segments, mask: u32, clear: &mut [bool; Segments::LANES]) {
        if self.layers & mask != 0 {
            self.shape.misses_segments(segments, clear);
        }
    }

    /// The exact test of this collider against a probe moving along `origin + t dir`.
    #[inline(always)]
    fn cast(&self, origin: Vec3, dir: Vec3, max_toi: f32, probe: Probe) -> Option<RayHit> {
        if self.layers & probe.mask == 0 {
            return None;
        }
        self.shape
            .cast_local_sphere(origin, dir, max_toi, probe.radius)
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

    /// [`Shape::separating_plane`] of object `object`. Default: `None` (no plane; the
    /// particles concerned take their exact test).
    #[inline]
    fn separating_plane(&self, object: usize, region: &Aabb) -> Option<Plane> {
        let _ = (object, region);
        None
    }

    /// [`Shape::point_distance_bound`] of object `object`. Default: `0.0` (no bound; the
    /// 5-D cell's thresholds alone decide).
    #[inline]
    fn point_distance_bound(&self, object: usize, p: Vec3) -> f32 {
        let _ = (object, p);
        0.0
    }

    /// [`Shape::approach_rate`] of object `object`. Default: `1.0` (true of every shape).
    #[inline]
    fn approach_rate(&self, object: usize, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        let _ = (object, region, axis, half_angle);
        1.0
    }

    /// The response of object `object`.
    fn response(&self, object: usize) -> Response;

    /// The collision layers of object `object`. Default: every layer.
    #[inline]
    fn layers(&self, object: usize) -> u32 {
        let _ = object;
        u32::MAX
    }

    /// Whether object `object`'s shape can grow by a particle radius
    /// ([`Shape::supports_radius`]). Default: `false`.
    #[inline]
    fn supports_radius(&self, object: usize) -> bool {
        let _ = object;
        false
    }

    /// The exact test of object `object` against a probe (a particle of `probe.radius` in a
    /// group of mask `probe.mask`) moving along `origin + t dir`: `None` if the layers do not
    /// match, else [`Shape::cast_local_sphere`]. The default ignores the radius (a point).
    #[inline]
    fn cast(
        &self,
        object: usize,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        probe: Probe,
    ) -> Option<RayHit> {
        if self.layers(object) & probe.mask == 0 {
            return None;
        }
        self.cast_ray(object, origin, dir, max_toi)
    }

    /// Whether the probe's segment `origin + t dir`, `t ∈ [0, 1]`, provably gets no hit from
    /// any object: `true` only if [`Scene::sweep`] would find none. The screen of the direct
    /// strategy ([`crate::direct`]): collections combine their colliders'
    /// [`Shape::misses_segment`] without branches. Default: every object's
    /// [`Scene::distance_lower_bound`] to the segment's box (grown by the radius and a
    /// rounding margin) is positive, or its layers do not match.
    #[inline]
    fn misses(&self, origin: Vec3, dir: Vec3, probe: Probe) -> bool {
        let region = crate::response::segment_region(origin, dir, probe.radius);
        (0..self.len()).all(|k| {
            (self.layers(k) & probe.mask == 0) | (self.distance_lower_bound(k, &region) > 0.0)
        })
    }

    /// [`Scene::misses`] for every lane of `segments` (probes of layer mask `mask`), and-ed
    /// into `clear`: lane `j` stays `true` only if it was and its probe misses every object.
    /// The answers are `misses`'s, bit for bit. The default runs the lanes in turn;
    /// collections override it to run each object over all lanes, which vectorises.
    #[inline(always)]
    fn misses_block(&self, segments: &Segments, mask: u32, clear: &mut [bool; Segments::LANES]) {
        for (j, c) in clear.iter_mut().enumerate() {
            let probe = Probe {
                radius: segments.radius[j],
                mask,
            };
            *c &= self.misses(segments.origin(j), segments.d(j), probe);
        }
    }

    /// The cost of [`Scene::misses`] in instructions per particle, roughly: the sum of the
    /// objects' [`Shape::screen_cost`], or `None` if one of them has no cheap screen (the
    /// default). [`Strategy::Auto`](crate::Strategy) uses it to choose between the direct
    /// strategy and the grid.
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        None
    }

    /// Test the probe's segment `origin + t dir`, `t ∈ [0, 1]`, against every object in index
    /// order ([`Scene::cast`]), keeping in `best` the earliest hit into a surface (see
    /// [`keep_earliest`]); object `k` is reported as `base + k`. Returns the number of objects
    /// tested. The default loops over [`Scene::cast`]; collections override it to iterate
    /// without index dispatch.
    #[inline]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        for k in 0..self.len() {
            if let Some(h) = self.cast(k, origin, dir, 1.0, probe) {
                keep_earliest(best, base + k, h, dir);
            }
        }
        self.len() as u32
    }

    /// [`Scene::sweep`] restricted to the objects whose [`Scene::distance_lower_bound`] to
    /// `region` (a box holding the whole segment, grown by the probe's radius and a rounding
    /// margin) is not positive: the same hits, for a bound check per object. Returns the
    /// number of exact tests. The default loops by index; collections override it.
    #[inline]
    fn sweep_within(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        region: &Aabb,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        let mut tests = 0;
        for k in 0..self.len() {
            if !(self.distance_lower_bound(k, region) > 0.0) {
                tests += 1;
                if let Some(h) = self.cast(k, origin, dir, 1.0, probe) {
                    keep_earliest(best, base + k, h, dir);
                }
            }
        }
        tests
    }
}

/// Whether a hit of the segment `origin + t dir`, `t ∈ [0, 1]` (the sweep's `max_toi = 1`)
/// is one the step resolves: the segment moves into the surface there (`dir · normal < 0`),
/// or it is an *end-point hit* (`toi >= 1`), which a shape reports when the segment's rounded
/// end point `origin + dir` is inside the solid or behind a face (see
/// [`crate::shape`]'s ray semantics) and which is kept whatever its normal says: for a
/// grazing segment past its closest approach the normal at the end point points along the
/// motion, and dropping the hit would leave the particle inside. A hit at `t = 0` moving out
/// of the surface (an origin inside) is not resolved, so a particle that starts inside a
/// solid leaves it. The one rule of every exact test: [`keep_earliest`], the pipeline's
/// nearest-object shortcut and the [kinematic](crate::kinematic) sweeps (with the relative
/// motion as `dir`). Two comparisons.
#[inline(always)]
#[must_use]
pub fn resolves(hit: &RayHit, dir: Vec3) -> bool {
    (hit.normal.dot(dir) < 0.0) | (hit.toi >= 1.0)
}

/// Keep `hit` of `object` in `best` if the step resolves it ([`resolves`]: the segment moves
/// into the surface there, or it is an end-point hit) and it is strictly earlier than the
/// current best. Visiting objects in index order therefore resolves ties to the lowest index
/// — the rule both paths share.
#[inline(always)]
pub fn keep_earliest(best: &mut Option<(usize, RayHit)>, object: usize, hit: RayHit, dir: Vec3) {
    if resolves(&hit, dir) && best.is_none_or(|(_, b)| hit.toi < b.toi) {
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
    fn separating_plane(&self, object: usize, region: &Aabb) -> Option<Plane> {
        self.get(object)?.shape.separating_plane(region)
    }
    #[inline]
    fn point_distance_bound(&self, object: usize, p: Vec3) -> f32 {
        self.get(object)
            .map_or(f32::INFINITY, |c| c.shape.point_distance_bound(p))
    }
    #[inline]
    fn approach_rate(&self, object: usize, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        self.get(object)
            .map_or(1.0, |c| c.shape.approach_rate(region, axis, half_angle))
    }
    #[inline]
    fn response(&self, object: usize) -> Response {
        self.get(object)
            .map_or_else(Response::default, |c| c.response)
    }
    #[inline]
    fn layers(&self, object: usize) -> u32 {
        self.get(object).map_or(0, |c| c.layers)
    }
    #[inline]
    fn supports_radius(&self, object: usize) -> bool {
        self.get(object).is_some_and(|c| c.shape.supports_radius())
    }
    #[inline]
    fn cast(
        &self,
        object: usize,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        probe: Probe,
    ) -> Option<RayHit> {
        self.get(object)?.cast(origin, dir, max_toi, probe)
    }
    #[inline(always)]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        for (k, c) in self.iter().enumerate() {
            if let Some(h) = c.cast(origin, dir, 1.0, probe) {
                keep_earliest(best, base + k, h, dir);
            }
        }
        <[Collider<S>]>::len(self) as u32
    }
    #[inline]
    fn sweep_within(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        region: &Aabb,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        let mut tests = 0;
        for (k, c) in self.iter().enumerate() {
            if c.shape.may_touch(region) {
                tests += 1;
                if let Some(h) = c.cast(origin, dir, 1.0, probe) {
                    keep_earliest(best, base + k, h, dir);
                }
            }
        }
        tests
    }
    #[inline(always)]
    fn misses(&self, origin: Vec3, dir: Vec3, probe: Probe) -> bool {
        self.iter()
            .fold(true, |all, c| all & c.misses(origin, dir, probe))
    }
    #[inline(always)]
    fn misses_block(&self, segments: &Segments, mask: u32, clear: &mut [bool; Segments::LANES]) {
        for c in self {
            c.misses_block(segments, mask, clear);
        }
    }
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        self.iter().try_fold(2u32, |sum, c| {
            Some(sum.saturating_add(c.shape.screen_cost()? + 2))
        })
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
    fn separating_plane(&self, object: usize, region: &Aabb) -> Option<Plane> {
        self.as_slice().separating_plane(object, region)
    }
    #[inline]
    fn point_distance_bound(&self, object: usize, p: Vec3) -> f32 {
        self.as_slice().point_distance_bound(object, p)
    }
    #[inline]
    fn approach_rate(&self, object: usize, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        self.as_slice()
            .approach_rate(object, region, axis, half_angle)
    }
    #[inline]
    fn response(&self, object: usize) -> Response {
        self.as_slice().response(object)
    }
    #[inline]
    fn layers(&self, object: usize) -> u32 {
        self.as_slice().layers(object)
    }
    #[inline]
    fn supports_radius(&self, object: usize) -> bool {
        self.as_slice().supports_radius(object)
    }
    #[inline]
    fn cast(
        &self,
        object: usize,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        probe: Probe,
    ) -> Option<RayHit> {
        self.as_slice().cast(object, origin, dir, max_toi, probe)
    }
    #[inline(always)]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        self.as_slice().sweep(base, origin, dir, probe, best)
    }
    #[inline]
    fn sweep_within(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        region: &Aabb,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        self.as_slice()
            .sweep_within(base, origin, dir, probe, region, best)
    }
    #[inline(always)]
    fn misses(&self, origin: Vec3, dir: Vec3, probe: Probe) -> bool {
        self.iter()
            .fold(true, |all, c| all & c.misses(origin, dir, probe))
    }
    #[inline(always)]
    fn misses_block(&self, segments: &Segments, mask: u32, clear: &mut [bool; Segments::LANES]) {
        for c in self {
            c.misses_block(segments, mask, clear);
        }
    }
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        self.as_slice().screen_cost()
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
    fn separating_plane(&self, object: usize, region: &Aabb) -> Option<Plane> {
        (**self).separating_plane(object, region)
    }
    #[inline]
    fn point_distance_bound(&self, object: usize, p: Vec3) -> f32 {
        (**self).point_distance_bound(object, p)
    }
    #[inline]
    fn approach_rate(&self, object: usize, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        (**self).approach_rate(object, region, axis, half_angle)
    }
    #[inline]
    fn response(&self, object: usize) -> Response {
        (**self).response(object)
    }
    #[inline]
    fn layers(&self, object: usize) -> u32 {
        (**self).layers(object)
    }
    #[inline]
    fn supports_radius(&self, object: usize) -> bool {
        (**self).supports_radius(object)
    }
    #[inline]
    fn cast(
        &self,
        object: usize,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        probe: Probe,
    ) -> Option<RayHit> {
        (**self).cast(object, origin, dir, max_toi, probe)
    }
    #[inline]
    fn sweep(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        (**self).sweep(base, origin, dir, probe, best)
    }
    #[inline]
    fn sweep_within(
        &self,
        base: usize,
        origin: Vec3,
        dir: Vec3,
        probe: Probe,
        region: &Aabb,
        best: &mut Option<(usize, RayHit)>,
    ) -> u32 {
        (**self).sweep_within(base, origin, dir, probe, region, best)
    }
    #[inline(always)]
    fn misses(&self, origin: Vec3, dir: Vec3, probe: Probe) -> bool {
        (**self).misses(origin, dir, probe)
    }
    #[inline(always)]
    fn misses_block(&self, segments: &Segments, mask: u32, clear: &mut [bool; Segments::LANES]) {
        (**self).misses_block(segments, mask, clear);
    }
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        (**self).screen_cost()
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
            fn separating_plane(&self, object: usize, region: &Aabb) -> Option<Plane> {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.separating_plane(o, region); }
                    o -= n;
                )+
                let _ = o;
                None
            }
            #[inline]
            fn point_distance_bound(&self, object: usize, p: Vec3) -> f32 {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.point_distance_bound(o, p); }
                    o -= n;
                )+
                let _ = o;
                f32::INFINITY
            }
            #[inline]
            fn approach_rate(&self, object: usize, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.approach_rate(o, region, axis, half_angle); }
                    o -= n;
                )+
                let _ = o;
                1.0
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
            fn layers(&self, object: usize) -> u32 {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.layers(o); }
                    o -= n;
                )+
                let _ = o;
                0
            }
            #[inline]
            fn supports_radius(&self, object: usize) -> bool {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.supports_radius(o); }
                    o -= n;
                )+
                let _ = o;
                false
            }
            #[inline]
            fn cast(&self, object: usize, origin: Vec3, dir: Vec3, max_toi: f32, probe: Probe) -> Option<RayHit> {
                let mut o = object;
                $(
                    let n = self.$idx.len();
                    if o < n { return self.$idx.cast(o, origin, dir, max_toi, probe); }
                    o -= n;
                )+
                let _ = o;
                None
            }
            #[inline]
            fn sweep(&self, base: usize, origin: Vec3, dir: Vec3, probe: Probe, best: &mut Option<(usize, RayHit)>) -> u32 {
                let mut b = base;
                let mut tests = 0;
                $(
                    tests += self.$idx.sweep(b, origin, dir, probe, best);
                    b += self.$idx.len();
                )+
                let _ = b;
                tests
            }
            #[inline]
            fn sweep_within(&self, base: usize, origin: Vec3, dir: Vec3, probe: Probe, region: &Aabb, best: &mut Option<(usize, RayHit)>) -> u32 {
                let mut b = base;
                let mut tests = 0;
                $(
                    tests += self.$idx.sweep_within(b, origin, dir, probe, region, best);
                    b += self.$idx.len();
                )+
                let _ = b;
                tests
            }
            #[inline(always)]
            fn misses(&self, origin: Vec3, dir: Vec3, probe: Probe) -> bool {
                true $(& self.$idx.misses(origin, dir, probe))+
            }
            #[inline(always)]
            fn misses_block(&self, segments: &Segments, mask: u32, clear: &mut [bool; Segments::LANES]) {
                $(self.$idx.misses_block(segments, mask, clear);)+
            }
            #[inline]
            fn screen_cost(&self) -> Option<u32> {
                Some(0u32 $(.saturating_add(self.$idx.screen_cost()?))+)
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
