//! # pentagrid-bevy
//!
//! A [Bevy](https://bevy.org) plugin for pentagrid: a static scene and kinematic colliders
//! as a resource, particle buffers as components, a system in [`FixedUpdate`] that steps
//! every buffer on Bevy's [`ComputeTaskPool`], and every hit as a Bevy message
//! ([`ParticleHit`]).
//!
//! It depends on Bevy's `bevy_app`, `bevy_ecs`, `bevy_tasks` and `bevy_time` with their
//! default features off (no reflection, rendering or windowing), and on the glam the Bevy
//! release uses (`docs/embedding.md`, *glam*), so a `bevy::math::Vec3` is a
//! [`glam::Vec3`](pentagrid::glam::Vec3) here.
//!
//! ## What it adds
//! - [`PentagridScene`] (resource): the [pipeline](Pipeline) over a run-time scene of
//!   [`Collider<AnyShape>`] and a fixed set of [`Kinematic<AnyShape>`] objects, on the
//!   paper's grid dimensions ([`PaperGrid`], [`PaperStorage`]). Move the kinematic objects
//!   from your systems with [`PentagridScene::kinematic_mut`]; after each step the plugin
//!   advances them by their velocities ([`Kinematic::advance`]).
//! - [`PentagridSettings`] (resource): gravity and the chunk size of the parallel step.
//! - [`ParticleBuffer`] (component): positions, velocities and an optional radius. Every
//!   entity with one is stepped each fixed tick, in [`Entity`] order.
//! - [`ParticleHit`] (message): one per hit, per buffer in particle order (then bounce).
//! - [`PentagridStats`] (resource): what the steps did and how long they took.
//!
//! ## Bits
//! A buffer's step is [`Pipeline::step_with`]'s, bit for bit, on any number of threads:
//! [`TaskPoolStepper`] splits the particles into chunks that the pool steps at once with the
//! core's split API ([`Pipeline::step_slice`]), inserts the cells first needed in
//! particle order (the only part that changes the pipeline, in the order the single-threaded
//! step meets them), then steps the deferred particles, as `pentagrid-std`'s rayon driver
//! does. The events are sorted by particle and bounce, which is the order
//! [`EventBuffer::sorted`](pentagrid::EventBuffer::sorted) gives the core's. The plugin's
//! test checks both against the core.
//!
//! ## Example
//! ```
//! use bevy_app::{App, TaskPoolPlugin};
//! use pentagrid::glam::Vec3;
//! use pentagrid::shape::{AnyShape, HalfSpace};
//! use pentagrid::{Aabb, Collider, Conversion, DirectionWindow, PaperGrid, Response, Settings};
//! use pentagrid_bevy::{ParticleBuffer, PentagridPlugin, PentagridScene};
//!
//! let ground = HalfSpace::new(Vec3::ZERO, Vec3::Y)?;
//! let grid = PaperGrid::new(
//!     Aabb::new(Vec3::new(-8.0, -1.0, -8.0), Vec3::new(8.0, 15.0, 8.0)),
//!     DirectionWindow::full(Vec3::Y)?,
//!     Conversion::Precise,
//! )?;
//! let scene = PentagridScene::new(
//!     grid,
//!     vec![Collider::new(AnyShape::HalfSpace(ground), Response::default())],
//!     Vec::new(),
//!     Settings::default(),
//! )?;
//! let mut app = App::new();
//! app.add_plugins((TaskPoolPlugin::default(), PentagridPlugin::new(scene)));
//! app.world_mut().spawn(ParticleBuffer::new(vec![Vec3::new(0.0, 1.0, 0.0)], vec![Vec3::ZERO]));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![forbid(unsafe_code)]
#![deny(missing_docs)]

use std::sync::Mutex;
use std::time::Instant;

use bevy_app::{App, FixedUpdate, Plugin};
use bevy_ecs::prelude::*;
use bevy_tasks::{ComputeTaskPool, TaskPool};
use bevy_time::Time;
use pentagrid::events::{EventSink, HitEvent};
use pentagrid::forces::{Forces, Gravity};
use pentagrid::glam::Vec3;
use pentagrid::scene::Scene;
use pentagrid::shape::AnyShape;
use pentagrid::{
    ClearanceKey, Collider, ConfigError, FreeBall, Kinematic, KinematicSet, OnMiss, PaperGrid,
    PaperStorage, Particles, Pipeline, Settings, StepError, StepStats,
};

/// The static scene's type in the pipeline: run-time colliders, allocated once.
pub type SceneRef = &'static [Collider<AnyShape>];

/// The kinematic objects' type in the pipeline.
pub type KinematicRef = &'static mut [Kinematic<AnyShape>];

/// The plugin's pipeline: the paper's grid dimensions over a run-time scene.
pub type ScenePipeline = Pipeline<'static, SceneRef, 16, 16, 16, 32, 16, KinematicRef>;

/// Particles per task of the parallel step unless [`PentagridSettings::chunk`] says otherwise.
pub const DEFAULT_CHUNK: usize = 4096;

/// The static scene, the kinematic objects and the pipeline's tables.
///
/// The pipeline borrows its scene and tables for its whole life, so they are allocated once
/// and kept for the rest of the program (about 1.6 MB for [`PaperStorage`], plus 16 KB per
/// scene of kinematic objects): build one per scene, not one per frame.
#[derive(Resource)]
pub struct PentagridScene {
    pipeline: ScenePipeline,
}

impl PentagridScene {
    /// A pipeline over `scene` and `kinematic` on `grid` with `settings` (see
    /// [`Pipeline::with_kinematic`]; the same errors).
    pub fn new(
        grid: PaperGrid,
        scene: Vec<Collider<AnyShape>>,
        kinematic: Vec<Kinematic<AnyShape>>,
        settings: Settings,
    ) -> Result<PentagridScene, ConfigError> {
        let scene: SceneRef = Box::leak(scene.into_boxed_slice());
        let movers: KinematicRef = Box::leak(kinematic.into_boxed_slice());
        let table: &'static mut [f32] = if movers.is_empty() {
            &mut []
        } else {
            Box::leak(vec![0.0; PaperGrid::POSITION_CELLS].into_boxed_slice())
        };
        let storage: &'static mut PaperStorage = Box::leak(Box::new(PaperStorage::new()));
        let pipeline =
            Pipeline::with_kinematic(grid, scene, movers, settings, storage.as_storage(), table)?;
        Ok(PentagridScene { pipeline })
    }

    /// The pipeline.
    #[must_use]
    pub fn pipeline(&self) -> &ScenePipeline {
        &self.pipeline
    }

    /// The pipeline, to step it outside the plugin's system.
    pub fn pipeline_mut(&mut self) -> &mut ScenePipeline {
        &mut self.pipeline
    }

    /// The kinematic objects, to move between steps ([`Kinematic::set_pose`],
    /// [`Kinematic::set_velocity`]).
    pub fn kinematic_mut(&mut self) -> &mut [Kinematic<AnyShape>] {
        self.pipeline.kinematic_mut()
    }
}

/// How the plugin steps.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct PentagridSettings {
    /// Acceleration applied to every particle's velocity in the pass that moves it
    /// ([`Gravity`]); `None` applies nothing.
    pub gravity: Option<Vec3>,
    /// Particles per task of the parallel step (at least 1). The bits do not depend on it.
    pub chunk: usize,
}

impl Default for PentagridSettings {
    fn default() -> Self {
        PentagridSettings {
            gravity: None,
            chunk: DEFAULT_CHUNK,
        }
    }
}

/// The radius of a buffer's particles.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum BufferRadius {
    /// Points.
    #[default]
    Point,
    /// One radius for every particle (world units, at most [`Settings::max_radius`]).
    Uniform(f32),
    /// One radius per particle (as many as positions).
    Each(Vec<f32>),
}

/// Particles that the plugin steps every fixed tick.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ParticleBuffer {
    /// Positions (world units).
    pub position: Vec<Vec3>,
    /// Velocities (world units per second), as many as positions.
    pub velocity: Vec<Vec3>,
    /// Their radius.
    pub radius: BufferRadius,
    /// Each particle's free ball, carried from tick to tick ([`pentagrid::clearance`]):
    /// resized with the buffer; entries that no longer match their particle stay true.
    balls: Vec<FreeBall>,
    /// The tables the balls were built from.
    key: ClearanceKey,
}

impl ParticleBuffer {
    /// Point particles.
    #[must_use]
    pub fn new(position: Vec<Vec3>, velocity: Vec<Vec3>) -> ParticleBuffer {
        ParticleBuffer {
            position,
            velocity,
            radius: BufferRadius::Point,
            balls: Vec::new(),
            key: ClearanceKey::NONE,
        }
    }

    /// The same particles with `radius`.
    #[must_use]
    pub fn with_radius(mut self, radius: BufferRadius) -> ParticleBuffer {
        self.radius = radius;
        self
    }

    /// The core's view of the buffer, with its free balls (the bits are those of a view
    /// without them; a step moves a particle that stays inside its ball without reading the
    /// position table). Errors: [`StepError::LengthMismatch`] and
    /// [`StepError::InvalidRadius`] (a negative or non-finite radius) as [`Particles`] reports
    /// them.
    pub fn particles(&mut self) -> Result<Particles<'_>, StepError> {
        let n = self.position.len();
        if self.balls.len() != n {
            // Particles added or removed: the new entries know nothing; the others, matched
            // to whichever particle now has their index, are still free of every object.
            self.balls.resize(n, FreeBall::UNKNOWN);
        }
        let p = Particles::new(&mut self.position, &mut self.velocity)?;
        let p = match &self.radius {
            BufferRadius::Point => p,
            BufferRadius::Uniform(r) => p.with_radius(*r)?,
            BufferRadius::Each(r) => p.with_radii(r)?,
        };
        p.with_clearance(&mut self.balls, &mut self.key)
    }
}

/// One hit of one buffer's particle.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct ParticleHit {
    /// The entity of the [`ParticleBuffer`].
    pub buffer: Entity,
    /// The hit; `hit.particle` indexes the buffer.
    pub hit: HitEvent,
}

/// What the plugin's steps did.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct PentagridStats {
    /// Fixed ticks stepped.
    pub frames: u64,
    /// Particle steps, over every buffer and tick.
    pub particles: u64,
    /// Hits reported ([`ParticleHit`] messages written).
    pub events: u64,
    /// Buffers whose step failed (a length mismatch, a bad radius or `dt`; they are left
    /// unchanged).
    pub errors: u64,
    /// The last tick's counters, summed over its buffers.
    pub last: StepStats,
    /// Wall-clock time of the last tick's steps, milliseconds.
    pub last_ms: f64,
    /// Wall-clock time of every tick's steps, milliseconds.
    pub total_ms: f64,
}

/// Adds the resources, the [`ParticleHit`] message and the stepping system
/// ([`PentagridStep`], in [`FixedUpdate`]). Needs a [`ComputeTaskPool`] (Bevy's
/// `TaskPoolPlugin`, part of `MinimalPlugins` and `DefaultPlugins`) and `bevy_time`'s
/// `TimePlugin` for the fixed clock.
pub struct PentagridPlugin {
    scene: Mutex<Option<PentagridScene>>,
    settings: PentagridSettings,
}

impl PentagridPlugin {
    /// A plugin for `scene` with default [`PentagridSettings`].
    #[must_use]
    pub fn new(scene: PentagridScene) -> PentagridPlugin {
        PentagridPlugin {
            scene: Mutex::new(Some(scene)),
            settings: PentagridSettings::default(),
        }
    }

    /// The same plugin with `settings`.
    #[must_use]
    pub fn with_settings(mut self, settings: PentagridSettings) -> PentagridPlugin {
        self.settings = settings;
        self
    }
}

impl Plugin for PentagridPlugin {
    fn build(&self, app: &mut App) {
        let scene = self.scene.lock().ok().and_then(|mut s| s.take());
        if let Some(scene) = scene {
            app.insert_resource(scene);
        }
        app.insert_resource(self.settings)
            .init_resource::<PentagridStats>()
            .init_resource::<BevyStepper>()
            .add_message::<ParticleHit>()
            .add_systems(FixedUpdate, step_buffers.in_set(PentagridStep));
    }
}

/// The plugin's step in [`FixedUpdate`]: order systems that move the kinematic objects or
/// feed the buffers `.before(PentagridStep)`, and those that read the results
/// `.after(PentagridStep)` (or in `FixedPostUpdate`).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PentagridStep;

/// The plugin's stepper, kept between ticks so that a tick allocates only when it grows.
#[derive(Resource, Default)]
struct BevyStepper {
    stepper: TaskPoolStepper,
    events: Vec<HitEvent>,
}

/// The plugin's system ([`PentagridStep`]): steps every [`ParticleBuffer`] by the fixed clock's `dt`, in
/// [`Entity`] order, on the [`ComputeTaskPool`]; writes its hits as [`ParticleHit`]
/// messages; then advances the kinematic objects by `dt`.
fn step_buffers(
    time: Res<Time>,
    scene: Option<ResMut<PentagridScene>>,
    settings: Res<PentagridSettings>,
    mut stats: ResMut<PentagridStats>,
    mut stepper: ResMut<BevyStepper>,
    mut buffers: Query<(Entity, &mut ParticleBuffer)>,
    mut hits: MessageWriter<ParticleHit>,
) {
    let Some(mut scene) = scene else {
        return;
    };
    let dt = time.delta_secs();
    let start = Instant::now();
    let pool = ComputeTaskPool::get_or_init(TaskPool::default);
    let BevyStepper { stepper, events } = &mut *stepper;
    stepper.chunk = settings.chunk.max(1);
    let mut order: Vec<(Entity, Mut<'_, ParticleBuffer>)> = buffers.iter_mut().collect();
    order.sort_unstable_by_key(|(e, _)| *e);
    let mut tick = StepStats::default();
    for (entity, buffer) in &mut order {
        let Ok(mut particles) = buffer.particles() else {
            stats.errors += 1;
            continue;
        };
        events.clear();
        let step = match settings.gravity {
            Some(g) => stepper.step(
                pool,
                &mut scene.pipeline,
                &mut particles,
                dt,
                &Gravity(g),
                events,
            ),
            None => stepper.step(pool, &mut scene.pipeline, &mut particles, dt, &(), events),
        };
        match step {
            Ok(s) => {
                tick.merge(&s);
                stats.events += events.len() as u64;
                let buffer = *entity;
                hits.write_batch(events.iter().map(|&hit| ParticleHit { buffer, hit }));
            }
            Err(_) => stats.errors += 1,
        }
    }
    advance_kinematic(scene.kinematic_mut(), dt);
    let ms = start.elapsed().as_secs_f64() * 1.0e3;
    stats.frames += 1;
    stats.particles += tick.particles;
    stats.last = tick;
    stats.last_ms = ms;
    stats.total_ms += ms;
}

/// Advances every kinematic object by `dt` ([`Kinematic::advance`]), as the plugin does after
/// each tick's steps; an object whose advance fails (a non-finite pose) stays where it was.
pub fn advance_kinematic(kinematic: &mut [Kinematic<AnyShape>], dt: f32) {
    for k in kinematic {
        let _ = k.advance(dt);
    }
}

/// Steps a [`Pipeline`] on a Bevy [`TaskPool`] with the bits, the counters and the events
/// of [`Pipeline::step_with`] (see the [crate docs](crate)), whatever the pool's thread
/// count and the chunk size.
#[derive(Debug)]
pub struct TaskPoolStepper {
    chunk: usize,
    chunks: Vec<Chunk>,
}

impl Default for TaskPoolStepper {
    fn default() -> Self {
        TaskPoolStepper::new(DEFAULT_CHUNK)
    }
}

/// One task's queues, kept between steps.
#[derive(Debug, Default)]
struct Chunk {
    /// `(index in chunk, cell key)` of the particles whose cell had no entry.
    missing: Vec<(u32, u32)>,
    events: Vec<HitEvent>,
    stats: StepStats,
}

/// Collects events into a `Vec`.
struct Collect<'a>(&'a mut Vec<HitEvent>);

impl EventSink for Collect<'_> {
    #[inline]
    fn hit(&mut self, event: HitEvent) {
        self.0.push(event);
    }
}

impl TaskPoolStepper {
    /// A stepper with `chunk` particles per task (at least 1).
    #[must_use]
    pub fn new(chunk: usize) -> TaskPoolStepper {
        TaskPoolStepper {
            chunk: chunk.max(1),
            chunks: Vec::new(),
        }
    }

    /// Advance every particle by `dt` with `forces`, as [`Pipeline::step_with`] would, on
    /// `pool`; the hits are appended to `events`, sorted by particle and bounce.
    ///
    /// Errors (nothing is changed): [`StepError::InvalidDt`], [`StepError::LengthMismatch`],
    /// [`StepError::InvalidRadius`], [`StepError::RadiusAboveMax`] (above the pipeline's
    /// `max_radius`).
    #[allow(clippy::too_many_arguments)]
    pub fn step<
        S,
        const NX: usize,
        const NY: usize,
        const NZ: usize,
        const NU: usize,
        const NV: usize,
        K,
        G,
    >(
        &mut self,
        pool: &TaskPool,
        pipeline: &mut Pipeline<'_, S, NX, NY, NZ, NU, NV, K>,
        particles: &mut Particles<'_>,
        dt: f32,
        forces: &G,
        events: &mut Vec<HitEvent>,
    ) -> Result<StepStats, StepError>
    where
        S: Scene + Sync,
        K: KinematicSet + Sync,
        G: Forces + Sync,
    {
        pipeline.check(particles)?;
        let frame = pipeline.begin_frame(dt)?;
        // Free balls tied to the pipeline before the split, so that the parts carry them.
        pipeline.prepare(particles);
        let count = particles.len().div_ceil(self.chunk);
        if self.chunks.len() < count {
            self.chunks.resize_with(count, Chunk::default);
        }
        let chunks = &mut self.chunks[..count];
        let mut parts = split(particles, self.chunk);

        // 1. Step every chunk; queue the particles whose cell has no entry yet.
        {
            let pipe = &*pipeline;
            let frame = &frame;
            pool.scope(|s| {
                for (part, c) in parts.iter_mut().zip(chunks.iter_mut()) {
                    s.spawn(async move {
                        c.missing.clear();
                        c.events.clear();
                        c.stats = StepStats::default();
                        let Chunk {
                            missing,
                            events,
                            stats,
                        } = c;
                        pipe.step_slice(
                            frame,
                            part,
                            forces,
                            stats,
                            |i, key| missing.push((i as u32, key)),
                            &mut Collect(events),
                        );
                    });
                }
            });
        }

        // 2. Insert the missing cells in particle order.
        let mut stats = StepStats::default();
        let mut deferred = false;
        for c in chunks.iter() {
            for &(_, key) in &c.missing {
                pipeline.insert_cell(key, &mut stats);
                deferred = true;
            }
        }

        // 3. Step the deferred particles; their cells are in the table now, or never will be.
        if deferred {
            let pipe = &*pipeline;
            let frame = &frame;
            pool.scope(|s| {
                for (part, c) in parts.iter_mut().zip(chunks.iter_mut()) {
                    if c.missing.is_empty() {
                        continue;
                    }
                    s.spawn(async move {
                        let Chunk {
                            missing,
                            events,
                            stats,
                        } = c;
                        for &(i, _) in missing.iter() {
                            pipe.step_one(
                                frame,
                                part,
                                i as usize,
                                OnMiss::Exact,
                                stats,
                                &mut Collect(events),
                            );
                        }
                    });
                }
            });
        }

        let first = events.len();
        for c in chunks.iter() {
            stats.merge(&c.stats);
            events.extend_from_slice(&c.events);
        }
        events[first..].sort_unstable_by_key(HitEvent::key);
        pipeline.end_frame(&frame, &mut stats);
        Ok(stats)
    }
}

/// `particles` as consecutive views of `chunk` particles (the last may be shorter).
fn split<'p>(particles: &'p mut Particles<'_>, chunk: usize) -> Vec<Particles<'p>> {
    let mut out = Vec::with_capacity(particles.len().div_ceil(chunk.max(1)));
    let mut rest = particles.range_mut(0, usize::MAX);
    while !rest.is_empty() {
        let (head, tail) = rest.split(chunk.max(1));
        out.push(head);
        rest = tail;
    }
    out
}
