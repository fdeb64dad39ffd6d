//! Procedural shape families for the paper's five categories (airplane, car, chair, table,
//! guitar): each shape is a union of parametric [`Part`]s whose parameters are drawn from wide
//! ranges, with discrete variants, so a generative model has real variety to learn.
//!
//! Frame: Y up, lengths relative to the shape's length L = 1 (before normalisation). Airplanes
//! and cars point their nose to +z with their span along x; chairs face +z; guitars stand along
//! y with their top facing +z.
//!
//! Each family is a module whose one `draw` lists the shape's parts in order. Those functions
//! are long on purpose: a part's parameters depend on the parts drawn before it (a wing's root
//! sits on the fuselage, a backrest on the seat), and splitting a family would scatter those
//! links across functions.

use std::f64::consts::PI;

use nalgebra::Rotation3;
use rand::{Rng, RngExt};

use super::parts::{Part, V};

mod airplane;
mod car;
mod chair;
mod guitar;
mod table;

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

    /// The ShapeNet synset id (docs/method.md §3.1).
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
        Category::Airplane => airplane::draw(rng),
        Category::Car => car::draw(rng),
        Category::Chair => chair::draw(rng),
        Category::Table => table::draw(rng),
        Category::Guitar => guitar::draw(rng),
    }
}
