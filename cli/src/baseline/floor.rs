//! The fused floor: a frame's forces and the Euler move in **one** pass over the particles.
//!
//! The game applies gravity to the fountain's drops only (rain falls at terminal velocity,
//! smoke rises at constant speed: [`GameState::forces`](pentagrid_scenarios::game::GameState::forces)); a frame is that forces pass and then
//! a collision step. With no collision at all, the least a frame can cost is one read and one
//! write of every particle: `v += g dt` where the force applies, then `p += v dt`, in the same
//! loop. The arithmetic is exactly the forces pass's and [`pentagrid::integrate`]'s, in the
//! same order, so the result is their bits (tested below); only the memory traffic differs.

use glam::Vec3;
use pentagrid_scenarios::game::GRAVITY;
use std::ops::Range;

/// One fused pass over `position` and `velocity` (the particles from index `base` on):
/// `v += GRAVITY dt` for the particles in `fountain` (global indices), then `p += v dt` for
/// every particle. Returns 0 (no particle collides), so that it fits
/// [`chunked`](super::chunked).
pub fn fused_floor(
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    base: usize,
    fountain: &Range<usize>,
    dt: f32,
) -> u64 {
    let n = position.len().min(velocity.len());
    // The fountain's run within this slice; before and after it no force applies.
    let start = fountain.start.saturating_sub(base).min(n);
    let end = fountain.end.saturating_sub(base).clamp(start, n);
    let g = GRAVITY * dt;
    let (p, v) = (&mut position[..n], &mut velocity[..n]);
    for (p, v) in p[..start].iter_mut().zip(&v[..start]) {
        *p += *v * dt;
    }
    for (p, v) in p[start..end].iter_mut().zip(&mut v[start..end]) {
        *v += g;
        *p += *v * dt;
    }
    for (p, v) in p[end..].iter_mut().zip(&v[end..]) {
        *p += *v * dt;
    }
    0
}

/// [`fused_floor`] over the particles as separate arrays: the same arithmetic per
/// component, in loops over contiguous `f32`s. Returns 0.
pub fn fused_floor_arrays(
    particles: &mut pentagrid::SoaParticles<'_>,
    fountain: &Range<usize>,
    dt: f32,
) -> u64 {
    let n = particles.len();
    let start = fountain.start.min(n);
    let end = fountain.end.clamp(start, n);
    let g = GRAVITY * dt;
    let pentagrid::SoaParticles {
        x,
        y,
        z,
        vx,
        vy,
        vz,
        ..
    } = particles;
    for (v, gk) in [(&mut **vx, g.x), (&mut **vy, g.y), (&mut **vz, g.z)] {
        for v in &mut v[start..end] {
            *v += gk;
        }
    }
    for (p, v) in [(&mut **x, &**vx), (&mut **y, &**vy), (&mut **z, &**vz)] {
        for (p, v) in p.iter_mut().zip(v.iter()) {
            *p += *v * dt;
        }
    }
    0
}

/// The game's forces as a pass of its own over the velocities (the particles from index
/// `base` on): `v += GRAVITY dt` for those in `fountain` (global indices), the same
/// arithmetic as [`GameState::forces`](pentagrid_scenarios::game::GameState::forces). The first half of the accelerated frame.
pub fn forces(velocity: &mut [Vec3], base: usize, fountain: &Range<usize>, dt: f32) {
    let n = velocity.len();
    let start = fountain.start.saturating_sub(base).min(n);
    let end = fountain.end.saturating_sub(base).clamp(start, n);
    for v in &mut velocity[start..end] {
        *v += GRAVITY * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pentagrid::integrate;
    use pentagrid_scenarios::game::{self, GameState, Rock};

    fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
        v.iter().map(|x| x.to_array().map(f32::to_bits)).collect()
    }

    #[test]
    fn fused_floor_gives_the_bits_of_forces_then_integrate() {
        let mut rock = Rock::new();
        let scene = game::scene(&mut rock);
        let state: GameState = game::particles(&scene, 3_000, 4);
        let mut a = state.clone();
        a.forces(game::DT);
        integrate(&mut a.particles(), game::DT).unwrap();
        // Whole, and in chunks that cut the fountain's run.
        for chunk in [state.len(), 1_000, 777] {
            let mut b = state.clone();
            for (i, (p, v)) in b
                .position
                .chunks_mut(chunk)
                .zip(b.velocity.chunks_mut(chunk))
                .enumerate()
            {
                fused_floor(p, v, i * chunk, &state.fountain, game::DT);
            }
            assert_eq!(bits(&a.position), bits(&b.position), "chunk {chunk}");
            assert_eq!(bits(&a.velocity), bits(&b.velocity), "chunk {chunk}");
        }
        // The forces pass alone, in chunks, is GameState::forces.
        let mut c = state.clone();
        c.forces(game::DT);
        let mut d = state.clone();
        for (i, v) in d.velocity.chunks_mut(1_000).enumerate() {
            forces(v, i * 1_000, &state.fountain, game::DT);
        }
        assert_eq!(bits(&c.velocity), bits(&d.velocity));
    }
}
