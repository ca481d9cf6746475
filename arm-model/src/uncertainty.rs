//! Parametric uncertainty (docs/model.md §5, thesis 2.62–2.65 and 4.7–4.12).
//!
//! γ' = γ (1 − u + 2uα), α ~ U(0, 1), applied independently to each link's m, l, cm and to each
//! motor's b_v, J_m, K_m, K_g, R_a, L_a; I_k follows as I_k (m'/m)(l'/l)². A chain (§2.1) takes
//! the same draws: link k's mass, its length (the next joint's placement, the tip's for link 3),
//! its centre of mass (scaled by the cm and the length factors, as a_k = cm_k l_k is) and its
//! inertia tensor (by (m'/m)(l'/l)²), so that the thesis's arm drawn as a chain is the planar
//! arm drawn. The 27 α values come
//! from a ChaCha8 stream with the user's seed, converted to floats by explicit integer
//! arithmetic, so the same seed gives the same plant on every machine.

use crate::params::{PlantParams, Structure};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Number of perturbed scalars: 3 per link, 6 per motor.
pub const PERTURBED: usize = 27;
/// Size of the α table of the thesis's per-step mode (section 6.5: "a vector with 100 elements").
pub const TABLE_SIZE: usize = 100;

/// U[0, 1) from the top 53 bits of a 64-bit word.
fn unit_float(word: u64) -> f64 {
    (word >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// How α is drawn (docs/interface.md `uncertainty_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum UncertaintyMode {
    /// Drawn once per run: a fixed but unknown plant.
    OncePerRun,
    /// As the thesis did: every communication step, each scalar picks a random entry of a
    /// 100-value table made from the seed.
    EveryStep,
}

/// The source of α values for one run, with its position stored explicitly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    fraction: f64,
    mode: UncertaintyMode,
    seed: u64,
    table: Vec<f64>,
    /// Word position of the index-picking stream (EveryStep mode).
    pick_pos: u128,
}

impl Uncertainty {
    /// `fraction` is u (0.2 for the thesis's ±20 %).
    pub fn new(fraction: f64, mode: UncertaintyMode, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let len = match mode {
            UncertaintyMode::OncePerRun => PERTURBED,
            UncertaintyMode::EveryStep => TABLE_SIZE,
        };
        let table = (0..len).map(|_| unit_float(rng.next_u64())).collect();
        Uncertainty {
            fraction,
            mode,
            seed,
            table,
            pick_pos: 0,
        }
    }

    pub fn mode(&self) -> UncertaintyMode {
        self.mode
    }

    /// The plant for the next period (the whole run, or one communication step).
    pub fn next_params(&mut self, nominal: &PlantParams) -> PlantParams {
        let alphas = self.next_alphas();
        self.apply(nominal, &alphas)
    }

    /// The α values for the next period: the fixed draw, or fresh picks from the table.
    fn next_alphas(&mut self) -> [f64; PERTURBED] {
        match self.mode {
            UncertaintyMode::OncePerRun => std::array::from_fn(|s| self.table[s]),
            UncertaintyMode::EveryStep => {
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                rng.set_stream(1);
                rng.set_word_pos(self.pick_pos);
                let alphas = std::array::from_fn(|_| {
                    self.table[(rng.next_u64() % TABLE_SIZE as u64) as usize]
                });
                self.pick_pos = rng.get_word_pos();
                alphas
            }
        }
    }

    /// The perturbed plant for the given α values.
    fn apply(&self, nominal: &PlantParams, alphas: &[f64; PERTURBED]) -> PlantParams {
        let u = self.fraction;
        let scale = |s: usize| 1.0 - u + 2.0 * u * alphas[s];
        let mut p = *nominal;
        for k in 0..3 {
            let (fm, fl) = (scale(3 * k), scale(3 * k + 1));
            // The description in use only: the other stays at its defaults.
            match p.structure {
                Structure::Planar => {
                    p.arm.m[k] *= fm;
                    p.arm.l[k] *= fl;
                    p.arm.cm[k] *= scale(3 * k + 2);
                    p.arm.inertia[k] *= fm * fl * fl;
                }
                Structure::Chain => p.chain.scale_link(k, fm, fl, scale(3 * k + 2)),
            }
            let base = 9 + 6 * k;
            let motor = &mut p.motors[k];
            motor.b_v *= scale(base);
            motor.j_m *= scale(base + 1);
            motor.k_m *= scale(base + 2);
            motor.k_g *= scale(base + 3);
            motor.r_a *= scale(base + 4);
            motor.l_a *= scale(base + 5);
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn once_per_run_is_reproducible_and_bounded() {
        let nominal = PlantParams::default();
        let mut a = Uncertainty::new(0.2, UncertaintyMode::OncePerRun, 42);
        let mut b = Uncertainty::new(0.2, UncertaintyMode::OncePerRun, 42);
        let pa = a.next_params(&nominal);
        let pb = b.next_params(&nominal);
        assert_eq!(pa, pb);
        assert_eq!(pa, a.next_params(&nominal), "the draw is fixed for the run");
        assert_ne!(pa, nominal);
        for k in 0..3 {
            let r = pa.arm.m[k] / nominal.arm.m[k];
            assert!((0.8..=1.2).contains(&r));
            let r = pa.motors[k].r_a / nominal.motors[k].r_a;
            assert!((0.8..=1.2).contains(&r));
        }
        let other = Uncertainty::new(0.2, UncertaintyMode::OncePerRun, 43);
        assert_ne!(other.table, a.table);
    }

    #[test]
    fn every_step_picks_from_the_table_and_moves() {
        let mut u = Uncertainty::new(0.2, UncertaintyMode::EveryStep, 3);
        let first = u.next_alphas();
        let second = u.next_alphas();
        assert_ne!(first, second);
        assert!(first.iter().all(|a| u.table.contains(a)));
    }

    #[test]
    fn alphas_are_uniform() {
        let u = Uncertainty::new(0.2, UncertaintyMode::EveryStep, 9);
        let mean = u.table.iter().sum::<f64>() / u.table.len() as f64;
        assert!((mean - 0.5).abs() < 0.1);
        assert!(u.table.iter().all(|a| (0.0..1.0).contains(a)));
    }

    #[test]
    fn the_thesis_arm_drawn_as_a_chain_is_the_planar_arm_drawn() {
        use crate::plant::{initial_state, Actuation, Plant};
        use nalgebra::Vector3;
        let chain = PlantParams {
            structure: Structure::Chain,
            ..PlantParams::default()
        };
        for seed in [1, 7] {
            let planar = Uncertainty::new(0.2, UncertaintyMode::OncePerRun, seed)
                .next_params(&PlantParams::default());
            let drawn =
                Uncertainty::new(0.2, UncertaintyMode::OncePerRun, seed).next_params(&chain);
            for k in 0..3 {
                let [m, l, cm, i] = drawn.chain.planar_figures(k);
                let want = [
                    planar.arm.m[k],
                    planar.arm.l[k],
                    planar.arm.cm[k],
                    planar.arm.inertia[k],
                ];
                for (got, want) in [m, l, cm, i].iter().zip(want) {
                    assert!(
                        (got - want).abs() <= 1e-15 * want,
                        "link {k}: {got} against {want}"
                    );
                }
            }
            let (a, b) = (
                Plant::new(planar, Actuation::Motors).unwrap(),
                Plant::new(drawn, Actuation::Motors).unwrap(),
            );
            let x = initial_state(&Vector3::new(0.4, -0.9, 1.3), &Vector3::new(1.0, 0.0, -2.0));
            let input = Vector3::new(3.0, -1.0, 2.0);
            let (da, db) = (a.derivative(&x, &input), b.derivative(&x, &input));
            assert!((da - db).amax() <= 1e-12 * da.amax(), "{da} {db}");
        }
    }

    #[test]
    fn zero_fraction_is_the_nominal_plant() {
        let nominal = PlantParams::default();
        let mut u = Uncertainty::new(0.0, UncertaintyMode::OncePerRun, 5);
        assert_eq!(u.next_params(&nominal), nominal);
    }
}
