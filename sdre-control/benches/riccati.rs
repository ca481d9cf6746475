//! Riccati solves on the arm's own matrices along a quintic (Table 5 set 4, Table 5 weights),
//! torque mode and motor mode: a cold solve, and a warm solve from the solution 1 ms earlier
//! on the trajectory, as the SDRE sequence does. Baseline in the same run: one Lyapunov solve
//! (the unit of work of a Newton–Kleinman step).
//!
//! `cargo bench -p sdre-control`

use arm_model::arm::ArmDynamics;
use arm_model::params::PlantParams;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector3};
use sdre_control::riccati::{lyapunov, solve, solve_cold, Matrix6};
use sdre_control::sdc::{on_speeds, tracking_error_sdc};
use sdre_control::trajectory::{Boundary, Quintic};
use std::hint::black_box;

/// (A, G, M⁻¹) at t and at t + 1 ms along the quintic.
fn problems(dynamics: &ArmDynamics, t: f64) -> [(Matrix6, Matrix6, Matrix3<f64>); 2] {
    let z = Boundary {
        q: 0.0,
        qd: 0.0,
        qdd: 0.0,
    };
    let g = Boundary {
        q: std::f64::consts::FRAC_PI_6,
        qd: 0.0,
        qdd: 0.0,
    };
    let traj = Quintic::new(0.0, 2.0, [z; 3], [g; 3]);
    let r_inv = Matrix3::from_diagonal(&Vector3::repeat(1.0 / 0.05));
    [t, t + 1e-3].map(|s| {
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
        let [(a0, g0, _), (a1, g1, m_inv1)] = problems(&dynamics, 1.0);
        let previous = solve_cold(&a0, &g0, &q).unwrap().p;
        exported.push((label, a1, m_inv1, previous));
        let warm = solve(&a1, &g1, &q, Some(&previous)).unwrap();
        assert!(warm.warm && warm.residual < 1e-10);
        println!(
            "{label}: warm solve takes {} Newton steps, residual {:.1e}",
            warm.newton_steps, warm.residual
        );
        c.bench_function(&format!("baseline: one Lyapunov solve ({label})"), |b| {
            b.iter(|| lyapunov(black_box(&(a1 - g1 * previous)), black_box(&q)))
        });
        c.bench_function(&format!("CARE cold solve ({label})"), |b| {
            b.iter(|| solve_cold(black_box(&a1), black_box(&g1), black_box(&q)))
        });
        c.bench_function(&format!("CARE warm solve ({label})"), |b| {
            b.iter(|| {
                solve(
                    black_box(&a1),
                    black_box(&g1),
                    black_box(&q),
                    Some(black_box(&previous)),
                )
            })
        });
    }
    export(&exported);
}

criterion_group!(benches, bench);
criterion_main!(benches);
