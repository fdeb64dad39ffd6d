//! Skybrush compiled shows (`.skyc`, docs/formats.md §3), written from the format's description
//! (the Skybrush sources are GPL and are not used): a ZIP with `show.json` at the root that
//! references one `trajectory.json` and one `lights.json` per drone, and the checker of §3.5 that
//! reads an archive back.

use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};
use std::path::Path;

use base64::Engine;
use serde_json::{Value, json};

use super::lights::Light;
use super::{Limits, Phase, Track, milli};

/// The show format version the loaders accept.
const VERSION: u64 = 1;
/// The JavaScript loader's drone limit.
pub const MAX_DRONES: usize = 5000;
/// Appends `v` as a varuint: 7 bits per byte, low group first, high bit = more bytes follow.
pub fn put_varuint(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let low = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(low);
            return;
        }
        out.push(low | 0x80);
    }
}

/// Reads a varuint at `*at`, advancing it.
fn get_varuint(bytes: &[u8], at: &mut usize) -> Result<u64, String> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *bytes
            .get(*at)
            .ok_or("the light program ends inside a varuint")?;
        *at += 1;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err("a varuint longer than 64 bits".into())
}

/// Parses a light program with the opcode table of §3.4; returns the number of opcodes before
/// END, or what is wrong.
pub fn parse_light(code: &[u8]) -> Result<usize, String> {
    let mut at = 0;
    let mut ops = 0;
    while let Some(&op) = code.get(at) {
        at += 1;
        // (fixed argument bytes, whether a varuint follows)
        let (fixed, varuint) = match op {
            0 => return Ok(ops),
            1 | 13 => (0, false),
            2 | 3 | 6 | 7 | 10 | 11 => (0, true),
            4 | 8 => (3, true),
            5 | 9 => (1, true),
            12 | 20 | 21 => (1, false),
            other => return Err(format!("unknown light opcode {other} at byte {}", at - 1)),
        };
        if at + fixed > code.len() {
            return Err(format!(
                "opcode {op} at byte {} lacks its arguments",
                at - 1
            ));
        }
        at += fixed;
        if varuint {
            get_varuint(code, &mut at)?;
        }
        ops += 1;
    }
    Err("the light program does not end with END (0)".into())
}

fn point(p: [f64; 3]) -> Value {
    json!([milli(p[0]), milli(p[1]), milli(p[2])])
}

/// Name of drone `i` (from 0): `drone_0001`, … (zero-padded, so names sort naturally).
pub fn drone_name(i: usize) -> String {
    format!("drone_{:04}", i + 1)
}

/// The `trajectory.json` of drone `i`: one keypoint per frame at its time (`times_ms`, relative
/// to `takeoffTime` = 0), cubic Bézier segments from Hermite data (§3.3).
fn trajectory(track: &Track, velocities: &[Vec<[f64; 3]>], times_ms: &[u64], i: usize) -> Value {
    let mut points = Vec::with_capacity(track.frames.len());
    for (k, frame) in track.frames.iter().enumerate() {
        let t = times_ms[k] as f64 / 1000.0;
        if k == 0 {
            points.push(json!([t, point(frame[i]), []]));
            continue;
        }
        let (c1, c2) = track.controls(velocities, k - 1, i);
        points.push(json!([t, point(frame[i]), [point(c1), point(c2)]]));
    }
    json!({
        "version": VERSION,
        "points": points,
        "takeoffTime": 0.0,
        "landingTime": milli(track.duration_s()),
    })
}

/// What a `.skyc` holds besides the trajectories: the drones' lights, the limits (written to
/// `settings.validation`), the title and the phases (written to `meta.segments`: `takeoff`,
/// `show`, `hold`, `landing`).
pub struct ShowInfo<'a> {
    /// One light per drone.
    pub lights: &'a [Light],
    /// The limits checked.
    pub limits: &'a Limits,
    /// `meta.title`.
    pub title: &'a str,
    /// Take-off, show and landing.
    pub phases: &'a [Phase],
}

/// Writes `track` (its Hermite `velocities`) and `info` as a `.skyc` archive to `w` (one
/// drone per light).
pub fn write<W: Write + Seek>(
    w: W,
    track: &Track,
    velocities: &[Vec<[f64; 3]>],
    info: &ShowInfo<'_>,
) -> zip::result::ZipResult<W> {
    let ShowInfo {
        lights,
        limits,
        title,
        phases,
    } = *info;
    let mut zip = zip::ZipWriter::new(w);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let times_ms = track.times_ms();
    let mut drones = Vec::with_capacity(track.drones());
    for (i, light) in lights.iter().enumerate().take(track.drones()) {
        let dir = format!("drones/{}", drone_name(i));
        zip.start_file(format!("{dir}/trajectory.json"), options)?;
        zip.write_all(
            &serde_json::to_vec(&trajectory(track, velocities, &times_ms, i)).expect("JSON"),
        )?;
        let light = json!({
            "version": VERSION,
            "data": base64::engine::general_purpose::STANDARD.encode(light.bytecode()),
        });
        zip.start_file(format!("{dir}/lights.json"), options)?;
        zip.write_all(&serde_json::to_vec(&light).expect("JSON values serialise"))?;
        drones.push(json!({
            "type": "generic",
            "settings": {
                "home": point(track.frames[0][i]),
                "trajectory": {"$ref": format!("./{dir}/trajectory.json#")},
                "lights": {"$ref": format!("./{dir}/lights.json#")},
            },
        }));
    }
    let segments: serde_json::Map<String, Value> = phases
        .iter()
        .map(|p| {
            let span = [milli(p.start_s), milli(p.start_s + p.duration_s)];
            (p.label.clone(), json!(span))
        })
        .collect();
    let show = json!({
        "version": VERSION,
        "environment": {"type": "outdoor"},
        "meta": {
            "title": title,
            "segments": segments,
        },
        "settings": {
            "validation": {
                "maxAltitude": limits.max_altitude_m,
                "maxVelocityXY": limits.max_speed_xy,
                "maxVelocityZ": limits.max_speed_z_down,
                "maxVelocityZUp": limits.max_speed_z_up,
                "minDistance": limits.warn_distance_m,
            },
        },
        "swarm": {"drones": drones},
    });
    zip.start_file("show.json", options)?;
    zip.write_all(&serde_json::to_vec_pretty(&show).expect("JSON"))?;
    zip.finish()
}

/// What the checker read back from an archive.
#[derive(Debug, Clone, Default)]
pub struct Contents {
    /// Keypoint times (s, from take-off) and positions (m), per drone.
    pub keypoints: Vec<Vec<(f64, [f64; 3])>>,
    /// `settings.validation`, as written.
    pub validation: BTreeMap<String, f64>,
}

/// Reads a JSON file of the archive.
fn read_json<R: Read + Seek>(zip: &mut zip::ZipArchive<R>, name: &str) -> Result<Value, String> {
    let mut file = zip
        .by_name(name)
        .map_err(|e| format!("{name} is not in the archive ({e})"))?;
    let mut text = String::new();
    file.read_to_string(&mut text)
        .map_err(|e| format!("{name}: {e}"))?;
    serde_json::from_str(&text).map_err(|e| format!("{name}: not JSON ({e})"))
}

/// A block that is either inline or a `{"$ref": "./path#"}` into the archive.
fn resolve<R: Read + Seek>(zip: &mut zip::ZipArchive<R>, v: &Value) -> Result<Value, String> {
    match v.get("$ref").and_then(Value::as_str) {
        Some(r) => {
            let name = r.trim_start_matches("./").trim_end_matches('#');
            read_json(zip, name)
        }
        None => Ok(v.clone()),
    }
}

fn version_is_one(v: &Value, what: &str) -> Result<(), String> {
    match v["version"].as_u64() {
        Some(VERSION) => Ok(()),
        other => Err(format!(
            "{what}: version {other:?}, the loaders accept only 1"
        )),
    }
}

fn finite_point(v: &Value, what: &str) -> Result<[f64; 3], String> {
    let a = v.as_array().filter(|a| a.len() == 3);
    let p = a.and_then(|a| Some([a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?]));
    match p {
        Some(p) if p.iter().all(|c| c.is_finite()) => Ok(p),
        _ => Err(format!("{what}: not three finite coordinates: {v}")),
    }
}

/// Checks an archive with the rules of docs/formats.md §3.5 (1–4: structure, references,
/// versions, keypoint times, control lists, light programs, finite coordinates) and returns
/// its keypoints for the round trip (rule 5).
pub fn check<R: Read + Seek>(reader: R) -> Result<Contents, String> {
    let mut zip = zip::ZipArchive::new(reader).map_err(|e| format!("not a ZIP archive ({e})"))?;
    let show = read_json(&mut zip, "show.json")?;
    version_is_one(&show, "show.json")?;
    let drones = show["swarm"]["drones"]
        .as_array()
        .filter(|d| !d.is_empty())
        .ok_or("show.json: swarm.drones is missing or empty")?;
    if drones.len() > MAX_DRONES {
        return Err(format!(
            "show.json: {} drones, the loaders take at most {MAX_DRONES}",
            drones.len()
        ));
    }
    let mut contents = Contents::default();
    if let Some(v) = show["settings"]["validation"].as_object() {
        for (k, x) in v {
            contents.validation.insert(
                k.clone(),
                x.as_f64().ok_or(format!("validation.{k}: not a number"))?,
            );
        }
    }
    for (i, drone) in drones.iter().enumerate() {
        let what = format!("drone {}", i + 1);
        let settings = &drone["settings"];
        finite_point(&settings["home"], &format!("{what} home"))?;
        let traj = resolve(&mut zip, &settings["trajectory"])?;
        version_is_one(&traj, &format!("{what} trajectory"))?;
        for key in ["takeoffTime", "landingTime"] {
            if !traj[key].is_null() && !traj[key].is_number() {
                return Err(format!("{what} trajectory: {key} is not a number"));
            }
        }
        let points = traj["points"]
            .as_array()
            .filter(|p| !p.is_empty())
            .ok_or(format!("{what} trajectory: no points"))?;
        let mut keypoints = Vec::with_capacity(points.len());
        let mut last_ms: Option<i64> = None;
        for (k, p) in points.iter().enumerate() {
            let at = format!("{what} trajectory point {k}");
            let t = p[0].as_f64().filter(|t| t.is_finite());
            let t = t.ok_or(format!("{at}: no finite time"))?;
            let ms = (t * 1000.0).round() as i64;
            if last_ms.is_some_and(|l| ms <= l) {
                return Err(format!(
                    "{at}: time {t} s does not move forward (1 ms rounding)"
                ));
            }
            last_ms = Some(ms);
            let pos = finite_point(&p[1], &at)?;
            let controls = p[2].as_array().ok_or(format!("{at}: no control list"))?;
            if controls.len() > 2 || (k == 0 && !controls.is_empty()) {
                return Err(format!(
                    "{at}: {} control points (at most 2, none on the first)",
                    controls.len()
                ));
            }
            for c in controls {
                finite_point(c, &format!("{at} control"))?;
            }
            keypoints.push((t, pos));
        }
        contents.keypoints.push(keypoints);
        if !settings["lights"].is_null() {
            let lights = resolve(&mut zip, &settings["lights"])?;
            version_is_one(&lights, &format!("{what} lights"))?;
            let code = base64::engine::general_purpose::STANDARD
                .decode(lights["data"].as_str().unwrap_or_default())
                .map_err(|e| format!("{what} lights: not base64 ({e})"))?;
            parse_light(&code).map_err(|e| format!("{what} lights: {e}"))?;
        }
    }
    Ok(contents)
}

/// Reads `path` with [`check`].
pub fn check_file(path: &Path) -> Result<Contents, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    check(std::io::BufReader::new(file))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varuints_round_trip() {
        for v in [
            0u64,
            1,
            127,
            128,
            16_383,
            16_384,
            u64::from(u32::MAX),
            u64::MAX,
        ] {
            let mut b = Vec::new();
            put_varuint(&mut b, v);
            let mut at = 0;
            assert_eq!(get_varuint(&b, &mut at).unwrap(), v);
            assert_eq!(at, b.len());
        }
    }

    #[test]
    fn the_light_parser_follows_the_opcode_table() {
        assert_eq!(parse_light(&[4, 255, 0, 0, 0xB8, 0x17, 0]), Ok(1));
        // NOP, SLEEP 5, FADE_TO_GRAY 9 for 300 frames (varuint AC 02), LOOP_BEGIN 0, LOOP_END, END
        assert_eq!(
            parse_light(&[1, 2, 5, 9, 9, 0xAC, 0x02, 12, 0, 13, 0]),
            Ok(5)
        );
        assert!(parse_light(&[4, 1, 2]).unwrap_err().contains("arguments"));
        assert!(parse_light(&[7, 0x80]).unwrap_err().contains("varuint"));
        assert!(parse_light(&[1, 1]).unwrap_err().contains("END"));
        assert!(parse_light(&[42, 0]).unwrap_err().contains("opcode 42"));
    }
}
