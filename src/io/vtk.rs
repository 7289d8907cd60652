//! ParaView files: VTK XML PolyData (`.vtp`, ASCII) per height and a `.pvd`
//! collection over the heights (ParaView's time = h in mm).
//!
//! Particles are points (coordinates in mm, z = 0) with one vertex cell
//! each and the point arrays `radius` and `diameter` (mm), `force` (net
//! force, N, 3 components), `velocity` (m/s, only when the particle table
//! has `vx_m_s`, `vy_m_s`), `tension` (N), `contacts`, `id`, and every other
//! numeric column of the table under its own name (so per-particle fields
//! added to `particles.csv` later appear here too). Glyph → Sphere, scale
//! array `diameter`, factor 1 (or `radius`, factor 2: VTK's sphere source
//! has radius 0.5) draws the disks to scale. The bar is a separate PolyData:
//! its surface line y = 0 across the tow and a quad in the plane y = 0 as
//! deep (z) as the contact length h_p.

use std::fmt::Write as _;

use super::table::{NumTable, TableError};

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn data_array<I>(out: &mut String, ty: &str, name: &str, components: usize, values: I)
where
    I: IntoIterator,
    I::Item: std::fmt::Display,
{
    let _ = write!(
        out,
        "        <DataArray type=\"{ty}\" Name=\"{}\" NumberOfComponents=\"{components}\" format=\"ascii\">\n          ",
        escape(name)
    );
    let per_line = 6 * components.max(1);
    for (k, v) in values.into_iter().enumerate() {
        if k > 0 {
            out.push(if k.is_multiple_of(per_line) {
                '\n'
            } else {
                ' '
            });
        }
        let _ = write!(out, "{v}");
    }
    out.push_str("\n        </DataArray>\n");
}

/// Columns of the particle table that become the named arrays above.
const CONSUMED: [&str; 9] = [
    "x_mm",
    "y_mm",
    "radius_um",
    "fx_n",
    "fy_n",
    "vx_m_s",
    "vy_m_s",
    "tension_n",
    "contacts",
];

/// The particles of one height as VTK XML PolyData.
pub fn particles_vtp(t: &NumTable, origin: &str) -> Result<String, TableError> {
    let x = t.require("x_mm", origin)?;
    let y = t.require("y_mm", origin)?;
    let r = t.require("radius_um", origin)?;
    let n = t.rows();
    let mut s = String::with_capacity(256 * n + 2048);
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n",
    );
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    s.push_str("      <Points>\n");
    data_array(
        &mut s,
        "Float64",
        "position_mm",
        3,
        (0..n).flat_map(|i| [x[i], y[i], 0.0]),
    );
    s.push_str("      </Points>\n");
    s.push_str("      <Verts>\n");
    data_array(&mut s, "Int64", "connectivity", 1, 0..n);
    data_array(&mut s, "Int64", "offsets", 1, 1..=n);
    s.push_str("      </Verts>\n");
    s.push_str("      <PointData Scalars=\"radius\" Vectors=\"force\">\n");
    data_array(&mut s, "Float64", "radius", 1, r.iter().map(|v| v * 1e-3));
    data_array(&mut s, "Float64", "diameter", 1, r.iter().map(|v| 2e-3 * v));
    if let (Some(fx), Some(fy)) = (t.get("fx_n"), t.get("fy_n")) {
        data_array(
            &mut s,
            "Float64",
            "force",
            3,
            (0..n).flat_map(|i| [fx[i], fy[i], 0.0]),
        );
    }
    if let (Some(vx), Some(vy)) = (t.get("vx_m_s"), t.get("vy_m_s")) {
        data_array(
            &mut s,
            "Float64",
            "velocity",
            3,
            (0..n).flat_map(|i| [vx[i], vy[i], 0.0]),
        );
    }
    if let Some(tension) = t.get("tension_n") {
        data_array(&mut s, "Float64", "tension", 1, tension.iter());
    }
    if let Some(c) = t.get("contacts") {
        data_array(&mut s, "Int32", "contacts", 1, c.iter().map(|v| *v as i64));
    }
    data_array(&mut s, "Int32", "id", 1, 0..n);
    for (name, col) in t.names.iter().zip(&t.columns) {
        if !CONSUMED.contains(&name.as_str()) {
            data_array(&mut s, "Float64", name, 1, col.iter().map(|v| Finite(*v)));
        }
    }
    s.push_str("      </PointData>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    Ok(s)
}

/// NaN and infinities as VTK's ASCII reader accepts them.
struct Finite(f64);

impl std::fmt::Display for Finite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_nan() {
            f.write_str("nan")
        } else if self.0.is_infinite() {
            f.write_str(if self.0 > 0.0 { "inf" } else { "-inf" })
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// The bar at one height: the line y = 0 from `x0` to `x1` (mm) and a quad
/// in y = 0 of depth `contact_length_mm` (z from −h_p/2 to +h_p/2).
pub fn bar_vtp(x0: f64, x1: f64, contact_length_mm: f64) -> String {
    let d = 0.5 * contact_length_mm;
    let points = [
        [x0, 0.0, 0.0],
        [x1, 0.0, 0.0],
        [x0, 0.0, -d],
        [x1, 0.0, -d],
        [x1, 0.0, d],
        [x0, 0.0, d],
    ];
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n",
    );
    s.push_str("    <Piece NumberOfPoints=\"6\" NumberOfVerts=\"0\" NumberOfLines=\"1\" NumberOfStrips=\"0\" NumberOfPolys=\"1\">\n");
    s.push_str("      <Points>\n");
    data_array(&mut s, "Float64", "position_mm", 3, points.iter().flatten());
    s.push_str("      </Points>\n      <Lines>\n");
    data_array(&mut s, "Int64", "connectivity", 1, [0, 1]);
    data_array(&mut s, "Int64", "offsets", 1, [2]);
    s.push_str("      </Lines>\n      <Polys>\n");
    data_array(&mut s, "Int64", "connectivity", 1, [2, 3, 4, 5]);
    data_array(&mut s, "Int64", "offsets", 1, [4]);
    s.push_str("      </Polys>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    s
}

/// One entry of a `.pvd` collection.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdEntry {
    /// ParaView's time value: the height h, mm.
    pub timestep: f64,
    /// Block index (0: particles, 1: bar).
    pub part: usize,
    /// Path relative to the `.pvd` file, with `/`.
    pub file: String,
}

/// A `.pvd` collection of PolyData files over the heights.
pub fn pvd(entries: &[PvdEntry]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <Collection>\n",
    );
    for e in entries {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{}\" group=\"\" part=\"{}\" file=\"{}\"/>",
            e.timestep,
            e.part,
            escape(&e.file)
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// The chains of the 3D model at one height as VTK XML PolyData: every
/// node a point (x, y, z in mm, the bar's top at y = 0, z = 0, so the
/// height's `particles.vtp` lies in the plane where the chains cross it),
/// every segment a line cell. Point arrays: `curvature` (1/mm), `chain`,
/// `filament`; cell arrays: `tension` (N), `curvature` (the mean of the
/// segment's ends, 1/mm), `bar_force` (the bar's push on the segment, N,
/// 3 components), `chain`, `filament`. Tube → radius 0.5 × the tow's
/// capsule diameter draws them to scale.
pub fn chains_vtp(tow: &crate::models::chains::ChainTow) -> String {
    let (nodes, segments) = (tow.chains * tow.stations, tow.segments());
    let cells = tow.chains * segments;
    let mut s = String::with_capacity(160 * nodes + 200 * cells + 2048);
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n",
    );
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{nodes}\" NumberOfVerts=\"0\" NumberOfLines=\"{cells}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    s.push_str("      <Points>\n");
    data_array(
        &mut s,
        "Float64",
        "position_mm",
        3,
        (0..nodes).flat_map(|i| [tow.x[0][i] * 1e3, tow.x[1][i] * 1e3, tow.x[2][i] * 1e3]),
    );
    s.push_str("      </Points>\n      <Lines>\n");
    let segment_nodes = |c: usize, k: usize| tow.node(c, k);
    data_array(
        &mut s,
        "Int64",
        "connectivity",
        1,
        (0..tow.chains).flat_map(|c| {
            (0..segments).flat_map(move |k| [segment_nodes(c, k), segment_nodes(c, k) + 1])
        }),
    );
    data_array(&mut s, "Int64", "offsets", 1, (1..=cells).map(|k| 2 * k));
    s.push_str("      </Lines>\n");
    let curvature: Vec<f64> = (0..tow.chains)
        .flat_map(|c| (0..tow.stations).map(move |k| tow.curvature(c, k) * 1e-3))
        .collect();
    s.push_str("      <PointData Scalars=\"curvature\">\n");
    data_array(
        &mut s,
        "Float64",
        "curvature",
        1,
        curvature.iter().map(|v| Finite(*v)),
    );
    data_array(
        &mut s,
        "Int32",
        "chain",
        1,
        (0..nodes).map(|i| i / tow.stations),
    );
    data_array(
        &mut s,
        "Int32",
        "filament",
        1,
        (0..nodes).map(|i| tow.filament[i / tow.stations]),
    );
    s.push_str("      </PointData>\n      <CellData Scalars=\"tension\" Vectors=\"bar_force\">\n");
    data_array(
        &mut s,
        "Float64",
        "tension",
        1,
        tow.tension.iter().map(|v| Finite(*v)),
    );
    data_array(
        &mut s,
        "Float64",
        "curvature",
        1,
        (0..tow.chains).flat_map(|c| {
            let curvature = &curvature;
            let stations = tow.stations;
            (0..segments).map(move |k| {
                let i = c * stations + k;
                Finite(0.5 * (curvature[i] + curvature[i + 1]))
            })
        }),
    );
    data_array(
        &mut s,
        "Float64",
        "bar_force",
        3,
        tow.bar_force.iter().flat_map(|f| f.map(Finite)),
    );
    data_array(
        &mut s,
        "Int32",
        "chain",
        1,
        (0..cells).map(|i| i / segments),
    );
    data_array(
        &mut s,
        "Int32",
        "filament",
        1,
        (0..cells).map(|i| tow.filament[i / segments]),
    );
    s.push_str("      </CellData>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    s
}
