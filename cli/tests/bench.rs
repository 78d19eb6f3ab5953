//! `pentagrid bench` end to end, on a tiny configuration: every scene's lines with its
//! variants and ratios, and the last line in its documented format with finite, positive
//! ratios.

use std::process::Command;

#[test]
fn tiny_bench_prints_every_scene_and_the_summary() {
    let out = Command::new(env!("CARGO_BIN_EXE_pentagrid"))
        .args([
            "bench",
            "--paper-frames",
            "2",
            "--game-particles",
            "3000",
            "--particles",
            "2000",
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
    for header in [
        "paper (sphere + plane, frame 40): 10,000 particles",
        "containment (six inward planes): 2,000 particles",
        "game (64 objects): 3,000 particles",
        "dense (64 objects, every particle near one): 2,000 particles",
        "mesh (rain on a 10,082-triangle terrain + ground): 2,000 particles",
    ] {
        assert!(text.contains(header), "{header}: {text}");
    }
    for (label, count) in [
        ("accelerated (default settings)", 5),
        ("brute force (reference)", 5),
        ("floor (Euler only)", 5),
        ("tight loop", 5),
        ("parry3d Bvh cast", 2),
        ("accelerated frame (forces, then step)", 1),
        ("fused floor (forces + Euler, one pass)", 1),
        ("container, accelerated (Auto: direct)", 1),
        ("container, brute force", 1),
        ("accelerated frame, free balls carried", 1),
        ("fused floor, on the frame's state", 1),
    ] {
        let rows = text
            .lines()
            .filter(|l| l.starts_with(&format!("  {label}")));
        assert_eq!(rows.count(), count, "{label}: {text}");
    }
    // Every scene's ratios line, the tight loops' among them.
    for key in [
        "  paper_vs_brute=",
        "  containment_vs_brute=",
        "  game_vs_brute=",
        "  dense_vs_brute=",
        "  mesh_vs_brute=",
        " paper_vs_tight=",
        " containment_vs_tight=",
        " container_vs_tight=",
        " game_vs_tight=",
        " dense_vs_tight=",
        " mesh_vs_tight=",
        "running game: carried_vs_plain=",
    ] {
        assert!(text.contains(key), "{key}: {text}");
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
    assert_eq!(
        keys,
        [
            "paper_vs_tight",
            "paper_vs_brute",
            "game_vs_floor",
            "game_vs_bvh",
            "dense_vs_bvh",
            "mesh_vs_brute"
        ]
    );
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
