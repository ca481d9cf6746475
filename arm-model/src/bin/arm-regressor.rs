//! The momentum form's regressors of a chain at many states, for `armsim identify`
//! (armsim/chain_identify.py, docs/model.md §14): the one home of the regressor is
//! [`ChainModel::momentum_regressor`], and this binary is its fast path from Python (JSON per
//! state would cost more than the fit).
//!
//! stdin: one line of JSON, the chain (`arm_model::chain::Chain`, armsim.urdf's `model()`), then
//! the states as little-endian f64, six a state: q[3], q̇[3]. stdout, as little-endian f64: the
//! chain's 30 standard parameters ([`ChainModel::standard_parameters`]), then per state 180: the
//! momentum regressor P (3 × 30, row by row) then the force regressor F (3 × 30). A chain the
//! model refuses is a message on stderr and exit status 2.

use arm_model::chain::{Chain, ChainModel};
use nalgebra::Vector3;
use std::io::{BufRead, Read, Write};

fn main() {
    let mut input = std::io::stdin().lock();
    let mut line = String::new();
    let chain: Result<Chain, String> = input
        .read_line(&mut line)
        .map_err(|e| e.to_string())
        .and_then(|_| serde_json::from_str(&line).map_err(|e| e.to_string()));
    let model = match chain.and_then(|c| ChainModel::new(&c).map_err(|e| e.to_string())) {
        Ok(model) => model,
        Err(e) => {
            eprintln!("arm-regressor: the chain: {e}");
            std::process::exit(2);
        }
    };
    let mut bytes = Vec::new();
    if let Err(e) = input.read_to_end(&mut bytes) {
        eprintln!("arm-regressor: the states: {e}");
        std::process::exit(2);
    }
    if bytes.len() % 48 != 0 {
        eprintln!("arm-regressor: the states are not six f64 each");
        std::process::exit(2);
    }
    let mut out = Vec::with_capacity((30 + bytes.len() / 48 * 180) * 8);
    for value in model.standard_parameters().iter() {
        out.extend_from_slice(&value.to_le_bytes());
    }
    for state in bytes.chunks_exact(48) {
        let x: Vec<f64> = state
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("eight bytes")))
            .collect();
        let (momentum, force) = model.momentum_regressor(
            &Vector3::new(x[0], x[1], x[2]),
            &Vector3::new(x[3], x[4], x[5]),
        );
        for y in [momentum, force] {
            for row in y.row_iter() {
                for value in row.iter() {
                    out.extend_from_slice(&value.to_le_bytes());
                }
            }
        }
    }
    if let Err(e) = std::io::stdout().lock().write_all(&out) {
        eprintln!("arm-regressor: writing the regressors: {e}");
        std::process::exit(2);
    }
}
