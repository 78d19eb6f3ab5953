//! Grains poured into a box onto a moving paddle: particle–particle collisions
//! ([`pentagrid::pairs`]) and the scene in one frame.
//!
//! A spout pours 8,000 grains of radius 0.04 (20 per step) into an inverted box (the container
//! `Inverted<Cuboid>`, 2 × 3 × 2) onto a kinematic paddle that sweeps back and forth along x;
//! a trigger box near the floor counts the grains that enter it (events, no response). Each
//! frame is:
//!
//! 1. gravity on every grain;
//! 2. [`pairs::step`] with push-outs as velocities over the frame's `dt`
//!    ([`PairSettings::with_push_velocity`]: contacts between the positions predicted a step
//!    ahead, 8 corrections);
//! 3. the scene step ([`reference::step_with`]: the container, the trigger and the
//!    paddle), which moves the grains with its collision tests, so that no push carries a
//!    grain through a wall;
//! 4. the paddle advances.
//!
//! It ends with one line:
//! `summary: steps=N particles=N pair_contacts=N max_overlap=X.XXXX trigger_events=N escaped=N ms_per_step=X.XX`
//! — `pair_contacts` summed over the frames (the first scan of each pair step),
//! `max_overlap` the deepest overlap any pair step left (world units, at the predicted
//! positions), `trigger_events` the trigger entries, `escaped` the grains whose centre ended
//! outside the box, `ms_per_step` the wall time of a whole frame.
//!
//! `cargo run --release --example grains`

use glam::{Quat, Vec3};
use pentagrid::pairs::{self, HeapPairStorage, PairSettings};
use pentagrid::shape::{Cuboid, Inverted};
use pentagrid::Settings;
use pentagrid::{reference, Collider, EventSink, Fate, HitEvent, Kinematic, Particles, Response};
use std::time::Instant;

const GRAINS: usize = 8000;
const PER_STEP: usize = 20;
const STEPS: usize = 600;
const RADIUS: f32 = 0.04;
const DT: f32 = 1.0 / 60.0;

/// Counts trigger entries.
#[derive(Default)]
struct Entries(u64);

impl EventSink for Entries {
    fn hit(&mut self, e: HitEvent) {
        if e.fate == Fate::Passed {
            self.0 += 1;
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (lo, hi) = (Vec3::ZERO, Vec3::new(2.0, 3.0, 2.0));
    let scene = (
        [Collider::new(
            Inverted::new(Cuboid::from_corners(lo, hi)?),
            Response::new(0.2, 0.4)?,
        )],
        [Collider::new(
            Cuboid::from_corners(Vec3::new(1.4, 0.0, 1.4), Vec3::new(2.0, 0.4, 2.0))?,
            Response::trigger(),
        )],
    );
    let mut paddle = [Kinematic::new(
        Cuboid::new(Vec3::ZERO, Vec3::new(0.5, 0.05, 0.9))?,
        Response::new(0.3, 0.2)?,
        Vec3::new(1.0, 0.8, 1.0),
        Quat::IDENTITY,
    )?];
    let settings = PairSettings::new(0.1, 0.3)?
        .with_iterations(8)
        .with_push_velocity(DT)?;
    let mut storage = HeapPairStorage::new(GRAINS, GRAINS);
    let (mut pos, mut vel) = (Vec::with_capacity(GRAINS), Vec::with_capacity(GRAINS));
    let mut rng = pentagrid_scenarios::scenario::Rng::new(15);
    let gravity = Vec3::new(0.0, -9.81, 0.0);
    let (mut contacts, mut max_overlap, mut entries) = (0u64, 0.0f32, Entries::default());
    let start = Instant::now();
    for step in 0..STEPS {
        // The spout: a disc of radius 0.25 above the paddle's middle, poured downwards.
        for _ in 0..PER_STEP {
            if pos.len() == GRAINS {
                break;
            }
            let (a, r) = (
                rng.range(0.0, std::f32::consts::TAU),
                0.25 * rng.unit().sqrt(),
            );
            pos.push(Vec3::new(
                1.0 + r * libm::cosf(a),
                2.5 + rng.range(0.0, 0.4),
                1.0 + r * libm::sinf(a),
            ));
            vel.push(Vec3::new(0.0, -2.0, 0.0));
        }
        // The paddle sweeps along x, 0.35 either side of the middle, period 4 s.
        let t = step as f32 * DT;
        let sweep =
            0.35 * std::f32::consts::FRAC_PI_2 * libm::cosf(std::f32::consts::FRAC_PI_2 * t);
        paddle[0].set_velocity(Vec3::new(sweep, 0.0, 0.0), Vec3::ZERO)?;
        vel.iter_mut().for_each(|v| *v += gravity * DT);
        let mut parts = Particles::new(&mut pos, &mut vel)?.with_radius(RADIUS)?;
        let s = pairs::step(&mut parts, &settings, &mut storage.as_storage())?;
        assert_eq!(s.accounted(), s.particles);
        contacts += s.contacts;
        max_overlap = max_overlap.max(s.max_overlap);
        reference::step_with(
            &scene,
            &paddle,
            &mut parts,
            DT,
            &Settings::default(),
            &(),
            &mut entries,
        )?;
        paddle[0].advance(DT)?;
        if step % 100 == 99 {
            println!(
                "step {:>3}: {:>5} grains, {:>5} contacts, deepest overlap {:.4} after {} corrections",
                step + 1,
                s.particles,
                s.contacts,
                s.max_overlap,
                s.corrections
            );
        }
    }
    let ms = start.elapsed().as_secs_f64() * 1000.0 / STEPS as f64;
    let escaped = pos
        .iter()
        .filter(|p| !(p.cmpge(lo).all() && p.cmple(hi).all()))
        .count();
    println!(
        "summary: steps={STEPS} particles={} pair_contacts={contacts} max_overlap={max_overlap:.4} trigger_events={} escaped={escaped} ms_per_step={ms:.2}",
        pos.len(),
        entries.0
    );
    Ok(())
}
