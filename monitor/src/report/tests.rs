use super::*;

fn episode(frames: Vec<Vec<[f32; 3]>>) -> EpisodeFrames {
    EpisodeFrames {
        episode: 0,
        ticks: (0..frames.len() as u64).collect(),
        frames,
        transition: Vec::new(),
        ended: true,
    }
}

#[test]
fn two_drones_at_known_distances_give_exact_collision_shares() {
    // 1 m apart (both collide at κ = 2 m), then 3 m, then 2 m exactly (strict: no collision).
    let ep = episode(vec![
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        vec![[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]],
        vec![[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]],
        vec![[0.0, 0.0, 0.0], [0.0, 0.0, 1.5]],
    ]);
    let m = episode_metrics(&ep, 2.0);
    assert_eq!(m.collision_pct, [100.0, 0.0, 0.0, 100.0]);
    assert_eq!((m.init, m.fin, m.traj), (100.0, 100.0, 50.0));
    assert_eq!(m.min_distance_m, [1.0, 3.0, 2.0, 1.5]);
}

#[test]
fn a_uniform_circle_has_exact_acc_and_no_direction_spread() {
    let (r, phi) = (10.0f64, 0.1f64);
    let frames: Vec<Vec<[f32; 3]>> = (0..50)
        .map(|k| {
            let a = k as f64 * phi;
            vec![[(r * a.cos()) as f32, (r * a.sin()) as f32, 0.0]]
        })
        .collect();
    let m = episode_metrics(&episode(frames), 2.0);
    // A regular polygon: |v| = 2R sin(φ/2), |a| = 4R sin²(φ/2), every turn φ.
    let acc = 4.0 * r * (phi / 2.0).sin().powi(2);
    assert!((m.acc - acc).abs() < 1e-4 * acc, "{} vs {acc}", m.acc);
    assert!(m.dir.abs() < 1e-3, "constant turning: DIR {}", m.dir);
    // |j| = 8R sin³(φ/2): the acceleration turns by φ each frame too.
    let jerk = 8.0 * r * (phi / 2.0).sin().powi(3);
    assert!((m.jerk - jerk).abs() < 1e-3 * jerk, "{} vs {jerk}", m.jerk);
}

#[test]
fn alternating_turns_give_half_the_turn_as_dir() {
    // Straight, turn by θ, straight, turn by θ…: turning angles 0, θ, 0, θ → std θ/2.
    let theta = 0.4f64;
    let mut p = [0.0f64; 2];
    let mut heading = 0.0f64;
    let mut frames = vec![vec![[0.0f32, 0.0, 0.0]]];
    for k in 0..41 {
        if k % 2 == 1 {
            heading += theta;
        }
        p[0] += heading.cos();
        p[1] += heading.sin();
        frames.push(vec![[p[0] as f32, p[1] as f32, 0.0]]);
    }
    let m = episode_metrics(&episode(frames), 2.0);
    assert!(
        (m.dir - theta / 2.0).abs() < 1e-3,
        "DIR {} vs {}",
        m.dir,
        theta / 2.0
    );
    assert!((m.dist - 41.0).abs() < 1e-3);
}

#[test]
fn stats_are_mean_median_std_min_max() {
    let s = Stat::of(&[1.0, 2.0, 3.0, 10.0]);
    assert_eq!((s.mean, s.median, s.min, s.max), (4.0, 2.5, 1.0, 10.0));
    assert!((s.std - (12.5f64).sqrt()).abs() < 1e-12);
    assert_eq!(Stat::of(&[]), Stat::default());
}

#[test]
fn the_quality_scale_maps_the_longest_side_to_200() {
    let c = quality_cloud(&[[0.0, 0.0, 0.0], [4.0, 1.0, 0.0], [2.0, -1.0, 0.5]]);
    assert_eq!(c.len(), 3);
    let same = quality_cloud(&[[10.0, 10.0, 10.0], [18.0, 12.0, 10.0], [14.0, 8.0, 11.0]]);
    let mut scratch = Vec::new();
    let cd = genswarms_common::metrics::quality::chamfer(&c, &same, &mut scratch);
    assert!(
        cd < 1e-6,
        "scaling and shifting leave the quality cloud unchanged: {cd}"
    );
}

#[test]
fn a_missing_or_foreign_file_is_named() {
    let dir = std::env::temp_dir().join(format!("gs-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    for p in [junk.clone(), dir.join("missing.mcap")] {
        let e = read_recording(&p).expect_err("unreadable");
        assert!(e.to_string().contains(&p.display().to_string()), "{e}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_release_profile_drops_x_t_and_rescales_every_frame() {
    let ep = episode(vec![
        vec![[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]],
        vec![[0.0, 0.0, 0.0], [10.0, 1.0, 0.0]],
        vec![[5.0, 5.0, 5.0], [5.0, 5.0, 6.0]],
    ]);
    let (paper, k) = profile_frames(&ep, Profile::Paper, 2.0);
    assert_eq!((paper.frames.len(), k), (3, 2.0));
    let (release, k) = profile_frames(&ep, Profile::Release, 0.5);
    assert_eq!(
        (release.frames.len(), release.ticks.clone(), k),
        (2, vec![1, 2], 2.0)
    );
    // Every frame's longest side becomes 200 m: a 1 m pair is as far apart as a 10 m one.
    for f in &release.frames {
        let d: f32 = (0..3)
            .map(|i| (f[0][i] - f[1][i]).powi(2))
            .sum::<f32>()
            .sqrt();
        assert!(d > 199.0, "{d}");
    }
    let m = episode_metrics(&release, k);
    assert_eq!(m.collision_pct, [0.0, 0.0]);
}

#[test]
fn runs_are_named_by_their_file_with_as_many_folders_as_tell_them_apart() {
    let p = |s: &str| PathBuf::from(s);
    assert_eq!(
        run_names(&[p("out/a/show.mcap"), p("out/b/show.mcap"), p("cfm.mcap")]),
        ["a-show", "b-show", "cfm"]
    );
    assert_eq!(
        run_names(&[p("x/a/show.mcap"), p("y/a/show.mcap")]),
        ["x-a-show", "y-a-show"]
    );
    assert_eq!(
        run_names(&[p("show.mcap"), p("show.mcap")]),
        ["show", "show-2"]
    );
    assert_eq!(run_names(&[p("/tmp/run/show.mcap")]), ["show"]);
}

#[test]
fn a_recording_cut_anywhere_reads_back_as_a_prefix_of_its_frames() {
    let dir = std::env::temp_dir().join(format!("gs-cut-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let whole_path = dir.join("whole.mcap");
    // 40 ticks of 50 drones.
    crate::record::write_test_recording(&whole_path, 0, 40, |tick| {
        (0..50)
            .map(|i| [i as f32, tick as f32, 0.5 * i as f32])
            .collect()
    });
    let whole = read_recording(&whole_path).unwrap();
    assert!(!whole.truncated);
    let frames = &whole.episodes[0].frames;
    assert_eq!(frames.len(), 40);
    assert_eq!(frames[39][49], [49.0, 39.0, 24.5]);
    let bytes = std::fs::read(&whole_path).unwrap();
    let cut_path = dir.join("cut.mcap");
    let mut last = 0;
    // Every 97th byte, and each byte of the file's last 40: its footer and closing magic.
    let cuts = (0..bytes.len())
        .step_by(97)
        .chain(bytes.len() - 40..bytes.len());
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        match read_recording(&cut_path) {
            // Too short for one whole frame: an error naming the file.
            Err(e) => {
                assert!(e.to_string().contains("cut.mcap"), "{e}");
                assert_eq!(last, 0, "a longer cut lost frames at byte {cut}");
            }
            Ok(rec) => {
                let got = &rec.episodes[0].frames;
                // Only a cut within the closing magic, after the footer, loses nothing.
                let whole = cut + 8 >= bytes.len();
                assert!(
                    rec.truncated != whole && (rec.truncated || got.len() == 40),
                    "cut at byte {cut} of {}: truncated {}, {} frames",
                    bytes.len(),
                    rec.truncated,
                    got.len()
                );
                assert!(got.len() >= last, "fewer frames at a longer cut ({cut})");
                assert_eq!(got[..], frames[..got.len()], "cut at byte {cut}");
                last = got.len();
            }
        }
    }
    assert!(
        last >= 38,
        "a cut near the end keeps nearly every frame: {last}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn episodes_stream_out_one_at_a_time_in_order_with_the_metadata() {
    let dir = std::env::temp_dir().join(format!("gs-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("three.mcap");
    let cloud = |e: u64| move |t: u32| vec![[e as f32, t as f32, 0.0], [e as f32, 0.0, 5.0]];
    let mut rec = crate::record::Recorder::create(&path, 1_000_000).unwrap();
    crate::record::write_test_frames(&mut rec, 0, 0, 4, cloud(0));
    crate::record::write_test_frames(&mut rec, 1, 4, 4, cloud(1));
    // Written after two episodes (genswarms writes it first): they wait for it.
    let meta = std::collections::BTreeMap::from([("config_toml".into(), "steps = 3".into())]);
    rec.metadata("genswarms", meta).unwrap();
    crate::record::write_test_frames(&mut rec, 2, 8, 3, cloud(2));
    rec.finish().unwrap();

    let mut seen = Vec::new();
    let info = read_episodes(&path, |metadata, ep| {
        assert_eq!(
            metadata["config_toml"], "steps = 3",
            "episode {}",
            ep.episode
        );
        seen.push(ep);
        Ok::<_, reader::ReadError>(())
    })
    .unwrap();
    assert_eq!((info.episodes, info.truncated), (3, false));
    let numbers: Vec<u64> = seen.iter().map(|e| e.episode).collect();
    assert_eq!(numbers, [0, 1, 2]);
    assert_eq!(seen[1].ticks, [0, 1, 2, 3]);
    assert_eq!(seen[2].frames.len(), 3);
    assert_eq!(seen[2].frames[2][0], [2.0, 2.0, 0.0]);
    let whole = read_recording(&path).unwrap();
    assert_eq!(whole.episodes.len(), 3);
    for (a, b) in whole.episodes.iter().zip(&seen) {
        assert_eq!(
            (a.episode, &a.ticks, &a.frames),
            (b.episode, &b.ticks, &b.frames)
        );
    }

    // A visitor's error ends the read, and is what the read returns.
    let mut visits = 0;
    let e = read_episodes(&path, |_, ep| {
        visits += 1;
        Err(reader::ReadError {
            path: path.clone(),
            message: format!("stop at episode {}", ep.episode),
        })
    })
    .expect_err("the visitor stops it");
    assert_eq!(visits, 1);
    assert!(e.to_string().ends_with("stop at episode 0"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
