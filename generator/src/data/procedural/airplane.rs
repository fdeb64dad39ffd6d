//! Airplanes: fuselage, swept wings, tail, engines.

use nalgebra::Rotation3;
use rand::{Rng, RngExt};

use super::{Category, Spec, deg, uni};
use crate::data::parts::{Hex, Part, Revolution, V};

/// A swept, tapered, dihedral panel (wing, tailplane, or a fin when `vertical`).
///
/// The root section is at `root` (its leading edge), chord along −z; the panel extends by
/// `half_span` along +x·`side` (or +y for a fin), its leading edge swept back by `sweep`.
#[allow(clippy::too_many_arguments)] // the panel's planform, one argument each
fn panel(
    root: V,
    chord_root: f64,
    taper: f64,
    half_span: f64,
    sweep: f64,
    dihedral: f64,
    thickness_ratio: f64,
    side: f64,
    vertical: bool,
) -> Part {
    let chord_tip = chord_root * taper;
    let (tr, tt) = (thickness_ratio * chord_root, thickness_ratio * chord_tip);
    let back = half_span * sweep.tan();
    let section = |le: V, chord: f64, t: f64| -> [V; 4] {
        // LE bottom, TE bottom, TE top, LE top (thickness across y, or across x for a fin).
        let te = le - V::new(0.0, 0.0, chord);
        let d = if vertical {
            V::new(t / 2.0, 0.0, 0.0)
        } else {
            V::new(0.0, t / 2.0, 0.0)
        };
        [le - d, te - d, te + d, le + d]
    };
    let tip_le = if vertical {
        root + V::new(0.0, half_span, -back)
    } else {
        root + V::new(side * half_span, half_span * dihedral.tan(), -back)
    };
    let a = section(root, chord_root, tr);
    let b = section(tip_le, chord_tip, tt);
    Part::Hex(Hex::new([a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]))
}

pub(super) fn draw(rng: &mut impl Rng) -> Spec {
    let variant = match rng.random_range(0..10) {
        0..=4 => "conventional",
        5 | 6 => "t-tail",
        7 => "twin-fin",
        _ => "delta",
    };
    let r = uni(rng, 0.035, 0.07);
    let nose = uni(rng, 0.08, 0.16);
    let tail = uni(rng, 0.18, 0.3);
    let r_tail = r * uni(rng, 0.15, 0.35);
    let mut profile = vec![(-0.5, r_tail), (-0.5 + tail, r)];
    let nose_start = 0.5 - nose;
    profile.push((nose_start, r));
    for k in 1..=12 {
        let f = k as f64 / 12.0;
        let s = nose_start + f * nose;
        profile.push((s, r * (1.0 - f * f).max(0.0).sqrt()));
    }
    let mut parts = vec![Part::Revolution(Revolution::new(
        V::zeros(),
        Rotation3::identity(),
        profile,
        (true, false),
    ))];
    let mount = rng.random_range(0..3); // 0 low, 1 mid, 2 high
    let y_wing = (mount as f64 - 1.0) * 0.6 * r;
    let delta = variant == "delta";
    let (span, chord, taper, sweep, dihedral, z_le) = if delta {
        (
            uni(rng, 0.6, 0.9),
            uni(rng, 0.45, 0.65),
            uni(rng, 0.03, 0.1),
            deg(uni(rng, 50.0, 65.0)),
            deg(uni(rng, -3.0, 3.0)),
            uni(rng, 0.12, 0.25),
        )
    } else {
        (
            uni(rng, 0.8, 1.3),
            uni(rng, 0.12, 0.25),
            uni(rng, 0.2, 0.6),
            deg(uni(rng, 0.0, 40.0)),
            deg(uni(rng, -5.0, 8.0)),
            uni(rng, 0.02, 0.2),
        )
    };
    let tc = uni(rng, 0.08, 0.14);
    for side in [-1.0, 1.0] {
        parts.push(panel(
            V::new(0.0, y_wing, z_le),
            chord,
            taper,
            span / 2.0,
            sweep,
            dihedral,
            tc,
            side,
            false,
        ));
    }
    // Fin(s) and tailplane.
    let fin_h = uni(rng, 0.10, 0.22);
    let fin_chord = uni(rng, 0.12, 0.22);
    let fin_sweep = deg(uni(rng, 20.0, 50.0));
    let fin_taper = uni(rng, 0.3, 0.6);
    let fin_le = -0.5 + fin_chord + 0.01;
    let tail_span = span * uni(rng, 0.25, 0.45);
    let tail_chord = uni(rng, 0.08, 0.14);
    let tail_sweep = deg(uni(rng, 15.0, 35.0));
    if variant != "twin-fin" {
        parts.push(panel(
            V::new(0.0, 0.3 * r, fin_le),
            fin_chord,
            fin_taper,
            fin_h + 0.7 * r,
            fin_sweep,
            0.0,
            0.1,
            1.0,
            true,
        ));
    }
    if !delta {
        let (y_t, z_t) = if variant == "t-tail" {
            let top = 0.3 * r + fin_h + 0.7 * r;
            (top - 0.01, fin_le - (fin_h + 0.7 * r) * fin_sweep.tan())
        } else {
            (0.0, -0.5 + tail_chord + 0.02)
        };
        let chord_t = if variant == "t-tail" {
            tail_chord.min(fin_chord * fin_taper * 1.2)
        } else {
            tail_chord
        };
        for side in [-1.0, 1.0] {
            parts.push(panel(
                V::new(0.0, y_t, z_t),
                chord_t,
                uni(rng, 0.4, 0.7),
                tail_span / 2.0,
                tail_sweep,
                deg(uni(rng, 0.0, 6.0)),
                0.1,
                side,
                false,
            ));
        }
        if variant == "twin-fin" {
            for side in [-1.0, 1.0] {
                let x = side * tail_span / 2.0 * 0.85;
                parts.push(panel(
                    V::new(x, -0.01, -0.5 + tail_chord + 0.015),
                    tail_chord * 0.9,
                    fin_taper,
                    fin_h * 0.7,
                    fin_sweep,
                    0.0,
                    0.1,
                    1.0,
                    true,
                ));
            }
        }
    }
    // Engines under the wings.
    let engines = if delta {
        [0, 0, 2][rng.random_range(0..3)]
    } else {
        [0, 2, 2, 4][rng.random_range(0..4)]
    };
    let rn = uni(rng, 0.025, 0.045);
    let ln = uni(rng, 0.12, 0.2);
    let stations: &[f64] = match engines {
        2 => &[0.22],
        4 => &[0.2, 0.36],
        _ => &[],
    };
    for &f in stations {
        for side in [-1.0, 1.0] {
            let h = f * span;
            let le = z_le - h * sweep.tan();
            let y = y_wing + h * dihedral.tan() - tc * chord * 0.4 - 0.85 * rn;
            let front = le + 0.35 * ln;
            parts.push(Part::Revolution(Revolution::new(
                V::new(side * h, y, front - ln),
                Rotation3::identity(),
                vec![
                    (0.0, 0.6 * rn),
                    (0.25 * ln, rn),
                    (0.85 * ln, rn),
                    (ln, 0.85 * rn),
                ],
                (true, true),
            )));
        }
    }
    Spec {
        category: Category::Airplane,
        variant,
        params: vec![
            ("fuselage_radius", r),
            ("wing_span", span),
            ("root_chord", chord),
            ("taper", taper),
            ("sweep_deg", sweep.to_degrees()),
            ("dihedral_deg", dihedral.to_degrees()),
            ("wing_mount", mount as f64),
            ("fin_height", fin_h),
            ("fin_sweep_deg", fin_sweep.to_degrees()),
            ("tail_span_ratio", tail_span / span),
            ("engines", engines as f64),
        ],
        parts,
    }
}
