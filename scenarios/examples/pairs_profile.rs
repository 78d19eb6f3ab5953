//! The pair step of `pairs_bench` alone, for profilers: 100,000 balls of radius 0.05 at a
//! volume fraction of 0.3, a step of one correction and the measurement, repeated on the same
//! initial state; it prints a digest of the final states (the same for every thread count
//! and storage) and the median and fastest step.
//!
//! `cargo run --release --example pairs_profile -- RUNS THREADS PARTS CORRECTIONS PLAIN`
//! (defaults 20, 0 (the serial `pairs::step`), 8, 1, 0; `PLAIN` 1: storage without the table
//! of positions). The step runs inside `#[inline(never)] fn step`, so that
//!
//! ```text
//! valgrind --tool=callgrind --toggle-collect='*pairs_profile*step*' \
//!     target/release/examples/pairs_profile 2
//! perf record -e cpu-clock target/release/examples/pairs_profile 40
//! ```
//!
//! count the step's instructions only, or sample its time.

use glam::Vec3;
use pentagrid::pairs::{self, HeapPairStorage, PairScratch, PairSettings};
use pentagrid::Particles;
use pentagrid_scenarios::scenario::Rng;
use pentagrid_std::pairs::ParallelPairs;
use std::time::Instant;

const N: usize = 100_000;
const R: f32 = 0.05;
const SIDE: f32 = 5.6;

/// Storage without the table of positions: starts, order, scratch.
type Plain = (Vec<u32>, Vec<u32>, Vec<PairScratch>);

#[inline(never)]
fn step(
    p: &mut [Vec3],
    v: &mut [Vec3],
    settings: &PairSettings,
    heap: &mut HeapPairStorage,
    plain: &mut Option<Plain>,
    threads: Option<(&rayon::ThreadPool, &mut ParallelPairs)>,
) -> u64 {
    let mut parts = Particles::new(p, v).unwrap().with_radius(R).unwrap();
    let mut storage = match plain {
        Some((a, b, c)) => pairs::PairStorage::new(a, b, c),
        None => heap.as_storage(),
    };
    let s = match threads {
        None => pairs::step(&mut parts, settings, &mut storage),
        Some((pool, runner)) => {
            pool.install(|| pentagrid_std::pairs::step(&mut parts, settings, &mut storage, runner))
        }
    };
    s.unwrap().contacts
}

fn main() {
    let mut rng = Rng::new(100);
    let p0: Vec<Vec3> = (0..N)
        .map(|_| {
            Vec3::new(
                rng.range(0.0, SIDE),
                rng.range(0.0, SIDE),
                rng.range(0.0, SIDE),
            )
        })
        .collect();
    let v0: Vec<Vec3> = (0..N)
        .map(|_| Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0)))
        .collect();
    let arg = |k: usize, d: usize| {
        std::env::args()
            .nth(k)
            .map_or(d, |a| a.parse().expect("a number"))
    };
    let (runs, threads, parts, corrections) = (arg(1, 20), arg(2, 0), arg(3, 8), arg(4, 1));
    let mut plain = (arg(5, 0) == 1).then(|| {
        (
            vec![0u32; 64 * 64 * 64 + 1],
            vec![0u32; N],
            vec![PairScratch::EMPTY; N],
        )
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .unwrap();
    let mut runner = ParallelPairs::new(parts);
    let mut heap = HeapPairStorage::new(64 * 64 * 64, N);
    let settings = PairSettings::new(0.5, 0.3)
        .unwrap()
        .with_iterations(corrections as u32);
    let (mut digest, mut times) = (0u64, Vec::new());
    for _ in 0..runs {
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let t = Instant::now();
        let threads = (threads > 0).then_some((&pool, &mut runner));
        digest = digest.wrapping_add(step(
            &mut p, &mut v, &settings, &mut heap, &mut plain, threads,
        ));
        times.push(t.elapsed().as_secs_f64() * 1e3);
        for x in p.iter().chain(v.iter()) {
            for c in x.to_array() {
                digest = digest.wrapping_mul(31).wrapping_add(u64::from(c.to_bits()));
            }
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "digest {digest:016x} median {:.2} ms fastest {:.2} ms ({runs} runs, {} threads, {parts} parts)",
        times[times.len() / 2],
        times[0],
        threads.max(1)
    );
}
