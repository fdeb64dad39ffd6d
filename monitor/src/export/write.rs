//! Stage 6, write: the lights, `show.skyc`, `blender.zip` (and `crazyswarm.zip`), each archive
//! on a thread of its own and renamed into place; the `.skyc` read back with the format's own
//! checker and compared with the recording; and `export.png`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::check::Measured;
use super::read::{Part, Show};
use super::summary::PhaseName;
use super::time::{Timed, phase_of};
use super::{ExportError, ExportOptions, blender, crazyswarm, curve, figure, lights, skyc};

/// What was written.
pub(super) struct Written {
    /// The files, in order (`export.json` is added by the summary).
    pub(super) files: Vec<PathBuf>,
}

/// Writes every file of the show into `options.out`.
pub(super) fn write_files(
    show: &Show,
    timed: &Timed,
    measured: &Measured,
    options: &ExportOptions,
    bar: &indicatif::ProgressBar,
) -> Result<Written, ExportError> {
    let (track, phases, times_ms) = (&timed.track, &timed.phases, &timed.times_ms);
    let (velocities, accelerations) = (&timed.curves.velocities, &timed.curves.accelerations);
    std::fs::create_dir_all(&options.out).map_err(|e| ExportError::Output {
        path: options.out.clone(),
        message: e.to_string(),
    })?;
    let title = match show.parts.as_slice() {
        [one] => format!(
            "genswarms: {}, episode {} of {}",
            one.subject(),
            one.episode,
            one.path.display()
        ),
        many => format!(
            "genswarms: {}",
            many.iter()
                .map(Part::subject)
                .collect::<Vec<_>>()
                .join(" → ")
        ),
    };
    // Each part's shape: formed at the end of its show phase, held to the end of its hold.
    let shapes: Vec<lights::Shape<'_>> = phases
        .iter()
        .filter(|p| p.name == PhaseName::Show)
        .map(|show| {
            let lit = show.keypoints[1];
            let until =
                phase_of(phases, PhaseName::Hold, show.part).map_or(lit, |h| h.keypoints[1]);
            lights::Shape {
                start_ms: times_ms[show.keypoints[0]],
                lit_ms: times_ms[lit],
                until_ms: times_ms[until],
                formation: &track.frames[lit],
            }
        })
        .collect();
    let end_ms = *times_ms.last().expect("a track has keypoints");
    let lights = lights::design(options.lights, &shapes, end_ms);
    let final_shape = *shapes.last().expect("every export has a show phase");
    let skyc_path = options.out.join("show.skyc");
    let info = skyc::ShowInfo {
        lights: &lights,
        limits: &options.limits,
        title: &title,
        phases,
    };
    let blender_path = options.out.join("blender.zip");
    let crazyswarm_path = options.out.join("crazyswarm.zip");
    // The archives are independent, and compressing them is most of their cost: one thread
    // each.
    bar.set_message(format!("writing {}", options.out.display()));
    std::thread::scope(|scope| {
        let skyc = scope.spawn(|| {
            write_zip(&skyc_path, |f| {
                skyc::write(f, track, velocities, &info).map(drop)
            })
        });
        let blender = scope.spawn(|| {
            write_zip(&blender_path, |f| {
                blender::write(f, track, &lights).map(drop)
            })
        });
        let crazyswarm = accelerations.as_ref().map(|a| {
            scope.spawn(|| {
                write_zip(&crazyswarm_path, |f| {
                    crazyswarm::write(f, track, velocities, a).map(drop)
                })
            })
        });
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<(), ExportError>>| {
            h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
        };
        join(skyc)?;
        join(blender)?;
        crazyswarm.map(join).transpose()
    })?;
    let mut files = vec![skyc_path.clone(), blender_path];
    if accelerations.is_some() {
        files.push(crazyswarm_path);
    }
    bar.set_message("reading show.skyc back");
    round_trip(&skyc_path, &timed.expected, times_ms)?;
    bar.set_message("drawing export.png");
    let figure_path = options.out.join("export.png");
    figure::draw(
        &figure_path,
        &figure::Figure {
            timeline: &measured.timeline,
            phases,
            limits: &options.limits,
            kappa_m: show.kappa_m,
            title: &title,
            formation: final_shape.formation,
            colours: &lights
                .iter()
                .map(|light| light.at(final_shape.lit_ms))
                .collect::<Vec<_>>(),
        },
    )?;
    files.push(figure_path);
    Ok(Written { files })
}

/// Writes a ZIP through a temporary file renamed into place, so a failed export leaves no
/// half-written archive under the final name.
fn write_zip(
    path: &Path,
    write: impl FnOnce(BufWriter<File>) -> zip::result::ZipResult<()>,
) -> Result<(), ExportError> {
    let output = |message: String| ExportError::Output {
        path: path.to_path_buf(),
        message,
    };
    let tmp = path.with_extension("partial");
    let file = File::create(&tmp).map_err(|e| output(e.to_string()))?;
    write(BufWriter::new(file)).map_err(|e| output(e.to_string()))?;
    std::fs::rename(&tmp, path).map_err(|e| output(e.to_string()))
}

/// Reads the written `.skyc` with the format's checker and compares its keypoints with
/// `expected` (the recording as scaled and lifted, and the flights): same drones, times
/// `times_ms`, positions within 1 mm (docs/formats.md §3.5, rule 5).
pub(super) fn round_trip(
    path: &Path,
    expected: &[Vec<[f64; 3]>],
    times_ms: &[u64],
) -> Result<(), ExportError> {
    let fail = |message: String| ExportError::Output {
        path: path.to_path_buf(),
        message: format!("does not read back: {message}"),
    };
    let contents = skyc::check_file(path).map_err(fail)?;
    let drones = expected[0].len();
    if contents.keypoints.len() != drones {
        return Err(fail(format!(
            "{} drones, not {drones}",
            contents.keypoints.len()
        )));
    }
    for (i, points) in contents.keypoints.iter().enumerate() {
        if points.len() != expected.len() {
            return Err(fail(format!("drone {i} has {} keypoints", points.len())));
        }
        for (k, (t, p)) in points.iter().enumerate() {
            let dt = (t - times_ms[k] as f64 / 1000.0).abs();
            let dp = curve::norm(curve::sub(*p, expected[k][i]));
            if dt > 1e-6 || dp > 1e-3 {
                return Err(fail(format!(
                    "drone {i} keypoint {k} is {dp:.4} m and {dt:.4} s from the recording"
                )));
            }
        }
    }
    Ok(())
}
