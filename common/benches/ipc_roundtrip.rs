//! Round-trip latency of a full state frame between two processes over iceoryx2.
//!
//! The parent publishes a state frame (6·n f32: positions and velocities) on the `state` topic
//! and waits on a WaitSet; a child process (this binary, re-executed) receives it, copies it
//! into its own reply frame on the `field` topic, notifies, and the parent receives that. One
//! round trip is therefore two loans, two copies into shared memory, two sends and two
//! event wake-ups: exactly what one lockstep tick costs in IPC. A baseline in the same process,
//! `memcpy` of the same bytes twice, shows how much of the time is the copy itself.
//!
//! A second measure is iceoryx2's own floor: an 8-byte sample ping-ponged between two
//! processes that busy-spin on `receive` (no events, no sleep), as iceoryx2's published
//! latency figures are taken. Set `IPC_BENCH_JSON=FILE` to also write the figures as JSON
//! (`scripts/latency-baseline.sh` does).
//!
//! Run: `cargo bench -p genswarms-common --bench ipc_roundtrip`

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use genswarms_common::config::IpcConfig;
use genswarms_common::ipc::IpcSettings;
use genswarms_common::msg::FrameHeader;
use genswarms_common::topic::{FrameTopic, LOCKSTEP_BUFFER, Topics};
use iceoryx2::prelude::*;

const SIZES: [usize; 4] = [1, 2048, 10_000, 100_000];

/// Round trips of the busy-spin floor.
const SPIN_ROUNDS: usize = 200_000;

type Ping = iceoryx2::port::publisher::Publisher<ipc::Service, u64, ()>;
type Pong = iceoryx2::port::subscriber::Subscriber<ipc::Service, u64, ()>;

/// A pub-sub pair of 8-byte samples: publish on `out`, receive on `back`.
fn spin_ports(run_id: &str, out: &str, back: &str) -> (Node<ipc::Service>, Ping, Pong) {
    let ipc = IpcSettings::new(run_id, None).expect("run id");
    let node = ipc.create_node("bench-spin").expect("node");
    let open = |leaf: &str| {
        node.service_builder(
            &ServiceName::new(&format!("genswarms/{run_id}/{leaf}")).expect("service name"),
        )
        .publish_subscribe::<u64>()
        .open_or_create()
        .expect("spin service")
    };
    let publisher = open(out).publisher_builder().create().expect("publisher");
    let subscriber = open(back)
        .subscriber_builder()
        .create()
        .expect("subscriber");
    (node, publisher, subscriber)
}

/// The busy-spin echo: every ping back as a pong, as fast as the CPU spins.
fn spin_echo(run_id: &str) {
    let (_node, pong, ping) = spin_ports(run_id, "pong", "ping");
    println!("ready");
    let mut done = 0;
    while done < SPIN_ROUNDS + 1000 {
        if let Some(s) = ping.receive().expect("receive") {
            pong.send_copy(*s.payload()).expect("send");
            done += 1;
        }
    }
}

/// The busy-spin round trip (µs): median, p99, max.
fn spin_floor(exe: &std::path::Path) -> (f64, f64, f64) {
    let run_id = format!("spin{}", std::process::id());
    let (_node, ping, pong) = spin_ports(&run_id, "ping", "pong");
    let mut child = Command::new(exe)
        .args(["--spin-echo", &run_id])
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn spin echo");
    {
        use std::io::BufRead;
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.as_mut().expect("stdout"))
            .read_line(&mut line)
            .expect("echo ready");
    }
    std::thread::sleep(Duration::from_millis(200));
    let mut samples = Vec::with_capacity(SPIN_ROUNDS);
    for round in 0..SPIN_ROUNDS + 1000 {
        let t0 = Instant::now();
        ping.send_copy(round as u64).expect("send");
        loop {
            if pong.receive().expect("receive").is_some() {
                break;
            }
            std::hint::spin_loop();
        }
        if round >= 1000 {
            samples.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    let _ = child.wait();
    samples.sort_by(f64::total_cmp);
    (
        percentile(&samples, 0.5),
        percentile(&samples, 0.99),
        *samples.last().unwrap_or(&0.0),
    )
}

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
    if let Some(pos) = args.iter().position(|a| a == "--spin-echo") {
        spin_echo(&args[pos + 1]);
        return;
    }
    if let Some(pos) = args.iter().position(|a| a == "--echo") {
        let run_id = &args[pos + 1];
        let n: usize = args[pos + 2].parse().expect("n");
        echo(run_id, n);
        return;
    }
    let exe = std::env::current_exe().expect("bench binary");
    println!("ipc_roundtrip: state frame (6·n f32) parent → child → parent over iceoryx2");
    println!(
        "{:>8} {:>10} {:>10} {:>10} {:>10} {:>12} {:>8}",
        "drones", "median µs", "p99 µs", "max µs", "MB/frame", "memcpy×2 µs", "ratio"
    );
    let mut json = Vec::new();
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
        let (p99, max) = (percentile(&samples, 0.99), *samples.last().unwrap_or(&0.0));
        println!(
            "{n:>8} {median:>10.1} {p99:>10.1} {max:>10.1} {:>10.2} {memcpy:>12.1} {:>8.1}",
            (6 * n * 4) as f64 / 1e6,
            median / memcpy.max(1e-3),
        );
        json.push(format!(
            "{{\"drones\": {n}, \"p50_us\": {median:.3}, \"p99_us\": {p99:.3}, \"max_us\": {max:.3}, \"memcpy_us\": {memcpy:.3}}}"
        ));
    }
    let (s50, s99, smax) = spin_floor(&exe);
    println!(
        "busy-spin floor (8-byte sample, no events): round trip median {s50:.2} µs, p99 {s99:.2} µs, \
         max {smax:.1} µs; one way ≈ {:.2} µs",
        s50 / 2.0
    );
    println!("command: cargo bench -p genswarms-common --bench ipc_roundtrip");
    if let Some(path) = std::env::var_os("IPC_BENCH_JSON") {
        let text = format!(
            "{{\"event_round_trip\": [{}], \"spin_round_trip\": {{\"p50_us\": {s50:.3}, \"p99_us\": {s99:.3}, \"max_us\": {smax:.3}}}}}\n",
            json.join(", ")
        );
        std::fs::write(path, text).expect("write IPC_BENCH_JSON");
    }
}
