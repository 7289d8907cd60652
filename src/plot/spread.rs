//! Spread versus height h for a run: the model, Wilson's curve
//! `w = (12 A h)^(1/3)` and, when given, measured points with error bars.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, Picture, Target, font, house_mesh, tick};
use crate::wilson;

/// A measured point: h, mean spread and standard deviation (NaN: unknown), mm.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredPoint {
    /// Height h, mm.
    pub h_mm: f64,
    /// Mean measured spread, mm.
    pub spread_mm: f64,
    /// Standard deviation, mm (NaN: unknown).
    pub sd_mm: f64,
}

/// The spread-against-height picture: the model, Wilson's formula and any measurements.
#[derive(Clone, Debug, PartialEq)]
pub struct SpreadPlot {
    /// (h, w, w95) of the run (an ensemble: the members' means), mm.
    pub model: Vec<(f64, f64, f64)>,
    /// An ensemble's standard deviation of w per point of `model`, mm
    /// (drawn as ± 1 sd error bars; empty for a single run).
    pub model_sd: Vec<f64>,
    /// An ensemble's members, (h, w) each, mm (faint points).
    pub members: Vec<(f64, f64)>,
    /// Legend text of the model series ("DEM, FIRE, 500 particles").
    pub model_label: String,
    /// Tow cross-section A for Wilson's curve, mm².
    pub area_mm2: f64,
    /// Measured points.
    pub measured: Vec<MeasuredPoint>,
    /// Legend text of the measured series.
    pub measured_label: String,
    /// Picture title.
    pub title: String,
}

const W: u32 = 900;
const H: u32 = 600;

/// Colours of the three series.
pub const MODEL_COLOUR: RGBColor = RGBColor(31, 90, 180);
/// Colour of Wilson's curve.
pub const WILSON_COLOUR: RGBColor = RGBColor(110, 110, 110);
/// Colour of the measured points.
pub const MEASURED_COLOUR: RGBColor = RGBColor(200, 40, 30);

impl SpreadPlot {
    fn ranges(&self) -> (f64, f64) {
        let mut h_max: f64 = 0.0;
        let mut w_max: f64 = 0.0;
        for &(h, w, _) in &self.model {
            h_max = h_max.max(h);
            w_max = w_max.max(w);
        }
        for (&(_, w, _), sd) in self.model.iter().zip(&self.model_sd) {
            w_max = w_max.max(w + sd);
        }
        for &(_, w) in &self.members {
            w_max = w_max.max(w);
        }
        for m in &self.measured {
            h_max = h_max.max(m.h_mm);
            let sd = if m.sd_mm.is_finite() { m.sd_mm } else { 0.0 };
            w_max = w_max.max(m.spread_mm + sd);
        }
        let h_max = if h_max > 0.0 { h_max * 1.08 } else { 1.0 };
        let w_max = w_max.max(wilson::spread_width(self.area_mm2, h_max));
        (h_max, w_max * 1.12)
    }
}

impl Picture for SpreadPlot {
    fn what(&self) -> String {
        "the spread versus h".into()
    }

    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> DrawResult<DB> {
        let (h_max, w_max) = self.ranges();
        let mut chart = ChartBuilder::on(root)
            .caption(self.title.clone(), font(18.0))
            .margin(18)
            .x_label_area_size(52)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..h_max, 0.0..w_max)?;
        house_mesh(
            chart
                .configure_mesh()
                .x_desc("height h (mm)")
                .y_desc("spread width w (mm)")
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v)),
            14.0,
        )
        .draw()?;

        // Wilson's curve.
        let a = self.area_mm2;
        let curve: Vec<(f64, f64)> = (0..=200)
            .map(|k| {
                let h = h_max * k as f64 / 200.0;
                (h, wilson::spread_width(a, h))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(curve, WILSON_COLOUR.stroke_width(2)))?
            .label(format!("Wilson w = (12 A h)^(1/3), A = {} mm²", tick(a)))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], WILSON_COLOUR.stroke_width(2))
            });

        // An ensemble's members, faint, under its mean.
        if !self.members.is_empty() {
            let faint = MODEL_COLOUR.mix(0.3);
            chart
                .draw_series(
                    self.members
                        .iter()
                        .map(|&p| Circle::new(p, 3, faint.filled())),
                )?
                .label("one seed of the ensemble")
                .legend(move |(x, y)| Circle::new((x + 12, y), 3, faint.filled()));
        }
        // An ensemble's ± 1 sd about its mean.
        let cap = h_max / 120.0;
        for (&(h, w, _), &sd) in self.model.iter().zip(&self.model_sd) {
            if sd > 0.0 {
                let bar = MODEL_COLOUR.stroke_width(2);
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(h, w - sd), (h, w + sd)],
                    bar,
                )))?;
                for y in [w - sd, w + sd] {
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(h - cap, y), (h + cap, y)],
                        bar,
                    )))?;
                }
            }
        }
        // The model: w and the 95 % width.
        if !self.model.is_empty() {
            let line: Vec<(f64, f64)> = self.model.iter().map(|&(h, w, _)| (h, w)).collect();
            chart
                .draw_series(LineSeries::new(line.clone(), MODEL_COLOUR.stroke_width(2)))?
                .label(self.model_label.clone())
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], MODEL_COLOUR.stroke_width(2))
                });
            chart.draw_series(
                line.iter()
                    .map(|&p| Circle::new(p, 5, MODEL_COLOUR.filled())),
            )?;
            let light = RGBColor(120, 160, 225);
            chart
                .draw_series(LineSeries::new(
                    self.model.iter().map(|&(h, _, w95)| (h, w95)),
                    light.stroke_width(1),
                ))?
                .label("model, width holding 95 % of the filaments")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], light.stroke_width(1))
                });
        }

        // Measurements with error bars (± one standard deviation).
        if !self.measured.is_empty() {
            let c = MEASURED_COLOUR;
            for m in &self.measured {
                if m.sd_mm.is_finite() && m.sd_mm > 0.0 {
                    let (lo, hi) = (m.spread_mm - m.sd_mm, m.spread_mm + m.sd_mm);
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(m.h_mm, lo), (m.h_mm, hi)],
                        c.stroke_width(2),
                    )))?;
                    for y in [lo, hi] {
                        chart.draw_series(std::iter::once(PathElement::new(
                            vec![(m.h_mm - cap, y), (m.h_mm + cap, y)],
                            c.stroke_width(2),
                        )))?;
                    }
                }
            }
            chart
                .draw_series(
                    self.measured
                        .iter()
                        .map(|m| TriangleMarker::new((m.h_mm, m.spread_mm), 8, c.filled())),
                )?
                .label(self.measured_label.clone())
                .legend(move |(x, y)| TriangleMarker::new((x + 12, y), 7, c.filled()));
        }

        super::legend(&mut chart, SeriesLabelPosition::LowerRight, 14.0)?;
        Ok(())
    }
}
