//! Every configuration that captures a pose box, with the box's margin, in microseconds.
//!
//! ## Why the index is exact
//!
//! A configuration that captures a box captures the box's centre `(x, y, θ)`, since the
//! box's margin is at most the centre's. For one *prototype* — a configuration up to its
//! grid shift: base face, faces, pin cells relative to pin 0, extensions, θ_b and δ'
//! (records of one `layer` and one extension triple) — and the centre's θ, pin i's margin
//! is `c_i − u_i · (T − S)`, with `T = (x, y)`, `S` the gripper position of pin 0's cell,
//! `u_i` the horizontal part of `Rz(θ − θ_b) w_i` and `c_i` collecting what does not
//! depend on the shift. So the centre is captured by the shift `S` exactly when
//! `T − S` lies in the triangle `Δ = {t : u_i · t <= c_i, i = 1, 2, 3}` — the paper's
//! T(δ', θ) — and only the shifts with `S ∈ T − bbox(Δ)` can capture the box. `Δ` is
//! bounded because the `u_i` positively span the plane: with `λ_i = u_j × u_k` (cyclic,
//! unchanged by rotation) `Σ λ_i u_i = 0` and every `λ_i > 0`, so its corners are the
//! three pairwise intersections of its lines. It is non-empty only where
//! `G(θ) = Σ λ_i c_i >= 0` (`Σ λ_i (c_i − u_i · t) = G` for every t): the range of
//! orientations at δ', an arc found in closed form when the index is built.
//!
//! A query therefore looks up the prototypes whose arc holds the centre's θ (arcs are
//! filed in 256 buckets of orientation per base face), drops those with `G(θ) < 0`,
//! intersects each remaining one's window `T − bbox(Δ)` with its grid of shifts, and
//! evaluates the exact box margin ([`super::margin`]) on those few configurations.
//! Both filters are widened rather than trusted: a prototype is dropped only when
//! `G(θ)/Σλ < −τ` (then every shift's exact centre margin is below −τ, since the
//! λ-weighted mean of the three pin margins is `G/Σλ`), a shift only when `T − S` is
//! farther than τ outside `bbox(Δ)` (then outside Δ, so some pin's exact margin is
//! negative), and the arcs are widened by 10⁻⁶ rad besides. τ is some 10⁶ times the
//! rounding of an evaluated margin (about 10⁻¹⁵ × size), so a configuration whose
//! evaluated box margin is `>= 0` could be dropped only by a triangle with a nearly
//! horizontal face and a nearly degenerate corner at once, and its margin is then within
//! τ of 0, which `model.md` lets go either way. The result is the set of configurations
//! whose box margin, evaluated by [`CaptureIndex::box_margin`] (the same numbers, bit
//! for bit), is `>= 0`.
//!
//! Shifts of one prototype are contiguous ids in the enumeration order, row by row, so
//! a shift's id is arithmetic; the build checks this for every prototype and keeps the
//! members of any prototype that breaks it (a file from another writer) in a sorted list
//! instead. Prototypes are recognised by every number the margin reads (bit for bit), so
//! a file whose records of one layer differ elsewhere still gets exact answers.
//!
//! The build is one pass over the records, and a query looks at the prototypes of one
//! orientation bucket only, so its cost hardly depends on the box's size (figures:
//! `docs/performance.md`, "Capture and robust plans").

use super::margin::{plane_point, rotate_back, ConfigGeometry, PoseBox, RecordError, Sweep};
use crate::graph_file::Graph;
use crate::gripper::GripperError;
use crate::mesh::MeshError;
use crate::pose::{wrap_angle, Pose};
use crate::prefetch::{prefetch, prefetch_all};
use crate::Gripper;
use schemas::ConfigRecord;
use std::collections::hash_map::{Entry, HashMap};
use std::f64::consts::{PI, TAU};

/// Orientation buckets per base face.
const BUCKETS: usize = 256;

/// Arcs are widened by this many radians: `acos` near ±1 magnifies the rounding of its
/// argument to about 1e-8 rad.
const ARC_SLACK: f64 = 1e-6;

/// A configuration that captures a box, and the box's margin for it (`>= 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capture {
    /// The configuration.
    pub id: u32,
    /// The box's margin for it: how far, at the worst pose of the box, the nearest pin
    /// stays clear of its face with the jaw at δ'.
    pub margin: f64,
}

/// Why a capture index could not be built, or a margin not computed.
#[derive(thiserror::Error, Debug)]
pub enum CaptureError {
    /// The graph's object does not load as a polyhedron.
    #[error("the graph's object")]
    Object(#[from] MeshError),
    /// The graph's gripper is not a valid gripper.
    #[error("the graph's gripper")]
    Gripper(#[from] GripperError),
    /// A configuration record cannot be read as a configuration of the object.
    #[error("configuration {id}")]
    Record {
        /// Its id.
        id: u32,
        /// What is wrong with it.
        #[source]
        source: RecordError,
    },
    /// The gripper has more pins than 32-bit cell numbers hold, or a side longer than
    /// 32-bit signed cell differences do.
    #[error(
        "the graph's gripper has a {}x{} grid: the capture index numbers at most 4294967295 \
         pins and 2147483647 a side",
        grid[0],
        grid[1]
    )]
    GridTooLarge {
        /// Its grid.
        grid: [u32; 2],
    },
    /// A configuration id is not in the graph.
    #[error("unknown configuration {id}: the graph has {len} (ids 0..{len})")]
    UnknownConfig {
        /// The id asked for.
        id: u32,
        /// Number of configurations.
        len: usize,
    },
    /// The two configurations of a step rest on different base faces: no step joins them.
    #[error("configurations {from} and {to} rest on different base faces")]
    OtherBaseFace {
        /// The step's start.
        from: u32,
        /// The step's end.
        to: u32,
    },
}

/// Every number the margin of a record reads, bit for bit, but its cells: records with
/// equal keys are shifts of one prototype.
#[derive(Clone, Copy, PartialEq, Eq)]
struct ProtoKey {
    rel: [[i64; 2]; 3],
    theta: u64,
    usable: u64,
    rotation: [u64; 9],
    layer: u32,
    base_face: u32,
    faces: [u32; 3],
    k: [u32; 3],
}

impl std::hash::Hash for ProtoKey {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        // The integer fields tell prototypes apart in any file from this project's writer
        // (layer and extensions alone do); equality still compares every field.
        let w = |a: u32, b: u32| u64::from(a) << 32 | u64::from(b);
        state.write_u64(w(self.layer, self.base_face));
        state.write_u64(w(self.k[0], self.k[1]));
        state.write_u64(w(self.k[2], self.faces[0]));
        state.write_u64(w(self.faces[1], self.faces[2]));
        for r in &self.rel {
            state.write_u64(w(r[0] as u32, r[1] as u32));
        }
    }
}

impl ProtoKey {
    fn of(rec: &ConfigRecord, jaw_max: f64) -> ProtoKey {
        let cell = |i: usize| [i64::from(rec.pins[i][0]), i64::from(rec.pins[i][1])];
        let c0 = cell(0);
        ProtoKey {
            layer: rec.layer,
            base_face: rec.base_face,
            faces: rec.faces,
            rel: std::array::from_fn(|i| {
                let c = cell(i);
                [c[0] - c0[0], c[1] - c0[1]]
            }),
            k: rec.pins.map(|p| p[2]),
            theta: rec.theta.to_bits(),
            usable: rec.jaw_usable(jaw_max).to_bits(),
            rotation: std::array::from_fn(|i| rec.rotation[i / 3][i % 3].to_bits()),
        }
    }
}

/// Whether two records are shifts of one prototype: every field their [`ProtoKey`]s are
/// made of equal (δ* itself rather than δ', which is only stricter).
fn same_prototype(a: &ConfigRecord, b: &ConfigRecord) -> bool {
    let rel = |r: &ConfigRecord, i: usize| {
        (
            r.pins[i][0].wrapping_sub(r.pins[0][0]),
            r.pins[i][1].wrapping_sub(r.pins[0][1]),
        )
    };
    let bits = |r: &ConfigRecord| {
        let m = &r.rotation;
        [
            r.theta,
            r.jaw_critical,
            m[0][0],
            m[0][1],
            m[0][2],
            m[1][0],
            m[1][1],
            m[1][2],
            m[2][0],
            m[2][1],
            m[2][2],
        ]
        .map(f64::to_bits)
    };
    a.layer == b.layer
        && a.base_face == b.base_face
        && a.faces == b.faces
        && (0..3).all(|i| a.pins[i][2] == b.pins[i][2])
        && (1..3).all(|i| rel(a, i) == rel(b, i))
        && bits(a) == bits(b)
}

/// Where a prototype's members are.
#[derive(Clone, Copy, Debug)]
enum Members {
    /// Ids `first..`, row by row over the prototype's cell range (q outer, r inner).
    Grid { first: u32 },
    /// `listed[start..end]`, sorted by cell then id.
    Listed { start: u32, end: u32 },
}

/// Cells of pin 0, inclusive bounds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Cells {
    q: [u32; 2],
    r: [u32; 2],
}

#[derive(Clone, Debug)]
struct Proto {
    /// The geometry of its first member.
    geometry: ConfigGeometry,
    /// Pin cells relative to pin 0.
    rel: [[i64; 2]; 3],
    /// Where its shifts can capture; `None` when the pins' normals do not positively
    /// span the plane (no immobilizing configuration does that): then every member is
    /// evaluated.
    shape: Option<Shape>,
    cells: Cells,
    members: Members,
}

/// What the margin of a step reads of the prototype at either end: a server computes one
/// for every step of every plan, and these records keep it to two cache lines a
/// configuration.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct StepProto {
    /// Per pin, `(w_x, w_y, w_z · z_tip + e − ρ)` ([`plane_point`]).
    planes: [[f64; 3]; 3],
    /// cos and sin of θ_b.
    cos_sin: (f64, f64),
    /// Pin cells relative to pin 0 (32-bit: the index refuses larger grids).
    rel: [[i32; 2]; 3],
    base_face: u32,
}

impl StepProto {
    fn of(p: &Proto) -> StepProto {
        let g = &p.geometry;
        StepProto {
            planes: g.pins().map(|p| p.plane()),
            cos_sin: g.cos_sin(),
            // The grid fits in i32 (checked before any prototype is made), so do the
            // differences of its cells.
            rel: p.rel.map(|c| c.map(|v| v as i32)),
            base_face: g.base_face(),
        }
    }
}

/// The triangle Δ of a prototype as a function of φ = θ − θ_b, for pin 0 at cell (0, 0).
///
/// Line i is `u_i · t <= c_i` with `u_i = Rz(φ) h_i` (h_i the horizontal part of w_i),
/// that is `h_i · t' <= c_i` for `t' = Rz(−φ) t`, and `c_i = K_i + α_i cos φ + β_i sin φ`
/// is affine in (cos φ, sin φ). So each corner of Δ in the turned frame is
/// `V0 + cos φ V1 + sin φ V2` with fixed vectors, and a query turns three points back
/// instead of solving three 2x2 systems.
#[derive(Clone, Debug)]
struct Shape {
    /// `G/Λ = a0 + ac cos φ + as sin φ`.
    range: [f64; 3],
    /// Per corner `[V0x, V0y, V1x, V1y, V2x, V2y]`.
    corners: [[f64; 6]; 3],
}

/// One configuration: its prototype, pin 0's cell and its own pose (for step margins).
#[derive(Clone, Copy, Debug)]
struct Member {
    x: f64,
    y: f64,
    theta: f64,
    proto: u32,
    /// `q * grid[1] + r` of pin 0.
    cell: u32,
}

impl Member {
    fn pose(&self, base_face: u32) -> Pose {
        Pose {
            base_face,
            x: self.x,
            y: self.y,
            theta: self.theta,
        }
    }
}

/// What the build learns of a prototype's members on the way.
#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    first: u32,
    last: u32,
    count: u32,
    consecutive: bool,
    cells: Cells,
}

impl Tally {
    fn add(&mut self, id: u32, cell: [u32; 2]) {
        if self.count == 0 {
            self.first = id;
            self.consecutive = true;
            self.cells = Cells {
                q: [cell[0]; 2],
                r: [cell[1]; 2],
            };
        } else {
            self.consecutive &= id == self.last + 1;
            let c = &mut self.cells;
            c.q = [c.q[0].min(cell[0]), c.q[1].max(cell[0])];
            c.r = [c.r[0].min(cell[1]), c.r[1].max(cell[1])];
        }
        self.last = id;
        self.count += 1;
    }

    /// Consecutive ids, as many as cells in the range (then the order decides).
    fn could_be_grid(&self) -> bool {
        let nq = u64::from(self.cells.q[1] - self.cells.q[0]) + 1;
        let nr = u64::from(self.cells.r[1] - self.cells.r[0]) + 1;
        self.consecutive && nq * nr == u64::from(self.count)
    }
}

/// Hashes a prototype key's words by multiply and rotate (as rustc's FxHash does), from
/// a seed drawn per index: a few instructions a word, where SipHash or xxh3 over the
/// whole key took as long as the rest of a prototype's set-up.
#[derive(Clone, Copy)]
struct KeyHasher {
    seed: u64,
}

impl KeyHasher {
    fn random() -> KeyHasher {
        use std::hash::BuildHasher;
        KeyHasher {
            seed: std::collections::hash_map::RandomState::new().hash_one(0x5eed_u64),
        }
    }
}

struct KeyState(u64);

impl std::hash::Hasher for KeyState {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn finish(&self) -> u64 {
        // The table reads the top bits too: fold the low ones, which the multiplications
        // leave least mixed, into them.
        let x = self.0;
        (x ^ (x >> 32)).wrapping_mul(0x9e37_79b9_7f4a_7c15)
    }
}

impl std::hash::BuildHasher for KeyHasher {
    type Hasher = KeyState;

    fn build_hasher(&self) -> KeyState {
        KeyState(self.seed)
    }
}

type KeyMap = HashMap<ProtoKey, u32, KeyHasher>;

/// All configurations of a graph that capture a pose box, with the box's margin.
///
/// Built once from a [`Graph`] ([`CaptureIndex::new`]); owns what it needs (about 60
/// bytes a configuration), so it outlives the borrow. Queries take `&self`.
#[derive(Clone, Debug)]
pub struct CaptureIndex {
    graph_hash: u64,
    size: f64,
    tolerance: f64,
    gripper: Gripper,
    faces: u32,
    protos: Vec<Proto>,
    /// What a step's margin reads of each prototype, in the order of `protos`.
    step_protos: Vec<StepProto>,
    members: Vec<Member>,
    listed: Vec<([u32; 2], u32)>,
    /// Per base face and bucket, `bucket_protos[bucket_offsets[i]..bucket_offsets[i + 1]]`.
    bucket_offsets: Vec<u32>,
    bucket_protos: Vec<u32>,
}

impl CaptureIndex {
    /// The index of `graph`: its object and gripper from the metadata, one prototype per
    /// group of shifted records.
    pub fn new(graph: &Graph) -> Result<CaptureIndex, CaptureError> {
        let meta = graph.meta();
        let poly = meta.object.polyhedron()?;
        let gripper = meta.gripper.clone();
        gripper.validate("graph metadata")?;
        let tolerance = poly.tolerance();
        let configs = graph.configs();
        let [gq, gr] = gripper.grid;
        // Cells relative to pin 0 are then 32-bit too ([`StepProto`]).
        if gq.checked_mul(gr).is_none() || gq.max(gr) > i32::MAX as u32 {
            return Err(CaptureError::GridTooLarge { grid: [gq, gr] });
        }
        let record = |id: u32, source| CaptureError::Record { id, source };

        // Computed once per face, not once per prototype.
        let centroids: Vec<_> = (0..poly.faces().len())
            .map(|f| poly.face_centroid(f))
            .collect();
        let mut protos: Vec<Proto> = Vec::new();
        let mut tallies: Vec<Tally> = Vec::new();
        let mut by_key = KeyMap::with_hasher(KeyHasher::random());
        let mut members = Vec::with_capacity(configs.len());
        let mut last: Option<(&ConfigRecord, u32)> = None;
        for (id, rec) in configs.iter().enumerate() {
            let id = id as u32;
            if !(rec.x.is_finite() && rec.y.is_finite()) {
                return Err(record(id, RecordError::NotFinite { field: "x, y" }));
            }
            if let Some(&[q, r, _]) = rec.pins.iter().find(|p| p[0] >= gq || p[1] >= gr) {
                return Err(record(
                    id,
                    RecordError::NoSuchCell {
                        q,
                        r,
                        grid: [gq, gr],
                    },
                ));
            }
            let proto = match last {
                // Consecutive records of one prototype: the usual case, no key at all.
                Some((prev, p)) if same_prototype(prev, rec) => p,
                _ => {
                    let key = ProtoKey::of(rec, gripper.jaw_max);
                    match by_key.entry(key) {
                        Entry::Occupied(e) => *e.get(),
                        Entry::Vacant(e) => {
                            let centroid = |f: usize| centroids.get(f).copied();
                            let geometry =
                                ConfigGeometry::from_record_with(rec, &poly, centroid, &gripper)
                                    .map_err(|source| record(id, source))?;
                            let p = protos.len() as u32;
                            protos.push(Proto::new(geometry, key.rel, &gripper));
                            tallies.push(Tally::default());
                            *e.insert(p)
                        }
                    }
                }
            };
            last = Some((rec, proto));
            let cell = [rec.pins[0][0], rec.pins[0][1]];
            tallies[proto as usize].add(id, cell);
            members.push(Member {
                x: rec.x,
                y: rec.y,
                theta: rec.theta,
                proto,
                // Below gq * gr, which fits (checked above).
                cell: cell[0] * gr + cell[1],
            });
        }

        // Which prototypes are contiguous ids filling their cells row by row.
        // Ids are consecutive already, so the members come in id order: each must be the
        // next cell of a row-by-row walk over the range.
        let mut grid: Vec<bool> = tallies.iter().map(Tally::could_be_grid).collect();
        let mut walk: Vec<[u32; 2]> = tallies
            .iter()
            .map(|t| [t.cells.q[0], t.cells.r[0]])
            .collect();
        for m in &members {
            let p = m.proto as usize;
            if grid[p] {
                let (cells, at) = (tallies[p].cells, &mut walk[p]);
                grid[p] = m.cell == at[0] * gr + at[1];
                *at = if at[1] == cells.r[1] {
                    [at[0] + 1, cells.r[0]]
                } else {
                    [at[0], at[1] + 1]
                };
            }
        }
        // The others' members in lists, by cell then id.
        let mut start = vec![0u32; protos.len() + 1];
        for (p, t) in tallies.iter().enumerate() {
            start[p + 1] = start[p] + if grid[p] { 0 } else { t.count };
        }
        let mut listed = vec![([0u32; 2], 0u32); start[protos.len()] as usize];
        let mut fill = start.clone();
        for (id, m) in members.iter().enumerate() {
            let p = m.proto as usize;
            if !grid[p] {
                listed[fill[p] as usize] = ([m.cell / gr, m.cell % gr], id as u32);
                fill[p] += 1;
            }
        }
        for (p, proto) in protos.iter_mut().enumerate() {
            proto.cells = tallies[p].cells;
            proto.members = if grid[p] {
                Members::Grid {
                    first: tallies[p].first,
                }
            } else {
                let (a, b) = (start[p], start[p + 1]);
                listed[a as usize..b as usize].sort_unstable();
                Members::Listed { start: a, end: b }
            };
        }

        let faces = poly.faces().len() as u32;
        let (bucket_offsets, bucket_protos) = buckets(&protos, faces as usize, tolerance);
        let step_protos = protos.iter().map(StepProto::of).collect();
        Ok(CaptureIndex {
            graph_hash: graph.graph_hash(),
            size: poly.size(),
            tolerance,
            gripper,
            faces,
            protos,
            step_protos,
            members,
            listed,
            bucket_offsets,
            bucket_protos,
        })
    }

    /// The hash of the graph the index was built from ([`Graph::graph_hash`]): ids mean
    /// the same configurations only in a graph with this hash.
    pub fn graph_hash(&self) -> u64 {
        self.graph_hash
    }

    /// Number of configurations.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True when the graph has no configurations.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The object's size (bounding-box diagonal).
    pub fn size(&self) -> f64 {
        self.size
    }

    /// τ = 1e-9 × size: margins within τ of 0 may go either way (`model.md`).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Number of prototypes (groups of shifted configurations).
    pub fn num_prototypes(&self) -> usize {
        self.protos.len()
    }

    /// Number of prototypes whose shifts are not contiguous ids in row order, so that
    /// their members are looked up in a list (0 for a file from this project's writer).
    pub fn num_listed_prototypes(&self) -> usize {
        self.protos
            .iter()
            .filter(|p| matches!(p.members, Members::Listed { .. }))
            .count()
    }

    /// The margin geometry of configuration `id` (the same numbers
    /// [`ConfigGeometry::from_record`] gives).
    pub fn geometry(&self, id: u32) -> Option<ConfigGeometry> {
        let m = self.members.get(id as usize)?;
        let gr = self.gripper.grid[1];
        Some(self.geometry_at(&self.protos[m.proto as usize], [m.cell / gr, m.cell % gr]))
    }

    /// The margin of `pose` for configuration `id`; `None` for an unknown id, a pose on
    /// another base face or one that is not finite.
    pub fn margin(&self, pose: &Pose, id: u32) -> Option<f64> {
        self.geometry(id)?.margin(pose)
    }

    /// The margin of box `b` for configuration `id`; `None` for an unknown id or a box on
    /// another base face.
    pub fn box_margin(&self, b: &PoseBox, id: u32) -> Option<f64> {
        self.geometry(id)?.box_margin(b)
    }

    /// The margin of the step `from -> to`: that of `from`'s pose for `to`. It is `>= 0`
    /// exactly when the step is an edge (up to τ).
    pub fn margin_of_step(&self, from: u32, to: u32) -> Result<f64, CaptureError> {
        let len = self.members.len();
        let unknown = |id| CaptureError::UnknownConfig { id, len };
        let a = self.members.get(from as usize).ok_or(unknown(from))?;
        let pose = a.pose(self.protos[a.proto as usize].geometry.base_face());
        self.margin(&pose, to).ok_or_else(|| {
            if to as usize >= len {
                unknown(to)
            } else {
                CaptureError::OtherBaseFace { from, to }
            }
        })
    }

    /// Asks the processor for what [`CaptureIndex::step_margins`] of `path` will read
    /// first (each configuration's record of this index), and returns at once.
    pub fn prefetch(&self, path: &[u32]) {
        for &id in path {
            prefetch(&self.members, id as usize);
        }
    }

    /// The margin of every step of `path` ([`CaptureIndex::margin_of_step`] of each pair
    /// in turn), appended to `out`; `-∞` for a step that has none (an unknown id, another
    /// base face).
    ///
    /// The same numbers as asking step by step, faster on a long plan: the configurations
    /// of a plan lie far apart in memory, and asking for the prototypes' compact records
    /// (two cache lines each, where a prototype's full record spans eight), in a loop of
    /// independent loads before the first margin is computed, lets the processor overlap
    /// the cache misses that a step-by-step loop takes one after another (a planner asks
    /// for the members' records the same way with [`CaptureIndex::prefetch`] while it
    /// checks the plan). No allocation: a server calls it on every plan.
    pub fn step_margins(&self, path: &[u32], out: &mut Vec<f64>) {
        let member = |id: u32| {
            let m = self.members.get(id as usize)?;
            Some((*m, self.step_protos.get(m.proto as usize)?))
        };
        for &id in path {
            if let Some((_, p)) = member(id) {
                prefetch_all(p);
            }
        }
        let mut from = path.first().and_then(|&id| member(id));
        for &id in path.iter().skip(1) {
            let to = member(id);
            let margin = match (from, to) {
                (Some((a, pa)), Some((b, pb))) => self.step_margin(&a, pa, &b, pb),
                _ => None,
            };
            out.push(margin.unwrap_or(f64::NEG_INFINITY));
            from = to;
        }
    }

    /// The margin of the step from member `a` (of prototype `pa`) to member `b` (of
    /// `pb`): the numbers of [`ConfigGeometry::margin`] of `b`'s geometry at `a`'s pose,
    /// bit for bit, read from the two compact records alone.
    fn step_margin(&self, a: &Member, pa: &StepProto, b: &Member, pb: &StepProto) -> Option<f64> {
        if pa.base_face != pb.base_face
            || !(a.x.is_finite() && a.y.is_finite() && a.theta.is_finite())
        {
            return None;
        }
        // A member's θ is its prototype's bit for bit (it is part of the key), so the
        // prototype's cos and sin are the pose's.
        let (cb, sb) = pb.cos_sin;
        let turned = rotate_back(pa.cos_sin, cb, sb);
        let gr = self.gripper.grid[1];
        let cell = [i64::from(b.cell / gr), i64::from(b.cell % gr)];
        let pin = |i: usize| {
            let [dq, dr] = pb.rel[i];
            let tip = self
                .gripper
                .pin_xy(cell[0] + i64::from(dq), cell[1] + i64::from(dr));
            plane_point(pb.planes[i], tip, turned, a.x, a.y, 0.0, 0.0)
        };
        Some(pin(0).min(pin(1)).min(pin(2)))
    }

    /// Every configuration that captures `b` (box margin `>= 0`), widest margin first,
    /// ties by increasing id.
    pub fn captures(&self, b: &PoseBox) -> Vec<Capture> {
        let mut out = Vec::new();
        self.captures_into(b, &mut out);
        out
    }

    /// [`CaptureIndex::captures`] into `out` (cleared first), so that a server reuses
    /// one buffer.
    pub fn captures_into(&self, b: &PoseBox, out: &mut Vec<Capture>) {
        out.clear();
        let centre = b.pose();
        if centre.base_face >= self.faces {
            return;
        }
        let (s, c) = centre.theta.sin_cos();
        let sweep = Sweep::of(b);
        let slot = centre.base_face as usize * BUCKETS + bucket_of(centre.theta);
        let list = &self.bucket_protos
            [self.bucket_offsets[slot] as usize..self.bucket_offsets[slot + 1] as usize];
        for &p in list {
            let proto = &self.protos[p as usize];
            let (cb, sb) = proto.geometry.cos_sin();
            let Some(window) = self.window(proto, rotate_back((c, s), cb, sb), centre) else {
                continue;
            };
            let seen = sweep.relative(cb, sb);
            self.each_member(proto, window, |id, cell| {
                let m = self.geometry_at(proto, cell).box_margin_in(&seen, b);
                if m >= 0.0 {
                    out.push(Capture { id, margin: m });
                }
            });
        }
        out.sort_unstable_by(|a, b| b.margin.total_cmp(&a.margin).then(a.id.cmp(&b.id)));
    }

    /// The configurations whose own pose lies in `b` (a goal region), increasing.
    pub fn configs_in(&self, b: &PoseBox) -> Vec<u32> {
        (0..self.members.len() as u32)
            .filter(|&id| {
                let m = &self.members[id as usize];
                b.contains(&m.pose(self.protos[m.proto as usize].geometry.base_face()))
            })
            .collect()
    }

    /// The geometry of `proto` shifted so that pin 0 is at `cell`.
    fn geometry_at(&self, proto: &Proto, cell: [u32; 2]) -> ConfigGeometry {
        let xy = proto.rel.map(|[dq, dr]| {
            self.gripper
                .pin_xy(i64::from(cell[0]) + dq, i64::from(cell[1]) + dr)
        });
        proto.geometry.with_tips_xy(xy)
    }

    /// The cells of pin 0 whose configuration can capture the centre at `t`, seen at
    /// `(cos, sin)` of θ − θ_b; `None` when none can.
    fn window(&self, proto: &Proto, (c, s): (f64, f64), t: Pose) -> Option<Cells> {
        let tau = self.tolerance;
        let Some(shape) = &proto.shape else {
            return Some(proto.cells);
        };
        let [a0, ac, as_] = shape.range;
        if a0 + ac * c + as_ * s < -tau {
            return None;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in &shape.corners {
            // The corner in the frame turned by −φ, then turned back.
            let x = v[0] + c * v[2] + s * v[4];
            let y = v[1] + c * v[3] + s * v[5];
            let (x, y) = (c * x - s * y, s * x + c * y);
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
        let pitch = self.gripper.pitch;
        let axis = |centre: f64, lo: f64, hi: f64, cells: [u32; 2]| -> Option<[u32; 2]> {
            // The corners carry a few roundings of their coordinates; τ covers them many
            // times over.
            let slack = tau + 1e-12 * (centre.abs() + lo.abs() + hi.abs());
            let (from, to) = ((centre - hi - slack) / pitch, (centre - lo + slack) / pitch);
            if !(from.is_finite() && to.is_finite()) {
                return Some(cells);
            }
            let first = ceil_to(from).max(i64::from(cells[0]));
            let last = floor_to(to).min(i64::from(cells[1]));
            (first <= last).then_some([first as u32, last as u32])
        };
        Some(Cells {
            q: axis(t.x, lo[0], hi[0], proto.cells.q)?,
            r: axis(t.y, lo[1], hi[1], proto.cells.r)?,
        })
    }

    /// Calls `f(id, cell)` for every member of `proto` with pin 0's cell in `w`.
    fn each_member(&self, proto: &Proto, w: Cells, mut f: impl FnMut(u32, [u32; 2])) {
        match proto.members {
            Members::Grid { first } => {
                let cells = proto.cells;
                let nr = cells.r[1] - cells.r[0] + 1;
                for q in w.q[0]..=w.q[1] {
                    let row = first + (q - cells.q[0]) * nr;
                    for r in w.r[0]..=w.r[1] {
                        f(row + (r - cells.r[0]), [q, r]);
                    }
                }
            }
            Members::Listed { start, end } => {
                for &(cell, id) in &self.listed[start as usize..end as usize] {
                    if (w.q[0]..=w.q[1]).contains(&cell[0]) && (w.r[0]..=w.r[1]).contains(&cell[1])
                    {
                        f(id, cell);
                    }
                }
            }
        }
    }
}

/// The margin of the step `from -> to` of `graph` (that of `from`'s pose for `to`),
/// computed from the two records and the graph's object alone.
///
/// It rebuilds the object from the metadata on every call (tens of microseconds): for
/// more than a few steps build a [`CaptureIndex`] once and ask
/// [`CaptureIndex::margin_of_step`], which gives the same number.
pub fn margin_of_step(graph: &Graph, from: u32, to: u32) -> Result<f64, CaptureError> {
    let len = graph.len();
    let unknown = |id| CaptureError::UnknownConfig { id, len };
    let a = graph.config(from).ok_or(unknown(from))?;
    let b = graph.config(to).ok_or(unknown(to))?;
    let meta = graph.meta();
    let poly = meta.object.polyhedron()?;
    let geometry = ConfigGeometry::from_record(b, &poly, &meta.gripper)
        .map_err(|source| CaptureError::Record { id: to, source })?;
    geometry
        .margin(&crate::pose::of_record(a))
        .ok_or(CaptureError::OtherBaseFace { from, to })
}

impl Proto {
    fn new(geometry: ConfigGeometry, rel: [[i64; 2]; 3], gripper: &Gripper) -> Proto {
        let pins = geometry.pins();
        let rel_xy = rel.map(|[q, r]| gripper.pin_xy(q, r));
        let k = pins.map(|p| p.height_term());
        let h = pins.map(|p| (p.normal.x, p.normal.y));
        let cross = |a: (f64, f64), b: (f64, f64)| a.0 * b.1 - a.1 * b.0;
        let mut lambda = [cross(h[1], h[2]), cross(h[2], h[0]), cross(h[0], h[1])];
        // All of one sign: the normals positively span the plane (either orientation).
        if lambda.iter().all(|&l| l < 0.0) {
            lambda = lambda.map(|l| -l);
        }
        let total: f64 = lambda.iter().sum();
        let alpha: [f64; 3] = std::array::from_fn(|i| h[i].0 * rel_xy[i].0 + h[i].1 * rel_xy[i].1);
        let beta: [f64; 3] = std::array::from_fn(|i| h[i].0 * rel_xy[i].1 - h[i].1 * rel_xy[i].0);
        let shape = (lambda.iter().all(|&l| l > 0.0) && total.is_finite()).then(|| {
            let mut g = [0.0; 3];
            for i in 0..3 {
                g[0] += lambda[i] * k[i];
                g[1] += lambda[i] * alpha[i];
                g[2] += lambda[i] * beta[i];
            }
            let corners = [(0, 1), (1, 2), (2, 0)].map(|(i, j)| {
                // [h_i; h_j]⁻¹ applied to the pairs (K, α, β); its determinant is ±λ of
                // the third pin, not 0.
                let det = h[i].0 * h[j].1 - h[i].1 * h[j].0;
                let solve = |ci: f64, cj: f64| {
                    (
                        (h[j].1 * ci - h[i].1 * cj) / det,
                        (h[i].0 * cj - h[j].0 * ci) / det,
                    )
                };
                let v0 = solve(k[i], k[j]);
                let v1 = solve(alpha[i], alpha[j]);
                let v2 = solve(beta[i], beta[j]);
                [v0.0, v0.1, v1.0, v1.1, v2.0, v2.1]
            });
            Shape {
                range: g.map(|v| v / total),
                corners,
            }
        });
        Proto {
            geometry,
            rel,
            shape,
            cells: Cells {
                q: [0, 0],
                r: [0, 0],
            },
            members: Members::Grid { first: 0 },
        }
    }

    /// The arc of orientations `(centre, half-width)` in which the prototype can capture
    /// anything: `G/Λ >= −τ`, widened by [`ARC_SLACK`]. `None`: none; a half-width of π:
    /// all.
    fn arc(&self, tau: f64) -> Option<(f64, f64)> {
        let Some(Shape {
            range: [a0, ac, as_],
            ..
        }) = self.shape
        else {
            return Some((0.0, PI));
        };
        let r = ac.hypot(as_);
        let theta = self.geometry.theta();
        if !(r > 0.0) {
            return (a0 >= -tau).then_some((theta, PI));
        }
        let kappa = (-tau - a0) / r;
        if kappa > 1.0 {
            return None;
        }
        let half = if kappa <= -1.0 { PI } else { kappa.acos() };
        Some((theta + as_.atan2(ac), (half + ARC_SLACK).min(PI)))
    }
}

/// `ceil(v)` as an integer for a finite `v` (saturating far out of range), without the
/// library call `f64::ceil` is on the baseline x86-64 target.
fn ceil_to(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) < v {
        t.saturating_add(1)
    } else {
        t
    }
}

/// `floor(v)` as an integer for a finite `v` (saturating far out of range).
fn floor_to(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The bucket of an angle: (−π, π] cut into [`BUCKETS`] equal parts.
fn bucket_of(theta: f64) -> usize {
    let x = (wrap_angle(theta) + PI) / TAU * BUCKETS as f64;
    // x is in (0, BUCKETS]; a NaN goes to 0 (a box is finite, so it never comes here).
    (x.floor() as usize).min(BUCKETS - 1)
}

/// Every prototype filed under each bucket of its base face that its arc meets.
fn buckets(protos: &[Proto], faces: usize, tau: f64) -> (Vec<u32>, Vec<u32>) {
    let width = TAU / BUCKETS as f64;
    // (first bucket, how many) of each prototype's arc; then a counting sort by slot.
    let spans: Vec<Option<(usize, usize)>> = protos
        .iter()
        .map(|p| {
            let (centre, half) = p.arc(tau)?;
            Some(if 2.0 * half >= TAU - 2.0 * width {
                (0, BUCKETS)
            } else {
                let a = bucket_of(centre - half);
                let b = bucket_of(centre + half);
                (a, (b + BUCKETS - a) % BUCKETS + 1)
            })
        })
        .collect();
    let slots = |p: &Proto, (first, count): (usize, usize)| {
        let face = p.geometry.base_face() as usize;
        (0..count).map(move |j| face * BUCKETS + (first + j) % BUCKETS)
    };
    let mut offsets = vec![0u32; faces * BUCKETS + 1];
    for (p, span) in protos.iter().zip(&spans) {
        for slot in span.iter().flat_map(|&s| slots(p, s)) {
            offsets[slot + 1] += 1;
        }
    }
    for i in 0..faces * BUCKETS {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut flat = vec![0u32; offsets[faces * BUCKETS] as usize];
    for (i, (p, span)) in protos.iter().zip(&spans).enumerate() {
        for slot in span.iter().flat_map(|&s| slots(p, s)) {
            flat[fill[slot] as usize] = i as u32;
            fill[slot] += 1;
        }
    }
    (offsets, flat)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::enumerate;
    use crate::ics::range_half_width;
    use crate::Polyhedron;

    /// The arcs the index files prototypes under are the ranges of orientations at δ' of
    /// §2.4 (`ics::range_half_width`), centred on θ0, found here from the records alone.
    #[test]
    fn arcs_are_the_ranges_of_orientations() {
        let poly = Polyhedron::bundled();
        let gripper = Gripper::bundled();
        let en = enumerate(&poly, &gripper);
        let mut checked = 0;
        let mut next = 0;
        for p in &en.prototypes {
            // Configurations come prototype by prototype: the first of this one.
            next += en.configs[next..]
                .iter()
                .position(|c| c.layer == p.layer && c.pins.map(|q| q[2]) == p.k)
                .expect("a configuration of every prototype");
            let rec = &en.configs[next];
            let layer = &en.layers[p.layer as usize];
            let geometry = ConfigGeometry::from_record(rec, &poly, &gripper).expect("geometry");
            let rel = ProtoKey::of(rec, gripper.jaw_max).rel;
            let proto = Proto::new(geometry, rel, &gripper);
            let (centre, half) = proto.arc(0.0).expect("its own pose is in its range");
            let usable = p.jaw_critical.min(gripper.jaw_max);
            let want = range_half_width(layer, p.jaw, usable).expect("δ' >= δ0");
            assert!(
                ((half - ARC_SLACK).max(0.0) - want).abs() < 1e-6 || (want >= PI && half >= PI),
                "layer {}: half-width {half} against {want}",
                p.layer
            );
            assert!(wrap_angle(centre - layer.theta).abs() < 1e-6);
            checked += 1;
        }
        assert_eq!(checked, en.prototypes.len());
    }

    #[test]
    fn integer_rounding_matches_the_library() {
        for v in [-3.5, -3.0, -0.2, -0.0, 0.0, 0.7, 2.0, 2.000001, 1e17, -1e17] {
            assert_eq!(ceil_to(v), v.ceil() as i64, "{v}");
            assert_eq!(floor_to(v), v.floor() as i64, "{v}");
        }
        assert_eq!(ceil_to(1e300), i64::MAX);
        assert_eq!(floor_to(-1e300), i64::MIN);
    }

    #[test]
    fn buckets_cover_the_circle() {
        assert_eq!(bucket_of(PI), BUCKETS - 1);
        assert_eq!(bucket_of(-PI), BUCKETS - 1);
        assert_eq!(bucket_of(-PI + 1e-12), 0);
        assert_eq!(bucket_of(0.0), BUCKETS / 2);
        assert_eq!(bucket_of(3.0 * PI), BUCKETS - 1);
    }
}
