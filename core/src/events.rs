//! Hit events: what a step reports about each collision, into caller storage.
//!
//! A step that is given an [`EventSink`] reports one [`HitEvent`] per hit it resolves. The
//! provided [`EventBuffer`] stores them in a caller-provided slice. When more events occur
//! than it can hold, it keeps the events of the **lowest particle indices** (then the earliest
//! bounces) and counts the others in [`EventBuffer::dropped`] — so its content does not depend
//! on the order in which particles were processed, and a parallel step reports exactly what a
//! single-threaded one does. Read them in order with [`EventBuffer::sorted`]. With [`NoEvents`]
//! (what [`crate::Pipeline::step`] uses) the reporting compiles away.

use crate::response::Fate;
use glam::Vec3;

/// One resolved hit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HitEvent {
    /// Index of the particle in the slices handed to the step.
    pub particle: u32,
    /// Index of the object hit: static objects first (their index in the scene), then
    /// kinematic ones (`scene.len() + k`).
    pub object: u32,
    /// Which hit of this particle in this step (0 for the first).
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
    /// What became of the particle.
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
    /// One hit.
    fn hit(&mut self, event: HitEvent);
}

/// Discards events; costs nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoEvents;

impl EventSink for NoEvents {
    #[inline(always)]
    fn hit(&mut self, _: HitEvent) {}
}

/// Fixed-capacity event storage over a caller slice. See the [module docs](self).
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
    len: usize,
    dropped: u64,
}

impl<'a> EventBuffer<'a> {
    /// An empty buffer over `slots`.
    #[must_use]
    pub fn new(slots: &'a mut [HitEvent]) -> Self {
        EventBuffer {
            slots,
            len: 0,
            dropped: 0,
        }
    }

    /// Forget every event (keeps the storage).
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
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

    /// The events held, sorted by particle then bounce. O(n log n), in place.
    pub fn sorted(&mut self) -> &[HitEvent] {
        let held = &mut self.slots[..self.len];
        held.sort_unstable_by_key(HitEvent::key);
        held
    }
}

impl EventSink for EventBuffer<'_> {
    fn hit(&mut self, event: HitEvent) {
        if let Some(slot) = self.slots.get_mut(self.len) {
            *slot = event;
            self.len += 1;
            return;
        }
        self.dropped += 1;
        // Full: keep the smallest keys. Replace the largest held key if the new one is smaller.
        let held = &mut self.slots[..self.len];
        let mut worst = None;
        for (i, e) in held.iter().enumerate() {
            if worst.is_none_or(|w: (usize, (u32, u32))| e.key() > w.1) {
                worst = Some((i, e.key()));
            }
        }
        if let Some((i, key)) = worst {
            if event.key() < key {
                held[i] = event;
            }
        }
    }
}

impl<E: EventSink + ?Sized> EventSink for &mut E {
    #[inline(always)]
    fn hit(&mut self, event: HitEvent) {
        (**self).hit(event);
    }
}
