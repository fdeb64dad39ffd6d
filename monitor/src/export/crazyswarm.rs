//! Crazyswarm2 / uav_trajectories polynomial trajectories (docs/formats.md §5): per drone, a CSV
//! with one row per frame interval, `Duration,x^0,…,x^7,y^0,…,y^7,z^0,…,z^7,yaw^0,…,yaw^7`,
//! coefficients in ascending powers of the piece's local time t ∈ [0, Duration]. Each piece is
//! the quintic that matches position, velocity and acceleration at both of its keypoints (the
//! x^6 and x^7 coefficients are 0), so the pieces join with continuous acceleration; yaw is 0.

use std::fmt::Write as _;
use std::io::{Seek, Write};

use super::curve::{CurveExtremes, Track, per_segment};
use super::skyc::drone_name;

/// Accelerations per keypoint (m/s²): the change of the chord velocities over the mean of the
/// two segments' durations, 2·((P_{k+1} − P_k)/h_k − (P_k − P_{k−1})/h_{k−1}) / (h_{k−1} + h_k),
/// the central second difference where they are equal; the neighbouring keypoint's at the ends
/// (zero with fewer than three frames); zero where the swarm is at rest
/// ([`Track::at_rest`]).
pub fn frame_accelerations(track: &Track) -> Vec<Vec<[f64; 3]>> {
    let n = track.frames.len();
    let rest = track.at_rest();
    let at = |key: usize, k: usize| -> Vec<[f64; 3]> {
        if rest[key] {
            // Beside a still segment: no acceleration either, so the piece stays put.
            return vec![[0.0; 3]; track.drones()];
        }
        let (h0, h1) = (track.segment_s(k - 1), track.segment_s(k));
        (0..track.drones())
            .map(|i| {
                let (a, b, c) = (
                    track.frames[k - 1][i],
                    track.frames[k][i],
                    track.frames[k + 1][i],
                );
                [0, 1, 2].map(|j| 2.0 * ((c[j] - b[j]) / h1 - (b[j] - a[j]) / h0) / (h0 + h1))
            })
            .collect()
    };
    if n < 3 {
        return vec![vec![[0.0; 3]; track.drones()]; n];
    }
    (0..n).map(|k| at(k, k.clamp(1, n - 2))).collect()
}

/// The quintic p(s) = Σ qᵢ sⁱ on s ∈ [0, 1] with p, p′, p″ = (p0, v0, a0) at 0 and
/// (p1, v1, a1) at 1 (per segment and per segment²).
pub fn quintic(p0: f64, v0: f64, a0: f64, p1: f64, v1: f64, a1: f64) -> [f64; 6] {
    let d = p1 - p0;
    [
        p0,
        v0,
        a0 / 2.0,
        (20.0 * d - (8.0 * v1 + 12.0 * v0) - (3.0 * a0 - a1)) / 2.0,
        (-30.0 * d + (14.0 * v1 + 16.0 * v0) + (3.0 * a0 - 2.0 * a1)) / 2.0,
        (12.0 * d - 6.0 * (v1 + v0) - (a0 - a1)) / 2.0,
    ]
}

/// Drone `i`'s piece from keypoint `k` to `k + 1`, per axis, in the segment's normalised time
/// s = t/h (velocities (m/s) and accelerations (m/s²) scaled by h and h²).
fn piece(
    track: &Track,
    v: &[Vec<[f64; 3]>],
    a: &[Vec<[f64; 3]>],
    k: usize,
    i: usize,
) -> [[f64; 6]; 3] {
    let (p0, p1) = (track.frames[k][i], track.frames[k + 1][i]);
    let h = track.segment_s(k);
    [0, 1, 2].map(|j| {
        quintic(
            p0[j],
            h * v[k][i][j],
            h * h * a[k][i][j],
            p1[j],
            h * v[k + 1][i][j],
            h * h * a[k + 1][i][j],
        )
    })
}

/// Points per piece at which speeds and the acceleration are sampled.
const SAMPLES: usize = 32;

/// The largest speeds and acceleration of every drone's pieces (m/s, m/s²), piece by piece.
pub fn segment_extremes(
    track: &Track,
    v: &[Vec<[f64; 3]>],
    a: &[Vec<[f64; 3]>],
) -> Vec<CurveExtremes> {
    per_segment(track, |k| {
        let mut e = CurveExtremes::default();
        // Squared horizontal speed and acceleration: one square root each per segment.
        let (mut xy2, mut acc2) = (0.0f64, 0.0f64);
        for i in 0..track.drones() {
            let q = piece(track, v, a, k, i);
            for s in 0..=SAMPLES {
                let s = s as f64 / SAMPLES as f64;
                let vel = q.map(|c| {
                    c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])))
                });
                let acc =
                    q.map(|c| 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5])));
                xy2 = xy2.max(vel[0] * vel[0] + vel[1] * vel[1]);
                e.speed_z_up = e.speed_z_up.max(vel[2]);
                e.speed_z_down = e.speed_z_down.max(-vel[2]);
                acc2 = acc2.max(acc.iter().map(|c| c * c).sum());
            }
        }
        e.speed_xy = xy2.sqrt();
        e.accel = acc2.sqrt();
        e.at_period(track.segment_s(k))
    })
}

/// Writes one CSV per drone (`drone_0001.csv`, …) into a ZIP: coefficient i of a piece is
/// qᵢ / hⁱ for its duration h in seconds.
pub fn write<W: Write + Seek>(
    w: W,
    track: &Track,
    v: &[Vec<[f64; 3]>],
    a: &[Vec<[f64; 3]>],
) -> zip::result::ZipResult<W> {
    let mut zip = zip::ZipWriter::new(w);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let mut header = String::from("Duration");
    for axis in ["x", "y", "z", "yaw"] {
        for p in 0..8 {
            write!(header, ",{axis}^{p}").expect("writing to a String");
        }
    }
    let mut text = String::new();
    for i in 0..track.drones() {
        text.clear();
        text.push_str(&header);
        text.push('\n');
        for k in 0..track.frames.len().saturating_sub(1) {
            let h = track.segment_s(k);
            text.push_str(&h.to_string());
            for axis in piece(track, v, a, k, i) {
                for (p, q) in axis.iter().enumerate() {
                    // Eight significant digits: far below a millimetre over a piece.
                    let c = q / h.powi(p as i32);
                    if c == 0.0 {
                        text.push_str(",0");
                    } else {
                        write!(text, ",{c:.7e}").expect("writing to a String");
                    }
                }
                text.push_str(",0,0");
            }
            text.push_str(",0,0,0,0,0,0,0,0\n");
        }
        zip.start_file(format!("{}.csv", drone_name(i)), options)?;
        zip.write_all(text.as_bytes())?;
    }
    zip.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quintic_matches_position_velocity_and_acceleration_at_both_ends() {
        let (p0, v0, a0, p1, v1, a1) = (1.0, -2.0, 0.5, 4.0, 3.0, -1.5);
        let q = quintic(p0, v0, a0, p1, v1, a1);
        let p = |s: f64| (0..6).map(|i| q[i] * s.powi(i as i32)).sum::<f64>();
        let dp = |s: f64| {
            (1..6)
                .map(|i| i as f64 * q[i] * s.powi(i as i32 - 1))
                .sum::<f64>()
        };
        let ddp = |s: f64| {
            (2..6)
                .map(|i| (i * (i - 1)) as f64 * q[i] * s.powi(i as i32 - 2))
                .sum::<f64>()
        };
        for (got, want) in [
            (p(0.0), p0),
            (dp(0.0), v0),
            (ddp(0.0), a0),
            (p(1.0), p1),
            (dp(1.0), v1),
            (ddp(1.0), a1),
        ] {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    #[test]
    fn a_steady_flight_is_one_straight_piece_per_frame_in_seconds() {
        let track = Track::uniform(
            (0..4).map(|k| vec![[0.5 * k as f64, 0.0, 10.0]]).collect(),
            250,
        );
        let v = track.velocities();
        let a = frame_accelerations(&track);
        assert_eq!(a[0][0], [0.0; 3]);
        let e = segment_extremes(&track, &v, &a);
        assert!(
            e.iter()
                .all(|e| (e.speed_xy - 2.0).abs() < 1e-12 && e.accel < 1e-12)
        );
        let bytes = write(std::io::Cursor::new(Vec::new()), &track, &v, &a)
            .unwrap()
            .into_inner();
        let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
        let mut text = String::new();
        std::io::Read::read_to_string(&mut zip.by_name("drone_0001.csv").unwrap(), &mut text)
            .unwrap();
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows.len(), 4);
        assert_eq!(rows[0].split(',').count(), 33);
        assert!(rows[0].starts_with("Duration,x^0,x^1"));
        let second: Vec<f64> = rows[2].split(',').map(|c| c.parse().unwrap()).collect();
        // Duration 0.25 s; x(t) = 0.5 + 2 t (0.5 m per 0.25 s); z = 10.
        assert_eq!(second[0], 0.25);
        assert!((second[1] - 0.5).abs() < 1e-7 && (second[2] - 2.0).abs() < 1e-7);
        assert!(second[3..9].iter().all(|c| c.abs() < 1e-9), "{second:?}");
        assert_eq!(second[17], 10.0);
    }
}
