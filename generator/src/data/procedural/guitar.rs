//! Guitars: acoustic and electric bodies, neck and headstock.

use nalgebra::Rotation3;
use rand::{Rng, RngExt};

use super::{Category, Spec, deg, uni};
use crate::data::parts::{Hex, Part, Plate, Superellipse, V};

pub(super) fn draw(rng: &mut impl Rng) -> Spec {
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
