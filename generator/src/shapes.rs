//! Built-in target formations in model units, sampled deterministically and evenly.
//!
//! Points come from Fibonacci lattices mapped through each surface's area measure, so any
//! count M gives an even spread with no randomness at all.

use genswarms_common::config::BuiltinShape;

const GOLDEN: f64 = 0.618_033_988_749_894_9;

/// Sphere radius (model units).
pub const SPHERE_RADIUS: f64 = 1.5;
/// Torus major radius (model units).
pub const TORUS_MAJOR: f64 = 1.5;
/// Torus minor radius (model units).
pub const TORUS_MINOR: f64 = 0.5;
/// Cube side (model units).
pub const CUBE_SIDE: f64 = 3.0;

/// `count` points of `shape`, model frame (Y up), centred at the origin.
pub fn sample(shape: BuiltinShape, count: usize) -> Vec<[f32; 3]> {
    match shape {
        BuiltinShape::Sphere => sphere(count),
        BuiltinShape::Torus => torus(count),
        BuiltinShape::Cube => cube(count),
    }
}

/// Fibonacci lattice: equal-area bands in y, golden-angle steps in azimuth.
fn sphere(count: usize) -> Vec<[f32; 3]> {
    (0..count)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
            let r = (1.0 - y * y).max(0.0).sqrt();
            let phi = std::f64::consts::TAU * ((i as f64 * GOLDEN).fract());
            [
                (SPHERE_RADIUS * r * phi.cos()) as f32,
                (SPHERE_RADIUS * y) as f32,
                (SPHERE_RADIUS * r * phi.sin()) as f32,
            ]
        })
        .collect()
}

/// Torus around the vertical (y) axis; the tube angle follows the area density R + r·cos v.
fn torus(count: usize) -> Vec<[f32; 3]> {
    let (big, small) = (TORUS_MAJOR, TORUS_MINOR);
    let tau = std::f64::consts::TAU;
    (0..count)
        .map(|i| {
            // A 2-D Fibonacci lattice: equal-area bands in v, golden-ratio steps in u.
            let a = (i as f64 * GOLDEN).fract();
            let b = (i as f64 + 0.5) / count as f64;
            let u = tau * a;
            // Invert F(v) = (R v + r sin v)/(2πR) = b by Newton's method (F is monotone).
            let target = b * tau * big;
            let mut v = tau * b;
            for _ in 0..30 {
                let f = big * v + small * v.sin() - target;
                let df = big + small * v.cos();
                v -= f / df;
            }
            let ring = big + small * v.cos();
            [
                (ring * u.cos()) as f32,
                (small * v.sin()) as f32,
                (ring * u.sin()) as f32,
            ]
        })
        .collect()
}

/// Cube surface: point i lies on face i mod 6, at a 2-D Fibonacci-lattice position inset by
/// half a spacing from the edges, so points of neighbouring faces do not crowd an edge.
fn cube(count: usize) -> Vec<[f32; 3]> {
    let h = CUBE_SIDE / 2.0;
    let per_face = count.div_ceil(6).max(1);
    let margin = 0.5 / (per_face as f64).sqrt();
    let inset = |v: f64| CUBE_SIDE * (margin + (1.0 - 2.0 * margin) * v) - h;
    (0..count)
        .map(|i| {
            let j = i / 6;
            let a = (j as f64 * GOLDEN).fract();
            let b = (j as f64 + 0.5) / per_face as f64;
            let (s, t) = (inset(a), inset(b));
            let p = match i % 6 {
                0 => [h, s, t],
                1 => [-h, s, t],
                2 => [s, h, t],
                3 => [s, -h, t],
                4 => [s, t, h],
                _ => [s, t, -h],
            };
            [p[0] as f32, p[1] as f32, p[2] as f32]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn min_spacing(pts: &[[f32; 3]]) -> f32 {
        let mut best = f32::INFINITY;
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let d: f32 = (0..3)
                    .map(|k| (pts[i][k] - pts[j][k]).powi(2))
                    .sum::<f32>()
                    .sqrt();
                best = best.min(d);
            }
        }
        best
    }

    #[test]
    fn points_lie_on_their_surfaces() {
        for p in sample(BuiltinShape::Sphere, 500) {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!((r - 1.5).abs() < 1e-5);
        }
        for p in sample(BuiltinShape::Torus, 500) {
            let ring = (p[0] * p[0] + p[2] * p[2]).sqrt() - 1.5;
            assert!(((ring * ring + p[1] * p[1]).sqrt() - 0.5).abs() < 1e-5);
        }
        for p in sample(BuiltinShape::Cube, 500) {
            let m = p.iter().fold(0.0f32, |a, v| a.max(v.abs()));
            assert!((m - 1.5).abs() < 1e-6);
        }
    }

    #[test]
    fn formations_of_2048_keep_drones_farther_apart_than_kappa() {
        // κ = 0.06 model units (2 m); an even formation must not create collisions itself.
        for shape in [
            BuiltinShape::Sphere,
            BuiltinShape::Torus,
            BuiltinShape::Cube,
        ] {
            let d = min_spacing(&sample(shape, 2048));
            assert!(d > 0.06, "{shape:?}: min spacing {d}");
        }
    }
}
