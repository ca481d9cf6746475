//! The Riccati solver against scipy.linalg.solve_continuous_are on the committed fixtures
//! (tests/fixtures/riccati.json, made by tests/fixtures/make_riccati_fixtures.py).

use nalgebra::{DMatrix, DVector};
use sdre_control::riccati::{residual, solve, solve_cold, Matrix6};
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
struct Problem {
    kind: String,
    m: usize,
    #[serde(rename = "A")]
    a: Vec<f64>,
    #[serde(rename = "B")]
    b: Vec<f64>,
    #[serde(rename = "Q")]
    q: Vec<f64>,
    #[serde(rename = "R")]
    r: Vec<f64>,
    #[serde(rename = "P")]
    p: Vec<f64>,
}

#[derive(Deserialize)]
struct Fixtures {
    problems: Vec<Problem>,
}

fn load() -> Vec<Problem> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/fixtures/riccati.json"
    );
    let text = std::fs::read_to_string(path)
        .expect("fixtures: run tests/fixtures/make_riccati_fixtures.py");
    serde_json::from_str::<Fixtures>(&text).unwrap().problems
}

struct Data {
    a: Matrix6,
    g: Matrix6,
    q: Matrix6,
    p_ref: Matrix6,
}

fn data(pr: &Problem) -> Data {
    let b = DMatrix::from_row_slice(6, pr.m, &pr.b);
    let r_inv = DMatrix::from_diagonal(&DVector::from_iterator(pr.m, pr.r.iter().map(|r| 1.0 / r)));
    let g = &b * r_inv * b.transpose();
    Data {
        a: Matrix6::from_row_slice(&pr.a),
        g: Matrix6::from_fn(|i, j| g[(i, j)]),
        q: Matrix6::from_diagonal(&nalgebra::SVector::<f64, 6>::from_column_slice(&pr.q)),
        p_ref: Matrix6::from_row_slice(&pr.p),
    }
}

#[test]
fn cold_solves_match_scipy() {
    let problems = load();
    assert!(problems.iter().filter(|p| p.kind == "random").count() >= 1000);
    let mut worst: BTreeMap<&str, (f64, f64, usize)> = BTreeMap::new();
    for (n, pr) in problems.iter().enumerate() {
        let d = data(pr);
        let s = solve_cold(&d.a, &d.g, &d.q)
            .unwrap_or_else(|e| panic!("problem {n} ({}): {e}", pr.kind));
        let diff = (s.p - d.p_ref).norm() / d.p_ref.norm();
        let entry = worst.entry(pr.kind.as_str()).or_insert((0.0, 0.0, 0));
        entry.0 = entry.0.max(diff);
        entry.1 = entry.1.max(s.residual);
        entry.2 += 1;
        assert!(
            diff <= 1e-9,
            "problem {n} ({}): relative difference {diff:e}",
            pr.kind
        );
        assert!(
            s.residual <= 1e-10,
            "problem {n} ({}): residual {:e}",
            pr.kind,
            s.residual
        );
        assert!(
            (residual(&d.a, &d.g, &d.q, &s.p) - s.residual).abs() <= 1e-16 + 1e-12 * s.residual
        );
    }
    for (kind, (diff, res, count)) in worst {
        println!("{kind:>15}: {count:4} problems, max relative difference {diff:.2e}, max residual {res:.2e}");
    }
}

#[test]
fn warm_starts_from_a_nearby_solution_match_scipy() {
    for pr in load().iter().filter(|p| p.kind != "random") {
        let d = data(pr);
        // The previous SDRE solution: 0.1 % off, symmetric.
        let bump = Matrix6::from_fn(|i, j| 1.0 + 1e-3 * (((i + j) % 3) as f64 - 1.0));
        let p0 = d.p_ref.component_mul(&bump);
        let s = solve(&d.a, &d.g, &d.q, Some(&p0)).unwrap();
        assert!(s.warm, "{}: the warm start should succeed", pr.kind);
        assert!(
            s.newton_steps <= 8,
            "{}: {} Newton steps",
            pr.kind,
            s.newton_steps
        );
        let diff = (s.p - d.p_ref).norm() / d.p_ref.norm();
        assert!(
            diff <= 1e-9 && s.residual <= 1e-10,
            "{}: {diff:e} {:e}",
            pr.kind,
            s.residual
        );
    }
}
