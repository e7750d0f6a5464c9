//! The C boundary called as an importer calls it: instantiation checks the GUID against the
//! resources, null arrays and bad values are errors (never a crash), states round-trip, and a
//! refused call leaves the instance usable.

use hoistsim_fmu::*;
use std::ffi::{c_void, CString};
use std::ptr::{null, null_mut};

fn resources(cfg: &str) -> (tempfile::TempDir, CString) {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/",
        "paper-case2-damped.toml"
    ))
    .unwrap();
    let text = if cfg.is_empty() {
        text
    } else {
        cfg.to_string()
    };
    std::fs::write(dir.path().join("shaft.toml"), text).unwrap();
    let uri = CString::new(format!("file://{}", dir.path().display())).unwrap();
    (dir, uri)
}

unsafe fn instantiate(uri: &CString, guid: &str) -> *mut c_void {
    let guid = CString::new(guid).unwrap();
    unsafe {
        fmi2Instantiate(
            c"t".as_ptr(),
            FMI2_COSIMULATION,
            guid.as_ptr(),
            uri.as_ptr(),
            null(),
            0,
            0,
        )
    }
}

#[test]
fn the_c_boundary_refuses_bad_calls_and_keeps_working() {
    let (dir, uri) = resources("");
    let text = std::fs::read_to_string(dir.path().join("shaft.toml")).unwrap();
    let guid = hoistsim::fmu::guid(&text);
    unsafe {
        assert!(instantiate(&uri, "{not-the-guid}").is_null());
        let wrong_type = fmi2Instantiate(
            c"t".as_ptr(),
            0,
            CString::new(guid.clone()).unwrap().as_ptr(),
            uri.as_ptr(),
            null(),
            0,
            0,
        );
        assert!(wrong_type.is_null());
        let c = instantiate(&uri, &guid);
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, f64::NAN, 0, 0.0), FMI2_ERROR);
        assert_eq!(
            fmi2SetupExperiment(c, 0, 0.0, 5.0, 0, 0.0),
            FMI2_OK,
            "any start time"
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            FMI2_ERROR,
            "not after initialisation has begun"
        );
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_ERROR);
        // Null arrays with a count, NaN, an unknown reference.
        assert_eq!(fmi2GetReal(c, null(), 3, null_mut()), FMI2_ERROR);
        let vr = [1u32];
        assert_eq!(
            fmi2SetReal(c, vr.as_ptr(), 1, [f64::NAN].as_ptr()),
            FMI2_ERROR
        );
        let mut x = [0.0f64; 1];
        assert_eq!(
            fmi2GetReal(c, [7777u32].as_ptr(), 1, x.as_mut_ptr()),
            FMI2_ERROR
        );
        // Release the brake with the static holding torque and a little more; step; save.
        // drive_enable (2) and brake_release (3).
        assert_eq!(
            fmi2SetBoolean(c, [2u32, 3].as_ptr(), 2, [1, 1].as_ptr()),
            FMI2_OK
        );
        assert_eq!(fmi2SetReal(c, vr.as_ptr(), 1, [420e3].as_ptr()), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 0.0, -0.5, 1), FMI2_ERROR);
        // Half a tick runs no tick; the rest of the first half second from there on.
        assert_eq!(fmi2DoStep(c, 0.0, 0.0005, 1), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 0.0005, 0.4995, 1), FMI2_OK);
        let mut state: *mut c_void = null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut state), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 0.5, 0.5, 1), FMI2_OK);
        let depth = [107u32]; // cabin1_depth_m
        let mut a = [0.0f64];
        assert_eq!(fmi2GetReal(c, depth.as_ptr(), 1, a.as_mut_ptr()), FMI2_OK);
        assert_eq!(fmi2SetFMUstate(c, state), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 0.5, 0.5, 1), FMI2_OK);
        let mut b = [0.0f64];
        assert_eq!(fmi2GetReal(c, depth.as_ptr(), 1, b.as_mut_ptr()), FMI2_OK);
        assert_eq!(a[0].to_bits(), b[0].to_bits());
        assert!(a[0] < 933.795, "cabin 1 did not rise: {}", a[0]);
        let mut t = 0.0;
        assert_eq!(fmi2GetRealStatus(c, 2, &mut t), FMI2_OK);
        assert_eq!(t, 1.0);
        assert_eq!(fmi2FreeFMUstate(c, &mut state), FMI2_OK);
        assert!(state.is_null());
        assert_eq!(
            fmi2SerializedFMUstateSize(c, null_mut(), null_mut()),
            FMI2_ERROR
        );
        assert_eq!(fmi2Terminate(c), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 1.0, 0.001, 1), FMI2_ERROR);
        assert_eq!(fmi2Reset(c), FMI2_OK);
        fmi2FreeInstance(c);
        assert_eq!(fmi2DoStep(null_mut(), 0.0, 0.001, 1), FMI2_ERROR);
    }
}

#[test]
fn a_state_of_another_instance_or_model_is_refused_and_changes_nothing() {
    let (dir, uri) = resources("");
    let text = std::fs::read_to_string(dir.path().join("shaft.toml")).unwrap();
    let guid = hoistsim::fmu::guid(&text);
    // Another shaft: the lumped rope of the same case.
    let other_text = text.replace("rope = \"lumped\"", "rope = \"galerkin-sc\"");
    let (other_dir, other_uri) = resources(&other_text);
    let other_guid = hoistsim::fmu::guid(&other_text);
    let _keep = (dir, other_dir);
    unsafe {
        let a = instantiate(&uri, &guid);
        let b = instantiate(&other_uri, &other_guid);
        assert!(!a.is_null() && !b.is_null());
        for c in [a, b] {
            assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
            assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        }
        let mut sb: *mut c_void = null_mut();
        assert_eq!(fmi2GetFMUstate(b, &mut sb), FMI2_OK);
        let depth = [107u32];
        let mut before = [0.0f64];
        assert_eq!(fmi2DoStep(a, 0.0, 0.01, 1), FMI2_OK);
        assert_eq!(
            fmi2GetReal(a, depth.as_ptr(), 1, before.as_mut_ptr()),
            FMI2_OK
        );
        assert_eq!(fmi2SetFMUstate(a, sb), FMI2_ERROR, "b's state into a");
        // A pointer that is no state at all, and freeing b's state through a.
        let mut junk = [0u64; 4];
        assert_eq!(
            fmi2SetFMUstate(a, junk.as_mut_ptr() as *mut c_void),
            FMI2_ERROR
        );
        let mut sb_copy = sb;
        assert_eq!(fmi2FreeFMUstate(a, &mut sb_copy), FMI2_ERROR);
        assert!(!sb_copy.is_null());
        // a is unchanged and keeps working.
        let mut t = 0.0;
        assert_eq!(fmi2GetRealStatus(a, 2, &mut t), FMI2_OK);
        assert_eq!(t, 0.01);
        let mut after = [0.0f64];
        assert_eq!(
            fmi2GetReal(a, depth.as_ptr(), 1, after.as_mut_ptr()),
            FMI2_OK
        );
        assert_eq!(before[0].to_bits(), after[0].to_bits());
        assert_eq!(fmi2DoStep(a, 0.01, 0.01, 1), FMI2_OK);
        assert_eq!(fmi2FreeFMUstate(b, &mut sb), FMI2_OK);
        fmi2FreeInstance(a);
        fmi2FreeInstance(b);
    }
}

#[test]
fn a_config_that_does_not_validate_gives_no_instance() {
    let bad = "[drum]\ndiameter_m = -1\n";
    let (_dir, uri) = resources(bad);
    let guid = hoistsim::fmu::guid(bad);
    assert!(unsafe { instantiate(&uri, &guid) }.is_null());
    let missing = CString::new("file:///nonexistent/resources").unwrap();
    assert!(unsafe { instantiate(&missing, &guid) }.is_null());
}

/// The FMI 3.0 functions over the same instance: the token is checked, event mode refused,
/// the start time kept, `time` (reference 0) is the communication point, C bools drive the
/// Boolean inputs, `doStep` fills its out arguments, a count mismatch and a function of a
/// part of FMI 3.0 this FMU lacks are errors, never a crash.
#[test]
fn the_fmi3_boundary_steps_the_same_instance() {
    use hoistsim_fmu::fmi3::*;
    let (dir, _) = resources("");
    let text = std::fs::read_to_string(dir.path().join("shaft.toml")).unwrap();
    let token = CString::new(hoistsim::fmu::guid(&text)).unwrap();
    let path = CString::new(format!("{}/", dir.path().display())).unwrap();
    let new = |token: &CString, event_mode: bool| unsafe {
        fmi3InstantiateCoSimulation(
            c"t".as_ptr(),
            token.as_ptr(),
            path.as_ptr(),
            false,
            false,
            event_mode,
            false,
            null(),
            0,
            null_mut(),
            None,
            null_mut(),
        )
    };
    assert!(new(&CString::new("{wrong}").unwrap(), false).is_null());
    assert!(new(&token, true).is_null(), "event mode is not provided");
    let c = new(&token, false);
    assert!(!c.is_null());
    unsafe {
        assert_eq!(
            fmi3EnterInitializationMode(c, false, 0.0, 2.0, false, 0.0),
            FMI2_OK
        );
        assert_eq!(fmi3ExitInitializationMode(c), FMI2_OK);
        assert_eq!(fmi3EnterStepMode(c), FMI2_OK);
        let mut t = [0.0f64];
        assert_eq!(
            fmi3GetFloat64(c, [TIME_VR].as_ptr(), 1, t.as_mut_ptr(), 1),
            FMI2_OK
        );
        assert_eq!(t[0], 2.0);
        assert_eq!(
            fmi3SetBoolean(c, [2u32, 3].as_ptr(), 2, [true, true].as_ptr(), 2),
            FMI2_OK
        );
        assert_eq!(
            fmi3SetFloat64(c, [1u32].as_ptr(), 1, [2.0e5].as_ptr(), 1),
            FMI2_OK
        );
        let (mut ev, mut term, mut early, mut last) = (true, true, true, 0.0);
        assert_eq!(
            fmi3DoStep(c, 2.0, 0.5, false, &mut ev, &mut term, &mut early, &mut last),
            FMI2_OK
        );
        assert!(!ev && !term && !early);
        assert_eq!(last, 2.5);
        let mut v = [0.0f64; 2];
        assert_eq!(
            fmi3GetFloat64(c, [100u32, 102].as_ptr(), 2, v.as_mut_ptr(), 2),
            FMI2_OK
        );
        assert_eq!(v[0], 0.5, "the plant's t_s counts from the start time");
        assert!(v[1] != 0.0, "the drive turned the drum");
        let mut b = [false];
        assert_eq!(
            fmi3GetBoolean(c, [2u32].as_ptr(), 1, b.as_mut_ptr(), 1),
            FMI2_OK
        );
        assert!(b[0]);
        assert_eq!(
            fmi3GetFloat64(c, [100u32].as_ptr(), 1, v.as_mut_ptr(), 2),
            FMI2_ERROR
        );
        assert_eq!(
            fmi3GetFloat32(c, [100u32].as_ptr(), 1, null_mut(), 1),
            FMI2_ERROR
        );
        assert_eq!(fmi3EnterEventMode(c), FMI2_ERROR);
        // A refused step leaves lastSuccessfulTime at the point reached.
        assert_eq!(
            fmi3DoStep(c, 9.0, 0.5, false, &mut ev, &mut term, &mut early, &mut last),
            FMI2_ERROR
        );
        assert_eq!(last, 2.5);
        let mut state: *mut c_void = null_mut();
        assert_eq!(fmi3GetFMUState(c, &mut state), FMI2_OK);
        assert_eq!(fmi3SetFMUState(c, state), FMI2_OK);
        assert_eq!(fmi3FreeFMUState(c, &mut state), FMI2_OK);
        assert_eq!(fmi3Terminate(c), FMI2_OK);
        fmi3FreeInstance(c);
    }
}
