//! Cars: sedan, hatchback, SUV, pickup.

use nalgebra::Rotation3;
use rand::{Rng, RngExt};
use std::f64::consts::PI;

use super::{Category, Spec, deg, rot_y, uni};
use crate::data::parts::{Hex, Part, Plate, Revolution, Superellipse, V};

pub(super) fn draw(rng: &mut impl Rng) -> Spec {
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
