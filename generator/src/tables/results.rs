//! Table 1 and Table 2 in the paper's layout, our numbers next to the paper's (method-spec
//! §9), the paper's qualitative claims checked on our numbers and on its own, and where the
//! time went.
//!
//! Everything here is computed from the evaluation summary and the monitor's report rows, so
//! `docs/results.md` can be regenerated from the JSON files at any time ([`update_doc`]); a
//! test checks that the committed document matches its committed JSON.

use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use genswarms_common::report::RunReport;

use super::{EvalSummary, Method, Table, io, steps_run_name};

/// One row of a published table, collisions in % (Table 2's counts converted).
#[derive(Debug, Clone, Copy)]
pub struct PaperRow {
    /// Row label.
    pub label: &'static str,
    /// COV ↑.
    pub cov: f64,
    /// MMD ↓.
    pub mmd: f64,
    /// TRAJ (%).
    pub traj: f64,
    /// FIN (%).
    pub fin: f64,
    /// ACC (m/frame²).
    pub acc: f64,
    /// JERK (m/frame³).
    pub jerk: f64,
    /// DIR (rad).
    pub dir: f64,
    /// DIST (m).
    pub dist: f64,
}

/// Table 1 of the paper (method-spec §9.1), with the Diffusion and CFM smoothness cells read
/// as (DIR, ACC, JERK) (the column shift of §9.2): printed ACC/JERK/DIR 0.97/7.05/12.19 and
/// 0.54/0.01/0.003 become ACC 7.05, JERK 12.19, DIR 0.97 and ACC 0.01, JERK 0.003, DIR 0.54.
pub const PAPER_TABLE1: [PaperRow; 4] = [
    PaperRow {
        label: "Diffusion",
        cov: 0.49,
        mmd: 29.81,
        traj: 11.31,
        fin: 48.98,
        acc: 7.05,
        jerk: 12.19,
        dir: 0.97,
        dist: 495.25,
    },
    PaperRow {
        label: "CFM",
        cov: 0.45,
        mmd: 32.24,
        traj: 15.38,
        fin: 42.87,
        acc: 0.01,
        jerk: 0.003,
        dir: 0.54,
        dist: 44.07,
    },
    PaperRow {
        label: "CFM+ORCA",
        cov: 0.01,
        mmd: 2836.74,
        traj: 0.05,
        fin: 0.02,
        acc: 0.008,
        jerk: 0.005,
        dir: 0.05,
        dist: 46.45,
    },
    PaperRow {
        label: "Gen-Swarms",
        cov: 0.46,
        mmd: 31.87,
        traj: 0.04,
        fin: 0.0,
        acc: 0.014,
        jerk: 0.004,
        dir: 0.54,
        dist: 44.04,
    },
];

/// Table 2 of the paper (method-spec §9.3); its collision columns are drone counts out of
/// 2048, converted here to % (count / 2048 · 100).
pub const PAPER_TABLE2: [(u32, PaperRow); 5] = [
    (
        5,
        paper_steps_row("5", 0.29, 43.09, 119.0, 395.0, 5.40, 5.32, 0.64, 43.21),
    ),
    (
        10,
        paper_steps_row("10", 0.42, 34.15, 46.16, 315.26, 1.39, 0.97, 0.58, 44.05),
    ),
    (
        25,
        paper_steps_row("25", 0.46, 31.85, 3.85, 11.56, 0.23, 0.11, 0.55, 47.74),
    ),
    (
        50,
        paper_steps_row("50", 0.45, 31.81, 1.68, 0.58, 0.058, 0.02, 0.55, 44.04),
    ),
    (
        100,
        paper_steps_row("100", 0.46, 31.87, 0.83, 0.0, 0.014, 0.004, 0.54, 44.0),
    ),
];

#[allow(clippy::too_many_arguments)]
const fn paper_steps_row(
    label: &'static str,
    cov: f64,
    mmd: f64,
    traj_count: f64,
    fin_count: f64,
    acc: f64,
    jerk: f64,
    dir: f64,
    dist: f64,
) -> PaperRow {
    PaperRow {
        label,
        cov,
        mmd,
        traj: traj_count / 2048.0 * 100.0,
        fin: fin_count / 2048.0 * 100.0,
        acc,
        jerk,
        dir,
        dist,
    }
}

/// The table head with `first` as the label column.
fn header(first: &str) -> String {
    format!(
        "| {first} | COV ↑ | MMD ↓ | TRAJ % ↓ | FIN % ↓ | ACC ↓ | JERK ↓ | DIR ↓ | DIST ↓ |\n|---|{}\n",
        "---:|".repeat(8)
    )
}

/// `value` with about three significant digits.
fn num(value: f64) -> String {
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

fn row<'a>(rows: &'a [RunReport], name: &str) -> Option<&'a RunReport> {
    rows.iter().find(|r| r.name == name)
}

/// The Markdown block of an evaluation: the table with the paper's rows, the claims checked,
/// and the time.
pub fn render(summary: &EvalSummary, rows: &[RunReport]) -> String {
    let mut s = String::new();
    match summary.table {
        Table::Methods => {
            s.push_str(&format!(
                "Table 1 — {} drones, {} {} samples, seed {}; ours from the pipeline, the \
                 paper's below each (its Diffusion and CFM smoothness cells read as method-spec \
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
                         method-spec §7.3).\n"
                    }
                    super::OrcaStart::FreshNoise => {
                        "\nCFM+ORCA starts each sample from a fresh X_T (`fresh_noise`, \
                         method-spec §7.3).\n"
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
         m/frame³, DIR rad, DIST m (one frame is the time unit, method-spec §8.5); MMD is the \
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

/// The numbers a claim looks at, from our report or from a paper row.
#[derive(Debug, Clone, Copy)]
struct Scores {
    traj: f64,
    fin: f64,
    acc: f64,
    jerk: f64,
    dist: f64,
    cov: Option<f64>,
    mmd: Option<f64>,
}

impl From<&RunReport> for Scores {
    fn from(r: &RunReport) -> Self {
        Self {
            traj: r.traj.mean,
            fin: r.fin.mean,
            acc: r.acc.mean,
            jerk: r.jerk.mean,
            dist: r.dist.mean,
            cov: r.cov,
            mmd: r.mmd,
        }
    }
}

impl From<&PaperRow> for Scores {
    fn from(p: &PaperRow) -> Self {
        Self {
            traj: p.traj,
            fin: p.fin,
            acc: p.acc,
            jerk: p.jerk,
            dist: p.dist,
            cov: Some(p.cov),
            mmd: Some(p.mmd),
        }
    }
}

/// Table 1's rows as a claim sees them; the baselines a block did not run are absent.
struct Rows {
    gs: Scores,
    cfm: Scores,
    orca: Option<Scores>,
    diffusion: Option<Scores>,
}

/// One of the paper's claims on one set of rows: whether it holds, and the numbers that say so
/// (`None` when the rows lack what it needs).
type Claim = fn(&Rows) -> Option<(bool, String)>;

/// The paper's claims (issue 7, method-spec §9), each a statement and its test.
const CLAIMS: [(&str, Claim); 8] = [
    ("Gen-Swarms has FIN = 0", |r| {
        Some((r.gs.fin == 0.0, format!("FIN {}", num(r.gs.fin))))
    }),
    (
        "Gen-Swarms' TRAJ is at least 10× below the open-loop baselines'",
        |r| {
            let worst = r.diffusion.map_or(r.cfm.traj, |d| d.traj.min(r.cfm.traj));
            Some((
                r.gs.traj * 10.0 <= worst,
                format!("TRAJ {} vs {}", num(r.gs.traj), num(worst)),
            ))
        },
    ),
    ("Gen-Swarms' TRAJ is within 10× of CFM+ORCA's", |r| {
        let o = r.orca?;
        let ratio = r.gs.traj / o.traj.max(1e-12);
        Some((
            (0.1..=10.0).contains(&ratio),
            format!("{} vs {}", num(r.gs.traj), num(o.traj)),
        ))
    }),
    ("Gen-Swarms is at least as smooth as CFM", |r| {
        Some((
            r.gs.acc <= r.cfm.acc && r.gs.jerk <= r.cfm.jerk,
            format!(
                "ACC {} vs {}, JERK {} vs {}",
                num(r.gs.acc),
                num(r.cfm.acc),
                num(r.gs.jerk),
                num(r.cfm.jerk)
            ),
        ))
    }),
    ("Gen-Swarms' DIST is at most CFM's", |r| {
        Some((
            r.gs.dist <= r.cfm.dist,
            format!("{} vs {} m", num(r.gs.dist), num(r.cfm.dist)),
        ))
    }),
    ("Gen-Swarms' quality is within 10% of CFM's", |r| {
        let (gc, cc, gm, cm) = (r.gs.cov?, r.cfm.cov?, r.gs.mmd?, r.cfm.mmd?);
        Some((
            gc >= 0.9 * cc && gm <= 1.1 * cm,
            format!(
                "COV {} vs {}, MMD {} vs {}",
                num(gc),
                num(cc),
                num(gm),
                num(cm)
            ),
        ))
    }),
    (
        "CFM+ORCA fails to form the shape: COV at most half of CFM's, MMD at least twice",
        |r| {
            let o = r.orca?;
            let (oc, om, cc, cm) = (o.cov?, o.mmd?, r.cfm.cov?, r.cfm.mmd?);
            Some((
                oc <= 0.5 * cc && om >= 2.0 * cm,
                format!(
                    "COV {} vs {}, MMD {} vs {}",
                    num(oc),
                    num(cc),
                    num(om),
                    num(cm)
                ),
            ))
        },
    ),
    (
        "Diffusion is the least smooth: the highest ACC and JERK",
        |r| {
            let d = r.diffusion?;
            let least_smooth = [Some(r.cfm), r.orca, Some(r.gs)]
                .iter()
                .flatten()
                .all(|o| d.acc > o.acc && d.jerk > o.jerk);
            Some((
                least_smooth,
                format!("ACC {}, JERK {}", num(d.acc), num(d.jerk)),
            ))
        },
    ),
];

/// The paper's claims checked on our rows and, the same way, on the paper's own Table 1, so a
/// claim its own numbers do not bear out is not read as our failure.
fn checks(rows: &[RunReport]) -> String {
    let (Some(gs), Some(cfm)) = (row(rows, "gen-swarms"), row(rows, "cfm")) else {
        return String::new();
    };
    let ours = Rows {
        gs: gs.into(),
        cfm: cfm.into(),
        orca: row(rows, "cfm-orca").map(Scores::from),
        diffusion: row(rows, "diffusion").map(Scores::from),
    };
    let paper_row = |m: Method| {
        PAPER_TABLE1
            .iter()
            .find(|p| p.label == m.label())
            .map(Scores::from)
    };
    // The paper's rows, limited to the baselines we ran, so both sides test the same claim.
    let paper = Rows {
        gs: paper_row(Method::GenSwarms).expect("Table 1 has Gen-Swarms"),
        cfm: paper_row(Method::Cfm).expect("Table 1 has CFM"),
        orca: ours.orca.and(paper_row(Method::CfmOrca)),
        diffusion: ours.diffusion.and(paper_row(Method::Diffusion)),
    };
    let mark = |ok: bool| if ok { "✓" } else { "✗" };
    let mut s = String::from(
        "\nThe paper's claims, checked on our numbers (and on the paper's own Table 1):\n\n",
    );
    for (statement, claim) in CLAIMS {
        let Some((ok, detail)) = claim(&ours) else {
            continue;
        };
        let paper_side = claim(&paper).map_or_else(String::new, |(p_ok, p_detail)| {
            format!("; paper {}: {p_detail}", mark(p_ok))
        });
        s.push_str(&format!(
            "- {} {statement} (ours {detail}{paper_side}).\n",
            mark(ok)
        ));
    }
    s
}

fn timing(summary: &EvalSummary) -> String {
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

/// The default name of a table's generated block.
pub fn block_name(table: Table) -> &'static str {
    match table {
        Table::Methods => "table1",
        Table::Steps => "table2",
    }
}

/// Marker lines around the generated block `name` in a document.
fn markers(name: &str) -> (String, String) {
    (
        format!("<!-- BEGIN generated {name}: generator eval --doc; do not edit by hand -->"),
        format!("<!-- END generated {name} -->"),
    )
}

/// `doc` with the block `name` replaced by `block` (appended when absent).
pub fn with_block(doc: &str, name: &str, block: &str) -> String {
    let (begin, end) = markers(name);
    let fresh = format!("{begin}\n{block}{end}");
    match (doc.find(&begin), doc.find(&end)) {
        (Some(b), Some(e)) if e > b => format!("{}{fresh}{}", &doc[..b], &doc[e + end.len()..]),
        _ => format!("{doc}\n{fresh}\n"),
    }
}

/// The block `name` in `doc`, if present.
pub fn block_of<'d>(doc: &'d str, name: &str) -> Option<&'d str> {
    let (begin, end) = markers(name);
    let b = doc.find(&begin)? + begin.len() + 1;
    let e = doc.find(&end)?;
    (e >= b).then(|| &doc[b..e])
}

/// Rewrites the generated block `name` in the document at `path` with this evaluation, and
/// keeps the JSON it was rendered from next to it (`<doc stem>/<name>/summary.json` and
/// `report.json`), so the block can always be checked against its data. The document is
/// locked while it is read and rewritten, so evaluations that finish together (two lanes of
/// `scripts/regenerate-results.sh`) both keep their blocks.
pub fn update_doc(
    path: &Path,
    name: &str,
    summary: &EvalSummary,
    rows: &[RunReport],
) -> crate::Result<()> {
    let data = path.with_extension("").join(name);
    std::fs::create_dir_all(&data).map_err(|e| io(&data, e))?;
    for (file, json) in [
        ("summary.json", serde_json::to_string_pretty(summary)),
        ("report.json", serde_json::to_string_pretty(rows)),
    ] {
        let p = data.join(file);
        std::fs::write(&p, json.expect("evaluation data serialises")).map_err(|e| io(&p, e))?;
    }
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| io(path, e))?;
    file.lock().map_err(|e| io(path, e))?;
    let mut doc = String::new();
    file.read_to_string(&mut doc).map_err(|e| io(path, e))?;
    let text = with_block(&doc, name, &render(summary, rows));
    file.seek(SeekFrom::Start(0))
        .and_then(|_| file.set_len(0))
        .and_then(|()| file.write_all(text.as_bytes()))
        .map_err(|e| io(path, e))
}

/// Re-renders every generated block of the document at `path` from the JSON stored next to
/// it (after a change to the rendering; no evaluation runs). Returns the blocks rewritten.
pub fn rerender_doc(path: &Path) -> crate::Result<Vec<String>> {
    let mut doc = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
    let data = path.with_extension("");
    let entries = std::fs::read_dir(&data).map_err(|e| io(&data, e))?;
    let mut dirs: Vec<_> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    dirs.sort();
    let mut names = Vec::new();
    for dir in dirs
        .into_iter()
        .filter(|d| d.join("summary.json").is_file())
    {
        let read = |file: &str| -> crate::Result<String> {
            let p = dir.join(file);
            std::fs::read_to_string(&p).map_err(|e| io(&p, e))
        };
        let summary: EvalSummary = serde_json::from_str(&read("summary.json")?)
            .map_err(|e| io(&dir.join("summary.json"), e))?;
        let rows: Vec<RunReport> = serde_json::from_str(&read("report.json")?)
            .map_err(|e| io(&dir.join("report.json"), e))?;
        let name = dir
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        doc = with_block(&doc, &name, &render(&summary, &rows));
        names.push(name);
    }
    std::fs::write(path, doc).map_err(|e| io(path, e))?;
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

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
            let summary: EvalSummary = serde_json::from_str(&summary).unwrap();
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
        let summary: EvalSummary = serde_json::from_str(&read("summary.json")).unwrap();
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
