//! **Room**: fast sparks with long steps through a closed room full of small objects, the
//! scene where a particle's direction should matter most.
//!
//! The room is [`SIZE`] wide and [`HEIGHT`] high, closed by six inward half-spaces; inside
//! hang [`BALLS`] small spheres (radius 0.1 to 0.2) on a jittered 10 × 10 lattice at three
//! heights, about 2 units apart. Four emitters on the walls fire sparks at 40 to 60 units/s
//! along the room with [`DT`] = 1/30, so a spark travels 1.3 to 2 units a step: more than a
//! position cell of the grid ([`RoomGrid`], 16³ × 32×16, cells of 1.3 × 0.4 × 1.3 units). From
//! a position cell such a step can reach several spheres; in the spark's own direction, from
//! its own position, usually none. Seeded: the same objects and particles, bit for bit, on
//! every run.
//!
//! ```
//! use pentagrid::scene::Scene;
//! use pentagrid_scenarios::room;
//! let scene = room::scene();
//! assert_eq!(scene.len(), room::BALLS + 6);
//! let mut emitters = room::emitters();
//! let (mut p, mut v) = (Vec::new(), Vec::new());
//! for e in &mut emitters {
//!     e.emit(&mut p, &mut v);
//! }
//! assert_eq!(p.len(), 4 * room::PER_FRAME);
//! ```

use crate::scenario::{Plume, Rng};
use glam::Vec3;
use pentagrid::direction::AngleFrame;
use pentagrid::shape::{HalfSpace, Sphere};
use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, Grid, Response};

/// Width of the room, `[-SIZE/2, SIZE/2]` in x and z.
pub const SIZE: f32 = 20.0;

/// Height of the room, `[0, HEIGHT]` in y.
pub const HEIGHT: f32 = 6.0;

/// Small spheres in the room.
pub const BALLS: usize = 300;

/// Time step, seconds.
pub const DT: f32 = 1.0 / 30.0;

/// Frames of the scene's run.
pub const FRAMES: usize = 30;

/// Sparks each emitter fires per frame.
pub const PER_FRAME: usize = 1_000;

/// Seed of the spheres' placement.
pub const SEED: u64 = 300;

/// The room's grid: 16³ position cells, 32 × 16 directions.
pub type RoomGrid = Grid<16, 16, 16, 32, 16>;

/// The spheres, then the six walls (floor, ceiling, −x, +x, −z, +z), each solid outside.
pub type RoomScene = ([Collider<Sphere>; BALLS], [Collider<HalfSpace>; 6]);

/// The room's objects.
///
/// # Panics
/// Never (every shape is valid by construction).
#[must_use]
pub fn scene() -> RoomScene {
    let mut rng = Rng::new(SEED);
    let metal = Response::new(0.6, 0.1).expect("valid response");
    let balls = core::array::from_fn(|i| {
        let (ix, iz, level) = (i % 10, (i / 10) % 10, i / 100);
        let x = -9.0 + 2.0 * ix as f32 + rng.symmetric(0.4);
        let z = -9.0 + 2.0 * iz as f32 + rng.symmetric(0.4);
        let y = 1.2 + 1.8 * level as f32 + rng.symmetric(0.3);
        let r = rng.range(0.1, 0.2);
        Collider::new(
            Sphere::new(Vec3::new(x, y, z), r).expect("valid sphere"),
            metal,
        )
    });
    let wall = Response::new(0.8, 0.0).expect("valid response");
    let plane = |p: Vec3, n: Vec3| Collider::new(HalfSpace::new(p, n).expect("valid plane"), wall);
    let h = SIZE / 2.0;
    let walls = [
        plane(Vec3::ZERO, Vec3::Y),
        plane(Vec3::new(0.0, HEIGHT, 0.0), Vec3::NEG_Y),
        plane(Vec3::new(-h, 0.0, 0.0), Vec3::X),
        plane(Vec3::new(h, 0.0, 0.0), Vec3::NEG_X),
        plane(Vec3::new(0.0, 0.0, -h), Vec3::Z),
        plane(Vec3::new(0.0, 0.0, h), Vec3::NEG_Z),
    ];
    (balls, walls)
}

/// The grid's bounds: the room and half a unit around it.
#[must_use]
pub fn bounds() -> Aabb {
    let h = SIZE / 2.0 + 0.5;
    Aabb::new(Vec3::new(-h, -0.5, -h), Vec3::new(h, HEIGHT + 0.5, h))
}

/// The room's grid, every direction.
///
/// # Panics
/// Never (the bounds and the window are valid by construction).
#[must_use]
pub fn grid(conversion: Conversion) -> RoomGrid {
    let window = DirectionWindow::full(Vec3::X).expect("valid window");
    RoomGrid::new(bounds(), window, conversion).expect("valid grid")
}

/// The four emitters, one near each wall, firing along the room (slightly upwards).
///
/// # Panics
/// Never (every frame is valid by construction).
#[must_use]
pub fn emitters() -> Vec<Plume> {
    let h = SIZE / 2.0 - 0.5;
    let fire = |seed: u64, origin: Vec3, towards: Vec3| Plume {
        rng: Rng::new(seed),
        frame: AngleFrame::with_base((towards + Vec3::new(0.0, 0.08, 0.0)).normalize())
            .expect("valid frame"),
        origin,
        radius: 2.5,
        speed: (40.0, 60.0),
        spread: 0.25,
        jitter: 0.01,
        recenter: 0.0,
        per_frame: PER_FRAME,
        conversion: Conversion::Fast,
    };
    vec![
        fire(31, Vec3::new(-h, 3.0, 0.0), Vec3::X),
        fire(32, Vec3::new(h, 3.0, 2.0), Vec3::NEG_X),
        fire(33, Vec3::new(1.0, 3.0, -h), Vec3::Z),
        fire(34, Vec3::new(-2.0, 3.0, h), Vec3::NEG_Z),
    ]
}
