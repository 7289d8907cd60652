//! The tow's cross-section at one height: every filament (particle) as a
//! disk to scale on the bar, coloured by any named per-particle scalar,
//! with the spread width marked and a colour bar.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::colour::{ScalarDisplay, viridis};
use super::{DrawResult, Picture, Target, font, tick};

/// The data of one cross-section, in mm.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossSection {
    /// Centres x, mm.
    pub x_mm: Vec<f64>,
    /// Centres y, mm.
    pub y_mm: Vec<f64>,
    /// Radii, mm.
    pub radius_mm: Vec<f64>,
    /// The colouring scalar, per particle, in the column's SI unit.
    pub values: Vec<f64>,
    /// Which column `values` is.
    pub scalar: ScalarDisplay,
    /// Height h, mm.
    pub h_mm: f64,
    /// A second title line (model, solver …).
    pub subtitle: String,
    /// Principal-stress crosses (thesis fig. 4.42–4.45), one per particle
    /// or none: `(σ_1/P, σ_2/P, direction of σ_1 in rad)`, NaN to skip.
    pub crosses: Option<Vec<(f64, f64, f64)>>,
}

/// Left (y labels), bottom (x labels), top (title) and right margins, px.
const LEFT: u32 = 92;
const BOTTOM: u32 = 58;
const TOP: u32 = 62;
const RIGHT: u32 = 24;
/// Width of the colour-bar panel, px.
const BAR_PANEL: u32 = 150;

/// Geometry of the picture: data ranges and the (equal) scale of both axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// Shown x range, mm.
    pub x_range: (f64, f64),
    /// Shown y range, mm.
    pub y_range: (f64, f64),
    /// Pixels per mm on both axes.
    pub scale: f64,
    /// Size of the plot area, px.
    pub plot_px: (u32, u32),
    /// Spread edges min(x − a), max(x + a), mm.
    pub edges: (f64, f64),
    /// Top of the tow, max(y + a), mm.
    pub top_mm: f64,
}

impl CrossSection {
    /// Spread `max(x + a) − min(x − a)` of the drawn disks, mm.
    pub fn spread_mm(&self) -> f64 {
        let l = self.layout();
        l.edges.1 - l.edges.0
    }

    /// Ranges and scale: disks to scale (equal axes), the mean radius a
    /// whole number of pixels (at least 3 unless the tow would be wider
    /// than 4800 px) so the disks are drawn true.
    pub fn layout(&self) -> Layout {
        let n = self.x_mm.len();
        let (mut lo, mut hi, mut top) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for i in 0..n {
            lo = lo.min(self.x_mm[i] - self.radius_mm[i]);
            hi = hi.max(self.x_mm[i] + self.radius_mm[i]);
            top = top.max(self.y_mm[i] + self.radius_mm[i]);
        }
        if n == 0 {
            (lo, hi, top) = (-1.0, 1.0, 0.1);
        }
        let a = if n > 0 {
            self.radius_mm.iter().sum::<f64>() / n as f64
        } else {
            0.01
        };
        let centre = 0.5 * (lo + hi);
        let half = 0.5 * (hi - lo) * 1.06 + 3.0 * a;
        // About 1000 px across, but a mean radius of at least 3 px.
        let mut scale = (1000.0 / (2.0 * half)).max(3.0 / a);
        scale = (a * scale).round().max(1.0) / a;
        // A very wide tow: at most 4800 px, the radius rounded down to whole pixels.
        let max_px = 4800.0;
        if 2.0 * half * scale > max_px {
            scale = ((a * max_px / (2.0 * half)).floor().max(1.0)) / a;
        }
        let plot_w = (2.0 * half * scale).round() as u32;
        // The bar band below y = 0, room above the tow for the width mark.
        let below = 26.0 / scale;
        let above = top + 46.0 / scale;
        let mut plot_h = ((above + below) * scale).round() as u32;
        let min_h = 220;
        let y_hi = if plot_h < min_h {
            plot_h = min_h;
            min_h as f64 / scale - below
        } else {
            above
        };
        Layout {
            x_range: (centre - half, centre + half),
            y_range: (-below, y_hi),
            scale,
            plot_px: (plot_w, plot_h),
            edges: (lo, hi),
            top_mm: top,
        }
    }

    /// Value range for the colours (a degenerate range is widened).
    fn value_range(&self) -> (f64, f64, bool) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in self.values.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            return (0.0, 1.0, true);
        }
        let uniform = hi - lo <= 1e-9 * hi.abs().max(lo.abs()).max(1e-300);
        if uniform {
            let d = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
            (lo - d, hi + d, true)
        } else {
            (lo, hi, false)
        }
    }
}

impl Picture for CrossSection {
    fn what(&self) -> String {
        format!("the cross-section at h = {} mm", self.h_mm)
    }

    fn size(&self) -> (u32, u32) {
        let l = self.layout();
        (
            LEFT + l.plot_px.0 + RIGHT + BAR_PANEL,
            TOP + l.plot_px.1 + BOTTOM,
        )
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        target: Target,
    ) -> DrawResult<DB> {
        let l = self.layout();
        let (w, _) = self.size();
        let (left, right) = root.split_horizontally(w - BAR_PANEL);
        let (vmin, vmax, uniform) = self.value_range();
        let max_abs = vmin.abs().max(vmax.abs());
        let (factor, unit) = self.scalar.scaled(max_abs);
        let label = self.scalar.label(&unit);

        let spread = l.edges.1 - l.edges.0;
        left.draw(&Text::new(
            format!(
                "Cross-section on the bar at h = {} mm: {} filaments as disks to scale, coloured by {}",
                tick(self.h_mm),
                self.x_mm.len(),
                self.scalar.quantity
            ),
            (LEFT as i32, 8),
            font(17.0),
        ))?;
        left.draw(&Text::new(
            self.subtitle.clone(),
            (LEFT as i32, 32),
            font(14.0).color(&RGBColor(80, 80, 80)),
        ))?;

        let mut chart = ChartBuilder::on(&left)
            .margin_top(TOP)
            .margin_right(RIGHT)
            .x_label_area_size(BOTTOM)
            .y_label_area_size(LEFT)
            .build_cartesian_2d(l.x_range.0..l.x_range.1, l.y_range.0..l.y_range.1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x, across the bar (mm)")
            .y_desc("y, above the bar (mm)")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(font(13.0))
            .axis_desc_style(font(15.0))
            .x_labels(9)
            .y_labels(5)
            .draw()?;

        // The bar: a grey band below y = 0 with its surface line.
        chart.draw_series(std::iter::once(Rectangle::new(
            [(l.x_range.0, l.y_range.0), (l.x_range.1, 0.0)],
            RGBColor(205, 205, 205).filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(l.x_range.0, 0.0), (l.x_range.1, 0.0)],
            RGBColor(90, 90, 90).stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            "spreader bar (surface y = 0)",
            (l.x_range.0 + 8.0 / l.scale, -6.0 / l.scale),
            font(12.0).color(&RGBColor(60, 60, 60)),
        )))?;

        // The filaments: one filled disk each, radius to scale. The SVG gets
        // its outlines from a stylesheet (see `finish_svg`); the bitmap draws
        // a darker rim under a disk one pixel smaller.
        let colour = |v: f64| {
            if uniform {
                viridis(0.5)
            } else {
                viridis((v - vmin) / (vmax - vmin))
            }
        };
        let radius_px = |i: usize| (self.radius_mm[i] * l.scale).round().max(1.0) as i32;
        if target == Target::Png {
            chart.draw_series((0..self.x_mm.len()).map(|i| {
                let c = colour(self.values[i]);
                let rim = RGBColor(
                    (c.0 as f64 * 0.45) as u8,
                    (c.1 as f64 * 0.45) as u8,
                    (c.2 as f64 * 0.45) as u8,
                );
                Circle::new((self.x_mm[i], self.y_mm[i]), radius_px(i), rim.filled())
            }))?;
        }
        let inner = if target == Target::Png { 1 } else { 0 };
        chart.draw_series((0..self.x_mm.len()).map(|i| {
            let r = radius_px(i);
            let r = if r > 2 { r - inner } else { r };
            Circle::new(
                (self.x_mm[i], self.y_mm[i]),
                r,
                colour(self.values[i]).filled(),
            )
        }))?;

        // Principal stresses normalised by the pressure: two bars through
        // each centre along the principal directions, half-length |σ_i|/P
        // × 0.8 a (|σ_i| = P spans 80 % of the disk); white for
        // compression (over the viridis disks), red for tension.
        if let Some(crosses) = &self.crosses {
            for (i, &(s1, s2, angle)) in crosses.iter().enumerate() {
                if !(s1.is_finite() && s2.is_finite() && angle.is_finite()) {
                    continue;
                }
                let (x, y, a) = (self.x_mm[i], self.y_mm[i], self.radius_mm[i]);
                for (s, theta) in [(s1, angle), (s2, angle + std::f64::consts::FRAC_PI_2)] {
                    let half = (s.abs() * 0.8 * a).min(1.5 * a);
                    let (dx, dy) = (half * theta.cos(), half * theta.sin());
                    let c = if s < 0.0 {
                        RGBColor(255, 255, 255)
                    } else {
                        RGBColor(230, 20, 20)
                    };
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(x - dx, y - dy), (x + dx, y + dy)],
                        c.stroke_width(1),
                    )))?;
                }
            }
        }

        // The spread width: edges and a dimension line above the tow.
        let red = RGBColor(200, 30, 30);
        let y_dim = l.top_mm + 22.0 / l.scale;
        for x in [l.edges.0, l.edges.1] {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, 0.0), (x, y_dim + 6.0 / l.scale)],
                red.stroke_width(1),
            )))?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(l.edges.0, y_dim), (l.edges.1, y_dim)],
            red.stroke_width(2),
        )))?;
        let arrow = 7.0 / l.scale;
        for (x, s) in [(l.edges.0, 1.0), (l.edges.1, -1.0)] {
            chart.draw_series(std::iter::once(Polygon::new(
                vec![
                    (x, y_dim),
                    (x + s * arrow, y_dim + 0.5 * arrow),
                    (x + s * arrow, y_dim - 0.5 * arrow),
                ],
                red.filled(),
            )))?;
        }
        chart.draw_series(std::iter::once(Text::new(
            format!("spread w = {spread:.4} mm"),
            (0.5 * (l.edges.0 + l.edges.1), y_dim + 20.0 / l.scale),
            font(15.0)
                .color(&red)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;

        // Colour bar.
        let (_, panel_h) = right.dim_in_pixel();
        let bar_top = TOP as i32 + 14;
        let bar_bottom = (panel_h as i32 - BOTTOM as i32).max(bar_top + 60);
        right.draw(&Text::new(label.clone(), (10, TOP as i32 - 12), font(14.0)))?;
        let x0 = 12;
        let x1 = 36;
        let steps = 64;
        let span = (bar_bottom - bar_top) as f64;
        for k in 0..steps {
            let ya = bar_bottom - (span * k as f64 / steps as f64).round() as i32;
            let yb = bar_bottom - (span * (k + 1) as f64 / steps as f64).round() as i32;
            let c = if uniform {
                viridis(0.5)
            } else {
                viridis((k as f64 + 0.5) / steps as f64)
            };
            right.draw(&Rectangle::new([(x0, yb), (x1, ya)], c.filled()))?;
        }
        right.draw(&Rectangle::new(
            [(x0, bar_top), (x1, bar_bottom)],
            BLACK.stroke_width(1),
        ))?;
        if uniform {
            let v = 0.5 * (vmin + vmax) * factor;
            right.draw(&Text::new(
                format!("uniform {}", tick(v)),
                (x1 + 6, (bar_top + bar_bottom) / 2 - 7),
                font(13.0),
            ))?;
        } else {
            for k in 0..=4 {
                let f = k as f64 / 4.0;
                let y = bar_bottom - (span * f).round() as i32;
                right.draw(&PathElement::new(
                    vec![(x1, y), (x1 + 5, y)],
                    BLACK.stroke_width(1),
                ))?;
                right.draw(&Text::new(
                    tick((vmin + f * (vmax - vmin)) * factor),
                    (x1 + 8, y - 7),
                    font(13.0),
                ))?;
            }
        }
        Ok(())
    }

    fn finish_svg(&self, svg: String) -> String {
        // A thin outline on every disk so that neighbours of one colour stay
        // apart; a stylesheet overrides plotters' `stroke="none"` and keeps
        // one <circle> per filament. Scoped by a class so that inlining the
        // SVG in the report touches no other picture.
        let svg = svg.replacen("<svg ", "<svg class=\"towspread-cross-section\" ", 1);
        match svg.find('>') {
            Some(end) => {
                let mut s = String::with_capacity(svg.len() + 160);
                s.push_str(&svg[..=end]);
                s.push_str(
                    "\n<style>svg.towspread-cross-section circle { stroke: #202020; stroke-opacity: 0.55; stroke-width: 0.6px; }</style>",
                );
                s.push_str(&svg[end + 1..]);
                s
            }
            None => svg,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(n: usize, a: f64, layers: usize) -> CrossSection {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..n {
            let (col, lay) = (i / layers, i % layers);
            x.push(2.0 * a * col as f64);
            y.push(a + 2.0 * a * lay as f64);
        }
        CrossSection {
            radius_mm: vec![a; n],
            values: (0..n).map(|i| i as f64).collect(),
            scalar: ScalarDisplay::of("tension_n"),
            x_mm: x,
            y_mm: y,
            h_mm: 5.0,
            subtitle: String::new(),
            crosses: None,
        }
    }

    #[test]
    fn disks_are_to_scale_with_whole_pixel_radii() {
        // 500 and 3000 particles of a 3k tow (a = 8.56 µm, 3.5 µm), one to
        // eight layers: the mean radius is a whole number ≥ 3 of pixels.
        for (n, a, layers, min_px) in [
            (500, 8.56e-3, 8, 3.0),
            (3000, 3.495e-3, 4, 3.0),
            (3000, 3.495e-3, 3, 2.0), // 7 mm wide: capped at 4800 px
            (40, 0.03, 1, 3.0),
        ] {
            let xs = row(n, a, layers);
            let l = xs.layout();
            let r_px = a * l.scale;
            assert!(
                (r_px - r_px.round()).abs() < 1e-9 && r_px >= min_px,
                "{n}: {r_px}"
            );
            // Equal scales: the plot's pixels match both data spans.
            let sx = l.plot_px.0 as f64 / (l.x_range.1 - l.x_range.0);
            let sy = l.plot_px.1 as f64 / (l.y_range.1 - l.y_range.0);
            assert!(
                (sx / l.scale - 1.0).abs() < 2e-3,
                "{n}: {sx} vs {}",
                l.scale
            );
            assert!(
                (sy / l.scale - 1.0).abs() < 1e-2,
                "{n}: {sy} vs {}",
                l.scale
            );
            let (w, h) = xs.size();
            assert!(w <= 4800 + 400 && h >= 220, "{n}: {w} × {h}");
            // Every disk inside the plotted range.
            assert!(l.edges.0 > l.x_range.0 && l.edges.1 < l.x_range.1);
            assert!(l.top_mm < l.y_range.1);
            assert!((xs.spread_mm() - 2.0 * a * (n.div_ceil(layers)) as f64).abs() < 1e-9);
        }
    }
}
