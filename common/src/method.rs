//! The methods of the paper's comparison (docs/method.md §7), defined once: `generator show
//! --method`, `generator tables`'s tables and `monitor report`'s rows all name them here, and
//! [`Method::of`] reads a config back into its method.

use serde::{Deserialize, Serialize};

use crate::config::{Approach, Assignment, Avoidance, FieldSource, Objective, ShowConfig};

/// A method of Table 1.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// DPM's DDPM sampler, open loop, no avoidance (the Diffusion baseline).
    Diffusion,
    /// The Gen-Swarms network's CFM field, open loop, no avoidance (the CFM baseline).
    Cfm,
    /// ORCA alone, each drone flying goal-directed to a target point (the CFM+ORCA baseline:
    /// the target is the CFM run's final shape).
    CfmOrca,
    /// The CFM field closed loop, with ORCA-3D inside the loop (default).
    #[value(alias = "genswarms")]
    GenSwarms,
}

impl Method {
    /// Every method, in the paper's row order.
    pub const ALL: [Method; 4] = [
        Method::Diffusion,
        Method::Cfm,
        Method::CfmOrca,
        Method::GenSwarms,
    ];

    /// File, row and flag name (`gen-swarms`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Diffusion => "diffusion",
            Method::Cfm => "cfm",
            Method::CfmOrca => "cfm-orca",
            Method::GenSwarms => "gen-swarms",
        }
    }

    /// The paper's label (`Gen-Swarms`).
    pub fn label(self) -> &'static str {
        match self {
            Method::Diffusion => "Diffusion",
            Method::Cfm => "CFM",
            Method::CfmOrca => "CFM+ORCA",
            Method::GenSwarms => "Gen-Swarms",
        }
    }

    /// Whether the method samples a category from a model (all but CFM+ORCA, which flies to
    /// a target).
    pub fn samples_a_category(self) -> bool {
        self != Method::CfmOrca
    }

    /// The avoidance stage the method flies with.
    pub fn avoidance(self) -> Avoidance {
        match self {
            Method::Diffusion | Method::Cfm => Avoidance::None,
            Method::CfmOrca | Method::GenSwarms => Avoidance::Orca,
        }
    }

    /// Sets what the method decides in `config`: the avoidance stage, and the model's
    /// objective (a category show) or the goal-directed approach paired by index (a target
    /// flight, for CFM+ORCA). The field's source (category, target) is the caller's.
    pub fn apply(self, config: &mut ShowConfig) {
        config.navigator.avoidance = self.avoidance();
        if let FieldSource::Category(c) = &mut config.field {
            c.objective = match self {
                Method::Diffusion => Objective::Diffusion,
                _ => Objective::Cfm,
            };
        } else if let Some((assignment, approach)) = config.field.flight_mut()
            && self == Method::CfmOrca
        {
            *approach = Approach::Goal;
            *assignment = Assignment::Index;
        }
    }

    /// The method `config` flies, if it is one of the four.
    pub fn of(config: &ShowConfig) -> Option<Method> {
        let orca = config.navigator.avoidance == Avoidance::Orca;
        match (&config.field, config.field.flight()) {
            (FieldSource::Category(c), _) => match (c.objective, orca) {
                (Objective::Diffusion, false) => Some(Method::Diffusion),
                (Objective::Cfm, false) => Some(Method::Cfm),
                (Objective::Cfm, true) => Some(Method::GenSwarms),
                (Objective::Diffusion, true) => None,
            },
            (_, Some((_, approach))) => {
                (orca && approach == Approach::Goal).then_some(Method::CfmOrca)
            }
            (_, None) => None,
        }
    }

    /// A row label for any config: the method's label, or what else it flies
    /// (`CFM-to-target`, `Goal`, `Diffusion`), with `+ORCA` when ORCA is in a loop the paper
    /// runs without it.
    pub fn label_of(config: &ShowConfig) -> String {
        if let Some(m) = Method::of(config) {
            return m.label().to_string();
        }
        let orca = config.navigator.avoidance == Avoidance::Orca;
        let base = match (&config.field, config.field.flight()) {
            (FieldSource::Category(c), _) => match c.objective {
                Objective::Cfm => "CFM",
                Objective::Diffusion => "Diffusion",
            },
            (_, Some((_, Approach::Goal))) => "Goal",
            _ => "CFM-to-target",
        };
        if orca {
            format!("{base}+ORCA")
        } else {
            base.to_string()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{CategoryField, TargetFile};

    /// Every method applied to a config reads back as itself.
    #[test]
    fn each_method_reads_back_from_the_config_it_sets() {
        for m in Method::ALL {
            let mut c = ShowConfig {
                field: if m.samples_a_category() {
                    FieldSource::Category(CategoryField::named("airplane"))
                } else {
                    FieldSource::Target(TargetFile::new("goals.npy".into()))
                },
                ..ShowConfig::default()
            };
            m.apply(&mut c);
            assert_eq!(Method::of(&c), Some(m), "{m:?}");
            assert_eq!(Method::label_of(&c), m.label());
        }
        let mut c = ShowConfig::default();
        assert_eq!(Method::label_of(&c), "CFM-to-target+ORCA");
        c.navigator.avoidance = Avoidance::None;
        assert_eq!(Method::label_of(&c), "CFM-to-target");
    }
}
