//! The chain model's terms at given states, through the dynamics the plant and the controller
//! use (`ArmDynamics::chain`, no damping or rotors), for the tests that hold them to Pinocchio
//! (tests/test_chain_reference.py): reads `{"chain": <arm_model::chain::Chain>, "states":
//! [{"q": [3], "qd": [3], "tau": [3], "qdd": [3]}, …]}` as JSON on stdin (qdd optional, zero by
//! default) and writes, for each state, M, C, G, G(0) + G̃ q's G̃, q̈ = M⁻¹(τ − C q̇ − G) and the
//! joint torque regressor Y(q, q̇, qdd) as JSON on stdout. A description the model
//! refuses is written as `{"error": "<message>"}`.

use arm_model::arm::ArmDynamics;
use arm_model::chain::{Chain, ChainModel, Regressor};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::io::Read;

#[derive(Deserialize)]
struct State {
    q: [f64; 3],
    qd: [f64; 3],
    tau: [f64; 3],
    #[serde(default)]
    qdd: [f64; 3],
}

#[derive(Deserialize)]
struct Input {
    chain: Chain,
    states: Vec<State>,
}

#[derive(Serialize)]
struct Terms {
    mass_matrix: Matrix3<f64>,
    coriolis_matrix: Matrix3<f64>,
    gravity: Vector3<f64>,
    gravity_secant: Matrix3<f64>,
    acceleration: Option<Vector3<f64>>,
    regressor: Regressor,
}

fn main() {
    let mut text = String::new();
    std::io::stdin()
        .read_to_string(&mut text)
        .expect("stdin is read");
    let input: Input = serde_json::from_str(&text).expect("the input is the JSON described");
    let (model, dynamics) = match ChainModel::new(&input.chain) {
        Ok(model) => (model, ArmDynamics::chain(model, Matrix3::zeros(), None)),
        Err(e) => {
            println!("{}", serde_json::json!({ "error": e.to_string() }));
            return;
        }
    };
    let terms: Vec<Terms> = input
        .states
        .iter()
        .map(|s| {
            let (q, qd, tau) = (
                Vector3::from(s.q),
                Vector3::from(s.qd),
                Vector3::from(s.tau),
            );
            let data = dynamics.data(&q);
            Terms {
                mass_matrix: dynamics.mass_matrix_at(&data),
                coriolis_matrix: dynamics.coriolis_matrix_at(&data, &qd),
                gravity: dynamics.gravity_at(&data),
                gravity_secant: dynamics.gravity_sdc_at(&q, &data),
                acceleration: dynamics.acceleration(&q, &qd, &tau),
                regressor: model.regressor(&q, &qd, &Vector3::from(s.qdd)),
            }
        })
        .collect();
    println!(
        "{}",
        serde_json::to_string(&terms).expect("numbers serialize")
    );
}
