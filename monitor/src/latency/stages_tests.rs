use super::*;
use crate::latency::hist::StageSet;
use crate::latency::stamps::{FrameKind, Stamps};

/// A lockstep frame `seq` (tick = seq) whose step applied the field of state `seq − 1`, with
/// every stage `d` ns after the one before, starting at `t`.
fn lockstep_frame(seq: u64, t: u64, d: u64) -> FrameTiming {
    let s = Stamps {
        source_published: t,
        state_received: t + d,
        field_computed: t + 2 * d,
        field_published: t + 3 * d,
        field_received: t + 4 * d,
        intake_done: t + 5 * d,
        avoidance_done: t + 6 * d,
        integrated: t + 7 * d,
        state_published: t + 8 * d,
        monitor_received: t + 9 * d,
        monitor_dequeued: t + 10 * d,
        monitor_measured: t + 11 * d,
        previous_write_ns: d,
        ..Stamps::default()
    };
    FrameTiming {
        episode: 0,
        tick: seq as u32,
        seq,
        source_seq: Some(seq - 1),
        kind: FrameKind::default(),
        stamps: s,
    }
}

fn x_t(seq: u64, published: u64) -> FrameTiming {
    FrameTiming {
        seq,
        stamps: Stamps {
            state_published: published,
            monitor_received: published + 100,
            monitor_dequeued: published + 200,
            monitor_measured: published + 300,
            ..Stamps::default()
        },
        ..FrameTiming::default()
    }
}

fn collect(c: &mut Collector, frames: &[FrameTiming]) -> Vec<(StageId, u64)> {
    let mut out = Vec::new();
    for f in frames {
        c.frame(f, |id, ns| out.push((id, ns)));
    }
    out
}

fn of(samples: &[(StageId, u64)], id: StageId) -> Vec<u64> {
    samples
        .iter()
        .filter(|(s, _)| *s == id)
        .map(|(_, v)| *v)
        .collect()
}

#[test]
fn a_lockstep_tick_gives_every_stage_from_its_stamps() {
    let mut c = Collector::new(Mode::Lockstep);
    let f0 = x_t(0, 1_000);
    let mut f1 = lockstep_frame(1, 1_000, 100);
    f1.stamps.source_published = 1_000;
    let got = collect(&mut c, &[f0, f1]);
    for id in [
        StageId::StateToGenerator,
        StageId::GeneratorField,
        StageId::GeneratorPublish,
        StageId::FieldToNavigator,
        StageId::NavigatorIntake,
        StageId::NavigatorOrca,
        StageId::NavigatorIntegrate,
        StageId::NavigatorPublish,
        StageId::StateToMonitor,
        StageId::MonitorQueue,
        StageId::MonitorMeasure,
        StageId::MonitorWrite,
    ] {
        let v = of(&got, id);
        let name = STAGES[id as usize].name;
        assert!(
            !v.is_empty() && v.iter().all(|&x| x == 100),
            "{name}: {v:?}"
        );
    }
    assert_eq!(of(&got, StageId::NavigatorStep), vec![400]);
    assert_eq!(
        of(&got, StageId::SenseToAct),
        vec![400],
        "state → field taken"
    );
    assert_eq!(of(&got, StageId::GeneratorStateWait), vec![100]);
    assert_eq!(
        of(&got, StageId::Period),
        vec![800],
        "X_T at 1000, state 1 at 1800"
    );
    assert!(of(&got, StageId::FieldAge).is_empty(), "realtime only");
    assert_eq!(c.broken_frames, 0);
}

#[test]
fn a_stamp_out_of_order_or_missing_names_the_frame_and_gives_no_sample() {
    let mut c = Collector::new(Mode::Lockstep);
    let mut late = lockstep_frame(1, 10_000, 100);
    late.stamps.intake_done = late.stamps.field_received - 50; // before its own start
    let mut missing = lockstep_frame(2, 20_000, 100);
    missing.stamps.field_computed = 0;
    let got = collect(&mut c, &[late, missing, lockstep_frame(3, 30_000, 100)]);
    assert_eq!(c.broken_frames, 2);
    assert_eq!(c.problems[0].seq, 1);
    assert!(
        c.problems[0].what.contains("navigator.intake"),
        "{}",
        c.problems[0]
    );
    assert!(c.problems[0].what.contains("before"), "{}", c.problems[0]);
    assert!(
        c.problems[1].what.contains("lacks field_computed"),
        "{}",
        c.problems[1]
    );
    assert_eq!(
        of(&got, StageId::NavigatorOrca),
        vec![100],
        "only the good frame counts"
    );
}

/// A realtime tick `seq` at `t` (deadline t, woke t + 50 µs) applying the field of state
/// `src` (published at `src_pub`, received by the generator at `recv`), or none.
fn realtime_frame(seq: u64, t: u64, field: Option<(u64, u64, u64)>) -> FrameTiming {
    let mut s = Stamps {
        tick_deadline: t,
        tick_woke: t + 50_000,
        field_received: t + 60_000,
        intake_done: t + 70_000,
        avoidance_done: t + 80_000,
        integrated: t + 90_000,
        state_published: t + 100_000,
        monitor_received: t + 110_000,
        monitor_dequeued: t + 120_000,
        monitor_measured: t + 130_000,
        ..Stamps::default()
    };
    if let Some((_, src_pub, recv)) = field {
        s.source_published = src_pub;
        s.state_received = recv;
        s.field_computed = recv + 1_000_000;
        s.field_published = recv + 1_010_000;
    }
    FrameTiming {
        episode: 0,
        tick: seq as u32,
        seq,
        source_seq: field.map(|f| f.0),
        kind: FrameKind {
            hover: field.is_none(),
            ..FrameKind::default()
        },
        stamps: s,
    }
}

#[test]
fn realtime_counts_the_states_a_stalled_generator_skipped_in_sense_to_act() {
    const P: u64 = 20_000_000; // 50 Hz
    let mut c = Collector::new(Mode::Realtime { period_ns: P });
    let publish = |k: u64| k * P + 100_000;
    let mut frames = vec![x_t(0, publish(0))];
    // Ticks 1..=3 apply the field of the state before; the generator then stalls: ticks 4..=8
    // fly with the field of state 3 (stale, then hover), and tick 9 applies the field of
    // state 8, skipping states 4..=7.
    for k in 1..=3 {
        frames.push(realtime_frame(
            k,
            k * P,
            Some((k - 1, publish(k - 1), publish(k - 1) + 5_000)),
        ));
    }
    for k in 4..=8 {
        frames.push(realtime_frame(
            k,
            k * P,
            (k < 6).then(|| (3, publish(3), publish(3) + 5_000)),
        ));
    }
    frames.push(realtime_frame(
        9,
        9 * P,
        Some((8, publish(8), publish(8) + 5_000)),
    ));
    let got = collect(&mut c, &frames);
    assert_eq!(c.broken_frames, 0, "{:?}", c.problems);
    let taken_9 = 9 * P + 60_000;
    let s2a = of(&got, StageId::SenseToAct);
    // One per answered state (0, 1, 2, 3, 8) and one per skipped state (4..=7).
    assert_eq!(s2a.len(), 9);
    for k in 4..=8 {
        assert!(s2a.contains(&(taken_9 - publish(k))), "state {k}: {s2a:?}");
    }
    assert_eq!(s2a.iter().max(), Some(&(taken_9 - publish(4))));
    // The field of state 3 taken again at ticks 5 and 6 counts its age, not a new field.
    let ages = of(&got, StageId::FieldAge);
    assert_eq!(ages.len(), 6, "ticks 1..=5 and 9 applied a field; {ages:?}");
    assert!(ages.contains(&(5 * P + 60_000 - publish(3))));
    assert_eq!(
        of(&got, StageId::GeneratorField).len(),
        5,
        "fields of 0, 1, 2, 3, 8"
    );
    assert_eq!(c.hover_ticks, 3);
    assert_eq!(of(&got, StageId::WakeLate), vec![50_000; 9]);
    assert_eq!(of(&got, StageId::Period), vec![P; 8], "X_T has no tick");
}

#[test]
fn realtime_counts_missed_deadlines_from_the_ticks_between_frames() {
    const P: u64 = 20_000_000;
    let mut c = Collector::new(Mode::Realtime { period_ns: P });
    let a = realtime_frame(1, P, None);
    let b = realtime_frame(2, 4 * P, None); // ticks 2 and 3 skipped
    let got = collect(&mut c, &[a, b]);
    assert_eq!(c.missed_deadlines, 2);
    assert_eq!(of(&got, StageId::Period), vec![3 * P]);
}

#[test]
fn percentiles_are_nearest_rank_exact_below_2048_ns_and_the_max_is_exact() {
    let mut set = StageSet::new(Mode::Lockstep);
    // 1..=1000 ns in a shuffled order, and one large value.
    let mut values: Vec<u64> = (1..=1000).map(|i| (i * 7919) % 1000 + 1).collect();
    values.push(123_456_789);
    for &v in &values {
        set.record(StageId::GeneratorField, v);
    }
    values.sort_unstable();
    let rank = |q: f64| values[((q * values.len() as f64).ceil() as usize).max(1) - 1];
    let h = set.stage(StageId::GeneratorField);
    for q in [0.5, 0.9, 0.99] {
        assert_eq!(h.quantile_ns(q), rank(q), "q = {q}");
    }
    assert_eq!(h.max_ns(), 123_456_789);
    assert_eq!(h.count(), 1001);
}

#[test]
fn realtime_per_tick_stages_are_corrected_for_coordinated_omission() {
    const P: u64 = 20_000_000;
    let mut set = StageSet::new(Mode::Realtime { period_ns: P });
    set.record(StageId::NavigatorStep, 5 * P); // one tick that held up four more
    set.record(StageId::SenseToAct, 5 * P); // per-state: not corrected
    assert_eq!(set.stage(StageId::NavigatorStep).histogram().len(), 5);
    assert_eq!(
        set.stage(StageId::NavigatorStep).count(),
        1,
        "count is what was measured"
    );
    assert_eq!(set.stage(StageId::SenseToAct).histogram().len(), 1);
}
