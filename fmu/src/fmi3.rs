//! The FMI 3.0 co-simulation boundary beside FMI 2.0's: every `fmi3*` function of the
//! standard, exported unmangled (an importer such as FMPy binds them all), over the same
//! [`Instance`] and the same [`Component`] as the FMI 2.0 functions. What a co-simulation FMU
//! without event mode, clocks or model exchange does not do answers `fmi3Error` with a logged
//! reason. Value references are unique across types (FMI 3.0), and value reference 0 is the
//! independent variable `time` (the last communication point).

use super::{
    fmi2DoStep, fmi2FreeFMUstate, fmi2FreeInstance, fmi2GetFMUstate, fmi2Reset, fmi2SetFMUstate,
    fmi2Terminate, get_each, load, result, set_each, text, with, Component, FMI2_ERROR, FMI2_OK,
};
use hoistsim::fmu::Instance;
use std::ffi::{c_char, c_int, c_uint, c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// fmi3Status (the numbers of fmi2Status).
pub type fmi3Status = c_int;

/// fmi3LogMessageCallback.
pub type fmi3LogMessageCallback = Option<
    unsafe extern "C" fn(
        env: *mut c_void,
        status: fmi3Status,
        category: *const c_char,
        message: *const c_char,
    ),
>;

/// The value reference of the independent variable `time`.
pub const TIME_VR: c_uint = 0;

/// fmi3GetVersion.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// fmi3SetDebugLogging: on or off for every category.
///
/// # Safety
///
/// `c` must be null or an instance [`fmi3InstantiateCoSimulation`] returned and
/// [`fmi3FreeInstance`] has not freed, used by one thread at a time.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    c: *mut c_void,
    logging_on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> fmi3Status {
    unsafe {
        with(c, |c| {
            c.logging_on = logging_on;
            FMI2_OK
        })
    }
}

/// fmi3InstantiateModelExchange: not provided (co-simulation only): null.
#[no_mangle]
pub extern "C" fn fmi3InstantiateModelExchange(
    _name: *const c_char,
    _token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging_on: bool,
    _env: *mut c_void,
    _log: fmi3LogMessageCallback,
) -> *mut c_void {
    std::ptr::null_mut()
}

/// fmi3InstantiateScheduledExecution: not provided (co-simulation only): null.
#[no_mangle]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    _name: *const c_char,
    _token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging_on: bool,
    _env: *mut c_void,
    _log: fmi3LogMessageCallback,
    _clock_update: *mut c_void,
    _lock: *mut c_void,
    _unlock: *mut c_void,
) -> *mut c_void {
    std::ptr::null_mut()
}

/// fmi3InstantiateCoSimulation: reads `shaft.toml` from `resource_path` (a directory, as FMI
/// 3.0 passes it), checks the instantiation token against it and validates the config. Event
/// mode and early return are not provided (refused when asked for). Null, with a logged
/// reason, on any failure.
///
/// # Safety
///
/// Every string must be null or NUL-terminated and valid for the call; the callback must be
/// valid for the instance's life.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const c_uint,
    _n_required: usize,
    env: *mut c_void,
    log: fmi3LogMessageCallback,
    _intermediate_update: *mut c_void,
) -> *mut c_void {
    let r = catch_unwind(AssertUnwindSafe(|| unsafe {
        let fail = |msg: String| {
            if let Some(l) = log {
                let m = CString::new(msg.replace('\0', " ")).unwrap_or_default();
                // SAFETY: the importer's callback; both strings valid for the call.
                l(env, FMI2_ERROR, c"logError".as_ptr(), m.as_ptr());
            }
            std::ptr::null_mut()
        };
        if event_mode_used {
            return fail("event mode is not provided (hasEventMode=\"false\")".into());
        }
        let Some(dir) = text(resource_path) else {
            return fail("no resourcePath given".into());
        };
        let (inst, file) = match load(
            std::path::Path::new(dir),
            text(token),
            "instantiation token",
        ) {
            Ok(x) => x,
            Err(msg) => return fail(msg),
        };
        let name = text(name).unwrap_or("hoistsim");
        let c = Box::new(Component {
            inst,
            name: CString::new(name.replace('\0', " ")).unwrap_or_default(),
            logger: None,
            logger3: log,
            env,
            logging_on,
            states: std::collections::HashSet::new(),
        });
        c.log(
            FMI2_OK,
            c"logInfo",
            &format!("instantiated from {}", file.display()),
        );
        Box::into_raw(c) as *mut c_void
    }));
    r.unwrap_or(std::ptr::null_mut())
}

/// fmi3FreeInstance.
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`]; freed once.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
    unsafe { fmi2FreeInstance(c) }
}

/// fmi3EnterInitializationMode: the start time is the plant's t = 0 (any finite time); the
/// tolerance and stop time are not used (the steps decide).
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`].
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    c: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> fmi3Status {
    unsafe {
        with(c, |c| {
            let r = c
                .inst
                .setup_experiment(start_time)
                .and_then(|_| c.inst.enter_initialization());
            result(c, r)
        })
    }
}

/// fmi3ExitInitializationMode: into step mode (no event mode).
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`].
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> fmi3Status {
    unsafe {
        with(c, |c| {
            let r = c.inst.exit_initialization();
            result(c, r)
        })
    }
}

/// fmi3EnterStepMode: the instance is in step mode after initialisation already (no event
/// mode), so this is accepted and changes nothing.
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`].
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterStepMode(c: *mut c_void) -> fmi3Status {
    unsafe { with(c, |_| FMI2_OK) }
}

/// fmi3Terminate.
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`].
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(c: *mut c_void) -> fmi3Status {
    unsafe { fmi2Terminate(c) }
}

/// fmi3Reset.
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`].
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(c: *mut c_void) -> fmi3Status {
    unsafe { fmi2Reset(c) }
}

/// fmi3DoStep: as fmi2DoStep (the rule in `Instance::do_step`); never asks for event
/// handling, never returns early; `lastSuccessfulTime` is the communication point reached
/// (the one the step started from if it was refused).
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`]; each out pointer null or writable.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    c: *mut c_void,
    t: f64,
    h: f64,
    no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> fmi3Status {
    unsafe {
        let s = fmi2DoStep(c, t, h, c_int::from(no_set_prior));
        let (faulted, at) = if c.is_null() {
            (false, t)
        } else {
            // SAFETY: as in `with`: a live instance, not used concurrently.
            let comp = &*(c as *const Component);
            (
                comp.inst.mode() == hoistsim::fmu::Mode::Error,
                comp.inst.time_s(),
            )
        };
        for (p, v) in [
            (event_handling_needed, false),
            (terminate_simulation, faulted),
            (early_return, false),
        ] {
            if !p.is_null() {
                *p = v;
            }
        }
        if !last_successful_time.is_null() {
            *last_successful_time = at;
        }
        s
    }
}

/// `fmi3GetFloat64`: value reference 0 is `time`, the others as fmi2GetReal.
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`]; `vr` holds `n` references and `value` room for `n_values`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut f64,
    n_values: usize,
) -> fmi3Status {
    if n != n_values {
        return unsafe { wrong_count(c, "fmi3GetFloat64") };
    }
    unsafe {
        get_each(c, "fmi3GetFloat64", vr, n, value, |i, r| {
            if r == TIME_VR {
                Ok(i.time_s())
            } else {
                i.get_real(r)
            }
        })
    }
}

/// `fmi3SetFloat64`: as fmi2SetReal (`time` is not settable).
///
/// # Safety
///
/// As [`fmi3GetFloat64`].
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const f64,
    n_values: usize,
) -> fmi3Status {
    if n != n_values {
        return unsafe { wrong_count(c, "fmi3SetFloat64") };
    }
    unsafe { set_each(c, "fmi3SetFloat64", vr, n, value, Instance::set_real) }
}

/// `fmi3GetInt32`: as fmi2GetInteger.
///
/// # Safety
///
/// As [`fmi3GetFloat64`].
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt32(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut i32,
    n_values: usize,
) -> fmi3Status {
    if n != n_values {
        return unsafe { wrong_count(c, "fmi3GetInt32") };
    }
    unsafe { get_each(c, "fmi3GetInt32", vr, n, value, Instance::get_integer) }
}

/// `fmi3SetInt32`: this FMU has no Int32 inputs (an error naming the variable).
///
/// # Safety
///
/// As [`fmi3GetFloat64`].
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt32(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const i32,
    n_values: usize,
) -> fmi3Status {
    if n != n_values {
        return unsafe { wrong_count(c, "fmi3SetInt32") };
    }
    unsafe { set_each(c, "fmi3SetInt32", vr, n, value, Instance::set_integer) }
}

/// `fmi3GetBoolean`: as fmi2GetBoolean (fmi3Boolean is C's bool).
///
/// # Safety
///
/// As [`fmi3GetFloat64`].
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut bool,
    n_values: usize,
) -> fmi3Status {
    if n != n_values {
        return unsafe { wrong_count(c, "fmi3GetBoolean") };
    }
    unsafe { get_each(c, "fmi3GetBoolean", vr, n, value, Instance::get_boolean) }
}

/// `fmi3SetBoolean`: as fmi2SetBoolean.
///
/// # Safety
///
/// As [`fmi3GetFloat64`]; each value a C bool (0 or 1).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const bool,
    n_values: usize,
) -> fmi3Status {
    if n != n_values {
        return unsafe { wrong_count(c, "fmi3SetBoolean") };
    }
    unsafe { set_each(c, "fmi3SetBoolean", vr, n, value, Instance::set_boolean) }
}

/// An array call whose value count is not its reference count (every variable is a scalar).
unsafe fn wrong_count(c: *mut c_void, call: &str) -> fmi3Status {
    unsafe {
        with(c, |c| {
            c.log(
                FMI2_ERROR,
                c"logError",
                &format!(
                    "{call}: nValues differs from nValueReferences (every variable is a scalar)"
                ),
            );
            FMI2_ERROR
        })
    }
}

/// fmi3GetFMUState: as fmi2GetFMUstate.
///
/// # Safety
///
/// As [`fmi3SetDebugLogging`]; `state` null or writable, holding null or a state of this
/// instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(c: *mut c_void, state: *mut *mut c_void) -> fmi3Status {
    unsafe { fmi2GetFMUstate(c, state) }
}

/// fmi3SetFMUState: as fmi2SetFMUstate.
///
/// # Safety
///
/// As [`fmi3GetFMUState`].
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(c: *mut c_void, state: *mut c_void) -> fmi3Status {
    unsafe { fmi2SetFMUstate(c, state) }
}

/// fmi3FreeFMUState: as fmi2FreeFMUstate.
///
/// # Safety
///
/// As [`fmi3GetFMUState`].
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(c: *mut c_void, state: *mut *mut c_void) -> fmi3Status {
    unsafe { fmi2FreeFMUstate(c, state) }
}

/// An `fmi3*` function this FMU does not provide, for the instance `c`: logged, an error.
unsafe fn not_provided(c: *mut c_void, call: &str, why: &str) -> fmi3Status {
    unsafe {
        with(c, |c| {
            c.log(FMI2_ERROR, c"logError", &format!("{call}: {why}"));
            FMI2_ERROR
        })
    }
}

/// The typed array getters and setters of the types this FMU has no variable of: an error
/// naming the call (every variable is Float64, Int32 or Boolean).
macro_rules! no_variables_of_type {
    ($($get:ident, $set:ident, $t:ty;)*) => {$(
        #[doc = concat!("`", stringify!($get), "`: no variable has this type (an error).")]
        ///
        /// # Safety
        ///
        /// As [`fmi3GetFloat64`].
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            c: *mut c_void,
            _vr: *const c_uint,
            _n: usize,
            _value: *mut $t,
            _n_values: usize,
        ) -> fmi3Status {
            unsafe { not_provided(c, stringify!($get), "no variable has this type (Float64, Int32 and Boolean only)") }
        }
        #[doc = concat!("`", stringify!($set), "`: no variable has this type (an error).")]
        ///
        /// # Safety
        ///
        /// As [`fmi3GetFloat64`].
        #[no_mangle]
        pub unsafe extern "C" fn $set(
            c: *mut c_void,
            _vr: *const c_uint,
            _n: usize,
            _value: *const $t,
            _n_values: usize,
        ) -> fmi3Status {
            unsafe { not_provided(c, stringify!($set), "no variable has this type (Float64, Int32 and Boolean only)") }
        }
    )*};
}

no_variables_of_type! {
    fmi3GetFloat32, fmi3SetFloat32, f32;
    fmi3GetInt8, fmi3SetInt8, i8;
    fmi3GetUInt8, fmi3SetUInt8, u8;
    fmi3GetInt16, fmi3SetInt16, i16;
    fmi3GetUInt16, fmi3SetUInt16, u16;
    fmi3GetUInt32, fmi3SetUInt32, u32;
    fmi3GetInt64, fmi3SetInt64, i64;
    fmi3GetUInt64, fmi3SetUInt64, u64;
    fmi3GetString, fmi3SetString, *const c_char;
}

/// The functions of parts of FMI 3.0 this co-simulation FMU does not have (model exchange,
/// event mode, clocks, configuration mode, serialisation, derivatives): each takes the
/// instance first and answers an error with the reason. The other arguments are never read.
macro_rules! not_in_this_fmu {
    ($($name:ident ( $($arg:ident : $t:ty),* ) => $why:expr;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not provided (", $why, "): an error.")]
        ///
        /// # Safety
        ///
        /// `c` must be null or a live instance of this library; the other arguments are not read.
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, $(_: $t),*) -> fmi3Status {
            unsafe { not_provided(c, stringify!($name), $why) }
        }
    )*};
}

not_in_this_fmu! {
    fmi3GetBinary(vr: *const c_uint, n: usize, sizes: *mut usize, values: *mut *const u8, nv: usize) => "no Binary variables";
    fmi3SetBinary(vr: *const c_uint, n: usize, sizes: *const usize, values: *const *const u8, nv: usize) => "no Binary variables";
    fmi3GetClock(vr: *const c_uint, n: usize, values: *mut bool) => "this FMU has no clocks";
    fmi3SetClock(vr: *const c_uint, n: usize, values: *const bool) => "this FMU has no clocks";
    fmi3GetNumberOfVariableDependencies(vr: c_uint, n: *mut usize) => "no dependency information (the model structure lists none)";
    fmi3GetVariableDependencies(dep: c_uint, el: *mut usize, ind: *mut c_uint, elind: *mut usize, kinds: *mut c_int, n: usize) => "no dependency information";
    fmi3SerializedFMUStateSize(s: *mut c_void, size: *mut usize) => "no state serialisation (canSerializeFMUState=\"false\")";
    fmi3SerializeFMUState(s: *mut c_void, bytes: *mut u8, size: usize) => "no state serialisation (canSerializeFMUState=\"false\")";
    fmi3DeserializeFMUState(bytes: *const u8, size: usize, s: *mut *mut c_void) => "no state serialisation (canSerializeFMUState=\"false\")";
    fmi3GetDirectionalDerivative(u: *const c_uint, nu: usize, k: *const c_uint, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) => "no directional derivatives";
    fmi3GetAdjointDerivative(u: *const c_uint, nu: usize, k: *const c_uint, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) => "no adjoint derivatives";
    fmi3EnterConfigurationMode() => "no structural parameters";
    fmi3ExitConfigurationMode() => "no structural parameters";
    fmi3GetIntervalDecimal(vr: *const c_uint, n: usize, iv: *mut f64, q: *mut c_int) => "this FMU has no clocks";
    fmi3GetIntervalFraction(vr: *const c_uint, n: usize, c: *mut u64, r: *mut u64, q: *mut c_int) => "this FMU has no clocks";
    fmi3GetShiftDecimal(vr: *const c_uint, n: usize, s: *mut f64) => "this FMU has no clocks";
    fmi3GetShiftFraction(vr: *const c_uint, n: usize, c: *mut u64, r: *mut u64) => "this FMU has no clocks";
    fmi3SetIntervalDecimal(vr: *const c_uint, n: usize, iv: *const f64) => "this FMU has no clocks";
    fmi3SetIntervalFraction(vr: *const c_uint, n: usize, c: *const u64, r: *const u64) => "this FMU has no clocks";
    fmi3SetShiftDecimal(vr: *const c_uint, n: usize, s: *const f64) => "this FMU has no clocks";
    fmi3SetShiftFraction(vr: *const c_uint, n: usize, c: *const u64, r: *const u64) => "this FMU has no clocks";
    fmi3EvaluateDiscreteStates() => "no event mode";
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c2: *mut bool, d: *mut bool, e: *mut bool, f: *mut f64) => "no event mode";
    fmi3EnterEventMode() => "no event mode";
    fmi3EnterContinuousTimeMode() => "co-simulation only, no model exchange";
    fmi3CompletedIntegratorStep(no_set: bool, enter: *mut bool, term: *mut bool) => "co-simulation only, no model exchange";
    fmi3SetTime(t: f64) => "co-simulation only, no model exchange";
    fmi3SetContinuousStates(x: *const f64, n: usize) => "co-simulation only, no model exchange";
    fmi3GetContinuousStateDerivatives(dx: *mut f64, n: usize) => "co-simulation only, no model exchange";
    fmi3GetEventIndicators(z: *mut f64, n: usize) => "co-simulation only, no model exchange";
    fmi3GetContinuousStates(x: *mut f64, n: usize) => "co-simulation only, no model exchange";
    fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize) => "co-simulation only, no model exchange";
    fmi3GetNumberOfEventIndicators(n: *mut usize) => "co-simulation only, no model exchange";
    fmi3GetNumberOfContinuousStates(n: *mut usize) => "co-simulation only, no model exchange";
    fmi3GetOutputDerivatives(vr: *const c_uint, n: usize, order: *const i32, v: *mut f64, nv: usize) => "output derivatives are not provided";
    fmi3ActivateModelPartition(clock: c_uint, t: f64) => "no scheduled execution";
}
