//! Pictures (SVG and PNG) with `plotters`: the cross-section at a height,
//! the spread versus h, and a relaxation's history. Presentation only: the
//! data come in as plain numbers (see [`crate::io::table`]); nothing here
//! touches the physics.
//!
//! Text is measured and rasterised with the DejaVu Sans font embedded in the
//! binary (`assets/fonts/`, licence beside it), so pictures look the same on
//! machines without fonts. SVG text names the generic `sans-serif` family.

pub mod chains;
pub mod colour;
pub mod cross_section;
pub mod history;
pub mod objective;
pub mod spread;

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

/// The embedded font (DejaVu Sans 2.37, Bitstream Vera licence).
pub const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The family every picture's text uses.
pub const FAMILY: &str = "sans-serif";

static REGISTER: Once = Once::new();

/// Register the embedded font with plotters (once per process).
pub fn register_font() {
    REGISTER.call_once(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| ())
            .expect("the embedded DejaVu Sans font parses");
    });
}

/// Which picture formats to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Formats {
    /// Write SVG.
    pub svg: bool,
    /// Write PNG.
    pub png: bool,
}

impl Formats {
    /// Whether any format is asked for.
    pub fn any(&self) -> bool {
        self.svg || self.png
    }
}

/// A picture rendered in the requested formats.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rendered {
    /// The SVG text, when asked for.
    pub svg: Option<String>,
    /// The PNG bytes, when asked for.
    pub png: Option<Vec<u8>>,
}

/// A picture could not be drawn or encoded.
#[derive(Debug, thiserror::Error)]
#[error("drawing {what}: {message}")]
pub struct PlotError {
    /// The picture.
    pub what: String,
    /// What went wrong.
    pub message: String,
}

/// The result of drawing on one backend.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// The backend a picture is drawn for (vector pictures can be touched up
/// after drawing, bitmaps cannot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// An SVG picture.
    Svg,
    /// A PNG bitmap.
    Png,
}

/// Something that can be drawn on any plotters backend.
pub trait Picture {
    /// What it shows (for error messages).
    fn what(&self) -> String;
    /// Size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draw on `root` (already filled white).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        target: Target,
    ) -> DrawResult<DB>;
    /// Touch up the SVG text plotters produced (default: nothing).
    fn finish_svg(&self, svg: String) -> String {
        svg
    }
}

/// Render `picture` as SVG and/or PNG.
pub fn render(picture: &impl Picture, formats: Formats) -> Result<Rendered, PlotError> {
    register_font();
    let err = |e: &dyn std::fmt::Display| PlotError {
        what: picture.what(),
        message: e.to_string(),
    };
    let (w, h) = picture.size();
    let mut out = Rendered::default();
    if formats.svg {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(&e))?;
            picture.draw(&root, Target::Svg).map_err(|e| err(&e))?;
            root.present().map_err(|e| err(&e))?;
        }
        out.svg = Some(picture.finish_svg(text));
    }
    if formats.png {
        let mut rgb = vec![255u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(&e))?;
            picture.draw(&root, Target::Png).map_err(|e| err(&e))?;
            root.present().map_err(|e| err(&e))?;
        }
        out.png = Some(encode_png(&rgb, w, h).map_err(|e| err(&e))?);
    }
    Ok(out)
}

/// PNG-encode an RGB buffer (default deflate with adaptive filters: files 5–7×
/// smaller than the fastest setting, for about 5 ms more per picture).
pub fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, image::ImageError> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Default, FilterType::Adaptive)
        .write_image(rgb, w, h, image::ColorType::Rgb8)?;
    Ok(bytes)
}

/// A text style of the embedded font.
/// The house style of a chart's mesh: tick labels at `size` pt, axis
/// titles 2 pt larger, four light grid lines between bold ones.
pub fn house_mesh<'m, 'a, 'b, X, Y, DB>(
    mesh: &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>,
    size: f64,
) -> &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
    DB: DrawingBackend,
{
    mesh.label_style(font(size))
        .axis_desc_style(font(size + 2.0))
        .max_light_lines(4)
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
}

/// Draw `chart`'s series labels at `position`, in the house style
/// (`size` px text on a white, grey-bordered box).
pub fn legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: f64,
) -> DrawResult<DB>
where
    DB: DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(font(size))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(150, 150, 150))
        .draw()
}

/// The pictures' text style at `size` px.
pub fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FAMILY, size).into_font())
}

/// A number for an axis label: few digits, no trailing noise.
pub fn tick(v: f64) -> String {
    // Axis positions computed as sums carry round-off (-1.1e-16 for 0).
    if v.abs() < 1e-9 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e7).contains(&a) {
        return format!("{v:.1e}");
    }
    let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A tick label of a log axis: powers of ten as 1e-3, others plainly.
pub fn log_tick(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-9 {
        format!("1e{}", e.round() as i32)
    } else {
        format!("{v:.1e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(-1.1e-16), "0");
        assert_eq!(tick(1.5), "1.5");
        assert_eq!(tick(2.0), "2");
        assert_eq!(tick(0.125), "0.125");
        assert_eq!(tick(-0.25), "-0.25");
        assert_eq!(tick(12345.0), "12345");
        assert_eq!(tick(120000.0), "120000");
        assert_eq!(tick(2.5e-5), "2.5e-5");
        assert_eq!(log_tick(1e-3), "1e-3");
        assert_eq!(log_tick(100.0), "1e2");
    }

    #[test]
    fn png_encoding_round_trips_the_size() {
        let rgb = vec![128u8; 4 * 3 * 3];
        let png = encode_png(&rgb, 4, 3).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // IHDR: width and height, big-endian, at bytes 16..24.
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 4);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 3);
    }
}
