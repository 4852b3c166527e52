//! Writes each method's numerics case (crates/numerics/src/lib.rs) for the PyTorch check:
//! `CASE.safetensors` with the initial weights and every input and draw of its `ROUNDS` rounds
//! (the first round's draws come first), and `CASE.json` with the method, the goal form, the
//! number of rounds and the hyper-parameters the rounds read.
//!
//!     cargo run --release -p pigoal-numerics --example numerics_cases -- OUT_DIR
//!
//! bench/reference/numerics.py reads them and writes the fixture that
//! crates/numerics/tests/numerics.rs compares pigoal against.

use std::collections::HashMap;
use std::path::PathBuf;

use pigoal_agents::Method;
use pigoal_numerics::{Case, CaseGoal, ROUNDS};
use safetensors::tensor::{Dtype, TensorView};

fn main() -> anyhow::Result<()> {
    let out = PathBuf::from(
        std::env::args().nth(1).ok_or_else(|| anyhow::anyhow!("usage: numerics_cases OUT_DIR"))?,
    );
    std::fs::create_dir_all(&out)?;
    for &method in Method::ALL {
        for goal in CaseGoal::ALL {
            let case = Case::new(method, goal);
            let (weights, inputs, _) = case.run_rounds(ROUNDS);
            let arrays: Vec<(String, Vec<usize>, Vec<u8>)> = weights
                .iter()
                .map(|t| (t.name.clone(), t.shape.clone(), &t.values))
                .chain(inputs.iter().map(|i| (i.name.clone(), i.shape.clone(), &i.values)))
                .map(|(name, shape, values)| {
                    (name, shape, values.iter().flat_map(|v| v.to_le_bytes()).collect())
                })
                .collect();
            let views = arrays
                .iter()
                .map(|(name, shape, bytes)| {
                    Ok((name.clone(), TensorView::new(Dtype::F32, shape.clone(), bytes)?))
                })
                .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()?;
            let name = case.name();
            std::fs::write(
                out.join(format!("{name}.safetensors")),
                safetensors::serialize(views, None::<HashMap<String, String>>)?,
            )?;
            let description = serde_json::json!({
                "case": name,
                "method": method.name(),
                "goal": goal.name(),
                "rounds": ROUNDS,
                "config": case.config,
            });
            std::fs::write(out.join(format!("{name}.json")), serde_json::to_string_pretty(&description)?)?;
            println!("{name}: {} weights, {} inputs", weights.len(), inputs.len());
        }
    }
    Ok(())
}
