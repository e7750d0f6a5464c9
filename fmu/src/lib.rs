//! The C boundary of the hoistsim FMU (FMI 2.0 co-simulation): every `fmi2*` function of the
//! standard, exported unmangled. Each one checks its pointers, calls [`hoistsim::fmu::Instance`]
//! inside `catch_unwind` (a panic never crosses into the importer: it becomes `fmi2Fatal` with
//! a logged message), and turns an error into `fmi2Error` with the error's whole chain sent to
//! the importer's logger. A message reaches the logger with every `%` doubled and no
//! variadic arguments, so it is never read as a format string and Python loggers, which do
//! not format, print it as it is.
#![deny(missing_docs)]
#![allow(non_snake_case, non_camel_case_types)]
#![deny(unsafe_op_in_unsafe_fn, missing_debug_implementations, unreachable_pub)]

pub mod fmi3;

use hoistsim::fmu::{FmuError, Instance, Mode};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// fmi2Status.
pub type fmi2Status = c_int;
/// fmi2OK.
pub const FMI2_OK: fmi2Status = 0;
/// fmi2Warning.
pub const FMI2_WARNING: fmi2Status = 1;
/// fmi2Discard.
pub const FMI2_DISCARD: fmi2Status = 2;
/// fmi2Error.
pub const FMI2_ERROR: fmi2Status = 3;
/// fmi2Fatal.
pub const FMI2_FATAL: fmi2Status = 4;

/// fmi2Type: co-simulation.
pub const FMI2_COSIMULATION: c_int = 1;

/// fmi2CallbackLogger (C-variadic).
pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        env: *mut c_void,
        instance_name: *const c_char,
        status: fmi2Status,
        category: *const c_char,
        message: *const c_char,
        ...
    ),
>;

/// fmi2CallbackFunctions.
#[repr(C)]
#[derive(Debug)]
pub struct fmi2CallbackFunctions {
    /// Logger.
    pub logger: fmi2CallbackLogger,
    /// calloc-like allocator (unused: this FMU allocates with Rust's allocator).
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// free-like (unused).
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Asynchronous step finished (unused: steps are synchronous).
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, fmi2Status)>,
    /// The importer's environment pointer, passed back to the logger.
    pub component_environment: *mut c_void,
}

/// One instance behind an fmi2Component (or an fmi3Instance: [`fmi3`]).
pub struct Component {
    inst: Instance,
    name: CString,
    logger: fmi2CallbackLogger,
    /// The FMI 3.0 importer's logger (then `logger` is none).
    logger3: fmi3::fmi3LogMessageCallback,
    env: *mut c_void,
    logging_on: bool,
    /// The FMU states this instance made and has not freed: a pointer not in here (another
    /// instance's, another model's, garbage) is refused before it is read.
    states: std::collections::HashSet<usize>,
}

impl std::fmt::Debug for Component {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Component")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl Component {
    fn log(&self, status: fmi2Status, category: &CStr, msg: &str) {
        if status == FMI2_OK && !self.logging_on {
            return;
        }
        if let Some(l3) = self.logger3 {
            // FMI 3.0 passes the message as it is (no format string).
            let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
            // SAFETY: the importer gave this callback; both strings are valid for the call.
            unsafe { l3(self.env, status, category.as_ptr(), text.as_ptr()) };
            return;
        }
        let Some(logger) = self.logger else { return };
        let text = format_safe(msg);
        // SAFETY: the importer gave this logger; every pointer is a valid C string for the
        // call, and the message has no conversion left (every '%' doubled).
        unsafe {
            logger(
                self.env,
                self.name.as_ptr(),
                status,
                category.as_ptr(),
                text.as_ptr(),
            )
        }
    }
    fn error(&mut self, e: &FmuError) -> fmi2Status {
        let mut msg = e.to_string();
        let mut src = std::error::Error::source(e);
        while let Some(s) = src {
            msg.push_str(": ");
            msg.push_str(&s.to_string());
            src = s.source();
        }
        self.log(FMI2_ERROR, c"logError", &msg);
        // A refused call leaves the instance usable; a plant fault ends the simulation.
        if matches!(e, FmuError::Plant { .. } | FmuError::Config(_)) {
            self.inst.fail();
        }
        FMI2_ERROR
    }
}

/// The message as the logger's format argument with nothing left to format: each '%' doubled
/// (a C logger prints it as '%'), NULs replaced. Importers differ: C ones format the message
/// with its arguments, Python ones (FMPy, libcosimpy) print it as it is, so no arguments are
/// passed at all.
fn format_safe(msg: &str) -> CString {
    CString::new(msg.replace('\0', " ").replace('%', "%%")).unwrap_or_default()
}

fn result(c: &mut Component, r: Result<(), FmuError>) -> fmi2Status {
    match r {
        Ok(()) => FMI2_OK,
        Err(e) => c.error(&e),
    }
}

/// Run `f` on the component: a null component is an error, a panic is fatal (logged).
unsafe fn with(c: *mut c_void, f: impl FnOnce(&mut Component) -> fmi2Status) -> fmi2Status {
    if c.is_null() {
        return FMI2_ERROR;
    }
    // SAFETY: a non-null component is one fmi2Instantiate returned and not yet freed (the
    // importer's duty under FMI 2.0); calls on one instance are not concurrent.
    let comp = unsafe { &mut *(c as *mut Component) };
    match catch_unwind(AssertUnwindSafe(|| f(&mut *comp))) {
        Ok(s) => s,
        Err(p) => {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            comp.inst.fail();
            comp.log(
                FMI2_FATAL,
                c"logError",
                &format!("internal error (a bug in hoistsim, please report it): {what}"),
            );
            FMI2_FATAL
        }
    }
}

/// A slice from a C array, or None if the pointer is null while `n > 0`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the importer passes `n` valid elements (FMI 2.0).
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: as `slice`, and the importer owns the buffer for the call.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null_arrays(c: &mut Component, call: &str) -> fmi2Status {
    c.log(
        FMI2_ERROR,
        c"logError",
        &format!("{call}: a null array with a non-zero count"),
    );
    FMI2_ERROR
}

/// The path of a `file:` URI (`file:///a/b`, `file://localhost/a/b`, `file:/a/b`),
/// percent-decoded.
pub fn uri_path(uri: &str) -> Option<std::path::PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let path = if let Some(r) = rest.strip_prefix("//") {
        let slash = r.find('/')?;
        let host = &r[..slash];
        if !(host.is_empty() || host == "localhost") {
            return None;
        }
        &r[slash..]
    } else {
        rest
    };
    let b = path.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    path_of_bytes(out)
}

/// A decoded URI path as a path: any bytes on Unix.
#[cfg(unix)]
fn path_of_bytes(b: Vec<u8>) -> Option<std::path::PathBuf> {
    use std::os::unix::ffi::OsStringExt;
    Some(std::ffi::OsString::from_vec(b).into())
}

/// A decoded URI path as a path on Windows: UTF-8, and `/C:/dir` (from `file:///C:/dir`)
/// is `C:/dir`.
#[cfg(not(unix))]
fn path_of_bytes(b: Vec<u8>) -> Option<std::path::PathBuf> {
    let s = String::from_utf8(b).ok()?;
    let drive = matches!(s.as_bytes(), [b'/', d, b':', ..] if d.is_ascii_alphabetic());
    Some(std::path::PathBuf::from(if drive {
        &s[1..]
    } else {
        &s[..]
    }))
}

/// The instance of the shaft in `dir`'s `shaft.toml`, whose `token` (fmi2's GUID, fmi3's
/// instantiation token, named `what`) must be the one this library derives from it: the
/// error says why not.
fn load(
    dir: &std::path::Path,
    token: Option<&str>,
    what: &str,
) -> Result<(Instance, std::path::PathBuf), String> {
    let file = dir.join(hoistsim::fmu::SHAFT_RESOURCE);
    let cfg_text = hoistsim::config::read_text(&file)
        .map_err(|e| format!("reading {}: {e}", file.display()))?;
    let want = hoistsim::fmu::guid(&cfg_text);
    match token {
        Some(g) if g == want => {}
        g => {
            return Err(format!(
                "{what} {g:?} does not match this library and its resources ({want}): the FMU was changed after it was built"
            ))
        }
    }
    let inst = Instance::new(&cfg_text).map_err(|e| {
        let mut msg = format!("{}: {e}", file.display());
        let mut src = std::error::Error::source(&e);
        while let Some(s) = src {
            msg.push_str(": ");
            msg.push_str(&s.to_string());
            src = s.source();
        }
        msg
    })?;
    Ok((inst, file))
}

unsafe fn text<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: FMI strings are NUL-terminated and live for the call.
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

// ---- inquiry -------------------------------------------------------------------------

/// fmi2GetTypesPlatform.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// fmi2GetVersion.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// fmi2SetDebugLogging: on or off for every category (this FMU has two).
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    logging_on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            c.logging_on = logging_on != 0;
            FMI2_OK
        })
    }
}

// ---- creation and destruction -----------------------------------------------------------

/// fmi2Instantiate: reads `resources/shaft.toml` from `resource_location`, checks the GUID
/// against it and validates the config. Null (with a logged reason) on any failure.
///
/// # Safety
///
/// Every string argument must be null or NUL-terminated and valid for the call; `functions`
/// must be null or point to callbacks valid for the instance's life (FMI 2.0, 2.1.5).
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const fmi2CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> *mut c_void {
    let r = catch_unwind(AssertUnwindSafe(|| unsafe {
        instantiate(
            instance_name,
            fmu_type,
            guid,
            resource_location,
            functions,
            logging_on,
        )
    }));
    r.unwrap_or(std::ptr::null_mut())
}

unsafe fn instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const fmi2CallbackFunctions,
    logging_on: c_int,
) -> *mut c_void {
    let (logger, env) = if functions.is_null() {
        (None, std::ptr::null_mut())
    } else {
        // SAFETY: a non-null callback struct from the importer.
        let f = unsafe { &*functions };
        (f.logger, f.component_environment)
    };
    let name = unsafe { text(instance_name) }.unwrap_or("hoistsim");
    let fail = |msg: String| {
        if let Some(l) = logger {
            let n = CString::new(name.replace('\0', " ")).unwrap_or_default();
            let m = format_safe(&msg);
            // SAFETY: as in Component::log.
            unsafe {
                l(
                    env,
                    n.as_ptr(),
                    FMI2_ERROR,
                    c"logError".as_ptr(),
                    m.as_ptr(),
                )
            };
        }
        std::ptr::null_mut()
    };
    if fmu_type != FMI2_COSIMULATION {
        return fail("this FMU supports co-simulation only (fmi2CoSimulation)".into());
    }
    let Some(loc) = (unsafe { text(resource_location) }) else {
        return fail("no fmuResourceLocation given".into());
    };
    let Some(dir) = uri_path(loc) else {
        return fail(format!(
            "fmuResourceLocation {loc:?} is not a local file: URI"
        ));
    };
    let (inst, file) = match load(&dir, unsafe { text(guid) }, "GUID") {
        Ok(x) => x,
        Err(msg) => return fail(msg),
    };
    let c = Box::new(Component {
        inst,
        name: CString::new(name).unwrap_or_default(),
        logger,
        logger3: None,
        env,
        logging_on: logging_on != 0,
        states: std::collections::HashSet::new(),
    });
    c.log(
        FMI2_OK,
        c"logInfo",
        &format!("instantiated from {}", file.display()),
    );
    Box::into_raw(c) as *mut c_void
}

/// fmi2FreeInstance.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: a component from fmi2Instantiate, freed once (the importer's duty).
        let b = unsafe { Box::from_raw(c as *mut Component) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(b)));
    }
}

// ---- initialisation, termination, reset ----------------------------------------------------

/// fmi2SetupExperiment: only before initialisation (after it, an error); any finite start
/// time (the plant's t = 0), the stop time and tolerance unused (the steps decide).
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let r = c.inst.setup_experiment(start_time);
            result(c, r)
        })
    }
}

/// fmi2EnterInitializationMode.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let r = c.inst.enter_initialization();
            result(c, r)
        })
    }
}

/// fmi2ExitInitializationMode: the plant is built at rest with the parameters set.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let r = c.inst.exit_initialization();
            if r.is_ok() {
                c.log(FMI2_OK, c"logInfo", "plant built at rest, brake applied");
            }
            result(c, r)
        })
    }
}

/// fmi2Terminate.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let r = c.inst.terminate();
            result(c, r)
        })
    }
}

/// fmi2Reset.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            c.inst.reset();
            FMI2_OK
        })
    }
}

// ---- get and set ---------------------------------------------------------------------------

/// Read `n` values into `value` with `get`, stopping at the first refusal.
unsafe fn get_each<T>(
    c: *mut c_void,
    call: &'static str,
    vr: *const c_uint,
    n: usize,
    value: *mut T,
    get: impl Fn(&mut Instance, u32) -> Result<T, FmuError>,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let (Some(vr), Some(out)) = (slice(vr, n), slice_mut(value, n)) else {
                return null_arrays(c, call);
            };
            for (r, o) in vr.iter().zip(out.iter_mut()) {
                match get(&mut c.inst, *r) {
                    Ok(x) => *o = x,
                    Err(e) => return c.error(&e),
                }
            }
            FMI2_OK
        })
    }
}

/// Set `n` values from `value` with `set`, stopping at the first refusal.
unsafe fn set_each<T: Copy>(
    c: *mut c_void,
    call: &'static str,
    vr: *const c_uint,
    n: usize,
    value: *const T,
    set: impl Fn(&mut Instance, u32, T) -> Result<(), FmuError>,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let (Some(vr), Some(v)) = (slice(vr, n), slice(value, n)) else {
                return null_arrays(c, call);
            };
            for (r, x) in vr.iter().zip(v) {
                if let Err(e) = set(&mut c.inst, *r, *x) {
                    return c.error(&e);
                }
            }
            FMI2_OK
        })
    }
}

/// fmi2GetReal.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut f64,
) -> fmi2Status {
    unsafe { get_each(c, "fmi2GetReal", vr, n, value, Instance::get_real) }
}

/// fmi2GetInteger.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> fmi2Status {
    unsafe { get_each(c, "fmi2GetInteger", vr, n, value, Instance::get_integer) }
}

/// fmi2GetBoolean.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> fmi2Status {
    unsafe {
        get_each(c, "fmi2GetBoolean", vr, n, value, |i, r| {
            i.get_boolean(r).map(c_int::from)
        })
    }
}

/// fmi2GetString: this FMU has no String variables.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: *mut c_void,
    _vr: *const c_uint,
    n: usize,
    _value: *mut *const c_char,
) -> fmi2Status {
    unsafe { with(c, |c| no_strings(c, n, "fmi2GetString")) }
}

fn no_strings(c: &mut Component, n: usize, call: &str) -> fmi2Status {
    if n == 0 {
        return FMI2_OK;
    }
    c.log(
        FMI2_ERROR,
        c"logError",
        &format!("{call}: this FMU has no String variables"),
    );
    FMI2_ERROR
}

/// fmi2SetReal.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const f64,
) -> fmi2Status {
    unsafe { set_each(c, "fmi2SetReal", vr, n, value, Instance::set_real) }
}

/// fmi2SetInteger.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> fmi2Status {
    unsafe { set_each(c, "fmi2SetInteger", vr, n, value, Instance::set_integer) }
}

/// fmi2SetBoolean (any non-zero value is true).
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> fmi2Status {
    unsafe {
        set_each(c, "fmi2SetBoolean", vr, n, value, |i, r, x| {
            i.set_boolean(r, x != 0)
        })
    }
}

/// fmi2SetString: this FMU has no String variables.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: *mut c_void,
    _vr: *const c_uint,
    n: usize,
    _value: *const *const c_char,
) -> fmi2Status {
    unsafe { with(c, |c| no_strings(c, n, "fmi2SetString")) }
}

// ---- FMU state -----------------------------------------------------------------------------

/// fmi2GetFMUstate: a copy of the whole plant state (reusing `*state` if it is one).
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: *mut c_void, state: *mut *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            if state.is_null() {
                return null_arrays(c, "fmi2GetFMUstate");
            }
            let old = *state;
            if !old.is_null() && !c.states.contains(&(old as usize)) {
                return not_ours(c, "fmi2GetFMUstate");
            }
            match c.inst.save() {
                Ok(s) => {
                    if !old.is_null() {
                        c.states.remove(&(old as usize));
                        // SAFETY: a state this instance made (in `states`), not freed.
                        drop(Box::from_raw(old as *mut hoistsim::fmu::instance::Sim));
                    }
                    let p = Box::into_raw(s) as *mut c_void;
                    c.states.insert(p as usize);
                    *state = p;
                    FMI2_OK
                }
                Err(e) => c.error(&e),
            }
        })
    }
}

/// fmi2SetFMUstate.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: *mut c_void, state: *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            if state.is_null() {
                return null_arrays(c, "fmi2SetFMUstate");
            }
            if !c.states.contains(&(state as usize)) {
                return not_ours(c, "fmi2SetFMUstate");
            }
            // SAFETY: a state this instance made (in `states`) and has not freed.
            let s = &*(state as *const hoistsim::fmu::instance::Sim);
            let r = c.inst.restore(s);
            result(c, r)
        })
    }
}

/// fmi2FreeFMUstate.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, state: *mut *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            if !state.is_null() && !(*state).is_null() {
                if !c.states.remove(&(*state as usize)) {
                    return not_ours(c, "fmi2FreeFMUstate");
                }
                // SAFETY: a state this instance made (it was in `states`), freed once.
                drop(Box::from_raw(*state as *mut hoistsim::fmu::instance::Sim));
                *state = std::ptr::null_mut();
            }
            FMI2_OK
        })
    }
}

fn not_ours(c: &mut Component, call: &str) -> fmi2Status {
    c.log(
        FMI2_ERROR,
        c"logError",
        &format!("{call}: that FMU state was not made by this instance (or was freed): refused, nothing changed"),
    );
    FMI2_ERROR
}

fn unsupported(c: &mut Component, call: &str, why: &str) -> fmi2Status {
    c.log(FMI2_ERROR, c"logError", &format!("{call}: {why}"));
    FMI2_ERROR
}

/// fmi2SerializedFMUstateSize: not supported (canSerializeFMUstate="false").
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: *mut c_void,
    _state: *mut c_void,
    _size: *mut usize,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2SerializedFMUstateSize",
                "states can be got and set but not serialised",
            )
        })
    }
}

/// fmi2SerializeFMUstate: not supported.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: *mut c_void,
    _state: *mut c_void,
    _bytes: *mut c_char,
    _size: usize,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2SerializeFMUstate",
                "states can be got and set but not serialised",
            )
        })
    }
}

/// fmi2DeSerializeFMUstate: not supported.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: *mut c_void,
    _bytes: *const c_char,
    _size: usize,
    _state: *mut *mut c_void,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2DeSerializeFMUstate",
                "states can be got and set but not serialised",
            )
        })
    }
}

/// fmi2GetDirectionalDerivative: not provided.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: *mut c_void,
    _u: *const c_uint,
    _nu: usize,
    _z: *const c_uint,
    _nz: usize,
    _dv: *const f64,
    _dz: *mut f64,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2GetDirectionalDerivative",
                "not provided (providesDirectionalDerivative=\"false\")",
            )
        })
    }
}

// ---- co-simulation ---------------------------------------------------------------------------

/// fmi2SetRealInputDerivatives: not supported (canInterpolateInputs="false").
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _value: *const f64,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2SetRealInputDerivatives",
                "inputs are held over a step, not interpolated",
            )
        })
    }
}

/// fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder="0").
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `vr` and the value array must each be null with `nvr` = 0 or point to `nvr` valid elements
/// for the duration of the call (a string array's elements NUL-terminated).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2GetRealOutputDerivatives",
                "output derivatives are not provided",
            )
        })
    }
}

/// fmi2DoStep: any positive step from the last communication point; the plant runs the
/// whole ticks that end inside it (`Instance::do_step` states the rule); anything else is
/// refused with fmi2Error and the rule.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `state` must be null or a state this instance's [`fmi2GetFMUstate`] or
/// [`fmi2DeSerializeFMUstate`] returned and [`fmi2FreeFMUstate`] has not freed; byte arrays
/// must hold the size given.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: *mut c_void,
    t: f64,
    h: f64,
    _no_set_fmu_state_prior: c_int,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            let r = c.inst.do_step(t, h);
            result(c, r)
        })
    }
}

/// fmi2CancelStep: steps are synchronous and bounded (at most `MAX_TICKS_PER_STEP` plant
/// ticks each); nothing is pending to cancel, so this is an error.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: *mut c_void) -> fmi2Status {
    unsafe {
        with(c, |c| {
            unsupported(
                c,
                "fmi2CancelStep",
                "steps are synchronous (no pending step)",
            )
        })
    }
}

/// fmi2GetStatus: steps are synchronous; no status to ask for.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: *mut c_void,
    _kind: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    unsafe { with(c, |_| FMI2_DISCARD) }
}

/// fmi2GetRealStatus: `fmi2LastSuccessfulTime` (2) is the plant's time.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `value` must be null or point to writable storage of its type.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: *mut c_void,
    kind: c_int,
    value: *mut f64,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            if kind == 2 && !value.is_null() {
                *value = c.inst.time_s();
                FMI2_OK
            } else {
                FMI2_DISCARD
            }
        })
    }
}

/// fmi2GetIntegerStatus: none.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: *mut c_void,
    _kind: c_int,
    _value: *mut c_int,
) -> fmi2Status {
    unsafe { with(c, |_| FMI2_DISCARD) }
}

/// fmi2GetBooleanStatus: `fmi2Terminated` (3) is whether the plant stopped on a fault.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
/// `value` must be null or point to writable storage of its type.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: *mut c_void,
    kind: c_int,
    value: *mut c_int,
) -> fmi2Status {
    unsafe {
        with(c, |c| {
            if kind == 3 && !value.is_null() {
                *value = (c.inst.mode() == Mode::Error) as c_int;
                FMI2_OK
            } else {
                FMI2_DISCARD
            }
        })
    }
}

/// fmi2GetStringStatus: none.
///
/// # Safety
///
/// `c` must be null or a component that [`fmi2Instantiate`] returned and [`fmi2FreeInstance`]
/// has not freed, and no other call may use it at the same time (FMI 2.0: an instance is not
/// shared between threads).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: *mut c_void,
    _kind: c_int,
    _value: *mut *const c_char,
) -> fmi2Status {
    unsafe { with(c, |_| FMI2_DISCARD) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn file_uris_become_paths() {
        use super::uri_path;
        assert_eq!(
            uri_path("file:///tmp/a%20b/res").unwrap().to_str(),
            Some("/tmp/a b/res")
        );
        assert_eq!(uri_path("file://localhost/x").unwrap().to_str(), Some("/x"));
        assert_eq!(uri_path("file:/x/y").unwrap().to_str(), Some("/x/y"));
        assert!(uri_path("http://host/x").is_none());
        assert!(uri_path("file://otherhost/x").is_none());
        assert!(uri_path("file:///bad%zz").is_none());
    }
}
