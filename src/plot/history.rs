//! A relaxation's history at one height (thesis fig. 4.7): the spread per
//! iteration above, the stopping measures (residual force, energy ratio)
//! on a log scale below, with the tolerance that stopped the solver.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, Picture, Target, font, house_mesh, log_tick, tick};
use crate::io::table::HistoryRow;

/// A stopping measure of the history: how to read it, its legend, its colour.
type Measure = (fn(&HistoryRow) -> f64, &'static str, RGBColor);

/// The history picture of one height: spread and stopping measure against iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct HistoryPlot {
    /// The rows of `history.csv`.
    pub rows: Vec<HistoryRow>,
    /// Height h, mm.
    pub h_mm: f64,
    /// "fire" or "damped".
    pub solver: String,
    /// The stopping tolerance and what it applies to ("residual" or "energy ratio").
    pub tolerance: Option<(f64, &'static str)>,
}

const W: u32 = 900;
const H: u32 = 680;
/// Colour of the spread curve.
pub const SPREAD_COLOUR: RGBColor = RGBColor(31, 90, 180);
/// Colour of the residual curve.
pub const RESIDUAL_COLOUR: RGBColor = RGBColor(200, 80, 20);
/// Colour of the energy-ratio curve.
pub const ENERGY_COLOUR: RGBColor = RGBColor(40, 140, 70);

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl Picture for HistoryPlot {
    fn what(&self) -> String {
        format!("the solver history at h = {} mm", self.h_mm)
    }

    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> DrawResult<DB> {
        let title = format!(
            "Relaxation at h = {} mm (solver {}, {} history points)",
            tick(self.h_mm),
            self.solver,
            self.rows.len()
        );
        let (head, body) = root.split_vertically(40);
        head.draw(&Text::new(title, (20, 12), font(18.0)))?;
        let (upper, lower) = body.split_vertically((H - 40) / 2);

        let it_max = self.rows.iter().map(|r| r.iteration).fold(1.0, f64::max);
        let (mut w_lo, mut w_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for r in self.rows.iter().filter(|r| r.spread_mm.is_finite()) {
            w_lo = w_lo.min(r.spread_mm);
            w_hi = w_hi.max(r.spread_mm);
        }
        if !w_lo.is_finite() {
            (w_lo, w_hi) = (0.0, 1.0);
        }
        let pad = ((w_hi - w_lo) * 0.08).max(1e-3 * w_hi.abs().max(1e-3));
        let mut top = ChartBuilder::on(&upper)
            .margin(14)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..it_max, (w_lo - pad)..(w_hi + pad))?;
        house_mesh(
            top.configure_mesh()
                .x_desc("iteration")
                .y_desc("spread w (mm)")
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v)),
            13.0,
        )
        .draw()?;

        top.draw_series(LineSeries::new(
            self.rows
                .iter()
                .filter(|r| r.spread_mm.is_finite())
                .map(|r| (r.iteration, r.spread_mm)),
            SPREAD_COLOUR.stroke_width(2),
        ))?
        .label("spread w")
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 24, y)], SPREAD_COLOUR.stroke_width(2))
        });
        super::legend(&mut top, SeriesLabelPosition::LowerRight, 13.0)?;

        // Log axis over every positive residual / energy ratio and the tolerance.
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut see = |v: f64| {
            if positive(v) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        };
        for r in &self.rows {
            see(r.residual);
            see(r.energy_ratio);
        }
        if let Some((t, _)) = self.tolerance {
            see(t);
        }
        if !lo.is_finite() {
            (lo, hi) = (1e-6, 1.0);
        }
        // Whole decades, with room below the lowest value (the tolerance).
        let (lo, hi) = (
            10f64.powf((lo.log10() - 0.3).floor()),
            10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)),
        );
        let mut bottom = ChartBuilder::on(&lower)
            .margin(14)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..it_max, (lo..hi).log_scale())?;
        house_mesh(
            bottom
                .configure_mesh()
                .x_desc("iteration")
                .y_desc("stopping measure (log)")
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| log_tick(*v)),
            13.0,
        )
        .draw()?;

        let measures: [Measure; 2] = [
            (
                |r| r.residual,
                "residual: max |F_i| / mean external load",
                RESIDUAL_COLOUR,
            ),
            (
                |r| r.energy_ratio,
                "energy ratio E_kin / E_pot",
                ENERGY_COLOUR,
            ),
        ];
        for (value, label, colour) in measures {
            let points: Vec<(f64, f64)> = self
                .rows
                .iter()
                .filter(|r| positive(value(r)))
                .map(|r| (r.iteration, value(r)))
                .collect();
            if !points.is_empty() {
                bottom
                    .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
                    .label(label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                    });
            }
        }
        if let Some((t, what)) = self.tolerance {
            let grey = RGBColor(90, 90, 90);
            bottom
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, t), (it_max, t)],
                    8,
                    5,
                    grey.stroke_width(1),
                ))?
                .label(format!("tolerance on the {what}: {}", log_tick(t)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], grey.stroke_width(1))
                });
        }
        super::legend(&mut bottom, SeriesLabelPosition::UpperRight, 13.0)?;
        Ok(())
    }
}
