//! The Rust side of `ffi/run.sh`: the scene, grid and settings of the paper
//! (`pentagrid_scenarios::scenario::paper`) through the core directly, with the same particles,
//! gravity and steps as `ffi/c/paper.c`, printing the same line. The two digests are equal
//! when the C ABI computes the core's bits.
//!
//! ```sh
//! cargo run --release -p pentagrid-ffi --example paper_digest -- [N [S]]
//! ```

use glam::Vec3;
use pentagrid::{
    Conversion, EventBuffer, HitEvent, PaperStorage, Particles, Pipeline, Settings, Strategy,
};
use pentagrid_scenarios::scenario::paper;

/// SplitMix64, seeded as `ffi/c/paper.c`.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`, as the C side computes it.
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        let unit = (self.next_u64() >> 40) as f32 * (1.0 / 16_777_216.0);
        lo + (hi - lo) * unit
    }
}

/// FNV-1a 64 over each float's bits as 4 little-endian bytes.
fn fnv1a(mut h: u64, values: &[Vec3]) -> u64 {
    for v in values {
        for f in [v.x, v.y, v.z] {
            for b in f.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01B3);
            }
        }
    }
    h
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(20_000, |a| a.parse().expect("N: a count"));
    let steps: usize = args.next().map_or(40, |a| a.parse().expect("S: a count"));
    let dt = 0.1f32;
    let gravity_dt = 9.81f32 * 0.1;

    let scene = paper::scene();
    let mut storage = Box::new(PaperStorage::new());
    // The paper's method: sampled culling, every particle near an object through its cell.
    let settings = Settings::sampled(16, 0.1, 4)
        .expect("the paper's settings")
        .with_nearest_shortcut(false)
        .with_strategy(Strategy::Grid);
    let mut pipeline = Pipeline::new(
        paper::grid(Conversion::Precise),
        &scene,
        settings,
        storage.as_storage(),
    )
    .expect("the paper's pipeline");

    let mut rng = Rng(1997 ^ 0x5851_F42D_4C95_7F2D);
    let (mut pos, mut vel) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let (x, y, z) = (
            rng.range(-1.2, 1.2),
            rng.range(0.2, 0.4),
            rng.range(-1.2, 1.2),
        );
        let (vx, vy, vz) = (
            rng.range(-3.0, 3.0),
            rng.range(8.0, 12.0),
            rng.range(-3.0, 3.0),
        );
        pos.push(Vec3::new(x, y, z));
        vel.push(Vec3::new(vx, vy, vz));
    }

    let mut slots = vec![HitEvent::default(); 1024];
    let (mut hits, mut held, mut dropped) = (0u64, 0u64, 0u64);
    for _ in 0..steps {
        for v in &mut vel {
            v.y -= gravity_dt;
        }
        let mut events = EventBuffer::new(&mut slots);
        let mut particles = Particles::new(&mut pos, &mut vel).expect("equal lengths");
        let stats = pipeline
            .step_with(&mut particles, dt, &(), &mut events)
            .expect("a valid step");
        hits += stats.hits;
        held += events.len() as u64;
        dropped += events.dropped();
    }
    let digest = fnv1a(fnv1a(0xCBF2_9CE4_8422_2325, &pos), &vel);
    println!(
        "rust: steps={steps} particles={n} digest={digest:#018x} hits={hits} events={held} dropped={dropped}"
    );
}
