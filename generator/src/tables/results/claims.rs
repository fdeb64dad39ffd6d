//! The paper's qualitative claims, each a statement and its test, checked on our rows and on
//! the paper's own.

use genswarms_common::report::RunReport;

use super::Method;
use super::paper::{PAPER_TABLE1, PaperRow};
use super::{num, row};

/// The numbers a claim looks at, from our report or from a paper row.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scores {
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
pub(super) struct Rows {
    pub(super) gs: Scores,
    pub(super) cfm: Scores,
    pub(super) orca: Option<Scores>,
    pub(super) diffusion: Option<Scores>,
}

/// One of the paper's claims on one set of rows: whether it holds, and the numbers that say so
/// (`None` when the rows lack what it needs).
pub(super) type Claim = fn(&Rows) -> Option<(bool, String)>;

/// The paper's claims (issue 7, docs/method.md §9), each a statement and its test.
pub(super) const CLAIMS: [(&str, Claim); 8] = [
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
pub(super) fn checks(rows: &[RunReport]) -> String {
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
