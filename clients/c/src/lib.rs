#![warn(missing_docs)]
//! The planner service's client for C and C++ (`libplanner_client.so` / `.a`, header
//! `clients/c/include/planner_client.h`, generated from this file by cbindgen).
//!
//! Every function is a thin layer over the Rust [`planner_server::client::PlannerClient`],
//! so a C caller gets exactly what `planner query` gets: the same wake-up protocol, the
//! same timeouts, long plans reassembled from their parts, the same checks of every
//! reply. The wire protocol and the status vocabulary are documented in `docs/api.md`.
//!
//! # Conventions of the C interface
//!
//! * Functions that can fail return an `int` status: [`PLANNER_OK`] (0) on success; a
//!   positive value is the server's refusal, the wire status code of `docs/api.md`
//!   (`PLANNER_UNKNOWN_CONFIG`, `PLANNER_NOT_REACHABLE`, ...); a negative value is the
//!   client's own failure (no server, timeout, a bad argument, a buffer too small).
//!   [`planner_status_name`] gives every code its stable name, the one the command
//!   line's JSON documents use; [`planner_last_error`] says what went wrong in words.
//! * Arrays are filled by the callee into the caller's buffer of `cap` elements, and the
//!   number of elements of the answer goes to `*len`. An answer longer than `cap` writes
//!   nothing, sets `*len` to the length needed and returns [`PLANNER_BUFFER_TOO_SMALL`];
//!   `cap = 0` with a NULL buffer is the way to ask for the length.
//! * Lengths are in the mesh's units (millimetres for the shipped files), angles in
//!   radians; every θ handed out is wrapped to (−π, π].
//! * A client belongs to the thread that connected it (iceoryx2's ports are not `Send`):
//!   calls from another thread are refused with [`PLANNER_BAD_INPUT`]. Open one client
//!   per thread for concurrency; each is an iceoryx2 node of its own.
//! * No Rust panic crosses into C: every entry point catches them and reports
//!   [`PLANNER_PANIC`] (a client that panicked should be freed, not used again).
//! * The library keeps iceoryx2's own log output to errors, unless `IOX2_LOG_LEVEL`
//!   says otherwise, and installs no signal handlers.

use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Duration;

use planner_server::client::{ClientError, PlanReply, PlannerClient as RustClient};
use schemas::ipc::{wrap_angle, Goal, PlanStep, Pose, PoseBox, Start, Status};

/// Success.
pub const PLANNER_OK: c_int = 0;
/// The server does not know the request kind (wire status 1).
pub const PLANNER_UNKNOWN_KIND: c_int = 1;
/// The request's protocol version is not the server's (wire status 2).
pub const PLANNER_BAD_VERSION: c_int = 2;
/// A request field is invalid: a pose not finite, a negative half-width, an angle
/// half-width above π (wire status 3).
pub const PLANNER_BAD_FIELD: c_int = 3;
/// A configuration id is out of range (wire status 4).
pub const PLANNER_UNKNOWN_CONFIG: c_int = 4;
/// A step limit of 0 (wire status 5; [`PlannerQuestion::max_steps`] 0 means no limit).
pub const PLANNER_STEP_LIMIT_ZERO: c_int = 5;
/// No plan: the goal rests on another base face (wire status 6).
pub const PLANNER_UNREACHABLE_OTHER_BASE_FACE: c_int = 6;
/// No plan: the goal is in another component of the graph (wire status 7).
pub const PLANNER_UNREACHABLE_OTHER_COMPONENT: c_int = 7;
/// No plan: no directed path leads from the start to the goal (wire status 8).
pub const PLANNER_NOT_REACHABLE: c_int = 8;
/// Every plan needs more steps than allowed (wire status 9).
pub const PLANNER_STEP_LIMIT_EXCEEDED: c_int = 9;
/// A reload failed; the server keeps its old graph (wire status 10).
pub const PLANNER_RELOAD_FAILED: c_int = 10;
/// No configuration rests on the pose's base face (wire status 11).
pub const PLANNER_NO_CONFIG_NEAR_POSE: c_int = 11;
/// The server could not build the reply; retry (wire status 12).
pub const PLANNER_INTERNAL: c_int = 12;
/// No configuration captures the observed pose box (wire status 13).
pub const PLANNER_NO_CAPTURE: c_int = 13;
/// No configuration's pose lies in the goal region (wire status 14).
pub const PLANNER_NO_CONFIG_IN_REGION: c_int = 14;
/// A bad argument: a NULL pointer, a service name iceoryx2 refuses, a tag out of range.
pub const PLANNER_BAD_INPUT: c_int = -1;
/// No server serves the service (none started, or it went away).
pub const PLANNER_NO_SERVER: c_int = -2;
/// No reply within the client's timeout.
pub const PLANNER_TIMEOUT: c_int = -3;
/// The connection failed: the server dropped the request, or iceoryx2 failed.
pub const PLANNER_CONNECTION_LOST: c_int = -4;
/// The reply broke the protocol.
pub const PLANNER_BAD_REPLY: c_int = -5;
/// The answer is longer than the caller's buffer: `*len` says how long it is.
pub const PLANNER_BUFFER_TOO_SMALL: c_int = -6;
/// A bug in this library was caught at its boundary; free the client.
pub const PLANNER_PANIC: c_int = -7;

/// [`PlannerQuestion::start_kind`]: the start is the configuration [`PlannerQuestion::start`].
pub const PLANNER_START_ID: u32 = 0;
/// [`PlannerQuestion::start_kind`]: the start is the observed pose box
/// [`PlannerQuestion::observed`]; the plan begins with the configuration that captures it.
pub const PLANNER_START_POSE: u32 = 1;
/// [`PlannerQuestion::goal_kind`]: the goal is the configuration [`PlannerQuestion::goal`].
pub const PLANNER_GOAL_ID: u32 = 0;
/// [`PlannerQuestion::goal_kind`]: the goal is the configuration nearest the pose of
/// [`PlannerQuestion::goal_region`] (its half-widths are ignored).
pub const PLANNER_GOAL_POSE: u32 = 1;
/// [`PlannerQuestion::goal_kind`]: the goal is any configuration whose pose lies within
/// [`PlannerQuestion::goal_region`].
pub const PLANNER_GOAL_REGION: u32 = 2;

/// A connection to a planner server (opaque).
pub struct PlannerClient {
    inner: RustClient,
    /// The thread that connected: the only one that may touch `inner`.
    owner: std::thread::ThreadId,
}

/// One configuration: what a plan step, a description or a capture hands out (the
/// command line's JSON shape of a configuration, plus the margin).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlannerConfiguration {
    /// Configuration id.
    pub id: u32,
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// The faces the three pins touch, increasing.
    pub faces: [u32; 3],
    /// `[q, r, k]` of each pin, in the order of `faces`: grid cell and extension (steps).
    pub pins: [[u32; 3]; 3],
    /// δ0, the jaw separation that holds the object (length units).
    pub jaw: f64,
    /// δ*, the critical jaw separation, not capped at the gripper's `jaw_max` (length units).
    pub jaw_critical: f64,
    /// δ' = min(δ*, jaw_max), the widest usable opening (length units).
    pub jaw_usable: f64,
    /// Gripper x of the base face's centroid (length units).
    pub x: f64,
    /// Gripper y of the base face's centroid (length units).
    pub y: f64,
    /// Angle of the base face's first edge from the gripper's x axis (radians, (−π, π]).
    pub theta: f64,
    /// The margin (length units) of the pose the object comes from for this
    /// configuration: the previous configuration's pose in a plan, the observed box for
    /// the first configuration of a plan from a pose and in a capture; +infinity where the
    /// object comes from nowhere (the start of a plan from an id, a description).
    pub margin: f64,
}

/// A pose with its uncertainty (or, as a goal region, its tolerance): every pose with
/// `|x' − x| <= dx`, `|y' − y| <= dy`, `|θ' − θ| <= dtheta` on the same base face.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlannerPoseBox {
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// Gripper x of the base face's centroid (length units).
    pub x: f64,
    /// Gripper y of the base face's centroid (length units).
    pub y: f64,
    /// Angle of the base face's first edge (radians).
    pub theta: f64,
    /// Half-width in x (length units, >= 0).
    pub dx: f64,
    /// Half-width in y (length units, >= 0).
    pub dy: f64,
    /// Half-width in θ (radians, 0 to π).
    pub dtheta: f64,
}

/// Every question a plan can ask (`planner query`'s options): the start, the goal, the
/// step limit, robustness. Zero-initialise it and set what you need.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlannerQuestion {
    /// [`PLANNER_START_ID`] or [`PLANNER_START_POSE`].
    pub start_kind: u32,
    /// The start configuration (start kind ID).
    pub start: u32,
    /// The observed pose and its uncertainty (start kind POSE).
    pub observed: PlannerPoseBox,
    /// [`PLANNER_GOAL_ID`], [`PLANNER_GOAL_POSE`] or [`PLANNER_GOAL_REGION`].
    pub goal_kind: u32,
    /// The goal configuration (goal kind ID).
    pub goal: u32,
    /// The goal pose (goal kind POSE: half-widths ignored) or region (goal kind REGION).
    pub goal_region: PlannerPoseBox,
    /// The most steps acceptable after the capture; 0: no limit.
    pub max_steps: u32,
    /// Non-zero: among the plans with the fewest steps, one whose least margin is the
    /// largest.
    pub robust: u32,
}

/// Facts about the server and the graph it serves.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlannerInfo {
    /// The graph file's hash (the command line prints it as 16 hex digits).
    pub graph_hash: u64,
    /// Number of configurations (ids are 0 to `configurations − 1`).
    pub configurations: u64,
    /// Number of edges.
    pub edges: u64,
    /// The wire protocol version the server speaks.
    pub protocol_version: u32,
    /// The server's version, `major << 16 | minor << 8 | patch`.
    pub server_version: u32,
}

thread_local! {
    static LAST_ERROR: RefCell<(c_int, CString)> = RefCell::new((PLANNER_OK, CString::default()));
}

/// Records `code` and `message` as this thread's last failure; returns `code`.
fn set_error(code: c_int, message: impl Into<String>) -> c_int {
    // An interior NUL would end the C string early; it cannot come from our messages, but
    // a service name from the caller could carry one through a message.
    let text = message.into().replace('\0', "\\0");
    let c = CString::new(text).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = (code, c));
    code
}

/// The code and message of a client error, as `planner query` classifies it.
fn code_of(err: &ClientError) -> c_int {
    match err {
        ClientError::Rejected(r) => r.status as c_int,
        ClientError::ServiceName(_) => PLANNER_BAD_INPUT,
        ClientError::NoServer { .. } => PLANNER_NO_SERVER,
        ClientError::Timeout { .. } => PLANNER_TIMEOUT,
        ClientError::Dropped { .. } | ClientError::Ipc { .. } | ClientError::Setup { .. } => {
            PLANNER_CONNECTION_LOST
        }
        ClientError::BadReply(_) => PLANNER_BAD_REPLY,
    }
}

fn fail(err: &ClientError) -> c_int {
    set_error(code_of(err), err.to_string())
}

fn bad_input(message: &str) -> c_int {
    set_error(PLANNER_BAD_INPUT, message)
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string());
    format!("internal error in libplanner_client (please report): {what}")
}

/// Runs `body`, turning a panic into [`PLANNER_PANIC`].
fn guarded(body: impl FnOnce() -> c_int) -> c_int {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(code) => code,
        Err(payload) => set_error(PLANNER_PANIC, panic_message(payload.as_ref())),
    }
}

/// The configuration as C sees it: θ wrapped to (−π, π].
fn configuration(s: &PlanStep) -> PlannerConfiguration {
    PlannerConfiguration {
        id: s.id,
        base_face: s.base_face,
        faces: s.faces,
        pins: s.pins,
        jaw: s.jaw,
        jaw_critical: s.jaw_critical,
        jaw_usable: s.jaw_usable,
        x: s.x,
        y: s.y,
        theta: wrap_angle(s.theta),
        margin: s.margin,
    }
}

fn pose_box(b: &PlannerPoseBox) -> PoseBox {
    PoseBox {
        pose: Pose {
            base_face: b.base_face,
            x: b.x,
            y: b.y,
            theta: b.theta,
        },
        dx: b.dx,
        dy: b.dy,
        dtheta: b.dtheta,
    }
}

/// The client behind `client`, or the bad-input code.
///
/// # Safety
/// `client` is NULL or a pointer from [`planner_client_connect`] not yet freed.
unsafe fn client_mut<'a>(client: *mut PlannerClient) -> Result<&'a mut RustClient, c_int> {
    // SAFETY: the caller passes NULL or a live pointer from `planner_client_connect`.
    match unsafe { client.as_mut() } {
        Some(c) if c.owner == std::thread::current().id() => Ok(&mut c.inner),
        Some(_) => Err(bad_input(
            "the client belongs to another thread (the one that connected it)",
        )),
        None => Err(bad_input("the client is NULL")),
    }
}

/// Copies `items` into the caller's buffer, or says how long it must be.
///
/// # Safety
/// `out` is NULL or valid for `cap` writes of `T`; `len` is NULL or valid for one write.
unsafe fn hand_out<T: Copy>(items: &[T], out: *mut T, cap: usize, len: *mut usize) -> c_int {
    if len.is_null() {
        return bad_input("`len` is NULL");
    }
    // SAFETY: `len` is not NULL and the caller vouches for it.
    unsafe { *len = items.len() };
    if items.len() > cap {
        return set_error(
            PLANNER_BUFFER_TOO_SMALL,
            format!(
                "the answer has {} elements, the buffer room for {cap}",
                items.len()
            ),
        );
    }
    if items.is_empty() {
        return PLANNER_OK;
    }
    if out.is_null() {
        return bad_input("the output buffer is NULL");
    }
    // SAFETY: `out` holds `cap >= items.len()` elements (the caller's promise) and cannot
    // overlap `items`, which this library owns.
    unsafe { std::ptr::copy_nonoverlapping(items.as_ptr(), out, items.len()) };
    PLANNER_OK
}

/// Connects to the planner server on `service` (NULL: the default, `planner/plan`),
/// waiting up to `timeout_ms` milliseconds for one to be there; the same timeout then
/// bounds every call. Returns NULL on failure; [`planner_last_error`] says why.
///
/// # Safety
/// `service` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn planner_client_connect(
    service: *const c_char,
    timeout_ms: u32,
) -> *mut PlannerClient {
    let body = || -> Result<*mut PlannerClient, c_int> {
        let name = if service.is_null() {
            planner_server::transport::DEFAULT_SERVICE.to_string()
        } else {
            // SAFETY: not NULL, and NUL-terminated by the caller's promise.
            let s = unsafe { CStr::from_ptr(service) };
            s.to_str()
                .map_err(|_| bad_input("the service name is not UTF-8"))?
                .to_string()
        };
        quiet_logs();
        let inner = RustClient::connect(&name, Duration::from_millis(u64::from(timeout_ms)))
            .map_err(|e| fail(&e))?;
        Ok(Box::into_raw(Box::new(PlannerClient {
            inner,
            owner: std::thread::current().id(),
        })))
    };
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(client)) => client,
        Ok(Err(_)) => std::ptr::null_mut(),
        Err(payload) => {
            set_error(PLANNER_PANIC, panic_message(payload.as_ref()));
            std::ptr::null_mut()
        }
    }
}

/// iceoryx2 warns on every start that it found no config file; a library for other
/// programs keeps its log to errors (`IOX2_LOG_LEVEL` overrides). The level belongs to the
/// copy of iceoryx2 inside this library, so no other user of iceoryx2 is affected.
fn quiet_logs() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(planner_server::transport::quiet_ipc_logs);
}

/// Closes the connection and frees the client. NULL is ignored. Call it on the thread
/// that connected: on any other the client cannot be torn down soundly and is leaked.
///
/// # Safety
/// `client` is NULL or a pointer from [`planner_client_connect`], not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn planner_client_free(client: *mut PlannerClient) {
    // SAFETY: NULL or a live pointer from `planner_client_connect`.
    match unsafe { client.as_ref() } {
        None => return,
        Some(c) if c.owner != std::thread::current().id() => {
            set_error(
                PLANNER_BAD_INPUT,
                "planner_client_free on another thread than the connecting one: leaked",
            );
            return;
        }
        Some(_) => {}
    }
    // A panic while dropping iceoryx2's ports must not unwind into C; the memory is then
    // leaked, which is all that can be done.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: from `Box::into_raw` in `planner_client_connect`, freed only here.
        drop(unsafe { Box::from_raw(client) });
    }));
}

/// The message of the last failed call on this thread ("" if none failed yet). The
/// string belongs to the library and stays valid until the next failing call on this
/// thread.
#[no_mangle]
pub extern "C" fn planner_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().1.as_ptr())
}

/// The status code of the last failed call on this thread ([`PLANNER_OK`] if none failed
/// yet): what a NULL from [`planner_client_connect`] stands for ([`PLANNER_NO_SERVER`],
/// [`PLANNER_BAD_INPUT`], ...).
#[no_mangle]
pub extern "C" fn planner_last_status() -> c_int {
    LAST_ERROR.with(|e| e.borrow().0)
}

/// The stable name of a status code (`ok`, `not_reachable`, `no_server`, ...): the
/// names of `docs/api.md` and of the command line's JSON `status` field;
/// `unknown_status` for a code that is none of them. The string is static.
#[no_mangle]
pub extern "C" fn planner_status_name(code: c_int) -> *const c_char {
    let name: &'static CStr = match code {
        PLANNER_BAD_INPUT => c"bad_input",
        PLANNER_NO_SERVER => c"no_server",
        PLANNER_TIMEOUT => c"timeout",
        PLANNER_CONNECTION_LOST => c"connection_lost",
        PLANNER_BAD_REPLY => c"bad_reply",
        PLANNER_BUFFER_TOO_SMALL => c"buffer_too_small",
        PLANNER_PANIC => c"panic",
        other => match u32::try_from(other).ok().and_then(Status::from_u32) {
            Some(s) => wire_name(s),
            None => c"unknown_status",
        },
    };
    name.as_ptr()
}

/// [`Status::name`] as a C string (a test checks that the two agree).
fn wire_name(s: Status) -> &'static CStr {
    match s {
        Status::Ok => c"ok",
        Status::UnknownKind => c"unknown_kind",
        Status::BadVersion => c"bad_version",
        Status::BadField => c"bad_field",
        Status::UnknownConfig => c"unknown_config",
        Status::StepLimitZero => c"step_limit_zero",
        Status::UnreachableOtherBaseFace => c"unreachable_other_base_face",
        Status::UnreachableOtherComponent => c"unreachable_other_component",
        Status::NotReachable => c"not_reachable",
        Status::StepLimitExceeded => c"step_limit_exceeded",
        Status::ReloadFailed => c"reload_failed",
        Status::NoConfigNearPose => c"no_config_near_pose",
        Status::Internal => c"internal",
        Status::NoCapture => c"no_capture",
        Status::NoConfigInRegion => c"no_config_in_region",
    }
}

/// The shortest plan from configuration `from` to configuration `to`: its configuration
/// ids, `from` first and `to` last (`*len` = steps + 1), into `path` (room for `cap`).
/// Returns [`PLANNER_OK`] or a status (see the module conventions).
///
/// # Safety
/// `client` from [`planner_client_connect`]; `path` NULL or valid for `cap` writes;
/// `len` valid for one write.
#[no_mangle]
pub unsafe extern "C" fn planner_plan(
    client: *mut PlannerClient,
    from: u32,
    to: u32,
    path: *mut u32,
    cap: usize,
    len: *mut usize,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        let c = match unsafe { client_mut(client) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        match c.plan(from, Goal::Config(to), None) {
            // SAFETY: the caller's promises about `path` and `len`.
            Ok(plan) => unsafe { hand_out(&plan.path(), path, cap, len) },
            Err(e) => fail(&e),
        }
    })
}

/// The plan `question` asks for, as configurations (each with its margin), the start (or
/// the capturing configuration) first: into `out` (room for `cap`), their number into
/// `*len`.
///
/// # Safety
/// `client` from [`planner_client_connect`]; `question` valid for one read; `out` NULL or
/// valid for `cap` writes; `len` valid for one write.
#[no_mangle]
pub unsafe extern "C" fn planner_plan_question(
    client: *mut PlannerClient,
    question: *const PlannerQuestion,
    out: *mut PlannerConfiguration,
    cap: usize,
    len: *mut usize,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        let c = match unsafe { client_mut(client) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        // SAFETY: NULL or valid for one read, by the caller's promise.
        let Some(q) = (unsafe { question.as_ref() }) else {
            return bad_input("the question is NULL");
        };
        let start = match q.start_kind {
            PLANNER_START_ID => Start::Config(q.start),
            PLANNER_START_POSE => Start::Observed(pose_box(&q.observed)),
            other => {
                return bad_input(&format!(
                    "start_kind {other} is not one of 0 (id), 1 (pose)"
                ))
            }
        };
        let goal = match q.goal_kind {
            PLANNER_GOAL_ID => Goal::Config(q.goal),
            PLANNER_GOAL_POSE => Goal::Pose(pose_box(&q.goal_region).pose),
            PLANNER_GOAL_REGION => Goal::Region(pose_box(&q.goal_region)),
            other => {
                return bad_input(&format!(
                    "goal_kind {other} is not one of 0 (id), 1 (pose), 2 (region)"
                ))
            }
        };
        let max_steps = (q.max_steps != 0).then_some(q.max_steps);
        match c.plan_from(start, goal, max_steps, q.robust != 0) {
            // SAFETY: the caller's promises about `out` and `len`.
            Ok(plan) => unsafe { hand_out(&configurations(&plan), out, cap, len) },
            Err(e) => fail(&e),
        }
    })
}

fn configurations(reply: &PlanReply) -> Vec<PlannerConfiguration> {
    reply.configs.iter().map(configuration).collect()
}

/// Every configuration that captures the observed pose box, widest margin first (each
/// with the box's margin), into `out` (room for `cap`); their number into `*len` (0 when
/// none captures it: that is not an error here).
///
/// # Safety
/// `client` from [`planner_client_connect`]; `observed` valid for one read; `out` NULL or
/// valid for `cap` writes; `len` valid for one write.
#[no_mangle]
pub unsafe extern "C" fn planner_capture(
    client: *mut PlannerClient,
    observed: *const PlannerPoseBox,
    out: *mut PlannerConfiguration,
    cap: usize,
    len: *mut usize,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        let c = match unsafe { client_mut(client) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        // SAFETY: NULL or valid for one read, by the caller's promise.
        let Some(b) = (unsafe { observed.as_ref() }) else {
            return bad_input("the observed pose box is NULL");
        };
        match c.captures(pose_box(b)) {
            // SAFETY: the caller's promises about `out` and `len`.
            Ok(list) => unsafe { hand_out(&configurations(&list), out, cap, len) },
            Err(e) => fail(&e),
        }
    })
}

/// The configuration with id `id`, into `*out`.
///
/// # Safety
/// `client` from [`planner_client_connect`]; `out` valid for one write.
#[no_mangle]
pub unsafe extern "C" fn planner_describe(
    client: *mut PlannerClient,
    id: u32,
    out: *mut PlannerConfiguration,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        let c = match unsafe { client_mut(client) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        if out.is_null() {
            return bad_input("`out` is NULL");
        }
        match c.describe(id) {
            Ok(step) => {
                // SAFETY: not NULL, valid for one write by the caller's promise.
                unsafe { *out = configuration(&step) };
                PLANNER_OK
            }
            Err(e) => fail(&e),
        }
    })
}

/// The configuration nearest to the pose (`base_face`, `x`, `y` in length units, `theta`
/// in radians), on the same base face, into `*out`.
///
/// # Safety
/// `client` from [`planner_client_connect`]; `out` valid for one write.
#[no_mangle]
pub unsafe extern "C" fn planner_locate(
    client: *mut PlannerClient,
    base_face: u32,
    x: f64,
    y: f64,
    theta: f64,
    out: *mut PlannerConfiguration,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        let c = match unsafe { client_mut(client) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        if out.is_null() {
            return bad_input("`out` is NULL");
        }
        let pose = Pose {
            base_face,
            x,
            y,
            theta,
        };
        match c.locate(pose) {
            Ok(step) => {
                // SAFETY: not NULL, valid for one write by the caller's promise.
                unsafe { *out = configuration(&step) };
                PLANNER_OK
            }
            Err(e) => fail(&e),
        }
    })
}

/// The server's facts (graph hash, sizes, versions), into `*out`.
///
/// # Safety
/// `client` from [`planner_client_connect`]; `out` valid for one write.
#[no_mangle]
pub unsafe extern "C" fn planner_info(client: *mut PlannerClient, out: *mut PlannerInfo) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        let c = match unsafe { client_mut(client) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        if out.is_null() {
            return bad_input("`out` is NULL");
        }
        match c.info() {
            Ok(i) => {
                let (major, minor, patch) = i.server_version;
                // SAFETY: not NULL, valid for one write by the caller's promise.
                unsafe {
                    *out = PlannerInfo {
                        graph_hash: i.graph_hash,
                        configurations: i.num_configs,
                        edges: i.num_edges,
                        protocol_version: i.protocol_version,
                        server_version: schemas::ipc::encode_version(major, minor, patch),
                    }
                };
                PLANNER_OK
            }
            Err(e) => fail(&e),
        }
    })
}

/// Changes the timeout of the client's later calls, in milliseconds.
///
/// # Safety
/// `client` from [`planner_client_connect`].
#[no_mangle]
pub unsafe extern "C" fn planner_client_set_timeout(
    client: *mut PlannerClient,
    timeout_ms: u32,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's promises, passed on.
        match unsafe { client_mut(client) } {
            Ok(c) => {
                c.set_timeout(Duration::from_millis(u64::from(timeout_ms)));
                PLANNER_OK
            }
            Err(code) => code,
        }
    })
}

#[cfg(test)]
mod tests;
