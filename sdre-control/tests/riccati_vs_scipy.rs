//! The Riccati solver against scipy.linalg.solve_continuous_are on the committed fixtures
//! (tests/fixtures/riccati.json, made by tests/fixtures/make_riccati_fixtures.py).

mod fixtures;

use fixtures::{data, load};
use sdre_control::riccati::{residual, solve, solve_cold, Matrix6};
use std::collections::BTreeMap;

#[test]
fn cold_solves_match_scipy() {
    let problems = load("riccati", "make_riccati_fixtures.py");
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
    for pr in load("riccati", "make_riccati_fixtures.py")
        .iter()
        .filter(|p| p.kind != "random")
    {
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
