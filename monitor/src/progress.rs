//! The one line on stderr that names the stage a long offline command (`monitor report`,
//! `monitor export`) is in.

/// A spinner line `elapsed command spinner message`, cleared when dropped, on success or error
/// alike; hidden without `show` (`--json`), and where stderr is not a terminal.
pub(crate) fn stage_line(show: bool, command: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let template = format!("{{elapsed_precise}} {command} {{spinner}} {{msg}}");
    let bar = indicatif::ProgressBar::new_spinner()
        .with_style(
            indicatif::ProgressStyle::with_template(&template).expect("a valid progress template"),
        )
        .with_finish(indicatif::ProgressFinish::AndClear);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}
