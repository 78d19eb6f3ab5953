//! Finishing a particle: the exact test and response ([`crate::response`]) of a particle
//! [`Pipeline::classify`] did not clear, against its cell's list, its nearest object or every
//! object; after a bounce, against what its position cell's bounds say the rest of the step
//! can reach. The direct strategy's exact path, which reads no table, is here too. Cost: the
//! exact tests, one per object tested per segment, at most [`Settings::max_bounces`] hits.

#[cfg(doc)]
use super::{Class, Settings};
use super::{ExactWork, Frame, Pipeline, Work};
use crate::events::{EventSink, NoEvents};
use crate::kinematic::KinematicSet;
use crate::particles::{Body, Particles};
use crate::response::{resolve, FirstTest, Plan, Subject};
use crate::scene::Scene;
use crate::stats::StepStats;
use glam::Vec3;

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
    /// The direct strategy's exact path for particle `i`, which its screen did not clear:
    /// counted, then [`Pipeline::resolve_every`] (left unchanged if not finite).
    #[inline(never)]
    pub(super) fn exhaustive<E: EventSink>(
        &self,
        frame: &Frame,
        particles: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let Some(body) = particles.body(i) else {
            return;
        };
        stats.particles += 1;
        if !(body.position.is_finite() && body.velocity.is_finite()) {
            stats.invalid += 1;
            return;
        }
        stats.exhaustive += 1;
        self.resolve_every(frame, body, stats, events);
    }

    /// The direct strategy's exact test and response of one particle: every object, as the
    /// reference tests; after a bounce, every object again unless the scene's screen clears
    /// the rest of the step (no table is read: the reference's hits, fewer tests).
    #[inline]
    fn resolve_every<E: EventSink>(
        &self,
        frame: &Frame,
        body: Body<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let probe = body.probe;
        let scene = &self.scene;
        let r = resolve(
            scene,
            &self.movers,
            Subject {
                position: *body.position,
                velocity: *body.velocity,
                life: body.life,
                probe,
                index: body.index,
            },
            frame.dt,
            Plan {
                first: FirstTest::All,
                movers: true,
                // After a bounce, the scene's own screen (no table): most rebounds clear it.
                later: |p, d| {
                    if scene.misses(p, d, probe) {
                        FirstTest::Nothing
                    } else {
                        FirstTest::All
                    }
                },
                movers_later: |p, d| self.movers_reach(p, d),
            },
            self.settings.max_bounces,
            events,
        );
        *body.position = r.position;
        *body.velocity = r.velocity;
        r.record(stats);
    }

    /// The exact test and response of particle `i`, which [`Pipeline::classify`] returned as
    /// [`Class::Exact`] (same frame, same particle state).
    #[inline]
    pub fn finish(
        &self,
        frame: &Frame,
        work: ExactWork,
        particles: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
    ) {
        self.finish_with(frame, work, particles, i, stats, &mut NoEvents);
    }

    /// [`Pipeline::finish`], reporting the particle's hits to `events`.
    #[inline]
    pub fn finish_with<E: EventSink>(
        &self,
        frame: &Frame,
        work: ExactWork,
        particles: &mut Particles<'_>,
        i: usize,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let Some(body) = particles.body(i) else {
            return;
        };
        if self.direct && work.is_fallback() {
            self.resolve_every(frame, body, stats, events);
        } else {
            self.finish_body(frame, work, body, stats, events);
        }
    }

    /// [`Pipeline::finish_with`] on one particle's state.
    #[inline]
    fn finish_body<E: EventSink>(
        &self,
        frame: &Frame,
        work: ExactWork,
        body: Body<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let first = match work.0 {
            Work::One(k) => FirstTest::One(usize::from(k)),
            Work::Kinematic => FirstTest::Nothing,
            Work::Every => FirstTest::Near,
            Work::Listed { slot, travel } => match self.cells.get(slot as usize) {
                None => FirstTest::Near,
                Some(e) => {
                    let start = e.start as usize;
                    let list = self.pool.get(start..start + e.len as usize).unwrap_or(&[]);
                    FirstTest::Listed {
                        list,
                        travel,
                        pad: self.point_pad,
                    }
                }
            },
        };
        self.finish_first(frame, first, work.is_fallback(), body, stats, events);
    }

    /// The exact test and response of a particle of the nearest-object shortcut whose one
    /// exact test, of object `k`, gave `hit` (a hit the step resolves): the rest of
    /// [`Pipeline::finish_with`] for `ExactWork(Work::One(k))`, without that test again.
    #[inline]
    pub(super) fn finish_hit<E: EventSink>(
        &self,
        frame: &Frame,
        k: usize,
        hit: crate::shape::RayHit,
        body: Body<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        self.finish_first(frame, FirstTest::Hit(k, hit), false, body, stats, events);
    }

    /// The exact path of one particle whose first segment tries `first` (and the kinematic
    /// objects if `fallback` or they are within reach).
    #[inline(always)]
    fn finish_first<E: EventSink>(
        &self,
        frame: &Frame,
        first: FirstTest<'_>,
        fallback: bool,
        body: Body<'_>,
        stats: &mut StepStats,
        events: &mut E,
    ) {
        let p = *body.position;
        let v = *body.velocity;
        let movers = fallback || self.movers_reach(p, v * frame.dt);
        let r = resolve(
            &self.scene,
            &self.movers,
            Subject {
                position: p,
                velocity: v,
                life: body.life,
                probe: body.probe,
                index: body.index,
            },
            frame.dt,
            Plan {
                first,
                movers,
                later: |p, d| self.reach(p, d),
                movers_later: |p, d| self.movers_reach(p, d),
            },
            self.settings.max_bounces,
            events,
        );
        *body.position = r.position;
        *body.velocity = r.velocity;
        r.record(stats);
    }

    /// The static objects a segment from `p` along `d` can reach, by its position cell's
    /// bounds (used after a bounce, where the particle's 5-D cell no longer describes its
    /// motion).
    #[inline]
    fn reach(&self, p: Vec3, d: Vec3) -> FirstTest<'static> {
        let (inside, pc) = self.grid.position_cell_unchecked(p);
        let Some(cell) = self.positions.get(pc as usize).filter(|_| inside) else {
            return FirstTest::Near;
        };
        let l2 = d.length_squared();
        if l2 < cell.near_sq {
            FirstTest::Nothing
        } else if self.settings.nearest_shortcut && l2 < cell.second_sq {
            FirstTest::One(usize::from(cell.nearest))
        } else {
            FirstTest::Near
        }
    }
}
