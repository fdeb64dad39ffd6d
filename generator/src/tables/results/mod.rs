//! Table 1 and Table 2 in the paper's layout, our numbers next to the paper's (docs/method.md
//! §9), the paper's qualitative claims checked on our numbers and on its own, and where the
//! time went.
//!
//! Everything here is computed from the evaluation summary and the monitor's report rows, so
//! `docs/results.md` can be regenerated from the JSON files at any time ([`update_doc`]); a
//! test checks that the committed document matches its committed JSON.

mod claims;
mod doc;
mod paper;

use genswarms_common::report::RunReport;

use super::{Method, Table, TablesSummary, steps_run_name};
use claims::checks;
pub use doc::{block_name, block_of, rerender_doc, update_doc, with_block};
pub use paper::{PAPER_TABLE1, PAPER_TABLE2, PaperRow};

/// The table head with `first` as the label column.
fn header(first: &str) -> String {
    format!(
        "| {first} | COV ↑ | MMD ↓ | TRAJ % ↓ | FIN % ↓ | ACC ↓ | JERK ↓ | DIR ↓ | DIST ↓ |\n|---|{}\n",
        "---:|".repeat(8)
    )
}

/// `value` with about three significant digits.
pub(super) fn num(value: f64) -> String {
    let a = value.abs();
    if a == 0.0 {
        "0".into()
    } else if a >= 100.0 {
        format!("{value:.1}")
    } else if a >= 1.0 {
        format!("{value:.2}")
    } else if a >= 0.01 {
        format!("{value:.3}")
    } else {
        format!("{value:.4}")
    }
}

fn opt(value: Option<f64>) -> String {
    value.map_or_else(|| "–".into(), num)
}

fn our_cells(r: &RunReport) -> String {
    format!(
        "{} | {} | {} | {} | {} | {} | {} | {}",
        opt(r.cov),
        opt(r.mmd),
        num(r.traj.mean),
        num(r.fin.mean),
        num(r.acc.mean),
        num(r.jerk.mean),
        num(r.dir.mean),
        num(r.dist.mean)
    )
}

fn paper_cells(p: &PaperRow) -> String {
    [p.cov, p.mmd, p.traj, p.fin, p.acc, p.jerk, p.dir, p.dist]
        .map(num)
        .join(" | ")
}

pub(super) fn row<'a>(rows: &'a [RunReport], name: &str) -> Option<&'a RunReport> {
    rows.iter().find(|r| r.name == name)
}

/// The Markdown block of an evaluation: the table with the paper's rows, the claims checked,
/// and the time.
pub fn render(summary: &TablesSummary, rows: &[RunReport]) -> String {
    let mut s = String::new();
    match summary.table {
        Table::Methods => {
            s.push_str(&format!(
                "Table 1 — {} drones, {} {} samples, seed {}; ours from the pipeline, the \
                 paper's below each (its Diffusion and CFM smoothness cells read as docs/method.md \
                 §9.2 explains).\n\n{}",
                summary.drones,
                summary.samples,
                summary.category,
                summary.seed,
                header("model")
            ));
            for method in Method::ALL {
                let Some(r) = row(rows, method.name()) else {
                    continue;
                };
                s.push_str(&format!(
                    "| **{}** (ours) | {} |\n",
                    method.label(),
                    our_cells(r)
                ));
                if let Some(p) = PAPER_TABLE1.iter().find(|p| p.label == method.label()) {
                    s.push_str(&format!("| {} (paper) | {} |\n", p.label, paper_cells(p)));
                }
            }
            s.push_str(&checks(rows));
            if row(rows, Method::CfmOrca.name()).is_some() {
                s.push_str(match summary.orca_start {
                    super::OrcaStart::SameNoise => {
                        "\nCFM+ORCA starts each sample from the CFM run's own X_T (`same_noise`, \
                         docs/method.md §7.3).\n"
                    }
                    super::OrcaStart::FreshNoise => {
                        "\nCFM+ORCA starts each sample from a fresh X_T (`fresh_noise`, \
                         docs/method.md §7.3).\n"
                    }
                });
            }
        }
        Table::Steps => {
            s.push_str(&format!(
                "Table 2 — Gen-Swarms, {} drones, {} {} samples, seed {}; the paper's collision \
                 counts converted to % of 2048 drones.\n\n{}",
                summary.drones,
                summary.samples,
                summary.category,
                summary.seed,
                header("steps (Δt)")
            ));
            for (steps, p) in &PAPER_TABLE2 {
                let dt = 1.0 / *steps as f64;
                if let Some(r) = row(rows, &steps_run_name(*steps)) {
                    s.push_str(&format!(
                        "| **{steps}** ({dt}) (ours) | {} |\n",
                        our_cells(r)
                    ));
                }
                s.push_str(&format!(
                    "| {steps} ({dt}) (paper) | {} |\n",
                    paper_cells(p)
                ));
            }
        }
    }
    let o = &summary.orca;
    s.push_str(&format!(
        "\nORCA (model units, flow time): radius {} per drone (centres kept {} apart; κ = 0.06), \
         neighbour distance {}{}, {} neighbours, time horizon {}, speed limit {}.\n",
        o.radius,
        2.0 * o.radius,
        o.neighbor_dist,
        if o.safe_reach {
            " (searched to at least the one-step reach 2·radius + 2·speed limit/K)"
        } else {
            " (searched exactly, as RVO2-3D does)"
        },
        o.max_neighbors,
        o.time_horizon,
        o.max_speed
    ));
    s.push_str(
        "\nUnits: collisions in % of drones whose nearest neighbour is closer than κ = 2 m (TRAJ \
         over all K + 1 frames, X_T included; FIN at the last frame); ACC m/frame², JERK \
         m/frame³, DIR rad, DIST m (one frame is the time unit, docs/method.md §8.5); MMD is the \
         squared Chamfer distance at the quality scale (shape_bbox ×100, §8.1). Means over \
         samples; report.json has median, std, min and max.\n",
    );
    if !summary.models.is_empty() {
        let models: Vec<String> = summary
            .models
            .iter()
            .map(|(name, w)| {
                let origin = if w.bundled { "bundled; " } else { "" };
                format!(
                    "{name} `{}` ({origin}weights SHA-256 `{}`)",
                    w.folder, w.sha256
                )
            })
            .collect();
        s.push_str(&format!("\nModels: {}.\n", models.join("; ")));
    }
    s.push_str(&timing(summary));
    s
}

fn timing(summary: &TablesSummary) -> String {
    let mut s = String::from(
        "\n| run | episodes | wall (s) | s / episode | generator + IPC per tick (µs, median) | navigator step per tick (µs, median) |\n\
         |---|---:|---:|---:|---:|---:|\n",
    );
    for r in &summary.runs {
        s.push_str(&format!(
            "| {} | {} | {:.0} | {:.2} | {:.0} | {:.0} |\n",
            r.plan.name,
            r.episodes,
            r.wall_s,
            r.wall_s / r.episodes.max(1) as f64,
            r.field_wait_us,
            r.navigator_step_us
        ));
    }
    let flown: f64 = summary.runs.iter().map(|r| r.wall_s).sum();
    s.push_str(&format!(
        "\nShows: {flown:.0} s in all (process start-up included); report (metrics of every \
         frame, COV/MMD, figures): {:.0} s. Command: `{}`.\n",
        summary.report_s, summary.command
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::claims::*;
    use super::*;
    use std::path::Path;

    #[test]
    fn paper_table2_counts_become_percent_of_2048() {
        let (_, p) = PAPER_TABLE2[4];
        assert!((p.traj - 0.83 / 2048.0 * 100.0).abs() < 1e-12);
        // The 100-step row's TRAJ is Table 1's 0.04 %.
        assert!((p.traj - 0.04).abs() < 0.001);
    }

    #[test]
    fn a_block_is_replaced_in_place_and_appended_when_missing() {
        let doc = "intro\n";
        let once = with_block(doc, "table1", "A\n");
        assert_eq!(block_of(&once, "table1"), Some("A\n"));
        let twice = with_block(&once, "table1", "B\n");
        assert_eq!(block_of(&twice, "table1"), Some("B\n"));
        assert!(twice.starts_with("intro\n") && !twice.contains("A\n<!--"));
        assert_eq!(block_of(&twice, "table2"), None);
    }

    /// docs/results.md's generated blocks are exactly what [`render`] makes of the JSON
    /// committed next to it (docs/results/<block>/summary.json and report.json).
    #[test]
    fn the_results_document_is_regenerated_from_its_json() {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs");
        let doc = std::fs::read_to_string(docs.join("results.md")).expect("docs/results.md");
        let mut checked = 0;
        for entry in std::fs::read_dir(docs.join("results")).expect("docs/results/") {
            let dir = entry.unwrap().path();
            let (Ok(summary), Ok(report)) = (
                std::fs::read_to_string(dir.join("summary.json")),
                std::fs::read_to_string(dir.join("report.json")),
            ) else {
                continue;
            };
            let name = dir.file_name().unwrap().to_string_lossy().into_owned();
            let summary: TablesSummary = serde_json::from_str(&summary).unwrap();
            let rows: Vec<RunReport> = serde_json::from_str(&report).unwrap();
            let block = block_of(&doc, &name).unwrap_or_else(|| panic!("no {name} block"));
            assert_eq!(block, render(&summary, &rows), "block {name} is stale");
            checked += 1;
        }
        assert!(checked > 0, "docs/results/ holds no evaluation");
    }

    /// The paper's own Table 1 (in the §9.2 reading) bears out every claim but one: its
    /// Gen-Swarms is rougher than its CFM (ACC 0.014 against 0.01, JERK 0.004 against 0.003).
    #[test]
    fn the_papers_own_table_fails_only_the_smoothness_claim() {
        let scores = |i: usize| Scores::from(&PAPER_TABLE1[i]);
        let paper = Rows {
            diffusion: Some(scores(0)),
            cfm: scores(1),
            orca: Some(scores(2)),
            gs: scores(3),
        };
        let failed: Vec<&str> = CLAIMS
            .iter()
            .filter(|(_, claim)| !claim(&paper).expect("all rows present").0)
            .map(|(statement, _)| *statement)
            .collect();
        assert_eq!(failed, ["Gen-Swarms is at least as smooth as CFM"]);
    }

    /// Evaluations that finish at the same moment (the two lanes of
    /// scripts/regenerate-results.sh) must not overwrite each other's blocks.
    #[test]
    fn blocks_written_at_once_are_all_kept() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/results/table1-radius");
        let read = |f: &str| std::fs::read_to_string(data.join(f)).expect("committed JSON");
        let summary: TablesSummary = serde_json::from_str(&read("summary.json")).unwrap();
        let rows: Vec<RunReport> = serde_json::from_str(&read("report.json")).unwrap();
        let dir = std::env::temp_dir().join(format!("gs-doc-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let doc = dir.join("page.md");
        std::fs::write(&doc, "intro\n").unwrap();
        let names: Vec<String> = (0..8).map(|i| format!("block{i}")).collect();
        std::thread::scope(|s| {
            for name in &names {
                s.spawn(|| update_doc(&doc, name, &summary, &rows).unwrap());
            }
        });
        let text = std::fs::read_to_string(&doc).unwrap();
        assert!(text.starts_with("intro\n"));
        for name in &names {
            assert_eq!(
                block_of(&text, name),
                Some(render(&summary, &rows).as_str()),
                "{name}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The settings files the ablation blocks' commands name are valid show configs.
    #[test]
    fn the_ablation_configs_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/results/configs");
        let mut loaded = 0;
        for entry in std::fs::read_dir(&dir).expect("docs/results/configs/") {
            let path = entry.unwrap().path();
            genswarms_common::config::ShowConfig::load(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            loaded += 1;
        }
        assert_eq!(loaded, 2);
    }

    #[test]
    fn numbers_keep_about_three_significant_digits() {
        assert_eq!(num(2836.74), "2836.7");
        assert_eq!(num(44.07), "44.07");
        assert_eq!(num(0.54), "0.540");
        assert_eq!(num(0.003), "0.0030");
        assert_eq!(num(0.0), "0");
    }
}
