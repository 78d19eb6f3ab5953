//! The particle–particle step ([`pentagrid::pairs`]) on rayon threads, with the core's bits.
//!
//! [`ParallelPairs`] is a [`PairRunner`]: it computes the particles' buckets for each scan's
//! sort in `parts` chunks, and splits each scan of [`pairs::step_with_runner`] into `parts`
//! slabs of buckets (and the overflow particles dealt round them), scanned on the current
//! rayon pool, each part into a table of its own holding only the slots it writes (its slab
//! and the plane after it: about `56 n / parts` bytes, kept between steps; every slot with
//! overflow), and adds the tables into the step's in part order. The sums are integers, so
//! the particles' bits and every counter are those of the serial [`pairs::step`] whatever
//! the number of parts or threads (`tests/pairs.rs` checks 1, 2, 3 and 8 threads). The
//! sort's counting and placement, the merge and the apply pass stay serial.
//!
//! ```
//! use pentagrid::pairs::{self, HeapPairStorage, PairSettings};
//! use pentagrid::Particles;
//! use pentagrid_std::pairs::ParallelPairs;
//! use glam::Vec3;
//! let mut p: Vec<Vec3> = (0..1000).map(|i| Vec3::new((i % 10) as f32, (i / 100) as f32,
//!     (i / 10 % 10) as f32) * 0.15).collect();
//! let mut v = vec![Vec3::ZERO; 1000];
//! let (mut q, mut w) = (p.clone(), v.clone());
//! let settings = PairSettings::new(0.5, 0.2)?;
//! let mut storage = HeapPairStorage::new(4096, 1000);
//! let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
//! let mut runner = ParallelPairs::new(4);
//! let mut parts = Particles::new(&mut p, &mut v)?.with_radius(0.1)?;
//! pool.install(|| pairs::step_with_runner(&mut parts, None, &settings,
//!     &mut storage.as_storage(), &mut runner))?;
//! pairs::step(&mut Particles::new(&mut q, &mut w)?.with_radius(0.1)?, &settings,
//!     &mut storage.as_storage())?;
//! assert_eq!((p, v), (q, w));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use pentagrid::pairs::{self, BucketJob, PairJob, PairRunner, PairScratch, PartMeasure};
use rayon::prelude::*;

/// Runs a pair step's scans in `parts` parts on the current rayon pool: see the
/// [module docs](self).
#[derive(Debug, Default)]
pub struct ParallelPairs {
    parts: usize,
    tables: Vec<Vec<PairScratch>>,
}

impl ParallelPairs {
    /// A runner with `parts` parts (at least 1; a few per thread balance the slabs).
    #[must_use]
    pub fn new(parts: usize) -> ParallelPairs {
        ParallelPairs {
            parts: parts.max(1),
            tables: Vec::new(),
        }
    }

    /// The number of parts.
    #[must_use]
    pub fn parts(&self) -> usize {
        self.parts
    }
}

impl PairRunner for ParallelPairs {
    fn run(&mut self, job: &PairJob<'_>, main: Option<&mut [PairScratch]>) -> PartMeasure {
        let parts = self.parts;
        let Some(main) = main else {
            return (0..parts)
                .into_par_iter()
                .map(|k| job.scan(k, parts, None))
                .reduce(PartMeasure::default, PartMeasure::combine);
        };
        // Every part into a table of its own slots only (its slab of buckets and the plane
        // after it: about n / parts entries), then the tables added into `main` in part order.
        self.tables.resize_with(parts, Vec::new);
        for (k, t) in self.tables.iter_mut().enumerate() {
            t.clear();
            t.resize(job.slots_len(k, parts), PairScratch::EMPTY);
        }
        let measure = self
            .tables
            .par_iter_mut()
            .enumerate()
            .map(|(k, t)| job.scan_slots(k, parts, t))
            .reduce(PartMeasure::default, PartMeasure::combine);
        for (k, t) in self.tables.iter().enumerate() {
            let [a, b] = job.slots(k, parts);
            let (ta, tb) = t.split_at(a.len());
            for (m, s) in main[a].iter_mut().zip(ta) {
                m.add(s);
            }
            for (m, s) in main[b].iter_mut().zip(tb) {
                m.add(s);
            }
        }
        measure
    }

    fn buckets(&mut self, job: &BucketJob<'_>, table: &mut [PairScratch]) {
        let chunk = table.len().div_ceil(self.parts).max(1);
        table
            .par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(k, t)| job.fill(k * chunk, t));
    }
}

/// [`pairs::step`] on the current rayon pool with `runner`: the same bits and counters.
pub fn step(
    particles: &mut pentagrid::Particles<'_>,
    settings: &pairs::PairSettings,
    storage: &mut pairs::PairStorage<'_>,
    runner: &mut ParallelPairs,
) -> Result<pairs::PairStats, pairs::PairError> {
    pairs::step_with_runner(particles, None, settings, storage, runner)
}
