//! Scene files (TOML): shapes, kinematic objects, emitters, grid, culling settings, frames
//! and time step.
//!
//! ```toml
//! frames = 40          # frames to run (>= 1)
//! dt = 0.1             # time step, seconds (> 0)
//!
//! [grid]
//! size = [16, 16, 16, 32, 16]                       # NX, NY, NZ, NU, NV: see Grids
//! bounds = { min = [-12, -1, -12], max = [12, 23, 12] }
//! base = [0, 1, 0]          # base direction of the direction window
//! # azimuth_half_deg = 60   # window half-widths; the whole sphere when omitted
//! # elevation_half_deg = 45
//! conversion = "precise"    # or "fast": how directions are binned
//! cell_slots = 16384        # cell-table slots
//! pool_entries = 32768      # object-list entries
//!
//! [culling]
//! mode = "sampled"          # or "conservative"
//! rays = 16                 # sampled only: rays per cone (1 to 1024)
//! error_factor = 0.1        # sampled only: in [0, 1)
//! max_bounces = 4
//! nearest_shortcut = true   # test particles that reach only their cell's nearest object
//!                           # directly (the core's default); false: as in the paper
//! strategy = "auto"         # "grid" (the tables and 5-D cells), "direct" (no grid: every
//!                           # object screened per particle), or "auto" (the core chooses)
//!
//! [[sphere]]
//! center = [0, 7, 0]
//! radius = 2.5
//! restitution = 0.3         # every shape: in [0, 1], default 0.5 (see "Responses" below)
//! friction = 0.2            # every shape: >= 0, default 0
//!
//! [[plane]]                 # the solid half-space below the plane
//! point = [0, 0, 0]
//! normal = [0, 1, 0]
//!
//! [[box]]                   # axis-aligned
//! min = [4, 0, -1]
//! max = [6, 2, 1]
//!
//! [[obb]]                   # oriented: rotated by angle_deg about axis
//! center = [-5, 3, 0]
//! half_extents = [1, 0.5, 2]
//! axis = [0, 1, 0]
//! angle_deg = 30
//! # inverted = false        # sphere, box, obb, capsule, cylinder: true makes a container
//!
//! [[capsule]]               # the segment a-b grown by radius
//! a = [-7, 1, 5]
//! b = [-4, 1, 5]
//! radius = 0.5
//! response = "slide"        # "bounce" (default), "slide", "stick" or "kill"
//! friction = 0.4
//!
//! [[cylinder]]              # axis a-b, flat caps
//! a = [6, 0, 5]
//! b = [6, 3, 5]
//! radius = 0.8
//! response = "stick"
//! layers = [1]              # collision layers, bit indices 0 to 31; default: every layer
//!
//! [[box]]                   # a trigger zone: particles pass, entries are reported
//! min = [-2, 8, -2]
//! max = [2, 10, 2]
//! trigger = true            # every shape and [[kinematic]]: no response (see "Responses")
//!
//! [[heightfield]]           # terrain, solid from its surface down to `depth` below the lowest sample
//! origin = [-10, 0, 2]      # sample (0, 0); the heights are offsets from origin's y
//! cell_size = [2, 2]        # along x and z
//! dims = [3, 3]             # samples along x and z (>= 2 each)
//! heights = [0, 0.4, 0,  0.4, 1, 0.4,  0, 0.4, 0]   # row by row along z: heights[iz * nx + ix]
//! depth = 1                 # default 1
//!
//! [[mesh]]                  # triangles: inline, or obj = "model.obj" (next to the scene file)
//! vertices = [[3, 4, -4], [5, 4, -4], [4, 6, -4], [4, 5, -2]]
//! triangles = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]   # vertex indices, from 0
//! mode = "solid"            # closed solid; "two_sided" (default): a thin shell
//! # scale = 1               # applied to the vertices, then translate
//! # translate = [0, 0, 0]
//! kill_speed = [0, 30]      # hits slower than 0 or faster than 30 units/s kill
//!
//! [[csg]]                   # union, intersection or difference of two solids
//! op = "difference"
//! a = { box = { min = [-9, 0, -9], max = [-6, 2, -6] } }
//! b = { sphere = { center = [-7.5, 2, -7.5], radius = 1 } }
//! dampen = 0.2              # fraction of speed lost per bounce or slide, in [0, 1]
//! lifetime_loss = 0.5       # seconds of life each contact costs
//!
//! [[kinematic]]             # a moving object: sphere, box, obb, capsule or cylinder
//! shape = { box = { min = [-1, -0.1, -1], max = [1, 0.1, 1] } }   # in its own frame
//! position = [0, 12, 0]     # at t = 0
//! # axis = [0, 0, 1]        # initial rotation, as for [[obb]]
//! # angle_deg = 10
//! velocity = [0, 0, 0]      # units per second (default 0)
//! angular_velocity = [0, 0.5, 0]   # radians per second about a world axis (default 0)
//! oscillate = { amplitude = [3, 0, 0], period = 4 }   # optional, see "Kinematic objects"
//! restitution = 0.8
//!
//! [[plume]]                 # at least one emitter
//! seed = 1997
//! origin = [0, 0.3, 0]
//! base = [0, 1, 0]          # mean direction of motion
//! radius = 1.2              # emission disc, perpendicular to base
//! speed = [3.0, 5.0]        # range, units per second
//! spread = 0.35             # initial angular spread, radians
//! jitter = 0.12             # per-frame angle perturbation, radians
//! recenter = 0.04           # per-frame pull towards base, in [0, 1]
//! per_frame = 5000          # particles emitted per frame
//! conversion = "fast"       # conversion used for the perturbation
//! particle_radius = 0       # the particles are balls of this radius (default 0: points)
//! mask = [0, 1]             # layers the particles collide with (default: every layer)
//! life = 6                  # seconds each particle lives (default: for ever)
//!
//! [camera]                  # optional: the renders' viewpoint
//! eye = [0, 9, 30]
//! target = [0, 8, 0]
//! fov_deg = 50
//! snapshots = [10, 20]      # optional: frames to render as fig5-frameN.png
//! ```
//!
//! # Object numbering
//! Objects are numbered spheres first, then planes, boxes, oriented boxes, capsules,
//! cylinders, height fields, meshes and CSG solids, each in file order, and the kinematic
//! objects last, in file order (the index decides only exact ties in time of impact, and
//! names objects in hit events). The static objects are handed to the core as the tuple
//! [`FileScene`]: the simple shapes as one slice of [`AnyShape`], then one slice per other
//! kind.
//!
//! # Responses
//! Every shape table, and `[[kinematic]]`, takes the same response keys:
//! - `response`: `"bounce"` (default; `restitution` in `[0, 1]`, default 0.5, and
//!   `friction` >= 0, default 0), `"slide"` (keeps sliding along the surface; `friction`
//!   only), `"stick"` or `"kill"` (neither takes `restitution`, `friction` or `dampen`);
//! - `dampen`: fraction of the speed lost after each bounce or slide, in `[0, 1]`;
//! - `lifetime_loss`: seconds of lifetime each contact removes (finite, >= 0; the particle
//!   dies when its life reaches 0; meaningful for emitters with a `life`);
//! - `kill_speed = [min, max]`: a hit slower than `min` or faster than `max` (relative
//!   speed, units per second; `0 <= min <= max`, `max` may be `inf`) kills the particle;
//! - `layers`: the object's collision layers as bit indices (`[0, 3]`), 0 to 31; an emitter's
//!   particles collide only with objects sharing a layer with their `mask`. `[]` is no layer.
//! - `trigger = true` (default `false`): the object is a *trigger*
//!   ([`pentagrid::Response::trigger`]): particles pass through it untouched, with the bits
//!   of the same scene without it, and each entry from outside is reported (an event of fate
//!   `Passed`, counted in the step's `trigger_hits`, not in its hits). A trigger takes no
//!   other response key but `layers`; any shape table and `[[kinematic]]` may be one (a
//!   `[[csg]]` operand or a kinematic object's `shape` may not: the key belongs on the
//!   table, as every response key).
//!
//! # Shapes
//! - `inverted = true` on a `[[sphere]]`, `[[box]]`, `[[obb]]`, `[[capsule]]` or
//!   `[[cylinder]]` makes it a *container* ([`pentagrid::shape::Inverted`]): its outside is
//!   the solid and particles stay inside
//!   (normals face inward). It keeps its place in the numbering of its kind. A container
//!   cannot be a `[[csg]]` operand or a `[[kinematic]]` shape.
//! - `[[heightfield]]`: `heights` holds `dims[0] × dims[1]` samples, row-major with rows along
//!   z; sample `(ix, iz)` is at `origin + (ix cell_size[0], heights[iz dims[0] + ix],
//!   iz cell_size[1])`.
//! - `[[mesh]]`: either `vertices` and `triangles` inline, or `obj = "path"`, a Wavefront OBJ
//!   file relative to the scene file's directory, of which only `v x y z` and `f i j k ...`
//!   lines are read (1-based or negative indices, `i/t/n` forms, polygons split into a fan of
//!   triangles; every other line is ignored). `scale` (> 0, default 1) and `translate`
//!   (default 0) are applied to the vertices at load time. `mode = "solid"` requires a
//!   closed mesh (the core's precondition).
//! - `[[csg]]`: `op = "union" | "intersection" | "difference"` (`a − b`) of two solids `a`
//!   and `b`, each an inline table with one key naming its kind: `sphere`, `plane`, `box`,
//!   `obb`, `capsule`, `cylinder` (with the keys of that table, no response keys), or `csg`
//!   (a nested `{ op, a, b }`; nesting goes to any depth). The response belongs to the
//!   `[[csg]]` table. Height fields and meshes cannot be operands.
//!
//! # Kinematic objects
//! `shape` is one of `sphere`, `box`, `obb`, `capsule`, `cylinder` (as in `[[csg]]`), in the
//! object's own frame, placed at `position` and rotated by the optional `axis` and
//! `angle_deg`. At time `t` (frame `n` starts at `t = (n - 1) dt`) the object is at
//! `position + velocity t + amplitude sin(2π t / period)` (the last term only with
//! `oscillate`), rotated by `angular_velocity t` (a world axis through the object's
//! position) after its initial rotation. Before each frame the experiment places every
//! kinematic object at its pose for the frame's start and gives it the velocity that
//! reaches the next frame's pose (the angular velocity as given); both the accelerated path
//! and the reference step against the same objects. `|angular_velocity| dt` must stay at most
//! 0.2 radians (the core's exact test straightens a rotating object's relative motion).
//! Kinematic objects are not drawn in the renders.
//!
//! # Emitters
//! Each `[[plume]]` is a particle *group*: `particle_radius` (uniform, finite, >= 0; the
//! pipeline is built for the largest), `mask` (bit indices; default every layer) and `life`
//! (seconds, > 0; default: the particles never die of age). The core accepts a radius above
//! 0 only when every object supports it ([`pentagrid::shape::Shape::supports_radius`]); a
//! file asking for one otherwise is rejected, naming the emitter and the object. What the
//! experiment does with lifetimes is described in [`crate::experiment`].
//!
//! # Errors
//! Every table rejects unknown keys. A file that does not parse, or whose values the core
//! rejects, gives a [`SceneError`] naming the field (`csg[0].a.sphere.radius` for an
//! operand), with its line and column.

use crate::experiment::Group;
use glam::{Quat, Vec2, Vec3};
use pentagrid::cone::Cone;
use pentagrid::direction::AngleFrame;
use pentagrid::shape::{
    AnyShape, BvhNode, Capsule, Cuboid, Cylinder, Difference, HalfSpace, HeightField, Intersection,
    Inverted, MeshMode, Obb, RayHit, RaySpans, Shape, SpanList, Sphere, TriMesh, Union,
};
use pentagrid::{
    Aabb, Collider, ConfigError, Conversion, Culling, DirectionWindow, Kinematic, Response,
    Settings, ShapeError, Strategy,
};
use pentagrid_scenarios::scenario::{Plume, Rng};
use serde::Deserialize;
use std::fmt;
use std::ops::Range;
use toml::Spanned;

pentagrid::grid_sizes! {
    /// Grid sizes `[NX, NY, NZ, NU, NV]` a scene file may ask for, and those the trade sweep
    /// runs: the grid's dimensions are compile-time constants, and this list is the one place
    /// the program names them ([`Grids::run`] picks the instance).
    pub Grids = [
        [8, 8, 8, 16, 8],
        [16, 16, 16, 32, 16],
        [32, 32, 32, 32, 16],
        [32, 32, 32, 64, 32],
    ]
}

/// Most particles a scene may create over its run (`frames × Σ per_frame`).
pub const MAX_PARTICLES: u64 = 20_000_000;

/// Most a kinematic object may turn in one step, radians (`|angular_velocity| dt`): the
/// core's exact test straightens a rotating object's relative motion over a step.
pub const MAX_TURN: f32 = 0.2;

type S<T> = Spanned<T>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    frames: S<i64>,
    dt: S<f32>,
    grid: GridSpec,
    culling: CullingSpec,
    #[serde(default)]
    sphere: Vec<S<SphereSpec>>,
    #[serde(default)]
    plane: Vec<S<PlaneSpec>>,
    #[serde(default, rename = "box")]
    boxes: Vec<S<BoxSpec>>,
    #[serde(default)]
    obb: Vec<S<ObbSpec>>,
    #[serde(default)]
    capsule: Vec<S<CapsuleSpec>>,
    #[serde(default)]
    cylinder: Vec<S<CylinderSpec>>,
    #[serde(default)]
    heightfield: Vec<S<HeightFieldSpec>>,
    #[serde(default)]
    mesh: Vec<S<MeshSpec>>,
    #[serde(default)]
    csg: Vec<S<CsgSpec>>,
    #[serde(default)]
    kinematic: Vec<S<KinematicSpec>>,
    #[serde(default)]
    plume: Vec<S<PlumeSpec>>,
    camera: Option<CameraSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridSpec {
    size: S<[i64; 5]>,
    bounds: S<BoundsSpec>,
    base: S<[f32; 3]>,
    azimuth_half_deg: Option<S<f32>>,
    elevation_half_deg: Option<S<f32>>,
    #[serde(default)]
    conversion: ConversionSpec,
    cell_slots: Option<S<i64>>,
    pool_entries: Option<S<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsSpec {
    min: [f32; 3],
    max: [f32; 3],
}

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum ConversionSpec {
    #[default]
    Precise,
    Fast,
}

impl From<ConversionSpec> for Conversion {
    fn from(c: ConversionSpec) -> Conversion {
        match c {
            ConversionSpec::Precise => Conversion::Precise,
            ConversionSpec::Fast => Conversion::Fast,
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum ModeSpec {
    Sampled,
    Conservative,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CullingSpec {
    mode: S<ModeSpec>,
    rays: Option<S<i64>>,
    error_factor: Option<S<f32>>,
    max_bounces: Option<S<i64>>,
    nearest_shortcut: Option<bool>,
    strategy: Option<StrategySpec>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum StrategySpec {
    Auto,
    Grid,
    Direct,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum ContactSpec {
    Bounce,
    Slide,
    Stick,
    Kill,
}

impl ContactSpec {
    fn name(self) -> &'static str {
        match self {
            ContactSpec::Bounce => "bounce",
            ContactSpec::Slide => "slide",
            ContactSpec::Stick => "stick",
            ContactSpec::Kill => "kill",
        }
    }
}

/// The response keys of a table, borrowed from its spec.
#[derive(Clone, Copy)]
struct Material<'s> {
    response: Option<&'s S<ContactSpec>>,
    restitution: Option<&'s S<f32>>,
    friction: Option<&'s S<f32>>,
    dampen: Option<&'s S<f32>>,
    lifetime_loss: Option<&'s S<f32>>,
    kill_speed: Option<&'s S<[f32; 2]>>,
    layers: Option<&'s S<Vec<S<i64>>>>,
    trigger: Option<&'s S<bool>>,
}

impl Material<'_> {
    /// The first response key that is set: its name and span.
    fn first_set(&self) -> Option<(&'static str, Range<usize>)> {
        let f = |v: Option<&S<f32>>| v.map(S::span);
        [
            ("response", self.response.map(S::span)),
            ("restitution", f(self.restitution)),
            ("friction", f(self.friction)),
            ("dampen", f(self.dampen)),
            ("lifetime_loss", f(self.lifetime_loss)),
            ("kill_speed", self.kill_speed.map(S::span)),
            ("layers", self.layers.map(S::span)),
            ("trigger", self.trigger.map(S::span)),
        ]
        .into_iter()
        .find_map(|(k, s)| s.map(|s| (k, s)))
    }
}

/// A shape table: its own keys, then the response keys every shape takes.
macro_rules! shape_spec {
    ($name:ident { $($field:ident : $ty:ty),* $(,)? }) => {
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct $name {
            $($field: $ty,)*
            response: Option<S<ContactSpec>>,
            restitution: Option<S<f32>>,
            friction: Option<S<f32>>,
            dampen: Option<S<f32>>,
            lifetime_loss: Option<S<f32>>,
            kill_speed: Option<S<[f32; 2]>>,
            layers: Option<S<Vec<S<i64>>>>,
            trigger: Option<S<bool>>,
        }

        impl $name {
            fn material(&self) -> Material<'_> {
                Material {
                    response: self.response.as_ref(),
                    restitution: self.restitution.as_ref(),
                    friction: self.friction.as_ref(),
                    dampen: self.dampen.as_ref(),
                    lifetime_loss: self.lifetime_loss.as_ref(),
                    kill_speed: self.kill_speed.as_ref(),
                    layers: self.layers.as_ref(),
                    trigger: self.trigger.as_ref(),
                }
            }
        }
    };
}

shape_spec!(SphereSpec {
    center: S<[f32; 3]>,
    radius: S<f32>,
    inverted: Option<S<bool>>,
});

shape_spec!(PlaneSpec {
    point: S<[f32; 3]>,
    normal: S<[f32; 3]>,
});

shape_spec!(BoxSpec {
    min: S<[f32; 3]>,
    max: S<[f32; 3]>,
    inverted: Option<S<bool>>,
});

shape_spec!(ObbSpec {
    center: S<[f32; 3]>,
    half_extents: S<[f32; 3]>,
    axis: Option<S<[f32; 3]>>,
    angle_deg: Option<S<f32>>,
    inverted: Option<S<bool>>,
});

shape_spec!(CapsuleSpec {
    a: S<[f32; 3]>,
    b: S<[f32; 3]>,
    radius: S<f32>,
    inverted: Option<S<bool>>,
});

shape_spec!(CylinderSpec {
    a: S<[f32; 3]>,
    b: S<[f32; 3]>,
    radius: S<f32>,
    inverted: Option<S<bool>>,
});

shape_spec!(HeightFieldSpec {
    origin: S<[f32; 3]>,
    cell_size: S<[f32; 2]>,
    dims: S<[i64; 2]>,
    heights: S<Vec<f32>>,
    depth: Option<S<f32>>,
});

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum MeshModeSpec {
    #[default]
    TwoSided,
    Solid,
}

shape_spec!(MeshSpec {
    vertices: Option<S<Vec<[f32; 3]>>>,
    triangles: Option<S<Vec<S<[i64; 3]>>>>,
    obj: Option<S<String>>,
    mode: Option<S<MeshModeSpec>>,
    scale: Option<S<f32>>,
    translate: Option<S<[f32; 3]>>,
});

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum OpSpec {
    Union,
    Intersection,
    Difference,
}

/// A CSG operand or a kinematic object's shape: one key naming the kind.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "lowercase")]
enum SolidSpec {
    Sphere(SphereSpec),
    Plane(PlaneSpec),
    #[serde(rename = "box")]
    Cuboid(BoxSpec),
    Obb(ObbSpec),
    Capsule(CapsuleSpec),
    Cylinder(CylinderSpec),
    Csg(Box<CsgSpec>),
}

impl SolidSpec {
    fn kind(&self) -> &'static str {
        match self {
            SolidSpec::Sphere(_) => "sphere",
            SolidSpec::Plane(_) => "plane",
            SolidSpec::Cuboid(_) => "box",
            SolidSpec::Obb(_) => "obb",
            SolidSpec::Capsule(_) => "capsule",
            SolidSpec::Cylinder(_) => "cylinder",
            SolidSpec::Csg(_) => "csg",
        }
    }

    fn material(&self) -> Material<'_> {
        match self {
            SolidSpec::Sphere(v) => v.material(),
            SolidSpec::Plane(v) => v.material(),
            SolidSpec::Cuboid(v) => v.material(),
            SolidSpec::Obb(v) => v.material(),
            SolidSpec::Capsule(v) => v.material(),
            SolidSpec::Cylinder(v) => v.material(),
            SolidSpec::Csg(v) => v.material(),
        }
    }

    /// The `inverted` key, for the kinds that take one.
    fn inverted(&self) -> Option<&S<bool>> {
        match self {
            SolidSpec::Sphere(v) => v.inverted.as_ref(),
            SolidSpec::Cuboid(v) => v.inverted.as_ref(),
            SolidSpec::Obb(v) => v.inverted.as_ref(),
            SolidSpec::Capsule(v) => v.inverted.as_ref(),
            SolidSpec::Cylinder(v) => v.inverted.as_ref(),
            _ => None,
        }
    }
}

/// A `[[csg]]` operand or a `[[kinematic]]` shape is a solid: `inverted = true` is refused.
fn no_container(cx: &Ctx<'_>, name: &str, v: &SolidSpec, owner: &str) -> Result<(), SceneError> {
    match v.inverted() {
        Some(f) if *f.get_ref() => Err(cx.field(
            f,
            format!("{name}.inverted"),
            format!("a container cannot be a {owner} shape"),
        )),
        _ => Ok(()),
    }
}

/// Whether a `[[sphere]]`, `[[box]]` or `[[obb]]` table is a container.
fn is_inverted(v: Option<&S<bool>>) -> bool {
    v.is_some_and(|f| *f.get_ref())
}

shape_spec!(CsgSpec {
    op: S<OpSpec>,
    a: S<SolidSpec>,
    b: S<SolidSpec>,
});

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OscillateSpec {
    amplitude: S<[f32; 3]>,
    period: S<f32>,
}

shape_spec!(KinematicSpec {
    shape: S<SolidSpec>,
    position: S<[f32; 3]>,
    axis: Option<S<[f32; 3]>>,
    angle_deg: Option<S<f32>>,
    velocity: Option<S<[f32; 3]>>,
    angular_velocity: Option<S<[f32; 3]>>,
    oscillate: Option<S<OscillateSpec>>,
});

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlumeSpec {
    seed: u64,
    origin: S<[f32; 3]>,
    base: S<[f32; 3]>,
    radius: S<f32>,
    speed: S<[f32; 2]>,
    spread: S<f32>,
    jitter: S<f32>,
    recenter: S<f32>,
    per_frame: S<i64>,
    #[serde(default = "fast")]
    conversion: ConversionSpec,
    particle_radius: Option<S<f32>>,
    mask: Option<S<Vec<S<i64>>>>,
    life: Option<S<f32>>,
}

fn fast() -> ConversionSpec {
    ConversionSpec::Fast
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    eye: Option<S<[f32; 3]>>,
    target: Option<S<[f32; 3]>>,
    fov_deg: Option<S<f32>>,
    #[serde(default)]
    snapshots: Vec<S<i64>>,
}

/// A scene file that could not be used: what is wrong, and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneError {
    /// The file's name, as given.
    pub path: String,
    /// The offending field (`sphere[0].radius`), when known.
    pub field: Option<String>,
    /// 1-based line and column, when known.
    pub line_column: Option<(usize, usize)>,
    /// What is wrong.
    pub message: String,
    /// The offending line and a marker under the span, when known.
    pub snippet: Option<String>,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid scene file `{}`", self.path)?;
        if let Some((l, c)) = self.line_column {
            write!(f, " at line {l}, column {c}")?;
        }
        f.write_str(": ")?;
        if let Some(field) = &self.field {
            write!(f, "`{field}`: ")?;
        }
        f.write_str(&self.message)?;
        if let Some(s) = &self.snippet {
            write!(f, "\n{s}")?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneError {}

/// A validated scene, ready to run.
#[derive(Debug, Clone)]
pub struct SceneConfig {
    /// Frames to run.
    pub frames: usize,
    /// Time step, seconds.
    pub dt: f32,
    /// Grid dimensions, one of [`Grids::SIZES`].
    pub grid_size: [usize; 5],
    /// Grid bounds.
    pub bounds: Aabb,
    /// Direction window.
    pub window: DirectionWindow,
    /// How the grid bins directions.
    pub conversion: Conversion,
    /// Cell-table slots.
    pub cell_slots: usize,
    /// Object-list pool entries.
    pub pool_entries: usize,
    /// Culling settings (with the largest particle radius, [`Settings::max_radius`]).
    pub settings: Settings,
    /// The simple shapes (spheres, planes, boxes, oriented boxes, capsules, cylinders), in
    /// index order.
    pub colliders: Vec<Collider<AnyShape>>,
    /// The height fields, in index order (after the simple shapes).
    pub heightfields: Vec<HeightFieldData>,
    /// The meshes, in index order (after the height fields).
    pub meshes: Vec<MeshData>,
    /// The CSG solids, in index order (after the meshes).
    pub csg: Vec<Collider<Solid>>,
    /// The kinematic objects, numbered after every static object.
    pub kinematic: Vec<KinematicBody>,
    /// The emitters, in order.
    pub emitters: Vec<Plume>,
    /// Each emitter's particle group (radius, mask, life), in the emitters' order.
    pub groups: Vec<Group>,
    /// The camera fields the file sets, if it has a `[camera]` table (the program frames
    /// the grid bounds for the others).
    pub camera: Option<CameraOverrides>,
    /// Frames to render.
    pub snapshots: Vec<usize>,
}

/// A height field's samples and placement, owned by the loaded scene
/// ([`HeightFieldData::shape`] borrows them as the core's [`HeightField`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HeightFieldData {
    /// `dims[0] × dims[1]` heights, row-major with rows along z.
    pub heights: Vec<f32>,
    /// Samples along x and z.
    pub dims: [usize; 2],
    /// Position of sample (0, 0) at height 0.
    pub origin: Vec3,
    /// Cell size along x and z.
    pub cell_size: Vec2,
    /// Solid depth below the lowest sample.
    pub depth: f32,
    /// What a hit does.
    pub response: Response,
    /// Collision layers.
    pub layers: u32,
}

impl HeightFieldData {
    /// The core's height field over these samples.
    pub fn shape(&self) -> Result<HeightField<'_>, ShapeError> {
        HeightField::new(
            &self.heights,
            self.dims[0],
            self.dims[1],
            self.origin,
            self.cell_size,
            self.depth,
        )
    }
}

/// A mesh's vertices and triangles, owned by the loaded scene (the core's [`TriMesh`]
/// borrows them, with its hierarchy in [`SceneConfig::bvh_storage`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// Vertices, scaled and translated as the file says.
    pub vertices: Vec<Vec3>,
    /// Vertex indices, three per triangle.
    pub triangles: Vec<[u32; 3]>,
    /// Two-sided shell or closed solid.
    pub mode: MeshMode,
    /// What a hit does.
    pub response: Response,
    /// Collision layers.
    pub layers: u32,
}

/// A CSG tree built at run time: a convex leaf, or a boolean combination of two trees. It
/// is the core's [`Union`], [`Intersection`] and [`Difference`] over itself, so trees nest
/// to any depth; each query costs one `match` per node.
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    /// A sphere.
    Sphere(Sphere),
    /// A half-space.
    HalfSpace(HalfSpace),
    /// An axis-aligned box.
    Cuboid(Cuboid),
    /// An oriented box.
    Obb(Obb),
    /// A capsule.
    Capsule(Capsule),
    /// A cylinder.
    Cylinder(Cylinder),
    /// `a ∪ b`.
    Union(Box<Union<Solid, Solid>>),
    /// `a ∩ b`.
    Intersection(Box<Intersection<Solid, Solid>>),
    /// `a − b`.
    Difference(Box<Difference<Solid, Solid>>),
}

macro_rules! solid_dispatch {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            Solid::Sphere($s) => $e,
            Solid::HalfSpace($s) => $e,
            Solid::Cuboid($s) => $e,
            Solid::Obb($s) => $e,
            Solid::Capsule($s) => $e,
            Solid::Cylinder($s) => $e,
            Solid::Union($s) => $e,
            Solid::Intersection($s) => $e,
            Solid::Difference($s) => $e,
        }
    };
}

impl Shape for Solid {
    #[inline]
    fn cast_local_ray(&self, origin: Vec3, dir: Vec3, max_toi: f32) -> Option<RayHit> {
        solid_dispatch!(self, s => s.cast_local_ray(origin, dir, max_toi))
    }
    #[inline]
    fn local_aabb(&self) -> Aabb {
        solid_dispatch!(self, s => s.local_aabb())
    }
    #[inline]
    fn cast_local_sphere(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_toi: f32,
        radius: f32,
    ) -> Option<RayHit> {
        solid_dispatch!(self, s => s.cast_local_sphere(origin, dir, max_toi, radius))
    }
    #[inline]
    fn supports_radius(&self) -> bool {
        solid_dispatch!(self, s => s.supports_radius())
    }
    #[inline]
    fn distance_lower_bound(&self, region: &Aabb) -> f32 {
        solid_dispatch!(self, s => s.distance_lower_bound(region))
    }
    #[inline]
    fn cone_distance_bound(&self, cone: &Cone) -> Option<f32> {
        solid_dispatch!(self, s => s.cone_distance_bound(cone))
    }
}

impl RaySpans for Solid {
    #[inline]
    fn ray_spans(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> SpanList {
        solid_dispatch!(self, s => s.ray_spans(origin, dir, t_min, t_max))
    }
}

/// How a kinematic object moves: at time `t`, it is at
/// `position + velocity t + amplitude sin(2π t / period)`, rotated by
/// `angular_velocity t` after `rotation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Position at `t = 0`.
    pub position: Vec3,
    /// Rotation at `t = 0`.
    pub rotation: Quat,
    /// Constant linear velocity, units per second.
    pub velocity: Vec3,
    /// Constant angular velocity, radians per second about a world axis.
    pub angular_velocity: Vec3,
    /// Oscillation amplitude and period (seconds), if any.
    pub oscillate: Option<(Vec3, f32)>,
}

impl Motion {
    /// The pose at time `t`: position and rotation. Deterministic (libm's sine).
    #[must_use]
    pub fn pose_at(&self, t: f32) -> (Vec3, Quat) {
        let position = self.position + self.velocity * t + self.offset(t);
        let rotation = Quat::from_scaled_axis(self.angular_velocity * t) * self.rotation;
        (position, rotation)
    }

    fn offset(&self, t: f32) -> Vec3 {
        match self.oscillate {
            None => Vec3::ZERO,
            Some((amplitude, period)) => {
                let (sin, _) = Conversion::Precise.sin_cos(core::f32::consts::TAU * t / period);
                amplitude * sin
            }
        }
    }

    /// Place `object` for the step `[t, t + dt]`: the pose at `t`, and the velocity that
    /// reaches the pose at `t + dt` (the angular velocity as given).
    pub fn place(
        &self,
        object: &mut Kinematic<AnyShape>,
        t: f32,
        dt: f32,
    ) -> Result<(), ShapeError> {
        let (position, rotation) = self.pose_at(t);
        let velocity = self.velocity + (self.offset(t + dt) - self.offset(t)) / dt;
        object.set_pose(position, rotation)?;
        object.set_velocity(velocity, self.angular_velocity)
    }
}

/// A kinematic object of a scene file: the core's object at `t = 0` and its motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicBody {
    /// The object (shape, response, layers), placed for `t = 0`.
    pub object: Kinematic<AnyShape>,
    /// How it moves.
    pub motion: Motion,
}

/// The static objects of a scene file as the core's scene, in index order: the simple
/// shapes, the height fields, the meshes, the CSG solids.
pub type FileScene<'s, 'a> = (
    &'s [Collider<AnyShape>],
    &'s [Collider<HeightField<'a>>],
    &'s [Collider<TriMesh<'a>>],
    &'s [Collider<Solid>],
);

/// The static objects of a loaded scene, borrowing its data ([`SceneConfig::shapes`]).
#[derive(Debug)]
pub struct Shapes<'a> {
    simple: &'a [Collider<AnyShape>],
    heightfields: Vec<Collider<HeightField<'a>>>,
    meshes: Vec<Collider<TriMesh<'a>>>,
    csg: &'a [Collider<Solid>],
}

impl<'a> Shapes<'a> {
    /// The scene to hand to the pipeline and the reference.
    #[must_use]
    pub fn scene(&self) -> FileScene<'_, 'a> {
        (self.simple, &self.heightfields, &self.meshes, self.csg)
    }
}

/// Camera fields a scene file set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraOverrides {
    /// Eye position.
    pub eye: Option<Vec3>,
    /// Point looked at.
    pub target: Option<Vec3>,
    /// Vertical field of view, degrees.
    pub fov_deg: Option<f32>,
}

impl SceneConfig {
    /// The culling mode's name (`sampled` or `conservative`) and its parameters.
    #[must_use]
    pub fn culling_label(&self) -> String {
        culling_label(&self.settings)
    }

    /// Number of objects: every static one and the kinematic ones.
    #[must_use]
    pub fn object_count(&self) -> usize {
        self.colliders.len()
            + self.heightfields.len()
            + self.meshes.len()
            + self.csg.len()
            + self.kinematic.len()
    }

    /// Storage for the meshes' hierarchies, one node array per mesh, for
    /// [`SceneConfig::shapes`].
    #[must_use]
    pub fn bvh_storage(&self) -> Vec<Vec<BvhNode>> {
        self.meshes
            .iter()
            .map(|m| vec![BvhNode::EMPTY; TriMesh::nodes_needed(m.triangles.len())])
            .collect()
    }

    /// The static objects as the core's shapes, borrowing the scene's data and building the
    /// meshes' hierarchies into `bvh` (from [`SceneConfig::bvh_storage`]). The file was
    /// validated, so this fails only with storage that is too small.
    pub fn shapes<'a>(&'a self, bvh: &'a mut [Vec<BvhNode>]) -> Result<Shapes<'a>, ShapeError> {
        if bvh.len() < self.meshes.len() {
            return Err(ShapeError::StorageTooSmall);
        }
        let heightfields = self
            .heightfields
            .iter()
            .map(|h| Ok(Collider::new(h.shape()?, h.response).with_layers(h.layers)))
            .collect::<Result<Vec<_>, ShapeError>>()?;
        let mut meshes = Vec::with_capacity(self.meshes.len());
        for (m, nodes) in self.meshes.iter().zip(bvh.iter_mut()) {
            let mesh = TriMesh::new(&m.vertices, &m.triangles, nodes, m.mode)?;
            meshes.push(Collider::new(mesh, m.response).with_layers(m.layers));
        }
        Ok(Shapes {
            simple: &self.colliders,
            heightfields,
            meshes,
            csg: &self.csg,
        })
    }

    /// The kinematic objects, placed for `t = 0` (the experiment moves them each frame with
    /// their [`Motion`]).
    #[must_use]
    pub fn kinematic_objects(&self) -> Vec<Kinematic<AnyShape>> {
        self.kinematic.iter().map(|k| k.object).collect()
    }
}

/// `sampled(rays=16, error_factor=0.1)` or `conservative`, with the bounces.
#[must_use]
pub fn culling_label(settings: &Settings) -> String {
    let rest = format!(
        "max_bounces={}, nearest_shortcut={}, strategy={:?}",
        settings.max_bounces(),
        settings.nearest_shortcut(),
        settings.strategy()
    );
    match settings.culling() {
        Culling::Sampled { rays, error_factor } => {
            format!("sampled(rays={rays}, error_factor={error_factor}, {rest})")
        }
        Culling::Conservative => format!("conservative({rest})"),
    }
}

/// Parses and validates a scene file's text; `path` is used in messages only.
pub fn parse(path: &str, src: &str) -> Result<SceneConfig, SceneError> {
    let err = Ctx { path, src };
    let spec: FileSpec = toml::from_str(src).map_err(|e| {
        let field = e.span().and_then(|s| key_path_at(src, s.start));
        let mut e2 = err.at(e.span(), field, e.message().trim_end().to_string());
        if e2.line_column.is_none() {
            e2.message = e.to_string();
        }
        e2
    })?;
    build(&err, spec)
}

/// Reads, parses and validates a scene file.
pub fn load(path: &str) -> Result<SceneConfig, SceneError> {
    let src = std::fs::read_to_string(path).map_err(|e| SceneError {
        path: path.to_string(),
        field: None,
        line_column: None,
        message: format!("cannot read it: {e}"),
        snippet: None,
    })?;
    parse(path, &src)
}

struct Ctx<'a> {
    path: &'a str,
    src: &'a str,
}

impl Ctx<'_> {
    fn at(&self, span: Option<Range<usize>>, field: Option<String>, message: String) -> SceneError {
        let (line_column, snippet) = match span {
            Some(span) => {
                let (lc, snip) = locate(self.src, span);
                (Some(lc), Some(snip))
            }
            None => (None, None),
        };
        SceneError {
            path: self.path.to_string(),
            field,
            line_column,
            message,
            snippet,
        }
    }

    fn field<T>(
        &self,
        v: &S<T>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> SceneError {
        self.at(Some(v.span()), Some(field.into()), message.into())
    }
}

/// The dotted path of the key at byte `offset` (`sphere[0].radius`), from the table headers
/// above it and the key on its line; the table's path alone when `offset` is on a header.
/// Inline tables are named by their key.
fn key_path_at(src: &str, offset: usize) -> Option<String> {
    let offset = offset.min(src.len());
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut pos = 0;
    for line in src.split_inclusive('\n') {
        let end = pos + line.len();
        let t = line.trim();
        let is_header = t.starts_with('[');
        if is_header {
            let array = t.starts_with("[[");
            let name: String = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
            if array {
                let n = counts.entry(name.clone()).or_insert(0);
                table = format!("{name}[{n}]");
                *n += 1;
            } else {
                table = name;
            }
        }
        if offset < end || end == src.len() {
            if is_header {
                return (!table.is_empty()).then_some(table);
            }
            let key = line
                .split('=')
                .next()
                .map(str::trim)
                .filter(|k| !k.is_empty() && !k.starts_with('#'))?;
            return Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            });
        }
        pos = end;
    }
    None
}

/// Line and column (1-based) of `span.start`, and the line with a `^` marker under the span.
fn locate(src: &str, span: Range<usize>) -> ((usize, usize), String) {
    let start = span.start.min(src.len());
    let line_start = src[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[start..].find('\n').map_or(src.len(), |i| start + i);
    let line_no = src[..start].matches('\n').count() + 1;
    let col = src[line_start..start].chars().count() + 1;
    let text = src[line_start..line_end].trim_end_matches('\r');
    let width = src[start..span.end.clamp(start, line_end)]
        .chars()
        .count()
        .max(1);
    let gutter = line_no.to_string().len();
    let snippet = format!(
        "{:g$} |\n{line_no} | {text}\n{:g$} | {}{}",
        "",
        "",
        " ".repeat(col - 1),
        "^".repeat(width),
        g = gutter
    );
    ((line_no, col), snippet)
}

fn vec3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

fn build(cx: &Ctx<'_>, spec: FileSpec) -> Result<SceneConfig, SceneError> {
    let frames = *spec.frames.get_ref();
    if frames < 1 {
        return Err(cx.field(
            &spec.frames,
            "frames",
            format!("must be at least 1 (got {frames})"),
        ));
    }
    let dt = *spec.dt.get_ref();
    if !(dt.is_finite() && dt > 0.0) {
        return Err(cx.field(&spec.dt, "dt", format!("must be finite and > 0 (got {dt})")));
    }

    // Grid.
    let g = &spec.grid;
    let size = *g.size.get_ref();
    let grid_size = Grids::SIZES
        .iter()
        .copied()
        .find(|s| s.iter().zip(size.iter()).all(|(&a, &b)| a as i64 == b))
        .ok_or_else(|| {
            let list: Vec<String> = Grids::SIZES.iter().map(|s| format!("{s:?}")).collect();
            cx.field(
                &g.size,
                "grid.size",
                format!("{size:?} is not supported; use one of {}", list.join(", ")),
            )
        })?;
    let b = g.bounds.get_ref();
    let bounds = Aabb::new(vec3(b.min), vec3(b.max));
    if !bounds.is_finite() || !bounds.min.cmplt(bounds.max).all() {
        return Err(cx.field(
            &g.bounds,
            "grid.bounds",
            "must be finite with min < max on every axis",
        ));
    }
    let base = vec3(*g.base.get_ref());
    let az = match &g.azimuth_half_deg {
        None => core::f32::consts::PI,
        Some(v) => degrees(cx, v, "grid.azimuth_half_deg", 180.0)?,
    };
    let el = match &g.elevation_half_deg {
        None => core::f32::consts::FRAC_PI_2,
        Some(v) => degrees(cx, v, "grid.elevation_half_deg", 90.0)?,
    };
    let window = DirectionWindow::around(base, az, el).map_err(|e| {
        cx.field(
            &g.base,
            "grid.base",
            format!("{e} (the base must be finite and non-zero)"),
        )
    })?;
    let cell_slots = count(
        cx,
        g.cell_slots.as_ref(),
        "grid.cell_slots",
        16_384,
        1,
        1 << 26,
    )?;
    let pool_entries = count(
        cx,
        g.pool_entries.as_ref(),
        "grid.pool_entries",
        32_768,
        0,
        1 << 28,
    )?;

    // Culling.
    let c = &spec.culling;
    let max_bounces = count(
        cx,
        c.max_bounces.as_ref(),
        "culling.max_bounces",
        4,
        1,
        1 << 16,
    )? as u32;
    let culling = match c.mode.get_ref() {
        ModeSpec::Sampled => {
            let rays = count(
                cx,
                c.rays.as_ref(),
                "culling.rays",
                16,
                1,
                pentagrid::MAX_RAYS as i64,
            )? as u32;
            let error_factor = c.error_factor.as_ref().map_or(0.1, |v| *v.get_ref());
            Culling::Sampled { rays, error_factor }
        }
        ModeSpec::Conservative => {
            if let Some(v) = &c.rays {
                return Err(cx.field(v, "culling.rays", "applies only to mode = \"sampled\""));
            }
            if let Some(v) = &c.error_factor {
                return Err(cx.field(
                    v,
                    "culling.error_factor",
                    "applies only to mode = \"sampled\"",
                ));
            }
            Culling::Conservative
        }
    };
    let settings = Settings::new(culling, max_bounces)
        .map_err(|e| match (e, &c.error_factor) {
            (ConfigError::InvalidErrorFactor, Some(v)) => {
                cx.field(v, "culling.error_factor", e.to_string())
            }
            _ => cx.field(&c.mode, "culling", e.to_string()),
        })?
        .with_nearest_shortcut(c.nearest_shortcut.unwrap_or(true))
        .with_strategy(match c.strategy {
            None | Some(StrategySpec::Auto) => Strategy::Auto,
            Some(StrategySpec::Grid) => Strategy::Grid,
            Some(StrategySpec::Direct) => Strategy::Direct,
        });

    // Shapes.
    let mut colliders = Vec::new();
    // The first object that cannot grow by a particle radius, for the emitters' check.
    let mut no_radius: Option<String> = None;
    let mut note = |name: &str, supports: bool| {
        if !supports && no_radius.is_none() {
            no_radius = Some(name.to_string());
        }
    };
    let mut simple = |name: String, shape: AnyShape, m: Material<'_>| {
        let (r, layers) = material(cx, &name, m)?;
        note(&name, shape.supports_radius());
        colliders.push(Collider::new(shape, r).with_layers(layers));
        Ok::<(), SceneError>(())
    };
    for (i, s) in spec.sphere.iter().enumerate() {
        let name = format!("sphere[{i}]");
        let v = s.get_ref();
        simple(
            name.clone(),
            if is_inverted(v.inverted.as_ref()) {
                AnyShape::InvertedSphere(Inverted::new(sphere(cx, &name, v)?))
            } else {
                AnyShape::Sphere(sphere(cx, &name, v)?)
            },
            v.material(),
        )?;
    }
    for (i, s) in spec.plane.iter().enumerate() {
        let name = format!("plane[{i}]");
        let v = s.get_ref();
        simple(
            name.clone(),
            AnyShape::HalfSpace(plane(cx, &name, v)?),
            v.material(),
        )?;
    }
    for (i, s) in spec.boxes.iter().enumerate() {
        let name = format!("box[{i}]");
        let v = s.get_ref();
        simple(
            name.clone(),
            if is_inverted(v.inverted.as_ref()) {
                AnyShape::InvertedCuboid(Inverted::new(cuboid(cx, &name, v)?))
            } else {
                AnyShape::Cuboid(cuboid(cx, &name, v)?)
            },
            v.material(),
        )?;
    }
    for (i, s) in spec.obb.iter().enumerate() {
        let name = format!("obb[{i}]");
        let v = s.get_ref();
        simple(
            name.clone(),
            if is_inverted(v.inverted.as_ref()) {
                AnyShape::InvertedObb(Inverted::new(obb(cx, &name, v)?))
            } else {
                AnyShape::Obb(obb(cx, &name, v)?)
            },
            v.material(),
        )?;
    }
    for (i, s) in spec.capsule.iter().enumerate() {
        let name = format!("capsule[{i}]");
        let v = s.get_ref();
        simple(
            name.clone(),
            if is_inverted(v.inverted.as_ref()) {
                AnyShape::InvertedCapsule(Inverted::new(capsule(cx, &name, v)?))
            } else {
                AnyShape::Capsule(capsule(cx, &name, v)?)
            },
            v.material(),
        )?;
    }
    for (i, s) in spec.cylinder.iter().enumerate() {
        let name = format!("cylinder[{i}]");
        let v = s.get_ref();
        simple(
            name.clone(),
            if is_inverted(v.inverted.as_ref()) {
                AnyShape::InvertedCylinder(Inverted::new(cylinder(cx, &name, v)?))
            } else {
                AnyShape::Cylinder(cylinder(cx, &name, v)?)
            },
            v.material(),
        )?;
    }
    let mut heightfields = Vec::new();
    for (i, s) in spec.heightfield.iter().enumerate() {
        let name = format!("heightfield[{i}]");
        let v = s.get_ref();
        let (response, layers) = material(cx, &name, v.material())?;
        let data = heightfield(cx, &name, s, response, layers)?;
        note(&name, data.shape().is_ok_and(|h| h.supports_radius()));
        heightfields.push(data);
    }
    let mut meshes = Vec::new();
    for (i, s) in spec.mesh.iter().enumerate() {
        let name = format!("mesh[{i}]");
        let v = s.get_ref();
        let (response, layers) = material(cx, &name, v.material())?;
        let (data, supports) = mesh(cx, &name, s, response, layers)?;
        note(&name, supports);
        meshes.push(data);
    }
    let mut csg = Vec::new();
    for (i, s) in spec.csg.iter().enumerate() {
        let name = format!("csg[{i}]");
        let v = s.get_ref();
        let shape = csg_node(cx, &name, v)?;
        let (r, layers) = material(cx, &name, v.material())?;
        note(&name, shape.supports_radius());
        csg.push(Collider::new(shape, r).with_layers(layers));
    }
    let mut kinematic = Vec::new();
    for (i, s) in spec.kinematic.iter().enumerate() {
        let name = format!("kinematic[{i}]");
        let body = kinematic_body(cx, &name, s.get_ref(), dt)?;
        note(&name, body.object.shape().supports_radius());
        kinematic.push(body);
    }
    let objects = colliders.len() + heightfields.len() + meshes.len() + csg.len() + kinematic.len();
    if objects > pentagrid::MAX_OBJECTS {
        return Err(cx.at(
            None,
            None,
            format!("more than {} shapes", pentagrid::MAX_OBJECTS),
        ));
    }

    // Emitters.
    if spec.plume.is_empty() {
        return Err(cx.at(
            None,
            Some("plume".into()),
            "the scene needs at least one [[plume]] emitter".into(),
        ));
    }
    let mut emitters = Vec::new();
    let mut groups = Vec::new();
    let mut per_frame_total: u64 = 0;
    for (i, s) in spec.plume.iter().enumerate() {
        let name = format!("plume[{i}]");
        let v = s.get_ref();
        let origin = vec3(*v.origin.get_ref());
        if !origin.is_finite() {
            return Err(cx.field(&v.origin, format!("{name}.origin"), "must be finite"));
        }
        let frame = AngleFrame::with_base(vec3(*v.base.get_ref())).ok_or_else(|| {
            cx.field(
                &v.base,
                format!("{name}.base"),
                "must be finite and non-zero",
            )
        })?;
        let radius = non_negative(cx, &v.radius, &format!("{name}.radius"))?;
        let [lo, hi] = *v.speed.get_ref();
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) {
            return Err(cx.field(
                &v.speed,
                format!("{name}.speed"),
                format!("must be [low, high] with 0 <= low <= high, finite (got [{lo}, {hi}])"),
            ));
        }
        let spread = non_negative(cx, &v.spread, &format!("{name}.spread"))?;
        let jitter = non_negative(cx, &v.jitter, &format!("{name}.jitter"))?;
        let recenter = *v.recenter.get_ref();
        if !(0.0..=1.0).contains(&recenter) {
            return Err(cx.field(
                &v.recenter,
                format!("{name}.recenter"),
                format!("must lie in [0, 1] (got {recenter})"),
            ));
        }
        let per_frame = count(
            cx,
            Some(&v.per_frame),
            &format!("{name}.per_frame"),
            0,
            0,
            MAX_PARTICLES as i64,
        )?;
        per_frame_total += per_frame as u64;
        emitters.push(Plume {
            rng: Rng::new(v.seed),
            frame,
            origin,
            radius,
            speed: (lo, hi),
            spread,
            jitter,
            recenter,
            per_frame,
            conversion: v.conversion.into(),
        });
        groups.push(group(cx, &name, v)?);
    }
    // The pipeline is built for the largest radius, which every object must support.
    let max_radius = groups.iter().map(|g| g.radius).fold(0.0, f32::max);
    if let (Some((i, r)), Some(object)) = (
        spec.plume.iter().enumerate().find_map(|(i, s)| {
            let r = s.get_ref().particle_radius.as_ref()?;
            (*r.get_ref() > 0.0).then_some((i, r))
        }),
        &no_radius,
    ) {
        return Err(cx.field(
            r,
            format!("plume[{i}].particle_radius"),
            format!(
                "a particle radius needs every object to support it (Shape::supports_radius), \
                 and `{object}` does not; use 0 (points)"
            ),
        ));
    }
    let settings = settings
        .with_max_radius(max_radius)
        .map_err(|e| cx.at(None, Some("plume".into()), e.to_string()))?;
    if per_frame_total.saturating_mul(frames as u64) > MAX_PARTICLES {
        return Err(cx.field(
            &spec.frames,
            "frames",
            format!(
                "{frames} frames of {per_frame_total} particles each exceed the limit of {MAX_PARTICLES} particles"
            ),
        ));
    }

    // Camera.
    let mut camera = None;
    let mut snapshots = Vec::new();
    if let Some(c) = &spec.camera {
        let mut o = CameraOverrides::default();
        if let Some(e) = &c.eye {
            o.eye = Some(finite_point(cx, e, "camera.eye")?);
        }
        if let Some(t) = &c.target {
            o.target = Some(finite_point(cx, t, "camera.target")?);
        }
        if let (Some(e), Some(t), Some(ts)) = (o.eye, o.target, &c.target) {
            if e == t {
                return Err(cx.field(ts, "camera.target", "must differ from camera.eye"));
            }
        }
        if let Some(f) = &c.fov_deg {
            let v = *f.get_ref();
            if !(v > 1.0 && v < 179.0) {
                return Err(cx.field(
                    f,
                    "camera.fov_deg",
                    format!("must lie in (1, 179) degrees (got {v})"),
                ));
            }
            o.fov_deg = Some(v);
        }
        for s in &c.snapshots {
            let n = *s.get_ref();
            if n < 1 {
                return Err(cx.field(
                    s,
                    "camera.snapshots",
                    format!("frame numbers start at 1 (got {n})"),
                ));
            }
            snapshots.push(n as usize);
        }
        camera = Some(o);
    }

    Ok(SceneConfig {
        frames: frames as usize,
        dt,
        grid_size,
        bounds,
        window,
        conversion: g.conversion.into(),
        cell_slots,
        pool_entries,
        settings,
        colliders,
        heightfields,
        meshes,
        csg,
        kinematic,
        emitters,
        groups,
        camera,
        snapshots,
    })
}

/// An emitter's particle group: radius, mask and life.
fn group(cx: &Ctx<'_>, name: &str, v: &PlumeSpec) -> Result<Group, SceneError> {
    let radius = match &v.particle_radius {
        None => 0.0,
        Some(r) => non_negative(cx, r, &format!("{name}.particle_radius"))?,
    };
    let mask = match &v.mask {
        None => u32::MAX,
        Some(m) => bit_set(cx, m, &format!("{name}.mask"))?,
    };
    let life = match &v.life {
        None => None,
        Some(l) => {
            let x = *l.get_ref();
            if !(x.is_finite() && x > 0.0) {
                return Err(cx.field(
                    l,
                    format!("{name}.life"),
                    format!("must be finite and > 0 seconds (got {x})"),
                ));
            }
            Some(x)
        }
    };
    Ok(Group { radius, mask, life })
}

fn sphere(cx: &Ctx<'_>, name: &str, v: &SphereSpec) -> Result<Sphere, SceneError> {
    Sphere::new(vec3(*v.center.get_ref()), *v.radius.get_ref()).map_err(|e| match e {
        ShapeError::NonPositiveSize => cx.field(
            &v.radius,
            format!("{name}.radius"),
            format!("must be > 0 (got {})", v.radius.get_ref()),
        ),
        _ if !v.center.get_ref().iter().all(|x| x.is_finite()) => {
            cx.field(&v.center, format!("{name}.center"), e.to_string())
        }
        _ => cx.field(&v.radius, format!("{name}.radius"), e.to_string()),
    })
}

fn plane(cx: &Ctx<'_>, name: &str, v: &PlaneSpec) -> Result<HalfSpace, SceneError> {
    HalfSpace::new(vec3(*v.point.get_ref()), vec3(*v.normal.get_ref())).map_err(|e| {
        if e == ShapeError::NonFinite && !v.point.get_ref().iter().all(|x| x.is_finite()) {
            cx.field(&v.point, format!("{name}.point"), e.to_string())
        } else {
            cx.field(&v.normal, format!("{name}.normal"), e.to_string())
        }
    })
}

fn cuboid(cx: &Ctx<'_>, name: &str, v: &BoxSpec) -> Result<Cuboid, SceneError> {
    Cuboid::from_corners(vec3(*v.min.get_ref()), vec3(*v.max.get_ref())).map_err(|e| {
        if e == ShapeError::NonFinite && !v.min.get_ref().iter().all(|x| x.is_finite()) {
            cx.field(&v.min, format!("{name}.min"), e.to_string())
        } else {
            cx.field(
                &v.max,
                format!("{name}.max"),
                format!("{e} (max must exceed min on every axis)"),
            )
        }
    })
}

/// The rotation of `angle_deg` about `axis` (identity when neither is given).
fn rotation(
    cx: &Ctx<'_>,
    name: &str,
    axis: Option<&S<[f32; 3]>>,
    angle: Option<&S<f32>>,
) -> Result<Quat, SceneError> {
    match (axis, angle) {
        (None, None) => Ok(Quat::IDENTITY),
        (Some(a), angle) => {
            let axis = vec3(*a.get_ref());
            if !axis.is_finite() || axis.length_squared() < 1.0e-12 {
                return Err(cx.field(a, format!("{name}.axis"), "must be finite and non-zero"));
            }
            let deg = angle.map_or(0.0, |d| *d.get_ref());
            if let (false, Some(d)) = (deg.is_finite(), angle) {
                return Err(cx.field(d, format!("{name}.angle_deg"), "must be finite"));
            }
            Ok(Quat::from_axis_angle(axis.normalize(), deg.to_radians()))
        }
        (None, Some(d)) => Err(cx.field(
            d,
            format!("{name}.angle_deg"),
            "needs an `axis` to rotate about",
        )),
    }
}

fn obb(cx: &Ctx<'_>, name: &str, v: &ObbSpec) -> Result<Obb, SceneError> {
    let rotation = rotation(cx, name, v.axis.as_ref(), v.angle_deg.as_ref())?;
    Obb::oriented(
        vec3(*v.center.get_ref()),
        vec3(*v.half_extents.get_ref()),
        rotation,
    )
    .map_err(|e| {
        if e == ShapeError::NonFinite && !v.center.get_ref().iter().all(|x| x.is_finite()) {
            cx.field(&v.center, format!("{name}.center"), e.to_string())
        } else {
            cx.field(
                &v.half_extents,
                format!("{name}.half_extents"),
                e.to_string(),
            )
        }
    })
}

/// The field a capsule's or cylinder's constructor error belongs to.
fn segment_error(
    cx: &Ctx<'_>,
    name: &str,
    (a, b, radius): (&S<[f32; 3]>, &S<[f32; 3]>, &S<f32>),
    e: ShapeError,
) -> SceneError {
    let finite = |v: &S<[f32; 3]>| v.get_ref().iter().all(|x| x.is_finite());
    let r = *radius.get_ref();
    if !finite(a) {
        cx.field(a, format!("{name}.a"), "must be finite")
    } else if !finite(b) {
        cx.field(b, format!("{name}.b"), "must be finite")
    } else if !(r.is_finite() && r > 0.0) {
        cx.field(
            radius,
            format!("{name}.radius"),
            format!("must be finite and > 0 (got {r})"),
        )
    } else if e == ShapeError::ZeroNormal {
        cx.field(
            b,
            format!("{name}.b"),
            "must differ from `a` (the axis has zero length)",
        )
    } else {
        cx.field(b, format!("{name}.b"), e.to_string())
    }
}

fn capsule(cx: &Ctx<'_>, name: &str, v: &CapsuleSpec) -> Result<Capsule, SceneError> {
    Capsule::new(
        vec3(*v.a.get_ref()),
        vec3(*v.b.get_ref()),
        *v.radius.get_ref(),
    )
    .map_err(|e| segment_error(cx, name, (&v.a, &v.b, &v.radius), e))
}

fn cylinder(cx: &Ctx<'_>, name: &str, v: &CylinderSpec) -> Result<Cylinder, SceneError> {
    Cylinder::new(
        vec3(*v.a.get_ref()),
        vec3(*v.b.get_ref()),
        *v.radius.get_ref(),
    )
    .map_err(|e| segment_error(cx, name, (&v.a, &v.b, &v.radius), e))
}

/// Reject response keys on a CSG operand or a kinematic object's shape.
fn no_material(cx: &Ctx<'_>, name: &str, m: Material<'_>, owner: &str) -> Result<(), SceneError> {
    match m.first_set() {
        None => Ok(()),
        Some((key, span)) => Err(cx.at(
            Some(span),
            Some(format!("{name}.{key}")),
            format!("response keys belong on the {owner} table, not on its shape"),
        )),
    }
}

/// A CSG operand (`name` is the operand's path, `csg[0].a`).
fn solid(cx: &Ctx<'_>, name: &str, spec: &S<SolidSpec>) -> Result<Solid, SceneError> {
    let v = spec.get_ref();
    let name = format!("{name}.{}", v.kind());
    no_material(cx, &name, v.material(), "[[csg]]")?;
    no_container(cx, &name, v, "[[csg]]")?;
    Ok(match v {
        SolidSpec::Sphere(s) => Solid::Sphere(sphere(cx, &name, s)?),
        SolidSpec::Plane(s) => Solid::HalfSpace(plane(cx, &name, s)?),
        SolidSpec::Cuboid(s) => Solid::Cuboid(cuboid(cx, &name, s)?),
        SolidSpec::Obb(s) => Solid::Obb(obb(cx, &name, s)?),
        SolidSpec::Capsule(s) => Solid::Capsule(capsule(cx, &name, s)?),
        SolidSpec::Cylinder(s) => Solid::Cylinder(cylinder(cx, &name, s)?),
        SolidSpec::Csg(c) => csg_node(cx, &name, c)?,
    })
}

/// The boolean combination of a `{ op, a, b }` table.
fn csg_node(cx: &Ctx<'_>, name: &str, c: &CsgSpec) -> Result<Solid, SceneError> {
    let a = solid(cx, &format!("{name}.a"), &c.a)?;
    let b = solid(cx, &format!("{name}.b"), &c.b)?;
    Ok(match c.op.get_ref() {
        OpSpec::Union => Solid::Union(Box::new(Union::new(a, b))),
        OpSpec::Intersection => Solid::Intersection(Box::new(Intersection::new(a, b))),
        OpSpec::Difference => Solid::Difference(Box::new(Difference::new(a, b))),
    })
}

/// The response and layers of a table's response keys (see the module docs).
fn material(cx: &Ctx<'_>, name: &str, m: Material<'_>) -> Result<(Response, u32), SceneError> {
    let layers = match m.layers {
        None => u32::MAX,
        Some(l) => bit_set(cx, l, &format!("{name}.layers"))?,
    };
    if m.trigger.is_some_and(|t| *t.get_ref()) {
        // A trigger has no response: only its layers apply.
        let refused = Material {
            layers: None,
            trigger: None,
            ..m
        };
        if let Some((key, span)) = refused.first_set() {
            return Err(cx.at(
                Some(span),
                Some(format!("{name}.{key}")),
                "a trigger has no response: only `layers` applies (this object has trigger = true)"
                    .to_string(),
            ));
        }
        return Ok((Response::trigger(), layers));
    }
    let contact = m.response.map_or(ContactSpec::Bounce, |c| *c.get_ref());
    let only = |v: Option<&S<f32>>, key: &str, applies: &str| match v {
        Some(v) => Err(cx.field(
            v,
            format!("{name}.{key}"),
            format!(
                "applies only to {applies} (this object has response = \"{}\")",
                contact.name()
            ),
        )),
        None => Ok(()),
    };
    let friction_of = |v: Option<&S<f32>>| {
        let f = v.map_or(0.0, |v| *v.get_ref());
        match v {
            Some(s) if !(f.is_finite() && f >= 0.0) => Err(cx.field(
                s,
                format!("{name}.friction"),
                format!("must be finite and >= 0 (got {f})"),
            )),
            _ => Ok(f),
        }
    };
    let mut r = match contact {
        ContactSpec::Bounce => {
            let restitution = m.restitution.map_or(0.5, |v| *v.get_ref());
            if let Some(v) = m.restitution {
                if !(restitution.is_finite() && (0.0..=1.0).contains(&restitution)) {
                    return Err(cx.field(
                        v,
                        format!("{name}.restitution"),
                        format!("must lie in [0, 1] (got {restitution})"),
                    ));
                }
            }
            let friction = friction_of(m.friction)?;
            Response::new(restitution, friction)
                .map_err(|e| cx.at(None, Some(name.to_string()), e.to_string()))?
        }
        ContactSpec::Slide => {
            only(m.restitution, "restitution", "response = \"bounce\"")?;
            let friction = friction_of(m.friction)?;
            Response::slide(friction)
                .map_err(|e| cx.at(None, Some(name.to_string()), e.to_string()))?
        }
        ContactSpec::Stick | ContactSpec::Kill => {
            only(m.restitution, "restitution", "response = \"bounce\"")?;
            let both = "response = \"bounce\" or \"slide\"";
            only(m.friction, "friction", both)?;
            only(m.dampen, "dampen", both)?;
            if contact == ContactSpec::Stick {
                Response::stick()
            } else {
                Response::kill()
            }
        }
    };
    if let Some(v) = m.dampen {
        let d = *v.get_ref();
        r = r.with_dampen(d).map_err(|_| {
            cx.field(
                v,
                format!("{name}.dampen"),
                format!("must lie in [0, 1] (got {d})"),
            )
        })?;
    }
    if let Some(v) = m.lifetime_loss {
        let l = *v.get_ref();
        r = r.with_lifetime_loss(l).map_err(|_| {
            cx.field(
                v,
                format!("{name}.lifetime_loss"),
                format!("must be finite and >= 0 seconds (got {l})"),
            )
        })?;
    }
    if let Some(v) = m.kill_speed {
        let [lo, hi] = *v.get_ref();
        r = r.with_kill_speeds(lo, hi).map_err(|_| {
            cx.field(
                v,
                format!("{name}.kill_speed"),
                format!(
                    "must be [min, max] with 0 <= min <= max, min finite (max may be inf) (got [{lo}, {hi}])"
                ),
            )
        })?;
    }
    Ok((r, layers))
}

/// The bits named by a list of bit indices (0 to 31).
fn bit_set(cx: &Ctx<'_>, v: &S<Vec<S<i64>>>, field: &str) -> Result<u32, SceneError> {
    let mut bits = 0u32;
    for b in v.get_ref() {
        let i = *b.get_ref();
        if !(0..32).contains(&i) {
            return Err(cx.field(b, field, format!("bit indices run from 0 to 31 (got {i})")));
        }
        bits |= 1 << i;
    }
    Ok(bits)
}

fn heightfield(
    cx: &Ctx<'_>,
    name: &str,
    s: &S<HeightFieldSpec>,
    response: Response,
    layers: u32,
) -> Result<HeightFieldData, SceneError> {
    let v = s.get_ref();
    let [nx, nz] = *v.dims.get_ref();
    const MAX_SIDE: i64 = 1 << 16;
    if !((2..=MAX_SIDE).contains(&nx) && (2..=MAX_SIDE).contains(&nz)) {
        return Err(cx.field(
            &v.dims,
            format!("{name}.dims"),
            format!("must be [nx, nz], each from 2 to {MAX_SIDE} (got [{nx}, {nz}])"),
        ));
    }
    let (nx, nz) = (nx as usize, nz as usize);
    let heights = v.heights.get_ref();
    if heights.len() != nx * nz {
        return Err(cx.field(
            &v.heights,
            format!("{name}.heights"),
            format!(
                "needs dims[0] × dims[1] = {} samples (got {})",
                nx * nz,
                heights.len()
            ),
        ));
    }
    if let Some(k) = heights.iter().position(|h| !h.is_finite()) {
        return Err(cx.field(
            &v.heights,
            format!("{name}.heights"),
            format!("must be finite (sample {k} is {})", heights[k]),
        ));
    }
    let origin = finite_point(cx, &v.origin, &format!("{name}.origin"))?;
    let [cx_, cz] = *v.cell_size.get_ref();
    if !(cx_.is_finite() && cz.is_finite() && cx_ > 0.0 && cz > 0.0) {
        return Err(cx.field(
            &v.cell_size,
            format!("{name}.cell_size"),
            format!("must be [x, z], finite and > 0 (got [{cx_}, {cz}])"),
        ));
    }
    let depth = match &v.depth {
        None => 1.0,
        Some(d) => {
            let x = *d.get_ref();
            if !(x.is_finite() && x > 0.0) {
                return Err(cx.field(
                    d,
                    format!("{name}.depth"),
                    format!("must be finite and > 0 (got {x})"),
                ));
            }
            x
        }
    };
    let data = HeightFieldData {
        heights: heights.clone(),
        dims: [nx, nz],
        origin,
        cell_size: Vec2::new(cx_, cz),
        depth,
        response,
        layers,
    };
    data.shape()
        .map_err(|e| cx.field(s, name.to_string(), e.to_string()))?;
    Ok(data)
}

/// A mesh table's data, and whether the mesh supports a particle radius.
fn mesh(
    cx: &Ctx<'_>,
    name: &str,
    s: &S<MeshSpec>,
    response: Response,
    layers: u32,
) -> Result<(MeshData, bool), SceneError> {
    let v = s.get_ref();
    let (vertices, triangles, source) = match (&v.obj, &v.vertices, &v.triangles) {
        (Some(o), None, None) => {
            let (vs, ts) =
                read_obj_file(cx, o).map_err(|m| cx.field(o, format!("{name}.obj"), m))?;
            (vs, ts, (o.span(), format!("{name}.obj")))
        }
        (Some(o), _, _) => {
            return Err(cx.field(
                o,
                format!("{name}.obj"),
                "give either `obj` or `vertices` and `triangles`, not both",
            ));
        }
        (None, Some(vs), Some(ts)) => {
            let n = vs.get_ref().len();
            let mut tris = Vec::with_capacity(ts.get_ref().len());
            for t in ts.get_ref() {
                let idx = *t.get_ref();
                if let Some(&bad) = idx.iter().find(|&&i| !(0..n as i64).contains(&i)) {
                    return Err(cx.field(
                        t,
                        format!("{name}.triangles"),
                        format!(
                            "vertex index {bad} is out of range (the mesh has {n} vertices, numbered from 0)"
                        ),
                    ));
                }
                tris.push(idx.map(|i| i as u32));
            }
            let verts = vs.get_ref().iter().map(|&p| vec3(p)).collect();
            (verts, tris, (vs.span(), format!("{name}.vertices")))
        }
        (None, None, _) => {
            return Err(cx.field(
                s,
                format!("{name}.vertices"),
                "missing: give `vertices` and `triangles`, or `obj`",
            ));
        }
        (None, Some(_), None) => {
            return Err(cx.field(
                s,
                format!("{name}.triangles"),
                "missing: `vertices` need `triangles`",
            ));
        }
    };
    let scale = match &v.scale {
        None => 1.0,
        Some(x) => {
            let k = *x.get_ref();
            if !(k.is_finite() && k > 0.0) {
                return Err(cx.field(
                    x,
                    format!("{name}.scale"),
                    format!("must be finite and > 0 (got {k})"),
                ));
            }
            k
        }
    };
    let translate = match &v.translate {
        None => Vec3::ZERO,
        Some(t) => finite_point(cx, t, &format!("{name}.translate"))?,
    };
    let vertices: Vec<Vec3> = vertices.iter().map(|&p| p * scale + translate).collect();
    if triangles.is_empty() {
        return Err(cx.at(
            Some(source.0),
            Some(source.1),
            "the mesh needs at least one triangle".into(),
        ));
    }
    if let Some(k) = vertices.iter().position(|p| !p.is_finite()) {
        return Err(cx.at(
            Some(source.0),
            Some(source.1),
            format!("vertex {k} is not finite (after scale and translate)"),
        ));
    }
    let mode = match v.mode.as_ref().map(|m| *m.get_ref()) {
        None | Some(MeshModeSpec::TwoSided) => MeshMode::TwoSided,
        Some(MeshModeSpec::Solid) => MeshMode::Solid,
    };
    let mut nodes = vec![BvhNode::EMPTY; TriMesh::nodes_needed(triangles.len())];
    let supports = TriMesh::new(&vertices, &triangles, &mut nodes, mode)
        .map_err(|e| {
            cx.at(
                Some(source.0.clone()),
                Some(source.1.clone()),
                e.to_string(),
            )
        })?
        .supports_radius();
    Ok((
        MeshData {
            vertices,
            triangles,
            mode,
            response,
            layers,
        },
        supports,
    ))
}

/// Read the OBJ file `o` names, relative to the scene file's directory.
fn read_obj_file(cx: &Ctx<'_>, o: &S<String>) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), String> {
    let rel = std::path::Path::new(o.get_ref());
    let path = match std::path::Path::new(cx.path).parent() {
        Some(dir) if rel.is_relative() => dir.join(rel),
        _ => rel.to_path_buf(),
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    read_obj(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The vertices (`v x y z`) and faces (`f a b c ...`, fanned into triangles) of a Wavefront
/// OBJ text; every other line is ignored. Face indices are 1-based, or negative (relative to
/// the vertices read so far); `a/b/c` forms use the first number.
pub fn read_obj(text: &str) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), String> {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let line_no = no + 1;
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let mut xyz = [0.0f32; 3];
                for c in &mut xyz {
                    *c = words
                        .next()
                        .and_then(|w| w.parse::<f32>().ok())
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            format!("line {line_no}: a vertex needs three finite coordinates")
                        })?;
                }
                vertices.push(vec3(xyz));
            }
            Some("f") => {
                let mut face = Vec::new();
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let k: i64 = first
                        .parse()
                        .map_err(|_| format!("line {line_no}: bad vertex index `{w}`"))?;
                    let n = vertices.len() as i64;
                    let i = if k > 0 { k - 1 } else { n + k };
                    if k == 0 || !(0..n).contains(&i) {
                        return Err(format!(
                            "line {line_no}: vertex index {k} is out of range ({n} vertices so far)"
                        ));
                    }
                    face.push(i as u32);
                }
                if face.len() < 3 {
                    return Err(format!("line {line_no}: a face needs at least 3 vertices"));
                }
                for j in 1..face.len() - 1 {
                    triangles.push([face[0], face[j], face[j + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok((vertices, triangles))
}

/// The object and motion of a `[[kinematic]]` table.
fn kinematic_body(
    cx: &Ctx<'_>,
    name: &str,
    v: &KinematicSpec,
    dt: f32,
) -> Result<KinematicBody, SceneError> {
    let kind = v.shape.get_ref();
    let shape_name = format!("{name}.shape.{}", kind.kind());
    no_material(cx, &shape_name, kind.material(), "[[kinematic]]")?;
    no_container(cx, &shape_name, kind, "[[kinematic]]")?;
    let shape = match kind {
        SolidSpec::Sphere(s) => AnyShape::Sphere(sphere(cx, &shape_name, s)?),
        SolidSpec::Cuboid(s) => AnyShape::Cuboid(cuboid(cx, &shape_name, s)?),
        SolidSpec::Obb(s) => AnyShape::Obb(obb(cx, &shape_name, s)?),
        SolidSpec::Capsule(s) => AnyShape::Capsule(capsule(cx, &shape_name, s)?),
        SolidSpec::Cylinder(s) => AnyShape::Cylinder(cylinder(cx, &shape_name, s)?),
        SolidSpec::Plane(_) | SolidSpec::Csg(_) => {
            return Err(cx.field(
                &v.shape,
                format!("{name}.shape"),
                format!(
                    "a kinematic object is a sphere, box, obb, capsule or cylinder (got {})",
                    kind.kind()
                ),
            ));
        }
    };
    let (response, layers) = material(cx, name, v.material())?;
    let position = finite_point(cx, &v.position, &format!("{name}.position"))?;
    let rotation = rotation(cx, name, v.axis.as_ref(), v.angle_deg.as_ref())?;
    let velocity = match &v.velocity {
        None => Vec3::ZERO,
        Some(s) => finite_point(cx, s, &format!("{name}.velocity"))?,
    };
    let angular_velocity = match &v.angular_velocity {
        None => Vec3::ZERO,
        Some(s) => {
            let w = finite_point(cx, s, &format!("{name}.angular_velocity"))?;
            let per_step = w.length() * dt;
            if per_step > MAX_TURN {
                return Err(cx.field(
                    s,
                    format!("{name}.angular_velocity"),
                    format!(
                        "turns {per_step:.3} rad per step; at most {MAX_TURN} (|angular_velocity| dt)"
                    ),
                ));
            }
            w
        }
    };
    let oscillate = match &v.oscillate {
        None => None,
        Some(o) => {
            let o = o.get_ref();
            let amplitude = finite_point(cx, &o.amplitude, &format!("{name}.oscillate.amplitude"))?;
            let period = *o.period.get_ref();
            if !(period.is_finite() && period > 0.0) {
                return Err(cx.field(
                    &o.period,
                    format!("{name}.oscillate.period"),
                    format!("must be finite and > 0 seconds (got {period})"),
                ));
            }
            Some((amplitude, period))
        }
    };
    let motion = Motion {
        position,
        rotation,
        velocity,
        angular_velocity,
        oscillate,
    };
    let mut object = Kinematic::new(shape, response, position, rotation)
        .map_err(|e| cx.field(&v.shape, format!("{name}.shape"), e.to_string()))?
        .with_layers(layers);
    motion
        .place(&mut object, 0.0, dt)
        .map_err(|e| cx.field(&v.position, format!("{name}.position"), e.to_string()))?;
    Ok(KinematicBody { object, motion })
}

fn degrees(cx: &Ctx<'_>, v: &S<f32>, field: &str, max: f32) -> Result<f32, SceneError> {
    let d = *v.get_ref();
    if !(d > 0.0 && d <= max) {
        return Err(cx.field(
            v,
            field,
            format!("must lie in (0, {max}] degrees (got {d})"),
        ));
    }
    // The window's full extents are exactly pi and pi/2.
    Ok(if d == 180.0 {
        core::f32::consts::PI
    } else if d == 90.0 {
        core::f32::consts::FRAC_PI_2
    } else {
        d.to_radians()
    })
}

fn count(
    cx: &Ctx<'_>,
    v: Option<&S<i64>>,
    field: &str,
    default: usize,
    min: i64,
    max: i64,
) -> Result<usize, SceneError> {
    match v {
        None => Ok(default),
        Some(s) => {
            let n = *s.get_ref();
            if n < min || n > max {
                Err(cx.field(s, field, format!("must lie in [{min}, {max}] (got {n})")))
            } else {
                Ok(n as usize)
            }
        }
    }
}

fn non_negative(cx: &Ctx<'_>, v: &S<f32>, field: &str) -> Result<f32, SceneError> {
    let x = *v.get_ref();
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(cx.field(v, field, format!("must be finite and >= 0 (got {x})")))
    }
}

fn finite_point(cx: &Ctx<'_>, v: &S<[f32; 3]>, field: &str) -> Result<Vec3, SceneError> {
    let p = vec3(*v.get_ref());
    if p.is_finite() {
        Ok(p)
    } else {
        Err(cx.field(v, field, "must be finite"))
    }
}
