//! The direct strategy: no grid and no tables, a branch-free screen in front of the exact
//! test.
//!
//! Most effects collide with a handful of objects: a ground plane, a wall, a few boxes and
//! spheres. For them the loop a user would write by hand — every particle against every
//! object, with the cheap rejection first — beats any acceleration structure: a position
//! table costs a cell index, a table read and a second pass for the particles near an
//! object, more than the two or three rejections it saves. The direct strategy is that loop,
//! with the library's guarantees kept:
//!
//! 1. `d = v dt` (after the caller's [forces](crate::forces), in the same pass) and the end
//!    point `p + d`, the expression the move uses;
//! 2. the scene's *screen* ([`Scene::misses`]): for each object, its exact test's own first
//!    rejection ([`Shape::misses_segment`](crate::shape::Shape::misses_segment): outside a
//!    sphere at both ends and not approaching it within the segment, in front of a plane at
//!    both ends, a segment box disjoint from a box), computed without branches and combined
//!    with `&`. The particles go in blocks of eight ([`Segments`]): each object's screen
//!    runs over the whole block ([`Scene::misses_block`]), lanes side by side, which the
//!    compiler turns into vector instructions;
//! 3. a particle the screen clears moves to `p + d`, counted in [`StepStats::screened`]; any
//!    other one (and a non-finite one) takes the brute force's exact test and response
//!    against every object ([`crate::reference`]), counted in [`StepStats::exhaustive`] (or
//!    `invalid`).
//!
//! Each built-in shape's screen repeats its exact test's rejection on the same expressions,
//! so a cleared particle is one the exact test would have left alone: **the bits are the
//! reference's, for every particle, whatever the culling mode** — the direct strategy never
//! misses a collision — and the determinism of the reference carries over (the same IEEE
//! operations in the same order on every target).
//!
//! Cost: O(particles × objects) screen operations and O(exhaustive particles × objects) exact
//! tests; no memory besides the particles. [`Strategy::Auto`](crate::Strategy) picks it from
//! the scene's [`Scene::screen_cost`]; [`step_with`] runs it with no grid at all.

use crate::events::EventSink;
use crate::forces::Forces;
use crate::particles::Particles;
use crate::pipeline::check_dt;
use crate::reference::{check, exact_all, finite};
use crate::scene::Scene;
use crate::shape::Segments;
use crate::stats::StepStats;
use crate::{Settings, StepError};
use glam::Vec3;

/// Advance every particle by `dt` with the direct strategy and no grid: `forces` applied to
/// each velocity first, in the same pass ([`crate::forces`]; `&()` for none), every hit
/// reported to `events`, at most [`Settings::max_bounces`] hits per particle (the rest of
/// `settings` is not read: the step is exact, as the reference is). The bits are
/// [`crate::reference::step_with`]'s. Errors (nothing is changed): [`StepError::InvalidDt`],
/// [`StepError::LengthMismatch`],
/// [`StepError::RadiusUnsupported`] if a particle has a radius above 0 and an object cannot
/// grow by it.
///
/// ```
/// use pentagrid::{direct, shape::HalfSpace, Collider, Gravity, NoEvents, Particles, Response, Settings};
/// use glam::Vec3;
/// let ground = [Collider::new(HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(), Response::default())];
/// let (mut p, mut v) = ([Vec3::new(0.0, 0.5, 0.0), Vec3::new(3.0, 9.0, 0.0)], [Vec3::new(0.0, -10.0, 0.0); 2]);
/// let gravity = Gravity(Vec3::new(0.0, -9.81, 0.0));
/// let s = direct::step_with(&ground, &mut Particles::new(&mut p, &mut v).unwrap(), 0.1, &Settings::default(),
///     &gravity, &mut NoEvents).unwrap();
/// assert_eq!((s.collisions, s.screened, s.exhaustive), (1, 1, 1));
/// assert!(p[0].y > 0.0 && v[0].y > 0.0);
/// ```
pub fn step_with<S: Scene + ?Sized, F: Forces, E: EventSink>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    settings: &Settings,
    forces: &F,
    events: &mut E,
) -> Result<StepStats, StepError> {
    check_dt(dt)?;
    check(scene, &(), particles)?;
    let max_bounces = settings.max_bounces();
    let mut stats = StepStats::default();
    run(
        scene,
        particles,
        dt,
        forces,
        |_, _| false,
        &mut stats,
        |parts, i, stats| {
            exact_all(scene, &(), parts, i, dt, max_bounces, stats, events, |s| {
                s.exhaustive += 1
            });
        },
    );
    Ok(stats)
}

/// Particles screened together: the block moves in place, its screens run over all lanes,
/// then the lanes the screen did not clear (few) go back to their start for the exact path.
const LANES: usize = Segments::LANES;

// The pass reads a block's eight answers as the bytes of one `u64`.
const _: () = assert!(LANES == 8);

/// The direct strategy's pass over `particles` (see the [module docs](self)): screens each
/// particle against `scene` and, unless `movers_reach(p, d)` says a kinematic object may be
/// in the way, moves it; hands every other particle, with its new velocity, to `exact`,
/// which must count it. Counts the cleared ones in `particles` and `screened`.
#[inline(always)]
pub(crate) fn run<S, G, R, X>(
    scene: &S,
    particles: &mut Particles<'_>,
    dt: f32,
    forces: &G,
    movers_reach: R,
    stats: &mut StepStats,
    mut exact: X,
) where
    S: Scene + ?Sized,
    G: Forces,
    R: Fn(Vec3, Vec3) -> bool,
    X: FnMut(&mut Particles<'_>, usize, &mut StepStats),
{
    let n = particles.len().min(particles.velocity.len());
    let mask = particles.mask();
    let uniform = particles.uniform_radius();
    let base = particles.base();
    let mut screened = 0u64;
    let mut start = 0;
    // One block for the whole pass: a partial last block leaves its unused lanes as they
    // were, and their answers are ignored.
    let mut block = Block {
        clear: [false; LANES],
        segments: Segments::default(),
    };
    let mut radius = [uniform.unwrap_or(0.0); LANES];
    while start < n {
        let m = (n - start).min(LANES);
        if uniform.is_none() {
            for (j, r) in radius[..m].iter_mut().enumerate() {
                *r = particles.radius_of(start + j);
            }
        }
        let at = Lanes {
            forces,
            movers_reach: &movers_reach,
            first: base + start,
            dt,
        };
        let (pos, vel) = (
            &mut particles.position[start..start + m],
            &mut particles.velocity[start..start + m],
        );
        match (m == LANES, uniform) {
            // A whole block of one radius: a loop of constant length, which the compiler
            // unrolls.
            (true, Some(r)) => at.moves(&mut block, pos, vel, LANES, |_| r),
            (true, None) => at.moves(&mut block, pos, vel, LANES, |j| radius[j]),
            (false, _) => at.moves(&mut block, pos, vel, m, |j| radius[j]),
        }
        // Every object over the whole block: the lanes are independent, so each object's
        // screen compiles to vector instructions.
        scene.misses_block(&block.segments, mask, &mut block.clear);
        let mut left = uncleared(&block.clear, m);
        screened += u64::from(m as u32 - left.count_ones());
        // The particles the screen did not clear (rare): back to their start, then the
        // exact path.
        while left != 0 {
            let j = left.trailing_zeros() as usize;
            left &= left - 1;
            particles.position[start + j] = block.segments.origin(j);
            exact(particles, start + j, stats);
        }
        start += m;
    }
    stats.particles += screened;
    stats.screened += screened;
}

/// The lanes `j < m` (`m <= LANES`) whose `clear` is `false`, as bits (lane `j` in bit `j`).
/// The eight answers are read as one integer whose bytes are 0 or 1, and one multiplication
/// gathers their low bits into the top byte: byte `j`'s bit lands in bit `56 + j`, and every
/// other product on a bit of its own below 56 or beyond 63, so nothing carries. Four
/// operations where a loop over the lanes takes about thirty.
#[inline(always)]
fn uncleared(clear: &[bool; LANES], m: usize) -> u32 {
    let bytes = u64::from_le_bytes(clear.map(u8::from));
    let cleared = (bytes.wrapping_mul(0x0102_0408_1020_4080) >> 56) as u32;
    let lanes = if m >= LANES { 0xFF } else { (1u32 << m) - 1 };
    !cleared & lanes
}

/// One block's screen: per lane whether the screen cleared it, and its segment (its start
/// point, which an uncleared particle goes back to).
struct Block {
    clear: [bool; LANES],
    segments: Segments,
}

/// What a block's moves need besides the particles.
struct Lanes<'s, G, R> {
    forces: &'s G,
    movers_reach: &'s R,
    /// The index (for the forces) of the block's first particle.
    first: usize,
    dt: f32,
}

impl<G: Forces, R: Fn(Vec3, Vec3) -> bool> Lanes<'_, G, R> {
    /// The moves of lanes `0..m` (`m <= LANES`, the slices' length), in place: the
    /// velocity after the forces, the end point `p + d` as the new position (an uncleared
    /// particle is put back), the segment into `block`, lane `j` with the radius
    /// `radius(j)`, and `clear` set where the end point is finite and no kinematic object
    /// may be in the way (the scene's screen is and-ed in after).
    #[inline(always)]
    fn moves(
        &self,
        block: &mut Block,
        pos: &mut [Vec3],
        vel: &mut [Vec3],
        m: usize,
        radius: impl Fn(usize) -> f32,
    ) {
        for j in 0..m.min(pos.len()).min(vel.len()) {
            let p = pos[j];
            let v = self.forces.velocity(self.first + j, p, vel[j], self.dt);
            let d = v * self.dt;
            let e = p + d;
            block.segments.set(j, p, d, radius(j));
            block.clear[j] = finite(e) & !(self.movers_reach)(p, d);
            pos[j] = e;
            if !G::NONE {
                vel[j] = v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{uncleared, LANES};

    /// The gathered bits are the lane loop's for every pattern and block length.
    #[test]
    fn uncleared_lanes_are_the_loops() {
        for pattern in 0u32..256 {
            let clear: [bool; LANES] = core::array::from_fn(|j| pattern >> j & 1 == 1);
            for m in 0..=LANES {
                let mut want = 0u32;
                for (j, &c) in clear[..m].iter().enumerate() {
                    want |= u32::from(!c) << j;
                }
                assert_eq!(uncleared(&clear, m), want, "pattern {pattern:08b}, m {m}");
            }
        }
    }
}
