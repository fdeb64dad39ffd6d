//! `generator tables` end to end: every method of Table 1 through the real processes, one joined
//! MCAP per method (read back by the independent Python reader), the report and the tables,
//! and an interrupted evaluation that resumes from its finished parts.

use std::time::Duration;

use genswarms_tests::{Proc, TestRun, python_check, run, wait_until};

fn eval_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "tables",
        "--drones",
        "256",
        "--part-size",
        "1",
        "--no-figures",
        "--json",
        "--out",
        out,
    ];
    v.extend(extra);
    v
}

#[test]
fn table1_runs_every_method_through_the_pipeline_into_one_mcap_each() {
    let t = TestRun::new("eval-table1");
    let out = t.path("eval");
    let out_s = out.to_str().unwrap().to_string();
    let mut cmd = t.command("generator", &eval_args(&out_s, &["--samples", "2"]), false);
    cmd.arg("--ipc-root").arg(t.ipc_root());
    let done = run(&t, "eval", cmd, Duration::from_secs(600));
    done.assert_code(0);
    let summary: serde_json::Value = serde_json::from_str(&done.stdout).expect("--json summary");
    let names: Vec<&str> = summary["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["plan"]["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["diffusion", "cfm", "cfm-orca", "gen-swarms"]);
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report-table1/report.json")).unwrap(),
    )
    .unwrap();
    let row = |name: &str| {
        report
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == name)
            .unwrap_or_else(|| panic!("no {name} row"))
            .clone()
    };
    for name in &names {
        let r = row(name);
        assert_eq!(r["episodes"], 2, "{name}");
        assert!(
            r["cov"].as_f64().is_some() && r["mmd"].as_f64().unwrap() > 0.0,
            "{name}"
        );
        // Two parts joined into one file the independent reader accepts.
        let (check, ok) = python_check(&out.join(format!("{name}.mcap")), false);
        assert!(ok, "{name}: {check:#}");
        assert_eq!(check["messages"]["/swarm/points"], 2 * 101, "{name}");
        assert!(
            !out.join(format!("runs/{name}/part-0000/show.mcap"))
                .exists()
        );
    }
    assert_eq!(row("diffusion")["method"], "Diffusion");
    assert_eq!(row("cfm")["method"], "CFM");
    assert_eq!(row("cfm-orca")["method"], "CFM+ORCA");
    assert_eq!(row("gen-swarms")["method"], "Gen-Swarms");
    // ORCA in the loop: no final collision; DDPM's noise makes Diffusion the roughest.
    assert_eq!(row("gen-swarms")["fin"]["mean"], 0.0);
    let acc = |n: &str| row(n)["acc"]["mean"].as_f64().unwrap();
    assert!(acc("diffusion") > 10.0 * acc("gen-swarms"));
    // Every method starts sample e from the same X_T: the first frames agree.
    let init = |n: &str| row(n)["init"]["mean"].as_f64().unwrap();
    assert_eq!(init("cfm"), init("gen-swarms"));
    assert_eq!(init("cfm"), init("cfm-orca"));
    let table = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(table.contains("| **Gen-Swarms** (ours) |"), "{table}");
    assert!(table.contains("| CFM+ORCA (paper) |"), "{table}");
    assert!(table.contains("The paper's claims"), "{table}");

    // A second invocation finds every run recorded and flies nothing again.
    let before = std::fs::metadata(out.join("cfm.mcap"))
        .unwrap()
        .modified()
        .unwrap();
    let mut cmd = t.command("generator", &eval_args(&out_s, &["--samples", "2"]), false);
    cmd.arg("--ipc-root").arg(t.ipc_root());
    run(&t, "eval-again", cmd, Duration::from_secs(300)).assert_code(0);
    let after = std::fs::metadata(out.join("cfm.mcap"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "the recorded run was reused");
    let _ = std::fs::remove_dir_all(&t.dir);
}

#[test]
fn an_interrupted_evaluation_resumes_from_its_finished_parts() {
    let t = TestRun::new("eval-resume");
    let out = t.path("eval");
    let out_s = out.to_str().unwrap().to_string();
    let args = eval_args(&out_s, &["--samples", "4", "--methods", "gen-swarms"]);
    let mut cmd = t.command("generator", &args, false);
    cmd.arg("--ipc-root").arg(t.ipc_root());
    let first_part = out.join("runs/gen-swarms/part-0000/part.json");
    let proc = Proc::spawn(&t, "eval-interrupted", cmd);
    wait_until("the first part finishes", Duration::from_secs(120), || {
        first_part.is_file()
    });
    proc.signal(libc::SIGINT);
    let stopped = proc.wait(Duration::from_secs(60));
    assert_ne!(
        stopped.code(),
        Some(0),
        "an interrupted evaluation does not claim success"
    );
    assert!(!out.join("gen-swarms.mcap").exists());
    let kept = std::fs::read_to_string(&first_part).unwrap();

    let mut cmd = t.command("generator", &args, false);
    cmd.arg("--ipc-root").arg(t.ipc_root());
    let done = run(&t, "eval-resumed", cmd, Duration::from_secs(300));
    done.assert_code(0);
    assert_eq!(
        std::fs::read_to_string(&first_part).unwrap(),
        kept,
        "the finished part was not flown again"
    );
    let summary: serde_json::Value = serde_json::from_str(&done.stdout).unwrap();
    assert_eq!(summary["runs"][0]["episodes"], 4);
    let (check, ok) = python_check(&out.join("gen-swarms.mcap"), false);
    assert!(ok, "{check:#}");
    assert_eq!(check["messages"]["/swarm/points"], 4 * 101);
    let _ = std::fs::remove_dir_all(&t.dir);
}
