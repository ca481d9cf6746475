//! DC gearmotor electrical and mechanical relations (docs/model.md §3).

use crate::params::MotorParams;

impl MotorParams {
    /// The terminal voltage after the supply's saturation to [−V_max, V_max].
    pub fn saturate(&self, v: f64) -> f64 {
        v.clamp(-self.v_max, self.v_max)
    }

    /// di/dt from L_a di/dt = V − R_a i − K_g N θ̇ (V already saturated).
    pub fn current_rate(&self, v_applied: f64, current: f64, omega: f64) -> f64 {
        (v_applied - self.r_a * current - self.k_g * self.n_gear * omega) / self.l_a
    }

    /// The joint damping of the back EMF with the current quasi-static: at a held voltage
    /// V the joint torque is N K_m (V − K_g N θ̇)/R_a, which falls by N² K_m K_g / R_a per rad/s.
    pub fn back_emf_damping(&self) -> f64 {
        self.n_gear * self.n_gear * self.k_m * self.k_g / self.r_a
    }

    /// Torque delivered to the joint, τ = N K_m i.
    pub fn joint_torque(&self, current: f64) -> f64 {
        self.n_gear * self.k_m * current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stall_current_and_peak_torque_match_the_data_sheet() {
        let m = MotorParams::default();
        // Stall: θ̇ = 0, di/dt = 0 at V_max.
        let i_stall = m.v_max / m.r_a;
        assert!((i_stall - m.i_peak).abs() < 0.01);
        assert!(m.current_rate(m.v_max, i_stall, 0.0).abs() < 1e-12);
        // N = 40 gives a stall torque within 2 % of the data sheet's 2.3 N·m.
        assert!((m.joint_torque(i_stall) - m.tau_peak).abs() / m.tau_peak < 0.02);
        assert_eq!(m.saturate(30.0), 12.0);
        assert_eq!(m.saturate(-30.0), -12.0);
        assert_eq!(m.saturate(3.0), 3.0);
    }
}
