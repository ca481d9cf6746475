//! Riccati solves on the arm's own matrices along a quintic (Table 5 set 4, Table 5 weights),
//! torque mode and motor mode: a cold solve at t = 1 s; the warm solve of the SDRE sequence,
//! `History::solve` every 1 ms from 1 s to 2 s after the sequence from t = 0 (extrapolation from
//! the last three solutions, chord steps with the factorization it kept), as the mean cost per
//! solve with its refactorizations and fallbacks; the same at t = 1 s alone; and
//! Newton–Kleinman from the solution 1 ms earlier (the warm start before the chord method).
//! Baseline in the same run: one Lyapunov solve (the unit of work of a Newton–Kleinman step).
//!
//! `cargo bench -p sdre-control`

use arm_model::arm::ArmDynamics;
use arm_model::params::PlantParams;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector3};
use sdre_control::riccati::{lyapunov, solve, solve_cold, History, Matrix6};
use sdre_control::sdc::{on_speeds, tracking_error_sdc};
use sdre_control::trajectory::Quintic;
use std::hint::black_box;
use std::time::Instant;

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

/// Writes the benchmarked problems (A, B, Q, R and the previous P of the warm start) to
/// target/bench/riccati-problems.json, so that bench/baselines.py times scipy and SLICOT on the
/// identical matrices.
fn export(problems: &[(&str, Matrix6, Matrix3<f64>, Matrix6)]) {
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
        .map(|(label, a, m_inv, p_prev)| {
            // B = [[0], [M⁻¹]] in thesis order, row-major 6×3.
            let b: Vec<f64> = (0..6)
                .flat_map(|i| (0..3).map(move |j| if i % 2 == 1 { m_inv[(i / 2, j)] } else { 0.0 }))
                .collect();
            format!(
                r#"{{"label":"{label}","A":[{}],"B":[{}],"Q":[2000,1,315,1,215,1],"R":[0.05,0.05,0.05],"P_previous":[{}]}}"#,
                rows(a.transpose().as_slice()),
                rows(&b),
                rows(p_prev.transpose().as_slice())
            )
        })
        .collect();
    let _ = std::fs::write(
        format!("{dir}/riccati-problems.json"),
        format!("[{}]", entries.join(",")),
    );
}

fn bench(c: &mut Criterion) {
    let q = Matrix6::from_diagonal(&[2000.0, 1.0, 315.0, 1.0, 215.0, 1.0].into());
    let p = PlantParams::default();
    let mut exported = Vec::new();
    for (label, dynamics) in [
        ("torque", ArmDynamics::bare(&p.arm)),
        ("motor", ArmDynamics::with_motors(&p.arm, &p.motors)),
    ] {
        let [(a0, g0, _), (a1, g1, m_inv1)] = problems(&dynamics, [0.999, 1.0]);
        let previous = solve_cold(&a0, &g0, &q).unwrap().p;
        exported.push((label, a1, m_inv1, previous));
        let newton = solve(&a1, &g1, &q, Some(&previous)).unwrap();
        assert!(newton.warm && newton.residual < 1e-10);
        // The SDRE sequence every 1 ms from t = 0 up to 0.999 s, then from 1 s to 2 s.
        let up_to: [_; 1000] = problems(&dynamics, std::array::from_fn(|k| k as f64 * 1e-3));
        let after: [_; 1000] = problems(&dynamics, std::array::from_fn(|k| 1.0 + k as f64 * 1e-3));
        let mut history = History::default();
        for (a, g, _) in &up_to {
            let s = history.solve(a, g, &q).unwrap();
            history.push(s.p);
        }
        let at_1s = {
            let mut h = history;
            h.solve(&a1, &g1, &q).unwrap()
        };
        assert!(at_1s.warm && at_1s.residual < 1e-10);
        let (mut chord, mut corrections, mut worst) = (0, 0, 0.0f64);
        let mut h = history;
        for (a, g, _) in &after {
            let s = h.solve(a, g, &q).unwrap();
            assert!(s.warm && s.residual < 1e-10);
            if s.newton_steps == 0 {
                chord += 1;
                corrections += s.chord_steps;
            }
            worst = worst.max(s.residual);
            h.push(s.p);
        }
        println!(
            "{label}: Newton from P(t - 1 ms) takes {} steps, residual {:.1e}; at t = 1 s the \
             sequence's solve takes {} chord and {} Newton steps, residual {:.1e}; from 1 s to \
             2 s, {chord} of {} solves by chord steps ({:.2} corrections on average), worst \
             residual {worst:.1e}",
            newton.newton_steps,
            newton.residual,
            at_1s.chord_steps,
            at_1s.newton_steps,
            at_1s.residual,
            after.len(),
            corrections as f64 / chord as f64,
        );
        c.bench_function(&format!("baseline: one Lyapunov solve ({label})"), |b| {
            b.iter(|| lyapunov(black_box(&(a1 - g1 * previous)), black_box(&q)))
        });
        c.bench_function(&format!("CARE cold solve ({label})"), |b| {
            b.iter(|| solve_cold(black_box(&a1), black_box(&g1), black_box(&q)))
        });
        // One iteration is one solve of the sequence from 1 s to 2 s, in order, cycling through
        // it across all samples (restarting from the state at 1 s after 2 s), so every sample
        // is a mean over a long stretch of the sequence, with the refactorizations and
        // fallbacks where they fall.
        let (mut h, mut k) = (history, 0);
        c.bench_function(&format!("CARE warm solve ({label})"), |b| {
            b.iter_custom(|iters| {
                let start = Instant::now();
                for _ in 0..iters {
                    if k == after.len() {
                        h = history;
                        k = 0;
                    }
                    let (a, g, _) = &after[k];
                    let s = h.solve(black_box(a), black_box(g), black_box(&q)).unwrap();
                    h.push(black_box(s.p));
                    k += 1;
                }
                start.elapsed()
            })
        });
        c.bench_function(&format!("CARE warm solve at t = 1 s ({label})"), |b| {
            b.iter(|| {
                let mut h = *black_box(&history);
                h.solve(black_box(&a1), black_box(&g1), black_box(&q))
            })
        });
        c.bench_function(
            &format!("CARE warm solve, Newton from P(t - 1 ms) ({label})"),
            |b| {
                b.iter(|| {
                    solve(
                        black_box(&a1),
                        black_box(&g1),
                        black_box(&q),
                        Some(black_box(&previous)),
                    )
                })
            },
        );
    }
    export(&exported);
}

criterion_group!(benches, bench);
criterion_main!(benches);
