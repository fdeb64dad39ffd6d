//! Generated malformed inputs on every file surface (docs/architecture.md, "Robustness"): each
//! parser and loader is fed mutated valid files and random bytes, with `proptest` (chosen for
//! its shrinking of the mutation list to the smallest failing one, and its regression files,
//! `tests/tests/fuzz.proptest-regressions`, which keep every failure found as a case run
//! first from then on).
//!
//! The contract for every case: an `Err` naming the file, or a valid result; never a panic, an
//! allocation larger than the input justifies (the allocator below refuses any single request
//! over [`ALLOC_LIMIT`] while a case runs, which aborts the run naming where the input is), or
//! a hang (each case runs in a thread
//! with a time budget of [`BUDGET`]).
//!
//! `FUZZ_CASES` sets the cases per surface (CI: 3000, from a fixed seed); `scripts/fuzz.sh`
//! runs 10⁵ and more from a new seed each time.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, RngAlgorithm, TestRng, TestRunner};

/// The largest single allocation a case may ask for: 256 MiB, far above what any valid input
/// of the seeds' size needs, far below what a header claiming 10⁹ points would.
const ALLOC_LIMIT: usize = 256 << 20;

/// Each case's time budget.
const BUDGET: Duration = Duration::from_secs(5);

thread_local! {
    /// Whether this thread runs a case (its allocations are bounded).
    static BOUNDED: Cell<bool> = const { Cell::new(false) };
}

/// Requests refused for their size, and the largest one.
static REFUSED: AtomicUsize = AtomicUsize::new(0);
static LARGEST_REFUSED: AtomicUsize = AtomicUsize::new(0);

struct Bounded;

/// Says, without allocating, that a case asked for too much; the process then aborts (an
/// allocator may not unwind), and the case's input is the file left in its scratch folder.
fn refuse(size: usize) {
    REFUSED.fetch_add(1, Ordering::Relaxed);
    LARGEST_REFUSED.fetch_max(size, Ordering::Relaxed);
    let msg = b"\nfuzz: a case asked for one allocation over 256 MiB; its input is the file \
        left in target/test-runs/fuzz-*\n";
    // SAFETY: write(2) of a static buffer to stderr.
    unsafe { libc::write(2, msg.as_ptr().cast(), msg.len()) };
}

// SAFETY: forwards to the system allocator; only refuses (returns null) what it does not pass.
unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > ALLOC_LIMIT && BOUNDED.with(Cell::get) {
            refuse(layout.size());
            return std::ptr::null_mut();
        }
        // SAFETY: the caller's layout, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: allocated by `System` above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > ALLOC_LIMIT && BOUNDED.with(Cell::get) {
            refuse(new_size);
            return std::ptr::null_mut();
        }
        // SAFETY: as `alloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Bounded = Bounded;

/// Cases per surface.
fn cases() -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000)
}

/// The generator's seed: `FUZZ_SEED` (any number), else 0, so CI runs the same cases every
/// time and a landing never depends on luck; `scripts/fuzz.sh` draws a new one each run.
fn seed_bytes() -> [u8; 32] {
    let seed: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let mut b = [0u8; 32];
    b[..8].copy_from_slice(&seed.to_le_bytes());
    b
}

/// One edit of a seed file.
#[derive(Debug, Clone)]
enum Edit {
    /// Overwrite the byte at (position mod length).
    Set(usize, u8),
    /// Cut the file at (position mod length).
    Truncate(usize),
    /// Insert bytes at (position mod length).
    Insert(usize, Vec<u8>),
    /// Replace the n-th number in the text with an extreme one.
    Number(usize, &'static str),
    /// Copy a slice of the file over another place.
    Splice(usize, usize, usize),
}

const EXTREMES: &[&str] = &[
    "0",
    "-1",
    "1e30",
    "-1e30",
    "1e-45",
    "nan",
    "inf",
    "-inf",
    "4000000000",
    "18446744073709551615",
    "99999999999999999999999",
    "1000000000",
    "2147483648",
    "-0",
    "3.4e38",
];

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Edit::Set(p, b)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(p, b)| Edit::Insert(p, b)),
        (any::<usize>(), prop::sample::select(EXTREMES)).prop_map(|(n, v)| Edit::Number(n, v)),
        (any::<usize>(), any::<usize>(), 1usize..64).prop_map(|(a, b, n)| Edit::Splice(a, b, n)),
    ]
}

/// Spans of the number-like tokens of `bytes`.
fn numbers(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = i;
            while i < bytes.len()
                && (bytes[i].is_ascii_digit() || matches!(bytes[i], b'.' | b'e' | b'E' | b'-'))
            {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        let len = b.len().max(1);
        match e {
            Edit::Set(p, v) if !b.is_empty() => b[p % len] = *v,
            Edit::Truncate(p) => b.truncate(p % len),
            Edit::Insert(p, v) => {
                let at = p % (b.len() + 1);
                b.splice(at..at, v.iter().copied());
            }
            Edit::Number(n, v) => {
                let spans = numbers(&b);
                if !spans.is_empty() {
                    let (s, e) = spans[n % spans.len()];
                    b.splice(s..e, v.bytes());
                }
            }
            Edit::Splice(from, to, n) if !b.is_empty() => {
                let from = from % len;
                let n = (*n).min(b.len() - from);
                let piece = b[from..from + n].to_vec();
                let to = to % len;
                let end = (to + n).min(b.len());
                b.splice(to..end, piece);
            }
            _ => {}
        }
    }
    b
}

/// An input: a mutated seed or random bytes.
fn input(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        9 => prop::collection::vec(edit(), 1..6).prop_map(move |e| apply(&seed, &e)),
        1 => prop::collection::vec(any::<u8>(), 0..512),
    ]
}

/// Runs `check` on `bytes` written to `path`, in a thread with the time budget and bounded
/// allocations; `Err` says how the contract broke.
fn contract(
    path: &Path,
    bytes: &[u8],
    check: fn(&Path) -> Result<(), String>,
) -> Result<(), TestCaseError> {
    std::fs::write(path, bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let p = path.to_path_buf();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        BOUNDED.with(|b| b.set(true));
        let r = std::panic::catch_unwind(|| check(&p));
        BOUNDED.with(|b| b.set(false));
        let _ = tx.send(r);
    });
    match rx.recv_timeout(BUDGET) {
        Ok(Ok(Ok(()))) => Ok(()),
        Ok(Ok(Err(why))) => Err(TestCaseError::fail(why)),
        Ok(Err(panic)) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(TestCaseError::fail(format!("panicked: {msg}")))
        }
        Err(_) => Err(TestCaseError::fail(format!("no answer within {BUDGET:?}"))),
    }
}

/// An error must name the file.
fn names_file(path: &Path, message: String) -> Result<(), String> {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    if message.contains(&name) {
        Ok(())
    } else {
        Err(format!("the error does not name {name}: {message}"))
    }
}

fn run_surface(
    name: &str,
    file: &str,
    seeds: Vec<Vec<u8>>,
    check: fn(&Path) -> Result<(), String>,
) {
    let dir = scratch(name);
    let path = dir.join(file);
    for seed in &seeds {
        contract(&path, seed, check).unwrap_or_else(|e| panic!("{name}: a seed fails: {e}"));
    }
    let per_seed = cases().div_ceil(seeds.len() as u32);
    for seed in seeds {
        // A failure's seed is kept in tests/tests/fuzz.proptest-regressions and run first
        // from then on.
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases: per_seed,
                // Relative to the package (cargo runs tests there): SourceParallel looks for a
                // lib.rs or main.rs above this file, finds none, and kept nothing.
                failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
                    "tests/fuzz.proptest-regressions",
                ))),
                source_file: Some(file!()),
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes()),
        );
        let result = runner.run(&input(seed), |bytes| contract(&path, &bytes, check));
        if let Err(e) = result {
            panic!("{name}: {e}");
        }
    }
    eprintln!("{name}: {} cases, no contract broken", cases());
}

fn scratch(name: &str) -> PathBuf {
    let dir = genswarms_tests::workspace()
        .join("target/test-runs")
        .join(format!("fuzz-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

// ---- the surfaces ----

fn check_config(path: &Path) -> Result<(), String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(_) => return Ok(()), // not UTF-8: the loader says so (ConfigParse), tested below
    };
    match genswarms_common::config::ShowConfig::from_toml(&text, path) {
        Ok(c) => match c.validate() {
            // A valid config round-trips through its text.
            Ok(()) => {
                let again = genswarms_common::config::ShowConfig::from_toml(&c.to_toml(), path)
                    .map_err(|e| format!("its own text does not parse: {e}"))?;
                if again.hash() == c.hash() {
                    Ok(())
                } else {
                    Err("its own text is another config".into())
                }
            }
            Err(e) => {
                // A setting error names the key, not the file.
                if e.to_string().is_empty() {
                    Err("an empty error".into())
                } else {
                    Ok(())
                }
            }
        },
        Err(e) => names_file(path, e.to_string()),
    }
}

fn check_points(path: &Path) -> Result<(), String> {
    match genswarms_common::points::read_points(path) {
        Ok(p) if p.is_empty() => Err("no points, but Ok".into()),
        Ok(p) if p.iter().flatten().any(|v| !v.is_finite()) => Err("a non-finite point".into()),
        Ok(_) => Ok(()),
        Err(e) => names_file(path, e.to_string()),
    }
}

fn check_clouds(path: &Path) -> Result<(), String> {
    match genswarms_common::points::read_clouds(path) {
        Ok(c) if c.is_empty() => Err("no clouds, but Ok".into()),
        Ok(_) => Ok(()),
        Err(e) => names_file(path, e.to_string()),
    }
}

fn check_mesh(path: &Path) -> Result<(), String> {
    match genswarms_generator::data::mesh::load(path) {
        Ok(m) => {
            let n = m.vertices.len();
            if m.triangles.is_empty() || m.triangles.iter().flatten().any(|&i| i >= n) {
                Err("a mesh with no or bad triangles, but Ok".into())
            } else {
                Ok(())
            }
        }
        Err(e) => names_file(path, e.to_string()),
    }
}

fn check_recording(path: &Path) -> Result<(), String> {
    match genswarms_monitor::report::reader::read_recording(path) {
        Ok(_) => Ok(()),
        Err(e) => names_file(path, e.to_string()),
    }
}

fn check_latency(path: &Path) -> Result<(), String> {
    let opts = genswarms_monitor::latency::report::LatencyOptions {
        recordings: vec![path.to_path_buf()],
        out: path.with_extension("latency"),
        figures: false,
        progress: false,
    };
    match genswarms_monitor::latency::report::run(&opts) {
        Ok(_) => Ok(()),
        Err(e) => names_file(path, e.to_string()),
    }
}

/// A model folder whose `model.toml` or `model.safetensors` is the case (the other one valid):
/// an error must name one of the two.
fn check_model_dir(path: &Path) -> Result<(), String> {
    let dir = path.parent().expect("in a folder");
    let device = genswarms_generator::model::cpu();
    match genswarms_generator::model::weights::load_dir(dir, &device) {
        Ok(_) => Ok(()),
        Err(e) => {
            let said = e.to_string();
            if said.contains("model.toml") || said.contains("model.safetensors") {
                Ok(())
            } else {
                Err(format!("the error names neither model file: {said}"))
            }
        }
    }
}

/// A PointFlow folder (`<root>/<synset>/<split>/*.npy`) whose one shape is the case.
fn check_pointflow(path: &Path) -> Result<(), String> {
    use genswarms_generator::data::{Category, ScaleMode, Split, shapenet};
    let root = path.ancestors().nth(3).expect("root/synset/split/file");
    let shapes = shapenet::load_pointflow(
        root,
        Category::Airplane,
        Split::Train,
        shapenet::Subset::First,
        ScaleMode::ShapeUnit,
    );
    match shapes {
        Ok(s) if s.iter().flatten().flatten().any(|v| !v.is_finite()) => {
            Err("a non-finite point, but Ok".into())
        }
        Ok(_) => Ok(()),
        Err(e) => names_file(path, e.to_string()),
    }
}

// ---- seeds ----

/// A tiny model folder (a few kB of weights), so that each case builds its network quickly.
fn tiny_model(dir: &Path) {
    use genswarms_generator::model::{GenSwarms, ModelConfig, Objective, cpu, weights};
    let config = ModelConfig {
        objective: Objective::Cfm,
        latent_dim: 4,
        velocity_widths: vec![8, 8],
        residual: true,
        encoder_widths: vec![8],
        head_widths: vec![8],
        flow_layers: 2,
        flow_hidden: 8,
        categories: vec![genswarms_generator::data::Category::Airplane],
    };
    let model = GenSwarms::new(&config, &cpu());
    weights::save_dir(dir, &config, &model, false).expect("a tiny model folder");
}

fn cube() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let v = (0..8)
        .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
        .collect();
    let t = vec![
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ];
    (v, t)
}

fn obj_seed() -> Vec<u8> {
    let (v, t) = cube();
    let mut s = String::from("# a cube\n");
    for p in &v {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for f in &t {
        s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    s.into_bytes()
}

fn ply_ascii_seed() -> Vec<u8> {
    let (v, t) = cube();
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty \
         float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        t.len()
    );
    for p in &v {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for f in &t {
        s += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    s.into_bytes()
}

fn ply_binary_seed() -> Vec<u8> {
    let (v, t) = cube();
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty \
         float y\nproperty float z\nelement face {}\nproperty list uchar int \
         vertex_indices\nend_header\n",
        v.len(),
        t.len()
    )
    .into_bytes();
    for p in &v {
        for c in p {
            b.extend((*c as f32).to_le_bytes());
        }
    }
    for f in &t {
        b.push(3);
        for &i in f {
            b.extend((i as i32).to_le_bytes());
        }
    }
    b
}

fn stl_ascii_seed() -> Vec<u8> {
    let (v, t) = cube();
    let mut s = String::from("solid cube\n");
    for f in &t {
        s += "facet normal 0 0 0\nouter loop\n";
        for &i in f {
            s += &format!("vertex {} {} {}\n", v[i][0], v[i][1], v[i][2]);
        }
        s += "endloop\nendfacet\n";
    }
    s += "endsolid cube\n";
    s.into_bytes()
}

fn stl_binary_seed() -> Vec<u8> {
    let (v, t) = cube();
    let mut b = vec![0u8; 80];
    b.extend((t.len() as u32).to_le_bytes());
    for f in &t {
        b.extend([0u8; 12]);
        for &i in f {
            for c in v[i] {
                b.extend((c as f32).to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    b
}

fn npy_seed(dir: &Path, shape: &[u64]) -> Vec<u8> {
    let n: u64 = shape.iter().product();
    let data: Vec<f32> = (0..n).map(|i| i as f32 * 0.25).collect();
    let path = dir.join("seed.npy");
    genswarms_common::points::write_npy_f32(&path, shape, &data).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn show_configs() {
    let mut realtime = genswarms_common::config::ShowConfig::default();
    realtime.realtime.enabled = true;
    realtime.fleet.link = "udpout:127.0.0.1:14550".into();
    let seeds = vec![
        genswarms_common::config::ShowConfig::default()
            .to_toml()
            .into_bytes(),
        realtime.to_toml().into_bytes(),
        b"drones = 64\nsteps = 20\n[field]\nsource = \"shape\"\nshape = \"torus\"\n[orca]\nradius = 0.05\n"
            .to_vec(),
    ];
    run_surface("config", "show.toml", seeds, check_config);
}

#[test]
fn point_files() {
    let csv = b"x,y,z\n0,0,0\n1,2,3\n# a comment\n-1.5,2e1,0.25\n".to_vec();
    run_surface("points-csv", "target.csv", vec![csv], check_points);
    let dir = scratch("npy-seed");
    run_surface(
        "points-npy",
        "target.npy",
        vec![npy_seed(&dir, &[16, 3])],
        check_points,
    );
    run_surface(
        "clouds-npy",
        "refs.npy",
        vec![npy_seed(&dir, &[2, 8, 3])],
        check_clouds,
    );
}

#[test]
fn meshes() {
    run_surface("mesh-obj", "shape.obj", vec![obj_seed()], check_mesh);
    run_surface(
        "mesh-ply",
        "shape.ply",
        vec![ply_ascii_seed(), ply_binary_seed()],
        check_mesh,
    );
    run_surface(
        "mesh-stl",
        "shape.stl",
        vec![stl_ascii_seed(), stl_binary_seed()],
        check_mesh,
    );
}

#[test]
fn recordings() {
    // A real recording: 16 drones, 5 steps, through the three processes.
    let t = genswarms_tests::TestRun::new("fuzz-mcap-seed");
    let cfg = t.write(
        "show.toml",
        "drones = 16\nsteps = 5\n[field]\nsource = \"shape\"\nshape = \"sphere\"\n",
    );
    genswarms_tests::run(&t, "show", t.show_command(&cfg), Duration::from_secs(120)).assert_code(0);
    let seed = std::fs::read(t.path("out/show.mcap")).unwrap();
    run_surface("mcap", "show.mcap", vec![seed.clone()], check_recording);
    // `monitor latency` reads a finished recording by its summary's index (memory-mapped),
    // a damaged one record by record.
    run_surface("mcap-latency", "show.mcap", vec![seed], check_latency);
}

#[test]
fn pointflow_folders() {
    use genswarms_generator::data::{Category, Split};
    let leaf = format!("{}/{}", Category::Airplane.synset(), Split::Train.name());
    std::fs::create_dir_all(scratch("pointflow").join(&leaf)).unwrap();
    let seed = npy_seed(&scratch("pointflow-seed"), &[2048, 3]);
    run_surface(
        "pointflow",
        &format!("{leaf}/shape.npy"),
        vec![seed],
        check_pointflow,
    );
}

#[test]
fn model_folders() {
    let good = scratch("model-seed");
    tiny_model(&good);
    let weights = std::fs::read(good.join("model.safetensors")).unwrap();
    let config = std::fs::read(good.join("model.toml")).unwrap();
    // Each surface's folder holds the other file, valid.
    std::fs::write(scratch("model-weights").join("model.toml"), &config).unwrap();
    run_surface(
        "model-weights",
        "model.safetensors",
        vec![weights.clone()],
        check_model_dir,
    );
    std::fs::write(scratch("model-config").join("model.safetensors"), &weights).unwrap();
    run_surface("model-config", "model.toml", vec![config], check_model_dir);
}
