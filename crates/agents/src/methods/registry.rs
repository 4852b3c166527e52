//! The registry of methods: the one list of their names, what each declares, what each is a
//! variant of and how each is built. Adding a method is one line in [`methods!`]'s table;
//! nothing else in the workspace reads a method's name.

use serde::{Deserialize, Serialize};

use super::contract::{BuildContext, Declaration, GoalMethod};
use super::{curl, dqn, ib, pi_goal, rad, vae};

/// Declares the methods once: the [`Method`] enum, its names, declarations, what each is a
/// variant of, and how each is built.
macro_rules! methods {
    ($($(#[$doc:meta])* $variant:ident = $name:literal, $declaration:expr, variant of $base:expr
        => $build:expr,)+) => {
        /// The methods of section V: PI-Goal, the five baselines and the five variants.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum Method {
            $($(#[$doc])* $variant,)+
        }

        impl Method {
            pub const ALL: &[Method] = &[$(Method::$variant,)+];

            pub fn name(self) -> &'static str {
                match self {
                    $(Method::$variant => $name,)+
                }
            }

            /// What the method declares of itself: its update steps, its losses and what
            /// they reach.
            pub fn declaration(self) -> &'static Declaration {
                match self {
                    $(Method::$variant => &$declaration,)+
                }
            }

            /// The method this one is a variant of (Figs. 3b and 6 vary PI-Goal), if it is one.
            pub fn variant_of(self) -> Option<Method> {
                match self {
                    $(Method::$variant => $base,)+
                }
            }

            /// The method's own part of an agent: its networks and the losses of its steps.
            pub fn build(self, context: &mut BuildContext<'_>) -> Box<dyn GoalMethod> {
                match self {
                    $(Method::$variant => Box::new($build(context)),)+
                }
            }
        }
    };
}

methods! {
    /// PI-Goal as Algorithm 1 states it: Eq. (3) for ψ, then Eq. (4) for φ, then DQN for φ, κ
    /// and Q, three steps a round.
    PiGoal = "pi-goal", pi_goal::ALGORITHM_1, variant of None
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Full),
    /// DQN alone: the goal encoder learns from the TD loss only.
    Dqn = "dqn", dqn::DECLARATION, variant of None => dqn::Dqn::new,
    /// VAE: the goal encoder is a VAE's, trained by its evidence lower bound (RIG).
    Vae = "vae", vae::DECLARATION, variant of None => vae::Vae::new,
    /// RAD: the goal input is augmented in the TD loss.
    Rad = "rad", rad::DECLARATION, variant of None => rad::Rad::new,
    /// CURL: InfoNCE between two augmented views of the goal input, momentum key encoder.
    Curl = "curl", curl::DECLARATION, variant of None => curl::Curl::new,
    /// IB: KL of the goal representation to N(0, I) beside the TD loss.
    Ib = "ib", ib::DECLARATION, variant of None => ib::Ib::new,
    /// PI-Goal with a shared state encoder: the policy uses ψ in place of κ (Fig. 3b).
    PiGoalShared = "pi-goal-shared", pi_goal::ALGORITHM_1, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::SharedStateEncoder),
    /// PI-Goal (mean): the policy takes the mean of φ(g) (Fig. 6).
    PiGoalMean = "pi-goal-mean", pi_goal::ALGORITHM_1, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Mean),
    /// PI-Goal without the infomin terms (β = 0) (Fig. 6).
    PiGoalNoInfomin = "pi-goal-no-infomin", pi_goal::NO_INFOMIN, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::NoInfomin),
    /// PI-Goal without the infomax terms (no InfoNCE) (Fig. 6).
    PiGoalNoInfomax = "pi-goal-no-infomax", pi_goal::NO_INFOMAX, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::NoInfomax),
    /// The first edition's PI-Goal: one step a round over the sum of the TD loss, Eq. (3) and
    /// Eq. (4), which Algorithm 1 does not describe.
    PiGoalJoint = "pi-goal-joint", pi_goal::JOINT, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Joint),
}

impl Method {
    /// Parses a method name; the error names the accepted ones.
    pub fn parse(name: &str) -> Result<Self, UnknownMethod> {
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name() == name)
            .ok_or_else(|| UnknownMethod { name: name.to_string() })
    }

    /// The names of the losses the method logs, in the order of metrics.csv's columns.
    pub fn loss_names(self) -> &'static [&'static str] {
        self.declaration().losses
    }

    /// Whether the method learns ψ by Eq. (3), which `--pretrain-psi` can pre-train.
    pub fn learns_state_encoder_psi(self) -> bool {
        self.declaration().pretrains.is_some()
    }

    /// Whether any loss of the method reaches σ of φ(g), so that φ(g) is a learned
    /// distribution rather than its mean and an untrained σ (Fig. 4 draws samples only then).
    pub fn trains_goal_std(self) -> bool {
        self.declaration().trains_goal_std
    }
}

/// A method name that is none of [`Method::ALL`]; the message lists them.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown method '{name}' (accepted: {})", Method::ALL.iter().map(|m| m.name()).collect::<Vec<_>>().join(", "))]
pub struct UnknownMethod {
    pub name: String,
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_round_trip_and_unknown_ones_list_the_accepted() {
        for &method in Method::ALL {
            assert_eq!(Method::parse(method.name()), Ok(method));
        }
        let error = Method::parse("sac").unwrap_err().to_string();
        assert!(
            error.starts_with(
                "unknown method 'sac' (accepted: pi-goal, dqn, vae, rad, curl, ib, pi-goal-shared"
            ),
            "{error}"
        );
    }
}
