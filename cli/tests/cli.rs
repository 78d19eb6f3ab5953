//! The `pentagrid` program end to end: the paper run and its files, scene files, errors.

use pentagrid_cli::report::{Report, CSV_HEADER, PHASES_HEADER};
use pentagrid_std::parallel::StepMode;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pentagrid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pentagrid"))
        .args(args)
        .output()
        .expect("the program runs")
}

fn scene(name: &str) -> String {
    format!("{}/../scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Parses `summary: frames=N particles=N tested=N collisions=N missed=N speedup=X.XX`.
fn summary(o: &Output) -> Vec<(String, String)> {
    let text = stdout(o);
    let last = text.lines().last().unwrap_or_default().to_string();
    let rest = last
        .strip_prefix("summary: ")
        .unwrap_or_else(|| panic!("last line is not a summary: {last:?}"));
    let fields: Vec<(String, String)> = rest
        .split(' ')
        .map(|kv| {
            let (k, v) = kv.split_once('=').expect("key=value");
            (k.to_string(), v.to_string())
        })
        .collect();
    let keys: Vec<&str> = fields.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        keys,
        [
            "frames",
            "particles",
            "tested",
            "collisions",
            "missed",
            "speedup"
        ]
    );
    for (k, v) in &fields[..5] {
        v.parse::<u64>()
            .unwrap_or_else(|_| panic!("{k}={v} is not a count"));
    }
    let speedup = &fields[5].1;
    assert!(
        speedup.parse::<f64>().is_ok() && speedup.split('.').nth(1).map(str::len) == Some(2),
        "{speedup}"
    );
    fields
}

/// The CSV's rows as numbers, after checking the header.
fn rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER), "{}", path.display());
    lines
        .map(|l| {
            let r: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(r.len(), 8, "{l}");
            r
        })
        .collect()
}

/// frames, total_particles, particles_tested, collisions, missed: the columns that do not
/// depend on the clock.
fn counts(rows: &[Vec<f64>]) -> Vec<Vec<u64>> {
    rows.iter()
        .map(|r| r[..5].iter().map(|&x| x as u64).collect())
        .collect()
}

fn png_size(path: &Path) -> (u32, u32) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (img.width(), img.height())
}

fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn paper_run_writes_every_file() {
    let dir = tempdir();
    let out = dir.path().join("paper");
    let o = pentagrid(&[
        "paper",
        "--frames",
        "10",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Quiet: the summary line alone.
    assert_eq!(stdout(&o).lines().count(), 1, "{}", stdout(&o));
    let s = summary(&o);
    assert_eq!(s[0].1, "10");
    assert_eq!(s[1].1, "50000");

    let table = rows(&out.join("table1.csv"));
    assert_eq!(table.len(), 2, "rows for frames 5 and 10");
    let frames = rows(&out.join("frames.csv"));
    assert_eq!(frames.len(), 10);
    for (i, r) in frames.iter().enumerate() {
        let (frame, particles, tested, collisions, missed) = (r[0], r[1], r[2], r[3], r[4]);
        assert_eq!(frame, (i + 1) as f64);
        assert_eq!(
            particles,
            5000.0 * frame,
            "5,000 particles emitted per frame"
        );
        assert!(
            tested <= particles && collisions <= tested && missed <= particles,
            "{r:?}"
        );
        assert!(r[5] > 0.0 && r[6] > 0.0, "times are positive: {r:?}");
        assert!(
            (r[7] - r[6] / r[5]).abs() <= 0.01 + 0.01 * r[7],
            "speed-up is brute / 5-D: {r:?}"
        );
    }
    assert_eq!(table[0], frames[4]);
    assert_eq!(table[1], frames[9]);
    assert!(
        frames[9][3] > 0.0,
        "the plume reaches the sphere by frame 10"
    );
    assert_eq!(frames[0][3], 0.0);

    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.contains("| 10 | 50,000 |"), "{md}");
    assert!(
        md.contains("| 40 | 200,728 | 8,292 | 4,529 | 8.0 | 22.2 | 2.77x |"),
        "the paper's row: {md}"
    );

    let phases = std::fs::read_to_string(out.join("phases.csv")).unwrap();
    assert_eq!(phases.lines().next(), Some(PHASES_HEADER));
    assert_eq!(phases.lines().count(), 11);
    let columns = PHASES_HEADER.split(',').count();
    assert!(phases.lines().all(|l| l.split(',').count() == columns));

    let report: Report =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report.frames.len(), 10);
    assert_eq!(report.grid, [16, 16, 16, 32, 16]);
    assert_eq!(report.mode, StepMode::Fused);
    assert_eq!(report.mode, StepMode::Fused);
    for f in &report.frames {
        assert_eq!(f.counters.particles, f.particles);
        let c = &f.counters;
        assert_eq!(
            c.accounted(),
            c.particles,
            "every particle in exactly one category"
        );
        assert!(f.phases.total_ms() <= f.time_5d_ms * 1.001 + 1e-3);
    }

    assert_eq!(png_size(&out.join("fig4.png")), (1200, 520));
    assert_eq!(png_size(&out.join("fig5-frame10.png")), (800, 600));
    assert!(
        !out.join("fig5-frame20.png").exists(),
        "frame 20 was not run"
    );
}

#[test]
fn paper_prints_table1_and_ends_with_the_summary() {
    let dir = tempdir();
    let o = pentagrid(&[
        "paper",
        "--frames",
        "5",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("the paper (Pentium 166 MHz)"), "{text}");
    assert!(
        text.contains("24,971"),
        "the paper's figures beside ours: {text}"
    );
    assert!(text.contains("25,000"), "{text}");
    summary(&o);
}

#[test]
fn paper_toml_gives_the_same_numbers_as_paper() {
    let dir = tempdir();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let c = dir.path().join("c");
    let pa = pentagrid(&[
        "paper",
        "--frames",
        "15",
        "-q",
        "--out",
        a.to_str().unwrap(),
    ]);
    let pb = pentagrid(&[
        "run",
        &scene("paper.toml"),
        "--frames",
        "15",
        "-q",
        "--out",
        b.to_str().unwrap(),
    ]);
    let pc = pentagrid(&[
        "paper",
        "--frames",
        "15",
        "-q",
        "--threads",
        "2",
        "--out",
        c.to_str().unwrap(),
    ]);
    for o in [&pa, &pb, &pc] {
        assert!(o.status.success(), "{}", stderr(o));
    }
    let ours = counts(&rows(&a.join("frames.csv")));
    assert_eq!(
        ours,
        counts(&rows(&b.join("frames.csv"))),
        "scenes/paper.toml differs from `paper`"
    );
    assert_eq!(
        ours,
        counts(&rows(&c.join("frames.csv"))),
        "two threads differ from one"
    );
    let (sa, sb) = (summary(&pa), summary(&pb));
    assert_eq!(sa[..5], sb[..5]);
    assert!(b.join("fig4.png").exists() && b.join("fig5-frame10.png").exists());
}

#[test]
fn phases_flag_times_the_exact_tests_apart() {
    let dir = tempdir();
    let a = dir.path().join("fused");
    let b = dir.path().join("phased");
    let pa = pentagrid(&["paper", "-n", "12", "-q", "--out", a.to_str().unwrap()]);
    let pb = pentagrid(&[
        "paper",
        "-n",
        "12",
        "-q",
        "--phases",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(pa.status.success() && pb.status.success());
    assert_eq!(
        counts(&rows(&a.join("frames.csv"))),
        counts(&rows(&b.join("frames.csv")))
    );
    let load = |d: &Path| -> Report {
        serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).unwrap()).unwrap()
    };
    let (ra, rb) = (load(&a), load(&b));
    assert_eq!(rb.mode, StepMode::Phased);
    assert!(ra.frames.iter().all(|f| f.phases.exact_ms.is_none()));
    assert!(rb
        .frames
        .iter()
        .all(|f| f.phases.exact_ms.is_some() && f.phases.fallback_ms.is_some()));
    for (x, y) in ra.frames.iter().zip(&rb.frames) {
        assert_eq!(x.counters, y.counters);
    }
}

#[test]
fn every_shipped_scene_runs() {
    let dir = tempdir();
    for name in ["paper.toml", "rain.toml", "obstacles.toml", "features.toml"] {
        let out = dir.path().join(name);
        let o = pentagrid(&[
            "run",
            &scene(name),
            "--frames",
            "4",
            "-q",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert_eq!(summary(&o)[0].1, "4");
        assert_eq!(rows(&out.join("frames.csv")).len(), 4);
        assert!(out.join("fig4.png").exists());
    }
}

/// A scene whose particles have lifetimes reports them (the console line and report.json);
/// one without does not (the paper's report is unchanged).
#[test]
fn lifetimes_are_reported_when_particles_have_them() {
    let dir = tempdir();
    let out = dir.path().join("features");
    let o = pentagrid(&[
        "run",
        &scene("features.toml"),
        "--frames",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("lifetimes: ") && text.contains("particles dead after the last frame"),
        "{text}"
    );
    assert!(text.contains("14 objects"), "{text}");
    let summary = summary(&o);
    assert!(
        summary.contains(&("missed".to_string(), "0".to_string())),
        "{summary:?}"
    );
    let json = std::fs::read_to_string(out.join("report.json")).unwrap();
    assert!(json.contains("\"lifetimes\""), "{json}");

    let out = dir.path().join("paper");
    let o = pentagrid(&[
        "run",
        &scene("paper.toml"),
        "--frames",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains("lifetimes"));
    let json = std::fs::read_to_string(out.join("report.json")).unwrap();
    assert!(!json.contains("lifetimes"));
}

/// Writes `text` as a scene file, runs it, and checks exit code 2, the message, and that
/// nothing was written.
fn rejected(text: &str, expect: &[&str]) -> String {
    let dir = tempdir();
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out: PathBuf = dir.path().join("out");
    let o = pentagrid(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for e in expect {
        assert!(err.contains(e), "expected {e:?} in:\n{err}");
    }
    assert!(stdout(&o).is_empty(), "nothing on stdout: {}", stdout(&o));
    assert!(!out.exists(), "nothing may be written");
    err
}

fn paper_toml() -> String {
    std::fs::read_to_string(scene("paper.toml")).unwrap()
}

fn line_of(text: &str, needle: &str) -> String {
    let n = text
        .lines()
        .position(|l| l.starts_with(needle))
        .expect("needle in the file")
        + 1;
    format!("line {n}")
}

#[test]
fn unknown_field_is_rejected() {
    let text = paper_toml().replacen("radius = 2.5", "radius = 2.5\nradious = 3", 1);
    let line = line_of(&text, "radious");
    rejected(
        &text,
        &["unknown field `radious`", "sphere[0].radious", &line],
    );
}

#[test]
fn wrong_type_is_rejected() {
    let text = paper_toml().replacen("radius = 2.5", "radius = \"large\"", 1);
    let line = line_of(&text, "radius = \"large\"");
    rejected(&text, &["invalid type", "sphere[0].radius", &line]);
}

#[test]
fn missing_shape_parameter_is_rejected() {
    let text = paper_toml().replacen("radius = 2.5\n", "", 1);
    let line = line_of(&text, "[[sphere]]");
    rejected(&text, &["missing field `radius`", "sphere[0]", &line]);
}

#[test]
fn invalid_value_is_rejected() {
    let text = paper_toml().replacen("radius = 2.5", "radius = -2.5", 1);
    let line = line_of(&text, "radius = -2.5");
    rejected(&text, &["sphere[0].radius", "must be > 0", &line]);
}

#[test]
fn other_invalid_scenes_are_rejected() {
    let p = paper_toml();
    let cases: [(String, &[&str]); 6] = [
        (
            p.replacen("normal = [0, 1, 0]", "normal = [0, 0, 0]", 1),
            &["plane[0].normal", "zero length"],
        ),
        (
            p.replacen("error_factor = 0.1", "error_factor = 1.5", 1),
            &["culling.error_factor"],
        ),
        (
            p.replacen(
                "size = [16, 16, 16, 32, 16]",
                "size = [16, 16, 16, 32, 15]",
                1,
            ),
            &["grid.size", "not supported"],
        ),
        (
            p.replacen("mode = \"sampled\"", "mode = \"exact\"", 1),
            &["culling.mode", "unknown variant `exact`"],
        ),
        (
            p.replacen("per_frame = 5000", "per_frame = -1", 1),
            &["plume[0].per_frame"],
        ),
        (p.replacen("dt = 0.1", "dt = 0.1 0.2", 1), &["line 7"]),
    ];
    for (text, expect) in cases {
        rejected(&text, expect);
    }
    rejected("", &["missing field `frames`"]);
}

#[test]
fn missing_scene_file_and_bad_options_exit_2() {
    let dir = tempdir();
    let out = dir.path().join("out");
    let o = pentagrid(&["run", "no/such/scene.toml", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot read"));
    for args in [
        vec!["paper", "--frames", "0"],
        vec!["paper", "--culling", "exact"],
        vec![
            "paper",
            "--error-factor",
            "1.5",
            "--out",
            out.to_str().unwrap(),
        ],
        vec!["paper", "--rays", "0", "--out", out.to_str().unwrap()],
        vec!["frobnicate"],
    ] {
        let o = pentagrid(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    assert!(!out.exists());
}

/// The object tables of the scene-file format: the `[[name]]` headers of the annotated
/// example in `cli/src/scene_file.rs`'s module documentation, without the emitters.
fn object_tables() -> Vec<String> {
    let mut tables: Vec<String> = Vec::new();
    for name in include_str!("../src/scene_file.rs")
        .lines()
        .filter_map(|l| l.strip_prefix("//! [["))
        .filter_map(|l| l.split_once("]]"))
        .map(|(name, _)| name.to_string())
        .filter(|name| name != "plume")
    {
        // A table may appear twice in the example (a box and a trigger box).
        if !tables.contains(&name) {
            tables.push(name);
        }
    }
    tables
}

#[test]
fn scene_file_docs_list_every_table() {
    let doc = include_str!("../../docs/scene-files.md");
    for table in object_tables() {
        assert!(
            doc.contains(&format!("`[[{table}]]`")),
            "docs/scene-files.md does not list [[{table}]]"
        );
    }
    for size in pentagrid_cli::scene_file::Grids::SIZES {
        let quoted = format!("{size:?}").replace(' ', "");
        assert!(
            doc.contains(&format!("`{quoted}`")),
            "docs/scene-files.md does not list the grid {quoted}"
        );
    }
    let turn = format!(
        "at most {} rad per step",
        pentagrid_cli::scene_file::MAX_TURN
    );
    assert!(
        doc.contains(&turn),
        "docs/scene-files.md does not say {turn}"
    );
}

#[test]
fn help_explains_every_option() {
    let o = pentagrid(&["paper", "--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for opt in [
        "--frames",
        "--threads",
        "--out",
        "--quiet",
        "--culling",
        "--rays",
        "--error-factor",
        "--max-bounces",
        "--conversion",
        "--nearest-shortcut",
        "summary:",
        "LAST FRAME",
    ] {
        assert!(text.contains(opt), "{opt} missing from:\n{text}");
    }
    let o = pentagrid(&["run", "--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for opt in ["SCENE", "--frames", "--threads", "--out", "--quiet"] {
        assert!(text.contains(opt), "{opt} missing from:\n{text}");
    }
    // Every object table of the format (the `[[...]]` headers of the module documentation's
    // annotated example, emitters aside) is named, and containers are mentioned.
    let tables = object_tables();
    assert_eq!(tables.len(), 10, "{tables:?}");
    for table in &tables {
        assert!(
            text.contains(table.as_str()),
            "{table} missing from:\n{text}"
        );
    }
    assert!(
        text.contains("inverted"),
        "containers missing from:\n{text}"
    );
    let o = pentagrid(&["--help"]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("paper") && stdout(&o).contains("run"));
}
