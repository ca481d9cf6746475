//! The SdreController variable table (docs/interface.md, SdreController): the one definition of its
//! interface. The nominal model's physical parameters come from `arm-interface`, with the same
//! names and defaults as ArmPlant's.

use arm_interface::{INPUT, OUTPUT as OUT, PARAMETER as PAR};
use fmi_layer::{Dep, Start, Variability::Discrete};
use sdre_control::regulator::defaults;

/// The commands depend on every input (measurements and the external reference).
const COMMAND_DEPS: &[Dep] = &[
    Dep::All(Q_MEAS),
    Dep::All(QD_MEAS),
    Dep::All(Q_REF_IN),
    Dep::All(QD_REF_IN),
    Dep::All(QDD_REF_IN),
];
/// The voltage also depends on the measured currents (its current limit, docs/model.md 11).
const VOLTAGE_DEPS: &[Dep] = &[
    Dep::All(Q_MEAS),
    Dep::All(QD_MEAS),
    Dep::All(Q_REF_IN),
    Dep::All(QD_REF_IN),
    Dep::All(QDD_REF_IN),
    Dep::All(I_MEAS),
];
/// Diagnostics of the gain update, which runs at the measured (or estimated) state.
const GAIN_DEPS: &[Dep] = &[Dep::All(Q_MEAS), Dep::All(QD_MEAS)];
const ALL: &[Dep] = &[Dep::AllKnowns];
const PI_6: f64 = std::f64::consts::FRAC_PI_6;

arm_interface::arm_variables! {
    Q_MEAS: Real[3] as INPUT { name: "q_meas", description: "Measured angle of joint {k} (used if measured[2k-1])", unit: Some("rad") }
    QD_MEAS: Real[3] as INPUT { name: "qd_meas", description: "Measured speed of joint {k} (used if measured[2k])", unit: Some("rad/s") }
    Q_REF_IN: Real[3] as INPUT { name: "q_ref_in", description: "External reference angle of joint {k} (reference_mode = 1)", unit: Some("rad") }
    QD_REF_IN: Real[3] as INPUT { name: "qd_ref_in", description: "External reference speed of joint {k} (reference_mode = 1)", unit: Some("rad/s") }
    QDD_REF_IN: Real[3] as INPUT { name: "qdd_ref_in", description: "External reference acceleration of joint {k} (reference_mode = 1)", unit: Some("rad/s2") }
    I_MEAS: Real[3] as INPUT { name: "i_meas", description: "Measured armature current of motor {k} (used if current_measured: the plant's i[k])", unit: Some("A") }

    V: Real[3] as OUT { name: "V", description: "Voltage command of motor {k}, saturated at +-V_max and, with limit_current, held within the window that keeps the current within +-i_peak (output_mode = 0; 0 otherwise)", unit: Some("V"), depends: VOLTAGE_DEPS, initial_depends: ALL }
    TAU: Real[3] as OUT { name: "tau", description: "Joint torque command of joint {k} (feed-forward plus SDRE feedback)", unit: Some("N.m"), depends: COMMAND_DEPS, initial_depends: ALL }
    Q_HAT: Real[3] as OUT { name: "q_hat", description: "Estimated angle of joint {k} (the measurement when use_observer is false)", unit: Some("rad"), depends: &[Dep::Same(Q_MEAS)], initial_depends: ALL }
    QD_HAT: Real[3] as OUT { name: "qd_hat", description: "Estimated speed of joint {k} (the measurement when use_observer is false)", unit: Some("rad/s"), depends: &[Dep::Same(QD_MEAS)], initial_depends: ALL }
    Q_REF: Real[3] as OUT { name: "q_ref", description: "Reference angle of joint {k} in use", unit: Some("rad"), depends: &[Dep::Same(Q_REF_IN)], initial_depends: ALL }
    QD_REF: Real[3] as OUT { name: "qd_ref", description: "Reference speed of joint {k} in use", unit: Some("rad/s"), depends: &[Dep::Same(QD_REF_IN)], initial_depends: ALL }
    QDD_REF: Real[3] as OUT { name: "qdd_ref", description: "Reference acceleration of joint {k} in use", unit: Some("rad/s2"), depends: &[Dep::Same(QDD_REF_IN)], initial_depends: ALL }
    RICCATI_RESIDUAL: Real[1] as OUT { name: "riccati_residual", description: "Relative residual of the last controller Riccati solve", depends: GAIN_DEPS, initial_depends: ALL }
    GAIN_UPDATES: Integer[1] as OUT { name: "gain_updates", description: "Gain updates (controller and observer) made since the start (gain_tolerance decides when)", variability: Discrete, depends: GAIN_DEPS, initial_depends: ALL }
    GAIN_FALLBACKS: Integer[1] as OUT { name: "gain_fallbacks", description: "Gain updates (controller and observer) that kept the previous gain", variability: Discrete, depends: GAIN_DEPS, initial_depends: ALL }
    CONTROLLABLE: Boolean[1] as OUT { name: "controllable", description: "Result of the last controllability check of (A(x), B(x))", variability: Discrete, depends: GAIN_DEPS, initial_depends: ALL }
    OBSERVABLE: Boolean[1] as OUT { name: "observable", description: "Result of the last observability check of (A(x_hat), C) (true when the observer is off)", variability: Discrete, depends: GAIN_DEPS, initial_depends: ALL }
    D_HAT: Real[3] as OUT { name: "d_hat", description: "Estimated disturbance torque on joint {k}, subtracted by the law (estimate_disturbance; 0 otherwise)", unit: Some("N.m"), depends: GAIN_DEPS, initial_depends: ALL }

    OUTPUT_MODE: Integer[1] as PAR { name: "output_mode", description: "0 = drive DC motors (V; nominal model with the motors), 1 = drive joint torques (tau; bare arm)", start: Start::Integer(0), min: Some(0.0), max: Some(1.0), source: "docs/interface.md" }
    Q_WEIGHT: Real[6] as PAR { name: "Q", description: "State weight {k} (order theta1, theta1', theta2, theta2', theta3, theta3')", start: Start::Reals(&defaults::Q_WEIGHT), min: Some(0.0), source: "thesis 6.47 (Table 5)" }
    R_WEIGHT: Real[3] as PAR { name: "R", description: "Input weight of joint {k} (> 0)", start: Start::Real(defaults::R_WEIGHT), min: Some(0.0), source: "thesis 6.48 (Table 5)" }
    GAIN_UPDATE_EVERY: Integer[1] as PAR { name: "gain_update_every", description: "Recompute the SDRE gains every n communication steps", start: Start::Integer(defaults::GAIN_UPDATE_EVERY as i32), min: Some(1.0) }
    GAIN_TOLERANCE: Real[1] as PAR { name: "gain_tolerance", description: "Recompute a gain (at the points gain_update_every allows) only when keeping it would change its feedback by more than this fraction of the torque command (controller) or of the estimate (observer); 0 = at every point", start: Start::Real(defaults::GAIN_TOLERANCE), min: Some(0.0), source: "docs/model.md 16" }
    USE_OBSERVER: Boolean[1] as PAR { name: "use_observer", description: "Estimate the state with the SDRE observer (false: use the measurements directly; all six must be measured)", start: Start::Boolean(defaults::USE_OBSERVER) }
    MEASURED: Boolean[6] as PAR { name: "measured", description: "Whether state {k} is measured (thesis order; default positions only)", start: Start::Booleans(&defaults::MEASURED), source: "docs/model.md 8 (encoder case)" }
    Q_OBS: Real[6] as PAR { name: "Q_obs", description: "Observer weight of state {k} (speed weights must dominate)", start: Start::Reals(&defaults::Q_OBS), min: Some(0.0), source: "docs/model.md 8 and 12 (retuned with the disturbance estimate; the thesis scenarios use 1e4)" }
    R_OBS: Real[6] as PAR { name: "R_obs", description: "Observer measurement weight of state {k} (> 0; ignored if unmeasured)", start: Start::Real(defaults::R_OBS), min: Some(0.0), source: "docs/model.md 8" }
    X_HAT0: Real[6] as PAR { name: "x_hat0", description: "Initial estimate of state {k} (thesis order)", start: Start::Real(0.0) }
    REFERENCE_MODE: Integer[1] as PAR { name: "reference_mode", description: "0 = internal quintic, 1 = external inputs q_ref_in, qd_ref_in, qdd_ref_in", start: Start::Integer(0), min: Some(0.0), max: Some(1.0) }
    Q_START: Real[3] as PAR { name: "q_start", description: "Quintic start angle of joint {k}", unit: Some("rad"), start: Start::Real(0.0) }
    Q_GOAL: Real[3] as PAR { name: "q_goal", description: "Quintic goal angle of joint {k} (target_space = 0)", unit: Some("rad"), start: Start::Real(PI_6), source: "thesis Table 5 set 4" }
    QD_START: Real[3] as PAR { name: "qd_start", description: "Quintic start speed of joint {k}", unit: Some("rad/s"), start: Start::Real(0.0) }
    QD_GOAL: Real[3] as PAR { name: "qd_goal", description: "Quintic goal speed of joint {k}", unit: Some("rad/s"), start: Start::Real(0.0) }
    QDD_START: Real[3] as PAR { name: "qdd_start", description: "Quintic start acceleration of joint {k}", unit: Some("rad/s2"), start: Start::Real(0.0) }
    QDD_GOAL: Real[3] as PAR { name: "qdd_goal", description: "Quintic goal acceleration of joint {k}", unit: Some("rad/s2"), start: Start::Real(0.0) }
    T_START: Real[1] as PAR { name: "t_start", description: "Start time of the quintic", unit: Some("s"), start: Start::Real(0.0) }
    T_FINAL: Real[1] as PAR { name: "t_final", description: "End time of the quintic (> t_start)", unit: Some("s"), start: Start::Real(2.0), source: "thesis Table 5" }
    TARGET_SPACE: Integer[1] as PAR { name: "target_space", description: "0 = joint goal q_goal, 1 = Cartesian goal through the inverse kinematics: tip_goal_x, tip_goal_y, tip_goal_phi for the planar arm (structure = 0), tip_goal_x, tip_goal_y, tip_goal_z for a spatial chain (structure = 1)", start: Start::Integer(0), min: Some(0.0), max: Some(1.0) }
    TIP_GOAL_X: Real[1] as PAR { name: "tip_goal_x", description: "Cartesian goal: tip x (default: the pose of q = (pi/6, pi/6, pi/6))", unit: Some("m"), start: Start::Real(0.371469) }
    TIP_GOAL_Y: Real[1] as PAR { name: "tip_goal_y", description: "Cartesian goal: tip y", unit: Some("m"), start: Start::Real(-0.214468) }
    TIP_GOAL_Z: Real[1] as PAR { name: "tip_goal_z", description: "Cartesian goal: tip z (structure = 1, a spatial chain: the tip point tip_xyz in the base frame; the planar arm has none)", unit: Some("m"), start: Start::Real(0.0) }
    TIP_GOAL_PHI: Real[1] as PAR { name: "tip_goal_phi", description: "Cartesian goal: tip orientation theta4", unit: Some("rad"), start: Start::Real(std::f64::consts::FRAC_PI_2) }
    ELBOW: Integer[1] as PAR { name: "elbow", description: "Elbow branch of the inverse kinematics: +1 or -1, the sign of theta2 (planar arm) or theta3 (a chain)", start: Start::Integer(1), min: Some(-1.0), max: Some(1.0) }
    DESIGN: Integer[1] as PAR { name: "design", description: "0 = sampled-data design for the communication step in use (discrete Riccati equations of the zero-order-hold model, predictor-corrector observer), 1 = continuous-time design (the thesis's)", start: Start::Integer(0), min: Some(0.0), max: Some(1.0), source: "docs/model.md 10" }
    SAMPLE_TIME: Real[1] as PAR { name: "sample_time", description: "Step the sampled design assumes before the first fmi2DoStep (afterwards the last communicationStepSize; > 0)", unit: Some("s"), start: Start::Real(defaults::SAMPLE_TIME), min: Some(0.0), source: "docs/model.md 10" }
    LIMIT_CURRENT: Boolean[1] as PAR { name: "limit_current", description: "Hold each voltage within the window that keeps the motor current within +-i_peak over the step (output_mode = 0)", start: Start::Boolean(defaults::LIMIT_CURRENT), source: "docs/model.md 11" }
    CURRENT_MEASURED: Boolean[1] as PAR { name: "current_measured", description: "The master sets i_meas[1..3] to the plant's currents at every point: the current limit learns the motors from them (else it uses a wider worst-case window)", start: Start::Boolean(defaults::CURRENT_MEASURED), source: "docs/model.md 11" }
    ESTIMATE_DISTURBANCE: Boolean[1] as PAR { name: "estimate_disturbance", description: "Estimate a constant joint-torque disturbance from the estimator's corrections and subtract it (offset-free under model error)", start: Start::Boolean(defaults::ESTIMATE_DISTURBANCE), source: "docs/model.md 12" }
    COMMAND_DELAY: Integer[1] as PAR { name: "command_delay", description: "Communication steps between a point's measurements and the plant's use of the command made from them: 0 = the command read at t_k is made from the measurements of t_k (a master that follows ModelStructure), 1 = from those of t_(k-1), predicted one step ahead (a Jacobi master, whose command reaches the plant a step late)", start: Start::Integer(0), min: Some(0.0), max: Some(1.0), source: "docs/model.md 13" }
    T_DIST: Real[3] as PAR { name: "T_dist", description: "Time constant of the disturbance estimate of joint {k} (> 0)", unit: Some("s"), start: Start::Real(defaults::T_DIST), min: Some(0.0), source: "docs/model.md 12" }
}
