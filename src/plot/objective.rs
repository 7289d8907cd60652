//! A fit's objective: the sum of squared spread residuals at every value
//! the search evaluated, with the value it settled on.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, Picture, Target, font, house_mesh, tick};

/// The objective picture of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectivePlot {
    /// The fitted key (the x axis).
    pub key: String,
    /// (value, objective in mm²) of every evaluation.
    pub points: Vec<(f64, f64)>,
    /// The fitted value and its objective.
    pub best: (f64, f64),
    /// The search range.
    pub range: (f64, f64),
}

const W: u32 = 900;
const H: u32 = 560;
const COLOUR: RGBColor = RGBColor(31, 90, 180);
const BEST: RGBColor = RGBColor(200, 40, 30);

impl Picture for ObjectivePlot {
    fn what(&self) -> String {
        format!("the objective of the fit of {}", self.key)
    }

    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> DrawResult<DB> {
        let top = self
            .points
            .iter()
            .map(|p| p.1)
            .fold(0.0, f64::max)
            .max(1e-12)
            * 1.1;
        let (lo, hi) = self.range;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Fit of {}: Σ (w − w_measured)²", self.key),
                font(18.0),
            )
            .margin(18)
            .x_label_area_size(52)
            .y_label_area_size(80)
            .build_cartesian_2d(lo..hi, 0.0..top)?;
        house_mesh(
            chart
                .configure_mesh()
                .x_desc(self.key.clone())
                .y_desc("sum of squared residuals (mm²)")
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| format!("{v:.2e}")),
            14.0,
        )
        .draw()?;
        let mut line = self.points.clone();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart.draw_series(LineSeries::new(line.clone(), COLOUR.stroke_width(1)))?;
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 4, COLOUR.filled())))?
            .label("evaluated")
            .legend(|(x, y)| Circle::new((x + 12, y), 4, COLOUR.filled()));
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                self.best,
                9,
                BEST.filled(),
            )))?
            .label(format!("fitted {} = {}", self.key, tick(self.best.0)))
            .legend(|(x, y)| TriangleMarker::new((x + 12, y), 7, BEST.filled()));
        super::legend(&mut chart, SeriesLabelPosition::UpperRight, 14.0)?;
        Ok(())
    }
}
