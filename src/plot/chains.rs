//! The chain model's pictures at one height: the spread and depth of the
//! tow along z from side bar to side bar, and the top view of every chain
//! over the bar (lateral position against z).

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::history::SPREAD_COLOUR;
use super::{DrawResult, Picture, Target, font, house_mesh, tick};

const W: u32 = 900;
const H: u32 = 560;
/// Colour of the depth curve and the chains of the top view.
const DEPTH_COLOUR: RGBColor = RGBColor(200, 80, 20);
const BAR_COLOUR: RGBColor = RGBColor(120, 120, 120);

/// The spread (and depth) of the tow against z.
#[derive(Clone, Debug, PartialEq)]
pub struct SpreadAlongZ {
    /// (z, spread, depth), mm.
    pub points: Vec<(f64, f64, f64)>,
    /// Height h, mm.
    pub h_mm: f64,
    /// Every bar's contact along z, mm: from where the tow meets it to
    /// where it leaves (the thesis's bar: ± R sin β).
    pub bars_mm: Vec<(f64, f64)>,
    /// The 2D model's spread at this height, when it ran, mm.
    pub tow2d_mm: Option<f64>,
}

/// Every chain seen from above: its lateral position x against z.
#[derive(Clone, Debug, PartialEq)]
pub struct TopView {
    /// One line of (z, x) per chain, mm.
    pub chains: Vec<Vec<(f64, f64)>>,
    /// Height h, mm.
    pub h_mm: f64,
    /// Every bar's contact along z, mm ([`SpreadAlongZ::bars_mm`]).
    pub bars_mm: Vec<(f64, f64)>,
    /// The z range shown, ± this, mm.
    pub half_length_mm: f64,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-3);
    (lo - pad, hi + pad)
}

/// A chart with z across and lengths up, in mm.
type ZChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A titled picture's body, below its title line.
fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: String,
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (head, body) = root.split_vertically(40);
    head.draw(&Text::new(title, (20, 12), font(18.0)))?;
    Ok(body)
}

/// A chart against z over `body`, its axes drawn and the bars' contacts
/// shaded.
fn z_chart<'a, DB: DrawingBackend>(
    body: &'a DrawingArea<DB, Shift>,
    (z_lo, z_hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
    y_desc: &str,
    bars: &[(f64, f64)],
) -> Result<ZChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(body)
        .margin(14)
        .margin_right(24)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(z_lo..z_hi, y_lo..y_hi)?;
    house_mesh(
        chart
            .configure_mesh()
            .x_desc("z along the tow (mm), 0 midway between the notches")
            .y_desc(y_desc)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v)),
        13.0,
    )
    .draw()?;
    for &bar in bars {
        draw_bar(&mut chart, bar, (y_lo, y_hi))?;
    }
    Ok(chart)
}

/// A bar's contact: a grey band between its tangent points.
fn draw_bar<DB: DrawingBackend>(
    chart: &mut ZChart<DB>,
    (from, to): (f64, f64),
    (lo, hi): (f64, f64),
) -> DrawResult<DB> {
    chart.draw_series(std::iter::once(Rectangle::new(
        [(from, lo), (to, hi)],
        BAR_COLOUR.mix(0.15).filled(),
    )))?;
    Ok(())
}

impl Picture for SpreadAlongZ {
    fn what(&self) -> String {
        format!("the spread along z at h = {} mm", self.h_mm)
    }

    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _: Target) -> DrawResult<DB> {
        let body = titled(
            root,
            format!(
                "Chains at h = {} mm: spread and depth along the tow (bars in grey)",
                tick(self.h_mm)
            ),
        )?;
        let z = range(self.points.iter().map(|p| p.0));
        let (y_lo, y_hi) = range(
            self.points
                .iter()
                .flat_map(|p| [p.1, p.2])
                .chain(self.tow2d_mm),
        );
        let mut chart = z_chart(&body, z, (y_lo.min(0.0), y_hi), "width (mm)", &self.bars_mm)?;
        chart
            .draw_series(LineSeries::new(
                self.points.iter().map(|p| (p.0, p.1)),
                SPREAD_COLOUR.stroke_width(2),
            ))?
            .label("spread")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], SPREAD_COLOUR.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(
                self.points.iter().map(|p| (p.0, p.2)),
                DEPTH_COLOUR.stroke_width(2),
            ))?
            .label("depth")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], DEPTH_COLOUR.stroke_width(2))
            });
        if let Some(w) = self.tow2d_mm {
            chart
                .draw_series(std::iter::once(Circle::new((0.0, w), 5, BLACK.filled())))?
                .label(format!("2D model at the top: {w:.3} mm"))
                .legend(|(x, y)| Circle::new((x + 12, y), 4, BLACK.filled()));
        }
        super::legend(&mut chart, SeriesLabelPosition::UpperRight, 13.0)?;
        Ok(())
    }
}

impl Picture for TopView {
    fn what(&self) -> String {
        format!("the top view at h = {} mm", self.h_mm)
    }

    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _: Target) -> DrawResult<DB> {
        let body = titled(
            root,
            format!(
                "Chains at h = {} mm seen from above ({} chains, bars in grey)",
                tick(self.h_mm),
                self.chains.len()
            ),
        )?;
        let half = self.half_length_mm;
        let inside = |p: &&(f64, f64)| p.0.abs() <= half;
        let x = range(self.chains.iter().flatten().filter(inside).map(|p| p.1));
        let mut chart = z_chart(
            &body,
            (-half, half),
            x,
            "lateral position x (mm)",
            &self.bars_mm,
        )?;
        for line in &self.chains {
            // The chain clipped to the window (with its first point outside).
            let shown: Vec<(f64, f64)> = line
                .windows(2)
                .filter(|w| w[0].0.abs() <= half || w[1].0.abs() <= half)
                .flat_map(|w| [w[0], w[1]])
                .collect();
            chart.draw_series(LineSeries::new(
                shown,
                DEPTH_COLOUR.mix(0.6).stroke_width(1),
            ))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::{Formats, render};

    #[test]
    fn both_pictures_render() {
        let formats = Formats {
            svg: true,
            png: true,
        };
        let spread = SpreadAlongZ {
            points: vec![(-90.0, 0.5, 0.4), (0.0, 1.7, 0.1), (90.0, 0.5, 0.4)],
            h_mm: 10.0,
            bars_mm: vec![(-0.6, 0.6)],
            tow2d_mm: Some(1.76),
        };
        let r = render(&spread, formats).unwrap();
        assert!(r.svg.unwrap().contains("2D model at the top: 1.760 mm"));
        assert!(r.png.is_some_and(|p| p.len() > 1000));
        let top = TopView {
            chains: vec![vec![(-90.0, 0.0), (0.0, -0.8), (90.0, 0.0)]; 3],
            h_mm: 10.0,
            bars_mm: vec![(-0.6, 0.6)],
            half_length_mm: 10.0,
        };
        let r = render(&top, formats).unwrap();
        assert!(r.svg.unwrap().contains("3 chains"));
    }
}
