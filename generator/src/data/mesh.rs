//! Mesh import: OBJ (`tobj`), PLY ASCII and binary (`ply-rs-bw`) and STL ASCII and binary
//! (`stl_io`), sampled uniformly by area to a point cloud and normalised like the procedural
//! data, so real shapes can stand in for them.

use std::path::{Path, PathBuf};

use rand::{Rng, RngExt};

use super::normalize::{ScaleMode, normalize};

/// A triangle mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[usize; 3]>,
}

/// Errors of mesh import.
#[derive(Debug, thiserror::Error)]
#[error("mesh {path}: {message}")]
pub struct MeshError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub message: String,
}

fn err(path: &Path, message: impl Into<String>) -> MeshError {
    MeshError {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Loads an OBJ, PLY or STL mesh (by extension) and checks it: at least one triangle, every
/// index in range, every coordinate finite, some area.
pub fn load(path: &Path) -> Result<Mesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let mesh = match ext.as_deref() {
        Some("obj") => load_obj(path)?,
        Some("ply") => load_ply(path)?,
        Some("stl") => load_stl(path)?,
        _ => return Err(err(path, "unknown extension: expected .obj, .ply or .stl")),
    };
    if mesh.triangles.is_empty() {
        return Err(err(path, "has no triangles"));
    }
    let n = mesh.vertices.len();
    if let Some(t) = mesh.triangles.iter().find(|t| t.iter().any(|&i| i >= n)) {
        return Err(err(
            path,
            format!("triangle {t:?} indexes past the {n} vertices"),
        ));
    }
    if let Some(v) = mesh
        .vertices
        .iter()
        .find(|v| v.iter().any(|c| !c.is_finite()))
    {
        return Err(err(path, format!("vertex {v:?} is not finite")));
    }
    if areas(&mesh).iter().sum::<f64>() <= 0.0 {
        return Err(err(path, "has zero surface area"));
    }
    Ok(mesh)
}

fn load_obj(path: &Path) -> Result<Mesh, MeshError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) =
        tobj::load_obj(path, &opts).map_err(|e| err(path, format!("not a valid OBJ file: {e}")))?;
    let mut mesh = Mesh::default();
    for m in models {
        let base = mesh.vertices.len();
        mesh.vertices.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64]),
        );
        mesh.triangles
            .extend(m.mesh.indices.chunks_exact(3).map(|c| {
                [
                    base + c[0] as usize,
                    base + c[1] as usize,
                    base + c[2] as usize,
                ]
            }));
    }
    Ok(mesh)
}

fn load_stl(path: &Path) -> Result<Mesh, MeshError> {
    let mut file = std::fs::File::open(path).map_err(|e| err(path, e.to_string()))?;
    let stl =
        stl_io::read_stl(&mut file).map_err(|e| err(path, format!("not a valid STL file: {e}")))?;
    Ok(Mesh {
        vertices: stl.vertices.iter().map(|v| v.0.map(|c| c as f64)).collect(),
        triangles: stl.faces.iter().map(|f| f.vertices).collect(),
    })
}

fn load_ply(path: &Path) -> Result<Mesh, MeshError> {
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{DefaultElement, Property};
    let file = std::fs::File::open(path).map_err(|e| err(path, e.to_string()))?;
    let mut reader = std::io::BufReader::new(file);
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut reader)
        .map_err(|e| err(path, format!("not a valid PLY file: {e}")))?;
    let scalar = |p: Option<&Property>| -> Option<f64> {
        match p? {
            Property::Float(v) => Some(*v as f64),
            Property::Double(v) => Some(*v),
            other => other.to_f32_lossy().map(f64::from),
        }
    };
    let vertices = ply
        .payload
        .get("vertex")
        .ok_or_else(|| err(path, "has no `vertex` element"))?
        .iter()
        .map(|v| {
            Some([
                scalar(v.get("x"))?,
                scalar(v.get("y"))?,
                scalar(v.get("z"))?,
            ])
        })
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| err(path, "a vertex lacks a numeric x, y or z"))?;
    let mut triangles = Vec::new();
    for face in ply.payload.get("face").map(Vec::as_slice).unwrap_or(&[]) {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"));
        let idx: Vec<i64> = match list {
            Some(Property::ListInt(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListUInt(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListShort(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListUShort(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListChar(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListUChar(v)) => v.iter().map(|&i| i as i64).collect(),
            _ => return Err(err(path, "a face lacks an integer `vertex_indices` list")),
        };
        if idx.len() < 3 || idx.iter().any(|&i| i < 0) {
            return Err(err(
                path,
                format!("face {idx:?} is not a polygon of valid indices"),
            ));
        }
        // Fan-triangulate polygons.
        for k in 1..idx.len() - 1 {
            triangles.push([idx[0] as usize, idx[k] as usize, idx[k + 1] as usize]);
        }
    }
    Ok(Mesh {
        vertices,
        triangles,
    })
}

fn areas(mesh: &Mesh) -> Vec<f64> {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let cx = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            0.5 * (cx[0] * cx[0] + cx[1] * cx[1] + cx[2] * cx[2]).sqrt()
        })
        .collect()
}

/// `n` points uniformly on the mesh surface (triangles by area, then uniform in the triangle).
pub fn sample(mesh: &Mesh, n: usize, rng: &mut impl Rng) -> Vec<[f32; 3]> {
    let a = areas(mesh);
    let mut cdf = Vec::with_capacity(a.len());
    let mut acc = 0.0;
    for v in &a {
        acc += v;
        cdf.push(acc);
    }
    (0..n)
        .map(|_| {
            let target = rng.random::<f64>() * acc;
            let t = cdf.partition_point(|&c| c < target).min(cdf.len() - 1);
            let [p, q, r] = mesh.triangles[t].map(|i| mesh.vertices[i]);
            let (mut u, mut v): (f64, f64) = (rng.random(), rng.random());
            if u + v > 1.0 {
                u = 1.0 - u;
                v = 1.0 - v;
            }
            std::array::from_fn(|k| (p[k] + u * (q[k] - p[k]) + v * (r[k] - p[k])) as f32)
        })
        .collect()
}

/// Loads `path`, samples `n` points with `seed` and normalises them with `mode`.
pub fn cloud(
    path: &Path,
    n: usize,
    seed: u64,
    mode: ScaleMode,
) -> Result<Vec<[f32; 3]>, MeshError> {
    let mesh = load(path)?;
    let mut rng = <rand::rngs::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    let mut pts = sample(&mesh, n, &mut rng);
    normalize(&mut pts, mode);
    Ok(pts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("gs-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A unit cube: 8 vertices, 12 triangles (faces ±x, ±y, ±z).
    fn cube() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let v: Vec<[f64; 3]> = (0..8)
            .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
            .collect();
        let quads = [
            [0, 2, 6, 4],
            [1, 5, 7, 3],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 1, 3, 2],
            [4, 6, 7, 5],
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (v, t)
    }

    fn write_obj(path: &Path) {
        let (v, t) = cube();
        let mut s = String::new();
        for p in &v {
            s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        for f in &t {
            s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
        }
        std::fs::write(path, s).unwrap();
    }

    fn write_ply_ascii(path: &Path) {
        let (v, t) = cube();
        let mut s = format!(
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            v.len(),
            t.len()
        );
        for p in &v {
            s += &format!("{} {} {}\n", p[0], p[1], p[2]);
        }
        for f in &t {
            s += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
        }
        std::fs::write(path, s).unwrap();
    }

    fn write_ply_binary(path: &Path) {
        let (v, t) = cube();
        let mut b = format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
            v.len(),
            t.len()
        )
        .into_bytes();
        for p in &v {
            for c in p {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        for f in &t {
            b.push(3);
            for &i in f {
                b.extend_from_slice(&(i as u32).to_le_bytes());
            }
        }
        std::fs::write(path, b).unwrap();
    }

    fn write_stl(path: &Path) {
        let (v, t) = cube();
        let tris: Vec<stl_io::Triangle> = t
            .iter()
            .map(|f| stl_io::Triangle {
                normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
                vertices: f.map(|i| stl_io::Vertex::new(v[i].map(|c| c as f32))),
            })
            .collect();
        let mut file = std::fs::File::create(path).unwrap();
        stl_io::write_stl(&mut file, tris.iter()).unwrap();
    }

    #[test]
    fn every_format_loads_the_same_cube() {
        let d = dir();
        type Writer = fn(&Path);
        let cases: [(&str, Writer); 4] = [
            ("cube.obj", write_obj),
            ("cube.ply", write_ply_ascii),
            ("cube_bin.ply", write_ply_binary),
            ("cube.stl", write_stl),
        ];
        for (name, write) in cases {
            let p = d.join(name);
            write(&p);
            let m = load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(m.triangles.len(), 12, "{name}");
            assert!((areas(&m).iter().sum::<f64>() - 6.0).abs() < 1e-6, "{name}");
        }
    }

    #[test]
    fn cube_sampling_is_uniform_per_face_chi_squared() {
        let (vertices, triangles) = cube();
        let mesh = Mesh {
            vertices,
            triangles,
        };
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(17);
        let n = 60_000;
        let pts = sample(&mesh, n, &mut rng);
        let mut counts = [0usize; 6];
        for p in &pts {
            let face = if p[0] == 0.0 {
                0
            } else if p[0] == 1.0 {
                1
            } else if p[1] == 0.0 {
                2
            } else if p[1] == 1.0 {
                3
            } else if p[2] == 0.0 {
                4
            } else {
                assert_eq!(p[2], 1.0, "point {p:?} is off the cube");
                5
            };
            counts[face] += 1;
        }
        let e = n as f64 / 6.0;
        let chi2: f64 = counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
        // 5 degrees of freedom: P(χ² > 20.5) = 0.001.
        assert!(chi2 < 20.5, "χ² = {chi2:.2}, counts {counts:?}");
        // And uniform within a face: the two triangles of face 0 get equal shares.
        let left = pts.iter().filter(|p| p[0] == 0.0 && p[1] > p[2]).count() as f64;
        let share = left / counts[0] as f64;
        assert!((share - 0.5).abs() < 0.03, "triangle share {share}");
    }

    #[test]
    fn malformed_meshes_give_errors_naming_the_file() {
        let d = dir();
        let cases: [(&str, &[u8], &str); 6] = [
            ("empty.obj", b"", "no triangles"),
            ("junk.ply", b"this is not a ply", "not a valid PLY"),
            (
                "badindex.obj",
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
                "badindex.obj",
            ),
            (
                "flat.obj",
                b"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n",
                "zero surface area",
            ),
            ("short.stl", b"solid x\nfacet normal 0 0 1\n", "short.stl"),
            ("cube.3ds", b"", "unknown extension"),
        ];
        for (name, bytes, needle) in cases {
            let p = d.join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = load(&p).expect_err(name).to_string();
            assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
        }
    }

    #[test]
    fn clouds_are_normalised_and_deterministic() {
        let d = dir();
        let p = d.join("norm.obj");
        write_obj(&p);
        let a = cloud(&p, 2048, 5, ScaleMode::ShapeBbox).unwrap();
        assert_eq!(a, cloud(&p, 2048, 5, ScaleMode::ShapeBbox).unwrap());
        let max = a.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!((max - 1.0).abs() < 0.01, "{max}");
    }
}
