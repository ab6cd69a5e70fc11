//! The C interface without a server: names and codes against the wire types, the header
//! against the sources, the buffer rules, and the failures that need no server. Plans
//! against a real server are the end-to-end tests' (`tests/tests/e2e/contract.rs`), which
//! compile and run `clients/c/examples/plan.c`.

use super::*;

use std::path::PathBuf;

fn name(code: c_int) -> String {
    // SAFETY: `planner_status_name` returns a static NUL-terminated string.
    unsafe { CStr::from_ptr(planner_status_name(code)) }
        .to_str()
        .expect("UTF-8 name")
        .to_string()
}

fn last_error() -> String {
    // SAFETY: a NUL-terminated string owned by this thread's slot.
    unsafe { CStr::from_ptr(planner_last_error()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn every_wire_status_has_its_code_and_name() {
    let constants = [
        (PLANNER_OK, Status::Ok),
        (PLANNER_UNKNOWN_KIND, Status::UnknownKind),
        (PLANNER_BAD_VERSION, Status::BadVersion),
        (PLANNER_BAD_FIELD, Status::BadField),
        (PLANNER_UNKNOWN_CONFIG, Status::UnknownConfig),
        (PLANNER_STEP_LIMIT_ZERO, Status::StepLimitZero),
        (
            PLANNER_UNREACHABLE_OTHER_BASE_FACE,
            Status::UnreachableOtherBaseFace,
        ),
        (
            PLANNER_UNREACHABLE_OTHER_COMPONENT,
            Status::UnreachableOtherComponent,
        ),
        (PLANNER_NOT_REACHABLE, Status::NotReachable),
        (PLANNER_STEP_LIMIT_EXCEEDED, Status::StepLimitExceeded),
        (PLANNER_RELOAD_FAILED, Status::ReloadFailed),
        (PLANNER_NO_CONFIG_NEAR_POSE, Status::NoConfigNearPose),
        (PLANNER_INTERNAL, Status::Internal),
        (PLANNER_NO_CAPTURE, Status::NoCapture),
        (PLANNER_NO_CONFIG_IN_REGION, Status::NoConfigInRegion),
    ];
    // Every code the wire knows is covered, and nothing beyond.
    let known: Vec<u32> = (0..64).filter(|&c| Status::from_u32(c).is_some()).collect();
    assert_eq!(known.len(), constants.len());
    for (code, status) in constants {
        assert_eq!(code, status as c_int, "{status:?}");
        assert_eq!(name(code), status.name(), "{status:?}");
    }
    // The client's own codes use the command line's names (cli-contract's classify).
    for (code, n) in [
        (PLANNER_BAD_INPUT, "bad_input"),
        (PLANNER_NO_SERVER, "no_server"),
        (PLANNER_TIMEOUT, "timeout"),
        (PLANNER_CONNECTION_LOST, "connection_lost"),
        (PLANNER_BAD_REPLY, "bad_reply"),
        (PLANNER_BUFFER_TOO_SMALL, "buffer_too_small"),
        (PLANNER_PANIC, "panic"),
    ] {
        assert!(code < 0);
        assert_eq!(name(code), n);
    }
    assert_eq!(name(15), "unknown_status");
    assert_eq!(name(-100), "unknown_status");
}

fn header_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("include/planner_client.h")
}

/// The checked-in header is what cbindgen makes of the sources today. With
/// `UPDATE_C_HEADER=1` the test writes it instead.
#[test]
fn header_is_up_to_date() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let config = cbindgen::Config::from_file(format!("{dir}/cbindgen.toml"))
        .expect("clients/c/cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    let path = header_path();
    if std::env::var_os("UPDATE_C_HEADER").is_some() {
        std::fs::write(&path, &generated).expect("write the header");
        return;
    }
    let current = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        current == generated,
        "{} is out of date: regenerate it with \
         UPDATE_C_HEADER=1 cargo test --profile ci -p planner-client-c header",
        path.display()
    );
    // What C callers rely on is in it.
    for needle in [
        "PlannerClient *planner_client_connect(const char *service, uint32_t timeout_ms);",
        "const char *planner_last_error(void);",
        "const char *planner_status_name(int code);",
        "void planner_client_free(struct PlannerClient *client);",
        "#define PLANNER_NOT_REACHABLE 8",
        "#define PLANNER_NO_SERVER -2",
    ] {
        assert!(generated.contains(needle), "header lacks `{needle}`");
    }
}

#[test]
fn answers_longer_than_the_buffer_write_nothing_and_say_the_length() {
    let items = [1u32, 2, 3];
    let mut buf = [0u32; 2];
    let mut len = 0usize;
    // SAFETY: `buf` has room for 2, `len` is a valid place.
    let code = unsafe { hand_out(&items, buf.as_mut_ptr(), buf.len(), &mut len) };
    assert_eq!(code, PLANNER_BUFFER_TOO_SMALL);
    assert_eq!(len, 3);
    assert_eq!(buf, [0, 0]);
    // Asking for the length with no buffer at all.
    // SAFETY: cap 0: nothing is written through the NULL buffer.
    let code = unsafe { hand_out(&items, std::ptr::null_mut(), 0, &mut len) };
    assert_eq!((code, len), (PLANNER_BUFFER_TOO_SMALL, 3));
    let mut big = [0u32; 4];
    // SAFETY: room for 4.
    let code = unsafe { hand_out(&items, big.as_mut_ptr(), big.len(), &mut len) };
    assert_eq!((code, len, big), (PLANNER_OK, 3, [1, 2, 3, 0]));
    // SAFETY: `len` NULL is refused before anything is written.
    let code = unsafe { hand_out(&items, big.as_mut_ptr(), 4, std::ptr::null_mut()) };
    assert_eq!(code, PLANNER_BAD_INPUT);
    // SAFETY: a non-zero capacity with a NULL buffer is refused, not written through.
    let code = unsafe { hand_out(&items, std::ptr::null_mut(), 4, &mut len) };
    assert_eq!(code, PLANNER_BAD_INPUT);
}

#[test]
fn null_arguments_are_refused_with_a_message() {
    let mut len = 0usize;
    let mut path = [0u32; 4];
    // SAFETY: a NULL client is what is being tested; the buffers are valid.
    let code = unsafe { planner_plan(std::ptr::null_mut(), 0, 1, path.as_mut_ptr(), 4, &mut len) };
    assert_eq!(code, PLANNER_BAD_INPUT);
    assert_eq!(last_error(), "the client is NULL");
    let mut out = PlannerConfiguration::default();
    // SAFETY: as above.
    assert_eq!(
        unsafe { planner_describe(std::ptr::null_mut(), 0, &mut out) },
        PLANNER_BAD_INPUT
    );
    let mut info = PlannerInfo::default();
    // SAFETY: as above.
    assert_eq!(
        unsafe { planner_info(std::ptr::null_mut(), &mut info) },
        PLANNER_BAD_INPUT
    );
    // SAFETY: freeing NULL is a no-op.
    unsafe { planner_client_free(std::ptr::null_mut()) };
}

#[test]
fn connecting_to_no_server_gives_null_and_the_reason() {
    let service = format!("planner-client-c/test/none-{}", std::process::id());
    let name = CString::new(service.clone()).expect("no NUL");
    let start = std::time::Instant::now();
    // SAFETY: a NUL-terminated name.
    let client = unsafe { planner_client_connect(name.as_ptr(), 100) };
    assert!(client.is_null());
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "the timeout bounds the wait"
    );
    let message = last_error();
    assert!(
        message.contains("no planner server") && message.contains(&service),
        "{message}"
    );
    assert_eq!(planner_last_status(), PLANNER_NO_SERVER);
    // A name iceoryx2 refuses is a bad input, reported the same way.
    let bad = CString::new("").expect("no NUL");
    // SAFETY: a NUL-terminated name.
    assert!(unsafe { planner_client_connect(bad.as_ptr(), 100) }.is_null());
    assert!(
        last_error().contains("invalid service name"),
        "{}",
        last_error()
    );
    assert_eq!(planner_last_status(), PLANNER_BAD_INPUT);
}

#[test]
fn angles_handed_out_are_wrapped() {
    use std::f64::consts::PI;
    for a in [-10.0, -PI, -3.0, 0.0, 1.0, PI, 3.403, 7.0, 100.0] {
        let w = wrap_angle(a);
        assert!(w > -PI && w <= PI, "{a} -> {w}");
        // The same direction: an independent reference through sine and cosine.
        assert!((w.sin() - a.sin()).abs() < 1e-9 && (w.cos() - a.cos()).abs() < 1e-9);
    }
    assert_eq!(wrap_angle(-PI), PI);
    let step = PlanStep {
        theta: 3.403,
        ..PlanStep::default()
    };
    assert!((configuration(&step).theta - (3.403 - 2.0 * PI)).abs() < 1e-12);
}
