//! The live line of `generator show`: where the show is, read from the state frames' headers as
//! the navigator publishes them (a subscriber of the run's state service, read five times a
//! second; a reader that falls behind loses frames, never slows the navigator). Realtime: show
//! time, episode and category, how far the formation is, the applied field's age, missed
//! deadlines and hover ticks so far. Lockstep: the episode and its tick.
//!
//! Shown only on a terminal and without `--json`, so tests and scripts never open the
//! subscriber.

use std::io::IsTerminal;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use genswarms_common::config::ShowConfig;
use genswarms_common::ipc::IpcSettings;
use genswarms_common::msg::{FrameHeader, Stage, flags};
use genswarms_common::topic::{FrameTopic, Topics};

/// The line's thread; dropping it stops the thread and clears the line.
pub struct Line {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// What the line has seen so far.
#[derive(Debug, Default)]
struct Seen {
    first: Option<(u64, u64)>,
    hover: u64,
}

fn text(config: &ShowConfig, h: &FrameHeader, seen: &mut Seen) -> String {
    let subject = config
        .field
        .category_of(h.episode)
        .unwrap_or("target flight");
    if !config.realtime.enabled {
        return format!(
            "episode {} ({subject}) tick {}/{}",
            h.episode, h.tick, h.steps
        );
    }
    let deadline = h.stamp_of(Stage::TickDeadline);
    let (d0, s0) = *seen.first.get_or_insert((deadline, h.seq));
    let period = config.realtime.period_ns().max(1);
    let ticks_due = deadline.saturating_sub(d0) / period + 1;
    let missed = ticks_due.saturating_sub(h.seq - s0 + 1);
    if h.has(flags::HOVER) {
        seen.hover += 1;
    }
    let phase = if h.has(flags::TRANSITION) {
        "flying to the next cloud".to_string()
    } else if h.has(flags::FINAL_HOLD) {
        "holding the shape".to_string()
    } else {
        format!("formation {:.0} %", 100.0 * (1.0 - h.t_flow))
    };
    let age = match h.stamp_of(Stage::SourcePublished) {
        0 => "no field yet".to_string(),
        src => format!(
            "field age {:.0} ms",
            h.stamp_of(Stage::TickWoke).saturating_sub(src) as f64 / 1e6
        ),
    };
    format!(
        "show {:.1} s · episode {} ({subject}) · {phase} · {age} · {missed} missed · {} hover{}",
        deadline.saturating_sub(d0) as f64 / 1e9,
        h.episode,
        seen.hover,
        if h.has(flags::HOVER) {
            " (hovering)"
        } else {
            ""
        }
    )
}

impl Line {
    /// Starts the line for the run `run_id` when `show` and stderr is a terminal; a line that
    /// cannot open its subscriber is simply not shown.
    pub fn start(config: &ShowConfig, run_id: &str, root: Option<&Path>, show: bool) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        if !show || !std::io::stderr().is_terminal() {
            return Self { stop, thread: None };
        }
        let (config, run_id, root) = (
            config.clone(),
            run_id.to_string(),
            root.map(Path::to_path_buf),
        );
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("show-progress".into())
            .spawn(move || {
                let Ok(ipc) = IpcSettings::new(&run_id, root) else {
                    return;
                };
                let Ok(node) = ipc.create_node("launcher") else {
                    return;
                };
                let Ok(service) =
                    Topics::new(&ipc).open_frames(&node, FrameTopic::State, &config.ipc)
                else {
                    return;
                };
                let Ok(states) = service.subscriber(2) else {
                    return;
                };
                let bar = genswarms_common::progress::stage_line(true, "show");
                let mut seen = Seen::default();
                while !flag.load(Ordering::Relaxed) {
                    let mut newest = None;
                    while let Ok(Some(s)) = states.receive() {
                        newest = Some(*s.user_header());
                    }
                    if let Some(h) = newest {
                        bar.set_message(text(&config, &h, &mut seen));
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
                bar.finish_and_clear();
            })
            .ok();
        Self { stop, thread }
    }
}

impl Drop for Line {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
