//! `pentagrid trade`: the sweep's CSV, its summary line, and what its counts must satisfy.

use pentagrid::Conversion;
use pentagrid_cli::trade::{
    self, pareto_front, Resolution, Row, Setting, Sweep, SweepConfig, SCENES,
};
use std::collections::BTreeSet;
use std::process::Command;

const HEADER: &str = "scene,mode,rays,error_factor,grid,conversion,collisions,missed,miss_rate,candidates_per_particle,time_ms,speedup";

/// The quick sweep's settings on its 10 frames, a twentieth of the particles, measured once.
fn tiny() -> SweepConfig {
    SweepConfig {
        frames: Some(10),
        particle_divisor: 20,
        repeats: 1,
        ..SweepConfig::quick()
    }
}

/// Parses `summary: settings=N scenes=N conservative_missed=N best_sampled_speedup=X.XX`.
fn summary(line: &str) -> (u64, u64, u64, f64) {
    let rest = line
        .strip_prefix("summary: ")
        .unwrap_or_else(|| panic!("not a summary line: {line:?}"));
    let fields: Vec<(&str, &str)> = rest
        .split(' ')
        .map(|kv| kv.split_once('=').expect("key=value"))
        .collect();
    let keys: Vec<&str> = fields.iter().map(|f| f.0).collect();
    assert_eq!(
        keys,
        [
            "settings",
            "scenes",
            "conservative_missed",
            "best_sampled_speedup"
        ]
    );
    let count = |i: usize| -> u64 {
        fields[i]
            .1
            .parse()
            .unwrap_or_else(|_| panic!("{line}: {} is not a count", fields[i].0))
    };
    let speedup = fields[3].1;
    assert_eq!(
        speedup.split_once('.').map(|(_, d)| d.len()),
        Some(2),
        "{line}: two decimals"
    );
    (
        count(0),
        count(1),
        count(2),
        speedup.parse().expect("a number"),
    )
}

/// Checks the CSV text and returns its rows split into fields.
fn check_csv(text: &str, settings_per_scene: usize) -> Vec<Vec<String>> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), SCENES.len() * settings_per_scene);
    let mut seen = BTreeSet::new();
    for r in &rows {
        assert_eq!(r.len(), 12, "{r:?}");
        let (scene, mode) = (r[0].as_str(), r[1].as_str());
        assert!(SCENES.contains(&scene), "{r:?}");
        seen.insert((scene.to_string(), mode.to_string()));
        // Fields that do not apply are `-`; the others are numbers.
        let applies = |field: usize| match field {
            2 | 3 => mode == "sampled",
            4 | 5 => mode != "brute",
            _ => true,
        };
        for (i, v) in r.iter().enumerate().skip(2) {
            if !applies(i) {
                assert_eq!(v, "-", "column {i} of {r:?}");
            } else if i == 4 {
                assert!(Resolution::ALL.iter().any(|g| g.label() == v), "{r:?}");
            } else if i == 5 {
                assert!(v == "precise" || v == "fast", "{r:?}");
            } else {
                assert!(v.parse::<f64>().is_ok(), "column {i} of {r:?}");
            }
        }
        let missed: u64 = r[7].parse().unwrap();
        if mode == "conservative" || mode == "brute" {
            assert_eq!(missed, 0, "{r:?}");
            assert_eq!(r[8].parse::<f64>().unwrap(), 0.0, "{r:?}");
        }
        if mode == "brute" {
            assert_eq!(r[11], "1.00", "{r:?}");
        }
    }
    for scene in SCENES {
        for mode in ["sampled", "conservative", "brute"] {
            assert!(
                seen.contains(&(scene.to_string(), mode.to_string())),
                "{scene} {mode} missing"
            );
        }
    }
    rows
}

#[test]
fn tiny_sweep_writes_the_csv_and_a_consistent_summary() {
    let config = tiny();
    let mut scenes_done = Vec::new();
    let sweep = trade::run(&config, |s| {
        scenes_done.push(s.scenes.last().map(|x| x.name));
    })
    .expect("the sweep runs");
    assert_eq!(
        scenes_done,
        SCENES.iter().map(|&s| Some(s)).collect::<Vec<_>>()
    );
    let per_scene = config.settings.len();
    assert_eq!(sweep.settings_per_scene(), per_scene);

    let dir = tempfile::tempdir().unwrap();
    trade::write_outputs(dir.path(), &sweep).expect("files written");
    let text = std::fs::read_to_string(dir.path().join("trade.csv")).unwrap();
    assert_eq!(text, sweep.csv());
    let rows = check_csv(&text, per_scene);
    let png = image::open(dir.path().join("trade.png")).expect("a PNG");
    assert_eq!((png.width(), png.height()), (1200, 1000));

    // Per scene, against brute force (the reference's collisions): conservative culling
    // gives the reference's bits, so its collisions; a sampled setting can only lose
    // collisions, and each one lost is a particle whose bits differ.
    for scene in SCENES {
        let of: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == scene).collect();
        let brute = of.iter().find(|r| r[1] == "brute").unwrap();
        let reference: u64 = brute[6].parse().unwrap();
        assert!(reference > 0, "{scene}: the reference finds collisions");
        for r in &of {
            let collisions: u64 = r[6].parse().unwrap();
            let missed: u64 = r[7].parse().unwrap();
            match r[1].as_str() {
                "conservative" => assert_eq!(collisions, reference, "{r:?}"),
                "sampled" => {
                    assert!(collisions <= reference, "{r:?}");
                    assert!(reference - collisions <= missed, "{r:?}");
                }
                _ => {}
            }
        }
    }
    // The containment scene counts escapes for every accelerated setting, and an escape
    // is a particle whose bits differ.
    for r in sweep.scene_rows("containment") {
        let escapes = r.escapes.expect("containment counts escapes");
        assert!(escapes <= r.missed, "{r:?}");
    }
    assert!(sweep.scene_rows("paper").all(|r| r.escapes.is_none()));

    let (settings, scenes, conservative_missed, best) = summary(&sweep.summary_line());
    assert_eq!(settings as usize, per_scene);
    assert_eq!(scenes as usize, SCENES.len());
    assert_eq!(conservative_missed, 0);
    let expected = sweep.best_sampled().map_or(0.0, Row::speedup);
    assert!((best - expected).abs() <= 0.005, "{best} vs {expected}");
    if let Some(r) = sweep.best_sampled() {
        assert_eq!(r.scene, "paper");
        assert!(r.miss_rate() <= trade::BEST_MISS_RATE);
    }
}

#[test]
fn counts_do_not_depend_on_the_thread_count() {
    let config = SweepConfig {
        frames: Some(10),
        particle_divisor: 40,
        repeats: 1,
        ..SweepConfig::quick()
    };
    let counts = |threads: usize| -> Vec<(u64, u64, u64, Option<u64>)> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let sweep: Sweep = pool.install(|| trade::run(&config, |_| {})).unwrap();
        sweep
            .rows
            .iter()
            .map(|r| (r.collisions, r.missed, r.stats.object_tests, r.escapes))
            .collect()
    };
    assert_eq!(counts(1), counts(2));
}

fn row(speedup: f64, missed: u64) -> Row {
    Row {
        scene: "paper",
        setting: Setting::sampled(16, 0.1, Resolution::Paper, Conversion::Precise),
        frames: 1,
        collisions: 1000 - missed,
        reference_collisions: 1000,
        missed,
        escapes: None,
        stats: Default::default(),
        time_ms: 1.0,
        brute_ms: speedup,
    }
}

#[test]
fn pareto_front_keeps_the_best_speedup_per_miss_rate() {
    let rows = [
        row(1.0, 0),  // 0: dominated by 1 (same rate, slower)
        row(2.0, 0),  // 1: front
        row(1.5, 5),  // 2: dominated by 1 (more misses, slower)
        row(3.0, 10), // 3: front
        row(3.0, 20), // 4: dominated by 3 (more misses, same speed)
        row(4.0, 30), // 5: front
    ];
    let refs: Vec<&Row> = rows.iter().collect();
    assert_eq!(pareto_front(&refs), vec![1, 3, 5]);
}

/// The program's quick sweep, which takes about 3 s in a release build.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "slow in a debug build: run with `cargo test --release`"
)]
fn quick_run_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trade");
    let o = Command::new(env!("CARGO_BIN_EXE_pentagrid"))
        .args(["trade", "--quick", "--out", out.to_str().unwrap()])
        .output()
        .expect("the program runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let (settings, scenes, conservative_missed, _) = summary(stdout.lines().last().unwrap());
    assert_eq!(settings as usize, SweepConfig::quick().settings.len());
    assert_eq!(scenes, 4);
    assert_eq!(conservative_missed, 0);
    // The containment table has an escapes column.
    assert!(stdout.contains("escapes"), "{stdout}");
    let text = std::fs::read_to_string(out.join("trade.csv")).unwrap();
    check_csv(&text, settings as usize);
    assert!(out.join("trade.png").is_file());
}
