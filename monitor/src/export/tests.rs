use std::io::{Cursor, Read, Write};
use std::ops::Range;

use genswarms_common::config::ShowConfig;

use super::curve::{norm, sub};
use super::*;

/// Two drones, 10 m apart, a keypoint a second: drone 0 flies +x at `dx` m per frame, drone 1
/// climbs `dz` m per frame.
fn straight(frames: usize, dx: f64, dz: f64) -> Track {
    Track::uniform(
        (0..frames)
            .map(|k| {
                let k = k as f64;
                vec![[k * dx, 0.0, 5.0], [0.0, 10.0, 5.0 + k * dz]]
            })
            .collect(),
        1000,
    )
}

#[test]
fn steady_flight_is_timed_by_its_speed() {
    // Speeds whose thirds are whole millimetres, so the stored control points are exact.
    let t = straight(11, 0.9, 0.6);
    let v = t.velocities();
    assert_eq!(v[0][0], [0.9, 0.0, 0.0]);
    assert!((v[5][1][2] - 0.6).abs() < 1e-12);
    let e = curve_extremes(&t, &v);
    assert!((e.speed_xy - 0.9).abs() < 1e-9, "{e:?}");
    assert!((e.speed_z_up - 0.6).abs() < 1e-9, "{e:?}");
    assert_eq!(e.speed_z_down, 0.0);
    assert!(e.accel < 1e-9, "{e:?}");
    // 0.9 m a frame at 10 m/s is 90 ms; 0.6 m a frame at 2 m/s is 300 ms: the climb decides.
    assert_eq!(shortest_period_ms(&e, &Limits::default()), 300);
    let fast = Limits {
        max_speed_z_up: 100.0,
        ..Limits::default()
    };
    assert_eq!(shortest_period_ms(&e, &fast), 90);
}

#[test]
fn the_curve_finds_a_climb_between_keypoints_and_the_acceleration_at_them() {
    // Up 3 m and back down: the keypoints' central difference is 0 at the top, so the curve's
    // fastest climb lies inside the first segment, above the one-sided 3 m per frame at frame 0.
    let t = Track::uniform(
        vec![
            vec![[0.0, 0.0, 0.0]],
            vec![[0.0, 0.0, 3.0]],
            vec![[0.0, 0.0, 0.0]],
        ],
        1000,
    );
    let v = t.velocities();
    assert_eq!(v[1][0], [0.0, 0.0, 0.0]);
    let e = curve_extremes(&t, &v);
    // Segment 0 is P₀ = 0, c₁ = 1, c₂ = 3, P₃ = 3: z(u) = 3(u + u² − u³), z'(u) = 3 + 6u − 9u²,
    // largest at u = 1/3: 4 (segment 1 mirrors it downwards).
    assert!((e.speed_z_up - 4.0).abs() < 1e-9, "{e:?}");
    assert!((e.speed_z_down - 4.0).abs() < 1e-9, "{e:?}");
    // z''(u) = 6 − 18u: 6 and −12 at the ends.
    assert!((e.accel - 12.0).abs() < 1e-9, "{e:?}");
    // 4 / 2 = 2 s against √(12 / 4) = 1.73 s: the climb decides.
    assert_eq!(shortest_period_ms(&e, &Limits::default()), 2000);
}

#[test]
fn a_skyc_reads_back_with_its_keypoints_limits_and_lights() {
    let mut t = straight(6, 0.3, 0.1);
    t.segment_ms.fill(250);
    let v = t.velocities();
    let limits = Limits::default();
    let show = Phase {
        name: PhaseName::Show,
        part: 0,
        label: "show".into(),
        keypoints: [0, 5],
        pace: Pace::Even,
        segment_ms: [250, 250],
        start_s: 0.0,
        duration_s: 1.25,
    };
    let white = lights::design(
        LightDesign::White,
        &[lights::Shape {
            start_ms: 0,
            lit_ms: 1250,
            until_ms: 1250,
            formation: &t.frames[5],
        }],
        1250,
    );
    let info = skyc::ShowInfo {
        lights: &white,
        limits: &limits,
        title: "test",
        phases: &[show],
    };
    let bytes = skyc::write(Cursor::new(Vec::new()), &t, &v, &info)
        .unwrap()
        .into_inner();
    let c = skyc::check(Cursor::new(&bytes)).unwrap();
    assert_eq!(c.keypoints.len(), 2);
    for (i, points) in c.keypoints.iter().enumerate() {
        assert_eq!(points.len(), 6);
        for (k, (time, p)) in points.iter().enumerate() {
            assert!((time - 0.25 * k as f64).abs() < 1e-9);
            assert!(norm(sub(*p, t.frames[k][i])) < 1e-3);
        }
    }
    assert_eq!(c.validation["maxAltitude"], 150.0);
    assert_eq!(c.validation["minDistance"], 3.0);

    let mut zip = zip::ZipArchive::new(Cursor::new(&bytes)).unwrap();
    let mut text = String::new();
    zip.by_name("drones/drone_0002/trajectory.json")
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    let traj: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(traj["landingTime"], 1.25);
    // Segment 1 of the climbing drone: c₁ = P₀ + h·V₀/3 with V₀ = 0.1 m per 0.25 s.
    let c1 = traj["points"][1][2][0].as_array().unwrap();
    assert!((c1[2].as_f64().unwrap() - (5.0 + 0.1 / 3.0)).abs() < 1e-3);
}

/// Rewrites `name` in a `.skyc` held in memory.
fn with_file(bytes: &[u8], name: &str, edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    let mut zip = zip::ZipArchive::new(Cursor::new(bytes)).unwrap();
    let mut out = zip::ZipWriter::new(Cursor::new(Vec::new()));
    for i in 0..zip.len() {
        let mut f = zip.by_index(i).unwrap();
        let fname = f.name().expect("a UTF-8 name").to_string();
        let mut data = Vec::new();
        f.read_to_end(&mut data).unwrap();
        if fname == name {
            let mut v: serde_json::Value = serde_json::from_slice(&data).unwrap();
            edit(&mut v);
            data = serde_json::to_vec(&v).unwrap();
        }
        out.start_file(fname, zip::write::SimpleFileOptions::default())
            .unwrap();
        out.write_all(&data).unwrap();
    }
    out.finish().unwrap().into_inner()
}

#[test]
fn the_checker_refuses_what_the_loaders_refuse() {
    let mut t = straight(4, 0.3, 0.1);
    t.segment_ms.fill(100);
    let v = t.velocities();
    let white = vec![
        lights::Light {
            keys: vec![(0, lights::WHITE), (300, lights::WHITE)],
        };
        2
    ];
    let info = skyc::ShowInfo {
        lights: &white,
        limits: &Limits::default(),
        title: "t",
        phases: &[],
    };
    let good = skyc::write(Cursor::new(Vec::new()), &t, &v, &info)
        .unwrap()
        .into_inner();
    let traj = "drones/drone_0001/trajectory.json";
    let cases: Vec<(Vec<u8>, &str)> = vec![
        (
            with_file(&good, "show.json", |s| s["version"] = 2.into()),
            "version",
        ),
        (
            with_file(&good, "show.json", |s| {
                s["swarm"]["drones"] = serde_json::json!([])
            }),
            "empty",
        ),
        (
            with_file(&good, traj, |j| j["points"][2][0] = 0.1.into()),
            "does not move forward",
        ),
        (
            with_file(&good, traj, |j| {
                j["points"][0][2] = serde_json::json!([[0, 0, 0]])
            }),
            "control points",
        ),
        (
            with_file(&good, "drones/drone_0002/lights.json", |j| {
                j["data"] = "BAEC".into()
            }),
            "lights",
        ),
        (
            with_file(&good, "show.json", |s| {
                s["swarm"]["drones"][0]["settings"]["trajectory"]["$ref"] = "./nowhere.json#".into()
            }),
            "not in the archive",
        ),
        (b"not a zip".to_vec(), "not a ZIP"),
    ];
    for (bytes, expected) in cases {
        let e = skyc::check(Cursor::new(bytes)).unwrap_err();
        assert!(e.contains(expected), "{e} (expected {expected})");
    }
}

#[test]
fn the_blender_archive_has_one_csv_per_drone_in_milliseconds() {
    let mut t = straight(3, 1.0, 0.5);
    t.segment_ms.fill(250);
    // Drone 1 fades from white to black over the first segment and holds.
    let lit = [
        lights::Light {
            keys: vec![(0, lights::WHITE), (500, lights::WHITE)],
        },
        lights::Light {
            keys: vec![(0, lights::WHITE), (250, [0, 0, 0])],
        },
    ];
    let bytes = blender::write(Cursor::new(Vec::new()), &t, &lit)
        .unwrap()
        .into_inner();
    let mut zip = zip::ZipArchive::new(Cursor::new(bytes)).unwrap();
    assert_eq!(zip.len(), 2);
    let mut text = String::new();
    zip.by_name("drone_0002.csv")
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    assert_eq!(
        text,
        "Time_msec,x,y,z,r,g,b\n0,0.000,10.000,5.000,255,255,255\n\
         250,0.000,10.000,5.500,0,0,0\n500,0.000,10.000,6.000,0,0,0\n"
    );
}

fn even(segments: Range<usize>) -> TimedPhase {
    TimedPhase {
        segments,
        pace: Pace::Even,
    }
}

#[test]
fn a_free_phase_times_each_segment_and_keeps_neighbours_within_the_ratio() {
    // 30 segments along x at 0.6 m each, but segments 10–12 at 2.4 m: an even phase plays
    // every segment at the pace the speed-up needs; a free one slows only around it.
    let mut x = 0.0;
    let mut frames = vec![vec![[0.0, 0.0, 5.0]]];
    for k in 0..30 {
        x += if (10..13).contains(&k) { 2.4 } else { 0.6 };
        frames.push(vec![[x, 0.0, 5.0]]);
    }
    let l = Limits::default();
    let measure = |t: &Track| segment_extremes(t, &t.velocities());
    let mut free = Track::uniform(frames.clone(), 1);
    let phase = [TimedPhase {
        segments: 0..30,
        pace: Pace::Free,
    }];
    let e = time_phases(&mut free, &phase, &l, measure);
    assert!(e.iter().all(|e| limit_ratio(e, &l) <= 1.0 + 1e-9), "{e:?}");
    for w in free.segment_ms.windows(2) {
        let (a, b) = (w[0] as f64, w[1] as f64);
        assert!(a.max(b) <= a.min(b) * curve::NEIGHBOUR_RATIO + 1.0, "{w:?}");
    }
    // The pace slows gradually into the fast stretch and recovers after it.
    let peak = *free.segment_ms.iter().max().unwrap();
    assert!((9..13).contains(&free.segment_ms.iter().position(|&h| h == peak).unwrap()));
    assert!(free.segment_ms[0] * 3 < peak && free.segment_ms[29] * 3 < peak);
    let mut evenly = Track::uniform(frames, 1);
    time_phases(&mut evenly, &[even(0..30)], &l, measure);
    assert!(
        free.duration_s() < 0.6 * evenly.duration_s(),
        "{} s free, {} s even",
        free.duration_s(),
        evenly.duration_s()
    );
}

#[test]
fn velocities_and_accelerations_are_exact_for_a_quadratic_flight_at_uneven_durations() {
    // x = t² at t = 0, 1, 1.5 and 3.5 s: velocity 2t and acceleration 2 at the inner keypoints.
    let times = [0.0, 1.0, 1.5, 3.5];
    let t = Track {
        frames: times.iter().map(|&t| vec![[t * t, 0.0, 5.0]]).collect(),
        segment_ms: vec![1000, 500, 2000],
    };
    assert_eq!(t.times_ms(), [0, 1000, 1500, 3500]);
    assert_eq!(t.duration_s(), 3.5);
    let v = t.velocities();
    for k in 1..3 {
        assert!((v[k][0][0] - 2.0 * times[k]).abs() < 1e-12, "{:?}", v[k]);
    }
    // The ends take their segment's chord: 1 m in 1 s, 10 m in 2 s.
    assert_eq!(v[0][0][0], 1.0);
    assert_eq!(v[3][0][0], 5.0);
    let a = crazyswarm::frame_accelerations(&t);
    for ak in &a {
        assert!((ak[0][0] - 2.0).abs() < 1e-12, "{ak:?}");
    }
}

#[test]
fn each_phase_gets_its_own_period_where_the_flight_is_smooth_across_their_boundary() {
    // Along x, 0.6 m a keypoint for 10 segments, then 2.4 m for 10 (thirds of whole
    // millimetres, so the stored control points are exact): at 10 m/s the first phase takes
    // 60 ms a segment and the second 240 ms, and both fly at 10 m/s across the boundary.
    let mut x = 0.0;
    let mut frames = vec![vec![[0.0, 0.0, 5.0]]];
    for k in 0..20 {
        x += if k < 10 { 0.6 } else { 2.4 };
        frames.push(vec![[x, 0.0, 5.0]]);
    }
    let mut t = Track::uniform(frames, 1);
    let phases = [even(0..10), even(10..20)];
    let l = Limits::default();
    let mut rounds = 0;
    let e = time_phases(&mut t, &phases, &l, |t| {
        rounds += 1;
        segment_extremes(t, &t.velocities())
    });
    assert_eq!(&t.segment_ms[..10], &[60; 10]);
    assert_eq!(&t.segment_ms[10..], &[240; 10]);
    assert!((t.duration_s() - 3.0).abs() < 1e-12);
    // One measure of each phase alone, one of the track that finds both within the limits,
    // and the returned extremes are the last.
    assert_eq!(rounds, 3);
    assert!(
        e.iter()
            .all(|e| (e.speed_xy - 10.0).abs() < 1e-9 && e.accel < 1e-9)
    );
    // At one period for the whole flight, the fourfold step in distance per keypoint is an
    // acceleration, and keeping it under 4 m/s² takes more than six times as long.
    let mut one = t.clone();
    time_phases(&mut one, &[even(0..20)], &l, |t| {
        segment_extremes(t, &t.velocities())
    });
    assert!(one.segment_ms.iter().all(|&h| h == one.segment_ms[0]));
    assert!(
        one.duration_s() > 6.0 * t.duration_s(),
        "{:?}",
        one.segment_ms
    );
}

#[test]
fn a_phase_that_starts_from_rest_is_slowed_until_its_first_segment_keeps_the_acceleration() {
    // Five segments at rest, then 10 m a segment: the first moving segment accelerates from
    // almost nothing, so the moving phase needs far more than its steady 1 s a segment.
    let mut frames = vec![vec![[0.0, 0.0, 5.0]]; 6];
    for k in 1..=10 {
        frames.push(vec![[10.0 * k as f64, 0.0, 5.0]]);
    }
    let mut t = Track::uniform(frames, 1);
    let l = Limits::default();
    let e = time_phases(&mut t, &[even(0..5), even(5..15)], &l, |t| {
        segment_extremes(t, &t.velocities())
    });
    assert!(e.iter().all(|e| limit_ratio(e, &l) <= 1.0 + 1e-9), "{e:?}");
    let moving = t.segment_ms[5];
    assert!(t.segment_ms[5..].iter().all(|&h| h == moving));
    assert!(moving > 1000, "{moving} ms");
    // A whole millisecond less breaks a limit somewhere in the moving phase.
    let mut faster = t.clone();
    faster.segment_ms[5..].fill(moving - 1);
    let worst = CurveExtremes::max_of(&segment_extremes(&faster, &faster.velocities())[5..]);
    assert!(limit_ratio(&worst, &l) > 1.0, "{worst:?}");
}

#[test]
fn a_hold_brakes_along_the_recorded_path_and_keeps_its_still_segment() {
    // A drone climbs 0.6 m a frame for 15 frames (2 m/s at a 300 ms period, the climbing
    // limit); the last 5 segments are the hold's braking stretch, then it holds for 5 s.
    let mut frames: Vec<Vec<[f64; 3]>> = (0..=15)
        .map(|k| vec![[0.0, 0.0, 5.0 + 0.6 * k as f64]])
        .collect();
    frames.push(frames.last().unwrap().clone());
    let top = frames.last().unwrap()[0][2];
    let mut t = Track::uniform(frames, 1);
    let still = t.segment_ms.len() - 1;
    t.segment_ms[still] = 5000;
    let l = Limits::default();
    let phases = [
        even(0..10),
        TimedPhase {
            segments: 10..16,
            pace: Pace::Hold,
        },
    ];
    let e = time_phases(&mut t, &phases, &l, |t: &Track| {
        segment_extremes(t, &t.velocities())
    });
    assert!(e.iter().all(|e| limit_ratio(e, &l) <= 1.0 + 1e-9), "{e:?}");
    // The still segment keeps its 5 s, and the drone neither moves along it nor overshoots
    // before it: every control point is at or below the top (a Bézier curve stays within
    // their hull).
    assert_eq!(t.segment_ms[still], 5000);
    assert_eq!(e[still].speed_z_up, 0.0, "{:?}", e[still]);
    let v = t.velocities();
    assert_eq!(v[still][0], [0.0; 3]);
    for k in 0..=still {
        let (c1, c2) = t.controls(&v, k, 0);
        assert!(
            c1[2] <= top + 1e-9 && c2[2] <= top + 1e-9,
            "segment {k}: {c1:?} {c2:?}"
        );
    }
    // The show keeps one period, a little slower than alone (at the limit, a drone that
    // slows down after a segment speeds up within it); the braking steps slow towards the
    // stop, each within the ratio of the one before.
    let period = t.segment_ms[0];
    assert!(
        t.segment_ms[..10].iter().all(|&h| h == period),
        "{:?}",
        t.segment_ms
    );
    assert!((300..=330).contains(&period), "{:?}", t.segment_ms);
    let steps = &t.segment_ms[10..still];
    for w in steps.windows(2) {
        let (a, b) = (w[0] as f64, w[1] as f64);
        assert!(a <= b && b <= a * curve::NEIGHBOUR_RATIO + 1.0, "{steps:?}");
    }
    assert!(steps[steps.len() - 1] > 300, "{steps:?}");
}

#[test]
fn episode_choices_parse_one_a_list_or_all_and_name_a_bad_entry() {
    assert_eq!("3".parse::<Episodes>(), Ok(Episodes::These(vec![3])));
    assert_eq!(
        "0, 2,1".parse::<Episodes>(),
        Ok(Episodes::These(vec![0, 2, 1]))
    );
    assert_eq!("all".parse::<Episodes>(), Ok(Episodes::All));
    let e = "0,two".parse::<Episodes>().unwrap_err();
    assert!(e.contains("\"two\" is not an episode number"), "{e}");
    assert_eq!(Episodes::default(), Episodes::First);
}

/// A part of `frames` (model units, the default config's scale) reached by `approach`.
fn part(frames: Vec<Vec<[f32; 3]>>, arrival: Arrival) -> Part {
    Part {
        path: PathBuf::from("show.mcap"),
        episode: 0,
        config: ShowConfig::default(),
        frames,
        arrival,
    }
}

#[test]
fn a_recorded_flight_is_played_only_when_it_is_whole_finite_and_clear_of_kappa() {
    let scale_m = f64::from(ShowConfig::default().metrics.scale_m);
    let kappa_m = 1.0;
    // Two drones 1 model unit apart (tens of metres): clear of κ. The flight brings them to
    // `gap` units apart at its middle frame.
    let flight = |gap: f32| {
        vec![
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            vec![[0.0, 0.0, 0.0], [gap, 0.0, 0.0]],
        ]
    };
    let played = |parts: &[Part]| match &parts[1].arrival {
        Arrival::Recorded(_) => None,
        Arrival::Flown(why) => Some(why.clone().expect("a reason")),
    };
    let end = vec![vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]];
    let show = |flight| {
        let mut parts = vec![
            part(end.clone(), Arrival::Flown(None)),
            part(end.clone(), Arrival::Recorded(flight)),
        ];
        check_recorded_flights(&mut parts, scale_m, kappa_m);
        played(&parts)
    };
    assert_eq!(show(flight(1.0)), None);
    // 0.01 units is 0.33 m at the default scale: closer than κ, at keypoint 2 of 4 (the part
    // before it is keypoint 0).
    let close = show(flight(0.01)).expect("flown instead");
    assert!(
        close.contains("closer than κ = 1.00 m") && close.contains("keypoint 2 of 4"),
        "{close}"
    );
    let nan = show(flight(f32::NAN)).expect("flown instead");
    assert!(
        nan.contains("drone 1") && nan.contains("keypoint 2"),
        "{nan}"
    );
    let mut short = flight(1.0);
    short[0].pop();
    let short = show(short).expect("flown instead");
    assert!(short.contains("1 of 2 drones at its keypoint 1"), "{short}");
    // The next part's first frame is the flight's last keypoint: it is checked too.
    let mut parts = vec![
        part(end.clone(), Arrival::Flown(None)),
        part(
            vec![vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.001]]],
            Arrival::Recorded(flight(1.0)),
        ),
    ];
    check_recorded_flights(&mut parts, scale_m, kappa_m);
    let last = played(&parts).expect("flown instead");
    assert!(last.contains("keypoint 3 of 4"), "{last}");
}

#[test]
fn par_map_keeps_the_order_and_gives_each_run_its_own_state() {
    // Enough work to be shared out over the cores where there are several.
    let out = curve::par_map(10_000, 1000, Vec::<usize>::new, |seen, i| {
        seen.push(i);
        // Each run's state sees only its own contiguous run of items.
        assert_eq!(seen.len(), i - seen[0] + 1);
        i * i
    });
    assert_eq!(out, (0..10_000).map(|i| i * i).collect::<Vec<_>>());
    // Small jobs stay on one thread, in order, with one state.
    let out = curve::par_map(10, 1, Vec::<usize>::new, |seen, i| {
        seen.push(i);
        seen.len()
    });
    assert_eq!(out, (1..=10).collect::<Vec<_>>());
}
