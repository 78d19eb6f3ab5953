//! Containers: a closed convex shape turned inside out (see [`Inverted`]).

use super::geom::{ball_roots_near, cast_radius, closest_on_segment, unit_or, unit_scale};
use super::{Capsule, Cuboid, Cylinder, HalfSpace, Obb, RayHit, Shape, Sphere};
use crate::aabb::Aabb;
use crate::cone::Cone;
use glam::{BVec3, Vec3};

/// A container: a closed convex shape turned inside out.
///
/// [`Inverted`] makes the *outside* of a shape the solid: particles live inside and the walls
/// keep them there. A box-shaped tank is one `Inverted<Cuboid>` instead of six inward
/// [`HalfSpace`]s, a spherical vessel one `Inverted<Sphere>`, a tilted crate one
/// `Inverted<Obb>`:
///
/// ```
/// use pentagrid::shape::{Cuboid, Inverted, Shape};
/// use glam::{BVec3, Vec3};
/// let tank = Inverted::new(Cuboid::from_corners(Vec3::ZERO, Vec3::splat(10.0))?);
/// // From the middle towards +x: the wall at x = 10, with its normal facing back inside.
/// let hit = tank.cast_local_ray(Vec3::splat(5.0), Vec3::X, 100.0).unwrap();
/// assert_eq!((hit.toi, hit.normal), (5.0, Vec3::NEG_X));
/// // A step that stays inside touches nothing.
/// assert!(tank.cast_local_ray(Vec3::splat(5.0), Vec3::X, 1.0).is_none());
/// assert!(tank.holds(Vec3::splat(9.5), 0.25) && !tank.holds(Vec3::splat(9.5), 0.5));
/// # Ok::<(), pentagrid::ShapeError>(())
/// ```
///
/// # The solid and the interior
/// The *interior* of a container for a particle of radius `r` is the open shape shrunk by `r`
/// (the wall moves inward by the radius: the solid grown by a ball is the shape eroded by
/// it, which for a box is the box with every face moved in by `r`, for a sphere the sphere of
/// radius `R - r`, for an oriented box the same in its frame), decided on these `f32`
/// expressions, which [`Inverted::holds`] exposes:
/// - box: `lo + r < x < hi + (-r)` on every axis, `lo`, `hi` the box's corners;
/// - sphere: `R - r > 0` and `|x - c|² < (R - r)²`;
/// - oriented box: the box's test on the point brought into the box's frame
///   ([`Transformed::to_local`](super::Transformed::to_local)).
///
/// Everything else, the wall itself included, is solid. The queries follow the
/// [ray semantics](super#ray-semantics-solid-shapes) of every shape with that solid:
/// - an origin in the interior hits where the ray *leaves* it (the exit time, per axis for a
///   box, the far root for a sphere), with the unit normal pointing back into the interior;
/// - **the end-point rule**: a segment whose rounded end point `origin + dir * max_toi` is not
///   in the interior hits, at the exit if one is found within `max_toi`, else at `max_toi`
///   with the inward normal there;
/// - and the first rejection, which [`Shape::misses_segment`] repeats branch-free: both end
///   points in the interior. The interior is convex, so the whole exact segment is inside;
///   and the particle's end point is the tested expression, so **nothing ends outside** —
///   the guarantee of `tests/containers.rs` (0 escapes from a box and a sphere, 100,000
///   particles, 1,000 steps, grid and direct strategies, conservative culling).
///
/// # A particle that starts outside
/// A particle outside the interior is *in the solid*, as a particle inside a solid sphere is,
/// and is treated the same way: its ray hits at `t = 0` with the inward normal of the wall it
/// is furthest behind (for a box; towards the centre for a sphere). The exact test resolves
/// `t = 0` hits only for motion into the solid ([`crate::scene::resolves`]), so a particle
/// outside that moves away from the container is turned back by its response (a bounce
/// reflects it towards the container, a stick or a kill stops it where it is, reported as
/// [`Fate::Stuck`](crate::Fate) or [`Fate::Killed`](crate::Fate)), and one that moves towards
/// the container flies freely until it is inside: outside particles are herded in, never
/// trapped in the wall.
///
/// # Culling
/// The solid is unbounded ([`Shape::local_aabb`] is [`Aabb::EVERYTHING`], as a half-space's),
/// so the bounds are the shapes' own: the distance from a region to the solid is its gap to
/// the nearest wall (0 if it pokes out of the interior), from a point the same, lowered by a
/// rounding margin. A box's cone bound is the least of its six walls' half-space bounds (the
/// box's outside is the union of six half-spaces), and its approach rate the largest of
/// theirs; a sphere's and an oriented box's cone bounds fall back to the apex's distance to
/// the solid (correct: every solid point in the cone is at least that far) and their rates
/// to one. No plane has the whole solid behind it (the solid surrounds the interior), so
/// [`Shape::separating_plane`] is `None`.
///
/// # What cannot be inverted
/// Only shapes whose inside is convex: the no-miss argument above is "both end points inside
/// a convex set, so the segment is". A non-convex shape — a [`TriMesh`](super::TriMesh), a
/// [`HeightField`](super::HeightField), a CSG [`Difference`](super::Difference) — lets a
/// segment leave and come back between two inside end points, so its screen would have to be
/// its full exact test; a [`HalfSpace`] is its own inverse (the plane with the normal
/// flipped); and an [`Sdf`](super::Sdf) has no analytic exit. [`Inverted`] implements
/// [`Shape`] for [`Cuboid`], [`Sphere`], [`Obb`] and [`Capsule`] (its interior for a particle
/// of radius `r`: closer than `R - r` to the segment, squared distances compared, which
/// [`Inverted::holds`] exposes) and [`Cylinder`] (closer than `R - r` to the axis and more
/// than `r` inside both caps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inverted<S> {
    shape: S,
}

impl<S> Inverted<S> {
    /// The container whose interior is `shape` (any valid shape of a supported kind is a
    /// valid container).
    #[inline]
    #[must_use]
    pub const fn new(shape: S) -> Inverted<S> {
        Inverted { shape }
    }

    /// The shape whose inside is the interior.
    #[inline]
    #[must_use]
    pub fn shape(&self) -> &S {
        &self.shape
    }
}

/// The relative margin of the distance bounds (the rounding of the exact tests' differences,
/// in the magnitude of the coordinates).
const MARGIN: f32 = 1.0e-5;

/// Per axis, whether `x` is strictly between `lo` and `hi` (`false` for NaN).
#[inline(always)]
fn within(x: Vec3, lo: Vec3, hi: Vec3) -> BVec3 {
    x.cmpgt(lo) & x.cmplt(hi)
}

/// Whether `x` is strictly between `lo` and `hi` on every axis (`false` for NaN).
#[inline(always)]
fn between(x: Vec3, lo: Vec3, hi: Vec3) -> bool {
    within(x, lo, hi).all()
}

/// The inward unit normal of the wall of the box `[lo, hi]` that `x` is closest to or
/// furthest behind (the smallest depth `min(x - lo, hi - x)` over the axes, ties to the lower
/// axis and to the low wall); `+X` for NaN.
#[inline]
fn box_wall_normal(x: Vec3, lo: Vec3, hi: Vec3) -> Vec3 {
    let below = x - lo;
    let above = hi - x;
    let depth = below.min(above);
    let mut axis = 0;
    if depth.y < depth[axis] {
        axis = 1;
    }
    if depth.z < depth[axis] {
        axis = 2;
    }
    let mut n = Vec3::ZERO;
    n[axis] = if above[axis] < below[axis] { -1.0 } else { 1.0 };
    n
}

/// Where `o + t dir`, `o` strictly inside the box `[lo, hi]`, leaves it: the least per-axis
/// exit time (ties to the lower axis), if it is at most `max_toi` and finite, with the inward
/// normal of that wall. The three times are taken side by side (an axis the ray does not
/// move along, or moves along by NaN, never exits) and compared in axis order.
#[inline(always)]
fn box_exit(o: Vec3, dir: Vec3, max_toi: f32, lo: Vec3, hi: Vec3) -> Option<RayHit> {
    let up = dir.cmpgt(Vec3::ZERO);
    let t = Vec3::select(
        up,
        (hi - o) / dir,
        Vec3::select(dir.cmplt(Vec3::ZERO), (lo - o) / dir, Vec3::INFINITY),
    );
    let (mut axis, mut t_exit) = (0, t.x);
    if t.y < t_exit {
        (axis, t_exit) = (1, t.y);
    }
    if t.z < t_exit {
        (axis, t_exit) = (2, t.z);
    }
    if !(t_exit <= max_toi) || !t_exit.is_finite() {
        return None;
    }
    // The wall the ray leaves through faces back along it.
    const INWARD: [[Vec3; 2]; 3] = [
        [Vec3::X, Vec3::NEG_X],
        [Vec3::Y, Vec3::NEG_Y],
        [Vec3::Z, Vec3::NEG_Z],
    ];
    let normal = INWARD[axis][usize::from(up.bitmask() >> axis & 1 == 1)];
    Some(RayHit {
        toi: t_exit.max(0.0),
        normal,
    })
}

/// The ray query of the box container `[lo, hi]` (already shrunk by the radius), with the
/// ray semantics of the [type docs](Inverted); `end` is the point the end-point rule decides
/// on (`origin + dir * max_toi`, or its image in a box's frame), used only for a finite
/// `max_toi`.
#[inline(always)]
fn box_cast(
    origin: Vec3,
    dir: Vec3,
    max_toi: f32,
    end: Vec3,
    lo: Vec3,
    hi: Vec3,
) -> Option<RayHit> {
    if !between(origin, lo, hi) {
        // In the wall or beyond it (or NaN): the t = 0 hit of a start inside the solid.
        return Some(RayHit {
            toi: 0.0,
            normal: box_wall_normal(origin, lo, hi),
        });
    }
    if !max_toi.is_finite() {
        return box_exit(origin, dir, max_toi, lo, hi);
    }
    if between(end, lo, hi) {
        return None; // both ends inside a convex set: the common case
    }
    box_exit(origin, dir, max_toi, lo, hi).or_else(|| {
        Some(RayHit {
            toi: max_toi,
            normal: box_wall_normal(end, lo, hi),
        })
    })
}

/// The geometry of a curved container (a sphere, a capsule, a cylinder): what the shape
/// states, for the end-point rule's scaffolding that [`Curved::curved_cast`] keeps once for
/// all three.
trait Curved {
    /// The interior's bounds for a particle of one radius.
    type Interior: Copy;
    /// What the exit time knows of the wall the ray leaves through.
    type Wall;

    /// The interior's bounds for a particle of radius `r` (`r >= 0`).
    fn inner(&self, r: f32) -> Self::Interior;

    /// Whether `x` is in the interior of bounds `inner` (the expressions
    /// [`Inverted::holds`] exposes).
    fn inside(&self, x: Vec3, inner: Self::Interior) -> bool;

    /// The inward unit normal of the wall `x` is nearest to or furthest behind.
    fn inward(&self, x: Vec3, inner: Self::Interior) -> Vec3;

    /// For `origin` in the interior and `u` the ray's direction scaled to a unit largest
    /// component ([`unit_scale`]): the time, in units of `u`, at which the ray leaves the
    /// interior (`None` if it never does), and the wall it leaves through.
    fn leave(&self, origin: Vec3, u: Vec3, inner: Self::Interior) -> Option<(f32, Self::Wall)>;

    /// The inward unit normal at the exit point `x` through `wall`.
    fn exit_normal(&self, x: Vec3, wall: Self::Wall) -> Vec3;

    /// The ray query of the container shrunk by `radius` (a negative or NaN one is 0), with
    /// the ray semantics of the [type docs](Inverted): a NaN or negative `max_toi` never
    /// hits; an origin outside the interior hits at `t = 0` with its inward normal; a finite
    /// `max_toi` whose end point `origin + dir * max_toi` is inside too does not hit (both
    /// ends inside a convex set); otherwise the exit if it is within `max_toi`, else, for a
    /// finite `max_toi`, a hit at `max_toi` with the end point's inward normal.
    #[inline(always)]
    fn curved_cast(&self, origin: Vec3, dir: Vec3, max_toi: f32, radius: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let inner = self.inner(cast_radius(radius));
        if !self.inside(origin, inner) {
            // In the wall or beyond it (or NaN): the t = 0 hit of a start inside the solid.
            return Some(RayHit {
                toi: 0.0,
                normal: self.inward(origin, inner),
            });
        }
        let end = origin + dir * max_toi;
        if max_toi.is_finite() && self.inside(end, inner) {
            return None; // both ends inside a convex set: the common case
        }
        let exit = unit_scale(dir).and_then(|(u, m)| {
            let (t1, wall) = self.leave(origin, u, inner)?;
            let t = (t1 / m).max(0.0);
            (t <= max_toi && t.is_finite()).then(|| RayHit {
                toi: t,
                normal: self.exit_normal(origin + dir * t, wall),
            })
        });
        if exit.is_some() || !max_toi.is_finite() {
            return exit;
        }
        Some(RayHit {
            toi: max_toi,
            normal: self.inward(end, inner),
        })
    }
}

/// The culling bounds the curved containers share, as the [type docs](Inverted) give them:
/// the cone bound is the apex's own point bound (at least 0), and no plane separates the
/// solid (`$solid` names what the solid is the outside of).
macro_rules! curved_bounds {
    ($solid:literal) => {
        /// The apex's distance to the solid ([`Shape::point_distance_bound`], at least 0):
        /// every solid point, in the cone or not, is that far.
        fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
            let d = self.point_distance_bound(cone.apex);
            Some(if d > 0.0 { d } else { 0.0 })
        }

        #[doc = concat!(
                                    "`None`: no plane has the whole solid (the outside of the ",
                                    $solid,
                                    ") behind it."
                                )]
        #[inline]
        fn separating_plane(&self, region: &Aabb) -> Option<super::Plane> {
            let _ = region;
            None
        }
    };
}

impl Inverted<Cuboid> {
    /// The interior's corners for a particle of radius `r` (see the [type docs](Inverted)).
    #[inline(always)]
    fn walls(&self, r: f32) -> (Vec3, Vec3) {
        let b = self.shape.local_aabb();
        (b.min + Vec3::splat(r), b.max + Vec3::splat(-r))
    }

    /// Whether a ball of `radius` (a negative or NaN one is a point) centred at `p` lies in
    /// the interior: strictly inside the box shrunk by the radius.
    #[inline]
    #[must_use]
    pub fn holds(&self, p: Vec3, radius: f32) -> bool {
        let (lo, hi) = self.walls(cast_radius(radius));
        between(p, lo, hi)
    }

    /// The six walls as half-spaces whose solid sides face out (`None` if one cannot be
    /// built).
    fn half_spaces(&self) -> Option<[HalfSpace; 6]> {
        let b = self.shape.local_aabb();
        let w = |p: Vec3, n: Vec3| HalfSpace::new(p, -n).ok();
        Some([
            w(b.min, Vec3::NEG_X)?,
            w(b.max, Vec3::X)?,
            w(b.min, Vec3::NEG_Y)?,
            w(b.max, Vec3::Y)?,
            w(b.min, Vec3::NEG_Z)?,
            w(b.max, Vec3::Z)?,
        ])
    }

    /// The gap of `p` to the nearest wall (negative outside), before rounding margins.
    #[inline]
    fn depth(&self, p: Vec3) -> f32 {
        let b = self.shape.local_aabb();
        (p - b.min).min(b.max - p).min_element()
    }

    /// The magnitude the bounds' rounding margins scale with.
    #[inline]
    fn magnitude(&self) -> f32 {
        let b = self.shape.local_aabb();
        b.min.abs().max(b.max.abs()).max_element()
    }
}

impl Shape for Inverted<Cuboid> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.cast_local_sphere(origin, dir, max_toi, 0.0)
    }

    /// The box shrunk by `radius` on every face (exact: the erosion of a box by a ball), with
    /// the ray query. A negative or NaN `radius` is 0; one of half the box's smallest size or
    /// more leaves no interior (every origin hits at `t = 0`).
    #[inline]
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let (lo, hi) = self.walls(cast_radius(radius));
        box_cast(origin, dir, max_toi, origin + dir * max_toi, lo, hi)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection: both end points strictly inside the shrunk box
    /// (12 comparisons, the same expressions).
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let (lo, hi) = self.walls(cast_radius(radius));
        (within(origin, lo, hi) & within(origin + d, lo, hi)).all()
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(16)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::EVERYTHING
    }

    /// The region's gap to the nearest wall, 0 if it reaches a wall or beyond (or is NaN),
    /// lowered by `1e-5` of the box's largest coordinate.
    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let b = self.shape.local_aabb();
        let gap =
            (region.min - b.min).min(b.max - region.max).min_element() - self.magnitude() * MARGIN;
        if gap > 0.0 {
            gap
        } else {
            0.0
        }
    }

    /// The least of the six walls' half-space bounds ([`HalfSpace`]'s cone bound: the box's
    /// outside is their union), `None` if no wall can be reached.
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        let Some(walls) = self.half_spaces() else {
            return Some(0.0);
        };
        walls
            .iter()
            .filter_map(|w| w.cone_distance_bound(cone))
            .reduce(f32::min)
    }

    /// The gap of `p` to the nearest wall (negative outside), lowered by `1e-5` of the box's
    /// largest coordinate.
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        self.depth(p) - self.magnitude() * MARGIN
    }

    /// The largest of the six walls' rates: the distance to the nearest wall is the least
    /// of six signed plane distances, and a minimum falls no faster than its fastest part.
    fn approach_rate(&self, region: &Aabb, axis: Vec3, half_angle: f32) -> f32 {
        let Some(walls) = self.half_spaces() else {
            return 1.0;
        };
        walls
            .iter()
            .map(|w| w.approach_rate(region, axis, half_angle))
            .fold(0.0, f32::max)
    }

    /// `None`: no plane has the whole solid (the outside of the box) behind it.
    #[inline]
    fn separating_plane(&self, region: &Aabb) -> Option<super::Plane> {
        let _ = region;
        None
    }
}

impl Inverted<Sphere> {
    /// Whether a ball of `radius` (a negative or NaN one is a point) centred at `p` lies in
    /// the interior: `|p - c|² < (R - radius)²` with `R - radius > 0`.
    #[inline]
    #[must_use]
    pub fn holds(&self, p: Vec3, radius: f32) -> bool {
        self.inside(p, self.inner(cast_radius(radius)))
    }

    /// The unit normal at `x` pointing towards the centre (`-Y` at the centre itself).
    #[inline]
    fn towards_center(&self, x: Vec3) -> Vec3 {
        unit_or(self.shape.center() - x, Vec3::NEG_Y)
    }
}

impl Curved for Inverted<Sphere> {
    /// `R - r` and its square.
    type Interior = (f32, f32);
    /// The sphere has one wall.
    type Wall = ();

    /// `R - r` and its square for a particle of radius `r`.
    #[inline(always)]
    fn inner(&self, r: f32) -> (f32, f32) {
        let rad = self.shape.radius() - r;
        (rad, rad * rad)
    }

    /// Whether `x` is in the interior of radius `rad` (`rad2 = rad²`).
    #[inline(always)]
    fn inside(&self, x: Vec3, (rad, rad2): (f32, f32)) -> bool {
        (rad > 0.0) & ((x - self.shape.center()).length_squared() < rad2)
    }

    #[inline]
    fn inward(&self, x: Vec3, _: (f32, f32)) -> Vec3 {
        self.towards_center(x)
    }

    /// The far root of `|w + t u|² = (R - r)²`, `w` the origin less the centre.
    #[inline(always)]
    fn leave(&self, origin: Vec3, u: Vec3, (_, rad2): (f32, f32)) -> Option<(f32, ())> {
        let w = origin - self.shape.center();
        let (_, t1) = ball_roots_near(w, u, rad2)?;
        Some((t1, ()))
    }

    #[inline]
    fn exit_normal(&self, x: Vec3, (): ()) -> Vec3 {
        self.towards_center(x)
    }
}

impl Shape for Inverted<Sphere> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.cast_local_sphere(origin, dir, max_toi, 0.0)
    }

    /// The sphere of radius `R - radius` (the erosion of a ball by a ball) with the ray
    /// query: the exit is the far root of `|w + t u|² = (R - radius)²` on the direction scaled
    /// to a unit largest component. A negative or NaN `radius` is 0; one of `R` or more
    /// leaves no interior.
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        self.curved_cast(origin, dir, max_toi, radius)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection: both end points in the shrunk ball, on the same
    /// expressions.
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let (rad, rad2) = self.inner(cast_radius(radius));
        let c = self.shape.center();
        (rad > 0.0)
            & ((origin - c).length_squared() < rad2)
            & (((origin + d) - c).length_squared() < rad2)
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(20)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::EVERYTHING
    }

    /// `R` minus the distance from the centre to the region's farthest corner, lowered by
    /// `1e-5 · (R + that distance)`; 0 if the region reaches the wall.
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let c = self.shape.center();
        let far = (region.min - c).abs().max((region.max - c).abs()).length();
        let r = self.shape.radius();
        let gap = (r - far) - (r + far) * MARGIN;
        if gap > 0.0 {
            gap
        } else {
            0.0
        }
    }

    /// `R - |p - c|`, lowered by `1e-5 · (|p - c| + R)`.
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        let w = (p - self.shape.center()).length();
        let r = self.shape.radius();
        (r - w) - (w + r) * MARGIN
    }

    curved_bounds!("ball");
}

impl Inverted<Obb> {
    /// The local box container (centred at the origin of the box's frame).
    #[inline(always)]
    fn local(&self) -> Inverted<Cuboid> {
        Inverted::new(*self.shape.shape())
    }

    /// Whether a ball of `radius` (a negative or NaN one is a point) centred at the world
    /// point `p` lies in the interior: the box's test on `p` in the box's frame.
    #[inline]
    #[must_use]
    pub fn holds(&self, p: Vec3, radius: f32) -> bool {
        self.local().holds(self.shape.to_local(p), radius)
    }

    /// A world distance bound from a local one: lowered by `1e-5` of `p`'s distance from the
    /// box's centre (the rounding of the change of frame).
    #[inline]
    fn world_bound(&self, p: Vec3, local: f32) -> f32 {
        local - (p - self.shape.translation()).abs().max_element() * MARGIN
    }
}

impl Shape for Inverted<Obb> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.cast_local_sphere(origin, dir, max_toi, 0.0)
    }

    /// The local box's query on the ray brought into the box's frame, the end-point rule on
    /// the image of the *world* end point `origin + dir * max_toi` (the point the particle
    /// ends at, whose rounding the local segment does not share); the normal is rotated
    /// back.
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let (lo, hi) = self.local().walls(cast_radius(radius));
        let o = self.shape.to_local(origin);
        let d = self.shape.to_local_dir(dir);
        let end = if max_toi.is_finite() {
            self.shape.to_local(origin + dir * max_toi)
        } else {
            o
        };
        box_cast(o, d, max_toi, end, lo, hi).map(|h| RayHit {
            toi: h.toi,
            normal: self.shape.rotation() * h.normal,
        })
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection: both world end points, brought into the box's
    /// frame, strictly inside the shrunk box (two rotations and 12 comparisons).
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let (lo, hi) = self.local().walls(cast_radius(radius));
        let o = self.shape.to_local(origin);
        let e = self.shape.to_local(origin + d);
        (within(o, lo, hi) & within(e, lo, hi)).all()
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(64)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::EVERYTHING
    }

    /// The region's centre's gap to the nearest wall (in the box's frame) less the region's
    /// half-diagonal, lowered by the rounding margins; 0 if that is not positive.
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let c = region.center();
        let gap = self.point_distance_bound(c) - region.half_extents().length() * (1.0 + MARGIN);
        if gap > 0.0 {
            gap
        } else {
            0.0
        }
    }

    /// The local box's cone bound on the cone brought into the box's frame.
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        let local = Cone {
            apex: self.shape.to_local(cone.apex),
            axis: self.shape.to_local_dir(cone.axis),
            ..*cone
        };
        let b = self.local().cone_distance_bound(&local)?;
        let b = self.world_bound(cone.apex, b);
        Some(if b > 0.0 { b } else { 0.0 })
    }

    /// The local box's bound at `p` in the box's frame, lowered by the change of frame's
    /// rounding.
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        let local = self.local().point_distance_bound(self.shape.to_local(p));
        self.world_bound(p, local)
    }

    /// `None`: no plane has the whole solid (the outside of the box) behind it.
    #[inline]
    fn separating_plane(&self, region: &Aabb) -> Option<super::Plane> {
        let _ = region;
        None
    }
}

impl Inverted<Capsule> {
    /// `x` minus its closest point on the capsule's segment, computed from `x - a` (so that
    /// far from the origin it keeps the precision of the capsule's own size, as the exit
    /// computation does).
    #[inline(always)]
    fn off_axis(&self, x: Vec3) -> Vec3 {
        let a = self.shape.a();
        let (_, q) = closest_on_segment(Vec3::ZERO, self.shape.b() - a, x - a);
        (x - a) - q
    }

    /// Whether a ball of `radius` (a negative or NaN one is a point) centred at `p` lies in
    /// the interior: its centre closer than `R - radius > 0` to the segment, squared
    /// distances compared.
    #[inline]
    #[must_use]
    pub fn holds(&self, p: Vec3, radius: f32) -> bool {
        self.inside(p, self.inner(cast_radius(radius)))
    }

    /// The unit normal at `x` pointing towards the segment (on the segment itself, a fixed
    /// direction across it).
    #[inline]
    fn towards_segment(&self, x: Vec3) -> Vec3 {
        let across = (self.shape.b() - self.shape.a())
            .try_normalize()
            .map_or(Vec3::NEG_Y, |e| e.any_orthonormal_vector());
        unit_or(-self.off_axis(x), across)
    }

    /// The largest `t` (in units of `u`) at which `w + t u` (`w` the origin less `a`) is
    /// in the interior of squared radius `rad2`: the interior is the union of the two end
    /// balls and the finite cylinder between them, and it is convex, so a ray from inside
    /// leaves it at the latest of the three pieces' exits. `None` if no piece is reached.
    #[inline]
    fn exit(&self, w: Vec3, u: Vec3, rad2: f32) -> Option<f32> {
        let e = self.shape.b() - self.shape.a();
        let mut best: Option<f32> = None;
        let mut keep = |t: f32| {
            if t.is_finite() {
                best = Some(best.map_or(t, |b: f32| b.max(t)));
            }
        };
        if let Some((_, t1)) = ball_roots_near(w, u, rad2) {
            keep(t1);
        }
        if let Some((_, t1)) = ball_roots_near(w - e, u, rad2) {
            keep(t1);
        }
        let l2 = e.length_squared();
        if l2 > 0.0 && l2.is_finite() {
            // The infinite cylinder (the components across the axis) within the slab.
            let (sw, su) = (w.dot(e) / l2, u.dot(e) / l2);
            let (wp, up) = (w - e * sw, u - e * su);
            let side = match ball_roots_near(wp, up, rad2) {
                Some(roots) => Some(roots),
                None => (wp.length_squared() < rad2).then_some((f32::NEG_INFINITY, f32::INFINITY)),
            };
            let slab = if su != 0.0 {
                let (t0, t1) = ((0.0 - sw) / su, (1.0 - sw) / su);
                Some((t0.min(t1), t0.max(t1)))
            } else {
                ((0.0..=1.0).contains(&sw)).then_some((f32::NEG_INFINITY, f32::INFINITY))
            };
            if let (Some((c0, c1)), Some((s0, s1))) = (side, slab) {
                let (lo, hi) = (c0.max(s0), c1.min(s1));
                if lo <= hi {
                    keep(hi);
                }
            }
        }
        best
    }
}

impl Curved for Inverted<Capsule> {
    /// `R - r` and its square.
    type Interior = (f32, f32);
    /// The capsule's wall is one smooth surface.
    type Wall = ();

    /// `R - r` and its square for a particle of radius `r`.
    #[inline(always)]
    fn inner(&self, r: f32) -> (f32, f32) {
        let rad = self.shape.radius() - r;
        (rad, rad * rad)
    }

    /// Whether `x` is in the interior of radius `rad` (`rad2 = rad²`).
    #[inline(always)]
    fn inside(&self, x: Vec3, (rad, rad2): (f32, f32)) -> bool {
        (rad > 0.0) & (self.off_axis(x).length_squared() < rad2)
    }

    #[inline]
    fn inward(&self, x: Vec3, _: (f32, f32)) -> Vec3 {
        self.towards_segment(x)
    }

    /// The latest of the pieces' exits (`exit`), `w` the origin less `a`.
    #[inline(always)]
    fn leave(&self, origin: Vec3, u: Vec3, (_, rad2): (f32, f32)) -> Option<(f32, ())> {
        Some((self.exit(origin - self.shape.a(), u, rad2)?, ()))
    }

    #[inline]
    fn exit_normal(&self, x: Vec3, (): ()) -> Vec3 {
        self.towards_segment(x)
    }
}

impl Shape for Inverted<Capsule> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.cast_local_sphere(origin, dir, max_toi, 0.0)
    }

    /// The capsule of radius `R - radius` (the erosion of a capsule by a ball) with the ray
    /// query: the exit is the latest of its pieces' exits (the two end balls, the cylinder
    /// between them), on the direction scaled to a unit largest component. A negative or NaN
    /// `radius` is 0; one of `R` or more leaves no interior.
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        self.curved_cast(origin, dir, max_toi, radius)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection: both end points in the shrunk capsule, on the
    /// same expressions.
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let (rad, rad2) = self.inner(cast_radius(radius));
        (rad > 0.0)
            & (self.off_axis(origin).length_squared() < rad2)
            & (self.off_axis(origin + d).length_squared() < rad2)
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(40)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::EVERYTHING
    }

    /// `R` minus the distance from the segment to the region's farthest corner (the
    /// distance to a segment is convex, so its largest value over a box is at a corner),
    /// lowered by `1e-5 · (R + that distance + the segment's length)`; 0 if the region
    /// reaches the wall.
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let far2 = (0..8)
            .map(|i| self.off_axis(region.corner(i)).length_squared())
            .fold(0.0f32, |m, x| if x > m || x.is_nan() { x } else { m });
        let far = libm::sqrtf(far2);
        let r = self.shape.radius();
        let len = (self.shape.b() - self.shape.a()).length();
        let gap = (r - far) - (r + far + len) * MARGIN;
        if gap > 0.0 {
            gap
        } else {
            0.0
        }
    }

    /// `R` minus `p`'s distance to the segment, lowered by `1e-5 · (that distance + R + the
    /// segment's length)`.
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        let w = self.off_axis(p).length();
        let r = self.shape.radius();
        let len = (self.shape.b() - self.shape.a()).length();
        (r - w) - (w + r + len) * MARGIN
    }

    curved_bounds!("capsule");
}

/// A point relative to a cylinder's axis: its distance along the axis from `a`, and its
/// offset across it.
#[derive(Clone, Copy)]
struct AxisFrame {
    along: f32,
    across: Vec3,
}

impl Inverted<Cylinder> {
    /// `x` in the axis frame, from `x - a`.
    #[inline(always)]
    fn frame(&self, x: Vec3) -> AxisFrame {
        let e = self.shape.unit_axis();
        let w = x - self.shape.a();
        let along = w.dot(e);
        AxisFrame {
            along,
            across: w - e * along,
        }
    }

    /// Whether a ball of `radius` (a negative or NaN one is a point) centred at `p` lies in
    /// the interior: closer than `R - radius > 0` to the axis (squared distances compared)
    /// and more than `radius` inside both caps.
    #[inline]
    #[must_use]
    pub fn holds(&self, p: Vec3, radius: f32) -> bool {
        self.inside(p, self.inner(cast_radius(radius)))
    }

    /// A unit normal across the axis pointing from `across` back to the axis.
    #[inline]
    fn towards_axis(&self, across: Vec3) -> Vec3 {
        unit_or(-across, self.shape.unit_axis().any_orthonormal_vector())
    }
}

impl Curved for Inverted<Cylinder> {
    /// `R - r`, its square, and the caps' distances along the axis.
    type Interior = (f32, f32, f32, f32);
    /// The cap left through (its inward normal), or `None` for the side.
    type Wall = Option<Vec3>;

    /// The interior's bounds for a particle of radius `r`: `R - r`, its square, and the
    /// caps' distances along the axis, `r` and `L - r`.
    #[inline(always)]
    fn inner(&self, r: f32) -> (f32, f32, f32, f32) {
        let rad = self.shape.radius() - r;
        (rad, rad * rad, r, self.shape.length() - r)
    }

    /// Whether `x` is in the interior of bounds `inner`.
    #[inline(always)]
    fn inside(&self, x: Vec3, (rad, rad2, lo, hi): (f32, f32, f32, f32)) -> bool {
        let f = self.frame(x);
        (rad > 0.0) & (f.along > lo) & (f.along < hi) & (f.across.length_squared() < rad2)
    }

    /// The inward normal of the wall `x` is furthest behind (or nearest to): the side, or
    /// the cap at `a` (`+axis`) or at `b` (`-axis`).
    fn inward(&self, x: Vec3, (rad, _, lo, hi): (f32, f32, f32, f32)) -> Vec3 {
        let f = self.frame(x);
        let side = f.across.length() - rad;
        let (bottom, top) = (lo - f.along, f.along - hi);
        let e = self.shape.unit_axis();
        if bottom >= side && bottom >= top {
            e
        } else if top >= side {
            -e
        } else {
            self.towards_axis(f.across)
        }
    }

    /// The earlier of the side's far root and the cap slab's exit.
    #[inline(always)]
    fn leave(
        &self,
        origin: Vec3,
        u: Vec3,
        (_, rad2, lo, hi): (f32, f32, f32, f32),
    ) -> Option<(f32, Option<Vec3>)> {
        let e = self.shape.unit_axis();
        let f = self.frame(origin);
        let au = u.dot(e);
        let up = u - e * au;
        let slab = if au > 0.0 {
            (hi - f.along) / au
        } else if au < 0.0 {
            (lo - f.along) / au
        } else {
            f32::INFINITY
        };
        let side = ball_roots_near(f.across, up, rad2).map_or(f32::INFINITY, |(_, t1)| t1);
        Some(if slab < side {
            // A cap's inward normal faces back along the motion along the axis.
            (slab, Some(if au > 0.0 { -e } else { e }))
        } else {
            (side, None)
        })
    }

    #[inline]
    fn exit_normal(&self, x: Vec3, cap: Option<Vec3>) -> Vec3 {
        cap.unwrap_or_else(|| self.towards_axis(self.frame(x).across))
    }
}

impl Shape for Inverted<Cylinder> {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        self.cast_local_sphere(origin, dir, max_toi, 0.0)
    }

    /// The cylinder of radius `R - radius` with both caps moved in by `radius` (the erosion
    /// of a cylinder by a ball) with the ray query: the exit is the earlier of the side's far
    /// root and the cap slab's exit, on the direction scaled to a unit largest component. A
    /// negative or NaN `radius` is 0; one of `R` or more, or of half the length or more,
    /// leaves no interior.
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        self.curved_cast(origin, dir, max_toi, radius)
    }

    #[inline]
    fn supports_radius(&self) -> bool {
        true
    }

    /// The ray query's own first rejection: both end points in the shrunk cylinder, on the
    /// same expressions.
    #[inline(always)]
    fn misses_segment(&self, origin: Vec3, d: Vec3, radius: f32) -> bool {
        let inner = self.inner(cast_radius(radius));
        self.inside(origin, inner) & self.inside(origin + d, inner)
    }

    #[inline]
    fn screen_cost(&self) -> Option<u32> {
        Some(40)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        Aabb::EVERYTHING
    }

    /// The least of the region's corners' [`Shape::point_distance_bound`]s, 0 if one is
    /// outside: the distance to the outside of a convex set is concave inside it, so its
    /// least value over a box inside is at a corner.
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let least = (0..8)
            .map(|i| self.point_distance_bound(region.corner(i)))
            .fold(
                f32::INFINITY,
                |m, x| if x < m || x.is_nan() { x } else { m },
            );
        if least > 0.0 {
            least
        } else {
            0.0
        }
    }

    /// The least of `R` minus the distance to the axis and the distances to both caps'
    /// planes, lowered by `1e-5 · (|p - a| + R + L)`.
    #[inline]
    fn point_distance_bound(&self, p: Vec3) -> f32 {
        let f = self.frame(p);
        let (r, len) = (self.shape.radius(), self.shape.length());
        let across = f.across.length();
        let gap = (r - across).min(f.along).min(len - f.along);
        let gap = if gap.is_nan() { f32::NEG_INFINITY } else { gap };
        gap - ((p - self.shape.a()).length() + r + len) * MARGIN
    }

    curved_bounds!("cylinder");
}
