//! `pentagrid bench` end to end, on a tiny configuration: per-scene lines, and the last line
//! in its documented format with finite, positive ratios.

use std::process::Command;

#[test]
fn tiny_bench_prints_both_scenes_and_the_summary() {
    let out = Command::new(env!("CARGO_BIN_EXE_pentagrid"))
        .args([
            "bench",
            "--paper-frames",
            "2",
            "--game-particles",
            "3000",
            "--samples",
            "1",
            "--threads",
            "2",
        ])
        .output()
        .expect("the program runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("paper (sphere + plane): 10,000 particles"),
        "{text}"
    );
    assert!(
        text.contains("game (64 objects): 3,000 particles"),
        "{text}"
    );
    for label in [
        "accelerated (conservative, default)",
        "brute force",
        "floor (Euler only)",
    ] {
        let rows = text
            .lines()
            .filter(|l| l.starts_with(&format!("  {label} ")));
        assert_eq!(rows.count(), 2, "{label}: {text}");
    }
    let last = text.lines().last().expect("some output");
    let rest = last
        .strip_prefix("summary: ")
        .unwrap_or_else(|| panic!("last line is not the summary: {last:?}"));
    let fields: Vec<(&str, &str)> = rest
        .split(' ')
        .map(|kv| kv.split_once('=').expect("key=value"))
        .collect();
    let keys: Vec<&str> = fields.iter().map(|(k, _)| *k).collect();
    assert_eq!(keys, ["paper_vs_brute", "game_vs_brute", "game_vs_floor"]);
    for (k, v) in fields {
        let (int, frac) = v.split_once('.').unwrap_or_else(|| panic!("{k}={v}"));
        assert!(
            !int.is_empty() && int.bytes().all(|b| b.is_ascii_digit()),
            "{k}={v}"
        );
        assert!(
            frac.len() == 2 && frac.bytes().all(|b| b.is_ascii_digit()),
            "{k}={v}"
        );
        let x: f64 = v.parse().expect("a number");
        assert!(x.is_finite() && x > 0.0, "{k}={v}");
    }
}

#[test]
fn bench_rejects_zero_samples() {
    let out = Command::new(env!("CARGO_BIN_EXE_pentagrid"))
        .args(["bench", "--samples", "0"])
        .output()
        .expect("the program runs");
    assert_eq!(out.status.code(), Some(2));
}
