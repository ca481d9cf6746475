//! Dormand–Prince 5(4) with adaptive step size, for the plant's integration.
//!
//! Why not a crate: `ode_solvers`' Dopri5 allocates its output vectors on every call, restarts
//! its step-size control each call and keeps its controller state private, and `diffsol` brings
//! a large sparse/implicit stack. An FMU integrates one communication step per call, must carry
//! the step-size proposal from one call to the next (so results do not depend on the
//! communication step beyond the tolerance), must store that state in an FMU state, and must
//! not allocate on the hot path. That is about 150 lines, written here on statically sized
//! vectors.
//!
//! Method: Dormand & Prince (1980) coefficients, FSAL, the error norm and the PI step-size
//! controller of Hairer, Nørsett & Wanner, "Solving ODEs I", section II.4 (β = 0.04). The
//! electrical time constant L_a/R_a ≈ 0.74 ms is far inside DP5's stability region at the step
//! sizes a 1e-9 tolerance needs, so an explicit method is efficient here.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Tolerances and limits of one integration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tolerance {
    /// Relative tolerance.
    pub rel: f64,
    /// Absolute tolerance (same units as the state).
    pub abs: f64,
    /// Accepted plus rejected steps allowed in one call before it gives up.
    pub max_steps: u64,
}

/// Why an integration stopped early. `reached` is the time up to which the state is valid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OdeError {
    /// The step size fell below the resolution of t (a singularity or a non-physical model).
    StepTooSmall { reached: f64 },
    /// The right-hand side returned a non-finite value.
    NonFinite { reached: f64 },
    /// More than `max_steps` steps were needed.
    TooManySteps { reached: f64 },
}

impl std::fmt::Display for OdeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OdeError::StepTooSmall { reached } => {
                write!(f, "integrator step size underflow at t = {reached}")
            }
            OdeError::NonFinite { reached } => {
                write!(f, "the model's derivative is not finite at t = {reached}")
            }
            OdeError::TooManySteps { reached } => write!(
                f,
                "too many integrator steps in one communication step (stopped at t = {reached}); \
                 use a smaller communication step"
            ),
        }
    }
}

impl OdeError {
    /// The time up to which the state is valid.
    pub fn reached(&self) -> f64 {
        match *self {
            OdeError::StepTooSmall { reached }
            | OdeError::NonFinite { reached }
            | OdeError::TooManySteps { reached } => reached,
        }
    }
}

/// Counters of one call, for diagnostics and benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    pub accepted: u64,
    pub rejected: u64,
}

/// The integrator's memory between calls: the next step-size proposal and the previous error
/// (for the PI controller). Zero means "choose an initial step".
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Dopri5 {
    h: f64,
    err_prev: f64,
}

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A2: [f64; 1] = [1.0 / 5.0];
const A3: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
const A4: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
const A5: [f64; 4] = [
    19372.0 / 6561.0,
    -25360.0 / 2187.0,
    64448.0 / 6561.0,
    -212.0 / 729.0,
];
const A6: [f64; 5] = [
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
];
/// Fifth-order weights (also row 7 of A: first same as last).
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// b − b̂, the embedded error estimate's weights.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;
const ALPHA: f64 = 0.2 - 0.75 * BETA;

fn combine<const N: usize>(
    x: &SVector<f64, N>,
    h: f64,
    coeffs: &[f64],
    k: &[SVector<f64, N>; 7],
) -> SVector<f64, N> {
    let mut out = *x;
    for (c, ki) in coeffs.iter().zip(k) {
        if *c != 0.0 {
            out.axpy(h * c, ki, 1.0);
        }
    }
    out
}

impl Dopri5 {
    /// Integrates ẋ = f(t, x) from `t0` to `t_end`, updating `x` in place. On error, `x` holds
    /// the last accepted state at the reported time.
    pub fn integrate<const N: usize, F>(
        &mut self,
        f: F,
        t0: f64,
        x: &mut SVector<f64, N>,
        t_end: f64,
        tol: &Tolerance,
    ) -> Result<Stats, OdeError>
    where
        F: Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let f0 = f(t0, x);
        self.integrate_from(f, t0, x, f0, t_end, tol)
    }

    /// As [`Dopri5::integrate`], with ẋ at `t0` already known (`f0` = f(t0, x)).
    pub fn integrate_from<const N: usize, F>(
        &mut self,
        f: F,
        t0: f64,
        x: &mut SVector<f64, N>,
        f0: SVector<f64, N>,
        t_end: f64,
        tol: &Tolerance,
    ) -> Result<Stats, OdeError>
    where
        F: Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let mut stats = Stats::default();
        let mut t = t0;
        let mut k = [SVector::<f64, N>::zeros(); 7];
        k[0] = f0;
        if !k[0].iter().all(|v| v.is_finite()) {
            return Err(OdeError::NonFinite { reached: t });
        }
        let scale = |a: &SVector<f64, N>, b: &SVector<f64, N>| {
            SVector::<f64, N>::from_fn(|i, _| tol.abs + tol.rel * a[i].abs().max(b[i].abs()))
        };
        let rms = |v: &SVector<f64, N>, s: &SVector<f64, N>| {
            (v.component_div(s).norm_squared() / N as f64).sqrt()
        };
        if self.h <= 0.0 {
            self.h = initial_step(&f, t, x, &k[0], &scale, &rms);
        }
        while t < t_end {
            if stats.accepted + stats.rejected >= tol.max_steps {
                return Err(OdeError::TooManySteps { reached: t });
            }
            let remaining = t_end - t;
            let last = self.h >= remaining * (1.0 - 1e-12);
            let h = if last { remaining } else { self.h };
            if h <= 16.0 * f64::EPSILON * t.abs().max(1e-300) {
                return Err(OdeError::StepTooSmall { reached: t });
            }
            k[1] = f(t + C[1] * h, &combine(x, h, &A2, &k));
            k[2] = f(t + C[2] * h, &combine(x, h, &A3, &k));
            k[3] = f(t + C[3] * h, &combine(x, h, &A4, &k));
            k[4] = f(t + C[4] * h, &combine(x, h, &A5, &k));
            k[5] = f(t + C[5] * h, &combine(x, h, &A6, &k));
            let x_new = combine(x, h, &B, &k);
            k[6] = f(t + h, &x_new);
            let err_vec = combine(&SVector::zeros(), h, &E, &k);
            let err = rms(&err_vec, &scale(x, &x_new));
            if !err.is_finite() {
                // A stage left the model's domain: retry smaller, as for a large error.
                self.h = h * FAC_MIN;
                stats.rejected += 1;
                continue;
            }
            if err <= 1.0 {
                let err_prev = self.err_prev.max(1e-4);
                let fac = SAFETY * err.max(1e-10).powf(-ALPHA) * err_prev.powf(BETA);
                let h_next = h * fac.clamp(FAC_MIN, FAC_MAX);
                self.err_prev = err.max(1e-4);
                stats.accepted += 1;
                *x = x_new;
                k[0] = k[6];
                if last {
                    // The last step was cut to land on t_end; keep the untruncated proposal.
                    self.h = self.h.max(h_next);
                    break;
                }
                t += h;
                self.h = h_next;
            } else {
                let fac = SAFETY * err.powf(-ALPHA);
                self.h = h * fac.clamp(FAC_MIN, 1.0);
                stats.rejected += 1;
            }
        }
        Ok(stats)
    }
}

/// Hairer's starting step (Solving ODEs I, II.4, algorithm "hinit"), order 5.
fn initial_step<const N: usize, F, S, R>(
    f: &F,
    t: f64,
    x: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    scale: &S,
    rms: &R,
) -> f64
where
    F: Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
    S: Fn(&SVector<f64, N>, &SVector<f64, N>) -> SVector<f64, N>,
    R: Fn(&SVector<f64, N>, &SVector<f64, N>) -> f64,
{
    let sc = scale(x, x);
    let d0 = rms(x, &sc);
    let d1 = rms(f0, &sc);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let x1 = x + f0 * h0;
    let f1 = f(t + h0, &x1);
    let d2 = rms(&(f1 - f0), &sc) / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / 5.0)
    };
    (100.0 * h0).min(h1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    const TOL: Tolerance = Tolerance {
        rel: 1e-10,
        abs: 1e-12,
        max_steps: 1_000_000,
    };

    #[test]
    fn harmonic_oscillator_matches_the_exact_solution() {
        let f = |_t: f64, x: &Vector2<f64>| Vector2::new(x[1], -x[0]);
        let mut x = Vector2::new(1.0, 0.0);
        let mut ode = Dopri5::default();
        let mut t = 0.0;
        for _ in 0..100 {
            ode.integrate(f, t, &mut x, t + 0.1, &TOL).unwrap();
            t += 0.1;
        }
        assert!((x[0] - t.cos()).abs() < 1e-8 && (x[1] + t.sin()).abs() < 1e-8);
    }

    #[test]
    fn fifth_order_convergence() {
        // Global error of a fixed-tolerance run falls about 10^(5/ (5+1)) per decade of tol.
        let f = |t: f64, x: &SVector<f64, 1>| SVector::<f64, 1>::new(-2.0 * t * x[0]);
        let run = |rel: f64| {
            let mut x = SVector::<f64, 1>::new(1.0);
            let tol = Tolerance {
                rel,
                abs: rel,
                max_steps: 1_000_000,
            };
            Dopri5::default()
                .integrate(f, 0.0, &mut x, 2.0, &tol)
                .unwrap();
            (x[0] - (-4.0f64).exp()).abs()
        };
        let (e6, e9) = (run(1e-6), run(1e-9));
        assert!(e6 < 1e-5 && e9 < 1e-8, "{e6} {e9}");
        assert!(e9 < e6 / 100.0);
    }

    #[test]
    fn non_finite_rhs_is_an_error_not_nan() {
        let f = |t: f64, x: &SVector<f64, 1>| SVector::<f64, 1>::new(1.0 / (1.0 - t) + x[0] * 0.0);
        let mut x = SVector::<f64, 1>::new(0.0);
        let r = Dopri5::default().integrate(f, 0.0, &mut x, 2.0, &TOL);
        assert!(r.is_err());
        assert!(x[0].is_finite());
    }

    #[test]
    fn step_limit_is_reported() {
        let f = |_t: f64, x: &Vector2<f64>| Vector2::new(x[1], -x[0]);
        let mut x = Vector2::new(1.0, 0.0);
        let tol = Tolerance {
            max_steps: 10,
            ..TOL
        };
        let r = Dopri5::default().integrate(f, 0.0, &mut x, 1e3, &tol);
        assert!(matches!(r, Err(OdeError::TooManySteps { .. })));
    }
}
