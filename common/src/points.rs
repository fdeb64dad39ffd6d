//! Point files: `.npy` (float32 or float64, shape [N, 3]) and CSV (`x,y,z` per line, an
//! optional header line, `#` comments). Used for targets, start positions and trajectories.

use std::path::Path;

use crate::error::{Error, Result};

/// The largest coordinate a point file may hold (metres, or model units): a thousand
/// kilometres, far beyond any show volume. Beyond it an f32 position cannot resolve a drone's
/// step (its spacing is 6 cm at 10⁶, 9·10¹² at 10²⁰), so drones there would freeze unseen.
pub const MAX_COORDINATE: f32 = 1.0e6;

/// The first point with a component that is not finite or beyond [`MAX_COORDINATE`], with why.
fn first_unusable(pts: &[[f32; 3]]) -> Option<String> {
    pts.iter().enumerate().find_map(|(i, p)| {
        if p.iter().any(|v| !v.is_finite()) {
            Some(format!("point {i} is not finite: {p:?}"))
        } else if p.iter().any(|v| v.abs() > MAX_COORDINATE) {
            Some(format!(
                "point {i} is {p:?}, beyond ±1e6 (a thousand kilometres: no show volume is that \
                 large, and f32 positions there cannot resolve a drone's step)"
            ))
        } else {
            None
        }
    })
}

fn points_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Points {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads an N×3 point file (.npy or .csv, by extension). Rejects empty files, wrong shapes,
/// non-finite values and coordinates beyond [`MAX_COORDINATE`] with a message naming the file.
pub fn read_points(path: &Path) -> Result<Vec<[f32; 3]>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let pts = match ext.as_deref() {
        Some("npy") => read_npy(path)?,
        Some("csv") | Some("txt") | Some("xyz") => read_csv(path)?,
        _ => {
            return Err(points_err(
                path,
                "unknown extension: expected .npy or .csv (x,y,z per line)",
            ));
        }
    };
    if pts.is_empty() {
        return Err(points_err(path, "holds no points"));
    }
    if let Some(why) = first_unusable(&pts) {
        return Err(points_err(path, why));
    }
    Ok(pts)
}

fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| Error::Io {
        action: "reading",
        path: path.to_path_buf(),
        source,
    })
}

fn read_npy(path: &Path) -> Result<Vec<[f32; 3]>> {
    Ok(read_npy_any(path, false)?.1)
}

/// Reads a set of clouds: `.npy` float32/float64 of shape [K, N, 3] (or one [N, 3] cloud), as
/// `generator dataset` writes them. Rejects empty sets and non-finite values.
pub fn read_clouds(path: &Path) -> Result<Vec<Vec<[f32; 3]>>> {
    let (shape, flat) = read_npy_any(path, true)?;
    let n = if shape.len() == 3 {
        shape[1] as usize
    } else {
        flat.len()
    };
    if n == 0 || flat.is_empty() {
        return Err(points_err(path, "holds no points"));
    }
    if let Some(why) = first_unusable(&flat) {
        return Err(points_err(path, why));
    }
    Ok(flat.chunks(n).map(<[_]>::to_vec).collect())
}

/// Reads an .npy of shape [N, 3], or with `sets` also [K, N, 3]; returns the shape and the
/// points in C order.
fn read_npy_any(path: &Path, sets: bool) -> Result<(Vec<u64>, Vec<[f32; 3]>)> {
    let bytes = read_file(path)?;
    check_npy_shape(&bytes).map_err(|why| points_err(path, why))?;
    // npyz multiplies the header's shape unchecked (a debug build panics on overflow): the
    // shape is checked above, and a panic left in it is still an error, not a crash.
    let npy = std::panic::catch_unwind(|| npyz::NpyFile::new(&bytes[..]))
        .map_err(|_| points_err(path, "not a valid .npy file: its header does not parse"))?
        .map_err(|e| points_err(path, format!("not a valid .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    let ok = (shape.len() == 2 || (sets && shape.len() == 3)) && shape.last() == Some(&3);
    if !ok {
        let expected = if sets {
            "[K, N, 3] or [N, 3]"
        } else {
            "[N, 3]"
        };
        return Err(points_err(
            path,
            format!("shape {shape:?}: expected {expected}"),
        ));
    }
    if npy.order() != npyz::Order::C {
        return Err(points_err(
            path,
            "Fortran order is not supported: save with C order",
        ));
    }
    let dtype = npy.dtype();
    let descr = dtype.descr();
    // The header's count, checked against the file before anything is allocated for it: a
    // header may claim more values than fit in memory, or than u64 counts.
    let item = if descr.contains("f8") { 8u64 } else { 4 };
    let claimed = shape
        .iter()
        .try_fold(1u64, |n, &d| n.checked_mul(d))
        .and_then(|n| n.checked_mul(item));
    match claimed {
        Some(b) if b <= bytes.len() as u64 => {}
        _ => {
            return Err(points_err(
                path,
                format!(
                    "the header's shape {shape:?} claims more data than the file's {} bytes \
                     hold",
                    bytes.len()
                ),
            ));
        }
    }
    let flat: Vec<f32> = match descr.trim_matches('\'') {
        "<f4" => npy
            .into_vec::<f32>()
            .map_err(|e| points_err(path, format!("truncated float32 data: {e}")))?,
        "<f8" => npy
            .into_vec::<f64>()
            .map_err(|e| points_err(path, format!("truncated float64 data: {e}")))?
            .into_iter()
            .map(|v| v as f32)
            .collect(),
        other => {
            return Err(points_err(
                path,
                format!("dtype {other}: expected little-endian float32 or float64"),
            ));
        }
    };
    let pts = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok((shape, pts))
}

/// Checks the `shape` of a `.npy` header before a parser sees it: every entry a number, and
/// their product, in bytes of float64, within the file (a header may claim 10¹⁹ values).
fn check_npy_shape(bytes: &[u8]) -> std::result::Result<(), String> {
    let bad = |why: &str| Err(format!("not a valid .npy file: {why}"));
    if bytes.len() < 10 || !bytes.starts_with(b"\x93NUMPY") {
        return bad("no .npy magic");
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return bad("an unknown format version"),
    };
    let Some(header) = bytes.get(start..start.saturating_add(len)) else {
        return bad("the header runs past the end of the file");
    };
    let header = String::from_utf8_lossy(header);
    let Some(tuple) = header
        .split_once("'shape'")
        .and_then(|(_, rest)| rest.split_once('('))
        .and_then(|(_, rest)| rest.split_once(')'))
        .map(|(t, _)| t)
    else {
        return bad("its header names no shape");
    };
    let mut values = 1u64;
    for d in tuple.split(',').map(str::trim).filter(|d| !d.is_empty()) {
        let Ok(d) = d.parse::<u64>() else {
            return bad(&format!("shape entry {d:?} is not a count"));
        };
        values = match values.checked_mul(d) {
            Some(v) => v,
            None => return bad(&format!("shape ({tuple}) overflows")),
        };
    }
    if values.saturating_mul(4) > bytes.len() as u64 {
        return Err(format!(
            "the header's shape ({tuple}) claims {values} values, more than the file's {} \
             bytes hold",
            bytes.len()
        ));
    }
    Ok(())
}

fn read_csv(path: &Path) -> Result<Vec<[f32; 3]>> {
    let bytes = read_file(path)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| points_err(path, "is not UTF-8 text"))?;
    let mut pts = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split([',', ';', ' ', '\t'])
            .filter(|f| !f.is_empty())
            .collect();
        let parsed: std::result::Result<Vec<f32>, _> =
            fields.iter().map(|f| f.parse::<f32>()).collect();
        match parsed {
            Ok(v) if v.len() == 3 => pts.push([v[0], v[1], v[2]]),
            Ok(v) => {
                return Err(points_err(
                    path,
                    format!(
                        "line {}: {} values, expected 3 (x,y,z)",
                        lineno + 1,
                        v.len()
                    ),
                ));
            }
            // A header line is allowed before the first point.
            Err(_) if pts.is_empty() && lineno == 0 => continue,
            Err(e) => {
                return Err(points_err(
                    path,
                    format!("line {}: {e}: {line:?}", lineno + 1),
                ));
            }
        }
    }
    Ok(pts)
}

/// Writes a float32 `.npy` array of the given shape (C order); `data` must hold the product of
/// the shape's entries.
pub fn write_npy_f32(path: &Path, shape: &[u64], data: &[f32]) -> Result<()> {
    let expected: u64 = shape.iter().product();
    assert_eq!(
        expected as usize,
        data.len(),
        "npy shape and data length agree"
    );
    let io = |source| Error::Io {
        action: "writing",
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut buf = std::io::BufWriter::new(file);
    use npyz::WriterBuilder;
    let mut writer = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(shape)
        .writer(&mut buf)
        .begin_nd()
        .map_err(io)?;
    writer.extend(data.iter().copied()).map_err(io)?;
    writer.finish().map_err(io)?;
    Ok(())
}

/// Writes a set of clouds of equal size as a float32 `.npy` [K, N, 3] (what [`read_clouds`]
/// reads back).
pub fn write_clouds(path: &Path, clouds: &[Vec<[f32; 3]>]) -> Result<()> {
    let n = clouds.first().map_or(0, Vec::len);
    assert!(
        clouds.iter().all(|c| c.len() == n),
        "the clouds of a set have equal sizes"
    );
    let flat: Vec<f32> = clouds.iter().flatten().flatten().copied().collect();
    write_npy_f32(path, &[clouds.len() as u64, n as u64, 3], &flat)
}

/// Writes N×3 points as a float32 `.npy` or a CSV file (by extension).
pub fn write_points(path: &Path, pts: &[[f32; 3]]) -> Result<()> {
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if is_csv {
        let mut s = String::from("x,y,z\n");
        for p in pts {
            s.push_str(&format!("{},{},{}\n", p[0], p[1], p[2]));
        }
        std::fs::write(path, s).map_err(|source| Error::Io {
            action: "writing",
            path: path.to_path_buf(),
            source,
        })
    } else {
        let flat: Vec<f32> = pts.iter().flatten().copied().collect();
        write_npy_f32(path, &[pts.len() as u64, 3], &flat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("genswarms-points-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn a_npy_header_claiming_more_values_than_its_file_holds_is_refused_unallocated() {
        // Found by tests/tests/fuzz.rs: a shape whose product overflows, and one of 10⁹ points.
        for shape in ["(18446744073709551615, 3)", "(1000000000, 3)", "(4, x)"] {
            let header =
                format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}\n");
            let mut b = b"\x93NUMPY\x01\x00".to_vec();
            b.extend((header.len() as u16).to_le_bytes());
            b.extend(header.as_bytes());
            b.extend([0u8; 48]);
            let path = tmp("claims.npy");
            std::fs::write(&path, &b).unwrap();
            let e = read_points(&path).unwrap_err().to_string();
            assert!(e.contains("claims.npy") && e.contains("shape"), "{e}");
        }
    }

    #[test]
    fn npy_and_csv_round_trip() {
        let pts = vec![[1.5, -2.0, 3.25], [0.0, 1e-3, -7.0]];
        for name in ["a.npy", "a.csv"] {
            let p = tmp(name);
            write_points(&p, &pts).unwrap();
            assert_eq!(read_points(&p).unwrap(), pts, "{name}");
        }
    }

    #[test]
    fn malformed_files_give_errors_naming_the_file() {
        let p = tmp("bad.csv");
        std::fs::write(&p, "x,y,z\n1,2\n").unwrap();
        let e = read_points(&p).unwrap_err().to_string();
        assert!(e.contains("bad.csv") && e.contains("line 2"), "{e}");

        let p = tmp("empty.csv");
        std::fs::write(&p, "x,y,z\n").unwrap();
        assert!(
            read_points(&p)
                .unwrap_err()
                .to_string()
                .contains("no points")
        );

        let p = tmp("nan.csv");
        std::fs::write(&p, "1,2,nan\n").unwrap();
        assert!(
            read_points(&p)
                .unwrap_err()
                .to_string()
                .contains("not finite")
        );

        let p = tmp("junk.npy");
        std::fs::write(&p, b"not numpy at all").unwrap();
        assert!(
            read_points(&p)
                .unwrap_err()
                .to_string()
                .contains("not a valid .npy")
        );

        let p = tmp("shape.npy");
        write_npy_f32(&p, &[2, 2], &[0.0; 4]).unwrap();
        assert!(
            read_points(&p)
                .unwrap_err()
                .to_string()
                .contains("expected [N, 3]")
        );

        let p = tmp("missing.npy");
        assert!(
            read_points(&p)
                .unwrap_err()
                .to_string()
                .contains("missing.npy")
        );

        let p = tmp("points.obj");
        assert!(
            read_points(&p)
                .unwrap_err()
                .to_string()
                .contains("unknown extension")
        );
    }
}
