//! **Rain on a terrain mesh**: 200,000 drops over a 10,082-triangle two-sided terrain (with
//! its own hierarchy) and a ground plane, the scene of the mesh bench. Seeded: the same
//! terrain and drops, bit for bit, on every run.
//!
//! The mesh borrows its vertices, triangles and hierarchy nodes from a [`Terrain`], which owns
//! them; [`scene`] builds the scene over it.

use crate::scenario::Rng;
use glam::Vec3;
use pentagrid::shape::{BvhNode, HalfSpace, MeshMode, TriMesh};
use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, Grid, Response};

/// Drops in the scene.
pub const PARTICLES: usize = 200_000;

/// Terrain resolution: `2 * SIDE²` triangles.
pub const SIDE: usize = 71;

/// Seed of the drops.
pub const SEED: u64 = 10_000;

/// Time step, seconds (as the paper's).
pub const DT: f32 = 0.1;

/// The mesh grid: 32 × 16 × 32 position cells over 40 × 20 × 40 units, 32 × 16 directions.
pub type MeshGrid = Grid<32, 16, 32, 32, 16>;

/// Position cells of [`MeshGrid`].
pub const CELLS: usize = MeshGrid::POSITION_CELLS;

/// Cell-table slots for the mesh scene's pipeline.
pub const CELL_SLOTS: usize = 1 << 16;

/// Pool entries for the mesh scene's pipeline.
pub const POOL_ENTRIES: usize = 1 << 18;

/// The mesh grid's tables: [`CELLS`] (with their planes), [`CELL_SLOTS`], [`POOL_ENTRIES`].
#[must_use]
pub fn tables() -> pentagrid::HeapStorage {
    pentagrid::HeapStorage::new(CELLS, CELL_SLOTS, POOL_ENTRIES)
}

/// The scene: the terrain (object 0) and the ground plane `y = 0` (object 1).
pub type TerrainScene<'a> = ([Collider<TriMesh<'a>>; 1], [Collider<HalfSpace>; 1]);

/// The terrain's arrays: a height field `y = 1.5 + 1.2 sin(0.3 x) cos(0.25 z)` over
/// `[-20, 20]²` as `2 * SIDE²` triangles, and its hierarchy storage.
#[derive(Debug, Clone)]
pub struct Terrain {
    /// Vertices.
    pub vertices: Vec<Vec3>,
    /// Triangles (vertex indices).
    pub indices: Vec<[u32; 3]>,
    /// Hierarchy nodes, filled by [`TriMesh::new`].
    pub nodes: Vec<BvhNode>,
}

impl Terrain {
    /// The terrain of the mesh bench.
    #[must_use]
    pub fn new() -> Terrain {
        let mut vertices = Vec::with_capacity((SIDE + 1) * (SIDE + 1));
        for j in 0..=SIDE {
            for i in 0..=SIDE {
                let (x, z) = (
                    -20.0 + 40.0 * i as f32 / SIDE as f32,
                    -20.0 + 40.0 * j as f32 / SIDE as f32,
                );
                let y = 1.5 + 1.2 * (x * 0.3).sin() * (z * 0.25).cos();
                vertices.push(Vec3::new(x, y, z));
            }
        }
        let mut indices = Vec::with_capacity(2 * SIDE * SIDE);
        for j in 0..SIDE {
            for i in 0..SIDE {
                let a = (j * (SIDE + 1) + i) as u32;
                let (b, c, d) = (a + 1, a + SIDE as u32 + 1, a + SIDE as u32 + 2);
                indices.push([a, b, d]);
                indices.push([a, d, c]);
            }
        }
        let nodes = vec![BvhNode::EMPTY; TriMesh::nodes_needed(indices.len())];
        Terrain {
            vertices,
            indices,
            nodes,
        }
    }
}

impl Default for Terrain {
    fn default() -> Self {
        Terrain::new()
    }
}

/// The scene over `terrain` (whose hierarchy it builds): the mesh and the ground, both with
/// restitution 0.2 and friction 0.4.
///
/// # Panics
/// Never for the built-in terrain (valid by construction).
#[must_use]
pub fn scene(terrain: &mut Terrain) -> TerrainScene<'_> {
    let response = Response::new(0.2, 0.4).expect("valid response");
    let Terrain {
        vertices,
        indices,
        nodes,
    } = terrain;
    let mesh = TriMesh::new(vertices, indices, nodes, MeshMode::TwoSided).expect("valid mesh");
    (
        [Collider::new(mesh, response)],
        [Collider::new(
            HalfSpace::new(Vec3::ZERO, Vec3::Y).expect("valid plane"),
            response,
        )],
    )
}

/// The grid over `[-20, 20] × [-1, 19] × [-20, 20]`, every direction, the base direction
/// straight down.
///
/// # Panics
/// Never (the bounds and the window are valid by construction).
#[must_use]
pub fn grid(conversion: Conversion) -> MeshGrid {
    MeshGrid::new(
        Aabb::new(Vec3::new(-20.0, -1.0, -20.0), Vec3::new(20.0, 19.0, 20.0)),
        DirectionWindow::full(Vec3::NEG_Y).expect("valid window"),
        conversion,
    )
    .expect("valid grid")
}

/// `n` drops everywhere over the terrain, falling at 8–12 units/s with some wind: positions
/// and velocities. Seeded.
#[must_use]
pub fn rain(n: usize, seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Rng::new(seed);
    let (mut position, mut velocity) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        position.push(Vec3::new(
            rng.range(-19.5, 19.5),
            rng.range(1.0, 18.0),
            rng.range(-19.5, 19.5),
        ));
        velocity.push(Vec3::new(
            rng.range(-1.0, 1.0),
            -rng.range(8.0, 12.0),
            rng.range(-1.0, 1.0),
        ));
    }
    (position, velocity)
}
