//! What each method declares of itself, checked against what its update steps do on the
//! numerics case's inputs: the gradients each step's losses give decide which networks it
//! trains and whether φ's σ learns. docs/methods.md's table of steps is read from these
//! declarations, so these tests keep the docs true.

use pigoal_agents::Method;
use pigoal_numerics::{Case, CaseGoal};

/// `trains_goal_std` says what the round does: φ's σ half of its output layer gets a
/// gradient exactly in the methods that declare that they train it (PI-Goal, its variants,
/// VAE, IB).
#[test]
fn the_goal_std_gets_a_gradient_exactly_where_the_method_says_it_trains_it() {
    let trained: Vec<&str> = Method::ALL.iter().filter(|m| m.trains_goal_std()).map(|m| m.name()).collect();
    assert_eq!(
        trained,
        [
            "pi-goal",
            "vae",
            "ib",
            "pi-goal-shared",
            "pi-goal-mean",
            "pi-goal-no-infomin",
            "pi-goal-no-infomax",
            "pi-goal-joint"
        ]
    );
    for &method in Method::ALL {
        let (_, _, steps) = Case::new(method, CaseGoal::Vector).run();
        let reached = steps.iter().any(|step| {
            let bias = step
                .gradients
                .iter()
                .find(|g| g.name == "nets.goal_encoder_phi.head.bias")
                .expect("φ's head");
            bias.values[bias.values.len() / 2..].iter().any(|g| *g != 0.0)
        });
        assert_eq!(reached, method.trains_goal_std(), "{method}");
    }
}

/// Each declared step trains what it declares, and the TD loss reaches φ exactly where the
/// method says so: the docs' table of steps is read from these declarations.
#[test]
fn every_step_trains_the_networks_it_declares() {
    for &method in Method::ALL {
        let declaration = method.declaration();
        let (_, _, steps) = Case::new(method, CaseGoal::Image).run();
        assert_eq!(steps.len(), declaration.steps.len(), "{method}");
        for (outcome, step) in steps.iter().zip(declaration.steps) {
            let mut trained: Vec<String> = Vec::new();
            for gradient in outcome.gradients.iter().filter(|g| g.values.iter().any(|&v| v != 0.0)) {
                let field = gradient.name.split('.').nth(1).expect("a path");
                let field = match field {
                    "state_encoder" if method == Method::PiGoalShared => "psi",
                    "state_encoder" => "kappa",
                    "goal_encoder_phi" => "phi",
                    "q_network" => "q",
                    "state_encoder_psi" => "psi",
                    other => other,
                };
                if !trained.iter().any(|t| t == field) {
                    trained.push(field.to_string());
                }
            }
            let mut declared: Vec<&str> = step.trains.to_vec();
            if method == Method::PiGoalShared {
                // The policy's state encoder is ψ: the TD loss trains it as κ.
                declared = declared.iter().map(|&t| if t == "kappa" { "psi" } else { t }).collect();
                declared.dedup();
            }
            trained.sort();
            declared.sort();
            declared.dedup();
            assert_eq!(trained, declared, "{method}, step {}", step.name);
            let losses: Vec<&str> = outcome.losses.iter().map(|(name, _)| *name).collect();
            assert_eq!(losses, step.losses, "{method}, step {}", step.name);
        }
        let td = declaration.steps.iter().position(|s| s.losses.contains(&"td")).expect("a TD step");
        assert_eq!(
            declaration.steps[td].trains.contains(&"phi"),
            declaration.td_trains_goal_encoder,
            "{method}"
        );
        let mut logged: Vec<&str> = declaration.steps.iter().flat_map(|s| s.losses.iter().copied()).collect();
        let mut columns = declaration.losses.to_vec();
        logged.sort();
        columns.sort();
        assert_eq!(logged, columns, "{method}: every step's losses are logged, once");
    }
}
