//! Solid terrain from a caller-provided grid of heights.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-aware comparisons: a NaN takes the safe branch

use super::geom::{checked_hit, pad_box, slab_interval, unit_scale};
use super::{finite3, RayHit, Shape};
use crate::aabb::Aabb;
use crate::cone::Cone;
use crate::ShapeError;
use glam::{Vec2, Vec3};

/// Cells a [`HeightField::distance_lower_bound`] query scans at most before it falls back to
/// the bounding box.
const MAX_BOUND_CELLS: usize = 4096;

/// A solid terrain: a borrowed grid of heights, solid below the surface down to a flat
/// bottom, with vertical side walls at the grid's edges. Units are world units, in the
/// shape's frame, `y` up.
///
/// # Layout
/// `heights` holds `nx × nz` samples, row-major with rows along `z`: sample `(ix, iz)` is
/// `heights[iz * nx + ix]`, at the point `origin + (ix * cell.x, heights[..], iz * cell.y)`
/// (the heights are offsets from `origin.y`). The footprint is
/// `[origin.x, origin.x + (nx - 1) cell.x] × [origin.z, origin.z + (nz - 1) cell.y]`.
///
/// # Surface
/// Two triangles per cell, split along the diagonal from `(ix, iz + 1)` to `(ix + 1, iz)`
/// (the split parry's height fields use): within a cell with fractional coordinates
/// `fx, fz ∈ [0, 1]`, the surface is the plane through samples `(0,0), (1,0), (0,1)` where
/// `fx + fz <= 1`, and through `(1,1), (1,0), (0,1)` elsewhere. The solid is everything of
/// the footprint between the bottom `y = origin.y + min(heights) - depth` and that surface.
///
/// # Ray cast
/// The ray is clipped to the bounding box, then walks the cells it crosses in order (a 2-D
/// DDA over `x, z`); in each cell the two triangle pieces of the ray are tested exactly
/// against the planes. An entry through a side wall or the bottom is reported with that
/// face's normal; from inside, `toi = 0` with the normal of the nearest of: the surface plane
/// above the point, the side walls, the bottom. Cost: O(cells crossed), at most `nx + nz`.
/// No allocation.
///
/// ```
/// use pentagrid::shape::{HeightField, Shape};
/// use glam::{Vec2, Vec3};
/// // 3 × 2 samples, 1 m cells: a ramp rising along x.
/// let heights = [0.0, 1.0, 2.0, 0.0, 1.0, 2.0];
/// let hf = HeightField::new(&heights, 3, 2, Vec3::ZERO, Vec2::ONE, 1.0)?;
/// let hit = hf.cast_local_ray(Vec3::new(1.5, 5.0, 0.5), Vec3::NEG_Y, 10.0).unwrap();
/// assert!((hit.toi - 3.5).abs() < 1e-6);
/// let n = Vec3::new(-1.0, 1.0, 0.0).normalize();
/// assert!((hit.normal - n).length() < 1e-6);
/// assert_eq!(hf.height_at(0.5, 0.5), Some(0.5));
/// assert!(HeightField::new(&heights, 3, 3, Vec3::ZERO, Vec2::ONE, 1.0).is_err());
/// # Ok::<(), pentagrid::ShapeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightField<'a> {
    heights: &'a [f32],
    nx: usize,
    nz: usize,
    origin: Vec3,
    cell: Vec2,
    /// Footprint size along x and z.
    size: Vec2,
    /// Bottom, relative to `origin.y`.
    floor: f32,
    /// Highest sample, relative to `origin.y`.
    top: f32,
}

impl<'a> HeightField<'a> {
    /// A height field of `nx × nz` samples (both at least 2; `heights.len() == nx * nz`,
    /// else [`ShapeError::SizeMismatch`]), with the first sample at `origin`, cells of
    /// `cell_size` (x, z; finite, strictly positive) and a solid `depth` (finite, strictly
    /// positive) below the lowest sample. Heights must be finite. O(samples) to validate.
    pub fn new(
        heights: &'a [f32],
        nx: usize,
        nz: usize,
        origin: Vec3,
        cell_size: Vec2,
        depth: f32,
    ) -> Result<HeightField<'a>, ShapeError> {
        if nx < 2 || nz < 2 || nx.checked_mul(nz) != Some(heights.len()) {
            return Err(ShapeError::SizeMismatch);
        }
        let origin = finite3(origin)?;
        if !cell_size.is_finite() || !depth.is_finite() {
            return Err(ShapeError::NonFinite);
        }
        if !(cell_size.x > 0.0 && cell_size.y > 0.0 && depth > 0.0) {
            return Err(ShapeError::NonPositiveSize);
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &h in heights {
            if !h.is_finite() {
                return Err(ShapeError::NonFinite);
            }
            lo = lo.min(h);
            hi = hi.max(h);
        }
        let size = Vec2::new((nx - 1) as f32 * cell_size.x, (nz - 1) as f32 * cell_size.y);
        let floor = lo - depth;
        if !size.is_finite() || !floor.is_finite() || !(floor < lo) {
            return Err(ShapeError::NonFinite);
        }
        let hf = HeightField {
            heights,
            nx,
            nz,
            origin,
            cell: cell_size,
            size,
            floor,
            top: hi,
        };
        if !hf.local_aabb().is_finite() {
            return Err(ShapeError::NonFinite);
        }
        Ok(hf)
    }

    /// Samples along x and z.
    #[inline]
    #[must_use]
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.nz)
    }

    /// The borrowed heights.
    #[inline]
    #[must_use]
    pub fn heights(&self) -> &'a [f32] {
        self.heights
    }

    /// The position of sample (0, 0) (with height 0).
    #[inline]
    #[must_use]
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Cell size along x and z.
    #[inline]
    #[must_use]
    pub fn cell_size(&self) -> Vec2 {
        self.cell
    }

    /// The bottom of the solid (`y`, in the shape's frame).
    #[inline]
    #[must_use]
    pub fn bottom(&self) -> f32 {
        self.origin.y + self.floor
    }

    #[inline]
    fn h(&self, ix: usize, iz: usize) -> f32 {
        self.heights.get(iz * self.nx + ix).copied().unwrap_or(0.0)
    }

    /// Cell index (clamped into the grid) of a local coordinate.
    #[inline]
    fn cell_of(&self, v: f32, cell: f32, n: usize) -> usize {
        let c = libm::floorf(v / cell);
        if c >= (n - 2) as f32 {
            n - 2
        } else if c >= 0.0 {
            c as usize
        } else {
            0
        }
    }

    /// The surface plane over cell `(ix, iz)` at local `(x, z)`: height (relative to
    /// `origin.y`) and slopes `(dh/dx, dh/dz)`.
    #[inline]
    fn plane_at(&self, ix: usize, iz: usize, x: f32, z: f32) -> (f32, f32, f32) {
        let fx = (x - ix as f32 * self.cell.x) / self.cell.x;
        let fz = (z - iz as f32 * self.cell.y) / self.cell.y;
        self.piece(ix, iz, fx + fz <= 1.0, fx, fz)
    }

    /// Height and slopes of one triangle of a cell (`lower`: the one with corner `(0,0)`).
    #[inline]
    fn piece(&self, ix: usize, iz: usize, lower: bool, fx: f32, fz: f32) -> (f32, f32, f32) {
        let h10 = self.h(ix + 1, iz);
        let h01 = self.h(ix, iz + 1);
        if lower {
            let h00 = self.h(ix, iz);
            let (sx, sz) = (h10 - h00, h01 - h00);
            (h00 + sx * fx + sz * fz, sx / self.cell.x, sz / self.cell.y)
        } else {
            let h11 = self.h(ix + 1, iz + 1);
            let (sx, sz) = (h11 - h01, h11 - h10);
            (
                h11 - sx * (1.0 - fx) - sz * (1.0 - fz),
                sx / self.cell.x,
                sz / self.cell.y,
            )
        }
    }

    /// Surface height at world `(x, z)` (in the shape's frame), `None` outside the footprint.
    #[must_use]
    pub fn height_at(&self, x: f32, z: f32) -> Option<f32> {
        let (lx, lz) = (x - self.origin.x, z - self.origin.z);
        if !(lx >= 0.0 && lx <= self.size.x && lz >= 0.0 && lz <= self.size.y) {
            return None;
        }
        let ix = self.cell_of(lx, self.cell.x, self.nx);
        let iz = self.cell_of(lz, self.cell.y, self.nz);
        Some(self.origin.y + self.plane_at(ix, iz, lx, lz).0)
    }

    /// Whether `p` lies in the closed solid.
    #[must_use]
    pub fn contains(&self, p: Vec3) -> bool {
        let l = p - self.origin;
        self.contains_local(l)
    }

    #[inline]
    fn contains_local(&self, l: Vec3) -> bool {
        if !(l.x >= 0.0 && l.x <= self.size.x && l.z >= 0.0 && l.z <= self.size.y) {
            return false;
        }
        if !(l.y >= self.floor && l.y <= self.top) {
            return false;
        }
        let ix = self.cell_of(l.x, self.cell.x, self.nx);
        let iz = self.cell_of(l.z, self.cell.y, self.nz);
        l.y <= self.plane_at(ix, iz, l.x, l.z).0
    }

    /// Outward normal of the boundary nearest to the inside point `l` (local).
    fn nearest_normal(&self, l: Vec3) -> Vec3 {
        let ix = self.cell_of(l.x, self.cell.x, self.nx);
        let iz = self.cell_of(l.z, self.cell.y, self.nz);
        let (h, sx, sz) = self.plane_at(ix, iz, l.x, l.z);
        let up = Vec3::new(-sx, 1.0, -sz);
        let mut best = (h - l.y) / up.length();
        let mut n = up.normalize_or(Vec3::Y);
        for (d, m) in [
            (l.y - self.floor, Vec3::NEG_Y),
            (l.x, Vec3::NEG_X),
            (self.size.x - l.x, Vec3::X),
            (l.z, Vec3::NEG_Z),
            (self.size.y - l.z, Vec3::Z),
        ] {
            if d < best {
                best = d;
                n = m;
            }
        }
        n
    }

    /// The local bounding box `[0, size.x] × [floor, top] × [0, size.y]`.
    #[inline]
    fn local_box(&self) -> (Vec3, Vec3) {
        (
            Vec3::new(0.0, self.floor, 0.0),
            Vec3::new(self.size.x, self.top, self.size.y),
        )
    }

    /// First entry of `o + t u` (local origin, `u` with largest component ±1) for an origin
    /// outside the solid, `t ∈ [0, t_end]` in units of `u`.
    fn walk(&self, o: Vec3, u: Vec3, t_end: f32) -> Option<(f32, Vec3)> {
        let (bmin, bmax) = self.local_box();
        let (mut lo, mut hi) = (0.0_f32, t_end);
        let mut axis = usize::MAX;
        for i in 0..3 {
            let (t0, t1) = slab_interval(o[i], u[i], bmin[i], bmax[i])?;
            if t0 > lo {
                lo = t0;
                axis = i;
            }
            hi = hi.min(t1);
        }
        if !(lo <= hi) {
            return None;
        }
        let p = o + u * lo;
        let mut ix = self.cell_of(p.x, self.cell.x, self.nx);
        let mut iz = self.cell_of(p.z, self.cell.y, self.nz);
        if axis != usize::MAX && axis != 1 {
            // Entering through a side wall: a hit if the wall is solid there.
            let (h, _, _) = self.plane_at(
                ix,
                iz,
                p.x.clamp(0.0, self.size.x),
                p.z.clamp(0.0, self.size.y),
            );
            if p.y <= h {
                let mut n = Vec3::ZERO;
                n[axis] = if u[axis] > 0.0 { -1.0 } else { 1.0 };
                return Some((lo, n));
            }
        } else if axis == 1 && u.y > 0.0 {
            // Entering through the bottom (always solid).
            return Some((lo, Vec3::NEG_Y));
        }
        let mut t = lo;
        let steps = self.nx + self.nz + 2;
        for _ in 0..steps {
            // The ray's times at the cell's next x and z boundaries.
            let next_x = if u.x > 0.0 {
                ((ix + 1) as f32 * self.cell.x - o.x) / u.x
            } else if u.x < 0.0 {
                (ix as f32 * self.cell.x - o.x) / u.x
            } else {
                f32::INFINITY
            };
            let next_z = if u.z > 0.0 {
                ((iz + 1) as f32 * self.cell.y - o.z) / u.z
            } else if u.z < 0.0 {
                (iz as f32 * self.cell.y - o.z) / u.z
            } else {
                f32::INFINITY
            };
            let t_next = next_x.min(next_z).min(hi).max(t);
            if let Some(h) = self.cell_hit(ix, iz, o, u, t, t_next) {
                return Some(h);
            }
            if t_next >= hi {
                return None;
            }
            if next_x <= t_next {
                if u.x > 0.0 {
                    ix += 1;
                } else if ix > 0 {
                    ix -= 1;
                } else {
                    return None;
                }
            }
            if next_z <= t_next {
                if u.z > 0.0 {
                    iz += 1;
                } else if iz > 0 {
                    iz -= 1;
                } else {
                    return None;
                }
            }
            if ix + 1 >= self.nx || iz + 1 >= self.nz {
                return None;
            }
            t = t_next;
        }
        None
    }

    /// First entry of the ray into the solid through the surface of cell `(ix, iz)` for
    /// `t ∈ [t0, t1]` (the ray is above the surface at `t0`).
    fn cell_hit(
        &self,
        ix: usize,
        iz: usize,
        o: Vec3,
        u: Vec3,
        t0: f32,
        t1: f32,
    ) -> Option<(f32, Vec3)> {
        let (cx, cz) = (ix as f32 * self.cell.x, iz as f32 * self.cell.y);
        // Fractional cell coordinates and the diagonal function s = fx + fz - 1 at both ends.
        let frac = |t: f32| {
            let p = o + u * t;
            ((p.x - cx) / self.cell.x, (p.z - cz) / self.cell.y, p.y)
        };
        let (fx0, fz0, y0) = frac(t0);
        let (fx1, fz1, y1) = frac(t1);
        let (s0, s1) = (fx0 + fz0 - 1.0, fx1 + fz1 - 1.0);
        // Split at the diagonal when the ray crosses it inside the cell.
        let mut cuts = [(t0, fx0, fz0, y0), (t1, fx1, fz1, y1), (t1, fx1, fz1, y1)];
        let mut pieces = 1;
        if (s0 < 0.0 && s1 > 0.0) || (s0 > 0.0 && s1 < 0.0) {
            let tm = t0 + (t1 - t0) * (s0 / (s0 - s1));
            let tm = tm.clamp(t0, t1);
            let (fxm, fzm, ym) = frac(tm);
            cuts[1] = (tm, fxm, fzm, ym);
            pieces = 2;
        }
        for k in 0..pieces {
            let (ta, fxa, fza, ya) = cuts[k];
            let (tb, fxb, fzb, yb) = cuts[k + 1];
            let lower = if k == 0 {
                s0 < 0.0 || (s0 == 0.0 && s1 < 0.0)
            } else {
                s1 < 0.0
            };
            let (ha, sx, sz) = self.piece(ix, iz, lower, fxa, fza);
            let (hb, _, _) = self.piece(ix, iz, lower, fxb, fzb);
            let (ga, gb) = (ya - ha, yb - hb);
            let t = if ga <= 0.0 {
                ta
            } else if gb <= 0.0 {
                (ta + (tb - ta) * (ga / (ga - gb))).clamp(ta, tb)
            } else {
                continue;
            };
            return Some((t, Vec3::new(-sx, 1.0, -sz).normalize_or(Vec3::Y)));
        }
        None
    }

    /// Highest sample of the cells `[x0, x1] × [z0, z1]` (inclusive cell indices).
    fn cells_top(&self, x0: usize, x1: usize, z0: usize, z1: usize) -> f32 {
        let mut m = f32::NEG_INFINITY;
        for iz in z0..=z1 + 1 {
            for ix in x0..=x1 + 1 {
                m = m.max(self.h(ix, iz));
            }
        }
        m
    }
}

impl Shape for HeightField<'_> {
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        if !(max_toi >= 0.0) {
            return None; // a NaN or negative limit: no hit (the ray semantics)
        }
        let o = origin - self.origin;
        if self.contains_local(o) {
            return Some(RayHit {
                toi: 0.0,
                normal: self.nearest_normal(o),
            });
        }
        let found = unit_scale(dir).and_then(|(u, m)| {
            let (t, n) = self.walk(o, u, max_toi * m)?;
            checked_hit((t / m).min(max_toi), n, -dir, max_toi)
        });
        if found.is_some() || !max_toi.is_finite() || !(max_toi >= 0.0) {
            return found;
        }
        // A segment whose end point (as a particle computes it) is inside must hit.
        let end = origin + dir * max_toi;
        if self.contains(end) {
            return checked_hit(
                max_toi,
                self.nearest_normal(end - self.origin),
                -dir,
                max_toi,
            );
        }
        None
    }

    fn local_aabb(&self) -> Aabb {
        let (lo, hi) = self.local_box();
        pad_box(lo + self.origin, hi + self.origin)
    }

    /// The distance to the boxes `cell × [bottom, highest corner]` of the cells near the
    /// region (within 4 cells of it horizontally); beyond them, at least that horizontal gap.
    /// Falls back to the bounding box when the window holds more than 4096 cells.
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        let bb = self.local_aabb();
        let d_box = bb.distance_to_aabb(region);
        if !(d_box == 0.0) || !region.is_finite() {
            return if d_box.is_finite() { d_box } else { 0.0 };
        }
        let pad = 4.0 * self.cell.x.max(self.cell.y);
        let lo = region.min - self.origin - Vec3::splat(pad);
        let hi = region.max - self.origin + Vec3::splat(pad);
        let x0 = self.cell_of(lo.x, self.cell.x, self.nx);
        let x1 = self.cell_of(hi.x, self.cell.x, self.nx);
        let z0 = self.cell_of(lo.z, self.cell.y, self.nz);
        let z1 = self.cell_of(hi.z, self.cell.y, self.nz);
        if (x1 - x0 + 1).saturating_mul(z1 - z0 + 1) > MAX_BOUND_CELLS {
            return 0.0;
        }
        // Whether the window covers the whole footprint (no cell beyond the gap `pad`).
        let whole = lo.x <= 0.0 && lo.z <= 0.0 && hi.x >= self.size.x && hi.z >= self.size.y;
        let mut best = if whole { f32::INFINITY } else { pad };
        for iz in z0..=z1 {
            for ix in x0..=x1 {
                let top = self.cells_top(ix, ix, iz, iz);
                let cmin = Vec3::new(ix as f32 * self.cell.x, self.floor, iz as f32 * self.cell.y);
                let cmax = Vec3::new(
                    (ix + 1) as f32 * self.cell.x,
                    top,
                    (iz + 1) as f32 * self.cell.y,
                );
                let cb = pad_box(cmin + self.origin, cmax + self.origin);
                best = best.min(cb.distance_to_aabb(region));
                if best == 0.0 {
                    return 0.0;
                }
            }
        }
        if best.is_finite() {
            best * (1.0 - 1.0e-6)
        } else {
            0.0
        }
    }

    /// Both the bound of the bounding box's circumscribed ball and the distance from the apex
    /// to the slab below the highest sample along the cone's steepest descent: the solid lies
    /// in both, so a cone that misses either misses the solid, and the larger bound holds.
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        let b = self.local_aabb();
        let ball = cone
            .sphere_distance_bound(b.center(), b.half_extents().length())
            .map(|m| m.max(b.distance_to_point(cone.apex)))?;
        let s = cone.apex.y - b.max.y;
        if !(s > 0.0) {
            return Some(ball);
        }
        // The cone direction closest to straight down makes this angle with -y.
        let gamma = cone.axis.angle_between(Vec3::NEG_Y);
        let closest = (gamma - cone.half_angle - crate::cone::ANGLE_SLACK).max(0.0);
        if !(closest < core::f32::consts::FRAC_PI_2) {
            return None; // every direction rises (or NaN): the slab is out of reach
        }
        let (_, cos) = crate::Conversion::Precise.sin_cos(closest);
        if !(cos > 0.0) {
            return None;
        }
        Some(ball.max(s / cos * (1.0 - 1.0e-6)))
    }
}
