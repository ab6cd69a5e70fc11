//! The request codec: every request survives a round trip, and every malformed one is
//! refused with the field at fault.

use super::*;
use bytemuck::Zeroable;

fn pose() -> Pose {
    Pose {
        base_face: 2,
        x: 1.5,
        y: -3.25,
        theta: 0.75,
    }
}

fn pose_box() -> PoseBox {
    PoseBox {
        pose: pose(),
        dx: 0.5,
        dy: 0.25,
        dtheta: 0.03,
    }
}

fn all_requests() -> Vec<Request> {
    let mut v = Vec::new();
    for start in [Start::Config(3), Start::Observed(pose_box())] {
        for goal in [
            Goal::Config(9),
            Goal::Pose(pose()),
            Goal::Region(pose_box()),
        ] {
            for robust in [false, true] {
                v.push(Request::Plan {
                    start,
                    goal,
                    max_steps: if robust { 7 } else { u32::MAX },
                    offset: if robust { 256 } else { 0 },
                    robust,
                });
            }
        }
    }
    v.extend([
        Request::Describe { id: 17 },
        Request::Locate { pose: pose() },
        Request::Capture {
            observed: pose_box(),
            offset: 512,
        },
        Request::Capture {
            observed: PoseBox::exact(pose()),
            offset: 0,
        },
        Request::Info,
        Request::Reload,
    ]);
    v
}

/// Sets field `f` of `w` to something non-zero (bitwise).
fn poke(w: &mut WireRequest, f: Field) {
    match f {
        Field::Start => w.start = 1,
        Field::StartKind => w.start_kind = 1,
        Field::Goal => w.goal = 1,
        Field::GoalKind => w.goal_kind = 1,
        Field::MaxSteps => w.max_steps = 1,
        Field::Offset => w.offset = 1,
        Field::Flags => w.flags = 1,
        Field::EchoLen => w.echo_len = 1,
        Field::ObservedBaseFace => w.observed_base_face = 1,
        Field::ObservedX => w.observed_x = -0.0,
        Field::ObservedY => w.observed_y = 1.0,
        Field::ObservedTheta => w.observed_theta = f64::NAN,
        Field::ObservedDx => w.observed_dx = 1.0,
        Field::ObservedDy => w.observed_dy = 1.0,
        Field::ObservedDtheta => w.observed_dtheta = 1.0,
        Field::GoalBaseFace => w.goal_base_face = 1,
        Field::GoalX => w.goal_x = 1.0,
        Field::GoalY => w.goal_y = -0.0,
        Field::GoalTheta => w.goal_theta = 1.0,
        Field::GoalDx => w.goal_dx = 1.0,
        Field::GoalDy => w.goal_dy = 1.0,
        Field::GoalDtheta => w.goal_dtheta = 1.0,
    }
}

#[test]
fn layouts_have_no_padding() {
    // Pod derives already refuse padding; the sizes pin the wire format down.
    assert_eq!(core::mem::size_of::<WireRequest>(), 152);
    assert_eq!(core::mem::size_of::<PlanStep>(), 112);
    assert_eq!(core::mem::size_of::<ReplyHeader>(), 80 + REPLY_TEXT_LEN);
}

#[test]
fn encode_decode_round_trip() {
    for (i, r) in all_requests().into_iter().enumerate() {
        let w = WireRequest::encode(&r, i as u64 + 100);
        assert_eq!(w.request_id, i as u64 + 100);
        assert_eq!(w.decode(), Ok(r));
    }
}

#[test]
fn zeroed_request_is_refused() {
    let w = WireRequest::zeroed();
    assert_eq!(w.decode(), Err(DecodeError::BadVersion(0)));
    let w = WireRequest {
        version: PROTOCOL_VERSION,
        ..WireRequest::zeroed()
    };
    assert_eq!(w.decode(), Err(DecodeError::UnknownKind(0)));
}

#[test]
fn garbage_tags_are_refused() {
    for k in [0u32, 7, 100, 0x8000_0000, u32::MAX] {
        let mut w = WireRequest::encode(&Request::Info, 1);
        w.kind = k;
        assert_eq!(w.decode(), Err(DecodeError::UnknownKind(k)));
        assert_eq!(DecodeError::UnknownKind(k).status(), Status::UnknownKind);
    }
    let plan = all_requests()[0];
    for g in [3u32, 4, u32::MAX] {
        let mut w = WireRequest::encode(&plan, 1);
        w.goal_kind = g;
        assert_eq!(w.decode(), Err(DecodeError::BadField(Field::GoalKind)));
    }
    for s in [2u32, u32::MAX] {
        let mut w = WireRequest::encode(&plan, 1);
        w.start_kind = s;
        assert_eq!(w.decode(), Err(DecodeError::BadField(Field::StartKind)));
    }
    for f in [2u32, 4, u32::MAX] {
        let mut w = WireRequest::encode(&plan, 1);
        w.flags = f;
        assert_eq!(w.decode(), Err(DecodeError::BadField(Field::Flags)));
    }
}

#[test]
fn bad_version_is_refused_before_anything_else() {
    for v in [0u32, 1, PROTOCOL_VERSION + 1, u32::MAX] {
        let mut w = WireRequest::encode(&Request::Info, 1);
        w.version = v;
        w.kind = 999; // would be UnknownKind under the right version
        assert_eq!(w.decode(), Err(DecodeError::BadVersion(v)));
    }
}

#[test]
fn zero_step_limit_is_refused() {
    for r in all_requests() {
        if let Request::Plan { .. } = r {
            let mut w = WireRequest::encode(&r, 1);
            w.max_steps = 0;
            assert_eq!(w.decode(), Err(DecodeError::StepLimitZero));
        }
    }
    assert_eq!(DecodeError::StepLimitZero.status(), Status::StepLimitZero);
}

#[test]
fn numbers_out_of_their_range_are_refused_by_name() {
    type Set = fn(&mut WireRequest, f64);
    let cases: [(Field, Set, &[f64]); 12] = [
        (
            Field::ObservedX,
            |w, v| w.observed_x = v,
            &[f64::NAN, f64::INFINITY],
        ),
        (
            Field::ObservedY,
            |w, v| w.observed_y = v,
            &[f64::NEG_INFINITY],
        ),
        (
            Field::ObservedTheta,
            |w, v| w.observed_theta = v,
            &[f64::NAN],
        ),
        (
            Field::ObservedDx,
            |w, v| w.observed_dx = v,
            &[-1e-9, f64::NAN, f64::INFINITY],
        ),
        (Field::ObservedDy, |w, v| w.observed_dy = v, &[-1.0]),
        (
            Field::ObservedDtheta,
            |w, v| w.observed_dtheta = v,
            &[-0.1, 3.2, f64::NAN],
        ),
        (Field::GoalX, |w, v| w.goal_x = v, &[f64::NAN]),
        (Field::GoalY, |w, v| w.goal_y = v, &[f64::INFINITY]),
        (Field::GoalTheta, |w, v| w.goal_theta = v, &[f64::NAN]),
        (Field::GoalDx, |w, v| w.goal_dx = v, &[-2.0]),
        (Field::GoalDy, |w, v| w.goal_dy = v, &[f64::NAN]),
        (Field::GoalDtheta, |w, v| w.goal_dtheta = v, &[7.0]),
    ];
    let plan = Request::Plan {
        start: Start::Observed(pose_box()),
        goal: Goal::Region(pose_box()),
        max_steps: 3,
        offset: 0,
        robust: false,
    };
    for (field, set, values) in cases {
        for &v in values {
            let mut w = WireRequest::encode(&plan, 1);
            set(&mut w, v);
            assert_eq!(
                w.decode(),
                Err(DecodeError::BadField(field)),
                "{field:?} = {v}"
            );
        }
    }
    // A whole turn of uncertainty is the most a box can have.
    let mut w = WireRequest::encode(&plan, 1);
    w.observed_dtheta = std::f64::consts::PI;
    assert!(w.decode().is_ok());
}

#[test]
fn unused_fields_must_be_zero() {
    for r in all_requests() {
        let w = WireRequest::encode(&r, 1);
        let used = w.used();
        assert!(!used.contains(&Field::EchoLen));
        let mut checked = 0;
        for f in Field::ALL {
            if used.contains(&f) {
                continue;
            }
            let mut bad = w;
            poke(&mut bad, f);
            assert_eq!(bad.decode(), Err(DecodeError::BadField(f)), "{r:?}: {f:?}");
            checked += 1;
        }
        assert!(checked > 0, "{r:?} uses every field");
    }
}

#[test]
fn field_codes_round_trip() {
    for f in Field::ALL {
        assert_eq!(Field::from_u32(f as u32), Some(f));
    }
    assert_eq!(Field::from_u32(0), None);
    assert_eq!(Field::from_u32(23), None);
}

#[test]
fn random_garbage_never_panics_and_decodes_consistently() {
    // A tiny xorshift keeps schemas free of a rand dependency.
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut ok = 0;
    for i in 0..200_000 {
        let mut bytes = [0u8; core::mem::size_of::<WireRequest>()];
        for chunk in bytes.chunks_mut(8) {
            chunk.copy_from_slice(&next().to_le_bytes());
        }
        let mut w: WireRequest = bytemuck::cast(bytes);
        // Keep some requests near-valid so that the field checks are reached too.
        if i % 2 == 0 {
            w.version = PROTOCOL_VERSION;
        }
        if i % 4 == 0 {
            w.kind = 1 + (next() % 6) as u32;
            w.start_kind = (next() % 2) as u32;
            w.goal_kind = (next() % 3) as u32;
        }
        match w.decode() {
            Ok(r) => {
                ok += 1;
                // Whatever is accepted must re-encode to the very same bytes.
                assert_eq!(WireRequest::encode(&r, w.request_id), w);
            }
            Err(e) => {
                assert_ne!(e.status(), Status::Ok);
            }
        }
    }
    // Random bytes almost never satisfy the zero rules; the point is no panic.
    assert!(ok < 1000);
}

#[test]
fn status_codes_round_trip_and_unknown_codes_are_none() {
    for code in 0..=14 {
        let s = Status::from_u32(code).expect("known code");
        assert_eq!(s as u32, code);
    }
    for code in [15u32, 100, u32::MAX] {
        assert_eq!(Status::from_u32(code), None);
    }
    for code in 1..=22 {
        assert_eq!(Field::from_u32(code).map(|f| f as u32), Some(code));
    }
    assert_eq!(Field::from_u32(0), None);
}

#[test]
fn reply_text_is_whole_or_absent() {
    let mut h = ReplyHeader::default();
    h.set_text("/tmp/graph.bin", false);
    assert_eq!(h.text(), Some("/tmp/graph.bin"));
    let long = "é".repeat(REPLY_TEXT_LEN);
    h.set_text(&long, false);
    assert_eq!(h.text(), Some(""));
    h.set_text(&long, true);
    let t = h.text().expect("utf-8");
    assert!(t.len() <= REPLY_TEXT_LEN && t.len() >= REPLY_TEXT_LEN - 1);
    h.text_len = u32::MAX;
    assert_eq!(h.text(), None);
}

#[test]
fn version_packing() {
    assert_eq!(decode_version(encode_version(1, 2, 3)), (1, 2, 3));
}

#[test]
fn reply_steps_carry_theta_wrapped() {
    use core::f64::consts::PI;
    for raw in [3.403, -3.5, 7.0, -PI, PI, 0.25, 100.0] {
        let rec = crate::ConfigRecord {
            theta: raw,
            ..crate::ConfigRecord::zeroed()
        };
        let t = PlanStep::from_record(0, &rec, 1.0).theta;
        assert!(t > -PI && t <= PI, "{raw} -> {t}");
        // The same direction, checked through sine and cosine.
        assert!((t.sin() - raw.sin()).abs() < 1e-9 && (t.cos() - raw.cos()).abs() < 1e-9);
    }
}
