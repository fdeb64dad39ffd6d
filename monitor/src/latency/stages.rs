//! The latency stages of a show, and the collector that turns recorded frames into their
//! samples, checking as it goes that every stage's stamps are present and ordered.
//!
//! One mechanism serves the live channel (`/swarm/latency`, fed frame by frame by the
//! monitor's worker) and `monitor latency` (fed from recordings): [`Collector::frame`].
//!
//! Two stages count every state that asked for a field, not only those the generator
//! answered: in realtime the generator works on the newest state and skips the ones that
//! arrived while it computed, so a stall (a stopped generator, a restart) would otherwise
//! vanish from the figures. `generator.state_wait` is a state's publication → the generator
//! taking it *or a newer one*, and `sense_to_act` its publication → the navigator taking a
//! field computed from it or a newer one. In lockstep every state is answered, and they equal
//! `ipc.state_to_generator` and state → field taken.

use std::collections::VecDeque;

use super::stamps::FrameTiming;

/// The show's mode, which decides the stages that apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The navigator waits for every field.
    Lockstep,
    /// A fixed-rate control loop of this period (ns).
    Realtime {
        /// The control period (ns).
        period_ns: u64,
    },
}

impl Mode {
    /// `"lockstep"` or `"realtime"`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime { .. } => "realtime",
        }
    }

    fn realtime(self) -> bool {
        matches!(self, Mode::Realtime { .. })
    }
}

/// The stages, in the order of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum StageId {
    /// State published → the generator received it.
    StateToGenerator,
    /// State published → the generator took it or a newer one.
    GeneratorStateWait,
    /// The generator's field computation.
    GeneratorField,
    /// Field computed → published.
    GeneratorPublish,
    /// Lockstep: field published → the navigator received it.
    FieldToNavigator,
    /// Realtime: field published → taken into a control tick.
    FieldWait,
    /// The navigator's intake.
    NavigatorIntake,
    /// ORCA-3D.
    NavigatorOrca,
    /// Integration.
    NavigatorIntegrate,
    /// Integrated → state published.
    NavigatorPublish,
    /// The navigator's whole tick: intake to publication.
    NavigatorStep,
    /// State published → the monitor received it.
    StateToMonitor,
    /// The monitor's queue.
    MonitorQueue,
    /// The monitor's metrics.
    MonitorMeasure,
    /// The monitor's recording of a frame.
    MonitorWrite,
    /// State published → a field computed from it (or a newer state) taken by the navigator.
    SenseToAct,
    /// Realtime: the applied field's age at each control tick.
    FieldAge,
    /// The time between consecutive ticks.
    Period,
    /// Realtime: how late the loop woke for its deadline.
    WakeLate,
}

/// Which modes a stage applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applies {
    /// Both.
    Both,
    /// Lockstep only.
    Lockstep,
    /// Realtime only.
    Realtime,
}

/// One stage: its name (the process it belongs to first), what it measures, and how.
#[derive(Debug, Clone, Copy)]
pub struct StageDef {
    /// The stage.
    pub id: StageId,
    /// Its name in `latency.json` and `/swarm/latency`.
    pub name: &'static str,
    /// What it measures, in words.
    pub what: &'static str,
    /// The modes it applies to.
    pub applies: Applies,
    /// Realtime: corrected for coordinated omission against the control period (a sample of
    /// v > period also stands for the ticks it held up). The per-state stages count every
    /// state, skipped ones included, and the period is itself the interval: they are not.
    pub corrected: bool,
    /// Printed in the show's summary and drawn over time.
    pub main: bool,
}

const fn stage(
    id: StageId,
    name: &'static str,
    what: &'static str,
    applies: Applies,
    corrected: bool,
    main: bool,
) -> StageDef {
    StageDef {
        id,
        name,
        what,
        applies,
        corrected,
        main,
    }
}

/// Number of stages.
pub const STAGE_COUNT: usize = 19;

/// Every stage, indexed by [`StageId`].
pub const STAGES: [StageDef; STAGE_COUNT] = {
    use Applies::*;
    use StageId::*;
    [
        stage(
            StateToGenerator,
            "ipc.state_to_generator",
            "state published → generator received it",
            Both,
            false,
            true,
        ),
        stage(
            GeneratorStateWait,
            "generator.state_wait",
            "state published → generator took it or a newer one (every state that asked a field)",
            Both,
            false,
            false,
        ),
        stage(
            GeneratorField,
            "generator.field",
            "generator: state received → field computed (an episode's first includes its setup)",
            Both,
            false,
            true,
        ),
        stage(
            GeneratorPublish,
            "generator.publish",
            "generator: field computed → published",
            Both,
            false,
            false,
        ),
        stage(
            FieldToNavigator,
            "ipc.field_to_navigator",
            "field published → navigator received it",
            Lockstep,
            false,
            true,
        ),
        stage(
            FieldWait,
            "navigator.field_wait",
            "field published → taken into a control tick (waits for the tick)",
            Realtime,
            false,
            false,
        ),
        stage(
            NavigatorIntake,
            "navigator.intake",
            "navigator: field taken → intake done (non-finite guard; realtime: acceleration limit)",
            Both,
            true,
            false,
        ),
        stage(
            NavigatorOrca,
            "navigator.orca",
            "navigator: ORCA-3D",
            Both,
            true,
            true,
        ),
        stage(
            NavigatorIntegrate,
            "navigator.integrate",
            "navigator: integration",
            Both,
            true,
            false,
        ),
        stage(
            NavigatorPublish,
            "navigator.publish",
            "navigator: integrated → state published",
            Both,
            true,
            false,
        ),
        stage(
            NavigatorStep,
            "navigator.step",
            "navigator: a tick's work, field taken → state published",
            Both,
            true,
            true,
        ),
        stage(
            StateToMonitor,
            "ipc.state_to_monitor",
            "state published → monitor received it",
            Both,
            true,
            false,
        ),
        stage(
            MonitorQueue,
            "monitor.queue",
            "monitor: received → its worker took the frame",
            Both,
            true,
            false,
        ),
        stage(
            MonitorMeasure,
            "monitor.measure",
            "monitor: metrics of the frame",
            Both,
            true,
            false,
        ),
        stage(
            MonitorWrite,
            "monitor.write",
            "monitor: recording the frame (clouds, metrics, field, flush)",
            Both,
            true,
            true,
        ),
        stage(
            SenseToAct,
            "sense_to_act",
            "state published → a field computed from it or a newer state taken by the navigator",
            Both,
            false,
            true,
        ),
        stage(
            FieldAge,
            "navigator.field_age",
            "realtime: the applied field's state published → the control tick",
            Realtime,
            true,
            true,
        ),
        stage(
            Period,
            "navigator.period",
            "time between consecutive ticks (realtime: wake to wake)",
            Both,
            false,
            false,
        ),
        stage(
            WakeLate,
            "navigator.wake_late",
            "realtime: the tick's deadline → the loop woke",
            Realtime,
            true,
            false,
        ),
    ]
};

impl StageDef {
    /// Whether the stage applies to `mode`.
    pub fn applies_to(&self, mode: Mode) -> bool {
        match self.applies {
            Applies::Both => true,
            Applies::Lockstep => !mode.realtime(),
            Applies::Realtime => mode.realtime(),
        }
    }
}

/// A frame whose stamps are missing or out of order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Episode.
    pub episode: u64,
    /// Tick.
    pub tick: u32,
    /// The state's sequence number.
    pub seq: u64,
    /// What is wrong.
    pub what: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "episode {} tick {} (state {}): {}",
            self.episode, self.tick, self.seq, self.what
        )
    }
}

/// The stage `id` from stamp `from` to stamp `to` (named for the message): a sample when both
/// are present and in order, else what is wrong.
fn span_of(
    out: &mut Vec<(StageId, u64)>,
    wrong: &mut Vec<String>,
    id: StageId,
    (from_name, from): (&str, u64),
    (to_name, to): (&str, u64),
) {
    let name = STAGES[id as usize].name;
    if from == 0 || to == 0 {
        let absent = if from == 0 { from_name } else { to_name };
        wrong.push(format!("{name} lacks {absent}"));
    } else if to < from {
        let by = (from - to) as f64 / 1e3;
        wrong.push(format!(
            "{name}: {to_name} is {by:.1} µs before {from_name}"
        ));
    } else {
        out.push((id, to - from));
    }
}

/// Problems kept word for word (the rest are counted).
pub const PROBLEMS_KEPT: usize = 50;

/// States that asked for a field and have not been answered, at most (older ones are
/// forgotten: an outage longer than this many states counts only its last ones).
const PENDING_STATES: usize = 4096;

/// The previous frame, for the period.
#[derive(Debug, Clone, Copy)]
struct Previous {
    seq: u64,
    episode: u64,
    interlude: bool,
    state_published: u64,
    tick_woke: u64,
    tick_deadline: u64,
}

/// Turns frames, in recording order, into stage samples.
#[derive(Debug)]
pub struct Collector {
    mode: Mode,
    /// States that asked for a field, not yet answered: (episode, seq, published).
    pending: VecDeque<(u64, u64, u64)>,
    /// The newest state whose field the navigator took.
    last_applied: Option<u64>,
    previous: Option<Previous>,
    /// Frames seen.
    pub frames: u64,
    /// Frames with missing or out-of-order stamps (left out of every stage).
    pub broken_frames: u64,
    /// The first [`PROBLEMS_KEPT`] of them.
    pub problems: Vec<Problem>,
    /// Realtime: deadlines missed (ticks skipped between consecutive frames).
    pub missed_deadlines: u64,
    /// Realtime: ticks flown without a fresh field.
    pub hover_ticks: u64,
    samples: Vec<(StageId, u64)>,
}

impl Collector {
    /// A collector for a show of `mode`.
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            pending: VecDeque::new(),
            last_applied: None,
            previous: None,
            frames: 0,
            broken_frames: 0,
            problems: Vec::new(),
            missed_deadlines: 0,
            hover_ticks: 0,
            samples: Vec::new(),
        }
    }

    /// The show's mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Takes one frame and hands each of its samples (ns) to `emit`. A frame whose stamps are
    /// missing or out of order gives no sample at all, and is kept as a [`Problem`].
    pub fn frame(&mut self, f: &FrameTiming, mut emit: impl FnMut(StageId, u64)) {
        self.frames += 1;
        self.samples.clear();
        let mut wrong: Vec<String> = Vec::new();
        self.spans(f, &mut wrong);
        self.loop_stages(f, &mut wrong);
        if !wrong.is_empty() {
            // Its field still answered its state: the states up to it are not skipped.
            if let Some(src) = f.source_seq {
                self.pending.retain(|&(_, seq, _)| seq > src);
                self.last_applied = self.last_applied.max(Some(src));
            }
            self.broken_frames += 1;
            if self.problems.len() < PROBLEMS_KEPT {
                self.problems.push(Problem {
                    episode: f.episode,
                    tick: f.tick,
                    seq: f.seq,
                    what: wrong.join("; "),
                });
            }
            return;
        }
        self.field_samples(f);
        for &(id, ns) in &self.samples {
            emit(id, ns);
        }
    }

    /// The stages between two stamps of the frame itself.
    fn spans(&mut self, f: &FrameTiming, wrong: &mut Vec<String>) {
        let s = &f.stamps;
        let realtime = self.mode.realtime();
        let out = &mut self.samples;
        let mut span = |id: StageId, from: (&str, u64), to: (&str, u64)| {
            span_of(out, wrong, id, from, to);
        };
        if f.source_seq.is_some() {
            span(
                StageId::StateToGenerator,
                ("source_published", s.source_published),
                ("state_received", s.state_received),
            );
            span(
                StageId::GeneratorField,
                ("state_received", s.state_received),
                ("field_computed", s.field_computed),
            );
            span(
                StageId::GeneratorPublish,
                ("field_computed", s.field_computed),
                ("field_published", s.field_published),
            );
            let wait = if realtime {
                StageId::FieldWait
            } else {
                StageId::FieldToNavigator
            };
            span(
                wait,
                ("field_published", s.field_published),
                ("field_received", s.field_received),
            );
            if realtime {
                span(
                    StageId::FieldAge,
                    ("source_published", s.source_published),
                    ("field_received", s.field_received),
                );
            }
        }
        if s.integrated != 0 {
            span(
                StageId::NavigatorIntake,
                ("field_received", s.field_received),
                ("intake_done", s.intake_done),
            );
            span(
                StageId::NavigatorOrca,
                ("intake_done", s.intake_done),
                ("avoidance_done", s.avoidance_done),
            );
            span(
                StageId::NavigatorIntegrate,
                ("avoidance_done", s.avoidance_done),
                ("integrated", s.integrated),
            );
            span(
                StageId::NavigatorPublish,
                ("integrated", s.integrated),
                ("state_published", s.state_published),
            );
            span(
                StageId::NavigatorStep,
                ("field_received", s.field_received),
                ("state_published", s.state_published),
            );
            if realtime {
                span(
                    StageId::WakeLate,
                    ("tick_deadline", s.tick_deadline),
                    ("tick_woke", s.tick_woke),
                );
            }
        }
        span(
            StageId::StateToMonitor,
            ("state_published", s.state_published),
            ("monitor_received", s.monitor_received),
        );
        span(
            StageId::MonitorQueue,
            ("monitor_received", s.monitor_received),
            ("monitor_dequeued", s.monitor_dequeued),
        );
        span(
            StageId::MonitorMeasure,
            ("monitor_dequeued", s.monitor_dequeued),
            ("monitor_measured", s.monitor_measured),
        );
        if realtime && s.integrated != 0 && s.tick_woke != 0 && s.field_received < s.tick_woke {
            wrong.push("the tick's intake is before its wake-up".into());
        }
        if s.previous_write_ns != 0 {
            self.samples
                .push((StageId::MonitorWrite, s.previous_write_ns));
        }
    }

    /// The period, missed deadlines and hovers, from this frame and the one before.
    fn loop_stages(&mut self, f: &FrameTiming, wrong: &mut Vec<String>) {
        let s = &f.stamps;
        let interlude = f.kind.transition || f.kind.hold;
        let here = Previous {
            seq: f.seq,
            episode: f.episode,
            interlude,
            state_published: s.state_published,
            tick_woke: s.tick_woke,
            tick_deadline: s.tick_deadline,
        };
        let prev = self.previous.replace(here);
        self.hover_ticks += u64::from(f.kind.hover);
        let Some(p) = prev.filter(|p| p.seq + 1 == f.seq) else {
            return; // a lost frame or a new recording: no period across it
        };
        match self.mode {
            Mode::Realtime { period_ns } => {
                if p.tick_woke == 0 || s.tick_woke == 0 {
                    return;
                }
                if s.tick_woke < p.tick_woke || s.tick_deadline < p.tick_deadline {
                    wrong.push("its tick is before the previous frame's".into());
                    return;
                }
                self.samples
                    .push((StageId::Period, s.tick_woke - p.tick_woke));
                let ticks = (s.tick_deadline - p.tick_deadline + period_ns / 2) / period_ns.max(1);
                self.missed_deadlines += ticks.saturating_sub(1);
            }
            Mode::Lockstep => {
                if p.episode != f.episode || p.interlude || interlude {
                    return;
                }
                if s.state_published < p.state_published {
                    wrong.push("published before the previous state".into());
                    return;
                }
                self.samples
                    .push((StageId::Period, s.state_published - p.state_published));
            }
        }
    }

    /// The per-state stages: the field's first application answers its state and every
    /// state of the episode skipped before it.
    fn field_samples(&mut self, f: &FrameTiming) {
        let s = &f.stamps;
        if let Some(src) = f.source_seq {
            let first = self.last_applied.is_none_or(|l| src > l);
            // A field taken a second time (realtime reuses a fresh field) answers nothing new;
            // its per-field stages were counted when it was first taken.
            if !first {
                self.samples.retain(|(id, _)| {
                    !matches!(
                        id,
                        StageId::StateToGenerator
                            | StageId::GeneratorField
                            | StageId::GeneratorPublish
                            | StageId::FieldToNavigator
                            | StageId::FieldWait
                    )
                });
            } else {
                self.pending.retain(|&(e, _, _)| e == f.episode);
                while let Some(&(_, seq, published)) = self.pending.front() {
                    if seq > src {
                        break;
                    }
                    self.pending.pop_front();
                    if seq == src {
                        continue; // its own figures follow, from the frame's stamps
                    }
                    if self.last_applied.is_some() {
                        self.samples.push((
                            StageId::SenseToAct,
                            s.field_received.saturating_sub(published),
                        ));
                        self.samples.push((
                            StageId::GeneratorStateWait,
                            s.state_received.saturating_sub(published),
                        ));
                    }
                }
                self.samples
                    .push((StageId::SenseToAct, s.field_received - s.source_published));
                self.samples.push((
                    StageId::GeneratorStateWait,
                    s.state_received - s.source_published,
                ));
                self.last_applied = Some(src);
            }
        }
        if f.kind.asks_field() && s.state_published != 0 {
            if self.pending.len() == PENDING_STATES {
                self.pending.pop_front();
            }
            self.pending
                .push_back((f.episode, f.seq, s.state_published));
        }
    }
}

#[cfg(test)]
#[path = "stages_tests.rs"]
mod tests;
