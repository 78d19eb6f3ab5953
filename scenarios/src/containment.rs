//! **Containment**: fast particles inside a closed box whose six walls are `HalfSpace`s with
//! their free sides facing inward, the scene of `tests/containment.rs`, as a bench scene.
//!
//! The box is [`SIZE`] units wide; the grid ([`ContainmentGrid`], 16³ × 32×16) covers it with
//! half a unit to spare; speeds are log-uniform in 1 to 120 units/s with [`DT`] = 1/60 (up to
//! 2 units, about three position cells, a step); the walls are elastic (restitution 1, no
//! friction) so the particles stay fast. Seeded: the same particles, bit for bit, on every run.
//!
//! [`container`] is the same box as one container ([`Inverted`]`<`[`Cuboid`]`>`: its outside
//! is the solid), with the same response, for the same particles: what a user with a
//! box-shaped tank writes. Its walls are where the six planes are, its normals the same; the
//! two scenes differ in the wall a corner hit resolves to first and in the rounding of a
//! point exactly on a wall (a plane's solid includes it, as the container's does).

use crate::scenario::Rng;
use glam::Vec3;
use pentagrid::shape::{Cuboid, HalfSpace, Inverted};
use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, Grid, Response};

/// Width of the box `[0, SIZE]³`.
pub const SIZE: f32 = 10.0;

/// Time step, seconds.
pub const DT: f32 = 1.0 / 60.0;

/// Particles of the bench scene.
pub const PARTICLES: usize = 200_000;

/// Seed of the bench scene's particles.
pub const SEED: u64 = 7;

/// The containment grid: 16³ position cells of 0.69 units, 32 × 16 directions.
pub type ContainmentGrid = Grid<16, 16, 16, 32, 16>;

/// The six walls, object indices in the order −x, +x, −y, +y, −z, +z faces (normals
/// `+X, −X, +Y, −Y, +Z, −Z`, pointing into the box).
pub type ContainmentScene = [Collider<HalfSpace>; 6];

/// The six walls of the box `[0, SIZE]³`, each solid outside the box.
///
/// # Panics
/// Never (every plane is valid by construction).
#[must_use]
pub fn walls() -> ContainmentScene {
    let elastic = Response::new(1.0, 0.0).expect("valid response");
    let wall =
        |p: Vec3, n: Vec3| Collider::new(HalfSpace::new(p, n).expect("valid plane"), elastic);
    let far = Vec3::splat(SIZE);
    [
        wall(Vec3::ZERO, Vec3::X),
        wall(far, Vec3::NEG_X),
        wall(Vec3::ZERO, Vec3::Y),
        wall(far, Vec3::NEG_Y),
        wall(Vec3::ZERO, Vec3::Z),
        wall(far, Vec3::NEG_Z),
    ]
}

/// The box scene as one container.
pub type ContainerScene = [Collider<Inverted<Cuboid>>; 1];

/// The box `[0, SIZE]³` as one container, elastic as [`walls`].
///
/// # Panics
/// Never (the box is valid by construction).
#[must_use]
pub fn container() -> ContainerScene {
    let elastic = Response::new(1.0, 0.0).expect("valid response");
    let tank = Cuboid::from_corners(Vec3::ZERO, Vec3::splat(SIZE)).expect("valid box");
    [Collider::new(Inverted::new(tank), elastic)]
}

/// The grid over the box and half a unit around it, every direction.
///
/// # Panics
/// Never (the bounds and the window are valid by construction).
#[must_use]
pub fn grid(conversion: Conversion) -> ContainmentGrid {
    let bounds = Aabb::new(Vec3::splat(-0.5), Vec3::splat(SIZE + 0.5));
    let window = DirectionWindow::full(Vec3::Y).expect("valid window");
    ContainmentGrid::new(bounds, window, conversion).expect("valid grid")
}

/// `n` particles uniformly in the box, in uniformly random directions at log-uniform speeds
/// in 1 to 120 units/s: positions and velocities. Seeded.
#[must_use]
pub fn particles(n: usize, seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let p = Vec3::new(
                rng.range(0.0, SIZE),
                rng.range(0.0, SIZE),
                rng.range(0.0, SIZE),
            );
            let u = loop {
                let u = Vec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0));
                let l2 = u.length_squared();
                if l2 > 1.0e-4 && l2 <= 1.0 {
                    break u / libm::sqrtf(l2);
                }
            };
            let speed = libm::expf(rng.range(0.0, libm::logf(120.0)));
            (p, u * speed)
        })
        .unzip()
}
