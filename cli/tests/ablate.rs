//! `pentagrid ablate`: the files, the CSV header and the summary line.

use pentagrid_cli::ablate::{Layers, CSV_HEADER, SCENES};
use std::process::Command;

#[test]
fn quick_ablation_writes_the_table_and_ends_with_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ablate");
    let o = Command::new(env!("CARGO_BIN_EXE_pentagrid"))
        .args(["ablate", "--quick", "--particle-divisor", "50", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for scene in SCENES {
        assert!(stdout.contains(&format!("scene {scene}:")), "{stdout}");
    }

    // summary: scenes=N best_5d_gain=X.XX best_5d_share=X.XX paper_tests_per_collision=X.XX
    let last = stdout.lines().last().unwrap();
    let fields: Vec<(&str, &str)> = last
        .strip_prefix("summary: ")
        .unwrap_or_else(|| panic!("{last}"))
        .split(' ')
        .map(|f| f.split_once('=').unwrap())
        .collect();
    let keys: Vec<&str> = fields.iter().map(|f| f.0).collect();
    assert_eq!(
        keys,
        [
            "scenes",
            "best_5d_gain",
            "best_5d_share",
            "paper_tests_per_collision"
        ]
    );
    assert_eq!(fields[0].1, SCENES.len().to_string());
    for (_, v) in &fields[1..] {
        let (whole, decimals) = v.split_once('.').unwrap();
        assert!(
            whole.parse::<u64>().is_ok() && decimals.len() == 2,
            "{last}"
        );
    }
    let share: f64 = fields[2].1.parse().unwrap();
    assert!((0.0..=1.0).contains(&share), "{last}");

    let csv = std::fs::read_to_string(out.join("ablation.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER));
    assert_eq!(
        CSV_HEADER,
        "scene,layers,particles,exact_tests,collisions,tests_per_collision,ideal_tests,time_ms,speedup"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), SCENES.len() * (Layers::ACCELERATED.len() + 1));
    for r in &rows {
        assert_eq!(r.len(), 9, "{r:?}");
        let (collisions, ideal): (u64, u64) = (r[4].parse().unwrap(), r[6].parse().unwrap());
        let tests: u64 = r[3].parse().unwrap();
        // Every row's collisions are the reference's; each needs a test, and the sampled
        // floor counts only particles that some direction takes into an object.
        assert!(collisions <= ideal && collisions <= tests, "{r:?}");
    }
    let brute: Vec<&Vec<&str>> = rows.iter().filter(|r| r[1] == "brute").collect();
    assert_eq!(brute.len(), SCENES.len());
    assert!(brute.iter().all(|r| r[8] == "1.00"));
    assert!(out.join("ablation.png").exists());
}
