//! Procedural shape families for the paper's five categories (airplane, car, chair, table,
//! guitar): each shape is a union of parametric [`Part`]s whose parameters are drawn from wide
//! ranges, with discrete variants, so a generative model has real variety to learn.
//!
//! Frame: Y up, lengths relative to the shape's length L = 1 (before normalisation). Airplanes
//! and cars point their nose to +z with their span along x; chairs face +z; guitars stand along
//! y with their top facing +z.

use std::f64::consts::PI;

use nalgebra::Rotation3;
use rand::{Rng, RngExt};

use super::parts::{Hex, Part, Plate, Revolution, Superellipse, V};

/// The paper's five categories.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Category {
    /// Airplanes: fuselage, swept wings, tail, engines.
    Airplane,
    /// Cars: sedan, hatchback, SUV, pickup.
    Car,
    /// Chairs: four legs or pedestal, backrests of three kinds.
    Chair,
    /// Tables: rectangular, round or oval tops on legs, pedestal or trestles.
    Table,
    /// Guitars: acoustic and electric bodies, neck and headstock.
    Guitar,
}

impl Category {
    /// Every category, in a fixed order.
    pub const ALL: [Category; 5] = [
        Category::Airplane,
        Category::Car,
        Category::Chair,
        Category::Table,
        Category::Guitar,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Category::Airplane => "airplane",
            Category::Car => "car",
            Category::Chair => "chair",
            Category::Table => "table",
            Category::Guitar => "guitar",
        }
    }

    /// The ShapeNet synset id (method-spec §3.1).
    pub fn synset(self) -> &'static str {
        match self {
            Category::Airplane => "02691156",
            Category::Car => "02958343",
            Category::Chair => "03001627",
            Category::Table => "04379243",
            Category::Guitar => "03467517",
        }
    }
}

/// A drawn shape: its parts and the parameters that made it (for manifests and tests).
#[derive(Debug, Clone)]
pub struct Spec {
    /// Category.
    pub category: Category,
    /// Discrete variant (`"t-tail"`, `"pickup"`, …).
    pub variant: &'static str,
    /// Named continuous parameters, in L units or degrees.
    pub params: Vec<(&'static str, f64)>,
    /// The parts.
    pub parts: Vec<Part>,
}

fn uni(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

fn rot_x(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&V::x_axis(), a)
}

fn rot_y(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&V::y_axis(), a)
}

/// Draws one shape of `category`.
pub fn draw(category: Category, rng: &mut impl Rng) -> Spec {
    match category {
        Category::Airplane => airplane(rng),
        Category::Car => car(rng),
        Category::Chair => chair(rng),
        Category::Table => table(rng),
        Category::Guitar => guitar(rng),
    }
}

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

fn airplane(rng: &mut impl Rng) -> Spec {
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

fn car(rng: &mut impl Rng) -> Spec {
    let variant = ["sedan", "hatchback", "suv", "pickup"][rng.random_range(0..4)];
    let suv = variant == "suv";
    let w = uni(rng, 0.40, 0.46);
    // H is the height of the lower body's top above the ground (the plate spans clearance..H).
    let h = if suv {
        uni(rng, 0.22, 0.28)
    } else {
        uni(rng, 0.18, 0.25)
    };
    let clearance = if suv {
        uni(rng, 0.07, 0.09)
    } else {
        uni(rng, 0.04, 0.06)
    };
    let hb = h - clearance;
    let roundness = uni(rng, 3.5, 8.0);
    let body_y = clearance + hb / 2.0;
    let rw = uni(rng, 0.07, 0.10);
    let ww = uni(rng, 0.05, 0.07);
    let axle = uni(rng, 0.29, 0.35);
    // Lower body: a rounded profile in the side (z, y) plane with wheel arches cut out,
    // extruded across the width.
    let side_view = rot_y(-PI / 2.0); // local x → +z, local y → +y, local z → −x
    let arch = rw + 0.015;
    let arches = [-axle, axle]
        .map(|z| Superellipse {
            cx: z,
            cy: rw - body_y,
            a: arch,
            b: arch,
            n: 2.0,
        })
        .to_vec();
    let mut parts = vec![Part::Plate(Plate::new(
        V::new(0.0, body_y, 0.0),
        side_view,
        vec![Superellipse {
            cx: 0.0,
            cy: 0.0,
            a: 0.5,
            b: hb / 2.0,
            n: roundness,
        }],
        arches,
        w / 2.0,
        None,
    ))];
    let top = clearance + hb;
    let hc = if suv {
        uni(rng, 0.13, 0.18)
    } else {
        uni(rng, 0.10, 0.15)
    };
    let rake = deg(uni(rng, 25.0, 45.0)); // windshield from horizontal
    let (z_back, z_front, rear_slope) = match variant {
        "sedan" => (
            uni(rng, -0.32, -0.22),
            uni(rng, 0.08, 0.18),
            deg(uni(rng, 30.0, 50.0)),
        ),
        "hatchback" => (
            uni(rng, -0.47, -0.42),
            uni(rng, 0.05, 0.15),
            deg(uni(rng, 55.0, 75.0)),
        ),
        "suv" => (
            uni(rng, -0.47, -0.44),
            uni(rng, 0.08, 0.16),
            deg(uni(rng, 75.0, 88.0)),
        ),
        _ => (
            uni(rng, -0.12, -0.04),
            uni(rng, 0.12, 0.2),
            deg(uni(rng, 80.0, 88.0)),
        ),
    };
    let (wb, wt) = (w * 0.46, w * 0.4);
    let zf_top = z_front - hc / rake.tan();
    let zb_top = z_back + hc / rear_slope.tan();
    let y0 = top - 0.01;
    parts.push(Part::Hex(Hex::new([
        V::new(-wb, y0, z_back),
        V::new(wb, y0, z_back),
        V::new(wb, y0, z_front),
        V::new(-wb, y0, z_front),
        V::new(-wt, top + hc, zb_top),
        V::new(wt, top + hc, zb_top),
        V::new(wt, top + hc, zf_top),
        V::new(-wt, top + hc, zf_top),
    ])));
    if variant == "pickup" {
        // An open bed behind the cabin: two side walls and a tailgate.
        let wall_h = uni(rng, 0.06, 0.1);
        let (z0, z1) = (-0.48, z_back - 0.01);
        for side in [-1.0, 1.0] {
            parts.push(Part::Hex(Hex::cuboid(
                V::new(
                    side * (w / 2.0 - 0.01),
                    top + wall_h / 2.0 - 0.01,
                    0.5 * (z0 + z1),
                ),
                V::new(0.01, wall_h / 2.0, 0.5 * (z1 - z0)),
                Rotation3::identity(),
            )));
        }
        parts.push(Part::Hex(Hex::cuboid(
            V::new(0.0, top + wall_h / 2.0 - 0.01, z0 + 0.01),
            V::new(w / 2.0, wall_h / 2.0, 0.01),
            Rotation3::identity(),
        )));
    }
    for z in [-axle, axle] {
        for side in [-1.0, 1.0] {
            let x_out = side * (w / 2.0 + 0.02);
            let x_in = side * (w / 2.0 + 0.02 - ww);
            parts.push(Part::Revolution(Revolution::cylinder(
                V::new(x_in, rw, z),
                V::new(x_out, rw, z),
                rw,
            )));
        }
    }
    Spec {
        category: Category::Car,
        variant,
        params: vec![
            ("width", w),
            ("body_height", h),
            ("cabin_height", hc),
            ("windshield_rake_deg", rake.to_degrees()),
            ("wheel_radius", rw),
            ("roundness", roundness),
        ],
        parts,
    }
}

fn chair(rng: &mut impl Rng) -> Spec {
    let base = if rng.random_range(0..4) == 0 {
        "pedestal"
    } else {
        "legs"
    };
    let back = ["solid", "framed", "slats"][rng.random_range(0..3)];
    let variant: &'static str = match (base, back) {
        ("pedestal", "solid") => "pedestal-solid",
        ("pedestal", "framed") => "pedestal-framed",
        ("pedestal", _) => "pedestal-slats",
        (_, "solid") => "legs-solid",
        (_, "framed") => "legs-framed",
        _ => "legs-slats",
    };
    let w = uni(rng, 0.40, 0.55);
    let d = uni(rng, 0.40, 0.52);
    let ts = uni(rng, 0.03, 0.08);
    let hs = uni(rng, 0.40, 0.50);
    let mut parts = vec![Part::Hex(Hex::cuboid(
        V::new(0.0, hs - ts / 2.0, 0.0),
        V::new(w / 2.0, ts / 2.0, d / 2.0),
        Rotation3::identity(),
    ))];
    let leg = uni(rng, 0.025, 0.05);
    let splay = deg(uni(rng, 0.0, 10.0));
    let mut stretchers = false;
    if base == "legs" {
        let round = rng.random_bool(0.3);
        let inset = leg;
        let y_top = hs - ts + 0.005;
        let legs: Vec<(V, V)> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .map(|&(sx, sz)| {
                let topp = V::new(sx * (w / 2.0 - inset), y_top, sz * (d / 2.0 - inset));
                let out = y_top * splay.tan();
                let bottom = V::new(topp.x + sx * out, 0.0, topp.z + sz * out);
                (bottom, topp)
            })
            .collect();
        for (b, t) in &legs {
            parts.push(if round {
                Part::Revolution(Revolution::cylinder(*b, *t, leg / 2.0))
            } else {
                Part::Hex(Hex::bar(*b, *t, V::x(), leg / 2.0, leg / 2.0))
            });
        }
        stretchers = rng.random_bool(0.4);
        if stretchers {
            let f = uni(rng, 0.25, 0.45);
            let at = |(b, t): &(V, V)| b + (t - b) * f;
            for k in 0..4 {
                let (a, b) = (at(&legs[k]), at(&legs[(k + 1) % 4]));
                parts.push(Part::Hex(Hex::bar(a, b, V::y(), leg * 0.3, leg * 0.3)));
            }
        }
    } else {
        let col = uni(rng, 0.025, 0.04);
        parts.push(Part::Revolution(Revolution::cylinder(
            V::new(0.0, 0.06, 0.0),
            V::new(0.0, hs - ts + 0.005, 0.0),
            col,
        )));
        let arm = uni(rng, 0.25, 0.32);
        for k in 0..5 {
            let a = 2.0 * PI * k as f64 / 5.0;
            let tip = V::new(arm * a.cos(), 0.02, arm * a.sin());
            parts.push(Part::Hex(Hex::bar(
                V::new(0.0, 0.06, 0.0),
                tip,
                V::y(),
                0.02,
                0.018,
            )));
        }
    }
    // Backrest, tilted back about the rear edge of the seat.
    let tilt = deg(uni(rng, 0.0, 20.0));
    let hb = uni(rng, 0.35, 0.55);
    let tb = uni(rng, 0.025, 0.05);
    let z_back = -d / 2.0 + tb / 2.0;
    let up = V::new(0.0, tilt.cos(), -tilt.sin());
    let base_pt = V::new(0.0, hs - 0.005, z_back);
    let tilted = rot_x(-tilt);
    let board = |x: f64, half_w: f64, y0: f64, y1: f64| {
        Part::Hex(Hex::cuboid(
            base_pt + V::new(x, 0.0, 0.0) + up * (0.5 * (y0 + y1)),
            V::new(half_w, 0.5 * (y1 - y0), tb / 2.0),
            tilted,
        ))
    };
    match back {
        "solid" => parts.push(board(0.0, w / 2.0, 0.0, hb)),
        _ => {
            let post = uni(rng, 0.02, 0.035);
            for side in [-1.0, 1.0] {
                parts.push(board(side * (w / 2.0 - post), post, 0.0, hb));
            }
            let rail = uni(rng, 0.04, 0.09);
            parts.push(board(0.0, w / 2.0, hb - rail, hb));
            if back == "framed" {
                if rng.random_bool(0.5) {
                    parts.push(board(
                        0.0,
                        w / 2.0 - post,
                        0.45 * hb,
                        0.45 * hb + rail * 0.6,
                    ));
                }
            } else {
                let n = rng.random_range(3..=6);
                let inner = w / 2.0 - 2.0 * post;
                let slat = (2.0 * inner / n as f64) * uni(rng, 0.25, 0.45);
                for k in 0..n {
                    let x = -inner + (k as f64 + 0.5) * 2.0 * inner / n as f64;
                    parts.push(board(x, slat / 2.0, 0.05, hb - rail + 0.005));
                }
            }
        }
    }
    let arms = rng.random_bool(0.35);
    if arms {
        let ha = uni(rng, 0.18, 0.25);
        for side in [-1.0, 1.0] {
            let x = side * (w / 2.0 + 0.02);
            parts.push(Part::Hex(Hex::cuboid(
                V::new(x, hs + ha, 0.0),
                V::new(0.025, 0.015, d / 2.0 - 0.02),
                Rotation3::identity(),
            )));
            parts.push(Part::Hex(Hex::bar(
                V::new(x, hs - 0.01, d / 2.0 - 0.05),
                V::new(x, hs + ha, d / 2.0 - 0.05),
                V::x(),
                0.015,
                0.015,
            )));
        }
    }
    Spec {
        category: Category::Chair,
        variant,
        params: vec![
            ("seat_width", w),
            ("seat_depth", d),
            ("seat_height", hs),
            (
                "leg_splay_deg",
                if base == "legs" {
                    splay.to_degrees()
                } else {
                    0.0
                },
            ),
            ("back_tilt_deg", tilt.to_degrees()),
            ("back_height", hb),
            ("armrests", arms as u8 as f64),
            ("stretchers", stretchers as u8 as f64),
        ],
        parts,
    }
}

fn table(rng: &mut impl Rng) -> Spec {
    let top_kind = ["rect", "round", "oval"][rng.random_range(0..3)];
    let support = ["legs", "legs", "pedestal", "trestle"][rng.random_range(0..4)];
    let support = if top_kind == "round" && support == "trestle" {
        "pedestal"
    } else {
        support
    };
    let variant: &'static str = match (top_kind, support) {
        ("rect", "legs") => "rect-legs",
        ("rect", "pedestal") => "rect-pedestal",
        ("rect", _) => "rect-trestle",
        ("round", "legs") => "round-legs",
        ("round", _) => "round-pedestal",
        ("oval", "legs") => "oval-legs",
        ("oval", "pedestal") => "oval-pedestal",
        _ => "oval-trestle",
    };
    let ht = uni(rng, 0.65, 0.8);
    let tt = uni(rng, 0.025, 0.06);
    let (len, wid) = match top_kind {
        "round" => {
            let r = uni(rng, 0.35, 0.6);
            (2.0 * r, 2.0 * r)
        }
        _ => (uni(rng, 0.8, 1.6), uni(rng, 0.5, 0.9)),
    };
    let mut parts = Vec::new();
    let top_y = ht - tt / 2.0;
    match top_kind {
        "rect" => parts.push(Part::Hex(Hex::cuboid(
            V::new(0.0, top_y, 0.0),
            V::new(len / 2.0, tt / 2.0, wid / 2.0),
            Rotation3::identity(),
        ))),
        "round" => parts.push(Part::Revolution(Revolution::cylinder(
            V::new(0.0, ht - tt, 0.0),
            V::new(0.0, ht, 0.0),
            len / 2.0,
        ))),
        _ => parts.push(Part::Plate(Plate::new(
            V::new(0.0, top_y, 0.0),
            rot_x(-PI / 2.0), // local z → +y: the plate lies flat
            vec![Superellipse {
                cx: 0.0,
                cy: 0.0,
                a: len / 2.0,
                b: wid / 2.0,
                n: uni(rng, 2.0, 2.6),
            }],
            vec![],
            tt / 2.0,
            None,
        ))),
    }
    let leg = uni(rng, 0.03, 0.07);
    let under = ht - tt + 0.005;
    let mut apron = false;
    let mut shelf = false;
    match support {
        "legs" => {
            let round_legs = rng.random_bool(0.4);
            let corners: Vec<(f64, f64)> = if top_kind == "rect" {
                let (ix, iz) = (len / 2.0 - leg, wid / 2.0 - leg);
                vec![(-ix, -iz), (ix, -iz), (ix, iz), (-ix, iz)]
            } else {
                let (a, b) = (len / 2.0 * 0.7, wid / 2.0 * 0.7);
                (0..4)
                    .map(|k| {
                        let t = PI / 4.0 + k as f64 * PI / 2.0;
                        (a * t.cos(), b * t.sin())
                    })
                    .collect()
            };
            for &(x, z) in &corners {
                let (b, t) = (V::new(x, 0.0, z), V::new(x, under, z));
                parts.push(if round_legs {
                    Part::Revolution(Revolution::cylinder(b, t, leg / 2.0))
                } else {
                    Part::Hex(Hex::bar(b, t, V::x(), leg / 2.0, leg / 2.0))
                });
            }
            if top_kind != "round" && rng.random_bool(0.5) {
                apron = true;
                let h = uni(rng, 0.06, 0.1);
                for k in 0..4 {
                    let (a, b) = (corners[k], corners[(k + 1) % 4]);
                    let (pa, pb) = (
                        V::new(a.0, under - h / 2.0, a.1),
                        V::new(b.0, under - h / 2.0, b.1),
                    );
                    parts.push(Part::Hex(Hex::bar(pa, pb, V::y(), h / 2.0, 0.01)));
                }
            }
            if rng.random_bool(0.3) {
                shelf = true;
                let y = uni(rng, 0.15, 0.3);
                let (sx, sz) = if top_kind == "rect" {
                    (len / 2.0 - leg, wid / 2.0 - leg)
                } else {
                    (len * 0.25, wid * 0.25)
                };
                parts.push(Part::Hex(Hex::cuboid(
                    V::new(0.0, y, 0.0),
                    V::new(sx, 0.012, sz),
                    Rotation3::identity(),
                )));
            }
        }
        "pedestal" => {
            let col = uni(rng, 0.04, 0.09);
            parts.push(Part::Revolution(Revolution::cylinder(
                V::new(0.0, 0.03, 0.0),
                V::new(0.0, under, 0.0),
                col,
            )));
            if rng.random_bool(0.5) {
                parts.push(Part::Revolution(Revolution::cylinder(
                    V::zeros(),
                    V::new(0.0, 0.03, 0.0),
                    uni(rng, 0.2, 0.3),
                )));
            } else {
                let foot = uni(rng, 0.22, 0.35);
                for k in 0..4 {
                    let a = PI / 4.0 + k as f64 * PI / 2.0;
                    parts.push(Part::Hex(Hex::bar(
                        V::new(0.0, 0.02, 0.0),
                        V::new(foot * a.cos(), 0.02, foot * a.sin()),
                        V::y(),
                        0.025,
                        0.02,
                    )));
                }
            }
        }
        _ => {
            // Trestles: an A-frame at each end and a stretcher between them.
            let x_end = len / 2.0 - 0.12;
            let spread = wid / 2.0 * 0.7;
            for sx in [-1.0, 1.0] {
                let x = sx * x_end;
                let apex = V::new(x, under, 0.0);
                for sz in [-1.0, 1.0] {
                    parts.push(Part::Hex(Hex::bar(
                        V::new(x, 0.03, sz * spread),
                        apex,
                        V::x(),
                        0.025,
                        leg / 2.0,
                    )));
                }
                parts.push(Part::Hex(Hex::bar(
                    V::new(x, 0.015, -spread - 0.04),
                    V::new(x, 0.015, spread + 0.04),
                    V::y(),
                    0.015,
                    0.03,
                )));
            }
            parts.push(Part::Hex(Hex::bar(
                V::new(-x_end, 0.3, 0.0),
                V::new(x_end, 0.3, 0.0),
                V::y(),
                0.03,
                0.02,
            )));
        }
    }
    Spec {
        category: Category::Table,
        variant,
        params: vec![
            ("height", ht),
            ("top_length", len),
            ("top_width", wid),
            ("top_thickness", tt),
            ("apron", apron as u8 as f64),
            ("shelf", shelf as u8 as f64),
        ],
        parts,
    }
}

fn guitar(rng: &mut impl Rng) -> Spec {
    let electric = rng.random_bool(0.45);
    let double_horn = electric && rng.random_bool(0.5);
    let body_len = if electric {
        uni(rng, 0.40, 0.47)
    } else {
        uni(rng, 0.46, 0.54)
    };
    let lower = uni(rng, 0.16, 0.21);
    let n = uni(rng, 2.0, 2.6);
    let thickness = if electric {
        uni(rng, 0.02, 0.05)
    } else {
        uni(rng, 0.08, 0.12)
    };
    let lower_bout = Superellipse {
        cx: 0.0,
        cy: 0.32 * body_len,
        a: lower,
        b: 0.33 * body_len,
        n,
    };
    let mut union = vec![lower_bout];
    let mut minus = Vec::new();
    let mut cutaway = false;
    let mut hole = None;
    let variant = if double_horn {
        // Two horns reaching up either side of the neck, the bass horn longer.
        for (side, reach) in [(-1.0, uni(rng, 0.9, 1.0)), (1.0, uni(rng, 0.75, 0.88))] {
            union.push(Superellipse {
                cx: side * lower * 0.55,
                cy: body_len * reach * 0.72,
                a: lower * 0.32,
                b: body_len * 0.28,
                n: 2.0,
            });
        }
        "electric-double-horn"
    } else {
        let upper = lower * uni(rng, 0.65, 0.8);
        union.push(Superellipse {
            cx: 0.0,
            cy: 0.76 * body_len,
            a: upper,
            b: 0.24 * body_len,
            n,
        });
        cutaway = rng.random_bool(if electric { 0.6 } else { 0.3 });
        if cutaway {
            minus.push(Superellipse {
                cx: upper * 0.95,
                cy: 0.95 * body_len,
                a: upper * 0.6,
                b: body_len * 0.2,
                n: 2.0,
            });
        }
        if !electric && rng.random_bool(0.85) {
            hole = Some((0.0, 0.62 * body_len, uni(rng, 0.035, 0.05)));
        }
        if electric {
            "electric-single-cut"
        } else {
            "acoustic"
        }
    };
    let mut parts = vec![Part::Plate(Plate::new(
        V::zeros(),
        Rotation3::identity(),
        union,
        minus,
        thickness / 2.0,
        hole,
    ))];
    let neck_len = uni(rng, 0.30, 0.36);
    let neck_w = uni(rng, 0.04, 0.055);
    let neck_t = 0.025;
    let z = thickness / 2.0 - neck_t / 2.0 + 0.004;
    // The neck starts inside the body: between the horns of a double-horn body, that is the
    // top of the lower bout.
    let neck_root = if double_horn {
        0.6 * body_len
    } else {
        0.9 * body_len
    };
    let (n0, n1) = (
        V::new(0.0, neck_root, z),
        V::new(0.0, body_len + neck_len, z),
    );
    parts.push(Part::Hex(Hex::bar(
        n0,
        n1,
        V::x(),
        neck_w / 2.0,
        neck_t / 2.0,
    )));
    let head_len = uni(rng, 0.13, 0.18);
    let head_angle = deg(if electric {
        uni(rng, 0.0, 8.0)
    } else {
        uni(rng, 8.0, 15.0)
    });
    let head_end = n1
        + V::new(
            0.0,
            head_len * head_angle.cos(),
            -head_len * head_angle.sin(),
        );
    parts.push(Part::Hex(Hex::bar(
        n1 - V::new(0.0, 0.01, 0.0),
        head_end,
        V::x(),
        uni(rng, 0.035, 0.045),
        0.008,
    )));
    Spec {
        category: Category::Guitar,
        variant,
        params: vec![
            ("body_length", body_len),
            ("lower_bout", lower),
            ("thickness", thickness),
            ("neck_length", neck_len),
            ("headstock_deg", head_angle.to_degrees()),
            ("cutaway", cutaway as u8 as f64),
            ("sound_hole", hole.is_some() as u8 as f64),
        ],
        parts,
    }
}
