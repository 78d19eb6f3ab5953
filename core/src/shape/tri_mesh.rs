//! Triangle meshes from borrowed vertex and index slices, with a bounding-volume hierarchy
//! built into caller-provided storage.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::geom::{checked_hit, pad_box, unit_scale};
use super::{RayHit, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::{DVec3, Vec3};

/// Marks a leaf in [`BvhNode::right`].
const LEAF: u32 = u32::MAX;

/// Depth of the traversal stacks. A median split of `n` triangles is `⌈log2 n⌉ + 1` levels
/// deep (at most 33 for `n < 2³²`) and a traversal holds at most one entry per level plus
/// one, so this never fills.
const STACK: usize = 64;

/// A traversal stack: node indices (with a key where the traversal orders by one). A push
/// cannot fail ([`STACK`]); were it to, the node would be left out (its `Err` is ignored),
/// as the hand-kept stacks of [`TriMesh::distance_lower_bound`] and `closest_point` leave it
/// out. Those two keep an array and a length because there a `Stack` compiled to about 1 %
/// more instructions (callgrind, 20,000 queries of a 2,208-triangle mesh); in the other
/// traversals it compiled to as many or fewer. A one-byte length compiles to fewer
/// instructions than a `usize` one.
type Stack<T> = heapless::Vec<T, STACK, u8>;

/// Leaves holding a segment's end point that a ray query keeps for the end-point rule.
const CANDIDATES: usize = 8;

/// The leaves a ray query keeps for the end-point rule ([`CANDIDATES`] at most).
type Candidates = heapless::Vec<u32, CANDIDATES>;

/// One node of a [`TriMesh`]'s bounding-volume hierarchy. Callers only allocate them
/// ([`BvhNode::EMPTY`], [`TriMesh::nodes_needed`]); [`TriMesh::new`] fills them in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhNode {
    min: Vec3,
    max: Vec3,
    /// Left child, or the triangle of a leaf.
    left: u32,
    /// Right child, or [`LEAF`].
    right: u32,
}

impl BvhNode {
    /// A placeholder for storage that [`TriMesh::new`] overwrites.
    pub const EMPTY: BvhNode = BvhNode {
        min: Vec3::ZERO,
        max: Vec3::ZERO,
        left: 0,
        right: LEAF,
    };

    /// The node's (slightly padded) bounding box.
    #[inline]
    #[must_use]
    pub fn aabb(&self) -> Aabb {
        Aabb::new(self.min, self.max)
    }

    #[inline]
    fn is_leaf(&self) -> bool {
        self.right == LEAF
    }
}

impl Default for BvhNode {
    fn default() -> Self {
        BvhNode::EMPTY
    }
}

/// How a [`TriMesh`] is interpreted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshMode {
    /// A thin shell: every face can be hit from either side, and the reported normal is the
    /// face normal turned against the ray. There is no inside: `toi = 0` only when the origin
    /// lies exactly on a face; a segment whose rounded end point lies just behind a face (as
    /// seen from where its exact end is) hits at `max_toi` (the end-point rule), so nothing
    /// slips through a shell by rounding. Works for open meshes (terrain, walls, cloth).
    TwoSided,
    /// A solid bounded by the mesh. **Precondition:** the mesh is closed (watertight: every
    /// edge shared by exactly two triangles, shared vertices referenced by the same index,
    /// not self-intersecting). Inside means an odd number of crossings along a ray from the
    /// point (parity; the winding order does not matter). From inside, `toi = 0` with the
    /// direction from the point to the nearest point of the surface as the outward normal;
    /// from outside, the first face crossed, its normal turned against the ray.
    Solid,
}

/// A triangle mesh over borrowed vertices and indices, with its own bounding-volume
/// hierarchy (BVH) in borrowed node storage. No allocation.
///
/// # Acceleration
/// The BVH has one leaf per triangle and is built by a deterministic median split: each node
/// splits its triangles in half at the median of their box centres along the longest axis
/// of those centres (ties broken by triangle index), so the tree is balanced,
/// `⌈log2 n⌉ + 1` levels deep, and the same on every platform. Building costs
/// O(n log n) and needs [`TriMesh::nodes_needed`]`(n) = 2n - 1` nodes.
///
/// # Queries
/// - Ray casts visit the nodes the ray crosses, nearest first, and stop at the nearest hit:
///   O(log n) for a ray that hits a surface: about 1 µs for 10,000 triangles (measured in the
///   workspace tests, on par with parry's mesh).
///   The triangle test is watertight: a ray through an edge or vertex shared by two
///   triangles crosses exactly one of them (a tie rule on the edge functions), so rays cannot
///   slip through cracks and parity counts are exact.
/// - In [`MeshMode::Solid`], an origin inside the mesh's bounding box costs one extra
///   parity ray (along the axis towards the nearest side of the box) and, when inside, a
///   nearest-point query.
/// - [`Shape::distance_lower_bound`]: the distance to the nearest leaf box (tight to the
///   size of a triangle); [`Shape::cone_distance_bound`]: the smallest bound over the leaf
///   boxes the cone meets (each through its circumscribed ball), pruned through the tree.
///
/// # Frames and units
/// The vertices are in the shape's frame, in world units; place a mesh with
/// [`Transformed`](super::Transformed).
///
/// ```
/// use pentagrid::shape::{BvhNode, MeshMode, Shape, TriMesh};
/// use glam::Vec3;
/// // A closed tetrahedron.
/// let v = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
/// let t = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
/// let mut nodes = [BvhNode::EMPTY; 7];
/// assert_eq!(TriMesh::nodes_needed(t.len()), nodes.len());
/// let mesh = TriMesh::new(&v, &t, &mut nodes, MeshMode::Solid)?;
/// let hit = mesh.cast_local_ray(Vec3::new(0.2, 0.2, -1.0), Vec3::Z, 10.0).unwrap();
/// assert_eq!((hit.toi, hit.normal), (1.0, Vec3::NEG_Z));
/// assert!(mesh.contains(Vec3::splat(0.1)));
/// assert_eq!(mesh.cast_local_ray(Vec3::splat(0.1), Vec3::X, 1.0).unwrap().toi, 0.0);
///
/// let mut small = [BvhNode::EMPTY; 6];
/// assert!(TriMesh::new(&v, &t, &mut small, MeshMode::Solid).is_err());
/// # Ok::<(), pentagrid::ShapeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriMesh<'a> {
    vertices: &'a [Vec3],
    indices: &'a [[u32; 3]],
    nodes: &'a [BvhNode],
    mode: MeshMode,
}

/// A ray prepared for the watertight triangle test: the coordinate permutation that makes
/// `kz` the dominant axis of `u`, and the shear that maps `u` to the `kz` axis.
struct Ray {
    o: Vec3,
    inv: Vec3,
    k: [usize; 3],
    shear: Vec3,
}

impl Ray {
    /// `u` has its largest component ±1 (see `unit_scale`).
    fn new(o: Vec3, u: Vec3) -> Ray {
        let a = u.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
        let sz = 1.0 / u[kz];
        Ray {
            o,
            inv: Vec3::ONE / u,
            k: [kx, ky, kz],
            shear: Vec3::new(u[kx] * sz, u[ky] * sz, sz),
        }
    }

    /// Entry `t` of the ray into a node's box within `[lo, hi]`, with a small relative margin.
    #[inline]
    fn enters(&self, n: &BvhNode, lo: f32, hi: f32) -> Option<f32> {
        let t1 = (n.min - self.o) * self.inv;
        let t2 = (n.max - self.o) * self.inv;
        let near = t1.min(t2).max_element();
        let far = t1.max(t2).min_element();
        // Widen by a relative margin (infinite bounds stay infinite: no `inf - inf`).
        let near = near
            * if near > 0.0 {
                1.0 - 2.0e-6
            } else {
                1.0 + 2.0e-6
            };
        let far = far
            * if far > 0.0 {
                1.0 + 2.0e-6
            } else {
                1.0 - 2.0e-6
            };
        let (a, b) = (near.max(lo), far.min(hi));
        if a <= b {
            Some(a)
        } else {
            None
        }
    }
}

/// Whether the edge with normalised edge function `e` and normalised direction `(dx, dy)`
/// owns the point: inside, or on the edge and the edge is on the owning side.
#[inline]
fn owns(e: f32, dx: f32, dy: f32) -> bool {
    e > 0.0 || (e == 0.0 && (dy > 0.0 || (dy == 0.0 && dx > 0.0)))
}

impl<'a> TriMesh<'a> {
    /// Nodes [`TriMesh::new`] needs for `triangles` triangles: `2 * triangles - 1`.
    #[inline]
    #[must_use]
    pub const fn nodes_needed(triangles: usize) -> usize {
        if triangles == 0 {
            0
        } else {
            2 * triangles - 1
        }
    }

    /// A mesh over `vertices` and `indices` (three vertex indices per triangle), building its
    /// hierarchy into the first [`nodes_needed`](TriMesh::nodes_needed) elements of `nodes`.
    ///
    /// Errors: no triangle (or more than 2³¹) → [`ShapeError::SizeMismatch`]; a non-finite
    /// vertex → [`ShapeError::NonFinite`]; an index beyond `vertices` →
    /// [`ShapeError::IndexOutOfRange`]; `nodes` too short → [`ShapeError::StorageTooSmall`].
    /// Degenerate (zero-area) triangles are allowed and never hit. O(n log n), allocation-free.
    pub fn new(
        vertices: &'a [Vec3],
        indices: &'a [[u32; 3]],
        nodes: &'a mut [BvhNode],
        mode: MeshMode,
    ) -> Result<TriMesh<'a>, ShapeError> {
        let n = indices.len();
        if n == 0 || n > (1 << 31) {
            return Err(ShapeError::SizeMismatch);
        }
        if !vertices.iter().all(|v| v.is_finite()) {
            return Err(ShapeError::NonFinite);
        }
        if indices
            .iter()
            .flatten()
            .any(|&i| i as usize >= vertices.len())
        {
            return Err(ShapeError::IndexOutOfRange);
        }
        let needed = Self::nodes_needed(n);
        if nodes.len() < needed {
            return Err(ShapeError::StorageTooSmall);
        }
        {
            let (internal, leaves) = nodes[..needed].split_at_mut(n - 1);
            for (i, (leaf, tri)) in leaves.iter_mut().zip(indices).enumerate() {
                let [a, b, c] = tri.map(|k| vertices[k as usize]);
                let bx = pad_box(a.min(b).min(c), a.max(b).max(c));
                *leaf = BvhNode {
                    min: bx.min,
                    max: bx.max,
                    left: i as u32,
                    right: LEAF,
                };
            }
            let mut next = 0usize;
            build(internal, leaves, 0, n, &mut next);
        }
        let shared: &'a [BvhNode] = nodes;
        Ok(TriMesh {
            vertices,
            indices,
            nodes: &shared[..needed],
            mode,
        })
    }

    /// The borrowed vertices.
    #[inline]
    #[must_use]
    pub fn vertices(&self) -> &'a [Vec3] {
        self.vertices
    }

    /// The borrowed triangles.
    #[inline]
    #[must_use]
    pub fn indices(&self) -> &'a [[u32; 3]] {
        self.indices
    }

    /// The hierarchy (the root is node 0).
    #[inline]
    #[must_use]
    pub fn nodes(&self) -> &'a [BvhNode] {
        self.nodes
    }

    /// Two-sided shell or closed solid.
    #[inline]
    #[must_use]
    pub fn mode(&self) -> MeshMode {
        self.mode
    }

    /// Number of triangles.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Always `false`: a mesh has at least one triangle.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    #[inline]
    fn node(&self, i: u32) -> BvhNode {
        self.nodes
            .get(i as usize)
            .copied()
            .unwrap_or(BvhNode::EMPTY)
    }

    #[inline]
    fn triangle(&self, t: u32) -> [Vec3; 3] {
        let idx = self.indices.get(t as usize).copied().unwrap_or([0; 3]);
        idx.map(|k| self.vertices.get(k as usize).copied().unwrap_or(Vec3::ZERO))
    }

    /// Watertight ray/triangle test: `t` (units of `r.u`) where the ray's line crosses
    /// triangle `tri`, if it does.
    #[inline]
    fn crossing(&self, r: &Ray, tri: u32) -> Option<f32> {
        let [a, b, c] = self.triangle(tri);
        let [kx, ky, kz] = r.k;
        let s = r.shear;
        let (a, b, c) = (a - r.o, b - r.o, c - r.o);
        let (ax, ay) = (a[kx] - s.x * a[kz], a[ky] - s.y * a[kz]);
        let (bx, by) = (b[kx] - s.x * b[kz], b[ky] - s.y * b[kz]);
        let (cx, cy) = (c[kx] - s.x * c[kz], c[ky] - s.y * c[kz]);
        // Edge functions of b→c, c→a, a→b at the ray (the projected origin).
        let e_u = cx * by - cy * bx;
        let e_v = ax * cy - ay * cx;
        let e_w = bx * ay - by * ax;
        let det = e_u + e_v + e_w;
        if !(det != 0.0) || !det.is_finite() {
            return None;
        }
        let sg = if det > 0.0 { 1.0 } else { -1.0 };
        if !owns(e_u * sg, (cx - bx) * sg, (cy - by) * sg)
            || !owns(e_v * sg, (ax - cx) * sg, (ay - cy) * sg)
            || !owns(e_w * sg, (bx - ax) * sg, (by - ay) * sg)
        {
            return None;
        }
        let t = (e_u * (s.z * a[kz]) + e_v * (s.z * b[kz]) + e_w * (s.z * c[kz])) / det;
        if t.is_finite() {
            Some(t)
        } else {
            None
        }
    }

    /// The end-point rule (see the [ray semantics](super#ray-semantics-solid-shapes)), once the
    /// segment `origin + t dir`, `t ∈ [0, max_toi]`, crossed no face: the particle ends at the
    /// rounded point `end = origin + dir * max_toi`, which far from the origin can lie just
    /// behind a face the exact segment stops short of (a two-sided shell has no inside to
    /// bring it back; a solid's inside test would). So the short segment from the exact end
    /// (in `f64`, where `origin + dir * max_toi` is exact to 2⁻⁵³) to `end` is tested against
    /// the faces whose padded leaf box holds `end`; the first it crosses (by a point query
    /// down the hierarchy, left child first) gives a hit at `max_toi` with the face normal
    /// turned towards the exact end, the side the particle should stay on (outward for a
    /// solid). "Behind" is thus decided from the side the segment's exact end is on, not its
    /// start, which for a segment passing over a ridge may be behind the other face's plane.
    /// Cost: nothing when the two ends agree bit for bit; else the test of the leaves the ray
    /// query visited whose box holds `end` (`listed`, usually one or two), or, when the ray
    /// query may not have visited them all (`None`: too many, or a segment so long that its
    /// scaled direction strays from `end` by more than a leaf box's padding), a point query
    /// (O(log n), box tests only except at the leaves holding `end`).
    fn end_hit(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        listed: Option<&[u32]>,
    ) -> Option<RayHit> {
        if !max_toi.is_finite() {
            return None;
        }
        let end = origin + dir * max_toi;
        let exact = origin.as_dvec3() + dir.as_dvec3() * f64::from(max_toi);
        let to = end.as_dvec3();
        if exact == to || !end.is_finite() || !exact.is_finite() {
            return None;
        }
        let face_hit = |tri: u32| {
            let front = segment_crosses(exact, to, self.triangle(tri))?;
            let normal = self.face_normal(tri);
            let normal = if front { normal } else { -normal };
            checked_hit(max_toi, normal, -dir, max_toi)
        };
        // The ray query's leaves suffice when its line passes within a leaf pad (4e-7 of the
        // coordinates) of `end`: the scaled direction is off by 2^-24 relative, over the
        // segment's length.
        let reach = (dir * max_toi).abs().max_element();
        let pad = end.abs().max_element() * 4.0e-7;
        if let Some(listed) = listed.filter(|_| reach * 1.2e-7 < pad * 0.25) {
            return listed.iter().find_map(|&tri| face_hit(tri));
        }
        let root = self.node(0);
        if !root.aabb().contains(end) {
            return None;
        }
        let mut stack = Stack::<u32>::new();
        let _ = stack.push(0);
        while let Some(i) = stack.pop() {
            let n = self.node(i);
            if n.is_leaf() {
                if let Some(hit) = face_hit(n.left) {
                    return Some(hit);
                }
                continue;
            }
            // The left child on top, so that it is visited first.
            for child in [n.right, n.left] {
                if self.node(child).aabb().contains(end) {
                    let _ = stack.push(child);
                }
            }
        }
        None
    }

    /// Unit normal of triangle `tri` by its winding (zero if degenerate).
    #[inline]
    fn face_normal(&self, tri: u32) -> Vec3 {
        let [a, b, c] = self.triangle(tri);
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// The nearest crossing with `t ∈ [0, t_max]` (units of `r.u`), and its triangle; and,
    /// for the end-point rule, the first [`CANDIDATES`] visited leaves whose box holds `end`
    /// in `near_end`, with whether that list is complete (`false` when some were left out).
    fn nearest(
        &self,
        r: &Ray,
        t_max: f32,
        end: Vec3,
        near_end: &mut Candidates,
    ) -> (Option<(f32, u32)>, bool) {
        let mut complete = true;
        let mut best: Option<(f32, u32)> = None;
        let mut limit = t_max;
        let mut stack = Stack::<(u32, f32)>::new();
        if let Some(t) = r.enters(&self.node(0), 0.0, limit) {
            let _ = stack.push((0, t));
        }
        while let Some((i, t_in)) = stack.pop() {
            if t_in > limit {
                continue;
            }
            let n = self.node(i);
            if n.is_leaf() {
                if let Some(t) = self.crossing(r, n.left) {
                    let better = best.map_or(t <= limit, |(bt, _)| t < bt);
                    if t >= 0.0 && better {
                        best = Some((t, n.left));
                        limit = t;
                    }
                }
                if best.is_none() && n.aabb().contains(end) && near_end.push(n.left).is_err() {
                    complete = false;
                }
                continue;
            }
            let tl = r.enters(&self.node(n.left), 0.0, limit);
            let tr = r.enters(&self.node(n.right), 0.0, limit);
            // Push the farther child first so that the nearer one is visited first.
            let mut push = |child: u32, t: Option<f32>| {
                if let Some(t) = t {
                    let _ = stack.push((child, t));
                }
            };
            match (tl, tr) {
                (Some(a), Some(b)) if b < a => {
                    push(n.left, tl);
                    push(n.right, tr);
                }
                _ => {
                    push(n.right, tr);
                    push(n.left, tl);
                }
            }
        }
        (best, complete)
    }

    /// Crossings of the ray with `t > 0`, and whether one is at `t = 0` (on the surface).
    fn count_crossings(&self, r: &Ray) -> (u32, bool) {
        let (mut count, mut on) = (0u32, false);
        let mut stack = Stack::<u32>::new();
        if r.enters(&self.node(0), 0.0, f32::INFINITY).is_some() {
            let _ = stack.push(0);
        }
        while let Some(i) = stack.pop() {
            let n = self.node(i);
            if n.is_leaf() {
                match self.crossing(r, n.left) {
                    Some(t) if t > 0.0 => count += 1,
                    Some(0.0) => on = true,
                    _ => {}
                }
                continue;
            }
            for child in [n.left, n.right] {
                if r.enters(&self.node(child), 0.0, f32::INFINITY).is_some() {
                    let _ = stack.push(child);
                }
            }
        }
        (count, on)
    }

    /// Whether `p` lies in the closed solid ([`MeshMode::Solid`]; always `false` for a
    /// two-sided shell). One parity ray along the axis towards the nearest side of the
    /// bounding box: O(log n) for a typical mesh.
    #[must_use]
    pub fn contains(&self, p: Vec3) -> bool {
        if self.mode != MeshMode::Solid || !p.is_finite() {
            return false;
        }
        let root = self.node(0);
        if !root.aabb().contains(p) {
            return false;
        }
        // Towards the nearest side of the box: the shortest walk out.
        let below = p - root.min;
        let above = root.max - p;
        let mut best = (f32::INFINITY, 0usize, 1.0f32);
        for k in 0..3 {
            if below[k] < best.0 {
                best = (below[k], k, -1.0);
            }
            if above[k] < best.0 {
                best = (above[k], k, 1.0);
            }
        }
        let mut u = Vec3::ZERO;
        u[best.1] = best.2;
        let (count, on) = self.count_crossings(&Ray::new(p, u));
        on || count % 2 == 1
    }

    /// The point of the surface nearest to `p`, and its triangle.
    fn closest_point(&self, p: Vec3) -> Option<(Vec3, u32)> {
        let mut best: Option<(f32, Vec3, u32)> = None;
        // A hand-kept stack ([`Stack`] says why).
        let mut stack = [(0u32, 0.0f32); STACK];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (i, d2) = stack[sp];
            if best.is_some_and(|b| d2 >= b.0) {
                continue;
            }
            let n = self.node(i);
            if n.is_leaf() {
                let [a, b, c] = self.triangle(n.left);
                let q = closest_on_triangle(p, a, b, c);
                let d = (q - p).length_squared();
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, q, n.left));
                }
                continue;
            }
            let dl = box_distance_sq(&self.node(n.left), p);
            let dr = box_distance_sq(&self.node(n.right), p);
            let (first, second) = if dl <= dr {
                ((n.left, dl), (n.right, dr))
            } else {
                ((n.right, dr), (n.left, dl))
            };
            for e in [second, first] {
                if sp < STACK {
                    stack[sp] = e;
                    sp += 1;
                }
            }
        }
        best.map(|(_, q, t)| (q, t))
    }

    /// The outward normal for an inside point `p`.
    fn inside_normal(&self, p: Vec3, fallback: Vec3) -> Vec3 {
        match self.closest_point(p) {
            Some((q, t)) => (q - p).try_normalize().unwrap_or_else(|| {
                let n = self.face_normal(t);
                if n == Vec3::ZERO {
                    fallback
                } else {
                    n
                }
            }),
            None => fallback,
        }
    }
}

/// Build the subtree over `leaves[lo..hi]` and return its node index. Internal nodes take
/// indices `0..n-1` in pre-order (from `next`); leaf `j` is node `n - 1 + j`.
fn build(
    internal: &mut [BvhNode],
    leaves: &mut [BvhNode],
    lo: usize,
    hi: usize,
    next: &mut usize,
) -> u32 {
    let base = internal.len();
    if hi - lo == 1 {
        return (base + lo) as u32;
    }
    let me = *next;
    *next += 1;
    let (mut cmin, mut cmax) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for l in &leaves[lo..hi] {
        let c = (l.min + l.max) * 0.5;
        cmin = cmin.min(c);
        cmax = cmax.max(c);
    }
    let ext = cmax - cmin;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = lo + (hi - lo) / 2;
    leaves[lo..hi].select_nth_unstable_by(mid - lo, |p, q| {
        let (cp, cq) = (
            (p.min[axis] + p.max[axis]) * 0.5,
            (q.min[axis] + q.max[axis]) * 0.5,
        );
        cp.total_cmp(&cq).then(p.left.cmp(&q.left))
    });
    let l = build(internal, leaves, lo, mid, next);
    let r = build(internal, leaves, mid, hi, next);
    let get = |i: u32, internal: &[BvhNode], leaves: &[BvhNode]| {
        let i = i as usize;
        if i >= base {
            leaves[i - base]
        } else {
            internal[i]
        }
    };
    let (a, b) = (get(l, internal, leaves), get(r, internal, leaves));
    internal[me] = BvhNode {
        min: a.min.min(b.min),
        max: a.max.max(b.max),
        left: l,
        right: r,
    };
    me as u32
}

/// Whether the segment `from → to` (`f64`) crosses triangle `tri` — from one side of its
/// plane to the other side or onto the plane, through the closed triangle — and if so,
/// whether `from` is on the side its winding normal points to. The plane test and the three
/// edge functions (`w · (p × q)` for the vertices relative to `from`, `w = to - from`) are in
/// `f64`: the inputs are `f32`, so their differences and products are exact or nearly so, and
/// the edge function of an edge shared by two triangles is exactly the negation of the
/// other's, so a point on the edge is counted for both rather than for neither.
fn segment_crosses(from: DVec3, to: DVec3, tri: [Vec3; 3]) -> Option<bool> {
    let [a, b, c] = tri.map(|v| v.as_dvec3());
    let n = (b - a).cross(c - a);
    let (s_from, s_to) = (n.dot(from - a), n.dot(to - a));
    let crosses = (s_from > 0.0 && s_to <= 0.0) || (s_from < 0.0 && s_to >= 0.0);
    if !crosses {
        return None;
    }
    let w = to - from;
    let (pa, pb, pc) = (a - from, b - from, c - from);
    let e = [
        w.dot(pb.cross(pc)),
        w.dot(pc.cross(pa)),
        w.dot(pa.cross(pb)),
    ];
    let inside = e.iter().all(|&x| x >= 0.0) || e.iter().all(|&x| x <= 0.0);
    inside.then_some(s_from > 0.0)
}

/// Squared distance from `p` to a node's box.
#[inline]
fn box_distance_sq(n: &BvhNode, p: Vec3) -> f32 {
    let gap = (n.min - p).max(p - n.max).max(Vec3::ZERO);
    gap.length_squared()
}

/// The point of triangle `abc` nearest to `p` (by Voronoi regions of the vertices, edges and
/// face).
fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return a + ab * v;
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return a + ac * w;
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return b + (c - b) * w;
    }
    let denom = va + vb + vc;
    if !(denom != 0.0) || !denom.is_finite() {
        return a; // degenerate triangle (rounding)
    }
    let (v, w) = (vb / denom, vc / denom);
    a + ab * v + ac * w
}

impl Shape for TriMesh<'_> {
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !origin.is_finite() || !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        if self.mode == MeshMode::Solid && self.contains(origin) {
            let n = self.inside_normal(origin, -dir.normalize_or(Vec3::Y));
            return Some(RayHit {
                toi: 0.0,
                normal: n,
            });
        }
        let (u, m) = unit_scale(dir)?;
        let r = Ray::new(origin, u);
        let end = origin + dir * max_toi;
        let mut near_end = Candidates::new();
        let (best, complete) = self.nearest(&r, max_toi * m, end, &mut near_end);
        if let Some((t, tri)) = best {
            let n = self.face_normal(tri);
            let n = if n.dot(u) > 0.0 { -n } else { n };
            if let Some(hit) = checked_hit((t / m).min(max_toi), n, -dir, max_toi) {
                return Some(hit);
            }
        }
        let listed = complete.then_some(near_end.as_slice());
        self.end_hit(origin, dir, max_toi, listed)
    }

    #[inline]
    fn local_aabb(&self) -> Aabb {
        self.node(0).aabb()
    }

    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let mut best = f32::INFINITY;
        // A hand-kept stack ([`Stack`] says why).
        let mut stack = [0u32; STACK];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let n = self.node(stack[sp]);
            let d = n.aabb().distance_to_aabb(region);
            if !(d < best) {
                continue;
            }
            if n.is_leaf() {
                best = d;
                if best == 0.0 {
                    return 0.0;
                }
                continue;
            }
            // The nearer child on top, so that it is visited first.
            let dl = self.node(n.left).aabb().distance_to_aabb(region);
            let dr = self.node(n.right).aabb().distance_to_aabb(region);
            let order = if dr < dl {
                [n.left, n.right]
            } else {
                [n.right, n.left]
            };
            for child in order {
                if sp < STACK {
                    stack[sp] = child;
                    sp += 1;
                }
            }
        }
        if !best.is_finite() {
            return 0.0;
        }
        if self.mode == MeshMode::Solid && self.contains(region.center()) {
            // The region does not touch the surface but lies inside it.
            return 0.0;
        }
        best
    }

    /// The root box first: a region apart from it is apart from every leaf box inside it,
    /// so the bound's descent would end positive (and `contains` would say no), the same
    /// answer for a few operations instead of a walk of the hierarchy.
    #[inline]
    fn may_touch(&self, region: &Aabb) -> bool {
        !(self.node(0).aabb().distance_to_aabb(region) > 0.0)
            && !(self.distance_lower_bound(region) > 0.0)
    }

    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        if self.mode == MeshMode::Solid && self.contains(cone.apex) {
            return Some(0.0);
        }
        // The smallest bound over the leaf boxes (each through its circumscribed ball) the
        // cone meets; a point of the solid in the cone is reached through the surface inside
        // the cone, so this bounds the solid too.
        let bound = |n: &BvhNode| {
            let b = n.aabb();
            let m =
                cone.sphere_distance_bound(b.center(), b.half_extents().length() * (1.0 + 1.0e-6))?;
            Some(m.max(b.distance_to_point(cone.apex)))
        };
        let mut best = f32::INFINITY;
        let mut stack = Stack::<(u32, f32)>::new();
        if let Some(m) = bound(&self.node(0)) {
            let _ = stack.push((0, m));
        }
        while let Some((i, m)) = stack.pop() {
            if !(m < best) {
                continue;
            }
            let n = self.node(i);
            if n.is_leaf() {
                best = m;
                continue;
            }
            let ml = bound(&self.node(n.left));
            let mr = bound(&self.node(n.right));
            let order = match (ml, mr) {
                (Some(a), Some(b)) if b < a => [(n.left, ml), (n.right, mr)],
                _ => [(n.right, mr), (n.left, ml)],
            };
            for (child, m) in order {
                if let Some(m) = m {
                    if m < best {
                        let _ = stack.push((child, m));
                    }
                }
            }
        }
        if best.is_finite() {
            Some(best.max(0.0))
        } else if best.is_nan() {
            Some(0.0)
        } else {
            None
        }
    }
}
