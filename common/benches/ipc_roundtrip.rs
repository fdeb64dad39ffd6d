//! Round-trip latency of a full state frame between two processes over iceoryx2.
//!
//! The parent publishes a state frame (6·n f32: positions and velocities) on the `state` topic
//! and waits on a WaitSet; a child process (this binary, re-executed) receives it, copies it
//! into its own reply frame on the `field` topic, notifies, and the parent receives that. One
//! round trip is therefore two loans, two copies into shared memory, two sends and two
//! event wake-ups: exactly what one lockstep tick costs in IPC. A baseline in the same process,
//! `memcpy` of the same bytes twice, shows how much of the time is the copy itself.
//!
//! Run: `cargo bench -p genswarms-common --bench ipc_roundtrip`

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use genswarms_common::config::IpcConfig;
use genswarms_common::ipc::IpcSettings;
use genswarms_common::msg::FrameHeader;
use genswarms_common::topic::{FrameTopic, LOCKSTEP_BUFFER, Topics};
use iceoryx2::prelude::*;

const SIZES: [usize; 3] = [2048, 10_000, 100_000];

fn rounds(n: usize) -> usize {
    if n >= 100_000 { 300 } else { 2000 }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn echo(run_id: &str, n: usize) {
    let ipc = IpcSettings::new(run_id, None).expect("run id");
    let node = ipc.create_node("bench-echo").expect("node");
    let topics = Topics::new(&ipc);
    let qos = IpcConfig::default();
    let states = topics
        .open_frames(&node, FrameTopic::State, &qos)
        .expect("state")
        .subscriber(LOCKSTEP_BUFFER)
        .expect("subscriber");
    let mut replies = topics
        .open_frames(&node, FrameTopic::Field, &qos)
        .expect("field")
        .publisher(2 * n)
        .expect("publisher");
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .expect("waitset");
    // Polled too, so a lost iceoryx2 wake-up cannot hang the echo (ipc::POLL_QUIET_LISTENER).
    let _g =
        genswarms_common::ipc::attach_polled(&waitset, states.listener(), "state").expect("attach");
    println!("ready");
    let mut reply = vec![0.0f32; 6 * n];
    let total = rounds(n) + 50;
    let mut done = 0;
    while done < total {
        waitset
            .wait_and_process_once(|_| CallbackProgression::Continue)
            .expect("wait");
        states.clear_wakeups();
        while let Some(s) = states.receive().expect("receive") {
            reply.copy_from_slice(s.payload());
            let h = *s.user_header();
            drop(s);
            // The reply travels on the field topic (3 planes per drone): 2n "drones" hold 6n values.
            replies.publish(h, &reply).expect("publish");
            done += 1;
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(pos) = args.iter().position(|a| a == "--echo") {
        let run_id = &args[pos + 1];
        let n: usize = args[pos + 2].parse().expect("n");
        echo(run_id, n);
        return;
    }
    let exe = std::env::current_exe().expect("bench binary");
    println!("ipc_roundtrip: state frame (6·n f32) parent → child → parent over iceoryx2");
    println!(
        "{:>8} {:>10} {:>10} {:>10} {:>12} {:>8}",
        "drones", "median µs", "p99 µs", "MB/frame", "memcpy×2 µs", "ratio"
    );
    for n in SIZES {
        let run_id = format!("bench{}-{n}", std::process::id());
        let ipc = IpcSettings::new(&run_id, None).expect("run id");
        let node = ipc.create_node("bench").expect("node");
        let topics = Topics::new(&ipc);
        let qos = IpcConfig::default();
        let mut states = topics
            .open_frames(&node, FrameTopic::State, &qos)
            .expect("state")
            .publisher(n)
            .expect("publisher");
        let replies = topics
            .open_frames(&node, FrameTopic::Field, &qos)
            .expect("field")
            .subscriber(LOCKSTEP_BUFFER)
            .expect("subscriber");
        let mut child = Command::new(&exe)
            .args(["--echo", &run_id, &n.to_string()])
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn echo process");
        {
            use std::io::BufRead;
            let mut line = String::new();
            std::io::BufReader::new(child.stdout.as_mut().expect("stdout"))
                .read_line(&mut line)
                .expect("echo ready");
        }
        // Wait until the echo's subscriber is connected (its first sample would be lost).
        std::thread::sleep(Duration::from_millis(200));
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .expect("waitset");
        let _g = waitset
            .attach_notification(replies.listener())
            .expect("attach");
        let frame = vec![1.0f32; 6 * n];
        let mut samples = Vec::new();
        for round in 0..rounds(n) + 50 {
            let t0 = Instant::now();
            states
                .publish(
                    FrameHeader {
                        tick: round as u32,
                        ..FrameHeader::default()
                    },
                    &frame,
                )
                .expect("publish");
            let mut got = false;
            while !got {
                waitset
                    .wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        Duration::from_secs(5),
                    )
                    .expect("wait");
                replies.clear_wakeups();
                while let Some(s) = replies.receive().expect("receive") {
                    std::hint::black_box(s.payload()[0]);
                    got = true;
                }
            }
            if round >= 50 {
                samples.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        let _ = child.wait();
        samples.sort_by(f64::total_cmp);
        // Baseline: the two copies a round trip makes, in this process.
        let mut a = vec![1.0f32; 6 * n];
        let b = vec![2.0f32; 6 * n];
        let mut copies = Vec::new();
        for _ in 0..200 {
            let t0 = Instant::now();
            a.copy_from_slice(&b);
            std::hint::black_box(&a);
            a.copy_from_slice(&b);
            std::hint::black_box(&a);
            copies.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        copies.sort_by(f64::total_cmp);
        let median = percentile(&samples, 0.5);
        let memcpy = percentile(&copies, 0.5);
        println!(
            "{n:>8} {median:>10.1} {:>10.1} {:>10.2} {memcpy:>12.1} {:>8.1}",
            percentile(&samples, 0.99),
            (6 * n * 4) as f64 / 1e6,
            median / memcpy.max(1e-3),
        );
    }
    println!("command: cargo bench -p genswarms-common --bench ipc_roundtrip");
}
