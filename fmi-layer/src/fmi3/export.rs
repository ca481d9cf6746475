//! The macro that exports the FMI 3.0 C API for one model type.

/// Emits every function of FMI 3.0 (common, Model Exchange, Co-Simulation and Scheduled
/// Execution: 75 in all) as `#[no_mangle] extern "C"`, delegating to [`crate::fmi3::api`].
/// Invoke once, in the FMU's cdylib, beside [`export_fmi2!`](crate::export_fmi2): the two
/// editions' symbols have different names, so one binary serves both.
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        mod fmi3_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            use super::*;
            use std::ffi::c_char;
            use $crate::fmi3::api;
            use $crate::fmi3::ffi::*;
            use $crate::Kind;
            type M = $model;
            type Vr = *const fmi3ValueReference;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                api::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                on: fmi3Boolean,
                n: usize,
                cats: *const fmi3String,
            ) -> fmi3Status {
                api::set_debug_logging::<M>(c, on, n, cats)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                logging: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                api::instantiate_model_exchange::<M>(name, token, res, visible, logging, env, log)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                logging: fmi3Boolean,
                event_mode: fmi3Boolean,
                early: fmi3Boolean,
                required: Vr,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                update: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                api::instantiate_co_simulation::<M>(
                    name, token, res, visible, logging, event_mode, early, required, n_required,
                    env, log, update,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                logging: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                clock_update: fmi3ClockUpdateCallback,
                lock: fmi3LockPreemptionCallback,
                unlock: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                api::instantiate_scheduled_execution::<M>(
                    name,
                    token,
                    res,
                    visible,
                    logging,
                    env,
                    log,
                    clock_update,
                    lock,
                    unlock,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                api::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                tol_def: fmi3Boolean,
                tol: fmi3Float64,
                start: fmi3Float64,
                stop_def: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                api::enter_initialization_mode::<M>(c, tol_def, tol, start, stop_def, stop)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                api::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
                api::enter_event_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                api::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                api::reset::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::get::<M, _>(c, "fmi3GetFloat64", Kind::Real, vr, n_vr, v, n, |x| x)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *const fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::set::<M, _>(c, "fmi3SetFloat64", Kind::Real, vr, n_vr, v, n, |x| x)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *mut fmi3Int32,
                n: usize,
            ) -> fmi3Status {
                api::get::<M, _>(c, "fmi3GetInt32", Kind::Integer, vr, n_vr, v, n, |x| {
                    x as fmi3Int32
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *const fmi3Int32,
                n: usize,
            ) -> fmi3Status {
                api::set::<M, _>(c, "fmi3SetInt32", Kind::Integer, vr, n_vr, v, n, |x| {
                    x as f64
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *mut fmi3Boolean,
                n: usize,
            ) -> fmi3Status {
                api::get::<M, _>(c, "fmi3GetBoolean", Kind::Boolean, vr, n_vr, v, n, |x| {
                    x != 0.0
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *const fmi3Boolean,
                n: usize,
            ) -> fmi3Status {
                api::set::<M, _>(c, "fmi3SetBoolean", Kind::Boolean, vr, n_vr, v, n, |x| {
                    x as u8 as f64
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat32(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3Float32,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetFloat32", "Float32", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat32(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3Float32,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetFloat32", "Float32", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt8(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3Int8,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetInt8", "Int8", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt8(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3Int8,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetInt8", "Int8", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt8(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3UInt8,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetUInt8", "UInt8", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt8(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3UInt8,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetUInt8", "UInt8", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt16(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3Int16,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetInt16", "Int16", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt16(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3Int16,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetInt16", "Int16", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt16(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3UInt16,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetUInt16", "UInt16", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt16(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3UInt16,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetUInt16", "UInt16", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt32(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3UInt32,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetUInt32", "UInt32", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt32(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3UInt32,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetUInt32", "UInt32", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3Int64,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetInt64", "Int64", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3Int64,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetInt64", "Int64", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3UInt64,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetUInt64", "UInt64", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3UInt64,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetUInt64", "UInt64", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *mut fmi3String,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetString", "String", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _v: *const fmi3String,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetString", "String", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _sizes: *mut usize,
                _v: *mut fmi3Binary,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3GetBinary", "Binary", false, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                _sizes: *const usize,
                _v: *const fmi3Binary,
                _n: usize,
            ) -> fmi3Status {
                api::no_such_type::<M>(c, "fmi3SetBinary", "Binary", true, vr, n_vr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *mut fmi3Clock,
            ) -> fmi3Status {
                api::get_clock::<M>(c, vr, n_vr, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                v: *const fmi3Clock,
            ) -> fmi3Status {
                api::set_clock::<M>(c, vr, n_vr, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                c: fmi3Instance,
                vr: fmi3ValueReference,
                n: *mut usize,
            ) -> fmi3Status {
                api::get_number_of_variable_dependencies::<M>(c, vr, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                c: fmi3Instance,
                _dependent: fmi3ValueReference,
                _element_of_dependent: *mut usize,
                _independents: *mut fmi3ValueReference,
                _element_of_independents: *mut usize,
                _kinds: *mut fmi3DependencyKind,
                _n: usize,
            ) -> fmi3Status {
                api::get_variable_dependencies::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(
                c: fmi3Instance,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                api::get_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
            ) -> fmi3Status {
                api::set_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                c: fmi3Instance,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                api::free_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                s: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                api::serialized_fmu_state_size::<M>(c, s, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
                b: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                api::serialize_fmu_state::<M>(c, s, b, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                b: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                api::deserialize_fmu_state::<M>(c, b, size, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: fmi3Instance,
                _unknowns: Vr,
                _n_unknowns: usize,
                _knowns: Vr,
                _n_knowns: usize,
                _seed: *const fmi3Float64,
                _n_seed: usize,
                _sensitivity: *mut fmi3Float64,
                _n_sensitivity: usize,
            ) -> fmi3Status {
                api::partial_derivatives::<M>(c, "fmi3GetDirectionalDerivative")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                c: fmi3Instance,
                _unknowns: Vr,
                _n_unknowns: usize,
                _knowns: Vr,
                _n_knowns: usize,
                _seed: *const fmi3Float64,
                _n_seed: usize,
                _sensitivity: *mut fmi3Float64,
                _n_sensitivity: usize,
            ) -> fmi3Status {
                api::partial_derivatives::<M>(c, "fmi3GetAdjointDerivative")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(c: fmi3Instance) -> fmi3Status {
                api::enter_configuration_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(c: fmi3Instance) -> fmi3Status {
                api::exit_configuration_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                intervals: *mut fmi3Float64,
                qualifiers: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                api::get_interval_decimal::<M>(c, vr, n_vr, intervals, qualifiers)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _counters: *mut fmi3UInt64,
                _resolutions: *mut fmi3UInt64,
                _qualifiers: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                api::clock_fraction::<M>(c, "fmi3GetIntervalFraction")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(
                c: fmi3Instance,
                vr: Vr,
                n_vr: usize,
                shifts: *mut fmi3Float64,
            ) -> fmi3Status {
                api::get_shift_decimal::<M>(c, vr, n_vr, shifts)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftFraction(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _counters: *mut fmi3UInt64,
                _resolutions: *mut fmi3UInt64,
            ) -> fmi3Status {
                api::clock_fraction::<M>(c, "fmi3GetShiftFraction")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _intervals: *const fmi3Float64,
            ) -> fmi3Status {
                api::set_interval_or_shift::<M>(c, "fmi3SetIntervalDecimal")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _counters: *const fmi3UInt64,
                _resolutions: *const fmi3UInt64,
            ) -> fmi3Status {
                api::clock_fraction::<M>(c, "fmi3SetIntervalFraction")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _shifts: *const fmi3Float64,
            ) -> fmi3Status {
                api::set_interval_or_shift::<M>(c, "fmi3SetShiftDecimal")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftFraction(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _counters: *const fmi3UInt64,
                _resolutions: *const fmi3UInt64,
            ) -> fmi3Status {
                api::clock_fraction::<M>(c, "fmi3SetShiftFraction")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: fmi3Instance) -> fmi3Status {
                api::evaluate_discrete_states::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                need_update: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                nominals_changed: *mut fmi3Boolean,
                values_changed: *mut fmi3Boolean,
                next_defined: *mut fmi3Boolean,
                next: *mut fmi3Float64,
            ) -> fmi3Status {
                api::update_discrete_states::<M>(
                    c,
                    need_update,
                    terminate,
                    nominals_changed,
                    values_changed,
                    next_defined,
                    next,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: fmi3Instance) -> fmi3Status {
                api::enter_continuous_time_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: fmi3Instance,
                no_set_prior: fmi3Boolean,
                enter_event: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
            ) -> fmi3Status {
                api::completed_integrator_step::<M>(c, no_set_prior, enter_event, terminate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, t: fmi3Float64) -> fmi3Status {
                api::set_time::<M>(c, t)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: fmi3Instance,
                x: *const fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::set_continuous_states::<M>(c, x, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: fmi3Instance,
                dx: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::get_continuous_state_derivatives::<M>(c, dx, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                c: fmi3Instance,
                z: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::get_event_indicators::<M>(c, z, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                c: fmi3Instance,
                x: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::get_continuous_states::<M>(c, x, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: fmi3Instance,
                x: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                api::get_nominals_of_continuous_states::<M>(c, x, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
                c: fmi3Instance,
                n: *mut usize,
            ) -> fmi3Status {
                api::get_number_of_event_indicators::<M>(c, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
                c: fmi3Instance,
                n: *mut usize,
            ) -> fmi3Status {
                api::get_number_of_continuous_states::<M>(c, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: fmi3Instance) -> fmi3Status {
                api::enter_step_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                c: fmi3Instance,
                _vr: Vr,
                _n_vr: usize,
                _orders: *const fmi3Int32,
                _v: *mut fmi3Float64,
                _n: usize,
            ) -> fmi3Status {
                api::get_output_derivatives::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: fmi3Float64,
                h: fmi3Float64,
                no_set_prior: fmi3Boolean,
                event: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                early: *mut fmi3Boolean,
                last: *mut fmi3Float64,
            ) -> fmi3Status {
                api::do_step::<M>(c, t, h, no_set_prior, event, terminate, early, last)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(
                c: fmi3Instance,
                clock: fmi3ValueReference,
                t: fmi3Float64,
            ) -> fmi3Status {
                api::activate_model_partition::<M>(c, clock, t)
            }
        }
    };
}
