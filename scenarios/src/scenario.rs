//! Reference scenarios: deterministic particle emitters and the scenes they run in.
//!
//! Everything here is seeded and uses only the core's deterministic math, so a scenario
//! produces the same particles, bit for bit, on every run, platform and thread count.

use glam::Vec3;
use pentagrid::direction::{AngleFrame, Conversion, Spherical};
use pentagrid::scene::Scene;
use pentagrid::shape::{HalfSpace, Sphere};
use pentagrid::{Aabb, Collider, DirectionWindow, PaperGrid, Particles, Pipeline, Response};

/// A small, fast, seeded generator (SplitMix64). Deterministic across platforms.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    #[must_use]
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x5851_F42D_4C95_7F2D)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in `[-a, a)`.
    pub fn symmetric(&mut self, a: f32) -> f32 {
        self.range(-a, a)
    }
}

/// The paper's scene: a sphere above a ground plane (one object each).
pub type PaperScene = ([Collider<Sphere>; 1], [Collider<HalfSpace>; 1]);

/// Geometry of the paper experiment (world units are metres, time in seconds).
pub mod paper {
    use super::*;

    /// Sphere centre.
    pub const SPHERE_CENTER: Vec3 = Vec3::new(0.0, 7.0, 0.0);
    /// Sphere radius.
    pub const SPHERE_RADIUS: f32 = 2.5;
    /// Time step of one frame.
    pub const DT: f32 = 0.1;
    /// Particles emitted per frame.
    pub const PER_FRAME: usize = 5_000;
    /// Frames of the experiment.
    pub const FRAMES: usize = 40;
    /// Seed of the emitter.
    pub const SEED: u64 = 1997;

    /// The sphere and the ground plane `y = 0`.
    #[must_use]
    pub fn scene() -> PaperScene {
        let sphere = Sphere::new(SPHERE_CENTER, SPHERE_RADIUS).expect("valid sphere");
        let ground = HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("valid plane");
        let smoke = Response::new(0.3, 0.2).expect("valid response");
        (
            [Collider::new(sphere, smoke)],
            [Collider::new(ground, smoke)],
        )
    }

    /// World bounds of the grid: 24 x 24 x 24 m around the plume.
    #[must_use]
    pub fn bounds() -> Aabb {
        Aabb::new(Vec3::new(-12.0, -1.0, -12.0), Vec3::new(12.0, 23.0, 12.0))
    }

    /// The paper's 16^3 x 32x16 grid over [`bounds`], full sphere of directions with the base
    /// direction +Y (rising smoke) on the equator of the angle frame.
    #[must_use]
    pub fn grid(conversion: Conversion) -> PaperGrid {
        let window = DirectionWindow::full(Vec3::Y).expect("valid window");
        PaperGrid::new(bounds(), window, conversion).expect("valid grid")
    }

    /// The experiment's particles after `frames` frames, stepped by `pipeline` (the paper's
    /// grid or any other over the same scene): positions and velocities. Each frame perturbs
    /// the velocities, emits [`PER_FRAME`] particles and steps by [`DT`]; a step's error
    /// (none for a valid pipeline) leaves that frame's particles unstepped.
    pub fn state<
        S: Scene,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
    >(
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
        frames: usize,
    ) -> (Vec<Vec3>, Vec<Vec3>) {
        let mut plume = plume();
        let (mut p, mut v) = (Vec::new(), Vec::new());
        for _ in 0..frames {
            plume.perturb(&mut v);
            plume.emit(&mut p, &mut v);
            if let Ok(mut particles) = Particles::new(&mut p, &mut v) {
                let _ = pipeline.step(&mut particles, DT);
            }
        }
        (p, v)
    }

    /// The experiment's particles as the step of frame `frames` (from 1) receives them:
    /// `frames - 1` frames stepped by `pipeline`, then the last frame's perturbation and
    /// emission, unstepped; with every particle's carried angles ([`Plume::emit_carrying`],
    /// [`Plume::perturb_carrying`]), fresh for this step. Positions and velocities are
    /// those [`state`] steps in its last frame, bit for bit.
    pub fn staged<
        S: Scene,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
    >(
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV>,
        frames: usize,
    ) -> (Vec<Vec3>, Vec<Vec3>, Vec<Spherical>) {
        let mut plume = plume();
        let (mut p, mut v, mut a) = (Vec::new(), Vec::new(), Vec::new());
        for frame in 0..frames {
            plume.perturb_carrying(&mut v, &mut a);
            plume.emit_carrying(&mut p, &mut v, &mut a);
            if frame + 1 == frames {
                break;
            }
            if let Ok(mut particles) = Particles::new(&mut p, &mut v) {
                let _ = pipeline.step(&mut particles, DT);
            }
        }
        (p, v, a)
    }

    /// The smoke plume emitter of the experiment.
    #[must_use]
    pub fn plume() -> Plume {
        Plume {
            rng: Rng::new(SEED),
            frame: AngleFrame::with_base(Vec3::Y).expect("valid frame"),
            origin: Vec3::new(0.0, 0.3, 0.0),
            radius: 1.2,
            speed: (3.0, 5.0),
            spread: 0.35,
            jitter: 0.12,
            recenter: 0.04,
            per_frame: PER_FRAME,
            conversion: Conversion::Fast,
        }
    }
}

/// A rising plume: particles start on a disc with directions within `spread` of the base
/// direction; every frame each direction is perturbed *in its spherical angles* (the
/// paper's premise) by up to `jitter` radians and pulled back towards the base by
/// `recenter` (a fraction per frame). Speeds are kept.
#[derive(Debug, Clone)]
pub struct Plume {
    /// Generator.
    pub rng: Rng,
    /// Angle frame: `x` is the base direction.
    pub frame: AngleFrame,
    /// Centre of the emission disc.
    pub origin: Vec3,
    /// Radius of the emission disc (in the plane perpendicular to the base direction).
    pub radius: f32,
    /// Speed range, units per second.
    pub speed: (f32, f32),
    /// Initial angular spread (radians, in both angles).
    pub spread: f32,
    /// Per-frame angle perturbation (radians, in both angles).
    pub jitter: f32,
    /// Fraction of the angles removed each frame (pull towards the base direction).
    pub recenter: f32,
    /// Particles emitted per call to [`Plume::emit`].
    pub per_frame: usize,
    /// Conversion used for the perturbation.
    pub conversion: Conversion,
}

impl Plume {
    /// Append `per_frame` new particles.
    pub fn emit(&mut self, position: &mut Vec<Vec3>, velocity: &mut Vec<Vec3>) {
        self.emit_with(position, velocity, |_| {});
    }

    /// [`Plume::emit`], appending to `angles` each new particle's direction as the
    /// spherical angles (radians, in [`Plume::frame`]) its velocity was built from: what
    /// [`Particles::with_angles`] takes when the grid's window has the same frame (the
    /// paper's: [`paper::grid`] and [`paper::plume`] both put +Y at azimuth and elevation
    /// 0). The particles are those of [`Plume::emit`], bit for bit.
    pub fn emit_carrying(
        &mut self,
        position: &mut Vec<Vec3>,
        velocity: &mut Vec<Vec3>,
        angles: &mut Vec<Spherical>,
    ) {
        self.emit_with(position, velocity, |s| angles.push(s));
    }

    fn emit_with(
        &mut self,
        position: &mut Vec<Vec3>,
        velocity: &mut Vec<Vec3>,
        mut record: impl FnMut(Spherical),
    ) {
        for _ in 0..self.per_frame {
            // Uniform on the disc, by rejection (deterministic sequence).
            let (a, b) = loop {
                let a = self.rng.symmetric(1.0);
                let b = self.rng.symmetric(1.0);
                if a * a + b * b <= 1.0 {
                    break (a, b);
                }
            };
            let p = self.origin + (self.frame.y * a + self.frame.z * b) * self.radius;
            let s = Spherical {
                azimuth: self.rng.symmetric(self.spread),
                elevation: self.rng.symmetric(self.spread),
            };
            let speed = self.rng.range(self.speed.0, self.speed.1);
            position.push(p);
            velocity.push(self.frame.from_spherical(s, self.conversion) * speed);
            record(s);
        }
    }

    /// Perturb every velocity's direction in its spherical angles, keeping its speed.
    pub fn perturb(&mut self, velocity: &mut [Vec3]) {
        self.perturb_with(velocity, |_, _| {});
    }

    /// [`Plume::perturb`], writing to `angles[i]` the perturbed angles velocity `i` was
    /// rebuilt from (radians, in [`Plume::frame`]; a particle at rest or with a non-finite
    /// speed, which the perturbation skips, keeps its entry). `angles` as long as
    /// `velocity` (extra entries are left alone, missing ones skipped). The velocities are
    /// those of [`Plume::perturb`], bit for bit.
    pub fn perturb_carrying(&mut self, velocity: &mut [Vec3], angles: &mut [Spherical]) {
        self.perturb_with(velocity, |i, s| {
            if let Some(a) = angles.get_mut(i) {
                *a = s;
            }
        });
    }

    fn perturb_with(&mut self, velocity: &mut [Vec3], mut record: impl FnMut(usize, Spherical)) {
        for (i, v) in velocity.iter_mut().enumerate() {
            let speed = v.length();
            if speed <= 0.0 || !speed.is_finite() {
                continue;
            }
            let mut s = self.frame.to_spherical(*v, self.conversion);
            s.azimuth = s.azimuth * (1.0 - self.recenter) + self.rng.symmetric(self.jitter);
            s.elevation = (s.elevation * (1.0 - self.recenter) + self.rng.symmetric(self.jitter))
                .clamp(-core::f32::consts::FRAC_PI_2, core::f32::consts::FRAC_PI_2);
            *v = self.frame.from_spherical(s, self.conversion) * speed;
            record(i, s);
        }
    }
}

#[cfg(test)]
mod carried {
    use super::*;

    /// The carrying emission and perturbation make the plain ones' particles, bit for bit,
    /// and their angles rebuild the velocities' directions.
    #[test]
    fn carrying_plume_is_the_plain_plume() {
        let (mut plain, mut carrying) = (paper::plume(), paper::plume());
        let (mut p, mut v) = (Vec::new(), Vec::new());
        let (mut q, mut w, mut a) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..6 {
            plain.perturb(&mut v);
            plain.emit(&mut p, &mut v);
            carrying.perturb_carrying(&mut w, &mut a);
            carrying.emit_carrying(&mut q, &mut w, &mut a);
        }
        let bits = |x: &[Vec3]| -> Vec<[u32; 3]> {
            x.iter().map(|u| u.to_array().map(f32::to_bits)).collect()
        };
        assert_eq!(bits(&p), bits(&q));
        assert_eq!(bits(&v), bits(&w));
        assert_eq!(a.len(), w.len());
        for (s, u) in a.iter().zip(&w) {
            let rebuilt = carrying.frame.from_spherical(*s, carrying.conversion);
            // The chord between unit vectors (f32's `acos` cannot resolve tiny angles).
            let chord = (rebuilt - u.normalize()).length();
            assert!(chord < 1.0e-5, "{s:?} {u:?} {chord}");
        }
    }
}
