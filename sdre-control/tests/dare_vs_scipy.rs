//! The discrete Riccati solver against scipy.linalg.solve_discrete_are on the committed fixtures
//! (tests/fixtures/dare.json, made by tests/fixtures/make_dare_fixtures.py): 1000 random
//! problems, and the arm's zero-order-hold discretizations at h = 1e-4, 1e-3 and 1e-2 s (the
//! controller in torque and in motor mode, the observer's dual problem with two measurement
//! masks) along the Table 5 set 4 reference in time order, so that `discrete::History` can run
//! along each sequence as an SDRE controller would.

mod fixtures;

use fixtures::{data, load, Data, Problem};
use sdre_control::riccati::{discrete, Matrix6, Solution};
use std::collections::{BTreeMap, BTreeSet};

/// Largest relative Frobenius distance to scipy's P, and largest relative residual, accepted.
const DIFFERENCE: f64 = 1e-9;
const RESIDUAL: f64 = 1e-10;

/// The arm's sequences, keyed by (kind, sequence), each in file (time) order.
fn sequences(problems: &[Problem]) -> BTreeMap<(&str, usize), Vec<&Problem>> {
    let mut out: BTreeMap<(&str, usize), Vec<&Problem>> = BTreeMap::new();
    for pr in problems.iter().filter(|p| p.kind != "random") {
        out.entry((pr.kind.as_str(), pr.sequence))
            .or_default()
            .push(pr);
    }
    let kinds: BTreeSet<&str> = out.keys().map(|(kind, _)| *kind).collect();
    assert!(kinds.len() >= 9, "expected 9 arm kinds, found {kinds:?}");
    out
}

/// Asserts that `s` matches scipy's P and has a small residual; returns the relative difference.
fn check(what: &str, d: &Data, s: &Solution) -> f64 {
    let diff = (s.p - d.p_ref).norm() / d.p_ref.norm();
    assert!(
        diff <= DIFFERENCE,
        "{what}: relative difference {diff:e} (residual {:e}, {} Newton steps)",
        s.residual,
        s.newton_steps
    );
    assert!(s.residual <= RESIDUAL, "{what}: residual {:e}", s.residual);
    diff
}

/// The spectral radius of the closed loop F = (I + G P)⁻¹ A.
fn spectral_radius(d: &Data, p: &Matrix6) -> f64 {
    let f = (Matrix6::identity() + d.g * p)
        .lu()
        .solve(&d.a)
        .expect("I + G P is singular");
    f.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Runs `discrete::History` along a sequence (solve, then push), handing every solution to `f`.
fn along(kind: &str, seq: usize, list: &[&Problem], mut f: impl FnMut(&str, &Data, &Solution)) {
    let mut history = discrete::History::default();
    for (k, pr) in list.iter().enumerate() {
        let d = data(pr);
        let what = format!("{kind} sequence {seq}, History step {k}");
        let s = history
            .solve(&d.a, &d.g, &d.q)
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        f(&what, &d, &s);
        history.push(s.p);
    }
}

/// `discrete::solve_warm` on each problem of a sequence from the previous problem's scipy P.
fn warm_pairs(
    kind: &str,
    seq: usize,
    list: &[&Problem],
    mut f: impl FnMut(&str, &Data, &Solution),
) {
    for (k, pair) in list.windows(2).enumerate() {
        let (before, next) = (data(pair[0]), data(pair[1]));
        let what = format!("{kind} sequence {seq}, solve_warm at step {}", k + 1);
        let s = discrete::solve_warm(&next.a, &next.g, &next.q, &before.p_ref)
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        f(&what, &next, &s);
    }
}

#[test]
fn cold_solves_match_scipy() {
    let problems = load("dare", "make_dare_fixtures.py");
    assert!(problems.iter().filter(|p| p.kind == "random").count() >= 1000);
    let mut worst: BTreeMap<&str, (f64, f64, usize)> = BTreeMap::new();
    for (n, pr) in problems.iter().enumerate() {
        let d = data(pr);
        let what = format!("problem {n} ({})", pr.kind);
        let s = discrete::solve_cold(&d.a, &d.g, &d.q).unwrap_or_else(|e| panic!("{what}: {e}"));
        let diff = check(&what, &d, &s);
        let own = discrete::residual(&d.a, &d.g, &d.q, &s.p);
        assert!(
            (own - s.residual).abs() <= 1e-16 + 1e-12 * s.residual,
            "{what}: reported residual {:e}, discrete::residual {own:e}",
            s.residual
        );
        let entry = worst.entry(pr.kind.as_str()).or_insert((0.0, 0.0, 0));
        entry.0 = entry.0.max(diff);
        entry.1 = entry.1.max(s.residual);
        entry.2 += 1;
    }
    for (kind, (diff, res, count)) in worst {
        println!("{kind:>15}: {count:4} problems, max relative difference {diff:.2e}, max residual {res:.2e}");
    }
}

#[test]
fn warm_solves_match_scipy() {
    let problems = load("dare", "make_dare_fixtures.py");
    for ((kind, seq), list) in sequences(&problems) {
        let (mut diff, mut res, mut chord, mut newton, mut cold) = (0.0f64, 0.0f64, 0, 0, 0);
        along(kind, seq, &list, |what, d, s| {
            diff = diff.max(check(what, d, s));
            res = res.max(s.residual);
            chord += s.chord_steps;
            newton += s.newton_steps;
            cold += usize::from(!s.warm);
        });
        let (mut warm_diff, mut warm_res, mut warm_newton) = (0.0f64, 0.0f64, 0);
        warm_pairs(kind, seq, &list, |what, d, s| {
            assert!(s.warm, "{what}: the warm start should succeed");
            warm_diff = warm_diff.max(check(what, d, s));
            warm_res = warm_res.max(s.residual);
            warm_newton = warm_newton.max(s.newton_steps);
        });
        println!(
            "{kind:>15} sequence {seq}: {:3} problems; History: max relative difference {diff:.2e}, \
             max residual {res:.2e}, {chord} chord and {newton} Newton steps, {cold} cold solves; \
             solve_warm: max difference {warm_diff:.2e}, max residual {warm_res:.2e}, \
             at most {warm_newton} Newton steps",
            list.len()
        );
    }
}

#[test]
fn the_solution_stabilizes() {
    let problems = load("dare", "make_dare_fixtures.py");
    let mut worst: BTreeMap<String, f64> = BTreeMap::new();
    let mut assert_stable = |label: String, what: &str, d: &Data, s: &Solution| {
        let rho = spectral_radius(d, &s.p);
        assert!(
            rho < 1.0,
            "{what}: spectral radius of (I + G P)⁻¹ A is {rho}"
        );
        let entry = worst.entry(label).or_insert(0.0);
        *entry = entry.max(rho);
    };
    for (n, pr) in problems.iter().enumerate() {
        let d = data(pr);
        let what = format!("problem {n} ({})", pr.kind);
        let s = discrete::solve_cold(&d.a, &d.g, &d.q).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_stable(format!("{} cold", pr.kind), &what, &d, &s);
    }
    for ((kind, seq), list) in sequences(&problems) {
        along(kind, seq, &list, |what, d, s| {
            assert_stable(format!("{kind} History"), what, d, s)
        });
        warm_pairs(kind, seq, &list, |what, d, s| {
            assert_stable(format!("{kind} solve_warm"), what, d, s)
        });
    }
    for (label, rho) in worst {
        println!("{label:>26}: max spectral radius of the closed loop {rho:.6}");
    }
}
