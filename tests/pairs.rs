//! Particle–particle collisions ([`pentagrid::pairs`]) against brute force, with their figures:
//!
//! - **the same contacts as an O(N²) check** on 5,000 particles with per-particle radii
//!   (every overlapping pair found, none invented, the same overlaps to the bit);
//! - **no pair deeper than the tolerance** after a step with enough corrections;
//! - **momentum** conserved to rounding by the elastic response with friction;
//! - **the same bits** across runs, bucket counts and cell-list capacities (a tiny one
//!   overflows: counted, and the bits are those of roomy storage), and masks;
//! - **the extremes**: radius 0, every particle at one point, NaN and infinite positions and
//!   velocities (left alone, counted, no panic), bad settings and short storage (errors,
//!   nothing changed).

use glam::Vec3;
use pentagrid::pairs::{self, HeapPairStorage, PairError, PairSettings, PairStats};
use pentagrid::Particles;
use pentagrid_scenarios::scenario::Rng;

/// `n` particles uniform in a cube of side `side`, velocities in `[-speed, speed]³`, radii in
/// `[r0, r1]`.
fn cloud(seed: u64, n: usize, side: f32, speed: f32, r: (f32, f32)) -> Cloud {
    let mut rng = Rng::new(seed);
    let mut c = Cloud::default();
    for _ in 0..n {
        c.p.push(Vec3::new(
            rng.range(0.0, side),
            rng.range(0.0, side),
            rng.range(0.0, side),
        ));
        c.v.push(Vec3::new(
            rng.symmetric(speed),
            rng.symmetric(speed),
            rng.symmetric(speed),
        ));
        c.r.push(rng.range(r.0, r.1));
    }
    c
}

#[derive(Clone, Default, PartialEq, Debug)]
struct Cloud {
    p: Vec<Vec3>,
    v: Vec<Vec3>,
    r: Vec<f32>,
}

impl Cloud {
    fn step(&mut self, settings: &PairSettings, storage: &mut HeapPairStorage) -> PairStats {
        let mut parts = Particles::new(&mut self.p, &mut self.v)
            .unwrap()
            .with_radii(&self.r)
            .unwrap();
        let s = pairs::step(&mut parts, settings, &mut storage.as_storage()).unwrap();
        assert_eq!(s.accounted(), s.particles);
        s
    }

    fn bits(&self) -> Vec<u32> {
        self.p
            .iter()
            .chain(self.v.iter())
            .flat_map(|v| v.to_array().map(f32::to_bits))
            .collect()
    }
}

/// Every pair in contact, by brute force, with its overlap (the same `f32` expressions).
fn brute(c: &Cloud) -> Vec<(usize, usize, f32)> {
    let mut out = Vec::new();
    for i in 0..c.p.len() {
        for j in i + 1..c.p.len() {
            let d = c.p[j] - c.p[i];
            let d2 = d.dot(d);
            let rs = c.r[i] + c.r[j];
            if d2 < rs * rs {
                out.push((i, j, rs - d2.sqrt()));
            }
        }
    }
    out
}

fn found(c: &mut Cloud, storage: &mut HeapPairStorage) -> (Vec<(usize, usize, f32)>, PairStats) {
    let mut out = Vec::new();
    let s = {
        let mut parts = Particles::new(&mut c.p, &mut c.v)
            .unwrap()
            .with_radii(&c.r)
            .unwrap();
        pairs::contacts(
            &mut parts,
            None,
            &PairSettings::new(0.0, 0.0).unwrap(),
            &mut storage.as_storage(),
            |i, j, o| out.push((i, j, o)),
        )
        .unwrap()
    };
    out.sort_by_key(|&(i, j, _)| (i, j));
    (out, s)
}

#[test]
fn the_same_contacts_as_brute_force() {
    // 5,000 balls of radius 0.02 to 0.06 in a cube of side 2: 3,581 contacts.
    let mut c = cloud(1, 5000, 2.0, 1.0, (0.02, 0.06));
    let expected = brute(&c);
    for (buckets, listed) in [(100_000, 5000), (5000, 5000), (64, 5000), (4096, 300)] {
        let mut storage = HeapPairStorage::with_capacity(buckets, listed, 5000);
        let before = c.clone();
        let (got, s) = found(&mut c, &mut storage);
        assert_eq!(c, before, "contacts() changes nothing");
        assert_eq!(
            got.len(),
            expected.len(),
            "{buckets} buckets, {listed} listed"
        );
        for (g, e) in got.iter().zip(&expected) {
            assert_eq!((g.0, g.1, g.2.to_bits()), (e.0, e.1, e.2.to_bits()));
        }
        assert_eq!(s.contacts, expected.len() as u64);
        assert_eq!(s.overflow, 5000 - listed as u64);
        println!(
            "{buckets} buckets, {listed} listed: {} contacts (brute force {}), {} distance tests \
             ({:.1} per particle), overflow {}",
            got.len(),
            expected.len(),
            s.pairs_tested,
            s.pairs_tested as f64 / 5000.0,
            s.overflow
        );
    }
    assert!(expected.len() > 3000, "{}", expected.len());
}

#[test]
fn no_pair_deeper_than_the_tolerance() {
    // A cloud at a volume fraction of about 0.2, resolved to 1% of the smallest radius.
    let tolerance = 0.0002;
    let settings = PairSettings::new(0.0, 0.2)
        .unwrap()
        .with_iterations(200)
        .with_tolerance(tolerance)
        .unwrap();
    let mut c = cloud(2, 5000, 1.6, 0.5, (0.02, 0.05));
    let mut storage = HeapPairStorage::new(20_000, 5000);
    let s = c.step(&settings, &mut storage);
    println!(
        "5,000 particles: {} contacts, deepest overlap {:.5} before; after {} corrections \
         {} contacts, deepest {:.6}, mean {:.6} (tolerance {tolerance})",
        s.contacts,
        s.max_overlap_before,
        s.corrections,
        s.contacts_after,
        s.max_overlap,
        s.mean_overlap
    );
    assert!(s.max_overlap <= tolerance, "{s:?}");
    assert!(s.corrections < 200);
    // The stats are the state's: brute force agrees.
    let left = brute(&c);
    let deepest = left.iter().map(|e| e.2).fold(0.0f32, f32::max);
    assert_eq!(deepest.to_bits(), s.max_overlap.to_bits());
    assert_eq!(left.len() as u64, s.contacts_after);
    // Four corrections already resolve most of it.
    let mut c4 = cloud(2, 5000, 1.6, 0.5, (0.02, 0.05));
    let s4 = c4.step(&PairSettings::new(0.0, 0.2).unwrap(), &mut storage);
    println!(
        "with the default 4 corrections: deepest {:.5}, mean {:.6}",
        s4.max_overlap, s4.mean_overlap
    );
    assert!(s4.max_overlap < s.max_overlap_before);
}

fn momentum(v: &[Vec3]) -> [f64; 3] {
    let mut m = [0.0f64; 3];
    for v in v {
        for k in 0..3 {
            m[k] += f64::from(v[k]);
        }
    }
    m
}

#[test]
fn momentum_is_conserved_to_rounding() {
    for (e, mu) in [(1.0, 0.0), (1.0, 0.5), (0.3, 0.3)] {
        let settings = PairSettings::new(e, mu).unwrap().with_iterations(8);
        let mut c = cloud(3, 5000, 2.0, 3.0, (0.02, 0.06));
        let before = momentum(&c.v);
        let speed: f64 = c.v.iter().map(|v| f64::from(v.length())).sum();
        let s = c.step(&settings, &mut HeapPairStorage::new(10_000, 5000));
        let after = momentum(&c.v);
        // One f32 rounding per particle, component and correction: at most half an ulp of
        // the particle's speed each (the sums themselves cancel exactly).
        let bound = speed * f64::from(s.corrections) * f64::from(f32::EPSILON);
        let drift = (0..3)
            .map(|k| (after[k] - before[k]).abs())
            .fold(0.0, f64::max);
        println!(
            "e = {e}, mu = {mu}: {} contacts, momentum drift {drift:.3e} (sum of speeds \
             {speed:.0}, bound {bound:.3e})",
            s.contacts
        );
        assert!(drift <= bound, "{drift} > {bound}");
        assert!(s.contacts > 1000);
    }
    // Two balls head on, elastic: they swap velocities exactly.
    let mut p = [Vec3::ZERO, Vec3::new(0.15, 0.0, 0.0)];
    let mut v = [Vec3::new(2.0, 0.0, 0.0), Vec3::new(-1.0, 0.0, 0.0)];
    pairs::step(
        &mut Particles::new(&mut p, &mut v)
            .unwrap()
            .with_radius(0.1)
            .unwrap(),
        &PairSettings::new(1.0, 0.0).unwrap(),
        &mut HeapPairStorage::new(64, 2).as_storage(),
    )
    .unwrap();
    assert_eq!(v, [Vec3::new(-1.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)]);
    assert!(
        (p[1].x - p[0].x - 0.2).abs() < 1e-6 && (p[0].x + 0.025).abs() < 1e-6,
        "{p:?}"
    );
}

#[test]
fn the_same_bits_whatever_the_storage() {
    let settings = PairSettings::new(0.5, 0.3).unwrap().with_iterations(6);
    let start = cloud(4, 5000, 1.5, 1.0, (0.02, 0.05));
    let run = |buckets: usize, listed: usize, cell: f32| {
        let mut c = start.clone();
        let mut storage = HeapPairStorage::with_capacity(buckets, listed, 5000);
        let mut stats = Vec::new();
        for _ in 0..5 {
            stats.push(c.step(&settings.with_cell_size(cell), &mut storage));
        }
        (c.bits(), stats)
    };
    let (roomy, roomy_stats) = run(100_000, 5000, 0.0);
    assert_eq!(run(100_000, 5000, 0.0).0, roomy, "two runs");
    for (buckets, listed, cell) in [
        (64, 5000, 0.0),
        (3000, 5000, 0.35),
        (8000, 64, 0.0),
        (64, 0, 0.0),
    ] {
        let (bits, stats) = run(buckets, listed, cell);
        assert_eq!(
            bits, roomy,
            "{buckets} buckets, {listed} listed, cell {cell}"
        );
        for (s, r) in stats.iter().zip(&roomy_stats) {
            assert_eq!(s.overflow, 5000 - listed as u64);
            assert_eq!(
                (
                    s.contacts,
                    s.contacts_after,
                    s.corrections,
                    s.max_overlap.to_bits()
                ),
                (
                    r.contacts,
                    r.contacts_after,
                    r.corrections,
                    r.max_overlap.to_bits()
                )
            );
        }
        println!(
            "{buckets} buckets, {listed} listed, cell {cell}: the same bits, overflow {}, \
             {} distance tests in the first step (roomy: {})",
            stats[0].overflow, stats[0].pairs_tested, roomy_stats[0].pairs_tested
        );
    }
}

#[test]
fn masks_decide_which_pairs() {
    let start = cloud(5, 2000, 1.0, 1.0, (0.03, 0.05));
    let masks: Vec<u32> = (0..2000).map(|i| [0b01, 0b10, 0b11][i % 3]).collect();
    let mut c = start.clone();
    let mut got = Vec::new();
    pairs::contacts(
        &mut Particles::new(&mut c.p, &mut c.v)
            .unwrap()
            .with_radii(&c.r)
            .unwrap(),
        Some(&masks),
        &PairSettings::new(0.0, 0.0).unwrap(),
        &mut HeapPairStorage::new(4096, 2000).as_storage(),
        |i, j, _| got.push((i, j)),
    )
    .unwrap();
    got.sort_unstable();
    let expected: Vec<(usize, usize)> = brute(&start)
        .into_iter()
        .filter(|&(i, j, _)| masks[i] & masks[j] != 0)
        .map(|(i, j, _)| (i, j))
        .collect();
    assert_eq!(got, expected);
    assert!(got
        .iter()
        .all(|&(i, j)| i % 3 == 2 || j % 3 == 2 || i % 3 == j % 3));
    // Groups 0 and 1 alone pass through each other: stepping the masked set leaves a pair
    // of different groups' particles as it was if neither touches a third.
    let mut m = start.clone();
    let s = pairs::step_masked(
        &mut Particles::new(&mut m.p, &mut m.v)
            .unwrap()
            .with_radii(&m.r)
            .unwrap(),
        &masks,
        &PairSettings::new(0.5, 0.1).unwrap(),
        &mut HeapPairStorage::new(4096, 2000).as_storage(),
    )
    .unwrap();
    assert_eq!(s.contacts, expected.len() as u64);
    let wrong = pairs::step_masked(
        &mut Particles::new(&mut m.p, &mut m.v).unwrap(),
        &masks[1..],
        &PairSettings::new(0.5, 0.1).unwrap(),
        &mut HeapPairStorage::new(4096, 2000).as_storage(),
    );
    assert_eq!(wrong, Err(PairError::LengthMismatch));
}

#[test]
fn the_extremes() {
    let settings = PairSettings::new(0.5, 0.5).unwrap().with_iterations(10);
    let mut storage = HeapPairStorage::new(1000, 100);
    // Radius 0: points touch nothing.
    let mut c = cloud(6, 100, 0.01, 1.0, (0.0, 0.0));
    c.p[1] = c.p[0];
    let before = c.clone();
    let s = c.step(&settings, &mut storage);
    assert_eq!((s.contacts, s.scans), (0, 1));
    assert_eq!(c, before);
    // Every particle at one point: pushed apart along +x, deterministically, no NaN.
    let mut one = Cloud {
        p: vec![Vec3::splat(1.0); 100],
        v: vec![Vec3::ZERO; 100],
        r: vec![0.1; 100],
    };
    let s = one.step(&settings, &mut storage);
    assert_eq!(s.contacts, 100 * 99 / 2);
    assert!(one.p.iter().chain(&one.v).all(|v| v.is_finite()));
    assert!(one.p.iter().all(|p| p.y == 1.0 && p.z == 1.0));
    assert!(s.max_overlap < s.max_overlap_before, "{s:?}");
    let mut again = Cloud {
        p: vec![Vec3::splat(1.0); 100],
        v: vec![Vec3::ZERO; 100],
        r: vec![0.1; 100],
    };
    again.step(&settings, &mut storage);
    assert_eq!(again.bits(), one.bits());
    println!(
        "100 particles at one point: {} contacts, deepest overlap {} -> {:.4} after {} corrections",
        s.contacts, s.max_overlap_before, s.max_overlap, s.corrections
    );
    // NaN and infinities: left alone, counted, no contact; the others are stepped as
    // without them.
    let mut bad = cloud(7, 100, 0.5, 1.0, (0.05, 0.05));
    let mut clean = bad.clone();
    let poison = [
        (0, Vec3::new(f32::NAN, 0.2, 0.2), Vec3::ZERO),
        (1, Vec3::splat(f32::INFINITY), Vec3::ZERO),
        (2, Vec3::splat(0.25), Vec3::new(f32::NEG_INFINITY, 0.0, 0.0)),
        (3, Vec3::splat(0.25), Vec3::new(0.0, f32::NAN, 0.0)),
        (4, Vec3::splat(f32::MAX), Vec3::splat(f32::MAX)),
    ];
    for &(i, p, v) in &poison {
        bad.p[i] = p;
        bad.v[i] = v;
    }
    let keep = bad.clone();
    let s = bad.step(&settings, &mut storage);
    assert_eq!(s.skipped, 4);
    for &(i, ..) in &poison[..4] {
        assert_eq!(
            bad.p[i].to_array().map(f32::to_bits),
            keep.p[i].to_array().map(f32::to_bits)
        );
        assert_eq!(
            bad.v[i].to_array().map(f32::to_bits),
            keep.v[i].to_array().map(f32::to_bits)
        );
    }
    // Removing the poisoned ones (moved far away, at rest) gives the same bits for the rest.
    for (i, _, _) in &poison[..4] {
        clean.p[*i] = Vec3::splat(1.0e6 + *i as f32 * 10.0);
        clean.v[*i] = Vec3::ZERO;
    }
    clean.p[4] = Vec3::splat(f32::MAX);
    clean.v[4] = Vec3::splat(f32::MAX);
    clean.step(&settings, &mut storage);
    assert_eq!(clean.p[5..], bad.p[5..]);
    assert_eq!(clean.v[5..], bad.v[5..]);
    // Errors, nothing changed.
    let mut e = cloud(8, 100, 0.5, 1.0, (0.05, 0.05));
    let keep = e.clone();
    let mut parts = Particles::new(&mut e.p, &mut e.v)
        .unwrap()
        .with_radii(&e.r)
        .unwrap();
    let step = |parts: &mut Particles<'_>, settings: &PairSettings, s: &mut HeapPairStorage| {
        pairs::step(parts, settings, &mut s.as_storage())
    };
    assert_eq!(
        step(&mut parts, &settings, &mut HeapPairStorage::new(1000, 99)),
        Err(PairError::StorageTooSmall)
    );
    assert_eq!(
        step(&mut parts, &settings.with_cell_size(0.09), &mut storage),
        Err(PairError::InvalidCellSize)
    );
    assert_eq!(
        step(&mut parts, &settings.with_cell_size(f32::NAN), &mut storage),
        Err(PairError::InvalidCellSize)
    );
    let mut short = [0u32; 64];
    let (mut order, mut scratch) = ([0u32; 100], [pairs::PairScratch::EMPTY; 100]);
    assert_eq!(
        pairs::step(
            &mut parts,
            &settings,
            &mut pairs::PairStorage::new(&mut short, &mut order, &mut scratch)
        ),
        Err(PairError::StorageTooSmall)
    );
    assert_eq!(e, keep);
    assert_eq!(
        PairSettings::new(0.5, 0.5).unwrap().with_tolerance(-1.0),
        Err(PairError::InvalidTolerance)
    );
    assert_eq!(
        PairSettings::new(f32::NAN, 0.5),
        Err(PairError::InvalidRestitution)
    );
    assert_eq!(
        PairSettings::new(0.5, -0.1),
        Err(PairError::InvalidFriction)
    );
}

#[test]
fn fixed_storage_without_the_heap() {
    let mut storage = pentagrid::FixedPairStorage::<513, 200>::new();
    let mut c = cloud(9, 200, 0.6, 1.0, (0.03, 0.03));
    let mut d = c.clone();
    let s = pairs::step(
        &mut Particles::new(&mut c.p, &mut c.v)
            .unwrap()
            .with_radius(0.03)
            .unwrap(),
        &PairSettings::new(0.2, 0.2).unwrap(),
        &mut storage.as_storage(),
    )
    .unwrap();
    assert_eq!(storage.as_storage().buckets_per_axis(), 8);
    d.step(
        &PairSettings::new(0.2, 0.2).unwrap(),
        &mut HeapPairStorage::new(100_000, 200),
    );
    assert_eq!(c.bits(), d.bits());
    assert!(s.contacts > 0);
}

#[test]
fn push_outs_as_velocities() {
    // Contacts between the positions a step ahead; the pushes go into the velocities, and a
    // step of `dt` after enough corrections leaves no pair deeper than the tolerance.
    let dt = 1.0 / 60.0;
    let settings = PairSettings::new(0.0, 0.2)
        .unwrap()
        .with_iterations(200)
        .with_tolerance(0.0002)
        .unwrap()
        .with_push_velocity(dt)
        .unwrap();
    let mut c = cloud(10, 5000, 1.6, 0.5, (0.02, 0.05));
    let before = c.p.clone();
    let s = c.step(&settings, &mut HeapPairStorage::new(20_000, 5000));
    assert_eq!(c.p, before, "positions untouched");
    for (p, v) in c.p.iter_mut().zip(&c.v) {
        *p += *v * dt;
    }
    let deepest = brute(&c).iter().map(|e| e.2).fold(0.0f32, f32::max);
    println!(
        "push-outs as velocities: {} contacts a step ahead, deepest {:.5}; after {} corrections \
         and the move, deepest {deepest:.6}",
        s.contacts, s.max_overlap_before, s.corrections
    );
    assert!(s.max_overlap <= 0.0002);
    // Moving by `v dt` outside the step rounds differently from the prediction by a few ulps.
    assert!(deepest <= 0.0002 + 1e-5, "{deepest}");
    assert_eq!(
        PairSettings::new(0.0, 0.0).unwrap().with_push_velocity(0.0),
        Err(PairError::InvalidDt)
    );
}

#[test]
fn the_density_approximation() {
    use pentagrid::pairs::{density_step, DensitySettings};
    let settings = DensitySettings::new(0.5, 0.3).unwrap();
    let run = |buckets: usize| {
        let mut c = cloud(11, 5000, 1.2, 1.0, (0.03, 0.03));
        c.p[7] = Vec3::NAN;
        let m0 = momentum(&c.v);
        let s = density_step(
            &mut Particles::new(&mut c.p, &mut c.v)
                .unwrap()
                .with_radius(0.03)
                .unwrap(),
            &settings,
            &mut HeapPairStorage::new(buckets, 5000).as_storage(),
        )
        .unwrap();
        assert_eq!(s.accounted(), 5000);
        assert_eq!(s.skipped, 1);
        (c, s, m0)
    };
    let (c, s, m0) = run(1 << 15);
    let (again, ..) = run(1 << 15);
    assert_eq!(c.bits(), again.bits(), "the same bits run to run");
    let m1 = momentum(&c.v);
    let drift = (0..3).map(|k| (m1[k] - m0[k]).abs()).fold(0.0, f64::max);
    println!(
        "density: {} of {} cells dense ({} particles), densest {:.3}, momentum drift {drift:.3e}",
        s.dense_cells, s.cells, s.dense_particles, s.max_packing
    );
    assert!(s.dense_cells > 0 && drift < 1e-3);
    assert!(c.p[7].is_nan());
    assert_eq!(
        DensitySettings::new(0.5, 0.0),
        Err(PairError::InvalidPacking)
    );
}

#[test]
fn threads_give_the_same_bits() {
    use pentagrid_std::pairs::ParallelPairs;
    let dt = 1.0 / 60.0;
    let cases = [
        (
            "positions",
            PairSettings::new(0.5, 0.3).unwrap().with_iterations(6),
        ),
        (
            "velocities",
            PairSettings::new(0.2, 0.4)
                .unwrap()
                .with_iterations(4)
                .with_push_velocity(dt)
                .unwrap(),
        ),
    ];
    for (name, settings) in cases {
        for listed in [5000, 4000] {
            let start = cloud(12, 5000, 1.5, 1.0, (0.02, 0.05));
            let mut serial = start.clone();
            let mut storage = HeapPairStorage::with_capacity(1 << 15, listed, 5000);
            let mut want = Vec::new();
            for _ in 0..3 {
                want.push(serial.step(&settings, &mut storage));
            }
            for (threads, parts) in [(1, 1), (2, 2), (2, 7), (3, 3), (8, 8), (8, 33)] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let mut c = start.clone();
                let mut runner = ParallelPairs::new(parts);
                for (k, w) in want.iter().enumerate() {
                    let s = pool.install(|| {
                        pentagrid_std::pairs::step(
                            &mut Particles::new(&mut c.p, &mut c.v)
                                .unwrap()
                                .with_radii(&c.r)
                                .unwrap(),
                            &settings,
                            &mut storage.as_storage(),
                            &mut runner,
                        )
                        .unwrap()
                    });
                    assert_eq!(
                        (s.pairs_tested, s.contacts, s.contacts_after, s.corrections),
                        (w.pairs_tested, w.contacts, w.contacts_after, w.corrections),
                        "{name}, {threads} threads, {parts} parts, step {k}"
                    );
                    assert_eq!(s.max_overlap.to_bits(), w.max_overlap.to_bits());
                    assert_eq!(s.mean_overlap.to_bits(), w.mean_overlap.to_bits());
                }
                assert_eq!(
                    c.bits(),
                    serial.bits(),
                    "{name}, {threads} threads, {parts} parts, {listed} listed"
                );
            }
            println!(
                "{name}, {listed} listed: 1, 2, 3 and 8 threads (1 to 33 parts) give the serial \
                 bits and counters ({} contacts in the first step)",
                want[0].contacts
            );
        }
    }
}
