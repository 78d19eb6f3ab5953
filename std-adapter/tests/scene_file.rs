//! Scene files: `scenes/paper.toml` is the paper's experiment bit for bit, the documented
//! format parses, and invalid files name the field and the line.

use glam::Vec3;
use pentagrid::{
    CellEntry, Conversion, PaperGrid, PaperStorage, Particles, Pipeline, PoolEntry, Settings,
    Storage,
};
use pentagrid_std::experiment::Population;
use pentagrid_std::scenario::paper;
use pentagrid_std::scene_file::{self, SceneError};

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
    assert_eq!(config.settings, Settings::sampled(16, 0.1, 4).unwrap());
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
    let colliders = &config.colliders[..];
    let mut b = Pipeline::new(
        grid,
        colliders,
        config.settings,
        Storage::new(&mut near, &mut cells, &mut pool),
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
    assert!(example.contains("[[obb]]"), "example found: {example}");
    let c = scene_file::parse("doc", &example).unwrap();
    assert_eq!(c.colliders.len(), 4);
    assert_eq!(c.emitters.len(), 1);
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
