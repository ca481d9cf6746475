//! What the continuous and the discrete Riccati solvers share: Newton's method in
//! defect-correction form, the chord method with a kept factorization, and the memory of an
//! SDRE sequence ([`History`]), generic over the [`Equation`].
//!
//! - **Newton** ([`newton`]): from a stabilizing Pₖ, each step solves J(Fₖ)(Δ) + Res(Pₖ) = 0
//!   exactly, J the Jacobian of the Riccati map at the closed loop Fₖ of Pₖ (the Lyapunov
//!   operator for the CARE: Newton–Kleinman, Kleinman 1968; the Stein operator for the DARE:
//!   Newton–Hewer, Hewer 1971), as a 21×21 linear system in the unknowns of the symmetric Δ.
//!   Solving for the small correction rather than for Pₖ₊₁ keeps the solver's rounding relative
//!   to Δ, which matters for the badly conditioned torque-mode problems. Along an SDRE
//!   trajectory two or three steps reach round-off.
//! - **SDRE sequences** ([`History::solve`]): the chord method, or simplified Newton (Kelley,
//!   *Iterative Methods for Linear and Nonlinear Equations*, SIAM 1995, §5.4), with the Jacobian
//!   frozen at an earlier closed loop F₀ of the sequence. [`History`] keeps the inverse of F₀'s
//!   operator; from the extrapolation 3Pₖ − 3Pₖ₋₁ + Pₖ₋₂ of the last three solutions, each
//!   correction solves J(F₀)(Δ) + Res(P) = 0 by one 21×21 matrix-vector product, so a solve
//!   costs a few residual evaluations instead of building and factoring an operator per step.
//!   The iteration converges linearly at a rate of about the relative change of the closed loop
//!   since F₀ (1e-4 to 1e-2 at 1 ms steps); it stops at the relative residual 1e-13, or when a
//!   correction gains less than a factor 2 (round-off). When the rate climbs above 1e-2 the
//!   operator is refactored at the new solution; when the chord steps do not reach 1e-12 (a
//!   jump in A, a failed previous update, a new sample time), Newton runs from the
//!   extrapolation, then from Pₖ, then the cold start, and the factorization of its last step is
//!   kept. The stored inverse only affects the rate: the accuracy reached is set by the residual
//!   evaluation, as for Newton.
//!
//! Every path ends with the stabilizing test and the residual of the P returned.

use super::symmetric::{from_unknowns, SymmetricLu};
use super::{all_finite, Matrix6, RiccatiError, Solution};
use std::marker::PhantomData;

/// Relative size of a Newton correction after which the iteration stops: convergence is
/// quadratic, so what remains after a correction of 1e-11 is far below round-off (and the stall
/// test below catches the ill-conditioned cases where rounding ends convergence first). Stopping
/// here rather than at the stall saves one operator solve per warm start.
const CONVERGED: f64 = 1e-11;
/// Below this relative size, a correction that does not shrink ends Newton's iteration.
const STALL_SCALE: f64 = 1e-6;
pub(crate) const MAX_NEWTON_WARM: u32 = 8;
pub(crate) const MAX_NEWTON_COLD: u32 = 30;
/// The chord method stops at this relative residual…
const CHORD_TARGET: f64 = 1e-13;
/// …and gives up after this many corrections, or when a correction reduces the residual by less
/// than the factor `CHORD_STALL`; its result is used if its residual is below `CHORD_ACCEPT` (the
/// acceptance bound of the Newton warm start), else Newton takes over.
pub(crate) const MAX_CHORD: u32 = 4;
const CHORD_STALL: f64 = 0.5;
pub(crate) const CHORD_ACCEPT: f64 = 1e-12;
/// Contraction factors are measured only from residuals above this (below it round-off, not
/// the frozen Jacobian, limits the contraction).
const CHORD_RATE_FLOOR: f64 = 1e-11;
/// A chord solve whose last correction contracted the residual by less than this factor
/// refactors the operator at its solution for the next solve.
const REFACTOR_RATE: f64 = 1e-2;

/// One evaluation of the Riccati residual at P.
pub struct Evaluation<C> {
    /// The right-hand side of the correction: −Res(P), symmetrized, on the 21 unknowns.
    pub(crate) rhs: [f64; 21],
    /// The relative residual.
    pub(crate) relative: f64,
    /// What the equation's stabilizing certificate needs (P G P for the CARE, the closed loop F
    /// and P F for the DARE).
    pub(crate) certificate: C,
}

/// A Riccati equation in the form the shared solvers need. Implemented by
/// [`Continuous`](super::continuous::Continuous) and [`Discrete`](super::discrete::Discrete).
pub trait Equation: std::fmt::Debug + 'static {
    /// What an evaluation keeps for the stabilizing test.
    type Certificate;
    /// The closed loop F of P (A − G P, or (I + G P)⁻¹ A).
    fn closed_loop(a: &Matrix6, g: &Matrix6, p: &Matrix6) -> Result<Matrix6, RiccatiError>;
    /// The factored Jacobian of the Riccati map at the closed loop `f`.
    #[doc(hidden)]
    fn jacobian(f: &Matrix6) -> Result<SymmetricLu, RiccatiError>;
    /// The residual matrix Res(P), symmetrized.
    fn residual_matrix(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> Matrix6;
    /// The relative residual of P.
    fn residual(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64;
    /// The residual for a chord step.
    #[doc(hidden)]
    fn evaluate(
        a: &Matrix6,
        g: &Matrix6,
        q: &Matrix6,
        p: &Matrix6,
    ) -> Evaluation<Self::Certificate>;
    /// Whether P is stabilizing, with the evaluation at P at hand.
    #[doc(hidden)]
    fn stabilizing(
        a: &Matrix6,
        g: &Matrix6,
        q: &Matrix6,
        p: &Matrix6,
        e: &Evaluation<Self::Certificate>,
    ) -> bool;
    /// Whether P is stabilizing.
    fn is_stabilizing(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> bool;
    /// A stabilizing first solution without any guess.
    fn initial(a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<Matrix6, RiccatiError>;
}

/// A closed-loop matrix and the LU factors of its Jacobian.
pub(crate) type Factored = (Matrix6, SymmetricLu);

/// Newton's method from `p`, which must be stabilizing, in defect-correction form: each step
/// solves J(Fₖ)(Δ) + Res(Pₖ) = 0 and sets Pₖ₊₁ = Pₖ + Δ. Stops when the correction no longer
/// shrinks (round-off reached). Returns P, its residual, the number of steps and the closed
/// loop and factors of the last step (for later chord steps).
pub(crate) fn newton<E: Equation>(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    mut p: Matrix6,
    max_steps: u32,
) -> Result<(Matrix6, f64, u32, Option<Factored>), RiccatiError> {
    let mut steps = 0;
    let mut last_change = f64::INFINITY;
    let mut kept = None;
    while steps < max_steps {
        let f = E::closed_loop(a, g, &p)?;
        let lu = E::jacobian(&f)?;
        let delta = lu.solve(&E::residual_matrix(a, g, q, &p))?;
        kept = Some((f, lu));
        let change = delta.norm();
        steps += 1;
        // A correction that does not shrink means round-off was reached, once the corrections
        // are small; far from the solution (a distant warm start) Newton's corrections may
        // grow before they converge quadratically, so it goes on there.
        if change.is_nan() || (change >= last_change && change <= STALL_SCALE * p.norm()) {
            break;
        }
        p += (delta + delta.transpose()) * 0.5;
        last_change = change;
        if change <= CONVERGED * p.norm() {
            break;
        }
    }
    Ok((p, E::residual(a, g, q, &p), steps, kept))
}

fn check_finite(a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<(), RiccatiError> {
    if all_finite(a) && all_finite(g) && all_finite(q) {
        Ok(())
    } else {
        Err(RiccatiError::NonFinite)
    }
}

fn finish<E: Equation>(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    (p, residual, newton_steps): (Matrix6, f64, u32),
    warm: bool,
) -> Result<Solution, RiccatiError> {
    if !all_finite(&p) || !residual.is_finite() || !E::is_stabilizing(a, g, q, &p) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    Ok(Solution {
        p,
        residual,
        newton_steps,
        chord_steps: 0,
        warm,
    })
}

/// Cold start: the equation's initial solution, then Newton refinement.
pub(crate) fn cold<E: Equation>(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
) -> Result<(Solution, Option<Factored>), RiccatiError> {
    check_finite(a, g, q)?;
    let p = E::initial(a, g, q)?;
    if !all_finite(&p) || !E::is_stabilizing(a, g, q, &p) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    let (p, residual, steps, kept) = newton::<E>(a, g, q, p, MAX_NEWTON_COLD)?;
    Ok((finish::<E>(a, g, q, (p, residual, steps), false)?, kept))
}

/// Warm start: Newton from `p0` (a solution for nearby data). Fails with
/// `NoStabilizingSolution` if `p0` does not stabilize the new (A, G).
pub(crate) fn warm<E: Equation>(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    p0: &Matrix6,
) -> Result<(Solution, Option<Factored>), RiccatiError> {
    check_finite(a, g, q)?;
    if !E::is_stabilizing(a, g, q, p0) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    let (p, residual, steps, kept) = newton::<E>(a, g, q, *p0, MAX_NEWTON_WARM)?;
    Ok((finish::<E>(a, g, q, (p, residual, steps), true)?, kept))
}

/// Solves with a warm start from `previous` when given, falling back to the cold start.
pub(crate) fn solve<E: Equation>(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    previous: Option<&Matrix6>,
) -> Result<Solution, RiccatiError> {
    if let Some(p0) = previous {
        if let Ok((s, _)) = warm::<E>(a, g, q, p0) {
            if s.residual <= CHORD_ACCEPT {
                return Ok(s);
            }
        }
    }
    cold::<E>(a, g, q).map(|(s, _)| s)
}

/// The entry points of an equation's module, `solve_cold`, `solve_warm` and `solve`, written
/// once for both equations: `$cold` and `$newton` name its cold start and its Newton method in
/// their documentation.
macro_rules! entry_points {
    ($equation:ty, $cold:literal, $newton:literal) => {
        #[doc = concat!("Cold start: ", $cold, ", then ", $newton, " refinement.")]
        pub fn solve_cold(a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<Solution, RiccatiError> {
            $crate::riccati::history::cold::<$equation>(a, g, q).map(|(s, _)| s)
        }

        #[doc = concat!("Warm start: ", $newton, " from `p0` (a solution for nearby data). ")]
        /// Fails with `NoStabilizingSolution` if `p0` does not stabilize the new (A, G).
        pub fn solve_warm(
            a: &Matrix6,
            g: &Matrix6,
            q: &Matrix6,
            p0: &Matrix6,
        ) -> Result<Solution, RiccatiError> {
            $crate::riccati::history::warm::<$equation>(a, g, q, p0).map(|(s, _)| s)
        }

        /// Solves with a warm start from `previous` when given, falling back to the cold start.
        pub fn solve(
            a: &Matrix6,
            g: &Matrix6,
            q: &Matrix6,
            previous: Option<&Matrix6>,
        ) -> Result<Solution, RiccatiError> {
            $crate::riccati::history::solve::<$equation>(a, g, q, previous)
        }
    };
}
pub(crate) use entry_points;

/// A closed-loop matrix F and the inverse of its Jacobian operator: frozen by the chord method
/// and kept from one solve of a sequence to the next. The inverse is formed explicitly, from
/// the LU factors, because it is applied many times: a chord correction is then one 21×21
/// matrix-vector product (its rounding only perturbs the contraction factor, not the accuracy
/// reached, which the residual evaluation sets). Serialized as F alone; deserializing
/// refactors F, which reproduces the inverse bit for bit (the factorization is deterministic).
pub(crate) struct Chord<E> {
    pub(crate) f: Matrix6,
    /// Columns of the inverse operator on the 21 unknowns.
    pub(crate) inverse: [[f64; 21]; 21],
    equation: PhantomData<E>,
}

impl<E> Clone for Chord<E> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<E> Copy for Chord<E> {}

impl<E: Equation> Chord<E> {
    fn new(f: Matrix6) -> Result<Self, RiccatiError> {
        Chord::from_lu(f, &E::jacobian(&f)?)
    }

    /// From the factors of the operator of `f`.
    fn from_lu(f: Matrix6, lu: &SymmetricLu) -> Result<Self, RiccatiError> {
        let inverse = lu.inverse();
        if !inverse.iter().flatten().all(|v| v.is_finite()) {
            return Err(RiccatiError::Singular);
        }
        Ok(Chord {
            f,
            inverse,
            equation: PhantomData,
        })
    }
}

impl<E> Chord<E> {
    /// The symmetric Δ with J(F₀)(Δ) = B, B given by its 21 unknowns `rhs`.
    fn solve(&self, rhs: &[f64; 21]) -> Matrix6 {
        let mut x = [0.0; 21];
        for (column, b) in self.inverse.iter().zip(rhs) {
            for (x, m) in x.iter_mut().zip(column) {
                *x += m * b;
            }
        }
        from_unknowns(&x)
    }
}

impl<E> PartialEq for Chord<E> {
    /// The factors are a function of F.
    fn eq(&self, other: &Self) -> bool {
        self.f == other.f
    }
}

impl<E> std::fmt::Debug for Chord<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chord")
            .field("f", &self.f)
            .finish_non_exhaustive()
    }
}

impl<E> serde::Serialize for Chord<E> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.f.serialize(serializer)
    }
}

impl<'de, E: Equation> serde::Deserialize<'de> for Chord<E> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let f = Matrix6::deserialize(deserializer)?;
        Chord::new(f).map_err(serde::de::Error::custom)
    }
}

/// The chord method (simplified Newton; Kelley 1995, §5.4): from `p`, corrections Δ with
/// J(F₀)(Δ) + Res(Pₖ) = 0 for the fixed F₀ of `chord`, whose factorization is reused, so a step
/// costs one residual and one 21×21 product instead of building and factoring a new operator.
/// Converges linearly, at a rate of about ‖F − F₀‖ relative to the distance of the closed loop
/// from instability, which along an SDRE sequence is small. Stops at the relative residual
/// `CHORD_TARGET`, or when the residual no longer shrinks fast enough; returns P, the slot of
/// `evaluations` that holds its evaluation, the number of corrections and the last contraction
/// factor, or None if it did not reach `CHORD_ACCEPT`. The evaluations (up to 750 bytes) stay in
/// the two slots the caller provides, alternately, instead of being moved along: the iteration's
/// copies were a tenth of a sampled controller step.
fn chord<E: Equation>(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    chord: &Chord<E>,
    mut p: Matrix6,
    evaluations: &mut [Option<Evaluation<E::Certificate>>; 2],
) -> Option<(Matrix6, usize, u32, f64)> {
    let mut last = f64::INFINITY;
    let mut rate: f64 = 0.0;
    let mut best: Option<(Matrix6, usize, u32)> = None;
    for steps in 0..=MAX_CHORD {
        let slot = steps as usize % 2;
        let e = evaluations[slot].insert(E::evaluate(a, g, q, &p));
        let relative = e.relative;
        if !relative.is_finite() {
            break;
        }
        if last > CHORD_RATE_FLOOR {
            // Contraction of a correction well above round-off: the quality of F₀.
            rate = rate.max(relative / last);
        }
        if relative >= last * CHORD_STALL {
            // Contracting too slowly, or diverging: round-off reached, or F too far from F₀.
            break;
        }
        let done = relative <= CHORD_TARGET || steps == MAX_CHORD;
        let delta = (!done).then(|| chord.solve(&e.rhs));
        best = Some((p, slot, steps));
        let Some(delta) = delta else {
            break;
        };
        last = relative;
        // Δ is symmetric by construction (it is built from the 21 unknowns).
        p += delta;
    }
    let (p, slot, steps) = best?;
    let accepted = evaluations[slot].as_ref()?.relative <= CHORD_ACCEPT;
    accepted.then_some((p, slot, steps, rate))
}

/// The memory of an SDRE sequence for the next solve: the last three solutions, and the
/// factored Jacobian the chord method reuses (serialized as its closed-loop matrix,
/// refactored on deserialization, so a restored sequence continues bit for bit).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(bound = "E: Equation")]
pub struct History<E> {
    last: Option<Matrix6>,
    before: Option<Matrix6>,
    earlier: Option<Matrix6>,
    pub(crate) chord: Option<Chord<E>>,
}

impl<E> Default for History<E> {
    fn default() -> Self {
        History {
            last: None,
            before: None,
            earlier: None,
            chord: None,
        }
    }
}

impl<E> Clone for History<E> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<E> Copy for History<E> {}

impl<E> PartialEq for History<E> {
    fn eq(&self, other: &Self) -> bool {
        (self.last, self.before, self.earlier, &self.chord)
            == (other.last, other.before, other.earlier, &other.chord)
    }
}

impl<E: Equation> History<E> {
    pub fn last(&self) -> Option<&Matrix6> {
        self.last.as_ref()
    }

    pub fn push(&mut self, p: Matrix6) {
        self.earlier = self.before;
        self.before = self.last.replace(p);
    }

    /// Makes `self` equal to `source` without copying the kept factorization (3.8 kB) when
    /// `self` already holds the same one (same F bit for bit, hence the same factors). The
    /// controller FMU brings its working gain state back to the committed one after every
    /// update, and the factorization changes only when it is refreshed.
    pub fn assign_from(&mut self, source: &History<E>) {
        // The other design's history stays empty: nothing to copy (an Option copies all its
        // bytes, None too).
        let empty = |h: &History<E>| h.last.is_none() && h.chord.is_none();
        if empty(self) && empty(source) {
            return;
        }
        let History {
            last,
            before,
            earlier,
            chord,
        } = source;
        (self.last, self.before, self.earlier) = (*last, *before, *earlier);
        let same = |a: &Chord<E>, b: &Chord<E>| {
            a.f.iter()
                .zip(b.f.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        };
        // Assigning an Option copies all its bytes, None too: only assign what differs.
        match (&self.chord, chord) {
            (Some(mine), Some(theirs)) if same(mine, theirs) => {}
            (None, None) => {}
            _ => self.chord = *chord,
        }
    }

    /// Whether a factorization for chord steps is kept.
    pub fn has_factorization(&self) -> bool {
        self.chord.is_some()
    }

    /// Solves the next equation of the sequence. The first guess is the quadratic extrapolation
    /// 3Pₖ − 3Pₖ₋₁ + Pₖ₋₂ (its error is third order in the step), else the linear 2Pₖ − Pₖ₋₁,
    /// else Pₖ. From it:
    ///
    /// 1. chord steps with the kept factorization, if any (see the module documentation); the
    ///    result must reach the relative residual `CHORD_ACCEPT` and be stabilizing. If they
    ///    contracted slower than `REFACTOR_RATE`, the operator of the new closed loop is
    ///    factored and kept for the next solve;
    /// 2. else Newton from the guess, then from Pₖ, then the cold start; the factorization of
    ///    the last Newton step is kept.
    ///
    /// The solution is not recorded: call `push`. Only the kept factorization changes here.
    pub fn solve(
        &mut self,
        a: &Matrix6,
        g: &Matrix6,
        q: &Matrix6,
    ) -> Result<Solution, RiccatiError> {
        check_finite(a, g, q)?;
        let guess = match (&self.last, &self.before, &self.earlier) {
            (Some(last), Some(before), Some(earlier)) => Some((last - before) * 3.0 + earlier),
            (Some(last), Some(before), _) => Some(last * 2.0 - before),
            (Some(last), None, _) => Some(*last),
            _ => None,
        };
        if let (Some(p0), Some(kept)) = (&guess, &self.chord) {
            let mut evaluations = [None, None];
            if let Some((p, slot, chord_steps, rate)) = chord(a, g, q, kept, *p0, &mut evaluations)
            {
                let e = evaluations[slot].as_ref().expect("chord's slot");
                if E::stabilizing(a, g, q, &p, e) {
                    if rate > REFACTOR_RATE {
                        if let Ok(fresh) = E::closed_loop(a, g, &p).and_then(Chord::new) {
                            self.chord = Some(fresh);
                        }
                    }
                    return Ok(Solution {
                        p,
                        residual: e.relative,
                        newton_steps: 0,
                        chord_steps,
                        warm: true,
                    });
                }
            }
        }
        let mut attempt = |p0: &Matrix6| match warm::<E>(a, g, q, p0) {
            Ok((s, kept)) if s.residual <= CHORD_ACCEPT => {
                keep(&mut self.chord, kept);
                Some(s)
            }
            _ => None,
        };
        if let Some(p0) = &guess {
            if let Some(s) = attempt(p0) {
                return Ok(s);
            }
        }
        if let (Some(last), Some(_)) = (&self.last, &self.before) {
            if let Some(s) = attempt(last) {
                return Ok(s);
            }
        }
        let (s, kept) = cold::<E>(a, g, q)?;
        keep(&mut self.chord, kept);
        Ok(s)
    }
}

/// Keeps the last factorization of a Newton solve for the chord steps of the next.
fn keep<E: Equation>(slot: &mut Option<Chord<E>>, factored: Option<Factored>) {
    if let Some((f, lu)) = factored {
        if let Ok(chord) = Chord::from_lu(f, &lu) {
            *slot = Some(chord);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::riccati::continuous::Continuous;
    use crate::riccati::discrete::Discrete;
    use crate::sampled::tracking_error_pair;
    use crate::sdc::{on_speeds, tracking_error_sdc};
    use crate::trajectory::Quintic;
    use arm_model::arm::ArmDynamics;
    use arm_model::params::PlantParams;
    use nalgebra::{Matrix3, Vector3};

    const TABLE5_Q: [f64; 6] = [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0];
    const TABLE5_R: f64 = 0.05;

    /// The controller's SDRE problems along the Table 5 set 4 quintic every `h` seconds from 0
    /// to 2.5 s (torque or motor mode, Table 5 weights): the CARE of the tracking-error SDC, or
    /// with `E` = Discrete the DARE of its zero-order-hold pair for the step h (weights Q h,
    /// R h; the back-EMF damping in the plant in motor mode). Returns the (A, G) and Q.
    fn sequence<E: 'static>(motors: bool, h: f64) -> (Vec<(Matrix6, Matrix6)>, Matrix6) {
        let discrete = std::any::TypeId::of::<E>() == std::any::TypeId::of::<Discrete>();
        let params = PlantParams::default();
        let (dynamics, back_emf) = if motors {
            let m = &params.motors;
            let emf = Vector3::from_fn(|k, _| m[k].back_emf_damping());
            (ArmDynamics::with_motors(&params.arm, m), Some(emf))
        } else {
            (ArmDynamics::bare(&params.arm), None)
        };
        let traj = Quintic::rest_to_rest(0.0, 2.0, [0.0; 3], [std::f64::consts::FRAC_PI_6; 3]);
        let q = Matrix6::from_diagonal(&TABLE5_Q.into());
        let problems = (0..=(2.5 / h).round() as usize).map(|k| {
            let r = traj.at(k as f64 * h);
            if discrete {
                let (a, b) =
                    tracking_error_pair(&dynamics, back_emf.as_ref(), &r.q, &r.qd, h).unwrap();
                (a, b * b.transpose() / (TABLE5_R * h))
            } else {
                let (a, m_inv) = tracking_error_sdc(&dynamics, &r.q, &r.qd).unwrap();
                let r_inv = Matrix3::from_diagonal(&Vector3::repeat(1.0 / TABLE5_R));
                (a, on_speeds(&(m_inv * r_inv * m_inv)))
            }
        });
        (problems.collect(), if discrete { q * h } else { q })
    }

    /// The history after solving (and recording) each problem in turn.
    fn solved_along<E: Equation>(problems: &[(Matrix6, Matrix6)], q: &Matrix6) -> History<E> {
        let mut history = History::default();
        for (a, g) in problems {
            let s = history.solve(a, g, q).unwrap();
            history.push(s.p);
        }
        history
    }

    fn chord_steps_solve_the_sdre_sequence<E: Equation>(h: f64) {
        for motors in [false, true] {
            let (problems, q) = sequence::<E>(motors, h);
            let mut history = History::<E>::default();
            let (mut chord_solves, mut refactors, mut worst) = (0, 0, 0.0f64);
            let mut corrections = 0;
            for (k, (a, g)) in problems.iter().enumerate() {
                let kept = history.chord.map(|c| c.f);
                let s = history.solve(a, g, &q).unwrap();
                if k > 0 {
                    // From the second solve on, a factorization is kept and the chord steps
                    // solve the equation: no Newton step, at most MAX_CHORD corrections.
                    assert_eq!((s.newton_steps, s.warm), (0, true), "step {k}");
                    assert!(s.chord_steps <= MAX_CHORD);
                    chord_solves += 1;
                    corrections += s.chord_steps;
                    if kept != history.chord.map(|c| c.f) {
                        refactors += 1;
                    }
                }
                // The residual bound, and the residual reported is P's.
                assert!(s.residual <= CHORD_ACCEPT, "step {k}: {:e}", s.residual);
                // Recomputed with full products: the same residual up to round-off (the
                // CARE's chord evaluation skips G's zero blocks), within 1e-10.
                let recomputed = E::residual(a, g, &q, &s.p);
                assert!(recomputed <= 1e-10, "step {k}: {recomputed:e}");
                assert!(
                    (recomputed - s.residual).abs() <= 1e-12,
                    "step {k}: {recomputed:e}"
                );
                assert!(E::is_stabilizing(a, g, &q, &s.p));
                // The same solution as Newton from the cold start.
                let reference = cold::<E>(a, g, &q).unwrap().0.p;
                let diff = (s.p - reference).norm() / reference.norm();
                assert!(diff <= 1e-11, "step {k}: {diff:e}");
                worst = worst.max(s.residual);
                history.push(s.p);
            }
            assert_eq!(chord_solves, problems.len() - 1);
            // The factorization is renewed now and then, not at every step.
            assert!(
                refactors > 0 && refactors * 10 < chord_solves,
                "{refactors}"
            );
            println!(
                "motors {motors}: {:.2} corrections per solve, {refactors} refactorizations, worst residual {worst:.1e}",
                f64::from(corrections) / chord_solves as f64
            );
        }
    }

    #[test]
    fn chord_steps_solve_the_care_sequence() {
        chord_steps_solve_the_sdre_sequence::<Continuous>(1e-3);
    }

    #[test]
    fn chord_steps_solve_the_dare_sequence() {
        chord_steps_solve_the_sdre_sequence::<Discrete>(1e-3);
    }

    fn a_jump_in_a_falls_back_to_newton<E: Equation>(h: f64) {
        let (problems, q) = sequence::<E>(true, h);
        let mut history = solved_along::<E>(&problems[..1000], &q);
        // Far from the factored closed loop: A with its speed rows tripled (more damping for
        // the CARE, a different hold for the DARE), G halved.
        let (a, g) = problems[1000];
        let a_far = Matrix6::from_fn(|i, j| {
            if i % 2 == 1 {
                3.0 * a[(i, j)]
            } else {
                a[(i, j)]
            }
        });
        let a_far = if std::any::TypeId::of::<E>() == std::any::TypeId::of::<Discrete>() {
            a_far * 0.3
        } else {
            a_far
        };
        let g_far = g * 0.5;
        let kept = history.chord.unwrap().f;
        let s = history.solve(&a_far, &g_far, &q).unwrap();
        assert!(
            s.newton_steps > 0,
            "the chord steps should not converge here"
        );
        assert!(s.residual <= 1e-12 && E::is_stabilizing(&a_far, &g_far, &q, &s.p));
        let reference = cold::<E>(&a_far, &g_far, &q).unwrap().0.p;
        assert!((s.p - reference).norm() <= 1e-11 * reference.norm());
        // The Newton solve left its factorization: the same problem again (once the
        // extrapolation has forgotten the jump) takes chord steps.
        assert_ne!(history.chord.unwrap().f, kept);
        for _ in 0..3 {
            history.push(s.p);
        }
        let again = history.solve(&a_far, &g_far, &q).unwrap();
        assert_eq!(again.newton_steps, 0);
        assert!(again.residual <= 1e-12);
    }

    #[test]
    fn a_jump_in_a_falls_back_to_newton_and_renews_the_factorization() {
        a_jump_in_a_falls_back_to_newton::<Continuous>(1e-3);
        a_jump_in_a_falls_back_to_newton::<Discrete>(1e-3);
    }

    fn a_restored_history_continues_bit_for_bit<E: Equation>() {
        let (problems, q) = sequence::<E>(false, 1e-3);
        let mut history = solved_along::<E>(&problems[..500], &q);
        // postcard, as the FMU states (fixed little-endian floats).
        let bytes = postcard::to_stdvec(&history).unwrap();
        let mut restored: History<E> = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(restored, history);
        for (a, g) in &problems[500..600] {
            let s = history.solve(a, g, &q).unwrap();
            let r = restored.solve(a, g, &q).unwrap();
            assert_eq!(s, r);
            history.push(s.p);
            restored.push(r.p);
        }
        assert_eq!(
            restored.chord.unwrap().inverse,
            history.chord.unwrap().inverse
        );
    }

    #[test]
    fn a_restored_history_continues_bit_for_bit_in_both_equations() {
        a_restored_history_continues_bit_for_bit::<Continuous>();
        a_restored_history_continues_bit_for_bit::<Discrete>();
    }

    fn assign_from_makes_an_equal_history<E: Equation>() {
        // Along a sequence with refactorizations, a working copy brought back to the committed
        // history by assign_from solves exactly as the committed one does.
        let (problems, q) = sequence::<E>(false, 1e-3);
        let (mut committed, mut working) = (History::<E>::default(), History::<E>::default());
        let mut refreshed = 0;
        for (a, g) in &problems {
            working.assign_from(&committed);
            assert_eq!(working, committed);
            assert_eq!(
                working.chord.map(|c| c.inverse),
                committed.chord.map(|c| c.inverse)
            );
            let kept = committed.chord.map(|c| c.f);
            let s = working.solve(a, g, &q).unwrap();
            working.push(s.p);
            refreshed += usize::from(working.chord.map(|c| c.f) != kept);
            committed.assign_from(&working);
        }
        assert!(
            refreshed >= 2,
            "{refreshed} refactorizations: the test needs some"
        );
    }

    #[test]
    fn assign_from_makes_an_equal_history_in_both_equations() {
        assign_from_makes_an_equal_history::<Continuous>();
        assign_from_makes_an_equal_history::<Discrete>();
    }
}
