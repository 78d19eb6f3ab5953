//! Per-frame statistics and their presentations: a human table, CSV and JSON, and the
//! paper's Table 1 beside ours.
//!
//! # Columns
//! The CSV files (`table1.csv`, `frames.csv`) have exactly the columns
//! [`CSV_HEADER`]:
//!
//! | column | meaning |
//! |---|---|
//! | `frames` | frames run so far (the frame number, from 1) |
//! | `total_particles` | particles stepped this frame |
//! | `particles_tested` | particles given an exact test this frame: the nearest-object ones their cell's plane did not decide, the candidates and the fallbacks ([`pentagrid::StepStats::tested`]) |
//! | `collisions` | particles the accelerated path found colliding this frame |
//! | `missed` | particles whose state differs from the brute-force reference's after this frame's step (a culled particle the reference collided) |
//! | `time_5d_ms` | wall-clock time of the accelerated step, milliseconds |
//! | `time_brute_ms` | wall-clock time of the brute-force step, milliseconds |
//! | `speedup` | `time_brute_ms / time_5d_ms` |
//!
//! The JSON report ([`Report::to_json`]) holds every counter of the core and the time of
//! each phase as well.

use pentagrid::StepStats;
use pentagrid_std::parallel::{PhaseTimes, StepMode};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// The header of `table1.csv` and `frames.csv`.
pub const CSV_HEADER: &str =
    "frames,total_particles,particles_tested,collisions,missed,time_5d_ms,time_brute_ms,speedup";

/// The header of `phases.csv` ([`Report::phases_csv`]).
pub const PHASES_HEADER: &str =
    "frames,classify_ms,cones_ms,exact_ms,fallback_ms,time_5d_ms,time_brute_ms,\
particles,invalid,far,nearest_only,culled,candidates,out_of_bounds,out_of_window,over_capacity,\
screened,exhaustive,occupied_cells,new_cells,pool_overflows,object_tests,collisions,hits";

/// The core's counters of one step: [`StepStats`] itself (serialisable through the core's
/// `serde` feature), under the name the reports use.
pub type Counters = StepStats;

/// One frame of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameReport {
    /// Frame number, from 1 (the paper's "frames").
    pub frame: usize,
    /// Particles stepped.
    pub particles: u64,
    /// Particles given an exact test ([`Counters::tested`]).
    pub tested: u64,
    /// Particles the accelerated path found colliding.
    pub collisions: u64,
    /// Particles whose bits differ from the reference's.
    pub missed: u64,
    /// Particles the brute-force reference found colliding.
    pub reference_collisions: u64,
    /// Accelerated step, milliseconds.
    pub time_5d_ms: f64,
    /// Brute-force step, milliseconds.
    pub time_brute_ms: f64,
    /// `time_brute_ms / time_5d_ms`.
    pub speedup: f64,
    /// The accelerated step's phases.
    pub phases: PhaseTimes,
    /// The accelerated step's counters.
    pub counters: Counters,
    /// Lifetime figures, when the particles have lifetimes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lifetimes: Option<Lifetimes>,
}

/// What became of the particles' lifetimes in a frame (see [`crate::experiment`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Lifetimes {
    /// Particles whose life ran out by ageing at the start of this frame.
    pub expired: u64,
    /// Particles dead after this frame's step (life 0: ran out, used up by contacts or
    /// killed), all frames so far.
    pub dead: u64,
}

impl FrameReport {
    /// A frame's report from its parts.
    #[must_use]
    pub fn new(
        frame: usize,
        counters: Counters,
        missed: u64,
        time_5d_ms: f64,
        time_brute_ms: f64,
        phases: PhaseTimes,
        reference_collisions: u64,
    ) -> FrameReport {
        FrameReport {
            frame,
            particles: counters.particles,
            tested: counters.tested(),
            collisions: counters.collisions,
            missed,
            reference_collisions,
            time_5d_ms,
            time_brute_ms,
            speedup: if time_5d_ms > 0.0 {
                time_brute_ms / time_5d_ms
            } else {
                0.0
            },
            phases,
            counters,
            lifetimes: None,
        }
    }

    /// The CSV row ([`CSV_HEADER`]'s columns), without a newline.
    #[must_use]
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{},{:.3},{:.3},{:.2}",
            self.frame,
            self.particles,
            self.tested,
            self.collisions,
            self.missed,
            self.time_5d_ms,
            self.time_brute_ms,
            self.speedup
        )
    }
}

/// A row of the paper's Table 1 (Pentium 166 MHz, times in seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Frames.
    pub frames: usize,
    /// Total particles.
    pub particles: u64,
    /// Particles tested.
    pub tested: u64,
    /// Collisions.
    pub collisions: u64,
    /// Time with the 5-D grid, seconds.
    pub time_5d_s: f64,
    /// Time without it, seconds.
    pub time_brute_s: f64,
}

impl PaperRow {
    /// Time without over time with.
    #[must_use]
    pub fn speedup(&self) -> f64 {
        self.time_brute_s / self.time_5d_s
    }
}

const fn row(
    frames: usize,
    particles: u64,
    tested: u64,
    collisions: u64,
    t5: f64,
    tb: f64,
) -> PaperRow {
    PaperRow {
        frames,
        particles,
        tested,
        collisions,
        time_5d_s: t5,
        time_brute_s: tb,
    }
}

/// The paper's published Table 1.
pub const PAPER_TABLE1: [PaperRow; 8] = [
    row(5, 24_971, 0, 0, 4.3, 6.1),
    row(10, 49_949, 539, 1_146, 5.0, 8.4),
    row(15, 74_942, 7_597, 4_317, 5.9, 10.9),
    row(20, 100_224, 7_546, 4_329, 6.4, 13.2),
    row(25, 125_395, 7_655, 4_346, 6.8, 15.4),
    row(30, 150_618, 7_945, 4_429, 7.2, 17.7),
    row(35, 175_605, 7_977, 4_411, 7.6, 20.0),
    row(40, 200_728, 8_292, 4_529, 8.0, 22.2),
];

/// The paper's row for a frame count, if it published one.
#[must_use]
pub fn paper_row(frames: usize) -> Option<&'static PaperRow> {
    PAPER_TABLE1.iter().find(|r| r.frames == frames)
}

/// A whole run: what ran and one report per frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// What was run (`paper`, or the scene file's path).
    pub scene: String,
    /// Worker threads.
    pub threads: usize,
    /// Grid dimensions `[NX, NY, NZ, NU, NV]`.
    pub grid: [usize; 5],
    /// Culling mode, as the command line or scene file spells it.
    pub culling: String,
    /// How the accelerated step was split into passes (which phases were timed apart).
    pub mode: StepMode,
    /// Time step, seconds.
    pub dt: f32,
    /// Per frame.
    pub frames: Vec<FrameReport>,
}

impl Report {
    /// The frames shown in Table 1: every fifth frame (as in the paper) and the last one.
    pub fn table1_rows(&self) -> impl Iterator<Item = &FrameReport> {
        let last = self.frames.len();
        self.frames
            .iter()
            .filter(move |f| f.frame % 5 == 0 || f.frame == last)
    }

    /// `table1.csv`: [`CSV_HEADER`] and [`Report::table1_rows`].
    #[must_use]
    pub fn table1_csv(&self) -> String {
        csv(self.table1_rows())
    }

    /// `frames.csv`: [`CSV_HEADER`] and one row per frame.
    #[must_use]
    pub fn frames_csv(&self) -> String {
        csv(self.frames.iter())
    }

    /// `phases.csv`: per frame, the time of each phase of the 5-D step (milliseconds; empty
    /// where the mode did not time it apart) and every counter of the core.
    #[must_use]
    pub fn phases_csv(&self) -> String {
        let mut s = String::from(PHASES_HEADER);
        s.push('\n');
        let opt = |t: Option<f64>| t.map_or_else(String::new, |t| format!("{t:.4}"));
        for f in &self.frames {
            let c = &f.counters;
            let _ = writeln!(
                s,
                "{},{:.4},{:.4},{},{},{:.4},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                f.frame,
                f.phases.classify_ms,
                f.phases.cones_ms,
                opt(f.phases.exact_ms),
                opt(f.phases.fallback_ms),
                f.time_5d_ms,
                f.time_brute_ms,
                c.particles,
                c.invalid,
                c.far,
                c.nearest_only,
                c.culled,
                c.candidates,
                c.out_of_bounds,
                c.out_of_window,
                c.over_capacity,
                c.screened,
                c.exhaustive,
                c.occupied_cells,
                c.new_cells,
                c.pool_overflows,
                c.object_tests,
                c.collisions,
                c.hits
            );
        }
        s
    }

    /// Every figure of every frame, as pretty-printed JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The last frame, if any ran.
    #[must_use]
    pub fn last(&self) -> Option<&FrameReport> {
        self.frames.last()
    }

    /// The one-line summary, from the last frame's figures (those of Table 1's last row):
    /// `summary: frames=N particles=N tested=N collisions=N missed=N speedup=X.XX`.
    #[must_use]
    pub fn summary_line(&self) -> String {
        let f = self.last().cloned().unwrap_or_else(|| {
            FrameReport::new(
                0,
                Counters::default(),
                0,
                0.0,
                0.0,
                PhaseTimes::default(),
                0,
            )
        });
        format!(
            "summary: frames={} particles={} tested={} collisions={} missed={} speedup={:.2}",
            f.frame, f.particles, f.tested, f.collisions, f.missed, f.speedup
        )
    }

    /// Totals over every frame, one line: exact tests, collisions, misses and times.
    #[must_use]
    pub fn totals_line(&self) -> String {
        let sum = |g: fn(&FrameReport) -> u64| self.frames.iter().map(g).sum::<u64>();
        let time = |g: fn(&FrameReport) -> f64| self.frames.iter().map(g).sum::<f64>();
        let (t5, tb) = (time(|f| f.time_5d_ms), time(|f| f.time_brute_ms));
        format!(
            "totals over {} frames: tested={} collisions={} reference_collisions={} missed={} \
             time_5d={:.1}ms time_brute={:.1}ms speedup={:.2}",
            self.frames.len(),
            sum(|f| f.tested),
            sum(|f| f.collisions),
            sum(|f| f.reference_collisions),
            sum(|f| f.missed),
            t5,
            tb,
            if t5 > 0.0 { tb / t5 } else { 0.0 }
        )
    }

    /// Table 1 as aligned text: our figures and, when `with_paper` is set, the paper's
    /// published row for the same frame count beside each (dashes where it has none).
    #[must_use]
    pub fn table1_text(&self, with_paper: bool) -> String {
        let head = [
            "frames",
            "particles",
            "tested",
            "collisions",
            "5-D ms",
            "brute ms",
            "speed-up",
            "missed",
        ];
        let mut ours = vec![head.iter().map(|s| s.to_string()).collect::<Vec<_>>()];
        let paper_head = [
            "particles",
            "tested",
            "collisions",
            "5-D s",
            "brute s",
            "speed-up",
        ];
        let mut theirs = vec![paper_head.iter().map(|s| s.to_string()).collect::<Vec<_>>()];
        for f in self.table1_rows() {
            ours.push(vec![
                f.frame.to_string(),
                thousands(f.particles),
                thousands(f.tested),
                thousands(f.collisions),
                format!("{:.2}", f.time_5d_ms),
                format!("{:.2}", f.time_brute_ms),
                format!("{:.2}x", f.speedup),
                thousands(f.missed),
            ]);
            theirs.push(match paper_row(f.frame) {
                Some(p) => vec![
                    thousands(p.particles),
                    thousands(p.tested),
                    thousands(p.collisions),
                    format!("{:.1}", p.time_5d_s),
                    format!("{:.1}", p.time_brute_s),
                    format!("{:.2}x", p.speedup()),
                ],
                None => vec!["-".to_string(); 6],
            });
        }
        let ours = align(&ours);
        if !with_paper {
            return ours.join("\n") + "\n";
        }
        let theirs = align(&theirs);
        let width = ours.iter().map(|l| l.chars().count()).max().unwrap_or(0);
        let mut s = format!(
            "{:<width$}   the paper (Pentium 166 MHz)\n",
            "ours (this machine)"
        );
        for (a, b) in ours.iter().zip(&theirs) {
            let sep = if a.starts_with('-') { "-+-" } else { " | " };
            let _ = writeln!(s, "{a:<width$}{sep}{b}");
        }
        s
    }

    /// Table 1 as Markdown: ours, then the paper's published rows.
    #[must_use]
    pub fn table1_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Table 1: `{}`, {} thread(s), culling {}\n",
            self.scene, self.threads, self.culling
        );
        let _ = writeln!(
            s,
            "Ours (times in milliseconds per frame on this machine):\n"
        );
        let _ = writeln!(
            s,
            "| frames | total particles | particles tested | collisions | time with 5-D (ms) | time brute force (ms) | speed-up | missed |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|");
        for f in self.table1_rows() {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2}x | {} |",
                f.frame,
                thousands(f.particles),
                thousands(f.tested),
                thousands(f.collisions),
                f.time_5d_ms,
                f.time_brute_ms,
                f.speedup,
                thousands(f.missed)
            );
        }
        let _ = writeln!(
            s,
            "\n*particles tested*: particles given an exact test (through the nearest-object \
             shortcut, a cell's object list or a fallback); *collisions*: particles that hit \
             an object; *missed*: particles whose state after the step differs from the \
             brute-force reference's, from the same state; *speed-up*: brute-force time over \
             5-D time. Times are one measurement of the collision step of that frame.\n"
        );
        let _ = writeln!(s, "The paper (Pentium 166 MHz, seconds per frame):\n");
        let _ = writeln!(
            s,
            "| frames | total particles | particles tested | collisions | time with 5-D (s) | time without (s) | speed-up |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|");
        for p in &PAPER_TABLE1 {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.1} | {:.1} | {:.2}x |",
                p.frames,
                thousands(p.particles),
                thousands(p.tested),
                thousands(p.collisions),
                p.time_5d_s,
                p.time_brute_s,
                p.speedup()
            );
        }
        s
    }

    /// The accelerated step's phases and main counters, as aligned text, for the rows of
    /// Table 1.
    #[must_use]
    pub fn phases_text(&self) -> String {
        let head = [
            "frames",
            "classify ms",
            "cones ms",
            "exact ms",
            "fallback ms",
            "far",
            "nearest",
            "culled",
            "candidates",
            "fallbacks",
            "new cells",
            "tests",
        ];
        let mut rows = vec![head.iter().map(|s| s.to_string()).collect::<Vec<_>>()];
        for f in self.table1_rows() {
            let c = &f.counters;
            rows.push(vec![
                f.frame.to_string(),
                format!("{:.2}", f.phases.classify_ms),
                format!("{:.2}", f.phases.cones_ms),
                f.phases
                    .exact_ms
                    .map_or_else(|| "-".to_string(), |t| format!("{t:.2}")),
                f.phases
                    .fallback_ms
                    .map_or_else(|| "-".to_string(), |t| format!("{t:.2}")),
                thousands(c.far),
                thousands(c.nearest_only),
                thousands(c.culled),
                thousands(c.candidates),
                thousands(c.fallbacks()),
                thousands(c.new_cells),
                thousands(c.object_tests),
            ]);
        }
        align(&rows).join("\n") + "\n"
    }
}

fn csv<'a>(rows: impl Iterator<Item = &'a FrameReport>) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for f in rows {
        s.push_str(&f.csv_row());
        s.push('\n');
    }
    s
}

/// `1234567` as `1,234,567`.
#[must_use]
pub fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Right-aligned columns, two spaces apart; the first row is the header, underlined.
/// Table 1 of two runs of the same frames side by side (`ours`, e.g. the default settings,
/// and `method`, e.g. the paper's method) with the paper's published figures: per row the
/// frame, the particles, and for each run the particles tested, the collisions, the 5-D
/// time (ms) and the speed-up over its own brute force; then the paper's tested, collisions
/// and speed-up.
#[must_use]
pub fn table1_methods_text(ours: &Report, method: &Report, labels: (&str, &str)) -> String {
    let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let run = ["tested", "collisions", "5-D ms", "speed-up"];
    let mut groups: [Vec<Vec<String>>; 4] = [
        vec![strings(&["frames", "particles"])],
        vec![strings(&run)],
        vec![strings(&run)],
        vec![strings(&["tested", "collisions", "speed-up"])],
    ];
    let figures = |f: &FrameReport| {
        vec![
            thousands(f.tested),
            thousands(f.collisions),
            format!("{:.2}", f.time_5d_ms),
            format!("{:.2}x", f.speedup),
        ]
    };
    for f in ours.table1_rows() {
        groups[0].push(vec![f.frame.to_string(), thousands(f.particles)]);
        groups[1].push(figures(f));
        groups[2].push(
            method
                .frames
                .iter()
                .find(|g| g.frame == f.frame)
                .map_or_else(|| vec!["-".to_string(); 4], figures),
        );
        groups[3].push(match paper_row(f.frame) {
            Some(p) => vec![
                thousands(p.tested),
                thousands(p.collisions),
                format!("{:.2}x", p.speedup()),
            ],
            None => vec!["-".to_string(); 3],
        });
    }
    let groups: Vec<Vec<String>> = groups.iter().map(|g| align(g)).collect();
    let width: Vec<usize> = groups
        .iter()
        .map(|g| g.iter().map(|l| l.chars().count()).max().unwrap_or(0))
        .collect();
    let titles = ["", labels.0, labels.1, "the paper (Pentium 166 MHz)"];
    let mut s = String::new();
    let head: Vec<String> = titles
        .iter()
        .zip(&width)
        .map(|(t, &w)| format!("{t:<w$}"))
        .collect();
    let _ = writeln!(s, "{}", head.join(" | ").trim_end());
    for k in 0..groups[0].len() {
        let cells: Vec<String> = groups
            .iter()
            .zip(&width)
            .map(|(g, &w)| format!("{:<w$}", g[k]))
            .collect();
        let sep = if groups[0][k].starts_with('-') {
            "-+-"
        } else {
            " | "
        };
        let _ = writeln!(s, "{}", cells.join(sep).trim_end());
    }
    s
}

fn align(rows: &[Vec<String>]) -> Vec<String> {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let width: Vec<usize> = (0..cols)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(|s| s.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut lines = Vec::with_capacity(rows.len() + 1);
    for (k, r) in rows.iter().enumerate() {
        let cells: Vec<String> = r
            .iter()
            .enumerate()
            .map(|(c, v)| format!("{v:>w$}", w = width[c]))
            .collect();
        lines.push(cells.join("  "));
        if k == 0 {
            lines.push("-".repeat(width.iter().sum::<usize>() + 2 * cols.saturating_sub(1)));
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1_000), "1,000");
        assert_eq!(thousands(200_728), "200,728");
        assert_eq!(thousands(1_234_567), "1,234,567");
    }

    #[test]
    fn table1_rows_are_every_fifth_frame_and_the_last() {
        let f = |n| {
            FrameReport::new(
                n,
                Counters::default(),
                0,
                1.0,
                2.0,
                PhaseTimes::default(),
                0,
            )
        };
        let r = Report {
            scene: "t".into(),
            threads: 1,
            grid: [16, 16, 16, 32, 16],
            culling: "sampled".into(),
            mode: StepMode::Fused,
            dt: 0.1,
            frames: (1..=12).map(f).collect(),
        };
        let rows: Vec<usize> = r.table1_rows().map(|f| f.frame).collect();
        assert_eq!(rows, vec![5, 10, 12]);
        let csv = r.table1_csv();
        assert_eq!(csv.lines().next(), Some(CSV_HEADER));
        assert_eq!(csv.lines().nth(1), Some("5,0,0,0,0,1.000,2.000,2.00"));
        assert!(r.summary_line().ends_with("speedup=2.00"));
        let back: Report = serde_json::from_str(&r.to_json()).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn paper_speedup_at_40_frames() {
        let p = paper_row(40).unwrap();
        assert!((p.speedup() - 2.775).abs() < 1e-3);
    }
}
