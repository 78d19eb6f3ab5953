//! The first pass and the hand-off of the particles it lists. The first pass runs over
//! chunks of [`CHUNK`] particles, each getting its forces, its position cell and one read of
//! the position table (or its free ball, [`crate::clearance`]): it moves every particle far
//! from all objects and lists the others ([`Pipeline::soa_first_pass`] is the same pass for
//! separate arrays). A listed particle gets the nearest-object shortcut (the plane table or
//! one exact test of that object), else its 5-D cell. O(1) per particle, no table written.

use super::{bound_sq, Class, Frame, OnMiss, Pipeline, CHUNK};
use crate::clearance::FreeBall;
use crate::events::EventSink;
use crate::forces::Forces;
use crate::kinematic::KinematicSet;
use crate::particles::Particles;
use crate::scene::Scene;
use crate::stats::StepStats;
use crate::storage::PositionEntry;
use glam::Vec3;

/// Where [`Pipeline::near_shortcut`] leaves a particle the first pass listed.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Near {
    /// Resolved with no hit: it moves to this point (counted).
    Moved(Vec3),
    /// Outside the grid: every object.
    Outside,
    /// Its position cell and the cell's entry: the 5-D cells next.
    Cell(u32, PositionEntry),
    /// Only its cell's nearest object, `k`, is within reach, and its exact test gave this
    /// hit, which the step resolves: the exact path next, from that hit.
    Hit(u16, crate::shape::RayHit),
}

impl<
        'a,
        S: Scene,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K: KinematicSet,
    > Pipeline<'a, S, NX, NY, NZ, NU, NV, K>
{
    /// One chunk (at most [`CHUNK`] particles) of [`Pipeline::step_slice`]; `missing`
    /// gets indices within the chunk.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_chunk<G: Forces, E: EventSink>(
        &self,
        frame: &Frame,
        chunk: &mut Particles<'_>,
        forces: &G,
        near: &mut [(u32, Vec3); CHUNK],
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        if self.direct {
            crate::direct::run(
                &self.scene,
                chunk,
                frame.dt,
                forces,
                |p, d| self.movers_reach(p, d),
                stats,
                |parts, i, stats| self.exhaustive(frame, parts, i, stats, events),
            );
            return;
        }
        let end = chunk.len().min(CHUNK);
        let mut count = 0usize;
        let base = chunk.base();
        let (balls, positions, velocities) = chunk.with_balls();
        if let Some(balls) = balls.filter(|b| self.movers.is_empty() && b.len() >= end) {
            // The same pass, a particle inside its free ball moved without the table; a
            // particle the table clears gets a new ball (crate::clearance).
            let grid = self.grid.cell_mapper();
            let table: &[PositionEntry] = self.positions;
            let dt = frame.dt;
            let mut carried = 0u64;
            for (j, ((pos, vel), ball)) in positions[..end]
                .iter_mut()
                .zip(&mut velocities[..end])
                .zip(&mut balls[..end])
                .enumerate()
            {
                let p = *pos;
                let v = forces.velocity(base + j, p, *vel, dt);
                if !G::NONE {
                    *vel = v;
                }
                let d = v * dt;
                let e = p + d;
                let far = if ball.holds(p, e) {
                    carried += 1;
                    true
                } else {
                    let (inside, pc) = grid.cell(p);
                    let near_sq = table.get(pc as usize).map_or(-1.0, |c| c.near_sq);
                    let far = inside & (d.length_squared() < near_sq);
                    if far {
                        *ball = FreeBall::new(p, near_sq);
                    }
                    far
                };
                *pos = e;
                // Nearly every particle is far here: a branch that is almost never taken
                // costs less than the branch-free record of every particle.
                if !far {
                    near[count & (CHUNK - 1)] = (j as u32, p);
                    count += 1;
                }
            }
            stats.carried += carried;
        } else if VECTOR_TARGET
            && self.movers.is_empty()
            && crate::grid::CellMapper::<NX, NY, NZ>::FLOAT_INDEX
        {
            // Three loops over the chunk that compile to vector instructions, as for separate
            // arrays; a listed particle stays at its start.
            let mut far = [0u8; CHUNK];
            self.aos_first_pass(
                frame,
                &mut positions[..end],
                &mut velocities[..end],
                base,
                forces,
                &mut far,
            );
            let moved = for_each_listed(&far[..end], |j| {
                self.listed(frame, chunk, j, stats, missing, events);
            });
            stats.particles += moved;
            stats.far += moved;
            return;
        } else if self.movers.is_empty() {
            // Local copies: the stores into the particles could otherwise alias them.
            let grid = self.grid.cell_mapper();
            let table: &[PositionEntry] = self.positions;
            let dt = frame.dt;
            for (j, (pos, vel)) in positions[..end]
                .iter_mut()
                .zip(&mut velocities[..end])
                .enumerate()
            {
                let p = *pos;
                let v = forces.velocity(base + j, p, *vel, dt);
                if !G::NONE {
                    *vel = v;
                }
                let d = v * dt;
                let l2 = d.length_squared();
                let (inside, pc) = grid.cell(p);
                let near_sq = table.get(pc as usize).map_or(-1.0, |c| c.near_sq);
                let far = inside & (l2 < near_sq);
                // Move every particle; the listed ones keep their start in `near` (a
                // branch-free compaction, every particle writing the next slot: an array and
                // a count, not a push that tests for room).
                *pos = p + d;
                near[count & (CHUNK - 1)] = (j as u32, p);
                count += usize::from(!far);
            }
        } else {
            for (j, (pos, vel)) in positions[..end]
                .iter_mut()
                .zip(&mut velocities[..end])
                .enumerate()
            {
                let p = *pos;
                let v = forces.velocity(base + j, p, *vel, frame.dt);
                if !G::NONE {
                    *vel = v;
                }
                let d = v * frame.dt;
                let l2 = d.length_squared();
                let (inside, pc) = self.grid.position_cell_unchecked(p);
                let near_sq = self.positions.get(pc as usize).map_or(-1.0, |c| c.near_sq);
                let kin_sq = self.kin.get(pc as usize).copied().unwrap_or(-1.0);
                let far = inside & (l2 < near_sq) & (l2 < kin_sq);
                *pos = p + d;
                near[count & (CHUNK - 1)] = (j as u32, p);
                count += usize::from(!far);
            }
        }
        let m = end as u64;
        let listed = count.min(CHUNK);
        stats.particles += m - listed as u64;
        stats.far += m - listed as u64;
        for &(j, p) in &near[..listed] {
            let i = j as usize;
            chunk.position[i] = p;
            self.listed(frame, chunk, i, stats, missing, events);
        }
    }

    /// Whether [`Pipeline::soa_first_pass`] serves this pipeline: the grid strategy, no
    /// kinematic objects, and a grid whose cell index is exact in `f32`.
    pub(crate) fn soa_first_pass_applies(&self) -> bool {
        !self.direct
            && self.movers.is_empty()
            && crate::grid::CellMapper::<NX, NY, NZ>::FLOAT_INDEX
            && !self.positions.is_empty()
    }

    /// The first pass of [`Pipeline::step_soa_with`] over particles `start..end` (at most
    /// [`CHUNK`]), when [`Pipeline::soa_first_pass_applies`]: the forces, then every
    /// particle far from all objects moved, `far[j]` set to 1 for particle `start + j` (0
    /// for the others); the others
    /// keep their start (their velocity has the forces). The same operations as
    /// [`Pipeline::run_chunk`]'s first pass, in three loops over the chunk that compile to
    /// vector instructions ([`crate::soa`]).
    #[inline(always)]
    pub(crate) fn soa_first_pass<G: Forces>(
        &self,
        frame: &Frame,
        parts: &mut crate::soa::SoaParticles<'_>,
        start: usize,
        end: usize,
        forces: &G,
        far: &mut [u8; CHUNK],
    ) {
        let m = end.saturating_sub(start).min(CHUNK);
        let (Some(x), Some(y), Some(z), Some(vx), Some(vy), Some(vz)) = (
            parts.x.get_mut(start..start + m),
            parts.y.get_mut(start..start + m),
            parts.z.get_mut(start..start + m),
            parts.vx.get_mut(start..start + m),
            parts.vy.get_mut(start..start + m),
            parts.vz.get_mut(start..start + m),
        ) else {
            return;
        };
        let grid = self.grid.cell_mapper();
        let dt = frame.dt;
        let mut l2 = [0.0f32; CHUNK];
        let mut cell = [0u32; CHUNK];
        let mut inside = [false; CHUNK];
        // 1. Forces, |d|², the cell.
        for j in 0..m {
            let p = Vec3::new(x[j], y[j], z[j]);
            let v = forces.velocity(start + j, p, Vec3::new(vx[j], vy[j], vz[j]), dt);
            if !G::NONE {
                (vx[j], vy[j], vz[j]) = (v.x, v.y, v.z);
            }
            let d = v * dt;
            l2[j] = d.length_squared();
            (inside[j], cell[j]) = grid.cell_f32(p);
        }
        // 2. The table (a gather).
        let table: &[PositionEntry] = self.positions;
        let mut near = [0.0f32; CHUNK];
        for j in 0..m {
            near[j] = table.get(cell[j] as usize).map_or(-1.0, |e| e.near_sq);
        }
        // 3. The far test and the move, blended on the bits (no branch, so that it
        // vectorises; the values are exactly `p + d` or `p`).
        for j in 0..m {
            let f = inside[j] & (l2[j] < near[j]);
            let keep = u32::from(f).wrapping_sub(1); // all ones where not far
            x[j] = blend(x[j] + vx[j] * dt, x[j], keep);
            y[j] = blend(y[j] + vy[j] * dt, y[j], keep);
            z[j] = blend(z[j] + vz[j] * dt, z[j], keep);
            far[j] = u8::from(f);
        }
    }

    /// [`Pipeline::soa_first_pass`] for `Vec3` arrays (`positions` and `velocities`, of equal
    /// length, at most [`CHUNK`]; particle `j` is particle `base + j` for the forces), when
    /// the grid's cell index is exact in `f32`: the same operations as
    /// [`Pipeline::run_chunk`]'s scalar pass, `far[j]` set to 1 for a particle moved, 0 for
    /// a particle left at its start (its velocity has the forces).
    #[inline(always)]
    pub(super) fn aos_first_pass<G: Forces>(
        &self,
        frame: &Frame,
        positions: &mut [Vec3],
        velocities: &mut [Vec3],
        base: usize,
        forces: &G,
        far: &mut [u8; CHUNK],
    ) {
        let m = positions.len().min(velocities.len()).min(CHUNK);
        let grid = self.grid.cell_mapper();
        let table: &[PositionEntry] = self.positions;
        let dt = frame.dt;
        // The lanes, once per chunk: every block writes lanes `..k` before it reads them.
        let mut lanes = Lanes::new();
        for ((ps, vs), (flags, b)) in positions[..m]
            .chunks_mut(LANES)
            .zip(velocities[..m].chunks_mut(LANES))
            .zip(far.chunks_mut(LANES).zip((base..).step_by(LANES)))
        {
            let k = ps.len().min(vs.len()).min(flags.len()).min(LANES);
            // A full block with its length known when the code compiles (the loops then
            // have no bounds checks and a fixed trip count), else the tail.
            if k == LANES {
                lanes.block(grid, table, dt, forces, ps, vs, flags, b, LANES);
            } else {
                lanes.block(grid, table, dt, forces, ps, vs, flags, b, k);
            }
        }
    }

    /// The second pass for particle `i` of `chunk`, which the first pass listed (it is back at
    /// its start): [`Pipeline::near_shortcut`], else its 5-D cell ([`Pipeline::listed_rest`]).
    #[inline(always)]
    pub(crate) fn listed<E: EventSink>(
        &self,
        frame: &Frame,
        chunk: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        let (Some(&p), Some(&v)) = (chunk.position.get(i), chunk.velocity.get(i)) else {
            return;
        };
        let probe = crate::scene::Probe {
            radius: chunk.radius_of(i),
            mask: chunk.mask(),
        };
        match self.near_shortcut(frame, p, v, probe, stats) {
            Near::Moved(e) => {
                chunk.position[i] = e;
                if self.movers.is_empty() {
                    if let Some(ball) = chunk.ball_mut(i) {
                        *ball = self.near_ball(p);
                    }
                }
            }
            rest => self.listed_rest(frame, rest, chunk, i, stats, missing, events),
        }
    }

    /// A free ball around `p` (a point of the grid whose cell's nearest object alone is
    /// within reach, [`crate::clearance`]): its radius is the point's own distance bound to
    /// that object, grown by the largest particle radius, and at most the cell's bound to
    /// every other object (so no object reaches into it). A particle beside an object but
    /// moving along or away from it then skips the second pass until it leaves the ball.
    /// One [`Scene::distance_lower_bound`] of a point.
    #[inline]
    fn near_ball(&self, p: Vec3) -> FreeBall {
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        let Some(cell) = self.positions.get(pc as usize).filter(|_| inside) else {
            return FreeBall::UNKNOWN;
        };
        let d = self
            .scene
            .distance_lower_bound(usize::from(cell.nearest), &crate::Aabb::new(p, p));
        let d = if d.is_nan() { 0.0 } else { d.max(0.0) };
        let r = self.settings.max_radius;
        let grown = if r > 0.0 { (d - r).max(0.0) } else { d };
        FreeBall::new(p, bound_sq(grown).min(cell.second_sq))
    }

    /// The cheap part of the second pass for a listed particle at `p` with velocity `v`: if
    /// only its cell's nearest object is within reach, the plane table or one exact test of
    /// that object may resolve it with no hit ([`Near::Moved`], counted); else where it goes
    /// next.
    #[inline(always)]
    pub(crate) fn near_shortcut(
        &self,
        frame: &Frame,
        p: Vec3,
        v: Vec3,
        probe: crate::scene::Probe,
        stats: &mut StepStats,
    ) -> Near {
        // The cell again: cheaper here, for the listed particles, than carried for all.
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        if !inside {
            return Near::Outside;
        }
        let cell = self
            .positions
            .get(pc as usize)
            .copied()
            .unwrap_or(PositionEntry::EMPTY);
        let d = v * frame.dt;
        let l2 = d.length_squared();
        if self.settings.nearest_shortcut && l2 < cell.second_sq && l2 < self.kin_sq(pc) {
            // Only the nearest object is within reach (and `d` is finite). The no-hit case
            // is resolved here: the same `p + d` as `resolve`.
            if self.in_front(pc, p, d, l2) {
                stats.particles += 1;
                stats.nearest_only += 1;
                stats.plane_culled += 1;
                return Near::Moved(p + d);
            }
            let hit = self.scene.cast(usize::from(cell.nearest), p, d, 1.0, probe);
            match hit.filter(|h| crate::scene::resolves(h, d)) {
                None => {
                    stats.particles += 1;
                    stats.nearest_only += 1;
                    stats.object_tests += 1;
                    return Near::Moved(p + d);
                }
                // Counted with the exact path, as [`Pipeline::classify_near`] would.
                Some(h) => return Near::Hit(cell.nearest, h),
            }
        }
        Near::Cell(pc, cell)
    }

    /// The rest of the second pass for particle `i` of `chunk` after
    /// [`Pipeline::near_shortcut`] said `near` (not [`Near::Moved`]): its 5-D cell (from its
    /// carried angles if the view has them, [`Pipeline::carried_cell`], else from its
    /// velocity), then the exact test; a particle whose cell has no entry goes to `missing`,
    /// untouched. Also the separate arrays' second pass ([`crate::soa`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn listed_rest<E: EventSink>(
        &self,
        frame: &Frame,
        near: Near,
        chunk: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        missing: &mut dyn FnMut(usize, u32),
        events: &mut E,
    ) {
        let angles = chunk.angle(i);
        let (Some(pos), Some(vel)) = (chunk.position.get_mut(i), chunk.velocity.get_mut(i)) else {
            return;
        };
        let class = match near {
            Near::Moved(e) => {
                *pos = e;
                return;
            }
            Near::Hit(k, hit) => {
                // As `classify_near` counts a particle of the shortcut (its velocity is
                // finite: `|v dt|²` is below a finite bound), then its exact path from the
                // hit found.
                stats.particles += 1;
                stats.nearest_only += 1;
                if let Some(body) = chunk.body(i) {
                    self.finish_hit(frame, usize::from(k), hit, body, stats, events);
                }
                return;
            }
            Near::Outside => self.classify_outside(pos, vel, stats),
            Near::Cell(pc, cell) => {
                self.classify_near(frame, pc, cell, pos, vel, angles, OnMiss::Defer, stats)
            }
        };
        match class {
            Class::Done => {}
            Class::Exact(work) => {
                self.finish_with(frame, work, chunk, i, stats, events);
            }
            Class::Missing(key) => missing(i, key),
        }
    }
}

/// Calls `listed(j)` for every `j` with `far[j] == 0`, in order, reading the flags eight at
/// a time; returns how many flags are set (1).
#[inline(always)]
pub(crate) fn for_each_listed(far: &[u8], mut listed: impl FnMut(usize)) -> u64 {
    let mut moved = 0u64;
    for (w, word) in far.chunks(8).enumerate() {
        let mut bytes = [1u8; 8];
        bytes[..word.len()].copy_from_slice(word);
        let flags = u64::from_le_bytes(bytes);
        moved += u64::from(flags.count_ones()) - (8 - word.len() as u64);
        let mut near = !flags & 0x0101_0101_0101_0101;
        while near != 0 {
            listed(8 * w + (near.trailing_zeros() / 8) as usize);
            near &= near - 1;
        }
    }
    moved
}

/// Whether the target has vector registers for [`Pipeline::aos_first_pass`]'s lanes. Without
/// them (a Cortex-M4F) the copies into lanes and back are pure cost: the canary's steady
/// frame took 34,344 ticks with the blocks against 13,123 with the scalar loop.
const VECTOR_TARGET: bool = cfg!(any(
    target_arch = "x86_64",
    target_arch = "aarch64",
    all(target_arch = "x86", target_feature = "sse2"),
    all(target_arch = "arm", target_feature = "neon"),
    all(target_arch = "wasm32", target_feature = "simd128"),
));

/// Lanes of [`Pipeline::aos_first_pass`]'s blocks: arrays this short stay in registers
/// and the stack's first cache lines.
const LANES: usize = 32;

/// `e` where `keep` is 0, `p` where it is all ones: a select on the bits, which compiles to
/// vector instructions (no branch); the value is exactly one of the two.
#[inline(always)]
fn blend(e: f32, p: f32, keep: u32) -> f32 {
    f32::from_bits((e.to_bits() & !keep) | (p.to_bits() & keep))
}

/// [`Pipeline::aos_first_pass`]'s lanes: the particles of a block as six arrays, and what
/// the pass computes per lane.
struct Lanes {
    x: [f32; LANES],
    y: [f32; LANES],
    z: [f32; LANES],
    vx: [f32; LANES],
    vy: [f32; LANES],
    vz: [f32; LANES],
    l2: [f32; LANES],
    cell: [u32; LANES],
    inside: [bool; LANES],
    near: [f32; LANES],
}

impl Lanes {
    fn new() -> Lanes {
        Lanes {
            x: [0.0; LANES],
            y: [0.0; LANES],
            z: [0.0; LANES],
            vx: [0.0; LANES],
            vy: [0.0; LANES],
            vz: [0.0; LANES],
            l2: [0.0; LANES],
            cell: [0; LANES],
            inside: [false; LANES],
            near: [0.0; LANES],
        }
    }

    /// One block of `k` (at most [`LANES`]) particles `ps`, `vs` (particle `j` is particle
    /// `b + j` for the forces): the forces, `|d|²`, the cell, the table, then the far test
    /// and the move blended on the bits, `flags[j]` set to 1 for a particle moved.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block<const NX: usize, const NY: usize, const NZ: usize, G: Forces>(
        &mut self,
        grid: crate::grid::CellMapper<NX, NY, NZ>,
        table: &[PositionEntry],
        dt: f32,
        forces: &G,
        ps: &mut [Vec3],
        vs: &mut [Vec3],
        flags: &mut [u8],
        b: usize,
        k: usize,
    ) {
        let (Some(ps), Some(vs), Some(flags)) =
            (ps.get_mut(..k), vs.get_mut(..k), flags.get_mut(..k))
        else {
            return;
        };
        let Lanes {
            x,
            y,
            z,
            vx,
            vy,
            vz,
            l2,
            cell,
            inside,
            near,
        } = self;
        let (x, y, z) = (&mut x[..k], &mut y[..k], &mut z[..k]);
        let (vx, vy, vz) = (&mut vx[..k], &mut vy[..k], &mut vz[..k]);
        let (l2, cell, inside, near) = (
            &mut l2[..k],
            &mut cell[..k],
            &mut inside[..k],
            &mut near[..k],
        );
        // 0. The particles into lanes (loads of stride three).
        for j in 0..k {
            (x[j], y[j], z[j]) = (ps[j].x, ps[j].y, ps[j].z);
            (vx[j], vy[j], vz[j]) = (vs[j].x, vs[j].y, vs[j].z);
        }
        // 1. Forces, |d|², the cell, then the table (a gather).
        for j in 0..k {
            let p = Vec3::new(x[j], y[j], z[j]);
            let v = forces.velocity(b + j, p, Vec3::new(vx[j], vy[j], vz[j]), dt);
            (vx[j], vy[j], vz[j]) = (v.x, v.y, v.z);
            l2[j] = (v * dt).length_squared();
            (inside[j], cell[j]) = grid.cell_f32(p);
        }
        for j in 0..k {
            near[j] = table.get(cell[j] as usize).map_or(-1.0, |e| e.near_sq);
        }
        // 2. The far test, then the move blended on the bits straight into the particles.
        for j in 0..k {
            flags[j] = u8::from(inside[j] & (l2[j] < near[j]));
        }
        for j in 0..k {
            let keep = u32::from(flags[j]).wrapping_sub(1);
            ps[j] = Vec3::new(
                blend(x[j] + vx[j] * dt, x[j], keep),
                blend(y[j] + vy[j] * dt, y[j], keep),
                blend(z[j] + vz[j] * dt, z[j], keep),
            );
            if !G::NONE {
                vs[j] = Vec3::new(vx[j], vy[j], vz[j]);
            }
        }
    }
}
