//! The ArmPlant variable table (docs/interface.md, ArmPlant): the one definition of its interface.
//! Defaults are docs/model.md §4; the physical parameters come from `arm-interface`, shared with
//! SdreController's nominal model.

use arm_interface::{INPUT, OUTPUT as OUT, PARAMETER as PAR};
use fmi_layer::{Causality, Dep, Start, VarDef, Variability};

/// A computed variable that is not an output: the state derivatives of Model Exchange.
const LOCAL: VarDef = VarDef {
    causality: Causality::Local,
    ..OUT
};

/// The plant's parameters in use (docs/model.md §5): the nominal ones, or the uncertainty's draw,
/// which changes at communication points only (every step in `uncertainty_mode` = 1).
const DRAWN: VarDef = VarDef {
    variability: Variability::Discrete,
    depends: &[],
    initial_depends: &[Dep::AllKnowns],
    ..OUT
};

/// A dependency list of `Dep::All` of the variables given and of the chain's kinematics (the
/// joints' placements and axes, docs/interface.md `structure` = 1), which the pose and the
/// energy both depend on.
macro_rules! with_chain_kinematics {
    ($($var:ident),* $(,)?) => {
        &[
            $(Dep::All($var),)*
            Dep::All(STRUCTURE),
            Dep::All(JOINT1_XYZ),
            Dep::All(JOINT1_RPY),
            Dep::All(JOINT1_AXIS),
            Dep::All(JOINT2_XYZ),
            Dep::All(JOINT2_RPY),
            Dep::All(JOINT2_AXIS),
            Dep::All(JOINT3_XYZ),
            Dep::All(JOINT3_RPY),
            Dep::All(JOINT3_AXIS),
        ]
    };
}

/// Everything the initial pose depends on: the angles and, through uncertainty, the lengths.
const POSE_DEPS: &[Dep] = with_chain_kinematics!(
    Q0,
    L,
    TIP_XYZ,
    UNCERTAINTY,
    UNCERTAINTY_SEED,
    UNCERTAINTY_MODE,
);
const ENERGY_DEPS: &[Dep] = with_chain_kinematics!(
    ACTUATOR_MODE,
    M,
    L,
    CM,
    I,
    G,
    J_M,
    N_GEAR,
    LINK1_MASS,
    LINK1_COM,
    LINK1_RPY,
    LINK1_INERTIA,
    LINK2_MASS,
    LINK2_COM,
    LINK2_RPY,
    LINK2_INERTIA,
    LINK3_MASS,
    LINK3_COM,
    LINK3_RPY,
    LINK3_INERTIA,
    GRAVITY,
    Q0,
    QD0,
    UNCERTAINTY,
    UNCERTAINTY_SEED,
    UNCERTAINTY_MODE,
);

arm_interface::arm_variables! {
    V: Real[3] as INPUT { name: "V", description: "Terminal voltage command of motor {k} (actuator_mode = 0; saturated at +-V_max)", unit: Some("V") }
    TAU: Real[3] as INPUT { name: "tau", description: "Joint torque input at joint {k} (actuator_mode = 1)", unit: Some("N.m") }

    Q: Real[3] as OUT { name: "q", description: "Joint angle theta{k} (relative; theta1 from the downward vertical); a continuous state", unit: Some("rad"), depends: &[Dep::Same(Q)], initial_depends: &[Dep::Same(Q0)] }
    QD: Real[3] as OUT { name: "qd", description: "Joint speed of joint {k}; a continuous state, and the derivative of q[{k}]", unit: Some("rad/s"), derivative_of: Some(Q), depends: &[Dep::Same(QD)], initial_depends: &[Dep::Same(QD0)] }
    Q_MEAS: Real[3] as OUT { name: "q_meas", description: "Measured joint angle {k} (q plus noise when noise_q_std > 0)", unit: Some("rad"), depends: &[Dep::Same(Q)], initial_depends: &[Dep::Same(Q0), Dep::All(NOISE_Q_STD), Dep::All(NOISE_SEED)] }
    QD_MEAS: Real[3] as OUT { name: "qd_meas", description: "Measured joint speed {k} (qd plus noise when noise_qd_std > 0)", unit: Some("rad/s"), depends: &[Dep::Same(QD)], initial_depends: &[Dep::Same(QD0), Dep::All(NOISE_Q_STD), Dep::All(NOISE_QD_STD), Dep::All(NOISE_SEED)] }
    CURRENT: Real[3] as OUT { name: "i", description: "Armature current of motor {k} (0 in torque mode); a continuous state", unit: Some("A"), depends: &[Dep::Same(CURRENT)] }
    TAU_MOTOR: Real[3] as OUT { name: "tau_motor", description: "Torque delivered to joint {k}: N K_m i, or the torque input in torque mode", unit: Some("N.m"), depends: &[Dep::Same(TAU), Dep::Same(CURRENT)], initial_depends: &[Dep::Same(TAU), Dep::All(ACTUATOR_MODE)] }
    V_APPLIED: Real[3] as OUT { name: "V_applied", description: "Terminal voltage of motor {k} after saturation (0 in torque mode)", unit: Some("V"), depends: &[Dep::Same(V)], initial_depends: &[Dep::Same(V), Dep::All(V_MAX), Dep::All(ACTUATOR_MODE)] }
    TIP_X: Real[1] as OUT { name: "tip_x", description: "End-effector x position (structure = 1: of tip_xyz in the base frame)", unit: Some("m"), depends: &[Dep::All(Q)], initial_depends: POSE_DEPS }
    TIP_Y: Real[1] as OUT { name: "tip_y", description: "End-effector y position (structure = 0: up is positive; the base is at 0)", unit: Some("m"), depends: &[Dep::All(Q)], initial_depends: POSE_DEPS }
    TIP_Z: Real[1] as OUT { name: "tip_z", description: "End-effector z position (structure = 0: 0, the arm's plane)", unit: Some("m"), depends: &[Dep::All(Q)], initial_depends: POSE_DEPS }
    TIP_PHI: Real[1] as OUT { name: "tip_phi", description: "End-effector orientation theta4 = theta1 + theta2 + theta3 (structure = 0; 0 for a chain)", unit: Some("rad"), depends: &[Dep::All(Q)], initial_depends: &[Dep::All(Q0), Dep::All(STRUCTURE)] }
    QDD: Real[3] as LOCAL { name: "qdd", description: "Joint acceleration of joint {k}: the derivative of qd[{k}]", unit: Some("rad/s2"), derivative_of: Some(QD), depends: &[Dep::All(Q), Dep::All(QD), Dep::All(CURRENT), Dep::All(TAU)], initial_depends: &[Dep::AllKnowns] }
    DI: Real[3] as LOCAL { name: "di", description: "Rate of change of the armature current of motor {k}: the derivative of i[{k}] (0 in torque mode)", unit: Some("A/s"), derivative_of: Some(CURRENT), depends: &[Dep::Same(V), Dep::Same(CURRENT), Dep::Same(QD)], initial_depends: &[Dep::AllKnowns] }
    ENERGY: Real[1] as OUT { name: "energy", description: "Total mechanical energy T + V (rotor kinetic energy included in motor mode)", unit: Some("J"), depends: &[Dep::All(Q), Dep::All(QD)], initial_depends: ENERGY_DEPS }

    M_ACTUAL: Real[3] as DRAWN { name: "m_actual", description: "Mass of link {k} in use: m[{k}], or its uncertainty draw", unit: Some("kg") }
    L_ACTUAL: Real[3] as DRAWN { name: "l_actual", description: "Length of link {k} in use: l[{k}], or its uncertainty draw", unit: Some("m") }
    CM_ACTUAL: Real[3] as DRAWN { name: "cm_actual", description: "Centre-of-mass fraction of link {k} in use: cm[{k}], or its uncertainty draw" }
    I_ACTUAL: Real[3] as DRAWN { name: "I_actual", description: "Inertia of link {k} in use (follows the m and l draws)", unit: Some("kg.m2") }
    B_V_ACTUAL: Real[3] as DRAWN { name: "b_v_actual", description: "Rotor viscous friction of motor {k} in use: b_v, or its uncertainty draw", unit: Some("N.m.s/rad") }
    J_M_ACTUAL: Real[3] as DRAWN { name: "J_m_actual", description: "Rotor inertia of motor {k} in use: J_m, or its uncertainty draw", unit: Some("kg.m2") }
    K_M_ACTUAL: Real[3] as DRAWN { name: "K_m_actual", description: "Torque constant of motor {k} in use: K_m, or its uncertainty draw", unit: Some("N.m/A") }
    K_G_ACTUAL: Real[3] as DRAWN { name: "K_g_actual", description: "Back-EMF constant of motor {k} in use: K_g, or its uncertainty draw", unit: Some("V.s/rad") }
    R_A_ACTUAL: Real[3] as DRAWN { name: "R_a_actual", description: "Armature resistance of motor {k} in use: R_a, or its uncertainty draw", unit: Some("Ohm") }
    L_A_ACTUAL: Real[3] as DRAWN { name: "L_a_actual", description: "Armature inductance of motor {k} in use: L_a, or its uncertainty draw", unit: Some("H") }

    ACTUATOR_MODE: Integer[1] as PAR { name: "actuator_mode", description: "0 = DC gearmotors driven by V, 1 = ideal joint torques tau", start: Start::Integer(0), min: Some(0.0), max: Some(1.0), source: "docs/interface.md" }
    Q0: Real[3] as PAR { name: "q0", description: "Initial angle of joint {k}", unit: Some("rad"), start: Start::Real(0.0), source: "thesis Figure 17 uses (0, 0, pi/6)" }
    QD0: Real[3] as PAR { name: "qd0", description: "Initial speed of joint {k}", unit: Some("rad/s"), start: Start::Real(0.0) }
    TAU_LOAD: Real[3] as PAR { name: "tau_load", description: "Constant load torque on joint {k}, added to the actuator's (a known disturbance; 0: none)", unit: Some("N.m"), start: Start::Real(0.0) }
    UNCERTAINTY: Real[1] as PAR { name: "uncertainty", description: "Parametric uncertainty fraction u: each perturbed constant is scaled by 1 - u + 2 u alpha, alpha ~ U(0,1) (0 = none, 0.2 = thesis)", start: Start::Real(0.0), min: Some(0.0), max: Some(0.9), source: "thesis 2.62-2.65, 4.7-4.12" }
    UNCERTAINTY_SEED: Integer[1] as PAR { name: "uncertainty_seed", description: "Seed of the uncertainty draw (the same seed gives the same plant on every machine)", start: Start::Integer(1) }
    UNCERTAINTY_MODE: Integer[1] as PAR { name: "uncertainty_mode", description: "0 = drawn once per run, 1 = redrawn every communication step from a 100-value table (thesis 6.5)", start: Start::Integer(0), min: Some(0.0), max: Some(1.0) }
    NOISE_Q_STD: Real[1] as PAR { name: "noise_q_std", description: "Standard deviation of the angle measurement noise", unit: Some("rad"), start: Start::Real(0.0), min: Some(0.0) }
    NOISE_QD_STD: Real[1] as PAR { name: "noise_qd_std", description: "Standard deviation of the speed measurement noise", unit: Some("rad/s"), start: Start::Real(0.0), min: Some(0.0) }
    NOISE_SEED: Integer[1] as PAR { name: "noise_seed", description: "Seed of the measurement noise", start: Start::Integer(1) }
    REL_TOL: Real[1] as PAR { name: "rel_tol", description: "Relative (and absolute) tolerance of the internal integrator; a tolerance given to fmi2SetupExperiment takes precedence", start: Start::Real(1e-9), min: Some(1e-14), max: Some(1e-3) }
    INTEGRATOR: Integer[1] as PAR { name: "integrator", description: "0 = Dormand-Prince 5(4) on the state less the armature current's transient (docs/model.md 15), 1 = plain Dormand-Prince 5(4); torque mode uses plain Dormand-Prince", start: Start::Integer(0), min: Some(0.0), max: Some(1.0), source: "docs/model.md 15" }
}
