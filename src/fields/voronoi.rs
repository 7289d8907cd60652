//! Voronoi cells of the particles (docs/model.md §7, thesis §4.4), from the
//! Delaunay triangulation of the `spade` crate.
//!
//! The bar: every particle is mirrored across y = 0 before the tessellation.
//! The bisector of a particle and its own image is the bar surface, so every
//! real cell is the unbounded-plane cell clipped exactly at y = 0; for the
//! particles touching the bar this is the thesis's mirroring, and no cell of
//! any particle reaches into the bar.
//!
//! Outer particles: a cell with a vertex at infinity (the particle is on
//! the convex hull) is [`CellStatus::Unbounded`]; a bounded cell with a
//! vertex farther than `reach · a_i` from the centre is [`CellStatus::Open`]
//! (its particle borders empty space: at the free surface a cell runs far
//! out across concavities, the "cells on the top which do not have a
//! regular hexagonal form" of thesis §4.5). Both are left out of the maps
//! and their values are reported as missing. With the default reach 2 a cell
//! is kept when no point of it lies more than one diameter's worth from the
//! centre (in a hexagonal packing the farthest vertex is at 2a/√3 ≈ 1.155 a;
//! a vertex at 2a means an empty disk of radius ≥ a next to the particle,
//! room for another particle).

use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

use crate::math::Real;

/// Whether a particle's cell is used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CellStatus {
    /// A bounded cell inside the packing: area and fields are reported.
    Ok,
    /// The cell has a vertex at infinity.
    Unbounded,
    /// The cell reaches farther than `reach · a_i` from the centre.
    Open,
}

impl CellStatus {
    /// The status as written in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            CellStatus::Ok => "ok",
            CellStatus::Unbounded => "unbounded",
            CellStatus::Open => "open",
        }
    }
}

/// One particle's Voronoi cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// Whether the cell is used.
    pub status: CellStatus,
    /// Cell area, m² (`None` unless the status is [`CellStatus::Ok`]).
    pub area: Option<Real>,
    /// The cell's vertices counter-clockwise, m (empty when unbounded).
    pub vertices: Vec<(Real, Real)>,
}

#[derive(Clone, Copy, Debug)]
struct Site {
    position: Point2<f64>,
    index: usize,
}

impl HasPosition for Site {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.position
    }
}

/// Why no tessellation could be built.
#[derive(Debug, thiserror::Error)]
pub enum VoronoiError {
    /// A site could not be inserted into the Delaunay triangulation.
    #[error("Delaunay triangulation failed: {0:?}")]
    Insertion(spade::InsertionError),
}

/// The cells of disks at `(x[i], y[i])` with radii `radius[i]` above the
/// bar y = 0, in input order. `reach` is in radii (default 2, see above).
pub fn cells(
    x: &[Real],
    y: &[Real],
    radius: &[Real],
    reach: Real,
) -> Result<Vec<Cell>, VoronoiError> {
    let n = x.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    // Work in units of the mean radius about the lateral centroid, so the
    // triangulation sees numbers of order one whatever the physical scale.
    let scale = radius.iter().sum::<Real>() / n as Real;
    let x0 = x.iter().sum::<Real>() / n as Real;
    let to_local = |px: Real, py: Real| Point2::new((px - x0) / scale, py / scale);
    let mut sites = Vec::with_capacity(2 * n);
    for i in 0..n {
        sites.push(Site {
            position: to_local(x[i], y[i]),
            index: i,
        });
        if y[i] > 0.0 {
            sites.push(Site {
                position: to_local(x[i], -y[i]),
                index: n + i,
            });
        }
    }
    let dt: DelaunayTriangulation<Site> =
        DelaunayTriangulation::bulk_load(sites).map_err(VoronoiError::Insertion)?;
    let mut out = vec![
        Cell {
            status: CellStatus::Unbounded,
            area: None,
            vertices: Vec::new(),
        };
        n
    ];
    for v in dt.vertices() {
        let i = v.data().index;
        if i >= n {
            continue;
        }
        let centre = v.position();
        let mut poly = Vec::new();
        let mut bounded = true;
        for e in v.as_voronoi_face().adjacent_edges() {
            match e.from().position() {
                Some(q) => poly.push(q),
                None => {
                    bounded = false;
                    break;
                }
            }
        }
        if !bounded || poly.len() < 3 {
            continue;
        }
        // spade lists a face's edges clockwise; store counter-clockwise.
        poly.reverse();
        let limit = reach * radius[i] / scale;
        let open = poly
            .iter()
            .any(|q| (q.x - centre.x).hypot(q.y - centre.y) > limit);
        let vertices: Vec<(Real, Real)> = poly
            .iter()
            .map(|q| (q.x * scale + x0, q.y * scale))
            .collect();
        let mut twice_area = 0.0;
        for k in 0..poly.len() {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            twice_area += (a.x - centre.x) * (b.y - centre.y) - (b.x - centre.x) * (a.y - centre.y);
        }
        let area = 0.5 * twice_area.abs() * scale * scale;
        out[i] = if open {
            Cell {
                status: CellStatus::Open,
                area: None,
                vertices,
            }
        } else {
            Cell {
                status: CellStatus::Ok,
                area: Some(area),
                vertices,
            }
        };
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_lattice_has_unit_cells_and_a_hull_of_unbounded_ones() {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for j in 0..6 {
            for i in 0..6 {
                x.push(i as Real * 2.0);
                y.push(10.0 + j as Real * 2.0);
            }
        }
        let r = vec![1.0; x.len()];
        let c = cells(&x, &y, &r, 2.0).unwrap();
        for (k, cell) in c.iter().enumerate() {
            let (i, j) = (k % 6, k / 6);
            let interior = (1..5).contains(&i) && (1..5).contains(&j);
            if interior {
                assert_eq!(cell.status, CellStatus::Ok, "{i},{j}");
                assert!((cell.area.unwrap() - 4.0).abs() < 1e-9, "{:?}", cell.area);
            } else {
                assert_ne!(cell.status, CellStatus::Ok, "{i},{j}");
                assert!(cell.area.is_none());
            }
        }
    }

    #[test]
    fn a_row_on_the_bar_is_clipped_at_the_surface() {
        // A row of touching disks on the bar, a second row on top: the
        // bottom interior cells run from y = 0 (the mirror) to the bisector
        // with the row above.
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..10 {
            x.push(2.0 * i as Real);
            y.push(1.0);
        }
        for i in 0..9 {
            x.push(2.0 * i as Real + 1.0);
            y.push(1.0 + 3f64.sqrt());
        }
        let r = vec![1.0; x.len()];
        let c = cells(&x, &y, &r, 2.0).unwrap();
        for (i, cell) in c.iter().enumerate().take(9).skip(1) {
            assert_eq!(cell.status, CellStatus::Ok, "{i}");
            let ymin = cell
                .vertices
                .iter()
                .map(|v| v.1)
                .fold(Real::INFINITY, Real::min);
            assert!(ymin.abs() < 1e-12, "{i}: {ymin}");
            // Rectangle 2 × 1 below the centre plus half a hexagon of
            // circumradius 2/√3 above: 2 + √3.
            assert!(
                (cell.area.unwrap() - (2.0 + 3f64.sqrt())).abs() < 1e-9,
                "{:?}",
                cell.area
            );
        }
        // The top row is the free surface: every cell unbounded.
        assert!(c[10..].iter().all(|c| c.status == CellStatus::Unbounded));
    }
}
