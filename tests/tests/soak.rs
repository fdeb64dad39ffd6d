//! CI's 60-second soak: `scripts/soak.sh` itself, on the test build, flying a realtime show
//! in transition mode with the bundled model's categories in turn (docs/architecture.md,
//! "Soak"; the script's hour-long run is not for CI).

use std::process::Command;
use std::time::Duration;

use genswarms_tests::{Proc, REALTIME_ONE_AT_A_TIME, TestRun, bin, workspace};

#[test]
fn a_60_second_realtime_soak_keeps_its_memory_drops_no_frame_and_reads_back() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("soak");
    let out = t.path("soak");
    let bins = bin("generator").parent().expect("a folder").to_path_buf();
    let mut cmd = Command::new("bash");
    cmd.arg(workspace().join("scripts/soak.sh"))
        .args([
            "--seconds",
            "60",
            "--drones",
            "256",
            "--lockstep-seconds",
            "0",
        ])
        .args(["--sample-s", "5", "--max-missed", "30", "--bin"])
        .arg(&bins)
        .arg("--out")
        .arg(&out);
    let done = Proc::spawn(&t, "soak", cmd).wait(Duration::from_secs(300));
    done.assert_code(0);
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soak.json")).expect("soak.json"))
            .expect("JSON");
    let rt = &result["realtime"];
    assert!(rt["seconds"].as_u64().unwrap() >= 59, "{rt:#}");
    assert_eq!(rt["dropped_frames"], 0, "{rt:#}");
    assert_eq!(rt["reader_ok"], true, "{rt:#}");
    assert!(rt["control_ticks"].as_u64().unwrap() >= 2900, "{rt:#}");
    for process in ["generator", "navigator", "monitor"] {
        let p = &rt["processes"][process];
        assert!(p["samples"].as_u64().unwrap() >= 10, "{process}: {rt:#}");
        // A gross leak only: a minute is mostly warm-up (the hour-long slope is the script's).
        let grew = p["rss_last_mib"].as_f64().unwrap() - p["rss_first_mib"].as_f64().unwrap();
        assert!(grew < 16.0, "{process} grew {grew} MiB in a minute: {rt:#}");
    }
}
