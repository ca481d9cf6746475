//! Riccati solves on the arm's own matrices along a quintic (Table 5 set 4, Table 5 weights),
//! torque mode and motor mode, for the continuous design (CARE) and the sampled design at 1 ms
//! (DARE of the zero-order-hold pair): a cold solve at t = 1 s; the warm solve of the SDRE sequence,
//! `History::solve` every 1 ms from 1 s to 2 s after the sequence from t = 0 (extrapolation from
//! the last three solutions, chord steps with the factorization it kept), as the mean cost per
//! solve with its refactorizations and fallbacks; the same at t = 1 s alone; and
//! Newton–Kleinman from the solution 1 ms earlier (the warm start before the chord method).
//! Baselines in the same run: one Lyapunov (Stein) solve, the unit of work of a Newton–Kleinman
//! (Newton–Hewer) step.
//!
//! `cargo bench -p sdre-control`

use arm_model::arm::ArmDynamics;
use arm_model::params::PlantParams;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector3};
use sdre_control::riccati::continuous::Continuous;
use sdre_control::riccati::discrete::{self, Discrete};
use sdre_control::riccati::history::History as SequenceHistory;
use sdre_control::riccati::Solution;
use sdre_control::riccati::{lyapunov, solve, solve_cold, stein, Equation, Matrix6, RiccatiError};
use sdre_control::sampled::tracking_error_pair;
use sdre_control::sdc::{assemble_input, on_speeds, tracking_error_sdc, InputMatrix};
use sdre_control::trajectory::Quintic;
use std::hint::black_box;
use std::time::Instant;

/// Table 5's state weights (thesis 6.47).
const TABLE5_Q: [f64; 6] = [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0];

/// (A, G, M⁻¹) at the times `ts` along the quintic.
fn problems<const N: usize>(
    dynamics: &ArmDynamics,
    ts: [f64; N],
) -> [(Matrix6, Matrix6, Matrix3<f64>); N] {
    let traj = Quintic::rest_to_rest(0.0, 2.0, [0.0; 3], [std::f64::consts::FRAC_PI_6; 3]);
    let r_inv = Matrix3::from_diagonal(&Vector3::repeat(1.0 / 0.05));
    ts.map(|s| {
        let r = traj.at(s);
        let (a, m_inv) = tracking_error_sdc(dynamics, &r.q, &r.qd).unwrap();
        (a, on_speeds(&(m_inv * r_inv * m_inv)), m_inv)
    })
}

/// The DARE problems of the sampled design for the step `h` at the times `ts`: the
/// zero-order-hold pair (A_d, B_d) (with the back-EMF damping in motor mode), G = B_d (R h)⁻¹
/// B_dᵀ.
fn discrete_problems<const N: usize>(
    dynamics: &ArmDynamics,
    back_emf: Option<&Vector3<f64>>,
    h: f64,
    ts: [f64; N],
) -> [(Matrix6, Matrix6, InputMatrix); N] {
    let traj = Quintic::rest_to_rest(0.0, 2.0, [0.0; 3], [std::f64::consts::FRAC_PI_6; 3]);
    ts.map(|s| {
        let r = traj.at(s);
        let (a, b) = tracking_error_pair(dynamics, back_emf, &r.q, &r.qd, h).unwrap();
        (a, b * b.transpose() / (0.05 * h), b)
    })
}

/// The sequence from t = 0 to 0.999 s, t = 1 s, and the sequence from 1 s to 2 s, every 1 ms.
struct Sequence<T> {
    up_to: [T; 1000],
    at_1s: T,
    after: [T; 1000],
}

/// The benchmarks of one equation on one mode's sequence: the cold solve at 1 s, the warm solve
/// of the SDRE sequence (`History::solve` from 1 s to 2 s after the sequence up to 1 s), the
/// same at 1 s alone, and Newton from the solution 1 ms earlier.
/// (A, G) of a problem.
fn ag<X>((a, g, _): &(Matrix6, Matrix6, X)) -> (&Matrix6, &Matrix6) {
    (a, g)
}

fn bench_sequence<E: Equation, X>(
    c: &mut Criterion,
    (kind, label): (&str, &str),
    problems: &Sequence<(Matrix6, Matrix6, X)>,
    q: &Matrix6,
    previous: &Matrix6,
    cold: fn(&Matrix6, &Matrix6, &Matrix6) -> Result<Solution, RiccatiError>,
    warm: fn(&Matrix6, &Matrix6, &Matrix6, Option<&Matrix6>) -> Result<Solution, RiccatiError>,
) {
    let (a1, g1) = ag(&problems.at_1s);
    let newton = warm(a1, g1, q, Some(previous)).unwrap();
    assert!(newton.warm && newton.residual < 1e-10);
    let mut history = SequenceHistory::<E>::default();
    for p in &problems.up_to {
        let (a, g) = ag(p);
        let s = history.solve(a, g, q).unwrap();
        history.push(s.p);
    }
    let at_1s = {
        let mut h = history;
        h.solve(a1, g1, q).unwrap()
    };
    assert!(at_1s.warm && at_1s.residual < 1e-10);
    let (mut chord, mut corrections, mut worst) = (0, 0, 0.0f64);
    let mut h = history;
    for p in &problems.after {
        let (a, g) = ag(p);
        let s = h.solve(a, g, q).unwrap();
        assert!(s.warm && s.residual < 1e-10);
        if s.newton_steps == 0 {
            chord += 1;
            corrections += s.chord_steps;
        }
        worst = worst.max(s.residual);
        h.push(s.p);
    }
    println!(
        "{kind} ({label}): Newton from P(t - 1 ms) takes {} steps, residual {:.1e}; at t = 1 s the \
         sequence's solve takes {} chord and {} Newton steps, residual {:.1e}; from 1 s to \
         2 s, {chord} of {} solves by chord steps ({:.2} corrections on average), worst \
         residual {worst:.1e}",
        newton.newton_steps,
        newton.residual,
        at_1s.chord_steps,
        at_1s.newton_steps,
        at_1s.residual,
        problems.after.len(),
        corrections as f64 / chord as f64,
    );
    c.bench_function(&format!("{kind} cold solve ({label})"), |b| {
        b.iter(|| cold(black_box(a1), black_box(g1), black_box(q)))
    });
    // One iteration is one solve of the sequence from 1 s to 2 s, in order, cycling through
    // it across all samples (restarting from the state at 1 s after 2 s), so every sample
    // is a mean over a long stretch of the sequence, with the refactorizations and
    // fallbacks where they fall.
    let (mut h, mut k) = (history, 0);
    c.bench_function(&format!("{kind} warm solve ({label})"), |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                if k == problems.after.len() {
                    h = history;
                    k = 0;
                }
                let (a, g) = ag(&problems.after[k]);
                let s = h.solve(black_box(a), black_box(g), black_box(q)).unwrap();
                h.push(black_box(s.p));
                k += 1;
            }
            start.elapsed()
        })
    });
    c.bench_function(&format!("{kind} warm solve at t = 1 s ({label})"), |b| {
        b.iter(|| {
            let mut h = *black_box(&history);
            h.solve(black_box(a1), black_box(g1), black_box(q))
        })
    });
    c.bench_function(
        &format!("{kind} warm solve, Newton from P(t - 1 ms) ({label})"),
        |b| {
            b.iter(|| {
                warm(
                    black_box(a1),
                    black_box(g1),
                    black_box(q),
                    Some(black_box(previous)),
                )
            })
        },
    );
}

/// One benchmarked problem for bench/baselines.py: its label, A, B (6×3), the diagonals of Q
/// and R, and the previous P of the warm start.
struct Exported {
    label: &'static str,
    a: Matrix6,
    b: InputMatrix,
    q: [f64; 6],
    r: [f64; 3],
    previous: Matrix6,
}

/// Writes the benchmarked problems to target/bench/`file`, so that bench/baselines.py times
/// scipy and SLICOT on the identical matrices.
fn export(file: &str, problems: &[Exported]) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/bench");
    let _ = std::fs::create_dir_all(dir);
    let rows = |m: &[f64]| {
        m.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let entries: Vec<String> = problems
        .iter()
        .map(|e| {
            // Row-major, as numpy reshapes them.
            format!(
                r#"{{"label":"{}","A":[{}],"B":[{}],"Q":[{}],"R":[{}],"P_previous":[{}]}}"#,
                e.label,
                rows(e.a.transpose().as_slice()),
                rows(e.b.transpose().as_slice()),
                rows(&e.q),
                rows(&e.r),
                rows(e.previous.transpose().as_slice())
            )
        })
        .collect();
    let _ = std::fs::write(format!("{dir}/{file}"), format!("[{}]", entries.join(",")));
}

fn bench(c: &mut Criterion) {
    let q = Matrix6::from_diagonal(&TABLE5_Q.into());
    let p = PlantParams::default();
    let back_emf = Vector3::from_fn(|k, _| p.motors[k].back_emf_damping());
    let mut exported = Vec::new();
    let mut exported_discrete = Vec::new();
    let h = 1e-3;
    let before = |k: usize| k as f64 * 1e-3;
    let after = |k: usize| 1.0 + k as f64 * 1e-3;
    for (label, dynamics, emf) in [
        ("torque", ArmDynamics::bare(&p.arm), None),
        (
            "motor",
            ArmDynamics::with_motors(&p.arm, &p.motors),
            Some(&back_emf),
        ),
    ] {
        let [(a0, g0, _), (a1, g1, m_inv1)] = problems(&dynamics, [0.999, 1.0]);
        let previous = solve_cold(&a0, &g0, &q).unwrap().p;
        // B = [[0], [M⁻¹]] in thesis order.
        exported.push(Exported {
            label,
            a: a1,
            b: assemble_input(&Matrix3::zeros(), &m_inv1),
            q: TABLE5_Q,
            r: [0.05; 3],
            previous,
        });
        let sequence = Sequence {
            up_to: problems(&dynamics, std::array::from_fn(before)),
            at_1s: (a1, g1, m_inv1),
            after: problems(&dynamics, std::array::from_fn(after)),
        };
        c.bench_function(&format!("baseline: one Lyapunov solve ({label})"), |b| {
            b.iter(|| lyapunov(black_box(&(a1 - g1 * previous)), black_box(&q)))
        });
        bench_sequence::<Continuous, _>(
            c,
            ("CARE", label),
            &sequence,
            &q,
            &previous,
            solve_cold,
            solve,
        );
        // The sampled design's DARE at 1 ms on the same states.
        let q_d = q * h;
        let [(a0, g0, _), (a1, g1, b1)] = discrete_problems(&dynamics, emf, h, [0.999, 1.0]);
        let previous = discrete::solve_cold(&a0, &g0, &q_d).unwrap().p;
        exported_discrete.push(Exported {
            label,
            a: a1,
            b: b1,
            q: TABLE5_Q.map(|w| w * h),
            r: [0.05 * h; 3],
            previous,
        });
        let sequence = Sequence {
            up_to: discrete_problems(&dynamics, emf, h, std::array::from_fn(before)),
            at_1s: (a1, g1, b1),
            after: discrete_problems(&dynamics, emf, h, std::array::from_fn(after)),
        };
        c.bench_function(&format!("baseline: one Stein solve ({label})"), |b| {
            let f = (Matrix6::identity() + g1 * previous)
                .lu()
                .solve(&a1)
                .unwrap();
            b.iter(|| stein(black_box(&f), black_box(&q_d)))
        });
        bench_sequence::<Discrete, _>(
            c,
            ("DARE 1 ms", label),
            &sequence,
            &q_d,
            &previous,
            discrete::solve_cold,
            discrete::solve,
        );
    }
    export("riccati-problems.json", &exported);
    export("dare-problems.json", &exported_discrete);
}

criterion_group!(benches, bench);
criterion_main!(benches);
