//! Hit events: what a step reports about each collision, into caller storage.
//!
//! A step that is given an [`EventSink`] reports one [`HitEvent`] per hit it resolves. The
//! provided [`EventBuffer`] stores them in a caller-provided slice. When more events occur
//! than it can hold, it keeps the events of the **lowest particle indices** (then the earliest
//! bounces) and counts the others in [`EventBuffer::dropped`] — so its content does not depend
//! on the order in which particles were processed, and a parallel step reports exactly what a
//! single-threaded one does. Read them in order with [`EventBuffer::sorted`]. With [`NoEvents`]
//! (what [`crate::Pipeline::step`] uses) the reporting compiles away.
//!
//! # Overflow
//! Until the slice is full an event is stored in the next free slot: O(1). The first event
//! that does not fit turns the slice, in place, into a max-heap on [`HitEvent::key`] with four
//! children per node (O(capacity), once), so that the largest key held is always in slot 0.
//! From then on each event drops one event, counted in [`EventBuffer::dropped`]: itself if
//! its key is not below that largest key (one comparison), else the held event of the largest
//! key, whose place it takes before sinking to its level of the heap (O(log capacity): for
//! 4,096 slots at most 6 levels of 4 comparisons, where a scan of the held events for the
//! largest key would cost 4,096). Events that arrive in particle order, or nearly (as
//! [`crate::Pipeline::step_with`] reports them: a particle whose cell is first needed
//! waits for the end of its 256-particle run), are the cheap case: once the buffer is full,
//! few are kept. Events of ever smaller keys (runs of particles stepped from the last to the
//! first) are the dear one: each is kept and sinks to the bottom.
//!
//! The buffer therefore holds, after any sequence of `n` events into `capacity` slots, the
//! `min(n, capacity)` events of the smallest keys, and `dropped()` is `n - min(n, capacity)`
//! — neither depends on the arrival order. A step's keys are unique (one event per particle
//! and bounce); if equal keys do arrive (two steps into one buffer without
//! [`EventBuffer::clear`], or a user sink forwarding its own events), an event whose key
//! equals the largest held is dropped and the held one stays, so the keys held still do not
//! depend on the order, but which of the events sharing a key is held can.
//!
//! The slots hold the events in no particular order while the buffer collects them (the
//! arrival order, or heap order once it overflowed). [`EventBuffer::sorted`] sorts them in
//! place, and the heap is built again, if more events overflow it after that.

use crate::response::Fate;
use glam::Vec3;

/// One resolved hit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HitEvent {
    /// Index of the particle in the slices handed to the step.
    pub particle: u32,
    /// Index of the object hit (or the trigger entered): static objects first (their index in the scene), then
    /// kinematic ones (`scene.len() + k`).
    pub object: u32,
    /// Which event of this particle in this step (0 for the first): its hits and, in a
    /// scene with [triggers](crate::Response::trigger), its trigger entries, numbered
    /// together in the order along its path (without triggers: which hit).
    pub bounce: u32,
    /// Where the particle met the surface (world units).
    pub point: Vec3,
    /// Outward unit normal of the surface there.
    pub normal: Vec3,
    /// Velocity just before the hit.
    pub velocity_before: Vec3,
    /// Velocity just after the response.
    pub velocity_after: Vec3,
    /// Time of impact since the start of the step, in seconds (`0 ..= dt`).
    pub time: f32,
    /// What became of the particle ([`Fate::Passed`] for a trigger entry).
    pub fate: Fate,
}

impl HitEvent {
    /// The order events are kept and sorted in: by particle, then bounce.
    #[inline]
    #[must_use]
    pub fn key(&self) -> (u32, u32) {
        (self.particle, self.bounce)
    }
}

/// Receives the hits a step resolves.
pub trait EventSink {
    /// Whether the sink discards every event ([`NoEvents`]): a driver may then skip the work
    /// of collecting them (the parallel stepper's event buffers).
    const NONE: bool = false;

    /// One hit.
    fn hit(&mut self, event: HitEvent);
}

/// Discards events; costs nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoEvents;

impl EventSink for NoEvents {
    const NONE: bool = true;

    #[inline(always)]
    fn hit(&mut self, _: HitEvent) {}
}

/// Fixed-capacity event storage over a caller slice: keeps the events of the lowest keys
/// (particle, then bounce) and counts the others. See the [module docs](self) for its cost
/// and what it keeps.
///
/// ```
/// use pentagrid::events::{EventBuffer, EventSink, HitEvent};
/// let mut slots = [HitEvent::default(); 2];
/// let mut buf = EventBuffer::new(&mut slots);
/// for p in [5, 1, 3] {
///     buf.hit(HitEvent { particle: p, ..HitEvent::default() });
/// }
/// assert_eq!(buf.dropped(), 1);
/// let kept: Vec<u32> = buf.sorted().iter().map(|e| e.particle).collect();
/// assert_eq!(kept, [1, 3]); // the lowest particle indices, whatever the arrival order
/// ```
#[derive(Debug)]
pub struct EventBuffer<'a> {
    slots: &'a mut [HitEvent],
    /// Events held: `slots[..len]` (`len <= slots.len()`).
    len: usize,
    dropped: u64,
    /// Whether `slots` (then full) is a max-heap on the key: set by the first event that does
    /// not fit, cleared by [`EventBuffer::sorted`] and [`EventBuffer::clear`].
    heap: bool,
}

impl<'a> EventBuffer<'a> {
    /// An empty buffer over `slots`, which holds at most `slots.len()` events.
    #[must_use]
    pub fn new(slots: &'a mut [HitEvent]) -> Self {
        EventBuffer {
            slots,
            len: 0,
            dropped: 0,
            heap: false,
        }
    }

    /// Forget every event (keeps the storage).
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
        self.heap = false;
    }

    /// Events held.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no event is held.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Events that did not fit (never a panic).
    #[inline]
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The events held, sorted by particle then bounce. O(n log n), in place (the first
    /// [`len`](EventBuffer::len) slots of the caller's slice are left in this order).
    pub fn sorted(&mut self) -> &[HitEvent] {
        self.heap = false;
        let held = &mut self.slots[..self.len];
        held.sort_unstable_by_key(HitEvent::key);
        held
    }
}

impl EventSink for EventBuffer<'_> {
    /// Store `event`, or, on a full buffer, count it as dropped and keep it in place of the
    /// event of the largest key held if its key is smaller. O(1) until the buffer is full;
    /// then O(1) for an event that is not kept and O(log capacity) for one that is (plus, for
    /// the first event that does not fit, O(capacity) to build the heap).
    #[inline]
    fn hit(&mut self, event: HitEvent) {
        if let Some(slot) = self.slots.get_mut(self.len) {
            *slot = event;
            self.len += 1;
            return;
        }
        // Full: `len == slots.len()`.
        self.dropped += 1;
        let held = &mut *self.slots;
        if !self.heap {
            make_heap(held);
            self.heap = true;
        }
        let key = rank(&event);
        if held.first().is_some_and(|root| key < rank(root)) {
            sift_down(held, 0, event);
        }
    }
}

/// [`HitEvent::key`] as one integer, in the same order: the particle in the high half, the
/// bounce in the low half.
#[inline(always)]
fn rank(e: &HitEvent) -> u64 {
    (u64::from(e.particle) << 32) | u64::from(e.bounce)
}

/// Children per node of the heap. Four rather than two halves the levels an event sinks
/// through (6 rather than 12 for 4,096 slots): each level's children are adjacent in memory
/// and read independently of one another, and on a burst it is the levels, each waiting on
/// the last, that cost.
const ARITY: usize = 4;

/// Reorder `heap` into a max-heap on [`rank`] (every slot's rank at least its children's,
/// slot `i`'s children being `ARITY i + 1 ..= ARITY i + ARITY`). O(len).
fn make_heap(heap: &mut [HitEvent]) {
    for i in (0..heap.len().div_ceil(ARITY)).rev() {
        if let Some(&e) = heap.get(i) {
            sift_down(heap, i, e);
        }
    }
}

/// Put `event` in slot `i` of `heap`, whose subtrees below `i` are max-heaps, and let it sink
/// below every child of a larger rank, so that the subtree at `i` is a max-heap. Among equal
/// ranks it stops at the first: an event never sinks below an equal one, and of children of
/// equal rank the first rises. O(log len): per level, three comparisons pick the largest
/// child (as selections rather than branches, whose outcomes a burst makes unpredictable; two
/// pairs, then the pair's winners) and one decides whether to go on.
#[inline]
fn sift_down(heap: &mut [HitEvent], mut i: usize, event: HitEvent) {
    let key = rank(&event);
    let larger = |a: (usize, u64), b: (usize, u64)| if b.1 > a.1 { b } else { a };
    loop {
        // `i < len <= isize::MAX / size_of::<HitEvent>()`: no overflow.
        let first = ARITY * i + 1;
        let (child, child_key) = match heap.get(first..) {
            // Four children: the larger of each pair, then of the two.
            Some([a, b, c, d, ..]) => larger(
                larger((first, rank(a)), (first + 1, rank(b))),
                larger((first + 2, rank(c)), (first + 3, rank(d))),
            ),
            // The last parent, with fewer.
            Some([head, rest @ ..]) => rest
                .iter()
                .zip(first + 1..)
                .fold((first, rank(head)), |best, (e, j)| {
                    larger(best, (j, rank(e)))
                }),
            _ => break,
        };
        if child_key <= key {
            break;
        }
        if let Some(&c) = heap.get(child) {
            if let Some(slot) = heap.get_mut(i) {
                *slot = c;
            }
        }
        i = child;
    }
    if let Some(slot) = heap.get_mut(i) {
        *slot = event;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    /// SplitMix64: a small seeded generator for arrival orders.
    struct Mix(u64);

    impl Mix {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in `0..n` (`n > 0`).
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }

        fn shuffle<T>(&mut self, v: &mut [T]) {
            for i in (1..v.len()).rev() {
                v.swap(i, self.below(i + 1));
            }
        }
    }

    /// `n` events with unique keys, as a step reports them: particles with 1 to 4 bounces
    /// each, particle indices with gaps; every field tells the events apart.
    fn step_events(mix: &mut Mix, n: usize) -> Vec<HitEvent> {
        let mut events = Vec::with_capacity(n);
        let mut particle = 0u32;
        while events.len() < n {
            particle += 1 + mix.below(3) as u32;
            for bounce in 0..=mix.below(4) as u32 {
                if events.len() == n {
                    break;
                }
                let t = events.len() as f32;
                events.push(HitEvent {
                    particle,
                    object: mix.below(7) as u32,
                    bounce,
                    point: Vec3::new(t, -t, 0.5 * t),
                    time: t * 1.0e-6,
                    ..HitEvent::default()
                });
            }
        }
        events
    }

    /// The naive reference: every event sorted by key, the lowest `capacity` kept.
    fn lowest(events: &[HitEvent], capacity: usize) -> Vec<HitEvent> {
        let mut all = events.to_vec();
        all.sort_by_key(HitEvent::key);
        all.truncate(capacity);
        all
    }

    /// Feed `events` in `order` into a buffer of `capacity` slots: what it holds, sorted, and
    /// its dropped count.
    fn kept(events: &[HitEvent], order: &[usize], capacity: usize) -> (Vec<HitEvent>, u64) {
        let mut slots = std::vec![HitEvent::default(); capacity];
        let mut buffer = EventBuffer::new(&mut slots);
        for &i in order {
            buffer.hit(events[i]);
        }
        assert_eq!(buffer.len(), events.len().min(capacity));
        assert_eq!(buffer.is_empty(), events.is_empty() || capacity == 0);
        (buffer.sorted().to_vec(), buffer.dropped())
    }

    /// Random and adversarial orders of `n` indices: ascending, descending, interleaved ends,
    /// and `random` shuffles.
    fn orders(mix: &mut Mix, n: usize, random: usize) -> Vec<Vec<usize>> {
        let mut o: Vec<Vec<usize>> = std::vec![
            (0..n).collect(),
            (0..n).rev().collect(),
            (0..n)
                .map(|i| if i % 2 == 0 { i / 2 } else { n - 1 - i / 2 })
                .collect(),
        ];
        for _ in 0..random {
            let mut v: Vec<usize> = (0..n).collect();
            mix.shuffle(&mut v);
            o.push(v);
        }
        o
    }

    #[test]
    fn a_full_buffer_keeps_the_lowest_keys_in_any_order() {
        let mut mix = Mix(0x5EED_0016);
        for capacity in [0, 1, 2, 3, 37, 4096] {
            for n in [
                0,
                capacity / 2,
                capacity,
                capacity + 1,
                3 * capacity + 11,
                10_000,
            ] {
                let events = step_events(&mut mix, n);
                let expected = lowest(&events, capacity);
                let random = if capacity == 4096 { 4 } else { 16 };
                for (k, order) in orders(&mut mix, n, random).iter().enumerate() {
                    let (held, dropped) = kept(&events, order, capacity);
                    assert_eq!(held, expected, "capacity {capacity}, {n} events, order {k}");
                    assert_eq!(dropped, (n - n.min(capacity)) as u64);
                }
            }
        }
    }

    /// Events keep arriving after `sorted` (which undoes the heap) and after `clear`.
    #[test]
    fn sorted_and_clear_between_events_change_nothing_kept() {
        let mut mix = Mix(0xC1EA2);
        for capacity in [1, 2, 3, 37, 4096] {
            let n = 3 * capacity + 5;
            let events = step_events(&mut mix, n);
            let expected = lowest(&events, capacity);
            let mut order: Vec<usize> = (0..n).collect();
            mix.shuffle(&mut order);
            let mut slots = std::vec![HitEvent::default(); capacity];
            let mut buffer = EventBuffer::new(&mut slots);
            for round in 0..2 {
                for (j, &i) in order.iter().enumerate() {
                    buffer.hit(events[i]);
                    if j % (capacity / 2 + 1) == 0 {
                        // Sorted so far: the lowest of the events seen.
                        let seen: Vec<HitEvent> = order[..=j].iter().map(|&i| events[i]).collect();
                        assert_eq!(buffer.sorted(), &lowest(&seen, capacity)[..]);
                    }
                }
                assert_eq!(buffer.sorted(), &expected[..], "capacity {capacity}");
                assert_eq!(buffer.dropped(), (n - capacity) as u64, "round {round}");
                buffer.clear();
                assert!(buffer.is_empty());
                assert_eq!(buffer.dropped(), 0);
            }
        }
    }

    /// Equal keys (not from one step): the keys held are the lowest, and an event equal to
    /// the largest held key is dropped.
    #[test]
    fn equal_keys_keep_the_lowest_keys() {
        let mut mix = Mix(0xE0A1);
        for capacity in [1, 2, 3, 37] {
            let events: Vec<HitEvent> = (0..4 * capacity + 3)
                .map(|i| HitEvent {
                    particle: mix.below(capacity + 2) as u32,
                    bounce: mix.below(2) as u32,
                    object: i as u32,
                    ..HitEvent::default()
                })
                .collect();
            let keys = |v: &[HitEvent]| v.iter().map(HitEvent::key).collect::<Vec<_>>();
            let expected = keys(&lowest(&events, capacity));
            for order in orders(&mut mix, events.len(), 8) {
                let (held, dropped) = kept(&events, &order, capacity);
                assert_eq!(keys(&held), expected, "capacity {capacity}");
                assert_eq!(dropped, (events.len() - capacity) as u64);
            }
        }
        let mut slots = [HitEvent::default(); 1];
        let mut buffer = EventBuffer::new(&mut slots);
        let first = HitEvent {
            particle: 4,
            object: 1,
            ..HitEvent::default()
        };
        buffer.hit(first);
        buffer.hit(HitEvent { object: 2, ..first });
        assert_eq!(buffer.sorted(), &[first]);
        assert_eq!(buffer.dropped(), 1);
    }
}
