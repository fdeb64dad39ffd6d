//! The one progress style of the project's long commands: a line on stderr that starts with
//! the elapsed time and the command's label, either as a bar over a known count
//! (`generator tables`, `train`, `dataset`) or as a spinner naming the stage
//! (`monitor report`, `monitor export`). Both are hidden when `show` is false (`--json`) and
//! where stderr is not a terminal, and cleared when they finish.

use indicatif::{ProgressBar, ProgressFinish, ProgressStyle};

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .expect("a valid progress template")
        .progress_chars("=> ")
}

/// A bar "elapsed label [bar] pos/len unit ETA msg" over `len` items.
pub fn bar(show: bool, len: u64, label: &str, unit: &str) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let template = format!(
        "{{elapsed_precise}} {label} [{{bar:30}}] {{pos}}/{{len}} {unit}  ETA {{eta}}  {{msg}}"
    );
    ProgressBar::new(len)
        .with_style(style(&template))
        .with_finish(ProgressFinish::AndClear)
}

/// A spinner line "elapsed label spinner msg" naming the stage a command is in.
pub fn stage_line(show: bool, label: &str) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let template = format!("{{elapsed_precise}} {label} {{spinner}} {{msg}}");
    let bar = ProgressBar::new_spinner()
        .with_style(style(&template))
        .with_finish(ProgressFinish::AndClear);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}
