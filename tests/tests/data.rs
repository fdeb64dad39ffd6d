//! The data commands as a user runs them: `generator dataset` and `generator import`.

use std::process::Command;
use std::time::Duration;

use genswarms_tests::{TestRun, python, run};

const LONG: Duration = Duration::from_secs(120);

fn numpy_shape(path: &std::path::Path) -> String {
    let out = Command::new(python())
        .arg("-c")
        .arg("import sys, numpy; a = numpy.load(sys.argv[1]); print(a.dtype, a.shape, bool(numpy.isfinite(a).all()))")
        .arg(path)
        .output()
        .expect("running numpy");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

#[test]
fn dataset_writes_a_numpy_readable_split_and_a_gallery() {
    let t = TestRun::new("dataset");
    let npy = t.path("chairs.npy");
    let png = t.path("chairs.png");
    // Five validation chairs into `out`.
    let chairs = |out: &std::path::Path| {
        let mut cmd = t.command(
            "generator",
            &[
                "dataset",
                "--category",
                "chair",
                "--split",
                "val",
                "--count",
                "5",
                "--out",
            ],
            false,
        );
        cmd.arg(out);
        cmd
    };
    let mut cmd = chairs(&npy);
    cmd.arg("--png").arg(&png);
    run(&t, "dataset", cmd, LONG).assert_code(0);
    assert_eq!(numpy_shape(&npy), "float32 (5, 2048, 3) True");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000);
    // The same command gives the same file.
    let again = t.path("again.npy");
    run(&t, "dataset-again", chairs(&again), LONG).assert_code(0);
    assert_eq!(std::fs::read(&npy).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn dataset_refuses_counts_past_the_split_and_an_unbounded_train_split() {
    let t = TestRun::new("dataset-bad");
    let mut cmd = t.command(
        "generator",
        &[
            "dataset",
            "--category",
            "car",
            "--split",
            "test",
            "--count",
            "700",
            "--out",
        ],
        false,
    );
    cmd.arg(t.path("x.npy"));
    let done = run(&t, "past-end", cmd, LONG);
    done.assert_code(2);
    assert!(done.stderr.contains("--count"), "{}", done.stderr);
    let mut cmd = t.command(
        "generator",
        &["dataset", "--category", "car", "--split", "train", "--out"],
        false,
    );
    cmd.arg(t.path("y.npy"));
    run(&t, "train", cmd, LONG).assert_code(2);
}

#[test]
fn import_samples_a_mesh_and_rejects_a_broken_one() {
    let t = TestRun::new("import");
    let obj = t.write(
        "tet.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    );
    let out = t.path("tet.npy");
    let mut cmd = t.command("generator", &["import", "--mesh"], false);
    cmd.arg(&obj).arg("--out").arg(&out);
    run(&t, "import", cmd, LONG).assert_code(0);
    assert_eq!(numpy_shape(&out), "float32 (1, 2048, 3) True");
    let broken = t.write("broken.obj", "v 0 0 0\nf 1 2 3\n");
    let mut cmd = t.command("generator", &["import", "--mesh"], false);
    cmd.arg(&broken).arg("--out").arg(t.path("b.npy"));
    let done = run(&t, "broken", cmd, LONG);
    done.assert_code(2);
    assert!(done.stderr.contains("broken.obj"), "{}", done.stderr);
}
