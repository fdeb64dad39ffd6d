//! The paper's published rows (docs/method.md §9), collisions in % (Table 2's counts
//! converted), and Table 1's smoothness cells read as §9.2 says.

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

/// Table 1 of the paper (docs/method.md §9.1), with the Diffusion and CFM smoothness cells read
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

/// Table 2 of the paper (docs/method.md §9.3); its collision columns are drone counts out of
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
