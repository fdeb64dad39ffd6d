//! Tests of the procedural data (issue 5's list).

use super::*;

fn all_specs(category: Category, count: u64) -> Vec<RawShape> {
    (0..count)
        .map(|i| raw_shape(category, Split::Train, i, DATA_SEED, 512))
        .collect()
}

#[test]
fn points_lie_on_the_surface_of_the_part_that_produced_them() {
    for category in Category::ALL {
        for shape in all_specs(category, 12) {
            for (p, &k) in shape.points.iter().zip(&shape.owner) {
                let d = shape.spec.parts[k].distance(&parts::V::new(p[0], p[1], p[2]));
                assert!(
                    d <= 1e-4,
                    "{category:?} {}: point {p:?} is {d} from part {k}",
                    shape.spec.variant
                );
            }
        }
    }
}

#[test]
fn no_point_lies_inside_another_part() {
    for category in Category::ALL {
        for shape in all_specs(category, 12) {
            for (p, &k) in shape.points.iter().zip(&shape.owner) {
                let v = parts::V::new(p[0], p[1], p[2]);
                for (j, part) in shape.spec.parts.iter().enumerate() {
                    assert!(
                        j == k || !part.contains(&v),
                        "{category:?}: point of part {k} inside part {j}"
                    );
                }
            }
        }
    }
}

#[test]
fn every_shape_gets_all_its_points() {
    for category in Category::ALL {
        for i in 0..40 {
            let s = raw_shape(category, Split::Test, i, DATA_SEED, POINTS);
            assert_eq!(
                s.points.len(),
                POINTS,
                "{category:?} #{i} ({})",
                s.spec.variant
            );
        }
    }
}

#[test]
fn shapes_are_deterministic_across_runs_and_thread_counts() {
    let sel = Selection {
        category: Category::Chair,
        split: Split::Val,
        first: 3,
        count: 6,
        seed: DATA_SEED,
        mode: ScaleMode::ShapeUnit,
    };
    let a = shapes(&sel, 1, &|_| {});
    let b = shapes(&sel, 3, &|_| {});
    assert_eq!(a, b);
    assert_eq!(
        a[0],
        shape(
            Category::Chair,
            Split::Val,
            3,
            DATA_SEED,
            ScaleMode::ShapeUnit
        )
    );
}

#[test]
fn normalised_shapes_have_zero_mean_and_shape_unit_or_bbox_scale() {
    for category in Category::ALL {
        let pts = shape(category, Split::Test, 0, DATA_SEED, ScaleMode::ShapeUnit);
        for k in 0..3 {
            let m = pts.iter().map(|p| p[k] as f64).sum::<f64>() / pts.len() as f64;
            assert!(m.abs() < 1e-5, "{category:?} axis {k}: mean {m}");
        }
        let spread = pts.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(
            (1.0..6.0).contains(&spread),
            "{category:?}: shape_unit spread {spread}"
        );
        let b = shape(category, Split::Test, 0, DATA_SEED, ScaleMode::ShapeBbox);
        let max = b.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!((max - 1.0).abs() < 1e-5, "{category:?}: bbox max {max}");
    }
}

#[test]
fn splits_are_disjoint() {
    for category in Category::ALL {
        let a = shape(category, Split::Train, 0, DATA_SEED, ScaleMode::ShapeUnit);
        let b = shape(category, Split::Val, 0, DATA_SEED, ScaleMode::ShapeUnit);
        let c = shape(category, Split::Test, 0, DATA_SEED, ScaleMode::ShapeUnit);
        assert!(a != b && b != c && a != c, "{category:?}");
        // And the parameters themselves differ, not only the sampling.
        let pa = raw_shape(category, Split::Train, 5, DATA_SEED, 8)
            .spec
            .params;
        let pt = raw_shape(category, Split::Test, 5, DATA_SEED, 8)
            .spec
            .params;
        assert_ne!(pa, pt, "{category:?}");
    }
}

#[test]
fn every_variant_and_the_parameter_ranges_are_exercised() {
    use std::collections::{BTreeMap, BTreeSet};
    let expected: [(Category, &[&str]); 5] = [
        (
            Category::Airplane,
            &["conventional", "t-tail", "twin-fin", "delta"],
        ),
        (Category::Car, &["sedan", "hatchback", "suv", "pickup"]),
        (
            Category::Chair,
            &[
                "legs-solid",
                "legs-framed",
                "legs-slats",
                "pedestal-solid",
                "pedestal-framed",
                "pedestal-slats",
            ],
        ),
        (
            Category::Table,
            &[
                "rect-legs",
                "rect-pedestal",
                "rect-trestle",
                "round-legs",
                "round-pedestal",
                "oval-legs",
                "oval-pedestal",
                "oval-trestle",
            ],
        ),
        (
            Category::Guitar,
            &["acoustic", "electric-single-cut", "electric-double-horn"],
        ),
    ];
    for (category, variants) in expected {
        let mut seen = BTreeSet::new();
        let mut ranges: BTreeMap<&str, (f64, f64)> = BTreeMap::new();
        for i in 0..300 {
            let spec = procedural::draw(
                category,
                &mut shape_rng(category, Split::Train, i, DATA_SEED),
            );
            seen.insert(spec.variant);
            for (name, v) in spec.params {
                let e = ranges
                    .entry(name)
                    .or_insert((f64::INFINITY, f64::NEG_INFINITY));
                e.0 = e.0.min(v);
                e.1 = e.1.max(v);
            }
        }
        for v in variants {
            assert!(seen.contains(v), "{category:?}: variant {v} never drawn");
        }
        for (name, (lo, hi)) in ranges {
            assert!(hi > lo, "{category:?}: {name} never varies ({lo})");
        }
    }
    // Spot-check the airplane ranges.
    let mut r = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..300 {
        let spec = procedural::draw(
            Category::Airplane,
            &mut shape_rng(Category::Airplane, Split::Train, i, DATA_SEED),
        );
        let v = spec
            .params
            .iter()
            .find(|p| p.0 == "fuselage_radius")
            .unwrap()
            .1;
        r = (r.0.min(v), r.1.max(v));
    }
    assert!(r.0 < 0.037 && r.1 > 0.068, "fuselage radius range {r:?}");
}
