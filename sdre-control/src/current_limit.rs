//! The current limit of the voltage command (docs/model.md §11): each motor's held voltage is
//! kept inside the window that keeps its armature current within ±i_peak over the step.
//!
//! Over a step h with the voltage V held, the motor's current follows L di/dt = V − R i − e,
//! e = K_g N ω the back EMF, exactly as
//!
//! ```text
//! i_{k+1} = a i_k + (V_k − ē_k)/g,   a = e^{−h R/L},  g = R/(1 − a),
//! ```
//!
//! ē_k the back EMF averaged over the step with the weight e^{−(t_{k+1} − t) R/L} (e itself when
//! the speed is constant), and the current moves monotonically from i_k towards its end value,
//! so bounding i_{k+1} bounds the whole step: V_k ∈ [ē + g(−i_peak − a i_k), ē + g(i_peak − a i_k)].
//!
//! The plant's R and L differ from the nominal ones (±20 % in the uncertainty study), and the
//! speed the controller knows is an estimate, badly off while the observer converges (2 rad/s
//! in the default scenario's first steps, which puts 0.3 A on a window computed from it). So,
//! when the master wires the plant's currents to `i_meas`, the back EMF is not computed from the
//! speed but observed in the current: the last step gives ē_{k−1} = V_{k−1} − g (i_k − a i_{k−1})
//! exactly, the step before ē_{k−2}, and the coming step's is extrapolated,
//! ē_k ≈ 2 ē_{k−1} − ē_{k−2}. The window is the intersection of these windows over a grid of the
//! box R, L within ±20 % (each grid point with its own a, g and observed ē).
//!
//! Without a measured current ([`quasi_static_window`]), and at the first point, the back EMF
//! can only come from the estimated speed: the window is then the worst case, over R within
//! ±20 % and K_g within ±25 % (which also covers a speed estimate a few per cent off), of the
//! quasi-static current (V − K_g N ω̂)/R, or at the first point of the exact step response.
//! (A first design learned the one-step current model by a Kalman filter and bounded its
//! prediction, after a prototype on 50 plants with exact speeds; in the closed loop the
//! observer's early speed error defeated it: 1.60 A over 20 seeds.)

use arm_model::params::MotorParams;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The box of relative motor constants the windows cover: R and L within ±20 %; K = K_g N
/// within ±25 % where the back EMF comes from the estimated speed.
const R_BOX: [f64; 5] = [0.8, 0.9, 1.0, 1.1, 1.2];
const L_BOX: [f64; 2] = [0.8, 1.2];
const K_BOX: [f64; 2] = [0.75, 1.25];

/// K = K_g N, the back-EMF voltage per rad/s of joint speed.
fn back_emf(m: &MotorParams) -> f64 {
    m.k_g * m.n_gear
}

/// (a, g) of the step response at each point of the (R, L) box.
type Grid = [(f64, f64); R_BOX.len() * L_BOX.len()];

/// The [`Grid`] of motor `m` at the step `h` (a function of the step only: made once, not at
/// every point, where its ten exponentials a motor were most of the limit's cost).
fn grid(m: &MotorParams, h: f64) -> Grid {
    let mut grid = [(0.0, 0.0); R_BOX.len() * L_BOX.len()];
    let boxes = R_BOX
        .iter()
        .flat_map(|fr| L_BOX.iter().map(move |fl| (fr, fl)));
    for (point, (fr, fl)) in grid.iter_mut().zip(boxes) {
        let (r, l) = (fr * m.r_a, fl * m.l_a);
        let a = (-h * r / l).exp();
        *point = (a, r / (1.0 - a));
    }
    grid
}

/// The window for the back EMF `emf(a, g)` of each grid point, at the current `i`.
fn window(m: &MotorParams, grid: &Grid, i: f64, emf: impl Fn(f64, f64) -> f64) -> (f64, f64) {
    grid.iter()
        .fold((f64::NEG_INFINITY, f64::INFINITY), |(lo, hi), &(a, g)| {
            let e = emf(a, g);
            (
                lo.max(e + g * (-m.i_peak - a * i)),
                hi.min(e + g * (m.i_peak - a * i)),
            )
        })
}

/// Without a measured current: the worst case over the box of the quasi-static current
/// (V − K w)/R within ±i_peak.
pub fn quasi_static_window(m: &MotorParams, w: f64) -> (f64, f64) {
    let (r, k) = (R_BOX[0] * m.r_a, K_BOX.map(|f| f * back_emf(m) * w));
    (
        -r * m.i_peak + k[0].max(k[1]),
        r * m.i_peak + k[0].min(k[1]),
    )
}

/// `v` clipped into the window, then to ±V_max (the midpoint when the window is empty).
fn clip(m: &MotorParams, v: f64, (lo, hi): (f64, f64)) -> f64 {
    let v = if lo > hi {
        0.5 * (lo + hi)
    } else {
        v.clamp(lo, hi)
    };
    m.saturate(v)
}

/// A point of the loop: the measured currents and the voltages held from there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Sample {
    i: Vector3<f64>,
    v: Vector3<f64>,
}

/// What the limit learns from point to point: the samples of the last two points. A point's
/// [`CurrentLimit::limit`] returns them, and [`CurrentLimit::commit`] keeps them at the step
/// (so a point read twice learns once, and only these few bytes are copied around).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    last: Option<Sample>,
    before: Option<Sample>,
}

/// The limiter of the three motors: their nominal constants, the step, its grids, and the
/// samples learned.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurrentLimit {
    motors: [MotorParams; 3],
    h: f64,
    /// Each motor's grid at `h`.
    grids: [Grid; 3],
    samples: Samples,
}

impl CurrentLimit {
    /// A limiter for the nominal `motors` at the step `h`.
    pub fn new(motors: [MotorParams; 3], h: f64) -> Self {
        CurrentLimit {
            motors,
            h,
            grids: motors.map(|m| grid(&m, h)),
            samples: Samples::default(),
        }
    }

    /// The step the windows are for; another step forgets the samples (a and g are functions
    /// of the step).
    pub fn set_step(&mut self, h: f64) {
        if h != self.h {
            *self = CurrentLimit::new(self.motors, h);
        }
    }

    /// The voltages to hold over the next step: `v` (already within ±V_max) limited, with the
    /// measured currents `i` when the master provides them, else from the estimated speeds
    /// `w` and, where finite, the second estimates `w_alt` (the angles' difference quotient
    /// over the last step, which the observer's start transient does not disturb): the window
    /// then holds for both. Also returns the samples to [`Self::commit`] at the step.
    pub fn limit(
        &self,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        w_alt: &Vector3<f64>,
        i: Option<&Vector3<f64>>,
    ) -> (Vector3<f64>, Samples) {
        let Some(i) = i else {
            let limited = Vector3::from_fn(|k, _| {
                let m = &self.motors[k];
                let (mut lo, mut hi) = quasi_static_window(m, w[k]);
                if w_alt[k].is_finite() {
                    let (lo_alt, hi_alt) = quasi_static_window(m, w_alt[k]);
                    (lo, hi) = (lo.max(lo_alt), hi.min(hi_alt));
                }
                clip(m, v[k], (lo, hi))
            });
            return (limited, self.samples);
        };
        let Samples { last, before } = self.samples;
        let limited = Vector3::from_fn(|k, _| {
            let m = &self.motors[k];
            let window = match (last, before) {
                // The back EMF the last step (and the one before) showed, per grid point.
                (Some(l), b) => window(m, &self.grids[k], i[k], |a, g| {
                    let e_last = l.v[k] - g * (i[k] - a * l.i[k]);
                    match b {
                        Some(b) => 2.0 * e_last - (b.v[k] - g * (l.i[k] - a * b.i[k])),
                        None => e_last,
                    }
                }),
                // The first point: from the estimated speed, the worst K of the box.
                (None, _) => {
                    let [lo_k, hi_k] = K_BOX.map(|f| f * back_emf(m) * w[k]);
                    let (lo, _) = window(m, &self.grids[k], i[k], |_, _| lo_k.max(hi_k));
                    let (_, hi) = window(m, &self.grids[k], i[k], |_, _| lo_k.min(hi_k));
                    (lo, hi)
                }
            };
            clip(m, v[k], window)
        });
        let learned = Samples {
            last: Some(Sample { i: *i, v: limited }),
            before: last,
        };
        (limited, learned)
    }

    /// Keeps the samples a point's [`Self::limit`] returned.
    pub fn commit(&mut self, samples: Samples) {
        self.samples = samples;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the bench's controller does with its voltage.
    #[derive(Clone, Copy, PartialEq)]
    enum Limiter {
        Off,
        WithoutCurrent,
        WithCurrent,
    }

    /// One joint on an inertia J (with the rotor's reflected inertia and friction) and a load,
    /// the motor's constants scaled by `scale` = (R, L, K_g, K_m), integrated by RK4 at 5 µs
    /// with the voltage held over each 1 ms step: returns the peak |i| over the run. The
    /// desired voltage accelerates at +12 V, brakes at −12 V, then follows a sine (the hard
    /// case: braking adds the back EMF to the supply).
    fn peak_current(scale: [f64; 4], limiter: Limiter) -> f64 {
        let nominal = MotorParams::default();
        let (r, l) = (nominal.r_a * scale[0], nominal.l_a * scale[1]);
        let (k_e, k_t) = (
            back_emf(&nominal) * scale[2],
            nominal.n_gear * nominal.k_m * scale[3],
        );
        let n2 = nominal.n_gear * nominal.n_gear;
        let (j, b) = (n2 * nominal.j_m + 0.01, n2 * nominal.b_v);
        let h = 1e-3;
        let mut limit = CurrentLimit::new([nominal; 3], h);
        let (mut x, mut peak) = ([0.0f64; 2], 0.0f64);
        for step in 0..1200 {
            let t = step as f64 * h;
            let desired = if t < 0.15 {
                12.0
            } else if t < 0.35 {
                -12.0
            } else {
                11.0 * (2.0 * std::f64::consts::PI * 2.5 * (t - 0.35)).sin()
            };
            let (i, w) = (Vector3::repeat(x[0]), Vector3::repeat(x[1]));
            let measured = (limiter == Limiter::WithCurrent).then_some(&i);
            let v = match limiter {
                Limiter::Off => desired,
                _ => {
                    let no_speed = Vector3::repeat(f64::NAN);
                    let (v, learned) =
                        limit.limit(&Vector3::repeat(desired), &w, &no_speed, measured);
                    limit.commit(learned);
                    v[0]
                }
            };
            let load = 0.2 + 0.3 * (2.0 * std::f64::consts::PI * 1.3 * t).sin();
            let f = |x: [f64; 2]| {
                [
                    (v - r * x[0] - k_e * x[1]) / l,
                    (k_t * x[0] - b * x[1] - load) / j,
                ]
            };
            let dt = h / 200.0;
            for _ in 0..200 {
                let k1 = f(x);
                let k2 = f([x[0] + 0.5 * dt * k1[0], x[1] + 0.5 * dt * k1[1]]);
                let k3 = f([x[0] + 0.5 * dt * k2[0], x[1] + 0.5 * dt * k2[1]]);
                let k4 = f([x[0] + dt * k3[0], x[1] + dt * k3[1]]);
                for c in 0..2 {
                    x[c] += dt / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
                }
                peak = peak.max(x[0].abs());
            }
        }
        peak
    }

    /// The corners of the ±20 % box of (R, L, K_g, K_m) and a few inner points.
    fn plants() -> impl Iterator<Item = [f64; 4]> {
        let corners =
            (0..16).map(|c| std::array::from_fn(|k| if c >> k & 1 == 1 { 1.2 } else { 0.8 }));
        corners.chain([[1.0; 4], [0.9, 1.1, 0.85, 1.15], [1.15, 0.85, 1.1, 0.9]])
    }

    fn worst(limiter: Limiter) -> f64 {
        plants()
            .map(|s| peak_current(s, limiter))
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_current_stays_within_the_peak_with_and_without_its_measurement() {
        let bound = 1.01 * MotorParams::default().i_peak;
        let off = worst(Limiter::Off);
        let without = worst(Limiter::WithoutCurrent);
        let with = worst(Limiter::WithCurrent);
        println!(
            "worst peak: no limit {off:.3} A, without i_meas {without:.4} A, with {with:.4} A"
        );
        assert!(
            off > 2.0,
            "the bench must drive the current far beyond the peak"
        );
        assert!(without <= bound && with <= bound, "{without} {with}");
    }
}
