//! The memory layout of every wire type, as `docs/api.md` prints it: a client in another
//! language mirrors these offsets, so the document is checked against the types
//! (`schemas`' tests fail when they disagree, and say how to regenerate the table).

use core::mem::{align_of, offset_of, size_of};

use crate::controller::{Ack, Command, PinState, State};
use crate::executor::{ExecProgress, ExecReply, ExecRequest};
use crate::ipc::{PlanStep, ReplyHeader, WireRequest};

/// One field of a wire type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FieldLayout {
    /// The field's name.
    pub name: &'static str,
    /// Its offset in bytes.
    pub offset: usize,
    /// Its size in bytes.
    pub size: usize,
    /// Its Rust type, as written in the struct.
    pub ty: &'static str,
}

/// One wire type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypeLayout {
    /// The Rust name.
    pub name: &'static str,
    /// The iceoryx2 type name peers must agree on.
    pub type_name: &'static str,
    /// Size in bytes.
    pub size: usize,
    /// Alignment in bytes.
    pub align: usize,
    /// Every field, in order.
    pub fields: Vec<FieldLayout>,
}

macro_rules! layout {
    ($t:ty, $type_name:literal, [$($f:ident : $ft:ty),* $(,)?]) => {
        TypeLayout {
            name: stringify!($t),
            type_name: $type_name,
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(FieldLayout {
                name: stringify!($f),
                offset: offset_of!($t, $f),
                size: size_of::<$ft>(),
                ty: stringify!($ft),
            }),*],
        }
    };
}

/// Every type that crosses a process boundary, in the order `docs/api.md` gives them.
pub fn wire_types() -> Vec<TypeLayout> {
    vec![
        layout!(WireRequest, "planner-ipc/WireRequest/v2", [
            version: u32, kind: u32, request_id: u64, start: u32, start_kind: u32,
            goal: u32, goal_kind: u32, max_steps: u32, offset: u32, flags: u32,
            echo_len: u32, observed_base_face: u32, goal_base_face: u32,
            observed_x: f64, observed_y: f64, observed_theta: f64, observed_dx: f64,
            observed_dy: f64, observed_dtheta: f64, goal_x: f64, goal_y: f64,
            goal_theta: f64, goal_dx: f64, goal_dy: f64, goal_dtheta: f64,
        ]),
        layout!(ReplyHeader, "planner-ipc/ReplyHeader/v2", [
            version: u32, status: u32, request_id: u64, kind: u32, detail: u32,
            steps: u32, server_version: u32, graph_hash: u64, num_configs: u64,
            num_edges: u64, generation: u64, total: u32, offset: u32, text_len: u32,
            reserved: u32, text: [u8; 512],
        ]),
        layout!(PlanStep, "planner-ipc/PlanStep/v2", [
            id: u32, base_face: u32, faces: [u32; 3], pins: [[u32; 3]; 3], jaw: f64,
            jaw_usable: f64, x: f64, y: f64, theta: f64, jaw_critical: f64, margin: f64,
        ]),
        layout!(Command, "gripper-controller/Command/v2", [
            version: u32, kind: u32, session: u64, seq: u64, schedule_seq: u32, step: u32,
            phase: u32, pin_count: u32,
            pins: [[u32; 3]; 3], base_face: u32,
            jaw: f64, speed: f64, duration: f64, time_from_start: f64, x: f64, y: f64,
            theta: f64,
        ]),
        layout!(Ack, "gripper-controller/Ack/v2", [
            version: u32, status: u32, session: u64, seq: u64, schedule_seq: u32,
            fault: u32, flags: u32, base_face: u32, jaw: f64, x: f64, y: f64, theta: f64,
            compute_us: u64, motion_us: u64, text_len: u32, reserved: u32,
            text: [u8; 160],
        ]),
        layout!(PinState, "gripper-controller/PinState/v2", [
            q: u32, r: u32, extension: f64,
        ]),
        layout!(State, "gripper-controller/State/v2", [
            version: u32, flags: u32, session: u64, last_seq: u64, executing_seq: u64,
            heartbeat: u64, time_scale: f64, jaw: f64, x: f64, y: f64, theta: f64,
            base_face: u32, pin_count: u32, extended_total: u32, reserved: u32,
            pins: [PinState; 16],
        ]),
        layout!(ExecRequest, "gripper-executor/ExecRequest/v1", [
            version: u32, kind: u32, request_id: u64, start_kind: u32, start: u32,
            goal_kind: u32, goal: u32, flags: u32, observed_base_face: u32,
            goal_base_face: u32, reserved: u32, observed_x: f64, observed_y: f64,
            observed_theta: f64, observed_dx: f64, observed_dy: f64, observed_dtheta: f64,
            goal_x: f64, goal_y: f64, goal_theta: f64, goal_dx: f64, goal_dy: f64,
            goal_dtheta: f64,
        ]),
        layout!(ExecReply, "gripper-executor/ExecReply/v1", [
            version: u32, status: u32, request_id: u64, goal_id: u64, state: u32,
            outcome: u32, reason: u32, configuration: u32, step: u32, steps: u32,
            phase: u32, completed_steps: u32, flags: u32, base_face: u32,
            schedule_seq: u32, reserved: u32, x: f64, y: f64, theta: f64, jaw: f64,
            text_len: u32, reserved2: u32, text: [u8; 256],
        ]),
        layout!(ExecProgress, "gripper-executor/ExecProgress/v1", [
            version: u32, kind: u32, goal_id: u64, msg_seq: u64, sent_unix_ns: u64,
            since_request_us: u64, command_seq: u64, step: u32, steps: u32, phase: u32,
            schedule_seq: u32, from_config: u32, to_config: u32, completed_steps: u32,
            outcome: u32, reason: u32, flags: u32, base_face: u32, reserved: u32,
            x: f64, y: f64, theta: f64, jaw: f64, text_len: u32, reserved2: u32,
            text: [u8; 160],
        ]),
    ]
}

/// The Markdown `docs/api.md` holds between its layout markers.
pub fn markdown(types: &[TypeLayout]) -> String {
    let mut out = String::new();
    for t in types {
        out.push_str(&format!(
            "#### `{}` — type name `{}`, {} bytes, aligned to {}\n\n",
            t.name, t.type_name, t.size, t.align
        ));
        out.push_str("| offset | size | type | field |\n|---:|---:|---|---|\n");
        for f in &t.fields {
            out.push_str(&format!(
                "| {} | {} | `{}` | `{}` |\n",
                f.offset,
                f.size,
                f.ty.replace(" ;", ";"),
                f.name
            ));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fields listed cover each type exactly: consecutive, no gap, up to its size
    /// (the types have no padding), so a field added to a type and not here is caught.
    #[test]
    fn every_type_is_listed_field_by_field() {
        for t in wire_types() {
            let mut at = 0;
            for f in &t.fields {
                assert_eq!(
                    f.offset, at,
                    "{}.{} is not where the list says",
                    t.name, f.name
                );
                at += f.size;
            }
            assert_eq!(at, t.size, "{} has fields the list does not name", t.name);
        }
    }

    /// The type names here are the ones iceoryx2 compares.
    #[test]
    fn type_names_are_the_ones_peers_compare() {
        use iceoryx2::prelude::ZeroCopySend;
        // SAFETY: `type_name` only returns the name the derive was given; calling it has
        // no precondition.
        let names = unsafe {
            [
                <WireRequest as ZeroCopySend>::type_name(),
                <ReplyHeader as ZeroCopySend>::type_name(),
                <PlanStep as ZeroCopySend>::type_name(),
                <Command as ZeroCopySend>::type_name(),
                <Ack as ZeroCopySend>::type_name(),
                <PinState as ZeroCopySend>::type_name(),
                <State as ZeroCopySend>::type_name(),
                <ExecRequest as ZeroCopySend>::type_name(),
                <ExecReply as ZeroCopySend>::type_name(),
                <ExecProgress as ZeroCopySend>::type_name(),
            ]
        };
        let listed: Vec<&str> = wire_types().iter().map(|t| t.type_name).collect();
        assert_eq!(listed, names);
    }

    /// `docs/api.md` shows these layouts. After a change of a wire type, regenerate its
    /// table with `UPDATE_API_DOC=1 cargo test --profile ci --workspace --lib -p schemas`.
    #[test]
    fn the_api_document_shows_these_layouts() {
        const BEGIN: &str = "<!-- wire layouts: generated, see schemas/src/layout.rs -->\n";
        const END: &str = "<!-- end of wire layouts -->";
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/api.md");
        let doc = std::fs::read_to_string(path).expect("docs/api.md");
        let (Some(b), Some(e)) = (doc.find(BEGIN), doc.find(END)) else {
            panic!("docs/api.md has no layout markers ({BEGIN:?} ... {END:?})");
        };
        let table = markdown(&wire_types());
        let current = &doc[b + BEGIN.len()..e];
        if current != table {
            if std::env::var_os("UPDATE_API_DOC").is_some() {
                let updated = format!("{}{}{}", &doc[..b + BEGIN.len()], table, &doc[e..]);
                std::fs::write(path, updated).expect("write docs/api.md");
                return;
            }
            panic!(
                "docs/api.md's layout tables differ from the types; regenerate them with \
                 UPDATE_API_DOC=1 cargo test -p schemas --lib layout, then read the diff.\n\
                 Expected:\n{table}"
            );
        }
    }
}
