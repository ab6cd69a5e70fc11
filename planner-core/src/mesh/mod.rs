//! Convex polyhedra read from mesh files (OBJ, STL, OFF), with coplanar faces merged.
//!
//! Every loader ends in the same core ([`Polyhedron::from_polygons`]), which turns a
//! polygon soup into the model's object (`model.md`, "Object"): the polygons are
//! triangulated, every triangle is oriented away from the vertex centroid, the surface must
//! be closed (each undirected edge in exactly two triangles) and convex within
//! τ = 1e-9 × size, and coplanar neighbours are merged into maximal faces whose loops run
//! counter-clockwise seen from outside. A mesh that fails is refused with a [`MeshError`]
//! naming the file and the vertex, edge, polygon or line at fault.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Point3, Vector3};

mod error;
mod obj;
mod off;
mod soup;
mod stl;
mod text;

#[cfg(test)]
mod tests;

pub use error::MeshError;

use error::{fmt_point, keep_worst, Labels, Violation};
use soup::PolygonSoup;
use stl::StlFacets;

/// τ = `RELATIVE_TOLERANCE` × size (`model.md`, "Tolerances").
const RELATIVE_TOLERANCE: f64 = 1e-9;

/// Coplanar neighbours merge when their normals agree within this angle (radians).
const ANGLE_TOLERANCE: f64 = 1e-9;

/// A face of a polyhedron: a maximal planar convex polygon of its surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    /// Vertex loop into [`Polyhedron::vertices`], counter-clockwise seen from outside,
    /// starting at its lowest vertex index, without collinear (non-corner) vertices.
    pub loop_: Vec<usize>,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Plane offset: `normal · p == offset` for every point `p` of the face.
    pub offset: f64,
}

/// A closed convex polyhedron in mesh coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Polyhedron {
    vertices: Vec<Point3<f64>>,
    faces: Vec<Face>,
    size: f64,
}

impl Polyhedron {
    /// The mesh's vertices (as read; a vertex interior to a merged face is kept but is no
    /// face's corner).
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// The faces, numbered in the order of their first polygon in the file.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The diagonal of the bounding box: the scale of every tolerance.
    pub fn size(&self) -> f64 {
        self.size
    }

    /// τ = 1e-9 × size, the length tolerance of `model.md`.
    pub fn tolerance(&self) -> f64 {
        RELATIVE_TOLERANCE * self.size
    }

    /// The corners of face `f`, in loop order.
    pub fn face_points(&self, f: usize) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.faces[f].loop_.iter().map(|&v| self.vertices[v])
    }

    /// The area centroid of face `f`'s polygon (not the mean of its corners, which shifts
    /// towards wherever the corners crowd).
    pub fn face_centroid(&self, f: usize) -> Point3<f64> {
        let face = &self.faces[f];
        let points: Vec<Point3<f64>> = self.face_points(f).collect();
        let origin = points[0];
        let mut weighted = Vector3::zeros();
        let mut area = 0.0;
        for pair in points[1..].windows(2) {
            let (b, c) = (pair[0] - origin, pair[1] - origin);
            let a = b.cross(&c).dot(&face.normal);
            weighted += a * (b + c) / 3.0;
            area += a;
        }
        if area > 0.0 {
            origin + weighted / area
        } else {
            // Unreachable for a loaded polyhedron (faces have area > τ²); the corner mean
            // is the only sensible answer left.
            let sum = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords);
            Point3::from(sum / points.len() as f64)
        }
    }

    /// The largest `dir · v` over the vertices: the support function, e.g. the height of
    /// the object's top above a plane with normal `dir` through the origin.
    pub fn max_along(&self, dir: &Vector3<f64>) -> f64 {
        self.vertices
            .iter()
            .map(|v| dir.dot(&v.coords))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The bundled example object: the regular tetrahedron of edge 35 mm
    /// (`assets/tetrahedron.obj`).
    pub fn bundled() -> Polyhedron {
        Polyhedron::from_obj_str(
            include_str!("../../../assets/tetrahedron.obj"),
            "assets/tetrahedron.obj",
        )
        .expect("the bundled tetrahedron is a valid convex mesh (checked by the tests)")
    }

    /// Loads a mesh file, the format chosen by its extension (`.obj`, `.stl` ASCII or
    /// binary, `.off`; case-insensitive).
    pub fn load(path: &Path) -> Result<Polyhedron, MeshError> {
        let file = path.display().to_string();
        let extension = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if !matches!(extension.as_str(), "obj" | "stl" | "off") {
            return Err(MeshError::UnsupportedExtension { file, extension });
        }
        let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
            file: file.clone(),
            source,
        })?;
        if extension == "stl" {
            return Polyhedron::from_stl_bytes(&bytes, &file);
        }
        let text = text::utf8(&bytes, &file)?;
        if extension == "obj" {
            Polyhedron::from_obj_str(text, &file)
        } else {
            Polyhedron::from_off_str(text, &file)
        }
    }

    /// Builds the polyhedron from Wavefront OBJ text: `v` and `f` statements (`f` entries
    /// `3`, `3/1`, `3/1/2`, `3//2`, negative indices relative to the vertices so far);
    /// `vn`, `vt`, `vp`, `o`, `g`, `s`, `usemtl`, `mtllib` and comments are ignored, any
    /// other statement is refused. `source` names the text in error messages.
    pub fn from_obj_str(text: &str, source: &str) -> Result<Polyhedron, MeshError> {
        build(obj::parse(text, source)?)
    }

    /// Builds the polyhedron from OFF text (`OFF` header, counts, vertex lines, face lines
    /// `k i1 .. ik` with 0-based indices; `#` comments). `source` names the text in error
    /// messages.
    pub fn from_off_str(text: &str, source: &str) -> Result<Polyhedron, MeshError> {
        build(off::parse(text, source)?)
    }

    /// Builds the polyhedron from STL data, binary or ASCII (told apart by the binary
    /// layout's exact size, since binary headers may also start with `solid`). STL repeats
    /// each corner in every facet: corners equal within τ are welded into one vertex,
    /// numbered from 1 in order of first appearance. `source` names the data in error
    /// messages.
    pub fn from_stl_bytes(bytes: &[u8], source: &str) -> Result<Polyhedron, MeshError> {
        build(weld_facets(stl::parse(bytes, source)?)?)
    }

    /// Builds the polyhedron from vertices and polygons (0-based indices into `vertices`,
    /// either orientation, any planar convex polygon), checking and merging as described in
    /// the module documentation. `source` names the data in error messages; vertices and
    /// polygons are numbered from 0 there.
    pub fn from_polygons(
        vertices: Vec<Point3<f64>>,
        polygons: Vec<Vec<usize>>,
        source: &str,
    ) -> Result<Polyhedron, MeshError> {
        build(PolygonSoup {
            vertices,
            polygons,
            labels: Labels {
                file: source.to_string(),
                vertex_base: 0,
                polygon_word: "polygon",
                polygon_base: 0,
                polygon_lines: None,
            },
        })
    }
}

/// Welds STL corners within τ of an earlier one into that vertex, numbering the vertices in
/// order of first appearance. Guarantees an indexed soup whose polygons are the facets in
/// file order. τ comes from the corners' bounding box, there being no vertices yet.
fn weld_facets(stl: StlFacets) -> Result<PolygonSoup, MeshError> {
    let StlFacets { facets, labels } = stl;
    let corners: Vec<Point3<f64>> = facets.iter().flatten().copied().collect();
    if corners.is_empty() {
        return Err(labels.degenerate("the file has no facets".to_string()));
    }
    let (lo, hi) = bounding_box(&corners);
    let tolerance = RELATIVE_TOLERANCE * (hi - lo).norm();
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(labels.degenerate(format!(
            "the corners span no volume (bounding box {} - {})",
            fmt_point(&lo),
            fmt_point(&hi)
        )));
    }
    let mut vertices: Vec<Point3<f64>> = Vec::new();
    let mut grid = PointGrid::new(lo, tolerance);
    let mut polygons = Vec::with_capacity(facets.len());
    for facet in &facets {
        let mut polygon = Vec::with_capacity(facet.len());
        for p in facet {
            let v = match grid.find(&vertices, p, tolerance) {
                Some(v) => v,
                None => {
                    vertices.push(*p);
                    grid.insert(vertices.len() - 1, p);
                    vertices.len() - 1
                }
            };
            polygon.push(v);
        }
        polygons.push(polygon);
    }
    Ok(PolygonSoup {
        vertices,
        polygons,
        labels,
    })
}

/// One triangle of the fan-triangulated input, oriented outward.
struct Triangle {
    v: [usize; 3],
    normal: Vector3<f64>,
    /// Plane offset measured from the vertex centroid, not the origin: an object far from
    /// the origin would otherwise turn rounding in the normal (1e-16 rad) into offset
    /// differences beyond τ between coplanar triangles.
    offset: f64,
    /// The input polygon it comes from.
    polygon: usize,
}

impl Triangle {
    fn edges(&self) -> [(usize, usize); 3] {
        let [a, b, c] = self.v;
        [(a, b), (b, c), (c, a)]
    }

    fn has_directed(&self, a: usize, b: usize) -> bool {
        self.edges().contains(&(a, b))
    }

    fn opposite(&self, a: usize, b: usize) -> usize {
        self.v
            .iter()
            .copied()
            .find(|&v| v != a && v != b)
            .unwrap_or(a)
    }

    /// Signed distance of `p` outside the plane; `centroid` is the offset's origin.
    fn distance(&self, p: &Point3<f64>, centroid: &Point3<f64>) -> f64 {
        self.normal.dot(&(p - centroid)) - self.offset
    }
}

/// The common core of the loaders: checks, triangulates, orients, merges.
fn build(soup: PolygonSoup) -> Result<Polyhedron, MeshError> {
    let PolygonSoup {
        vertices,
        polygons,
        labels,
    } = soup;
    let labels = &labels;
    let n = vertices.len();
    if let Some(i) = vertices
        .iter()
        .position(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        return Err(labels.degenerate(format!(
            "{} has a non-finite coordinate",
            labels.vertex(i, &vertices)
        )));
    }
    if n < 4 {
        return Err(labels.degenerate(format!("only {n} vertices; a solid needs at least 4")));
    }
    let (lo, hi) = bounding_box(&vertices);
    let size = (hi - lo).norm();
    if !(size > 0.0 && size.is_finite()) {
        return Err(labels.degenerate(format!(
            "the vertices span no finite volume (bounding box {} - {})",
            fmt_point(&lo),
            fmt_point(&hi)
        )));
    }
    let tolerance = RELATIVE_TOLERANCE * size;

    let mut grid = PointGrid::new(lo, tolerance);
    for (i, p) in vertices.iter().enumerate() {
        if let Some(j) = grid.find(&vertices, p, tolerance) {
            return Err(labels.degenerate(format!(
                "{} and {} coincide (distance {}, τ = {tolerance:e})",
                labels.vertex(j, &vertices),
                labels.vertex(i, &vertices),
                (vertices[i] - vertices[j]).norm()
            )));
        }
        grid.insert(i, p);
    }

    let mut used = vec![false; n];
    for (j, polygon) in polygons.iter().enumerate() {
        if polygon.len() < 3 {
            return Err(labels.degenerate(format!(
                "{} has {} vertices; a polygon needs at least 3",
                labels.polygon(j),
                polygon.len()
            )));
        }
        let mut seen = HashSet::with_capacity(polygon.len());
        for &v in polygon {
            if v >= n {
                return Err(labels.degenerate(format!(
                    "{} refers to vertex {}, but there are only {n} vertices",
                    labels.polygon(j),
                    labels.vertex_number(v)
                )));
            }
            if !seen.insert(v) {
                return Err(labels.degenerate(format!(
                    "{} uses {} more than once",
                    labels.polygon(j),
                    labels.vertex(v, &vertices)
                )));
            }
            used[v] = true;
        }
    }
    if let Some(v) = used.iter().position(|&u| !u) {
        return Err(labels.degenerate(format!(
            "{} is not used by any face",
            labels.vertex(v, &vertices)
        )));
    }

    // A convex solid contains the mean of its vertices strictly inside, so it tells every
    // triangle which side is out, whatever order the file lists its corners in.
    let centroid =
        Point3::from(vertices.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n as f64);
    let mut triangles = Vec::new();
    for (j, polygon) in polygons.iter().enumerate() {
        let zero_area = || {
            labels.degenerate(format!(
                "{} has zero area (its vertices are collinear within τ = {tolerance:e})",
                labels.polygon(j)
            ))
        };
        for [a, b, c] in triangulate(polygon, &vertices, tolerance).ok_or_else(zero_area)? {
            let (pa, pb, pc) = (vertices[a], vertices[b], vertices[c]);
            let cross = (pb - pa).cross(&(pc - pa));
            let length = cross.norm();
            if !length.is_normal() {
                return Err(zero_area());
            }
            let normal = cross / length;
            let depth = normal.dot(&(centroid - pa));
            if depth.abs() <= tolerance {
                return Err(labels.degenerate(format!(
                    "the plane of {}'s triangle {}-{}-{} passes within τ = {tolerance:e} of \
                     the vertex centroid {}: the mesh is flat or not convex",
                    labels.polygon(j),
                    labels.vertex_number(a),
                    labels.vertex_number(b),
                    labels.vertex_number(c),
                    fmt_point(&centroid)
                )));
            }
            let (v, normal) = if depth > 0.0 {
                ([a, c, b], -normal)
            } else {
                ([a, b, c], normal)
            };
            let offset = normal.dot(&((pa.coords + pb.coords + pc.coords) / 3.0 - centroid.coords));
            triangles.push(Triangle {
                v,
                normal,
                offset,
                polygon: j,
            });
        }
    }

    // Closed: every undirected edge in exactly two triangles.
    let mut edge_triangles: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, triangle) in triangles.iter().enumerate() {
        for (a, b) in triangle.edges() {
            edge_triangles
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push(t);
        }
    }
    let mut edges: Vec<((usize, usize), Vec<usize>)> = edge_triangles.into_iter().collect();
    edges.sort_unstable_by_key(|(key, _)| *key);
    if let Some(((a, b), ts)) = edges.iter().find(|(_, ts)| ts.len() != 2) {
        let mut users: Vec<usize> = ts.iter().map(|&t| triangles[t].polygon).collect();
        users.dedup();
        let used_by = if users.is_empty() {
            "none".to_string()
        } else {
            users
                .iter()
                .map(|&j| labels.polygon(j))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(MeshError::NotClosed {
            file: labels.file.clone(),
            a: labels.vertex_number(*a),
            b: labels.vertex_number(*b),
            count: ts.len(),
            at: format!("{}-{}", fmt_point(&vertices[*a]), fmt_point(&vertices[*b])),
            used_by,
        });
    }

    // Oriented by the centroid, the two triangles of an edge of a convex surface traverse
    // it in opposite directions; when they do not, the centroid lies outside some triangle
    // and some vertex lies outside its plane: find and report that vertex.
    if let Some(((a, b), _)) = edges.iter().find(|((a, b), ts)| {
        triangles[ts[0]].has_directed(*a, *b) == triangles[ts[1]].has_directed(*a, *b)
    }) {
        let mut worst = None;
        for triangle in &triangles {
            for (v, p) in vertices.iter().enumerate() {
                let distance = triangle.distance(p, &centroid);
                if distance > tolerance {
                    keep_worst(
                        &mut worst,
                        Violation {
                            vertex: v,
                            distance,
                            what: format!(
                                "{} lies {distance} outside the plane of {}",
                                fmt_point(p),
                                labels.polygon(triangle.polygon)
                            ),
                        },
                    );
                }
            }
        }
        return Err(match worst {
            Some(v) => labels.not_convex(tolerance, v),
            None => labels.degenerate(format!(
                "both triangles of edge {}-{} run the same way round it: the surface folds \
                 onto itself",
                labels.vertex_number(*a),
                labels.vertex_number(*b)
            )),
        });
    }

    // Local convexity at every edge; together with a closed, consistently oriented surface
    // this is what makes it convex, and it names the dent where it is.
    let mut worst = None;
    for ((a, b), ts) in &edges {
        for (t, u) in [(ts[0], ts[1]), (ts[1], ts[0])] {
            let v = triangles[u].opposite(*a, *b);
            let distance = triangles[t].distance(&vertices[v], &centroid);
            if distance > tolerance {
                keep_worst(
                    &mut worst,
                    Violation {
                        vertex: v,
                        distance,
                        what: format!(
                            "{} lies {distance} outside the plane of {} (across edge {}-{})",
                            fmt_point(&vertices[v]),
                            labels.polygon(triangles[t].polygon),
                            labels.vertex_number(*a),
                            labels.vertex_number(*b)
                        ),
                    },
                );
            }
        }
    }
    if let Some(v) = worst {
        return Err(labels.not_convex(tolerance, v));
    }

    // Merge coplanar neighbours.
    let mut sets = DisjointSets::new(triangles.len());
    for (_, ts) in &edges {
        let (t, u) = (&triangles[ts[0]], &triangles[ts[1]]);
        let angle = t
            .normal
            .cross(&u.normal)
            .norm()
            .atan2(t.normal.dot(&u.normal));
        if angle <= ANGLE_TOLERANCE && (t.offset - u.offset).abs() <= tolerance {
            sets.union(ts[0], ts[1]);
        }
    }
    let mut group_of_root: HashMap<usize, usize> = HashMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for t in 0..triangles.len() {
        let root = sets.find(t);
        let g = *group_of_root.entry(root).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(t);
    }

    let mut faces = Vec::with_capacity(groups.len());
    for (f, group) in groups.iter().enumerate() {
        let name = labels.merged_face(f, triangles[group[0]].polygon);
        let reference = triangles[group[0]].normal;
        let mut loop_ = boundary_loop(group, &triangles, labels, &vertices)
            .map_err(|what| labels.degenerate(format!("{name} {what}")))?;

        // Drop collinear (non-corner) vertices, then insist on a convex polygon.
        loop {
            let k = loop_.len();
            if k < 3 {
                return Err(labels.degenerate(format!(
                    "{name} has zero area (its boundary is collinear within τ)"
                )));
            }
            let collinear = (0..k).find(|&i| {
                let (p, v, q) = (loop_[(i + k - 1) % k], loop_[i], loop_[(i + 1) % k]);
                turn(&vertices[p], &vertices[v], &vertices[q], &reference).abs() <= tolerance
            });
            match collinear {
                Some(i) => {
                    loop_.remove(i);
                }
                None => break,
            }
        }
        let k = loop_.len();
        for i in 0..k {
            let (p, v, q) = (loop_[(i + k - 1) % k], loop_[i], loop_[(i + 1) % k]);
            let height = turn(&vertices[p], &vertices[v], &vertices[q], &reference);
            if height < -tolerance {
                return Err(labels.not_convex(
                    tolerance,
                    Violation {
                        vertex: v,
                        distance: -height,
                        what: format!(
                            "{} is a reflex corner of {name}: it lies {} inside the chord \
                             between its neighbours {} and {}",
                            fmt_point(&vertices[v]),
                            -height,
                            labels.vertex_number(p),
                            labels.vertex_number(q)
                        ),
                    },
                ));
            }
        }
        let start = (0..k).min_by_key(|&i| loop_[i]).unwrap_or(0);
        loop_.rotate_left(start);

        let newell = newell_normal(loop_.iter().map(|&v| &vertices[v]));
        let length = newell.norm();
        if !length.is_normal() || newell.dot(&reference) <= 0.0 {
            return Err(labels.degenerate(format!(
                "{name}'s boundary does not turn counter-clockwise about its outward normal"
            )));
        }
        let normal = newell / length;
        let offset = loop_
            .iter()
            .map(|&v| normal.dot(&vertices[v].coords))
            .sum::<f64>()
            / k as f64;
        faces.push(Face {
            loop_,
            normal,
            offset,
        });
    }

    // Global convexity against the merged planes, as `model.md` states it.
    let mut worst = None;
    for (f, face) in faces.iter().enumerate() {
        for (v, p) in vertices.iter().enumerate() {
            let distance = face.normal.dot(&p.coords) - face.offset;
            if distance > tolerance {
                keep_worst(
                    &mut worst,
                    Violation {
                        vertex: v,
                        distance,
                        what: format!(
                            "{} lies {distance} outside the plane of {}",
                            fmt_point(p),
                            labels.merged_face(f, triangles[groups[f][0]].polygon)
                        ),
                    },
                );
            }
        }
    }
    if let Some(v) = worst {
        return Err(labels.not_convex(tolerance, v));
    }

    // The merged faces must tile a sphere: each loop edge shared by exactly two faces and
    // V - E + F = 2. Anything else (e.g. two separate solids in one file) is refused.
    let mut loop_edges: HashMap<(usize, usize), usize> = HashMap::new();
    for face in &faces {
        let k = face.loop_.len();
        for i in 0..k {
            let (a, b) = (face.loop_[i], face.loop_[(i + 1) % k]);
            *loop_edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    if let Some((&(a, b), _)) = loop_edges.iter().find(|(_, &count)| count != 2) {
        return Err(labels.degenerate(format!(
            "after merging coplanar triangles, edge {}-{} does not join exactly two faces",
            labels.vertex_number(a),
            labels.vertex_number(b)
        )));
    }
    let corners: HashSet<usize> = faces.iter().flat_map(|f| f.loop_.iter().copied()).collect();
    let euler = corners.len() as i64 - loop_edges.len() as i64 + faces.len() as i64;
    if euler != 2 {
        return Err(labels.degenerate(format!(
            "the merged faces do not bound one convex solid (V - E + F = {euler}, not 2)"
        )));
    }

    Ok(Polyhedron {
        vertices,
        faces,
        size,
    })
}

/// The boundary of a group of coplanar, outward-oriented triangles as one loop, in the
/// triangles' direction (so counter-clockwise seen from outside).
fn boundary_loop(
    group: &[usize],
    triangles: &[Triangle],
    labels: &Labels,
    vertices: &[Point3<f64>],
) -> Result<Vec<usize>, String> {
    let directed: HashSet<(usize, usize)> =
        group.iter().flat_map(|&t| triangles[t].edges()).collect();
    let mut next: HashMap<usize, usize> = HashMap::new();
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) && next.insert(a, b).is_some() {
            return Err(format!("touches itself at {}", labels.vertex(a, vertices)));
        }
    }
    let Some(&start) = next.keys().min() else {
        return Err("has no boundary".to_string());
    };
    let mut loop_ = vec![start];
    let mut current = start;
    loop {
        current = match next.get(&current) {
            Some(&v) => v,
            None => return Err("has a broken boundary".to_string()),
        };
        if current == start {
            break;
        }
        if loop_.len() >= next.len() {
            return Err("has a broken boundary".to_string());
        }
        loop_.push(current);
    }
    if loop_.len() != next.len() {
        return Err("has more than one boundary loop (a hole)".to_string());
    }
    Ok(loop_)
}

/// Signed distance of `v` from the line through `p` and `q`: positive when `p → v → q`
/// turns counter-clockwise about `normal` (a convex corner of a loop that is
/// counter-clockwise about `normal`).
fn turn(p: &Point3<f64>, v: &Point3<f64>, q: &Point3<f64>, normal: &Vector3<f64>) -> f64 {
    let chord = q - p;
    let length = chord.norm();
    if length == 0.0 {
        return 0.0;
    }
    let cross = (v - p).cross(&chord);
    let distance = cross.norm() / length;
    if cross.dot(normal) >= 0.0 {
        distance
    } else {
        -distance
    }
}

/// Newell's normal of a polygon (twice its vector area), taken about the first point so
/// that large coordinates do not swamp the sum.
fn newell_normal<'a>(points: impl Iterator<Item = &'a Point3<f64>>) -> Vector3<f64> {
    let points: Vec<&Point3<f64>> = points.collect();
    let Some(origin) = points.first() else {
        return Vector3::zeros();
    };
    let mut normal = Vector3::zeros();
    for i in 0..points.len() {
        let a = points[i] - *origin;
        let b = points[(i + 1) % points.len()] - *origin;
        normal.x += (a.y - b.y) * (a.z + b.z);
        normal.y += (a.z - b.z) * (a.x + b.x);
        normal.z += (a.x - b.x) * (a.y + b.y);
    }
    normal
}

/// Triangulates a planar convex polygon. A plain fan from a fixed vertex would produce
/// zero-area triangles when the polygon has collinear vertices (a vertex in the middle of
/// an edge), so ears are clipped at strict corners, preferring corners next to a collinear
/// vertex; without collinear vertices this is a fan. `None` when the polygon has zero area.
fn triangulate(
    polygon: &[usize],
    vertices: &[Point3<f64>],
    tolerance: f64,
) -> Option<Vec<[usize; 3]>> {
    let normal = newell_normal(polygon.iter().map(|&v| &vertices[v]));
    let length = normal.norm();
    if !length.is_normal() {
        return None;
    }
    let normal = normal / length;
    let mut ring = polygon.to_vec();
    let mut triangles = Vec::with_capacity(polygon.len() - 2);
    loop {
        let k = ring.len();
        let corner: Vec<bool> = (0..k)
            .map(|i| {
                let (p, v, q) = (ring[(i + k - 1) % k], ring[i], ring[(i + 1) % k]);
                turn(&vertices[p], &vertices[v], &vertices[q], &normal) > tolerance
            })
            .collect();
        if k == 3 {
            if !corner[1] {
                return None;
            }
            triangles.push([ring[0], ring[1], ring[2]]);
            return Some(triangles);
        }
        let next_to_collinear =
            |i: usize| corner[i] && (!corner[(i + k - 1) % k] || !corner[(i + 1) % k]);
        let i = (0..k)
            .find(|&i| next_to_collinear(i))
            .or_else(|| (0..k).find(|&i| corner[i]))?;
        triangles.push([ring[(i + k - 1) % k], ring[i], ring[(i + 1) % k]]);
        ring.remove(i);
    }
}

/// Union-find over triangle indices.
struct DisjointSets {
    parent: Vec<usize>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        DisjointSets {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

/// A hash grid of cell size τ: any point within τ of a query lies in one of the 27 cells
/// around it, so welding and the coincidence check stay linear.
struct PointGrid {
    origin: Point3<f64>,
    cell: f64,
    cells: HashMap<[i64; 3], Vec<usize>>,
}

impl PointGrid {
    fn new(origin: Point3<f64>, cell: f64) -> Self {
        PointGrid {
            origin,
            cell,
            cells: HashMap::new(),
        }
    }

    fn key(&self, p: &Point3<f64>) -> [i64; 3] {
        // Measured from the bounding box corner, so keys stay below size / τ = 1e9.
        let r = (p - self.origin) / self.cell;
        [r.x.floor() as i64, r.y.floor() as i64, r.z.floor() as i64]
    }

    fn insert(&mut self, index: usize, p: &Point3<f64>) {
        self.cells.entry(self.key(p)).or_default().push(index);
    }

    /// The first inserted point within `tolerance` of `p`.
    fn find(&self, points: &[Point3<f64>], p: &Point3<f64>, tolerance: f64) -> Option<usize> {
        let [x, y, z] = self.key(p);
        let mut best: Option<usize> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(cell) = self.cells.get(&[x + dx, y + dy, z + dz]) else {
                        continue;
                    };
                    for &i in cell {
                        if (points[i] - p).norm() <= tolerance && best.is_none_or(|b| i < b) {
                            best = Some(i);
                        }
                    }
                }
            }
        }
        best
    }
}

fn bounding_box(points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
    let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
    let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}
