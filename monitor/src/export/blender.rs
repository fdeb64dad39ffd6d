//! Skybrush Studio for Blender's animation import (docs/formats.md §4): a ZIP with one ASCII CSV
//! per drone, named after the drone, rows `Time_msec,x,y,z,r,g,b` (milliseconds, metres, colour
//! 0–255), one row per keypoint, so Blender can import the show and re-export it.

use std::fmt::Write as _;
use std::io::{Seek, Write};

use super::Track;
use super::lights::Light;
use super::skyc::drone_name;

/// Writes `track` to `w`, each drone's colour at each keypoint from its light.
pub fn write<W: Write + Seek>(w: W, track: &Track, lights: &[Light]) -> zip::result::ZipResult<W> {
    let mut zip = zip::ZipWriter::new(w);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let times = track.times_ms();
    let mut text = String::new();
    for i in 0..track.drones() {
        text.clear();
        text.push_str("Time_msec,x,y,z,r,g,b\n");
        for (frame, &t) in track.frames.iter().zip(&times) {
            let [x, y, z] = frame[i];
            let [r, g, b] = lights[i].at(t);
            writeln!(text, "{t},{x:.3},{y:.3},{z:.3},{r},{g},{b}").expect("writing to a String");
        }
        zip.start_file(format!("{}.csv", drone_name(i)), options)?;
        zip.write_all(text.as_bytes())?;
    }
    zip.finish()
}
