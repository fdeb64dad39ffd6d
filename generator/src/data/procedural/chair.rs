//! Chairs: four legs or pedestal, backrests of three kinds.

use nalgebra::Rotation3;
use rand::{Rng, RngExt};
use std::f64::consts::PI;

use super::{Category, Spec, deg, rot_x, uni};
use crate::data::parts::{Hex, Part, Revolution, V};

pub(super) fn draw(rng: &mut impl Rng) -> Spec {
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
