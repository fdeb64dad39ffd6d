//! `[field]`: where the generator's velocity field comes from, as one enum: a built-in shape,
//! a target point file, or categories sampled from a model. Each source carries only the
//! settings it uses, so a setting a show would ignore cannot be written at all.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{bad, check_optimal_assignment_size};
use crate::error::Result;

/// Built-in target formations, in model units (centred at the origin).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BuiltinShape {
    /// Sphere surface of radius 1.5 (50 m at the paper scale).
    Sphere,
    /// Torus with major radius 1.5 and minor radius 0.5, around the vertical axis.
    Torus,
    /// Surface of a cube of side 3.
    Cube,
}

impl BuiltinShape {
    /// Lower-case name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BuiltinShape::Sphere => "sphere",
            BuiltinShape::Torus => "torus",
            BuiltinShape::Cube => "cube",
        }
    }
}

/// Coordinate frame of a point file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// Model units, model axes (Y up), as written by `generator dataset` and the model.
    Model,
    /// Show frame: metres, Z up (docs/formats.md §1).
    Show,
}

/// How drones are paired with target points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Assignment {
    /// Minimum total squared distance (an exact linear assignment).
    Optimal,
    /// Drone i flies to target point i.
    Index,
}

/// What the generative model was trained to predict (docs/method.md §4.1, §7.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Conditional flow matching: a velocity field (Gen-Swarms; default).
    #[default]
    Cfm,
    /// DPM's DDPM: the noise of x_t, sampled with DPM's stochastic update (the Diffusion
    /// baseline).
    Diffusion,
}

impl Objective {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Cfm => "cfm",
            Objective::Diffusion => "diffusion",
        }
    }
}

/// How a drone approaches its target point (when the field flies to a target).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Approach {
    /// The CFM conditional field: lands on the target at t = 0 (default).
    #[default]
    Cfm,
    /// Goal-directed: prefer (goal − x), unit gain, capped at `orca.max_speed` (the CFM+ORCA
    /// baseline of docs/method.md §7.3; it closes about 63% of the gap in one unit of time).
    Goal,
}

/// The source of the velocity field (`[field] source = "shape" | "target" | "category"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "lowercase")]
pub enum FieldSource {
    /// Fly to a built-in formation with the CFM field toward it (default: a sphere).
    Shape(ShapeField),
    /// Fly to the points of a file.
    Target(TargetFile),
    /// Sample categories from the Gen-Swarms network (or the Diffusion baseline's).
    Category(CategoryField),
}

/// A flight to a built-in formation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShapeField {
    /// The formation.
    pub shape: BuiltinShape,
    /// Pairing of drones and target points.
    pub assignment: Assignment,
    /// How drones approach their target points.
    pub approach: Approach,
}

impl Default for ShapeField {
    fn default() -> Self {
        Self {
            shape: BuiltinShape::Sphere,
            assignment: Assignment::Optimal,
            approach: Approach::Cfm,
        }
    }
}

/// A flight to the points of a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetFile {
    /// The point file (.npy float32/float64 [N, 3] or CSV x,y,z). A .npy [E, N, 3] holds one
    /// target per episode: episode e flies to cloud e.
    pub path: PathBuf,
    /// Frame of the file.
    #[serde(default = "model_frame")]
    pub frame: Frame,
    /// Pairing of drones and target points.
    #[serde(default = "optimal")]
    pub assignment: Assignment,
    /// How drones approach their target points.
    #[serde(default)]
    pub approach: Approach,
}

fn model_frame() -> Frame {
    Frame::Model
}

fn optimal() -> Assignment {
    Assignment::Optimal
}

impl TargetFile {
    /// A flight to `path` (model frame, optimal pairing, the CFM approach).
    pub fn new(path: PathBuf) -> Self {
        Self {
            path,
            frame: Frame::Model,
            assignment: Assignment::Optimal,
            approach: Approach::Cfm,
        }
    }
}

/// Categories sampled from a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CategoryField {
    /// The category (`airplane`, `car`, `chair`, `table`, `guitar` with the bundled model).
    /// Several, separated by commas, take turns: episode e samples the (e mod n)-th, so a run
    /// in transition mode is one continuous show of several shapes.
    pub category: String,
    /// Model folder (`model.toml` + `model.safetensors`); default: the bundled model of
    /// `objective`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// What the model predicts; the generator checks it against the model it loads.
    #[serde(default)]
    pub objective: Objective,
}

impl CategoryField {
    /// `category` sampled from the bundled CFM model.
    pub fn named(category: &str) -> Self {
        Self {
            category: category.to_string(),
            model: None,
            objective: Objective::Cfm,
        }
    }

    /// The categories, in turn order.
    pub fn categories(&self) -> Vec<&str> {
        self.category.split(',').map(str::trim).collect()
    }
}

impl Default for FieldSource {
    fn default() -> Self {
        FieldSource::Shape(ShapeField::default())
    }
}

impl FieldSource {
    /// The categories the show samples, in turn order (empty for a target flight).
    pub fn categories(&self) -> Vec<&str> {
        match self {
            FieldSource::Category(c) => c.categories(),
            _ => Vec::new(),
        }
    }

    /// The category episode `episode` samples, if the show samples any.
    pub fn category_of(&self, episode: u64) -> Option<&str> {
        let all = self.categories();
        (!all.is_empty()).then(|| all[(episode % all.len() as u64) as usize])
    }

    /// The sampled categories' settings, for a category show.
    pub fn category(&self) -> Option<&CategoryField> {
        match self {
            FieldSource::Category(c) => Some(c),
            _ => None,
        }
    }

    /// The pairing and approach of a target flight (built-in shape or file).
    pub fn flight(&self) -> Option<(Assignment, Approach)> {
        match self {
            FieldSource::Shape(s) => Some((s.assignment, s.approach)),
            FieldSource::Target(t) => Some((t.assignment, t.approach)),
            FieldSource::Category(_) => None,
        }
    }

    /// The pairing and approach of a target flight, to change them.
    pub fn flight_mut(&mut self) -> Option<(&mut Assignment, &mut Approach)> {
        match self {
            FieldSource::Shape(s) => Some((&mut s.assignment, &mut s.approach)),
            FieldSource::Target(t) => Some((&mut t.assignment, &mut t.approach)),
            FieldSource::Category(_) => None,
        }
    }

    /// What the model of a category show predicts (CFM for a target flight).
    pub fn objective(&self) -> Objective {
        self.category().map_or(Objective::Cfm, |c| c.objective)
    }

    /// Checks the section for a swarm of `drones`.
    pub fn validate(&self, drones: u32) -> Result<()> {
        match self {
            FieldSource::Category(c) => {
                if c.categories().iter().any(|name| name.is_empty()) {
                    return Err(bad(
                        "field.category",
                        &c.category,
                        "must name one category, or several separated by commas",
                    ));
                }
            }
            FieldSource::Shape(_) | FieldSource::Target(_) => {
                if self.flight().is_some_and(|(a, _)| a == Assignment::Optimal) {
                    check_optimal_assignment_size("field.assignment", drones as usize)?;
                }
            }
        }
        Ok(())
    }
}
