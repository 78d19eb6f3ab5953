//! Scene files: `scenes/paper.toml` is the paper's experiment bit for bit, the documented
//! format parses, and invalid files name the field and the line.

use glam::Vec3;
use pentagrid::{
    CellEntry, Conversion, PaperGrid, PaperStorage, Particles, Pipeline, PlaneEntry, PoolEntry,
    Settings, Storage, Strategy,
};
use pentagrid_cli::experiment::{Group, Population};
use pentagrid_cli::scene_file::{self, SceneError};
use pentagrid_scenarios::scenario::paper;

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter().map(|x| x.to_array().map(f32::to_bits)).collect()
}

fn paper_toml() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/paper.toml")).unwrap()
}

#[test]
fn paper_toml_is_the_paper_experiment_bit_for_bit() {
    let config = scene_file::parse("paper.toml", &paper_toml()).unwrap();
    assert_eq!(config.frames, paper::FRAMES);
    assert_eq!(config.dt, paper::DT);
    assert_eq!(config.grid_size, [16, 16, 16, 32, 16]);
    assert_eq!(config.bounds, paper::bounds());
    assert_eq!(
        config.settings,
        Settings::sampled(16, 0.1, 4)
            .unwrap()
            .with_strategy(Strategy::Grid)
    );
    assert_eq!(config.cell_slots, 16_384);
    assert_eq!(config.pool_entries, 32_768);
    let plume = paper::plume();
    let e = &config.emitters[0];
    assert_eq!(
        (
            e.origin,
            e.radius,
            e.speed,
            e.spread,
            e.jitter,
            e.recenter,
            e.per_frame,
            e.conversion,
            e.frame
        ),
        (
            plume.origin,
            plume.radius,
            plume.speed,
            plume.spread,
            plume.jitter,
            plume.recenter,
            plume.per_frame,
            plume.conversion,
            plume.frame
        )
    );

    // The file's scene (a slice of run-time shapes) against the paper's (a tuple of arrays).
    let scene = paper::scene();
    let mut storage = Box::new(PaperStorage::new());
    let mut a = Pipeline::new(
        paper::grid(Conversion::Precise),
        &scene,
        config.settings,
        storage.as_storage(),
    )
    .unwrap();
    let grid = PaperGrid::new(config.bounds, config.window, config.conversion).unwrap();
    let mut near = vec![Default::default(); PaperGrid::POSITION_CELLS];
    let mut cells: Vec<CellEntry> = (0..config.cell_slots).map(|_| CellEntry::EMPTY).collect();
    let mut pool = vec![PoolEntry::EMPTY; config.pool_entries];
    let mut planes = vec![PlaneEntry::EMPTY; PaperGrid::POSITION_CELLS];
    let colliders = &config.colliders[..];
    let mut b = Pipeline::new(
        grid,
        colliders,
        config.settings,
        Storage::new(&mut near, &mut cells, &mut pool).with_planes(&mut planes),
    )
    .unwrap();
    let mut pa = Population::new(vec![paper::plume()]);
    let mut pb = Population::new(config.emitters.clone());
    for frame in 1..=20 {
        pa.advance();
        pb.advance();
        assert_eq!(
            bits(&pa.velocity),
            bits(&pb.velocity),
            "emission differs at frame {frame}"
        );
        let sa = a
            .step(
                &mut Particles::new(&mut pa.position, &mut pa.velocity).unwrap(),
                paper::DT,
            )
            .unwrap();
        let sb = b
            .step(
                &mut Particles::new(&mut pb.position, &mut pb.velocity).unwrap(),
                config.dt,
            )
            .unwrap();
        assert_eq!(sa, sb, "frame {frame}");
        assert_eq!(bits(&pa.position), bits(&pb.position), "frame {frame}");
        assert_eq!(bits(&pa.velocity), bits(&pb.velocity), "frame {frame}");
    }
}

/// The example in the module documentation is a valid scene.
#[test]
fn documented_example_parses() {
    let src = include_str!("../src/scene_file.rs");
    let mut inside = false;
    let mut example = String::new();
    for line in src.lines() {
        let Some(doc) = line.strip_prefix("//!") else {
            continue;
        };
        let doc = doc.strip_prefix(' ').unwrap_or(doc);
        if doc.starts_with("```") {
            if inside {
                break;
            }
            inside = doc == "```toml";
            continue;
        }
        if inside {
            example.push_str(doc);
            example.push('\n');
        }
    }
    assert!(
        example.contains("[[kinematic]]"),
        "example found: {example}"
    );
    let c = scene_file::parse("doc", &example).unwrap();
    // Spheres, planes, boxes (one a trigger zone), oriented boxes, capsules, cylinders.
    assert_eq!(c.colliders.len(), 7);
    assert_eq!(
        c.colliders
            .iter()
            .filter(|o| o.response.is_trigger())
            .count(),
        1
    );
    assert_eq!(
        (c.heightfields.len(), c.meshes.len(), c.csg.len()),
        (1, 1, 1)
    );
    assert_eq!(c.kinematic.len(), 1);
    assert_eq!(c.object_count(), 11);
    assert_eq!(c.emitters.len(), 1);
    assert_eq!(
        c.groups,
        vec![Group {
            radius: 0.0,
            mask: 0b11,
            life: Some(6.0)
        }]
    );
    assert_eq!(c.snapshots, vec![10, 20]);
}

fn error(text: &str) -> SceneError {
    scene_file::parse("t.toml", text).expect_err("must be rejected")
}

#[test]
fn errors_name_the_field_and_line() {
    let p = paper_toml();
    let line = |needle: &str, t: &str| t.lines().position(|l| l.starts_with(needle)).unwrap() + 1;

    let t = p.replacen("radius = 2.5", "radius = 0", 1);
    let e = error(&t);
    assert_eq!(e.field.as_deref(), Some("sphere[0].radius"));
    assert_eq!(e.line_column.map(|l| l.0), Some(line("radius = 0", &t)));
    assert!(e.to_string().contains("must be > 0"), "{e}");
    assert!(
        e.to_string().contains("radius = 0\n"),
        "the snippet shows the line: {e}"
    );

    let t = p.replacen("friction = 0.2", "friction = -1", 1);
    let e = error(&t);
    assert_eq!(e.field.as_deref(), Some("sphere[0].friction"));

    let t = p.replacen(
        "restitution = 0.3\nfriction = 0.2\n\n[[plume]]",
        "restitution = 0.3\nfriction = 0.2\nbounce = 1\n\n[[plume]]",
        1,
    );
    let e = error(&t);
    assert_eq!(e.field.as_deref(), Some("plane[0].bounce"), "{e}");

    let t = p.replacen(
        "[culling]\nmode = \"sampled\"",
        "[culling]\nmode = \"conservative\"",
        1,
    );
    let e = error(&t);
    assert_eq!(e.field.as_deref(), Some("culling.rays"), "{e}");

    let t = p.replacen("speed = [3.0, 5.0]", "speed = [5.0, 3.0]", 1);
    assert_eq!(error(&t).field.as_deref(), Some("plume[0].speed"));

    let t = p.replacen(
        "base = [0, 1, 0]            #",
        "base = [0, 0, 0]            #",
        1,
    );
    assert_eq!(error(&t).field.as_deref(), Some("grid.base"));

    let t = p.replacen(
        "bounds = { min = [-12, -1, -12], max = [12, 23, 12] }",
        "bounds = { min = [12, -1, -12], max = [12, 23, 12] }",
        1,
    );
    assert_eq!(error(&t).field.as_deref(), Some("grid.bounds"));

    let t = p.replacen("frames = 40", "frames = 0", 1);
    assert_eq!(error(&t).field.as_deref(), Some("frames"));

    let t = p.replacen("per_frame = 5000", "per_frame = 5000000", 1);
    assert!(error(&t).message.contains("exceed the limit"));

    let t = p.replace("[[plume]]", "[[plume_]]");
    assert!(error(&t).message.contains("unknown field `plume_`"));

    let no_plume = p.split("[[plume]]").next().unwrap().to_string() + "[camera]\n";
    assert!(error(&no_plume).message.contains("at least one [[plume]]"));

    let t = p.replacen("dt = 0.1", "dt = nan", 1);
    assert_eq!(error(&t).field.as_deref(), Some("dt"));
}

#[test]
fn box_and_obb_errors_name_their_fields() {
    let base = paper_toml();
    let with = |shape: &str| format!("{base}\n{shape}\n");
    let e = error(&with("[[box]]\nmin = [1, 1, 1]\nmax = [0, 2, 2]"));
    assert_eq!(e.field.as_deref(), Some("box[0].max"), "{e}");
    let e = error(&with(
        "[[obb]]\ncenter = [0, 0, 0]\nhalf_extents = [1, -1, 1]",
    ));
    assert_eq!(e.field.as_deref(), Some("obb[0].half_extents"), "{e}");
    let e = error(&with(
        "[[obb]]\ncenter = [0, 0, 0]\nhalf_extents = [1, 1, 1]\nangle_deg = 30",
    ));
    assert_eq!(e.field.as_deref(), Some("obb[0].angle_deg"), "{e}");
    let e = error(&with(
        "[[obb]]\ncenter = [0, 0, 0]\nhalf_extents = [1, 1, 1]\naxis = [0, 0, 0]\nangle_deg = 30",
    ));
    assert_eq!(e.field.as_deref(), Some("obb[0].axis"), "{e}");
    let ok = scene_file::parse("t", &with("[[obb]]\ncenter = [0, 3, 0]\nhalf_extents = [1, 1, 1]\naxis = [0, 1, 0]\nangle_deg = 30\n[[box]]\nmin = [3, 0, 3]\nmax = [4, 1, 4]")).unwrap();
    assert_eq!(ok.colliders.len(), 4);
}

// ---------------------------------------------------------------------------------------
// Every shape, response option, kinematic object and particle group.

use pentagrid::events::{EventSink, HitEvent, NoEvents};
use pentagrid::shape::{AnyShape, MeshMode};
use pentagrid::{reference, Contact, Grid, Kinematic, Response};
use pentagrid_cli::experiment::{self, FrameView};
use pentagrid_cli::report::FrameReport;
use pentagrid_cli::scene_file::SceneConfig;
use pentagrid_std::parallel::StepMode;

/// A small scene with every new table, each key on its own line.
const ALL: &str = r#"frames = 3
dt = 0.1

[grid]
size = [8, 8, 8, 16, 8]
bounds = { min = [-8, -1, -8], max = [8, 15, 8] }
base = [0, 1, 0]

[culling]
mode = "conservative"

[[sphere]]
center = [0, 6, 0]
radius = 1.5
response = "bounce"
restitution = 0.4

[[plane]]
point = [0, 0, 0]
normal = [0, 1, 0]

[[capsule]]
a = [-4, 1, 3]
b = [-2, 1, 3]
radius = 0.5
response = "slide"
friction = 0.3

[[cylinder]]
a = [4, 0, 3]
b = [4, 2, 3]
radius = 0.6
response = "stick"
layers = [1, 3]

[[heightfield]]
origin = [-6, 0, -6]
cell_size = [2, 2]
dims = [3, 2]
heights = [0, 1, 0, 0, 1, 0]
depth = 0.5

[[mesh]]
vertices = [[1, 3, -4], [3, 3, -4], [2, 5, -4], [2, 4, -2]]
triangles = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
mode = "solid"
scale = 1
translate = [0, 0, 0]
kill_speed = [0, 50]

[[csg]]
op = "difference"
a = { box = { min = [-6, 0, 4], max = [-4, 2, 6] } }
b = { csg = { op = "union", a = { sphere = { center = [-5, 2, 5], radius = 0.7 } }, b = { box = { min = [-5.2, 1.5, 3.9], max = [-4.8, 2.1, 6.1] } } } }
dampen = 0.25
lifetime_loss = 0.5

[[kinematic]]
shape = { sphere = { center = [0, 0, 0], radius = 0.8 } }
position = [0, 3, 0]
axis = [0, 1, 0]
angle_deg = 10
velocity = [0.5, 0, 0]
angular_velocity = [0, 1, 0]
oscillate = { amplitude = [1, 0, 0], period = 2 }
response = "kill"

[[plume]]
seed = 1
origin = [0, 0.5, 0]
base = [0, 1, 0]
radius = 1
speed = [6, 8]
spread = 0.3
jitter = 0.1
recenter = 0.05
per_frame = 300
particle_radius = 0
mask = [0, 2]
life = 0.8

[[plume]]
seed = 2
origin = [0, 9, 0]
base = [0, -1, 0]
radius = 7
speed = [8, 10]
spread = 0.05
jitter = 0.02
recenter = 0.1
per_frame = 300
mask = [1]
"#;

/// Run `frames` frames of the experiment on a loaded scene, as `pentagrid run` does.
fn run_config<
    const NX: usize,
    const NY: usize,
    const NZ: usize,
    const NU: usize,
    const NV: usize,
>(
    config: &SceneConfig,
    frames: usize,
) -> (Vec<FrameReport>, Population) {
    let grid =
        Grid::<NX, NY, NZ, NU, NV>::new(config.bounds, config.window, config.conversion).unwrap();
    let mut bvh = config.bvh_storage();
    let shapes = config.shapes(&mut bvh).unwrap();
    let mut near = vec![Default::default(); Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS];
    let mut cells: Vec<CellEntry> = (0..config.cell_slots).map(|_| CellEntry::EMPTY).collect();
    let mut pool = vec![PoolEntry::EMPTY; config.pool_entries];
    let mut planes = vec![PlaneEntry::EMPTY; Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS];
    let mut movers = config.kinematic_objects();
    let mut table = vec![0.0; Grid::<NX, NY, NZ, NU, NV>::POSITION_CELLS];
    let mut pipeline = Pipeline::with_kinematic(
        grid,
        shapes.scene(),
        &mut movers[..],
        config.settings,
        Storage::new(&mut near, &mut cells, &mut pool).with_planes(&mut planes),
        &mut table,
    )
    .unwrap();
    let mut population = Population::with_groups(config.emitters.clone(), &config.groups);
    let (dt, bodies) = (config.dt, &config.kinematic);
    let reports = experiment::run(
        &mut pipeline,
        &mut population,
        frames,
        dt,
        StepMode::Fused,
        |objects: &mut &mut [Kinematic<AnyShape>], frame| {
            for (o, b) in objects.iter_mut().zip(bodies) {
                b.motion
                    .place(o, (frame - 1) as f32 * dt, dt)
                    .map_err(|e| e.to_string())?;
            }
            Ok(())
        },
        |_: FrameView<'_>| {},
    )
    .unwrap();
    (reports, population)
}

/// Which objects were hit (by index).
struct Objects(Vec<bool>);

impl EventSink for Objects {
    fn hit(&mut self, event: HitEvent) {
        if let Some(o) = self.0.get_mut(event.object as usize) {
            *o = true;
        }
    }
}

/// The brute-force reference alone over `frames` frames, recording which objects are hit.
fn objects_hit(config: &SceneConfig, frames: usize) -> Vec<bool> {
    let mut bvh = config.bvh_storage();
    let shapes = config.shapes(&mut bvh).unwrap();
    let scene = shapes.scene();
    let mut movers = config.kinematic_objects();
    let mut population = Population::with_groups(config.emitters.clone(), &config.groups);
    let mut hit = Objects(vec![false; config.object_count()]);
    let dt = config.dt;
    for frame in 1..=frames {
        population.age(dt);
        population.advance();
        for (o, b) in movers.iter_mut().zip(&config.kinematic) {
            b.motion.place(o, (frame - 1) as f32 * dt, dt).unwrap();
        }
        for mut view in population.views().unwrap() {
            let max_bounces = config.settings.max_bounces();
            reference::step_with(
                &scene,
                &movers[..],
                &mut view,
                dt,
                &Settings::default().with_max_bounces(max_bounces),
                &(),
                &mut hit,
            )
            .unwrap();
        }
    }
    hit.0
}

#[test]
fn every_new_table_parses_with_its_values() {
    let c = scene_file::parse("all.toml", ALL).unwrap();
    assert_eq!(c.colliders.len(), 4); // sphere, plane, capsule, cylinder
    assert_eq!(c.object_count(), 8);
    assert!(matches!(c.colliders[2].shape, AnyShape::Capsule(_)));
    assert!(matches!(c.colliders[3].shape, AnyShape::Cylinder(_)));

    let sphere = c.colliders[0].response;
    assert_eq!(
        (sphere.contact(), sphere.restitution()),
        (Contact::Bounce, 0.4)
    );
    assert_eq!(c.colliders[1].response, Response::default());
    assert_eq!(c.colliders[1].layers, u32::MAX);
    let capsule = c.colliders[2].response;
    assert_eq!(capsule, Response::slide(0.3).unwrap());
    assert_eq!(c.colliders[3].response, Response::stick());
    assert_eq!(c.colliders[3].layers, 0b1010);

    let hf = &c.heightfields[0];
    assert_eq!((hf.dims, hf.depth), ([3, 2], 0.5));
    assert_eq!(hf.heights, vec![0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    let shape = hf.shape().unwrap();
    assert_eq!(shape.height_at(-4.0, -6.0), Some(1.0));

    let mesh = &c.meshes[0];
    assert_eq!((mesh.vertices.len(), mesh.triangles.len()), (4, 4));
    assert_eq!(mesh.mode, MeshMode::Solid);
    assert_eq!(mesh.response.kill_speeds(), (0.0, 50.0));

    let csg = &c.csg[0];
    assert_eq!(
        csg.response,
        Response::default()
            .with_dampen(0.25)
            .unwrap()
            .with_lifetime_loss(0.5)
            .unwrap()
    );
    // The difference's bite: a ray down the middle of the box enters at the bottom of the
    // sphere's hole (y = 2 - 0.7), not at the box's top.
    use pentagrid::shape::Shape;
    let hit = csg
        .shape
        .cast_local_ray(Vec3::new(-5.0, 5.0, 5.0), Vec3::NEG_Y, 10.0)
        .unwrap();
    assert!((hit.toi - (5.0 - 1.3)).abs() < 1e-4, "{hit:?}");
    // Off the hole and the slot, the box's top.
    let hit = csg
        .shape
        .cast_local_ray(Vec3::new(-5.8, 5.0, 4.2), Vec3::NEG_Y, 10.0)
        .unwrap();
    assert!((hit.toi - 3.0).abs() < 1e-5, "{hit:?}");

    let k = &c.kinematic[0];
    assert_eq!(k.object.response, Response::kill());
    assert_eq!(k.motion.velocity, Vec3::new(0.5, 0.0, 0.0));
    assert_eq!(k.motion.oscillate, Some((Vec3::X, 2.0)));
    // The pose follows the documented motion: a quarter period in, the full amplitude.
    let (p, _) = k.motion.pose_at(0.5);
    assert!((p - Vec3::new(0.25 + 1.0, 3.0, 0.0)).length() < 1e-5, "{p}");

    assert_eq!(
        c.groups,
        vec![
            Group {
                radius: 0.0,
                mask: 0b101,
                life: Some(0.8)
            },
            Group {
                radius: 0.0,
                mask: 0b10,
                life: None
            }
        ]
    );
}

#[test]
fn every_new_table_runs_without_misses_in_conservative_mode() {
    let c = scene_file::parse("all.toml", ALL).unwrap();
    let (reports, population) = run_config::<8, 8, 8, 16, 8>(&c, 12);
    assert_eq!(reports.len(), 12);
    for r in &reports {
        assert_eq!(r.missed, 0, "frame {}", r.frame);
        assert_eq!(r.collisions, r.reference_collisions, "frame {}", r.frame);
        assert_eq!(r.counters.accounted(), r.particles, "frame {}", r.frame);
    }
    let total = |f: fn(&FrameReport) -> u64| reports.iter().map(f).sum::<u64>();
    assert!(total(|r| r.collisions) > 0);
    assert!(
        total(|r| r.counters.killed) > 0,
        "the kinematic sphere kills"
    );
    assert!(total(|r| r.counters.stuck) > 0, "the cylinder holds");
    // Particles of the first emitter live 0.8 s: some have run out after 12 frames of 0.1 s.
    let last = reports.last().unwrap().lifetimes.unwrap();
    assert!(total(|r| r.lifetimes.map_or(0, |l| l.expired)) > 0);
    assert_eq!(last.dead, population.dead());
    assert_eq!(population.len(), 12 * 600);
}

#[test]
fn features_toml_uses_every_table_and_hits_every_object() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/features.toml");
    let c = scene_file::load(path).unwrap();
    let kinds: Vec<&str> = c
        .colliders
        .iter()
        .map(|k| match k.shape {
            AnyShape::Sphere(_) => "sphere",
            AnyShape::HalfSpace(_) => "plane",
            AnyShape::Cuboid(_) => "box",
            AnyShape::Obb(_) => "obb",
            AnyShape::Capsule(_) => "capsule",
            AnyShape::Cylinder(_) => "cylinder",
            AnyShape::InvertedCuboid(_)
            | AnyShape::InvertedSphere(_)
            | AnyShape::InvertedObb(_)
            | AnyShape::InvertedCapsule(_)
            | AnyShape::InvertedCylinder(_) => "container",
        })
        .collect();
    for kind in ["sphere", "plane", "box", "obb", "capsule", "cylinder"] {
        assert!(kinds.contains(&kind), "{kind}");
    }
    assert!(!c.heightfields.is_empty() && !c.csg.is_empty() && !c.kinematic.is_empty());
    // One mesh inline, one from the OBJ file next to the scene (a pyramid: 5 vertices,
    // 6 triangles once its quad base is split), scaled by 1.5 and moved.
    assert_eq!(c.meshes.len(), 2);
    assert_eq!(c.meshes[1].triangles.len(), 6);
    assert!(c.meshes[1].vertices.contains(&Vec3::new(8.0, 2.25, -8.0)));
    // Every response kind and option, layers, groups with their own masks and lives.
    let responses: Vec<Response> = c
        .colliders
        .iter()
        .map(|k| k.response)
        .chain(c.heightfields.iter().map(|h| h.response))
        .chain(c.meshes.iter().map(|m| m.response))
        .chain(c.csg.iter().map(|k| k.response))
        .chain(c.kinematic.iter().map(|k| k.object.response))
        .collect();
    for contact in [
        Contact::Bounce,
        Contact::Slide,
        Contact::Stick,
        Contact::Kill,
    ] {
        assert!(
            responses.iter().any(|r| r.contact() == contact),
            "{contact:?}"
        );
    }
    assert!(responses.iter().any(|r| r.dampen() > 0.0));
    assert!(responses.iter().any(|r| r.lifetime_loss() > 0.0));
    assert!(responses
        .iter()
        .any(|r| r.kill_speeds() != (0.0, f32::INFINITY)));
    assert!(c.colliders.iter().any(|k| k.layers != u32::MAX));
    assert!(c.groups[0].mask != c.groups[1].mask);
    assert!(c.groups.iter().any(|g| g.life.is_some()));
    assert!(c.kinematic.iter().any(|k| k.motion.oscillate.is_some()));
    assert!(c
        .kinematic
        .iter()
        .any(|k| k.motion.angular_velocity != Vec3::ZERO));

    let hit = objects_hit(&c, c.frames);
    let missing: Vec<usize> = (0..hit.len()).filter(|&k| !hit[k]).collect();
    assert!(missing.is_empty(), "objects never hit: {missing:?}");
}

#[test]
fn features_toml_runs_without_misses() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/features.toml");
    let c = scene_file::load(path).unwrap();
    assert_eq!(c.grid_size, [16, 16, 16, 32, 16]);
    let (reports, _) = run_config::<16, 16, 16, 32, 16>(&c, 10);
    for r in &reports {
        assert_eq!(r.missed, 0, "frame {}", r.frame);
    }
    assert!(reports.iter().map(|r| r.collisions).sum::<u64>() > 0);
}

#[test]
fn tank_toml_keeps_its_drops_in_the_tank() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/tank.toml");
    let c = scene_file::load(path).unwrap();
    assert!(matches!(c.colliders[0].shape, AnyShape::Sphere(_)));
    assert!(matches!(c.colliders[1].shape, AnyShape::InvertedSphere(_)));
    assert!(matches!(c.colliders[2].shape, AnyShape::InvertedCuboid(_)));
    let (reports, _) = run_config::<16, 16, 16, 32, 16>(&c, 30);
    for r in &reports {
        assert_eq!(r.missed, 0, "frame {}", r.frame);
    }
    assert!(reports.iter().map(|r| r.collisions).sum::<u64>() > 0);
    let hit = objects_hit(&c, c.frames);
    assert!(hit.iter().all(|h| *h), "objects hit: {hit:?}");
}

#[test]
fn a_container_is_not_a_csg_operand_or_a_kinematic_shape() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/tank.toml"))
        .unwrap();
    let csg = format!(
        "{base}[[csg]]\nop = \"union\"\n\
         a = {{ box = {{ min = [0, 0, 0], max = [1, 1, 1], inverted = true }} }}\n\
         b = {{ sphere = {{ center = [0, 0, 0], radius = 1 }} }}\n"
    );
    let e = scene_file::parse("c.toml", &csg).unwrap_err();
    assert!(e.to_string().contains("inverted"), "{e}");
    let kin = format!(
        "{base}[[kinematic]]\nshape = {{ sphere = {{ center = [0, 0, 0], radius = 1, \
         inverted = true }} }}\nposition = [0, 0, 0]\n"
    );
    let e = scene_file::parse("k.toml", &kin).unwrap_err();
    assert!(e.to_string().contains("inverted"), "{e}");
}

/// Emitters with different masks keep their particles in blocks, each exactly what the
/// emitter alone would have made.
#[test]
fn groups_keep_each_emitters_particles_together() {
    let c = scene_file::parse("all.toml", ALL).unwrap();
    let mut both = Population::with_groups(c.emitters.clone(), &c.groups);
    let mut first = Population::new(vec![c.emitters[0].clone()]);
    let mut second = Population::new(vec![c.emitters[1].clone()]);
    for _ in 0..4 {
        both.advance();
        first.advance();
        second.advance();
    }
    let n = first.len();
    assert_eq!(both.len(), n + second.len());
    assert_eq!(bits(&both.position[..n]), bits(&first.position));
    assert_eq!(bits(&both.velocity[..n]), bits(&first.velocity));
    assert_eq!(bits(&both.position[n..]), bits(&second.position));
    assert_eq!(bits(&both.velocity[n..]), bits(&second.velocity));
    let views = both.views().unwrap();
    assert_eq!(views.len(), 2);
    assert_eq!((views[0].mask(), views[1].mask()), (0b101, 0b10));
    assert_eq!((views[0].len(), views[1].base()), (n, n));
    drop(views);
    // The first emitter's particles have 0.8 s to live, the second's for ever.
    assert!(both.life[..n].iter().all(|&l| l == 0.8));
    assert!(both.life[n..].iter().all(|&l| l == f32::INFINITY));
}

/// A particle whose life runs out stops where it is, stays, and is counted.
#[test]
fn lifetimes_run_out_and_are_counted() {
    let t = ALL.replacen("life = 0.8\n", "life = 0.25\n", 1);
    let c = scene_file::parse("t.toml", &t).unwrap();
    let mut pop = Population::with_groups(vec![c.emitters[0].clone()], &c.groups[..1]);
    let dt = 0.1;
    let mut expired = Vec::new();
    for _ in 0..5 {
        expired.push(pop.age(dt));
        pop.advance();
    }
    // Emitted at frames 1, 2: 0.25 s run out at the start of frames 4 and 5.
    assert_eq!(expired, vec![0, 0, 0, 300, 300]);
    assert_eq!(pop.dead(), 600);
    assert!(pop.velocity[..600].iter().all(|v| *v == Vec3::ZERO));
    assert!(pop.velocity[600..].iter().all(|v| *v != Vec3::ZERO));
    // Dead particles are stepped at rest: they stay.
    let before = pop.position.clone();
    let scene: &[pentagrid::Collider<AnyShape>] = &c.colliders;
    for mut v in pop.views().unwrap() {
        reference::step_with(
            &scene,
            &(),
            &mut v,
            dt,
            &Settings::default(),
            &(),
            &mut NoEvents,
        )
        .unwrap();
    }
    assert_eq!(bits(&pop.position[..600]), bits(&before[..600]));
}

#[test]
fn obj_reader_reads_vertices_and_faces() {
    let text = "# a quad and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\n\
                f 1/1/1 2/2/1 3/3/1 4/4/1\nf -4 -3 -1 # relative\ng ignored\n";
    let (v, t) = scene_file::read_obj(text).unwrap();
    assert_eq!(v.len(), 4);
    assert_eq!(t, vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]);
    let e = scene_file::read_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err();
    assert!(e.contains("line 3") && e.contains("out of range"), "{e}");
    let e = scene_file::read_obj("v 0 0\n").unwrap_err();
    assert!(e.contains("line 1"), "{e}");
    let e = scene_file::read_obj("v 0 0 0\nf 1 1\n").unwrap_err();
    assert!(e.contains("at least 3"), "{e}");
}

/// Replace `from` by `to` in `base`: the file must be rejected naming `field`, at the line
/// and column where `at` starts inside `to`, with a message containing `says`.
#[track_caller]
fn rejects(base: &str, from: &str, to: &str, at: &str, field: &str, says: &str) {
    assert_eq!(base.matches(from).count(), 1, "`{from}` must be unique");
    let text = base.replacen(from, to, 1);
    let e = error(&text);
    let offset = text.find(to).unwrap() + to.find(at).expect("`at` inside `to`");
    let line = text[..offset].matches('\n').count() + 1;
    let column = text[..offset].rsplit('\n').next().unwrap().chars().count() + 1;
    assert_eq!(e.field.as_deref(), Some(field), "{e}");
    assert_eq!(e.line_column, Some((line, column)), "{e}");
    assert!(e.to_string().contains(says), "{e}");
}

#[test]
fn new_shape_errors_name_field_line_and_column() {
    let r = |from: &str, to: &str, at: &str, field: &str, says: &str| {
        rejects(ALL, from, to, at, field, says)
    };
    // Capsule and cylinder.
    r(
        "radius = 0.5\nresponse = \"slide\"",
        "radius = -0.5\nresponse = \"slide\"",
        "-0.5",
        "capsule[0].radius",
        "> 0",
    );
    r(
        "a = [-4, 1, 3]",
        "a = [-4, nan, 3]",
        "[-4",
        "capsule[0].a",
        "finite",
    );
    r(
        "a = [-4, 1, 3]",
        "a = [-4, 1, 3]\nlength = 2",
        "length",
        "capsule[0].length",
        "unknown field",
    );
    r(
        "b = [4, 2, 3]",
        "b = [4, 0, 3]",
        "[4, 0",
        "cylinder[0].b",
        "must differ from `a`",
    );
    r(
        "radius = 0.6",
        "radius = \"wide\"",
        "\"wide\"",
        "cylinder[0].radius",
        "invalid type",
    );
    // Height field.
    r(
        "dims = [3, 2]",
        "dims = [3, 1]",
        "[3, 1]",
        "heightfield[0].dims",
        "each from 2",
    );
    r(
        "heights = [0, 1, 0, 0, 1, 0]",
        "heights = [0, 1, 0, 0, 1]",
        "[0",
        "heightfield[0].heights",
        "= 6 samples (got 5)",
    );
    r(
        "heights = [0, 1, 0, 0, 1, 0]",
        "heights = [0, 1, 0, 0, inf, 0]",
        "[0",
        "heightfield[0].heights",
        "sample 4",
    );
    r(
        "cell_size = [2, 2]",
        "cell_size = [2, 0]",
        "[2, 0]",
        "heightfield[0].cell_size",
        "> 0",
    );
    r(
        "depth = 0.5",
        "depth = 0",
        "0",
        "heightfield[0].depth",
        "> 0",
    );
    r(
        "origin = [-6, 0, -6]",
        "origin = [-6, 0, -inf]",
        "[-6",
        "heightfield[0].origin",
        "finite",
    );
    r(
        "depth = 0.5",
        "depth = 0.5\nsize = 3",
        "size",
        "heightfield[0].size",
        "unknown field",
    );
    // Mesh.
    r(
        "[0, 1, 3], [0, 3, 2]",
        "[0, 1, 4], [0, 3, 2]",
        "[0, 1, 4]",
        "mesh[0].triangles",
        "vertex index 4 is out of range",
    );
    r(
        "[0, 1, 3], [0, 3, 2]",
        "[0, 1, -1], [0, 3, 2]",
        "[0, 1, -1]",
        "mesh[0].triangles",
        "index -1",
    );
    r(
        "[[1, 3, -4], [3",
        "[[1, nan, -4], [3",
        "[[1",
        "mesh[0].vertices",
        "not finite",
    );
    r(
        "mode = \"solid\"",
        "mode = \"closed\"",
        "\"closed\"",
        "mesh[0].mode",
        "unknown variant `closed`",
    );
    r("scale = 1", "scale = -2", "-2", "mesh[0].scale", "> 0");
    r(
        "translate = [0, 0, 0]",
        "translate = [0, inf, 0]",
        "[0",
        "mesh[0].translate",
        "finite",
    );
    r(
        "scale = 1",
        "scale = 1\nobj = \"x.obj\"",
        "\"x.obj\"",
        "mesh[0].obj",
        "not both",
    );
    r(
        "scale = 1",
        "scale = 1\nsmooth = true",
        "smooth",
        "mesh[0].smooth",
        "unknown field",
    );
    // CSG: the operation, the operands (nested too), response keys on operands.
    r(
        "op = \"difference\"",
        "op = \"xor\"",
        "\"xor\"",
        "csg[0].op",
        "unknown variant `xor`",
    );
    r(
        "a = { box = { min = [-6, 0, 4]",
        "a = { cone = { min = [-6, 0, 4]",
        "cone",
        "csg[0].a",
        "unknown variant `cone`",
    );
    r(
        "radius = 0.7 }",
        "radius = -0.7 }",
        "-0.7",
        "csg[0].b.csg.a.sphere.radius",
        "must be > 0",
    );
    r(
        "max = [-4.8, 2.1, 6.1]",
        "max = [-5.3, 2.1, 6.1]",
        "[-5.3",
        "csg[0].b.csg.b.box.max",
        "max must exceed min",
    );
    r(
        "max = [-4, 2, 6] } }",
        "max = [-4, 2, 6], friction = 1 } }",
        "1 } }",
        "csg[0].a.box.friction",
        "belong on the [[csg]] table",
    );
    r(
        "lifetime_loss = 0.5\n\n[[kinematic]]",
        "lifetime_loss = 0.5\nnot = true\n\n[[kinematic]]",
        "not",
        "csg[0].not",
        "unknown field",
    );
}

#[test]
fn response_errors_name_field_line_and_column() {
    let r = |from: &str, to: &str, at: &str, field: &str, says: &str| {
        rejects(ALL, from, to, at, field, says)
    };
    r(
        "response = \"bounce\"",
        "response = \"bouncy\"",
        "\"bouncy\"",
        "sphere[0].response",
        "unknown variant `bouncy`",
    );
    r(
        "restitution = 0.4",
        "restitution = 1.4",
        "1.4",
        "sphere[0].restitution",
        "[0, 1]",
    );
    r(
        "friction = 0.3",
        "friction = 0.3\nrestitution = 0.5",
        "0.5",
        "capsule[0].restitution",
        "applies only to response = \"bounce\"",
    );
    r(
        "friction = 0.3",
        "friction = -0.3",
        "-0.3",
        "capsule[0].friction",
        ">= 0",
    );
    r(
        "response = \"stick\"",
        "response = \"stick\"\nfriction = 0.1",
        "0.1",
        "cylinder[0].friction",
        "(this object has response = \"stick\")",
    );
    r(
        "response = \"stick\"",
        "response = \"stick\"\ndampen = 0.1",
        "0.1",
        "cylinder[0].dampen",
        "applies only to",
    );
    r(
        "dampen = 0.25",
        "dampen = 1.25",
        "1.25",
        "csg[0].dampen",
        "[0, 1]",
    );
    r(
        "lifetime_loss = 0.5",
        "lifetime_loss = -1",
        "-1",
        "csg[0].lifetime_loss",
        ">= 0",
    );
    r(
        "kill_speed = [0, 50]",
        "kill_speed = [5, 1]",
        "[5, 1]",
        "mesh[0].kill_speed",
        "0 <= min <= max",
    );
    r(
        "kill_speed = [0, 50]",
        "kill_speed = [0, inf]\nlayers = [1, 32]",
        "32",
        "mesh[0].layers",
        "0 to 31 (got 32)",
    );
    r(
        "layers = [1, 3]",
        "layers = [-1]",
        "-1",
        "cylinder[0].layers",
        "(got -1)",
    );
    r(
        "layers = [1, 3]",
        "layers = 3",
        "3",
        "cylinder[0].layers",
        "invalid type",
    );
    // `inf` is a valid top speed.
    let ok = ALL.replacen("kill_speed = [0, 50]", "kill_speed = [2, inf]", 1);
    let c = scene_file::parse("t", &ok).unwrap();
    assert_eq!(c.meshes[0].response.kill_speeds(), (2.0, f32::INFINITY));
}

#[test]
fn kinematic_errors_name_field_line_and_column() {
    let r = |from: &str, to: &str, at: &str, field: &str, says: &str| {
        rejects(ALL, from, to, at, field, says)
    };
    r(
        "shape = { sphere = { center = [0, 0, 0], radius = 0.8 } }",
        "shape = { plane = { point = [0, 0, 0], normal = [0, 1, 0] } }",
        "{ plane",
        "kinematic[0].shape",
        "sphere, box, obb, capsule or cylinder (got plane)",
    );
    r(
        "radius = 0.8 } }",
        "radius = 0 } }",
        "0 } }",
        "kinematic[0].shape.sphere.radius",
        "> 0",
    );
    r(
        "radius = 0.8 } }",
        "radius = 0.8, layers = [1] } }",
        "[1] } }",
        "kinematic[0].shape.sphere.layers",
        "[[kinematic]]",
    );
    r(
        "position = [0, 3, 0]",
        "position = [0, nan, 0]",
        "[0",
        "kinematic[0].position",
        "finite",
    );
    r(
        "angle_deg = 10",
        "angle_deg = inf",
        "inf",
        "kinematic[0].angle_deg",
        "finite",
    );
    r(
        "axis = [0, 1, 0]",
        "axis = [0, 0, 0]",
        "[0, 0, 0]",
        "kinematic[0].axis",
        "non-zero",
    );
    r(
        "velocity = [0.5, 0, 0]",
        "velocity = [0.5, 0, inf]",
        "[0.5",
        "kinematic[0].velocity",
        "finite",
    );
    r(
        "angular_velocity = [0, 1, 0]",
        "angular_velocity = [0, 3, 0]",
        "[0, 3",
        "kinematic[0].angular_velocity",
        "at most 0.2",
    );
    r(
        "period = 2 }",
        "period = 0 }",
        "0 }",
        "kinematic[0].oscillate.period",
        "> 0",
    );
    r(
        "amplitude = [1, 0, 0]",
        "amplitude = [1, 0, nan]",
        "[1, 0, nan]",
        "kinematic[0].oscillate.amplitude",
        "finite",
    );
    r(
        "period = 2 }",
        "period = 2, phase = 1 }",
        "phase",
        "kinematic[0].oscillate",
        "unknown field `phase`",
    );
    r(
        "response = \"kill\"",
        "response = \"kill\"\nspin = 1",
        "spin",
        "kinematic[0].spin",
        "unknown field",
    );
    r(
        "response = \"kill\"",
        "response = \"kill\"\nrestitution = 0.5",
        "0.5",
        "kinematic[0].restitution",
        "applies only to",
    );
}

#[test]
fn emitter_group_errors_name_field_line_and_column() {
    let r = |from: &str, to: &str, at: &str, field: &str, says: &str| {
        rejects(ALL, from, to, at, field, says)
    };
    r(
        "particle_radius = 0",
        "particle_radius = -0.1",
        "-0.1",
        "plume[0].particle_radius",
        ">= 0",
    );
    r(
        "mask = [0, 2]",
        "mask = [0, 40]",
        "40",
        "plume[0].mask",
        "0 to 31 (got 40)",
    );
    r(
        "mask = [0, 2]",
        "mask = \"all\"",
        "\"all\"",
        "plume[0].mask",
        "invalid type",
    );
    r(
        "life = 0.8",
        "life = 0",
        "0",
        "plume[0].life",
        "> 0 seconds",
    );
    r(
        "life = 0.8",
        "life = -inf",
        "-inf",
        "plume[0].life",
        "> 0 seconds",
    );
    r(
        "life = 0.8",
        "life = 0.8\nlifetime = 3",
        "lifetime",
        "plume[0].lifetime",
        "unknown field",
    );
    // Spheres, planes, boxes and capsules grow by a particle radius; a cylinder does not: a
    // radius is refused, naming the emitter and the first object that cannot grow by it.
    r(
        "particle_radius = 0",
        "particle_radius = 0.05",
        "0.05",
        "plume[0].particle_radius",
        "`cylinder[0]` does not",
    );
    // The second emitter's radius is found when the first one sets 0.
    r(
        "per_frame = 300\nmask = [1]",
        "per_frame = 300\nmask = [1]\nparticle_radius = 0.1",
        "0.1",
        "plume[1].particle_radius",
        "`cylinder[0]` does not",
    );
}

#[test]
fn obj_errors_name_the_obj_field() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    let with_obj = ALL.replacen(
        "vertices = [[1, 3, -4], [3, 3, -4], [2, 5, -4], [2, 4, -2]]\ntriangles = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]",
        "obj = \"m.obj\"",
        1,
    );
    std::fs::write(&scene, &with_obj).unwrap();
    let line = with_obj
        .lines()
        .position(|l| l == "obj = \"m.obj\"")
        .unwrap()
        + 1;
    // Missing file.
    let e = scene_file::load(scene.to_str().unwrap()).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("mesh[0].obj"), "{e}");
    assert_eq!(e.line_column, Some((line, 7)), "{e}");
    assert!(e.message.contains("cannot read"), "{e}");
    // A bad face.
    std::fs::write(
        dir.path().join("m.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    )
    .unwrap();
    let e = scene_file::load(scene.to_str().unwrap()).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("mesh[0].obj"), "{e}");
    assert!(e.message.contains("line 4"), "{e}");
    // A good file, found next to the scene whatever the working directory.
    std::fs::write(
        dir.path().join("m.obj"),
        "v 1 3 -4\nv 3 3 -4\nv 2 5 -4\nv 2 4 -2\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let c = scene_file::load(scene.to_str().unwrap()).unwrap();
    let inline = scene_file::parse("all.toml", ALL).unwrap();
    assert_eq!(c.meshes, inline.meshes);
}

/// Every event's object and fate, and the particles' final state, over `frames` reference
/// frames of a loaded scene.
struct Entries(Vec<u64>, u64);

impl EventSink for Entries {
    fn hit(&mut self, event: HitEvent) {
        if event.fate == pentagrid::Fate::Passed {
            if let Some(o) = self.0.get_mut(event.object as usize) {
                *o += 1;
            }
        } else {
            self.1 += 1;
        }
    }
}

fn reference_run(config: &SceneConfig, frames: usize) -> (Population, Entries) {
    let mut bvh = config.bvh_storage();
    let shapes = config.shapes(&mut bvh).unwrap();
    let scene = shapes.scene();
    let mut movers = config.kinematic_objects();
    let mut population = Population::with_groups(config.emitters.clone(), &config.groups);
    let mut entries = Entries(vec![0; config.object_count()], 0);
    let dt = config.dt;
    for frame in 1..=frames {
        population.age(dt);
        population.advance();
        for (o, b) in movers.iter_mut().zip(&config.kinematic) {
            b.motion.place(o, (frame - 1) as f32 * dt, dt).unwrap();
        }
        for mut view in population.views().unwrap() {
            let max_bounces = config.settings.max_bounces();
            reference::step_with(
                &scene,
                &movers[..],
                &mut view,
                dt,
                &Settings::default().with_max_bounces(max_bounces),
                &(),
                &mut entries,
            )
            .unwrap();
        }
    }
    (population, entries)
}

/// A trigger box and a kinematic trigger sphere added to `tank.toml`.
const ZONES: &str = "\n[[box]]\nmin = [-1, 3, -1]\nmax = [1, 5, 1]\ntrigger = true\n\n\
    [[kinematic]]\nshape = { sphere = { center = [0, 0, 0], radius = 1 } }\n\
    position = [0, 7, 0]\nvelocity = [1, 0, 0]\ntrigger = true\nlayers = [0]\n";

#[test]
fn trigger_objects_report_entries_and_change_no_bits() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/tank.toml"))
        .unwrap();
    let plain = scene_file::parse("tank.toml", &base).unwrap();
    let zoned = scene_file::parse("zones.toml", &format!("{base}{ZONES}")).unwrap();
    // Objects: two spheres, the tank box, the zone box, then the kinematic zone.
    assert_eq!(zoned.object_count(), 5);
    assert!(zoned.colliders[3].response.is_trigger());
    assert_eq!(
        zoned.kinematic[0].object.response.contact(),
        Contact::Trigger
    );
    assert_eq!(zoned.kinematic[0].object.layers, 1);
    let (reports, _) = run_config::<16, 16, 16, 32, 16>(&zoned, 20);
    for r in &reports {
        assert_eq!(r.missed, 0, "frame {}", r.frame);
    }
    let (with, entries) = reference_run(&zoned, 20);
    let (without, plain_entries) = reference_run(&plain, 20);
    assert_eq!(bits(&with.position), bits(&without.position));
    assert_eq!(bits(&with.velocity), bits(&without.velocity));
    assert_eq!(entries.1, plain_entries.1, "the same hits");
    assert_eq!(entries.0[..3], [0, 0, 0], "{:?}", entries.0);
    assert!(entries.0[3] > 100 && entries.0[4] > 100, "{:?}", entries.0);
    println!(
        "tank with zones: {:?} entries, {} hits",
        entries.0, entries.1
    );
}

#[test]
fn a_trigger_takes_no_response_key_and_belongs_on_its_table() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/tank.toml"))
        .unwrap();
    let e = scene_file::parse(
        "r.toml",
        &format!(
            "{base}[[sphere]]\ncenter = [0, 0, 0]\nradius = 1\ntrigger = true\nrestitution = 0.5\n"
        ),
    )
    .unwrap_err();
    assert!(e.to_string().contains("sphere[2].restitution"), "{e}");
    assert!(e.to_string().contains("trigger"), "{e}");
    let csg = format!(
        "{base}[[csg]]\nop = \"union\"\n\
         a = {{ box = {{ min = [0, 0, 0], max = [1, 1, 1], trigger = true }} }}\n\
         b = {{ sphere = {{ center = [0, 0, 0], radius = 1 }} }}\n"
    );
    let e = scene_file::parse("c.toml", &csg).unwrap_err();
    assert!(e.to_string().contains("csg[0].a.box.trigger"), "{e}");
    // `trigger = false` is an ordinary object.
    let c = scene_file::parse(
        "f.toml",
        &format!("{base}[[sphere]]\ncenter = [0, 0, 0]\nradius = 1\ntrigger = false\n"),
    )
    .unwrap();
    assert!(!c.colliders[2].response.is_trigger());
}
