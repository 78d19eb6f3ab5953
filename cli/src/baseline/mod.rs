//! The baselines `pentagrid bench` and the criterion benches time the library against, so
//! that every ratio they print is against code someone would write instead of adding it.
//!
//! - **Tight loops** ([`tight`]): what a user who cares about speed writes for one scene:
//!   per particle, every object, the first hit, the same response as the core's (the hit
//!   point pushed out by [`pentagrid::response::skin`], [`pentagrid::Response::reflect`],
//!   the rest of the step swept again, up to the same number of bounces), no grid, the
//!   scene's concrete shapes inline (a sphere and a plane for the paper's scene, six axis
//!   planes for containment, the game's 64 objects of five kinds, the mesh's own hierarchy
//!   and the ground for the terrain). They
//!   decide a hit as the core's shapes do (on the segment's end point), so they find the
//!   same collisions as the reference on the same state (tested below).
//! - **The fused floor** ([`floor`]): the game's forces (gravity on the fountain's drops)
//!   and the Euler move in one pass over the particles: what a frame costs with no collision
//!   at all, and the same bits as the forces pass followed by [`pentagrid::integrate`].
//! - **The parry3d `Bvh` cast** ([`bvh`]): the game scene's objects as parry shapes in one
//!   parry bounding-volume hierarchy, one ray cast per particle segment, the same response.
//!
//! Each baseline steps a slice of particles; [`chunked`] runs one over the current rayon
//! pool in chunks when asked, as `pentagrid bench --threads T` does for every variant.
//!
//! This crate (the program) may link parry3d; the core and the adapter library do not.

pub mod bvh;
pub mod floor;
pub mod tight;

use glam::Vec3;
use pentagrid::Particles;
use rayon::prelude::*;

/// Particles per parallel work unit of the baselines.
pub const CHUNK: usize = 16_384;

/// Run `step` (positions, velocities, index of the first particle; returns the particles
/// that collided) over the particles: in parallel chunks of [`CHUNK`] on the current rayon
/// pool when `parallel`, in one call otherwise. Returns the total of `step`'s counts.
pub fn chunked<F>(particles: &mut Particles<'_>, parallel: bool, step: F) -> u64
where
    F: Fn(&mut [Vec3], &mut [Vec3], usize) -> u64 + Sync,
{
    if parallel {
        particles
            .position
            .par_chunks_mut(CHUNK)
            .zip(particles.velocity.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(i, (p, v))| step(p, v, i * CHUNK))
            .sum()
    } else {
        step(&mut *particles.position, &mut *particles.velocity, 0)
    }
}
