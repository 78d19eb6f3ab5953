//! Shapes: what particles collide with.
//!
//! A shape answers one required query, [`Shape::cast_local_ray`]: where a ray first enters the
//! solid, in the shape's own frame (as parry's `RayCast`). It also reports a bounding volume
//! ([`Shape::local_aabb`]), from which default culling bounds are derived, so a user shape
//! works with every part of the pipeline by writing those two methods. Shapes that know
//! tighter bounds override [`Shape::distance_lower_bound`] and [`Shape::cone_distance_bound`].
//!
//! # Ray semantics (*solid* shapes)
//! For the ray `origin + t * dir`, `t ∈ [0, max_toi]` (`dir` need not be unit length; `t` is
//! in units of `dir`):
//! - if `origin` is inside the solid or on its boundary, the hit is at `t = 0` with the
//!   outward normal of the nearest boundary;
//! - otherwise the hit is the smallest `t` where the ray enters the solid, with the outward
//!   unit normal there;
//! - **the end-point rule**: for a finite `max_toi`, if the segment's *rounded* end point
//!   `origin + dir * max_toi` — that `f32` expression, the one a particle's final position
//!   is computed with — is inside the solid, there is a hit with `t <= max_toi` even when the
//!   exact segment stops short of the surface: the entry if one is found, else `t = max_toi`
//!   with the outward normal at the end point (an *end-point hit*). For a two-sided
//!   [`TriMesh`], which has no inside, "inside" reads "behind a face, as seen from the side
//!   the exact segment ends on": the short segment from the exact end to the rounded one
//!   crosses a face, and the normal faces the exact end;
//! - `None` when the ray does not reach the solid within `max_toi`.
//!
//! Far from the origin the end-point rule is what keeps particles out: `p + v dt` rounds by up
//! to half an ulp per coordinate (0.0039 units at 1e5, 0.031 at 1e6), so a segment that passes
//! just outside a surface can end just inside it. The rule's cost is in the miss path: one
//! inside test of the end point (a comparison for a half-space, a distance for a sphere, a
//! point query down the hierarchy for a mesh).
//!
//! Limits, the same for every built-in shape (and the contract of [`Shape`]):
//! - a NaN or negative `max_toi` is `None`, whatever the origin;
//! - `max_toi = +∞` is an unbounded ray (no end point, so no end-point rule);
//! - with `max_toi = 0` the only possible hit is `t = 0`: an origin inside or on the surface;
//! - a returned `toi` is finite and in `[0, max_toi]` (an entry beyond `f32`, such as a tiny
//!   direction on an unbounded ray, is `None`), and the normal is a finite unit vector.
//!
//! [`Shape::cast_local_sphere`] follows the same rules for the grown solid (the end point
//! within the radius of the solid is inside).
//!
//! The exact particle test ([`crate::scene::resolves`]) keeps the hits where the particle
//! moves *into* the surface (`dir · normal < 0`), so a particle that starts inside a solid is
//! turned outward and is never trapped, and every end-point hit (`toi >= max_toi`, with the
//! sweep's `max_toi = 1`) whatever its normal says; the sampled cone test uses `t = 0` hits to
//! see that a cone's apex is inside.

mod capsule;
mod csg;
mod cuboid;
mod cylinder;
mod geom;
mod half_space;
mod height_field;
mod inverted;
mod sdf;
mod sphere;
mod transformed;
mod tri_mesh;

pub use capsule::Capsule;
pub use csg::{Difference, Intersection, RaySpans, Span, SpanList, Union, MAX_SPANS};
pub use cuboid::Cuboid;
pub use cylinder::Cylinder;
pub use half_space::HalfSpace;
pub use height_field::HeightField;
pub use inverted::Inverted;
pub use sdf::{Sdf, SphereTraced};
pub use sphere::Sphere;
pub use transformed::{Obb, Transformed};
pub use tri_mesh::{BvhNode, MeshMode, TriMesh};

use crate::aabb::Aabb;
use crate::cone::Cone;
use glam::Vec3;

/// Where a ray enters a shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Time of impact, in units of the ray's direction vector, in `[0, max_toi]`.
    pub toi: f32,
    /// Outward unit normal of the surface at the hit point.
    pub normal: Vec3,
}

/// A plane with a solid behind it: the solid lies in `normal · x <= offset` (see
/// [`Shape::separating_plane`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal, pointing away from the solid.
    pub normal: Vec3,
    /// The plane is `normal · x = offset`.
    pub offset: f32,
}

impl Plane {
    /// The face plane of box `solid` that box `region` is furthest in front of (the largest
    /// gap along an axis, which may be negative when the boxes overlap), or `None` if every
    /// face is at infinity or a box is NaN.
    #[must_use]
    pub fn between_boxes(solid: &Aabb, region: &Aabb) -> Option<Plane> {
        let mut best: Option<(f32, Plane)> = None;
        for axis in 0..3 {
            let e = Vec3::AXES[axis];
            // The region on the axis's positive side of the solid, then on its negative side.
            for (gap, normal, offset) in [
                (region.min[axis] - solid.max[axis], e, solid.max[axis]),
                (solid.min[axis] - region.max[axis], -e, -solid.min[axis]),
            ] {
                if !gap.is_nan() && offset.is_finite() && best.is_none_or(|(g, _)| gap > g) {
                    best = Some((gap, Plane { normal, offset }));
                }
            }
        }
        best.map(|(_, p)| p)
    }
}

/// A solid that particles collide with. See the [module docs](self) for the ray semantics.
///
/// Implementations must be deterministic functions of their inputs (no hidden state) and must
/// not panic for any finite or non-finite input.
///
/// # Contract of the ray queries
/// What the pipeline relies on, and every built-in shape provides (`tests/far_surfaces.rs`
/// checks each):
/// - **nothing ends inside**: for a finite `max_toi`, if `origin + dir * max_toi` (computed
///   exactly so, in `f32`) is inside the solid, or behind a face of a shell as seen from the
///   side the exact segment ends on, the query returns a hit with `toi <= max_toi` — at
///   `max_toi` with the normal at that point if the exact segment does not reach the
///   surface. Far from the origin that end point is off the exact one by up to half an ulp
///   per coordinate; a shape that decides only on the exact segment lets particles end a
///   rounding inside it (and pass through a two-sided one);
/// - a NaN or negative `max_toi` gives `None`; `max_toi = 0` can only give the `t = 0` hit of
///   an origin inside or on the surface; `max_toi = +∞` is an unbounded ray;
/// - a returned `toi` is finite and in `[0, max_toi]`, the normal a finite unit vector.
pub trait Shape {
    /// First entry of `origin + t * dir`, `t ∈ [0, max_toi]`, into the solid, in the shape's
    /// local frame, with the end-point rule and limits of the [trait docs](Shape). Cost: O(1)
    /// for the built-in shapes but meshes and height fields.
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit>;

    /// A box containing the solid, in the local frame. May be unbounded.
    fn local_aabb(&self) -> Aabb;

    /// First contact of a sphere of `radius` (`>= 0`) whose centre moves along
    /// `origin + t * dir`, `t ∈ [0, max_toi]`, with the solid: the ray query against the solid
    /// grown by `radius` (its Minkowski sum with the ball). The normal is the outward unit
    /// normal of the grown solid at the centre's contact point (the direction from the contact
    /// point on the solid to the centre); a sphere that starts touching or overlapping the
    /// solid hits at `t = 0`. With `radius == 0` it is [`Shape::cast_local_ray`], bit for bit.
    ///
    /// Shapes that implement it exactly say so with [`Shape::supports_radius`]; the default
    /// ignores the radius (a point query), and a pipeline refuses a particle radius for a
    /// scene holding such a shape.
    #[inline]
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        let _ = radius;
        self.cast_local_ray(origin, dir, max_toi)
    }

    /// Whether [`Shape::cast_local_sphere`] is exact for a radius above zero. Default `false`.
    #[inline]
    fn supports_radius(&self) -> bool {
        false
    }

    /// A lower bound on the distance from any point of `region` to the solid (0 if they may
    /// touch). Used to cull whole position cells. Default: the box-to-bounding-box distance.
    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        self.local_aabb().distance_to_aabb(region)
    }

    /// Whether `region` may touch the solid: exactly `!(distance_lower_bound(region) > 0)`,
    /// for the exact path's filter, which needs only the sign; a shape whose bound is costly
    /// (a mesh's descent of its hierarchy) answers "no" sooner where it can. Default: that
    /// expression.
    #[inline]
    fn may_touch(&self, region: &Aabb) -> bool {
        !(self.distance_lower_bound(region) > 0.0)
    }

    /// A lower bound on the distance from the cone's apex to any point of the solid that lies
    /// inside the cone, or `None` if the cone provably does not meet the solid. Used by
    /// conservative culling. Default: the same bound for the bounding box's circumscribed
    /// sphere (0 for an unbounded box).
    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        let b = self.local_aabb();
        if !b.is_finite() {
            return Some(0.0);
        }
        let d = b.distance_to_point(cone.apex);
        cone.sphere_distance_bound(b.center(), b.half_extents().length())
            .map(|m| m.max(d))
    }

    /// A lower bound on the distance from the point `p` to the solid (at most 0 if `p` may be
    /// inside), rounding included: the pipeline compares it, per particle, with the travel of
    /// a particle at `p` (see [`Shape::approach_rate`]). It must be cheap (a few operations):
    /// it runs for every particle whose 5-D cell's thresholds it reaches. Default: the
    /// distance to the bounding box ([`Shape::local_aabb`]; 0 for an unbounded box).
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        let d = self.local_aabb().distance_to_point(p);
        if d.is_finite() {
            d
        } else {
            0.0
        }
    }

    /// A rate `w` in `[0, 1]` such that a particle that starts in `region` and moves along
    /// any unit direction within `half_angle` (radians) of the unit `axis` brings its
    /// distance to the solid down by at most `w` per unit of travel, as far as the lower
    /// bounds go: for every point `p` of `region`, such direction `u` and radius `r >= 0`, if
    /// the ball of radius `r` at `p + t u` (`t >= 0`) touches the solid then `t w >= b - r`,
    /// for `b` both [`Shape::point_distance_bound`] of `p` and
    /// [`Shape::distance_lower_bound`] of `region`. Rounding is the implementation's to
    /// cover (round `w` up), all but the few ulps by which a stored unit vector is not of
    /// length 1, which the pipeline's margin of `1e-5` of the travel covers.
    ///
    /// Default `1.0`, which holds for every shape: a distance lower bound can only shrink
    /// by as much as the particle travels. A half-space answers the largest speed at which
    /// the directions approach its plane (0 when none does); a sphere, the largest at which
    /// they approach the tangent plane at the point nearest `p`, over every `p` of the region.
    #[inline]
    fn approach_rate(&self, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        let _ = (region, axis, half_angle);
        1.0
    }

    /// A plane with the whole solid behind it ([`Plane`]), chosen for particles in `region`,
    /// or `None`. The pipeline keeps one per position cell for the cell's nearest object: a
    /// particle that can reach only that object and whose step starts and ends in front of
    /// the plane cannot touch it, and moves without an exact test. The more of the region's
    /// motions stay in front, the better. Default: [`Plane::between_boxes`] of the bounding
    /// box and the region.
    #[inline]
    fn separating_plane(&self, region: &Aabb) -> Option<Plane> {
        Plane::between_boxes(&self.local_aabb(), region)
    }

    /// Whether a sphere of `radius` whose centre moves along `origin + t d`, `t ∈ [0, 1]`,
    /// provably gets no hit: `true` only if [`Shape::cast_local_sphere`]`(origin, d, 1.0,
    /// radius)` is `None`. `false` is always a correct answer (the exact test decides). The
    /// direct strategy ([`crate::direct`]) screens every particle with it, so it should be
    /// branch-free and a few dozen instructions at most; the built-in convex shapes repeat
    /// their exact test's own first rejection, so the screen and the test never disagree.
    /// Default: the segment's box, grown by `radius` and a rounding margin, is beyond
    /// [`Shape::distance_lower_bound`] (the test the pipeline uses to skip far objects).
    #[inline]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        self.distance_lower_bound(&crate::response::segment_region(origin, d, radius)) > 0.0
    }

    /// [`Shape::misses_segment`] of every lane of `segments`, and-ed into `clear`: lane `j`
    /// stays `true` only if it was and the shape misses that lane's segment. The default runs
    /// the lanes in turn on the same expressions, so the answers are `misses_segment`'s bit
    /// for bit; the lanes are independent, so where `misses_segment` is branch-free the loop
    /// compiles to vector instructions (the direct strategy's screen runs through it).
    #[inline(always)]
    fn misses_segments(&self, segments: &Segments, clear: &mut [bool; Segments::LANES]) {
        for (j, c) in clear.iter_mut().enumerate() {
            *c &= self.misses_segment(segments.origin(j), segments.d(j), segments.radius[j]);
        }
    }

    /// The cost of [`Shape::misses_segment`] in instructions, roughly (a sphere's is about
    /// 20), or `None` if the screen is not cheap or rarely decides (the default). The
    /// [`Strategy::Auto`](crate::Strategy) choice adds them up over the scene.
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        None
    }
}

impl<S: Shape + ?Sized> Shape for &S {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        (**self).cast_local_ray(origin, dir, max_toi)
    }
    #[inline]
    fn local_aabb(&self) -> Aabb {
        (**self).local_aabb()
    }
    #[inline]
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        (**self).cast_local_sphere(origin, dir, max_toi, radius)
    }
    #[inline]
    fn supports_radius(&self) -> bool {
        (**self).supports_radius()
    }
    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        (**self).distance_lower_bound(region)
    }
    #[inline]
    fn may_touch(&self, region: &Aabb) -> bool {
        (**self).may_touch(region)
    }
    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        (**self).cone_distance_bound(cone)
    }
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        (**self).point_distance_bound(p)
    }
    #[inline]
    fn approach_rate(&self, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        (**self).approach_rate(region, axis, half_angle)
    }
    #[inline]
    fn separating_plane(&self, region: &Aabb) -> Option<Plane> {
        (**self).separating_plane(region)
    }
    #[inline]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        (**self).misses_segment(origin, d, radius)
    }
    #[inline(always)]
    fn misses_segments(&self, segments: &Segments, clear: &mut [bool; Segments::LANES]) {
        (**self).misses_segments(segments, clear);
    }
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        (**self).screen_cost()
    }
}

/// The segments of a block of [`Segments::LANES`] probes, as separate arrays: lane `j` moves
/// from `(x[j], y[j], z[j])` along `(dx[j], dy[j], dz[j])`, `t ∈ [0, 1]`, with radius
/// `radius[j]` (`>= 0`). The unit of [`Shape::misses_segments`] and
/// [`Scene::misses_block`](crate::Scene::misses_block): one screen runs over all lanes at
/// once, which the compiler turns into vector instructions. Unused lanes of a partial block
/// hold any values; their answers are ignored. 224 bytes:
///
/// ```
/// assert_eq!(core::mem::size_of::<pentagrid::shape::Segments>(), 224);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Segments {
    /// Start points, x.
    pub x: [f32; Segments::LANES],
    /// Start points, y.
    pub y: [f32; Segments::LANES],
    /// Start points, z.
    pub z: [f32; Segments::LANES],
    /// Displacements, x.
    pub dx: [f32; Segments::LANES],
    /// Displacements, y.
    pub dy: [f32; Segments::LANES],
    /// Displacements, z.
    pub dz: [f32; Segments::LANES],
    /// Probe radii.
    pub radius: [f32; Segments::LANES],
}

impl Segments {
    /// Lanes of a block.
    pub const LANES: usize = 8;

    /// Lane `j`'s start point (`j < LANES`).
    #[inline(always)]
    #[must_use]
    pub fn origin(&self, j: usize) -> Vec3 {
        Vec3::new(self.x[j], self.y[j], self.z[j])
    }

    /// Lane `j`'s displacement (`j < LANES`).
    #[inline(always)]
    #[must_use]
    pub fn d(&self, j: usize) -> Vec3 {
        Vec3::new(self.dx[j], self.dy[j], self.dz[j])
    }

    /// Set lane `j` (`j < LANES`).
    #[inline(always)]
    pub fn set(&mut self, j: usize, origin: Vec3, d: Vec3, radius: f32) {
        self.x[j] = origin.x;
        self.y[j] = origin.y;
        self.z[j] = origin.z;
        self.dx[j] = d.x;
        self.dy[j] = d.y;
        self.dz[j] = d.z;
        self.radius[j] = radius;
    }
}

/// Whether the segment `origin + t d`, `t ∈ [0, 1]`, provably misses the closed box: its own
/// bounding box is disjoint from `b` on some axis. Cheap (12 comparisons); `false` for NaN.
#[inline(always)]
pub(crate) fn segment_misses_box(origin: Vec3, d: Vec3, b: &Aabb) -> bool {
    let end = origin + d;
    let lo = origin.min(end);
    let hi = origin.max(end);
    (lo.x > b.max.x)
        | (lo.y > b.max.y)
        | (lo.z > b.max.z)
        | (hi.x < b.min.x)
        | (hi.y < b.min.y)
        | (hi.z < b.min.z)
}

/// Validate a finite vector.
#[inline]
pub(crate) fn finite3(v: Vec3) -> Result<Vec3, crate::ShapeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(crate::ShapeError::NonFinite)
    }
}

/// Any built-in shape, for scenes assembled at run time (scene files). Costs one `match` per
/// query; scenes known at compile time should use the concrete types instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyShape {
    /// A half-space.
    HalfSpace(HalfSpace),
    /// A sphere.
    Sphere(Sphere),
    /// An axis-aligned box.
    Cuboid(Cuboid),
    /// An oriented box.
    Obb(Obb),
    /// A capsule.
    Capsule(Capsule),
    /// A cylinder.
    Cylinder(Cylinder),
    /// A box-shaped container (the outside of the box is solid: [`Inverted`]).
    InvertedCuboid(Inverted<Cuboid>),
    /// A spherical container.
    InvertedSphere(Inverted<Sphere>),
    /// An oriented box-shaped container.
    InvertedObb(Inverted<Obb>),
    /// A capsule-shaped container.
    InvertedCapsule(Inverted<Capsule>),
    /// A cylindrical container.
    InvertedCylinder(Inverted<Cylinder>),
}

macro_rules! any_dispatch {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            AnyShape::HalfSpace($s) => $e,
            AnyShape::Sphere($s) => $e,
            AnyShape::Cuboid($s) => $e,
            AnyShape::Obb($s) => $e,
            AnyShape::Capsule($s) => $e,
            AnyShape::Cylinder($s) => $e,
            AnyShape::InvertedCuboid($s) => $e,
            AnyShape::InvertedSphere($s) => $e,
            AnyShape::InvertedObb($s) => $e,
            AnyShape::InvertedCapsule($s) => $e,
            AnyShape::InvertedCylinder($s) => $e,
        }
    };
}

impl Shape for AnyShape {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        any_dispatch!(self, s => s.cast_local_ray(origin, dir, max_toi))
    }
    #[inline]
    fn local_aabb(&self) -> Aabb {
        any_dispatch!(self, s => s.local_aabb())
    }
    #[inline]
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        any_dispatch!(self, s => s.cast_local_sphere(origin, dir, max_toi, radius))
    }
    #[inline]
    fn supports_radius(&self) -> bool {
        any_dispatch!(self, s => s.supports_radius())
    }
    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        any_dispatch!(self, s => s.distance_lower_bound(region))
    }
    #[inline]
    fn may_touch(&self, region: &Aabb) -> bool {
        any_dispatch!(self, s => s.may_touch(region))
    }
    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        any_dispatch!(self, s => s.cone_distance_bound(cone))
    }
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        any_dispatch!(self, s => s.point_distance_bound(p))
    }
    #[inline]
    fn approach_rate(&self, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        any_dispatch!(self, s => s.approach_rate(region, axis, half_angle))
    }
    #[inline]
    fn separating_plane(&self, region: &Aabb) -> Option<Plane> {
        any_dispatch!(self, s => s.separating_plane(region))
    }
    #[inline]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        any_dispatch!(self, s => s.misses_segment(origin, d, radius))
    }
    /// One `match` for the block.
    #[inline]
    fn misses_segments(&self, segments: &Segments, clear: &mut [bool; Segments::LANES]) {
        any_dispatch!(self, s => s.misses_segments(segments, clear));
    }
    /// The shape's own screen cost plus the `match` (about 4).
    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        any_dispatch!(self, s => s.screen_cost()).map(|c| c + 4)
    }
}
