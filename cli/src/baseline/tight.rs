//! Tight loops: the per-scene code a user who cares about speed would write instead of adding
//! a library (see the [module docs](super)).
//!
//! Each loop steps every particle against every object of its scene, no grid, no tables:
//! the first hit of the segment `p + t v dt`, `t ∈ [0, 1]`, among the objects the particle
//! moves *into* (ties to the lower object index, as the core's), the hit point pushed out by
//! [`skin`], the velocity from [`Response::reflect`], the rest of the step swept again, up to
//! `max_bounces` hits. The shapes are inline and specialised:
//!
//! - [`SpherePlane`] (the paper's scene): one sphere (the nearer root of a quadratic) and one
//!   plane (two dot products). The miss test of both is computed without branches, and one
//!   well-predicted branch skips the rest for the particles that reach neither.
//! - [`AxisBox`] (containment): six axis-aligned inward walls, two subtractions per wall per
//!   axis, the earliest wall picked by selects.
//! - [`GameObjects`] (the game and dense scenes): the ground plane, 24 spheres, 16
//!   axis-aligned boxes (a segment-box reject, then slabs), 22 oriented boxes (the segment
//!   rotated into the box's frame by a precomputed matrix, then slabs) and the rock through
//!   its own hierarchy behind its bounding box, in object order.
//! - [`MeshGround`] (rain on the terrain): the mesh's own hierarchy
//!   ([`TriMesh::cast_local_ray`](pentagrid::shape::Shape::cast_local_ray)) and the ground
//!   plane inline.
//!
//! Like the core's shapes they decide a hit on the segment's end point actually reached
//! (`p + d`, the expression the move uses), so a particle whose end is behind a surface
//! always hits it: they find the same collisions as the reference on the same state (the
//! tests below check the counts). They skip what a library must do for arbitrary input
//! (non-finite particles, overflowing travels, kill speeds, dampening, lifetimes): the
//! bench scenes have none of it.

use glam::{Mat3, Vec3};
use pentagrid::response::skin;
use pentagrid::shape::{Shape, TriMesh};
use pentagrid::Aabb;
use pentagrid::Response;
use pentagrid_scenarios::game::GameScene;
use pentagrid_scenarios::scenario::PaperScene;
use pentagrid_scenarios::terrain::TerrainScene;

/// Sweep one particle through the step: `first_hit(p, d)` gives the first hit of the segment
/// `p + t d` as `(object, t, outward unit normal)`. Returns whether the particle hit
/// anything.
#[inline(always)]
fn sweep(
    position: &mut Vec3,
    velocity: &mut Vec3,
    dt: f32,
    max_bounces: u32,
    responses: &[Response],
    first_hit: impl Fn(Vec3, Vec3) -> Option<(usize, f32, Vec3)>,
) -> bool {
    let (mut p, mut v) = (*position, *velocity);
    let mut remaining = dt;
    let mut hits = 0;
    loop {
        let d = v * remaining;
        let Some((k, t, n)) = first_hit(p, d) else {
            p += d;
            break;
        };
        let x = p + d * t;
        p = x + n * skin(x);
        v = responses[k].reflect(v, n);
        hits += 1;
        remaining *= 1.0 - t;
        if hits >= max_bounces || remaining <= 0.0 || remaining.is_nan() {
            break;
        }
    }
    *position = p;
    *velocity = v;
    hits > 0
}

/// Step every particle of the slices with `sweep_one`; returns how many hit something.
#[inline(always)]
fn each(
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    mut sweep_one: impl FnMut(&mut Vec3, &mut Vec3) -> bool,
) -> u64 {
    let mut collided = 0;
    for (p, v) in position.iter_mut().zip(velocity.iter_mut()) {
        collided += u64::from(sweep_one(p, v));
    }
    collided
}

/// A plane `n · x = offset` (free side `n · x > offset`): the first hit of `p + t d`, from
/// the signed distances at both ends.
#[inline(always)]
fn plane_hit(n: Vec3, offset: f32, p: Vec3, d: Vec3, e: Vec3) -> Option<(f32, Vec3)> {
    let s0 = n.dot(p) - offset;
    let s1 = n.dot(e) - offset;
    if !(s1 <= 0.0 || s0 <= 0.0) {
        return None;
    }
    let t = if s0 <= 0.0 {
        0.0
    } else {
        (s0 / (s0 - s1)).min(1.0)
    };
    (n.dot(d) < 0.0 && t >= 0.0).then_some((t, n))
}

/// The paper's scene as a tight loop: one sphere (object 0) and one plane (object 1).
#[derive(Debug, Clone, Copy)]
pub struct SpherePlane {
    center: Vec3,
    radius2: f32,
    normal: Vec3,
    offset: f32,
    responses: [Response; 2],
}

impl SpherePlane {
    /// The loop for the paper's scene (its sphere and ground plane, their responses).
    #[must_use]
    pub fn new(scene: &PaperScene) -> SpherePlane {
        let (sphere, plane) = (&scene.0[0], &scene.1[0]);
        SpherePlane {
            center: sphere.shape.center(),
            radius2: sphere.shape.radius() * sphere.shape.radius(),
            normal: plane.shape.normal(),
            offset: plane.shape.offset(),
            responses: [sphere.response, plane.response],
        }
    }

    /// First hit of `p + t d` over the sphere and the plane.
    #[inline(always)]
    fn first_hit(&self, p: Vec3, d: Vec3) -> Option<(usize, f32, Vec3)> {
        let e = p + d;
        let w = p - self.center;
        let c = w.length_squared() - self.radius2;
        let b = w.dot(d);
        let a = d.length_squared();
        let end = (e - self.center).length_squared() - self.radius2;
        let disc = b * b - a * c;
        let s1 = self.normal.dot(e) - self.offset;
        let s0 = self.normal.dot(p) - self.offset;
        // Neither surface within reach (no branches until here): the common case.
        let sphere_maybe = (c <= 0.0) | (end <= 0.0) | ((b < 0.0) & (disc >= 0.0) & (-b <= a));
        let plane_maybe = (s1 <= 0.0) | (s0 <= 0.0);
        if !(sphere_maybe | plane_maybe) {
            return None;
        }
        let sphere = if c <= 0.0 {
            // Inside or on the surface: a hit now if moving in.
            (b < 0.0).then(|| (0.0, w.normalize_or(Vec3::Y)))
        } else {
            let root = if b < 0.0 && disc >= 0.0 {
                c / (libm::sqrtf(disc) - b)
            } else {
                f32::INFINITY
            };
            let t = if root <= 1.0 {
                Some(root)
            } else if end <= 0.0 {
                // The end is inside although the roots say otherwise: enter at the end.
                Some(1.0)
            } else {
                None
            };
            t.filter(|&t| t >= 0.0)
                .map(|t| (t, (w + d * t).normalize_or(-d.normalize_or(Vec3::Y))))
                .filter(|&(_, n)| n.dot(d) < 0.0)
        };
        let plane = if plane_maybe {
            plane_hit(self.normal, self.offset, p, d, e)
        } else {
            None
        };
        match (sphere, plane) {
            (Some((ts, ns)), Some((tp, np))) => {
                Some(if tp < ts { (1, tp, np) } else { (0, ts, ns) })
            }
            (Some((t, n)), None) => Some((0, t, n)),
            (None, Some((t, n))) => Some((1, t, n)),
            (None, None) => None,
        }
    }

    /// One step of every particle of the slices; returns how many hit something.
    pub fn step(
        &self,
        position: &mut [Vec3],
        velocity: &mut [Vec3],
        dt: f32,
        max_bounces: u32,
    ) -> u64 {
        each(position, velocity, |p, v| {
            sweep(p, v, dt, max_bounces, &self.responses, |p, d| {
                self.first_hit(p, d)
            })
        })
    }
}

/// Six axis-aligned walls facing into the box `[lo, hi]` (containment), objects in the order
/// −x, +x, −y, +y, −z, +z faces, one response for all.
#[derive(Debug, Clone, Copy)]
pub struct AxisBox {
    lo: Vec3,
    hi: Vec3,
    responses: [Response; 6],
}

impl AxisBox {
    /// The loop for the box `[lo, hi]` with `response` on every wall.
    #[must_use]
    pub fn new(lo: Vec3, hi: Vec3, response: Response) -> AxisBox {
        AxisBox {
            lo,
            hi,
            responses: [response; 6],
        }
    }

    /// First hit of `p + t d` over the six walls.
    #[inline(always)]
    fn first_hit(&self, p: Vec3, d: Vec3) -> Option<(usize, f32, Vec3)> {
        let e = p + d;
        // Signed distances to the lower and upper walls at both ends, per axis.
        let (lo0, lo1) = (p - self.lo, e - self.lo);
        let (hi0, hi1) = (self.hi - p, self.hi - e);
        let reach = lo1.cmple(Vec3::ZERO)
            | hi1.cmple(Vec3::ZERO)
            | lo0.cmple(Vec3::ZERO)
            | hi0.cmple(Vec3::ZERO);
        if !reach.any() {
            return None;
        }
        // Time of each wall's hit (infinite if none), in object order; earliest by selects.
        let wall = |s0: f32, s1: f32, into: bool| -> f32 {
            let t = if s0 <= 0.0 {
                0.0
            } else {
                (s0 / (s0 - s1)).min(1.0)
            };
            if into && (s1 <= 0.0 || s0 <= 0.0) && t >= 0.0 {
                t
            } else {
                f32::INFINITY
            }
        };
        let times = [
            wall(lo0.x, lo1.x, d.x < 0.0),
            wall(hi0.x, hi1.x, d.x > 0.0),
            wall(lo0.y, lo1.y, d.y < 0.0),
            wall(hi0.y, hi1.y, d.y > 0.0),
            wall(lo0.z, lo1.z, d.z < 0.0),
            wall(hi0.z, hi1.z, d.z > 0.0),
        ];
        let (mut k, mut best) = (0, times[0]);
        for (j, &t) in times.iter().enumerate().skip(1) {
            if t < best {
                (k, best) = (j, t);
            }
        }
        if best == f32::INFINITY {
            return None;
        }
        const NORMALS: [Vec3; 6] = [
            Vec3::X,
            Vec3::NEG_X,
            Vec3::Y,
            Vec3::NEG_Y,
            Vec3::Z,
            Vec3::NEG_Z,
        ];
        Some((k, best, NORMALS[k]))
    }

    /// One step of every particle of the slices; returns how many hit something.
    pub fn step(
        &self,
        position: &mut [Vec3],
        velocity: &mut [Vec3],
        dt: f32,
        max_bounces: u32,
    ) -> u64 {
        each(position, velocity, |p, v| {
            sweep(p, v, dt, max_bounces, &self.responses, |p, d| {
                self.first_hit(p, d)
            })
        })
    }
}

/// The sphere of centre `center` and squared radius `radius2`: the first entry of `p + t d`
/// (end point `e`), or a hit now from inside when moving in.
#[inline(always)]
fn sphere_hit(center: Vec3, radius2: f32, p: Vec3, d: Vec3, e: Vec3) -> Option<(f32, Vec3)> {
    let w = p - center;
    let c = w.length_squared() - radius2;
    let b = w.dot(d);
    let a = d.length_squared();
    let end = (e - center).length_squared() - radius2;
    let disc = b * b - a * c;
    if !((c <= 0.0) | (end <= 0.0) | ((b < 0.0) & (disc >= 0.0) & (-b <= a))) {
        return None;
    }
    if c <= 0.0 {
        return (b < 0.0).then(|| (0.0, w.normalize_or(Vec3::Y)));
    }
    let root = if b < 0.0 && disc >= 0.0 {
        c / (libm::sqrtf(disc) - b)
    } else {
        f32::INFINITY
    };
    let t = if root <= 1.0 {
        root
    } else if end <= 0.0 {
        1.0
    } else {
        return None;
    };
    let n = (w + d * t).normalize_or(-d.normalize_or(Vec3::Y));
    (t >= 0.0 && n.dot(d) < 0.0).then_some((t, n))
}

/// Outward normal of the face of the box of half extents `half` nearest to `o` (box frame).
#[inline(always)]
fn nearest_face(o: Vec3, half: Vec3) -> Vec3 {
    let gap = half - o.abs();
    let axis = if gap.x <= gap.y && gap.x <= gap.z {
        0
    } else if gap.y <= gap.z {
        1
    } else {
        2
    };
    let mut n = Vec3::ZERO;
    n[axis] = if o[axis] < 0.0 { -1.0 } else { 1.0 };
    n
}

/// The box `bounds` (centre `center`, half extents `half`, in the frame of `p` and `d`): the
/// first entry of `p + t d`, `t ∈ [0, 1]`, by slabs about the centre; a hit now from inside;
/// the end point inside decides a hit the slabs missed by rounding. Inside is decided on the
/// box's corners, as the core's box does.
#[inline(always)]
fn box_hit(p: Vec3, d: Vec3, bounds: &Aabb, center: Vec3, half: Vec3) -> Option<(f32, Vec3)> {
    let o = p - center;
    if bounds.contains(p) {
        let n = nearest_face(o, half);
        return (n.dot(d) < 0.0).then_some((0.0, n));
    }
    let inv = d.recip();
    let near = (-half.copysign(d) - o) * inv;
    let far = (half.copysign(d) - o) * inv;
    // Axes the segment does not move along: inside their slab or no hit.
    let still = d.cmpeq(Vec3::ZERO);
    let slabs = if (still & o.abs().cmpgt(half)).any() {
        None
    } else {
        let near = Vec3::select(still, Vec3::splat(f32::NEG_INFINITY), near);
        let far = Vec3::select(still, Vec3::splat(f32::INFINITY), far);
        let enter = near.max_element();
        let exit = far.min_element().min(1.0);
        (enter >= 0.0 && enter <= exit).then(|| {
            let axis = if near.x == enter {
                0
            } else if near.y == enter {
                1
            } else {
                2
            };
            let mut n = Vec3::ZERO;
            n[axis] = if d[axis] > 0.0 { -1.0 } else { 1.0 };
            (enter, n)
        })
    };
    if let Some((t, n)) = slabs {
        return (n.dot(d) < 0.0).then_some((t, n));
    }
    let e = p + d;
    if bounds.contains(e) {
        let n = nearest_face(e - center, half);
        return (n.dot(d) < 0.0).then_some((1.0, n));
    }
    None
}

/// Whether the segment from `p` to `e` misses the box `b` (its bounding box does).
#[inline(always)]
fn misses(p: Vec3, e: Vec3, b: &Aabb) -> bool {
    (p.min(e).cmpgt(b.max) | p.max(e).cmplt(b.min)).any()
}

/// An oriented box as the tight loop keeps it: world bounds, centre, the world-to-box
/// rotation and back, half extents.
#[derive(Debug, Clone, Copy)]
struct Oriented {
    bounds: Aabb,
    center: Vec3,
    to_box: Mat3,
    to_world: Mat3,
    half: Vec3,
}

/// The game scene (and the dense scene: the same objects) as a tight loop: 64 objects of
/// five kinds, every one tested in object order.
#[derive(Debug, Clone)]
pub struct GameObjects<'a> {
    ground: (Vec3, f32),
    spheres: Vec<(Vec3, f32)>,
    boxes: Vec<(Aabb, Vec3, Vec3)>,
    oriented: Vec<Oriented>,
    rock: (&'a TriMesh<'a>, Aabb),
    responses: Vec<Response>,
}

impl<'a> GameObjects<'a> {
    /// The loop for the game scene.
    #[must_use]
    pub fn new(scene: &'a GameScene<'a>) -> GameObjects<'a> {
        let mut responses = vec![scene.0[0].response];
        let g = &scene.0[0].shape;
        let spheres = scene
            .1
            .iter()
            .map(|c| {
                responses.push(c.response);
                (c.shape.center(), c.shape.radius() * c.shape.radius())
            })
            .collect();
        let boxes = scene
            .2
            .iter()
            .map(|c| {
                responses.push(c.response);
                let (o, h) = (c.shape.center(), c.shape.half_extents());
                (Aabb::new(o - h, o + h), o, h)
            })
            .collect();
        let oriented = scene
            .3
            .iter()
            .map(|c| {
                responses.push(c.response);
                let q = c.shape.rotation();
                Oriented {
                    bounds: c.shape.local_aabb(),
                    center: c.shape.translation(),
                    to_box: Mat3::from_quat(q.conjugate()),
                    to_world: Mat3::from_quat(q),
                    half: c.shape.shape().half_extents(),
                }
            })
            .collect();
        let rock = &scene.4[0];
        responses.push(rock.response);
        GameObjects {
            ground: (g.normal(), g.offset()),
            spheres,
            boxes,
            oriented,
            rock: (&rock.shape, rock.shape.local_aabb()),
            responses,
        }
    }

    /// First hit of `p + t d` over every object, in object order (ties to the lower index).
    #[inline(always)]
    fn first_hit(&self, p: Vec3, d: Vec3) -> Option<(usize, f32, Vec3)> {
        let e = p + d;
        let mut best: Option<(usize, f32, Vec3)> = None;
        let mut keep = |k: usize, hit: Option<(f32, Vec3)>| {
            if let Some((t, n)) = hit {
                if best.is_none_or(|(_, b, _)| t < b) {
                    best = Some((k, t, n));
                }
            }
        };
        keep(0, plane_hit(self.ground.0, self.ground.1, p, d, e));
        let mut k = 1;
        for &(c, r2) in &self.spheres {
            keep(k, sphere_hit(c, r2, p, d, e));
            k += 1;
        }
        for (b, c, h) in &self.boxes {
            if !misses(p, e, b) {
                keep(k, box_hit(p, d, b, *c, *h));
            }
            k += 1;
        }
        for o in &self.oriented {
            if !misses(p, e, &o.bounds) {
                let local = Aabb::new(-o.half, o.half);
                let hit = box_hit(
                    o.to_box * (p - o.center),
                    o.to_box * d,
                    &local,
                    Vec3::ZERO,
                    o.half,
                );
                keep(k, hit.map(|(t, n)| (t, o.to_world * n)));
            }
            k += 1;
        }
        let (mesh, bounds) = self.rock;
        if !misses(p, e, &bounds) {
            let hit = mesh
                .cast_local_ray(p, d, 1.0)
                .filter(|h| h.normal.dot(d) < 0.0)
                .map(|h| (h.toi, h.normal));
            keep(k, hit);
        }
        best
    }

    /// One step of every particle of the slices; returns how many hit something.
    pub fn step(
        &self,
        position: &mut [Vec3],
        velocity: &mut [Vec3],
        dt: f32,
        max_bounces: u32,
    ) -> u64 {
        each(position, velocity, |p, v| {
            sweep(p, v, dt, max_bounces, &self.responses, |p, d| {
                self.first_hit(p, d)
            })
        })
    }
}

/// Rain on the terrain as a tight loop: the mesh (object 0) through its own hierarchy, and
/// the ground plane (object 1) inline.
#[derive(Debug, Clone, Copy)]
pub struct MeshGround<'a> {
    mesh: &'a TriMesh<'a>,
    normal: Vec3,
    offset: f32,
    responses: [Response; 2],
}

impl<'a> MeshGround<'a> {
    /// The loop for the terrain scene.
    #[must_use]
    pub fn new(scene: &'a TerrainScene<'a>) -> MeshGround<'a> {
        let (mesh, plane) = (&scene.0[0], &scene.1[0]);
        MeshGround {
            mesh: &mesh.shape,
            normal: plane.shape.normal(),
            offset: plane.shape.offset(),
            responses: [mesh.response, plane.response],
        }
    }

    /// First hit of `p + t d` over the mesh and the ground.
    #[inline(always)]
    fn first_hit(&self, p: Vec3, d: Vec3) -> Option<(usize, f32, Vec3)> {
        let mesh = self
            .mesh
            .cast_local_ray(p, d, 1.0)
            .filter(|h| h.normal.dot(d) < 0.0)
            .map(|h| (h.toi, h.normal));
        let plane = plane_hit(self.normal, self.offset, p, d, p + d);
        match (mesh, plane) {
            (Some((tm, nm)), Some((tp, np))) => {
                Some(if tp < tm { (1, tp, np) } else { (0, tm, nm) })
            }
            (Some((t, n)), None) => Some((0, t, n)),
            (None, Some((t, n))) => Some((1, t, n)),
            (None, None) => None,
        }
    }

    /// One step of every particle of the slices; returns how many hit something.
    pub fn step(
        &self,
        position: &mut [Vec3],
        velocity: &mut [Vec3],
        dt: f32,
        max_bounces: u32,
    ) -> u64 {
        each(position, velocity, |p, v| {
            sweep(p, v, dt, max_bounces, &self.responses, |p, d| {
                self.first_hit(p, d)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pentagrid::{reference, Conversion, PaperStorage, Particles, Pipeline, Settings};
    use pentagrid_scenarios::scenario::paper;
    use pentagrid_scenarios::{containment, terrain};

    const BOUNCES: u32 = 4;

    /// The tight loop's collisions and the reference's on clones of the same state.
    fn both(
        (p, v): &(Vec<Vec3>, Vec<Vec3>),
        tight: impl Fn(&mut [Vec3], &mut [Vec3]) -> u64,
        brute: impl Fn(&mut Particles<'_>) -> u64,
    ) -> (u64, u64) {
        let (mut p1, mut v1) = (p.clone(), v.clone());
        let (mut p2, mut v2) = (p.clone(), v.clone());
        let a = tight(&mut p1, &mut v1);
        let b = brute(&mut Particles::new(&mut p2, &mut v2).unwrap());
        (a, b)
    }

    #[test]
    fn paper_loop_finds_the_reference_collisions() {
        let scene = paper::scene();
        let mut storage = Box::new(PaperStorage::new());
        let mut pipeline = Pipeline::new(
            paper::grid(Conversion::Fast),
            &scene,
            Settings::default(),
            storage.as_storage(),
        )
        .unwrap();
        let state = paper::state(&mut pipeline, 10);
        let tight = SpherePlane::new(&scene);
        let (a, b) = both(
            &state,
            |p, v| tight.step(p, v, paper::DT, BOUNCES),
            |x| {
                reference::step(
                    &scene,
                    x,
                    paper::DT,
                    &Settings::default().with_max_bounces(BOUNCES),
                )
                .unwrap()
                .collisions
            },
        );
        assert!(b > 100, "{b}");
        assert_eq!(a, b);
    }

    #[test]
    fn box_loop_finds_the_reference_collisions() {
        let scene = containment::walls();
        let state = containment::particles(20_000, 3);
        let tight = AxisBox::new(
            Vec3::ZERO,
            Vec3::splat(containment::SIZE),
            scene[0].response,
        );
        let (a, b) = both(
            &state,
            |p, v| tight.step(p, v, containment::DT, BOUNCES),
            |x| {
                reference::step(
                    &scene,
                    x,
                    containment::DT,
                    &Settings::default().with_max_bounces(BOUNCES),
                )
                .unwrap()
                .collisions
            },
        );
        assert!(b > 100, "{b}");
        assert_eq!(a, b);
    }

    #[test]
    fn game_loop_finds_the_reference_collisions() {
        use pentagrid_scenarios::game::{self, Rock};
        let mut rock = Rock::new();
        let scene = game::scene(&mut rock);
        let tight = GameObjects::new(&scene);
        for state in [
            game::particles(&scene, 20_000, 6),
            game::dense(&scene, 10_000, 6),
        ] {
            let (a, b) = both(
                &(state.position, state.velocity),
                |p, v| tight.step(p, v, game::DT, BOUNCES),
                |x| {
                    reference::step(
                        &scene,
                        x,
                        game::DT,
                        &Settings::default().with_max_bounces(BOUNCES),
                    )
                    .unwrap()
                    .collisions
                },
            );
            assert!(b > 20, "{b}");
            assert_eq!(a, b);
        }
    }

    #[test]
    fn mesh_loop_finds_the_reference_collisions() {
        let mut t = terrain::Terrain::new();
        let scene = terrain::scene(&mut t);
        let state = terrain::rain(20_000, 5);
        let tight = MeshGround::new(&scene);
        let (a, b) = both(
            &state,
            |p, v| tight.step(p, v, terrain::DT, BOUNCES),
            |x| {
                reference::step(
                    &scene,
                    x,
                    terrain::DT,
                    &Settings::default().with_max_bounces(BOUNCES),
                )
                .unwrap()
                .collisions
            },
        );
        assert!(b > 100, "{b}");
        assert_eq!(a, b);
    }
}
