//! Scene files (TOML): shapes, emitters, grid, culling settings, frames and time step.
//!
//! ```toml
//! frames = 40          # frames to run (>= 1)
//! dt = 0.1             # time step, seconds (> 0)
//!
//! [grid]
//! size = [16, 16, 16, 32, 16]                       # NX, NY, NZ, NU, NV: see SUPPORTED_GRIDS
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
//!
//! [[sphere]]
//! center = [0, 7, 0]
//! radius = 2.5
//! restitution = 0.3         # every shape: in [0, 1], default 0.5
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
//!
//! [camera]                  # optional: the renders' viewpoint
//! eye = [0, 9, 30]
//! target = [0, 8, 0]
//! fov_deg = 50
//! snapshots = [10, 20]      # optional: frames to render as fig5-frameN.png
//! ```
//!
//! Objects are numbered spheres first, then planes, boxes and oriented boxes, each in file
//! order (the index decides only exact ties in time of impact). Every table rejects unknown
//! keys. A file that does not parse, or whose values the core rejects, gives a
//! [`SceneError`] naming the field, with its line and column.

use crate::scenario::{Plume, Rng};
use glam::{Quat, Vec3};
use pentagrid::direction::Frame;
use pentagrid::shape::{AnyShape, Cuboid, HalfSpace, Obb, Sphere};
use pentagrid::{
    Aabb, Collider, ConfigError, Conversion, Culling, DirectionWindow, Response, Settings,
    ShapeError,
};
use serde::Deserialize;
use std::fmt;
use std::ops::Range;
use toml::Spanned;

/// Grid sizes `[NX, NY, NZ, NU, NV]` a scene file may ask for (the grid's dimensions are
/// compile-time constants).
pub const SUPPORTED_GRIDS: [[usize; 5]; 4] = [
    [8, 8, 8, 16, 8],
    [16, 16, 16, 32, 16],
    [32, 32, 32, 32, 16],
    [32, 32, 32, 64, 32],
];

/// Most particles a scene may create over its run (`frames × Σ per_frame`).
pub const MAX_PARTICLES: u64 = 20_000_000;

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
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereSpec {
    center: S<[f32; 3]>,
    radius: S<f32>,
    restitution: Option<S<f32>>,
    friction: Option<S<f32>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneSpec {
    point: S<[f32; 3]>,
    normal: S<[f32; 3]>,
    restitution: Option<S<f32>>,
    friction: Option<S<f32>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxSpec {
    min: S<[f32; 3]>,
    max: S<[f32; 3]>,
    restitution: Option<S<f32>>,
    friction: Option<S<f32>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObbSpec {
    center: S<[f32; 3]>,
    half_extents: S<[f32; 3]>,
    axis: Option<S<[f32; 3]>>,
    angle_deg: Option<S<f32>>,
    restitution: Option<S<f32>>,
    friction: Option<S<f32>>,
}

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
    /// Grid dimensions, one of [`SUPPORTED_GRIDS`].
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
    /// Culling settings.
    pub settings: Settings,
    /// The objects, in index order.
    pub colliders: Vec<Collider<AnyShape>>,
    /// The emitters, in order.
    pub emitters: Vec<Plume>,
    /// The camera fields the file sets, if it has a `[camera]` table (the program frames
    /// the grid bounds for the others).
    pub camera: Option<CameraOverrides>,
    /// Frames to render.
    pub snapshots: Vec<usize>,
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
}

/// `sampled(rays=16, error_factor=0.1)` or `conservative`, with the bounces.
#[must_use]
pub fn culling_label(settings: &Settings) -> String {
    let rest = format!(
        "max_bounces={}, nearest_shortcut={}",
        settings.max_bounces(),
        settings.nearest_shortcut()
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
    let grid_size = SUPPORTED_GRIDS
        .iter()
        .copied()
        .find(|s| s.iter().zip(size.iter()).all(|(&a, &b)| a as i64 == b))
        .ok_or_else(|| {
            let list: Vec<String> = SUPPORTED_GRIDS.iter().map(|s| format!("{s:?}")).collect();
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
        .with_nearest_shortcut(c.nearest_shortcut.unwrap_or(true));

    // Shapes.
    let mut colliders = Vec::new();
    for (i, s) in spec.sphere.iter().enumerate() {
        let name = format!("sphere[{i}]");
        let v = s.get_ref();
        let shape =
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
            })?;
        let r = response(cx, &name, v.restitution.as_ref(), v.friction.as_ref())?;
        colliders.push(Collider::new(AnyShape::Sphere(shape), r));
    }
    for (i, s) in spec.plane.iter().enumerate() {
        let name = format!("plane[{i}]");
        let v = s.get_ref();
        let shape =
            HalfSpace::new(vec3(*v.point.get_ref()), vec3(*v.normal.get_ref())).map_err(|e| {
                if e == ShapeError::NonFinite && !v.point.get_ref().iter().all(|x| x.is_finite()) {
                    cx.field(&v.point, format!("{name}.point"), e.to_string())
                } else {
                    cx.field(&v.normal, format!("{name}.normal"), e.to_string())
                }
            })?;
        let r = response(cx, &name, v.restitution.as_ref(), v.friction.as_ref())?;
        colliders.push(Collider::new(AnyShape::HalfSpace(shape), r));
    }
    for (i, s) in spec.boxes.iter().enumerate() {
        let name = format!("box[{i}]");
        let v = s.get_ref();
        let shape =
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
            })?;
        let r = response(cx, &name, v.restitution.as_ref(), v.friction.as_ref())?;
        colliders.push(Collider::new(AnyShape::Cuboid(shape), r));
    }
    for (i, s) in spec.obb.iter().enumerate() {
        let name = format!("obb[{i}]");
        let v = s.get_ref();
        let rotation = match (&v.axis, &v.angle_deg) {
            (None, None) => Quat::IDENTITY,
            (Some(a), angle) => {
                let axis = vec3(*a.get_ref());
                if !axis.is_finite() || axis.length_squared() < 1.0e-12 {
                    return Err(cx.field(a, format!("{name}.axis"), "must be finite and non-zero"));
                }
                let deg = angle.as_ref().map_or(0.0, |d| *d.get_ref());
                if let (false, Some(d)) = (deg.is_finite(), angle) {
                    return Err(cx.field(d, format!("{name}.angle_deg"), "must be finite"));
                }
                Quat::from_axis_angle(axis.normalize(), deg.to_radians())
            }
            (None, Some(d)) => {
                return Err(cx.field(
                    d,
                    format!("{name}.angle_deg"),
                    "needs an `axis` to rotate about",
                ));
            }
        };
        let shape = Obb::oriented(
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
        })?;
        let r = response(cx, &name, v.restitution.as_ref(), v.friction.as_ref())?;
        colliders.push(Collider::new(AnyShape::Obb(shape), r));
    }
    if colliders.len() > pentagrid::MAX_OBJECTS {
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
    let mut per_frame_total: u64 = 0;
    for (i, s) in spec.plume.iter().enumerate() {
        let name = format!("plume[{i}]");
        let v = s.get_ref();
        let origin = vec3(*v.origin.get_ref());
        if !origin.is_finite() {
            return Err(cx.field(&v.origin, format!("{name}.origin"), "must be finite"));
        }
        let frame = Frame::with_base(vec3(*v.base.get_ref())).ok_or_else(|| {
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
    }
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
        emitters,
        camera,
        snapshots,
    })
}

fn response(
    cx: &Ctx<'_>,
    name: &str,
    restitution_spec: Option<&S<f32>>,
    friction_spec: Option<&S<f32>>,
) -> Result<Response, SceneError> {
    let restitution = restitution_spec.map_or(0.5, |v| *v.get_ref());
    let friction = friction_spec.map_or(0.0, |v| *v.get_ref());
    Response::new(restitution, friction).map_err(|_| match (restitution_spec, friction_spec) {
        (Some(v), _) if !(restitution.is_finite() && (0.0..=1.0).contains(&restitution)) => cx
            .field(
                v,
                format!("{name}.restitution"),
                format!("must lie in [0, 1] (got {restitution})"),
            ),
        (_, Some(v)) => cx.field(
            v,
            format!("{name}.friction"),
            format!("must be finite and >= 0 (got {friction})"),
        ),
        _ => cx.at(None, Some(name.to_string()), "invalid response".into()),
    })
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
