//! 100,000 balls self-colliding in a box: [`pentagrid::pairs`] against a plain uniform-grid
//! spatial hash written the usual way, in one run, single thread (and pentagrid on two
//! threads too), then the density approximation's error against exact pairs.
//!
//! The baseline is what a competent user writes: every particle's cell key (the cell's three
//! coordinates packed in a `u64`) with its index in a `Vec<(u64, u32)>`, `sort_unstable`,
//! then for each particle its 27 neighbour cells found by binary search (or through a
//! `HashMap` of each cell's range, std's hasher) and the pairs `i < j` tested, the push-out and the impulse applied in place (Gauss–Seidel, `f32`). Both sides
//! run the same work per frame: one correction scan and one measuring scan (the cell lists
//! rebuilt for each), the same contacts, the same response formulas.
//!
//! Two columns: finding the contacts (one scan, no response), and the step (a correction and
//! the measurement). Each figure is the median of 9 runs on the same initial state. The
//! two-thread row runs the same steps through `pentagrid_std::pairs` (8 parts; the same
//! contacts and overlaps, checked).
//!
//! `cargo run --release --example pairs_bench`

use glam::Vec3;
use pentagrid::pairs::{self, HeapPairStorage, PairSettings};
use pentagrid::Particles;
use pentagrid_scenarios::scenario::Rng;
use std::time::Instant;

const N: usize = 100_000;
const R: f32 = 0.05;
/// A cube of side 5.6: a volume fraction of 0.30.
const SIDE: f32 = 5.6;
const RUNS: usize = 9;

fn cloud() -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(100);
    let p = (0..N)
        .map(|_| {
            Vec3::new(
                rng.range(0.0, SIDE),
                rng.range(0.0, SIDE),
                rng.range(0.0, SIDE),
            )
        })
        .collect();
    let v = (0..N)
        .map(|_| Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0)))
        .collect();
    (p, v)
}

/// The usual spatial hash: sorted `(cell key, index)` pairs, cells found by binary search
/// or, with `map`, through a `HashMap` of each cell's range (std's hasher).
struct Baseline {
    keys: Vec<(u64, u32)>,
    map: Option<std::collections::HashMap<u64, (u32, u32)>>,
}

fn cell(x: f32, inv: f32) -> i64 {
    (x * inv).floor() as i64
}

fn key(c: (i64, i64, i64)) -> u64 {
    let m = (1u64 << 21) - 1;
    ((c.0 as u64 & m) << 42) | ((c.1 as u64 & m) << 21) | (c.2 as u64 & m)
}

impl Baseline {
    /// One scan; with `respond`, the push-out and impulse applied in place. Returns the
    /// contacts and the deepest overlap.
    fn scan(&mut self, p: &mut [Vec3], v: &mut [Vec3], respond: bool) -> (u64, f32) {
        let inv = 1.0 / (2.0 * R);
        self.keys.clear();
        for (i, x) in p.iter().enumerate() {
            self.keys.push((
                key((cell(x.x, inv), cell(x.y, inv), cell(x.z, inv))),
                i as u32,
            ));
        }
        self.keys.sort_unstable();
        if let Some(map) = &mut self.map {
            map.clear();
            let mut s = 0;
            while s < self.keys.len() {
                let k = self.keys[s].0;
                let e = s + self.keys[s..].partition_point(|&(kk, _)| kk == k);
                map.insert(k, (s as u32, e as u32));
                s = e;
            }
        }
        let (mut contacts, mut deepest) = (0u64, 0.0f32);
        let (e, mu) = (0.5f32, 0.3f32);
        for i in 0..p.len() {
            let x = p[i];
            let c = (cell(x.x, inv), cell(x.y, inv), cell(x.z, inv));
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let k = key((c.0 + dx, c.1 + dy, c.2 + dz));
                        let (lo, hi) = match &self.map {
                            Some(map) => match map.get(&k) {
                                Some(&(a, b)) => (a as usize, b as usize),
                                None => continue,
                            },
                            None => {
                                let lo = self.keys.partition_point(|&(kk, _)| kk < k);
                                (lo, lo + self.keys[lo..].partition_point(|&(kk, _)| kk == k))
                            }
                        };
                        for &(_, j) in &self.keys[lo..hi] {
                            let j = j as usize;
                            if j <= i {
                                continue;
                            }
                            let d = p[j] - p[i];
                            let d2 = d.dot(d);
                            if d2 >= (2.0 * R) * (2.0 * R) {
                                continue;
                            }
                            let dist = d2.sqrt();
                            let overlap = 2.0 * R - dist;
                            contacts += 1;
                            deepest = deepest.max(overlap);
                            if !respond {
                                continue;
                            }
                            let n = if dist > 0.0 { d / dist } else { Vec3::X };
                            p[i] -= n * (0.5 * overlap);
                            p[j] += n * (0.5 * overlap);
                            let vrel = v[j] - v[i];
                            let vn = vrel.dot(n);
                            if vn < 0.0 {
                                let jn = (1.0 + e) * 0.5 * -vn;
                                let mut dv = n * jn;
                                let vt = vrel - n * vn;
                                let t = vt.length();
                                if t > 0.0 {
                                    dv += vt * ((mu * jn).min(0.5 * t) / t);
                                }
                                v[i] -= dv;
                                v[j] += dv;
                            }
                        }
                    }
                }
            }
        }
        (contacts, deepest)
    }
}

/// Sum of the velocities (f64) and of the speeds.
fn momentum(v: &[Vec3]) -> (glam::DVec3, f64) {
    v.iter().fold((glam::DVec3::ZERO, 0.0), |(m, s), v| {
        (m + v.as_dvec3(), s + f64::from(v.length()))
    })
}

/// The density approximation against exact pairs on a dense cloud (volume fraction 0.5):
/// the overlaps each leaves (found exactly), the momentum drift and the time.
fn density() -> Result<(), Box<dyn std::error::Error>> {
    let side = 4.71;
    let mut rng = Rng::new(101);
    let p0: Vec<Vec3> = (0..N)
        .map(|_| {
            Vec3::new(
                rng.range(0.0, side),
                rng.range(0.0, side),
                rng.range(0.0, side),
            )
        })
        .collect();
    let v0: Vec<Vec3> = (0..N)
        .map(|_| Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0)))
        .collect();
    let mut storage = HeapPairStorage::new(64 * 64 * 64, N);
    let (m0, speeds) = momentum(&v0);
    println!();
    println!("the density approximation against exact pairs: {N} balls of radius {R} in a cube of side {side} (volume fraction 0.50), median of {RUNS}");
    println!("| mode | ms | contacts after | deepest overlap | mean overlap | momentum drift (of the sum of speeds) |");
    println!("|---|---|---|---|---|---|");
    let measure = |p: &mut Vec<Vec3>, v: &mut Vec<Vec3>, storage: &mut HeapPairStorage| {
        pairs::contacts(
            &mut Particles::new(p, v).unwrap().with_radius(R).unwrap(),
            None,
            &PairSettings::new(0.0, 0.0).unwrap(),
            &mut storage.as_storage(),
            |_, _, _| {},
        )
        .unwrap()
    };
    let (mut p, mut v) = (p0.clone(), v0.clone());
    let s = measure(&mut p, &mut v, &mut storage);
    println!(
        "| none (the state handed in) | - | {} | {:.4} | {:.5} | - |",
        s.contacts, s.max_overlap, s.mean_overlap
    );
    type Mode = Box<dyn Fn(&mut Vec<Vec3>, &mut Vec<Vec3>, &mut HeapPairStorage)>;
    let modes: Vec<(String, Mode)> = vec![
        (
            "exact, 1 correction".into(),
            Box::new(|p, v, st| {
                let s = PairSettings::new(0.5, 0.3).unwrap().with_iterations(1);
                pairs::step(
                    &mut Particles::new(p, v).unwrap().with_radius(R).unwrap(),
                    &s,
                    &mut st.as_storage(),
                )
                .unwrap();
            }),
        ),
        (
            "exact, 4 corrections".into(),
            Box::new(|p, v, st| {
                let s = PairSettings::new(0.5, 0.3).unwrap().with_iterations(4);
                pairs::step(
                    &mut Particles::new(p, v).unwrap().with_radius(R).unwrap(),
                    &s,
                    &mut st.as_storage(),
                )
                .unwrap();
            }),
        ),
        (
            "density, cells of 4r, phi_max 0.55".into(),
            Box::new(|p, v, st| {
                let s = pairs::DensitySettings::new(0.5, 0.55).unwrap();
                pairs::density_step(
                    &mut Particles::new(p, v).unwrap().with_radius(R).unwrap(),
                    &s,
                    &mut st.as_storage(),
                )
                .unwrap();
            }),
        ),
        (
            "density, cells of 4r, phi_max 0.30".into(),
            Box::new(|p, v, st| {
                let s = pairs::DensitySettings::new(0.5, 0.30).unwrap();
                pairs::density_step(
                    &mut Particles::new(p, v).unwrap().with_radius(R).unwrap(),
                    &s,
                    &mut st.as_storage(),
                )
                .unwrap();
            }),
        ),
    ];
    for (name, run) in &modes {
        let mut times = Vec::new();
        let (mut p, mut v) = (p0.clone(), v0.clone());
        for _ in 0..RUNS {
            (p, v) = (p0.clone(), v0.clone());
            let t = Instant::now();
            run(&mut p, &mut v, &mut storage);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let (m1, _) = momentum(&v);
        let s = measure(&mut p, &mut v, &mut storage);
        println!(
            "| {name} | {:.2} | {} | {:.4} | {:.5} | {:.2e} |",
            median(times),
            s.contacts,
            s.max_overlap,
            s.mean_overlap,
            (m1 - m0).length() / speeds
        );
    }
    Ok(())
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (p0, v0) = cloud();
    let mut storage = HeapPairStorage::new(64 * 64 * 64, N);
    let step = PairSettings::new(0.5, 0.3)?.with_iterations(1);
    println!(
        "{N} balls of radius {R} in a cube of side {SIDE} (64³ buckets, cells of {}), median of {RUNS}",
        2.0 * R
    );
    let mut baselines = [
        (
            "sort + binary search",
            Baseline {
                keys: Vec::with_capacity(N),
                map: None,
            },
        ),
        (
            "sort + HashMap of cell ranges",
            Baseline {
                keys: Vec::with_capacity(N),
                map: Some(std::collections::HashMap::with_capacity(N)),
            },
        ),
    ];
    let (mut find, mut stepped) = (Vec::new(), Vec::new());
    let (mut base_find, mut base_step) = (vec![Vec::new(); 2], vec![Vec::new(); 2]);
    let (mut find2, mut stepped2) = (Vec::new(), Vec::new());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let mut runner = pentagrid_std::pairs::ParallelPairs::new(8);
    let (mut contacts, mut after) = (0u64, 0.0f32);
    let mut base_after = [0.0f32; 2];
    for _ in 0..RUNS {
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let t = Instant::now();
        let s = pairs::contacts(
            &mut Particles::new(&mut p, &mut v)?.with_radius(R)?,
            None,
            &step,
            &mut storage.as_storage(),
            |_, _, _| {},
        )?;
        find.push(t.elapsed().as_secs_f64() * 1e3);
        contacts = s.contacts;
        let t = Instant::now();
        let s = pairs::step(
            &mut Particles::new(&mut p, &mut v)?.with_radius(R)?,
            &step,
            &mut storage.as_storage(),
        )?;
        stepped.push(t.elapsed().as_secs_f64() * 1e3);
        after = s.max_overlap;
        // Two threads: a measuring step (one scan) and the same step.
        let (mut p, mut v) = (p0.clone(), v0.clone());
        let measure = step.with_iterations(0);
        let t = Instant::now();
        let s2 = pool.install(|| {
            pentagrid_std::pairs::step(
                &mut Particles::new(&mut p, &mut v)
                    .unwrap()
                    .with_radius(R)
                    .unwrap(),
                &measure,
                &mut storage.as_storage(),
                &mut runner,
            )
        })?;
        find2.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(s2.contacts, contacts);
        let t = Instant::now();
        let s2 = pool.install(|| {
            pentagrid_std::pairs::step(
                &mut Particles::new(&mut p, &mut v)
                    .unwrap()
                    .with_radius(R)
                    .unwrap(),
                &step,
                &mut storage.as_storage(),
                &mut runner,
            )
        })?;
        stepped2.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(s2.max_overlap.to_bits(), after.to_bits());
        for (k, (_, b)) in baselines.iter_mut().enumerate() {
            let (mut p, mut v) = (p0.clone(), v0.clone());
            let t = Instant::now();
            let (c, _) = b.scan(&mut p, &mut v, false);
            base_find[k].push(t.elapsed().as_secs_f64() * 1e3);
            assert_eq!(c, contacts, "the same contacts");
            let t = Instant::now();
            b.scan(&mut p, &mut v, true);
            let (_, deepest) = b.scan(&mut p, &mut v, false);
            base_step[k].push(t.elapsed().as_secs_f64() * 1e3);
            base_after[k] = deepest;
        }
    }
    let (f, st) = (median(find), median(stepped));
    println!("{contacts} contacts; deepest overlap after the step: pentagrid {after:.4}, baselines {:.4} / {:.4}", base_after[0], base_after[1]);
    println!(
        "| what | find the contacts | ratio | step (a correction and the measurement) | ratio |"
    );
    println!("|---|---|---|---|---|");
    println!("| pentagrid::pairs | {f:.2} ms | 1.00x | {st:.2} ms | 1.00x |");
    let (f2, st2) = (median(find2), median(stepped2));
    println!(
        "| pentagrid::pairs, 2 threads (pentagrid_std::pairs, 8 parts) | {f2:.2} ms | {:.2}x | {st2:.2} ms | {:.2}x |",
        f / f2,
        st / st2
    );
    let mut worst = (f64::INFINITY, f64::INFINITY);
    for (k, (name, _)) in baselines.iter().enumerate() {
        let (bf, bs) = (median(base_find[k].clone()), median(base_step[k].clone()));
        println!(
            "| {name} | {bf:.2} ms | {:.2}x | {bs:.2} ms | {:.2}x |",
            bf / f,
            bs / st
        );
        worst = (worst.0.min(bf / f), worst.1.min(bs / st));
    }
    density()?;
    println!(
        "summary: particles={N} contacts={contacts} find_ms={f:.2} step_ms={st:.2} find_ms_2_threads={f2:.2} step_ms_2_threads={st2:.2} find_ratio={:.2} step_ratio={:.2}",
        worst.0, worst.1
    );
    Ok(())
}
