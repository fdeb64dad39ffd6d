//! Tables: rectangular, round or oval tops on legs, pedestal or trestles.

use nalgebra::Rotation3;
use rand::{Rng, RngExt};
use std::f64::consts::PI;

use super::{Category, Spec, rot_x, uni};
use crate::data::parts::{Hex, Part, Plate, Revolution, Superellipse, V};

pub(super) fn draw(rng: &mut impl Rng) -> Spec {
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
