//! Line charts as PNG and SVG (plotters), with titles, axis labels and units.
//! The font (DejaVu Sans) is embedded so figures look the same on every machine.

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

mod chart;
mod heatmap;
mod series;
#[cfg(test)]
mod tests;
mod ticks;

pub use chart::{Chart, Panels};
pub use heatmap::{GridChart, HeatMap};
pub use series::{Series, Style};
#[allow(clippy::wildcard_imports)]
use {heatmap::*, ticks::*};

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Something drawable on any plotters backend, saved as PNG and SVG by [`save_figure`].
trait Figure {
    /// Pixel size of the image.
    fn size(&self) -> (u32, u32);
    /// Draws onto `root`.
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// A drawing error as one sentence: the OS or encoder reason of a backend failure (a full
/// disk says so), not Rust's debug text. The caller names the file.
fn drawing_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    use plotters::prelude::DrawingAreaErrorKind as Area;
    use plotters_backend::DrawingErrorKind as Backend;
    match e {
        Area::BackendError(Backend::DrawingError(inner)) => anyhow!("{inner}"),
        Area::BackendError(Backend::FontError(font)) => anyhow!("font error: {font}"),
        other => anyhow!("{other}"),
    }
}

/// Writes `<stem>.png` and `<stem>.svg` of `figure` in `dir`. Both are drawn in memory and
/// written with one call each, so a failure (a full disk) is reported with the file and the
/// OS reason.
fn save_figure(figure: &impl Figure, dir: &Path, stem: &str) -> Result<()> {
    register_font();
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let (w, h) = figure.size();
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    figure
        .draw(BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area())
        .with_context(|| format!("cannot draw the figure {}", png.display()))?;
    let mut encoded = Vec::new();
    {
        let mut encoder = ::png::Encoder::new(&mut encoded, w, h);
        encoder.set_color(::png::ColorType::Rgb);
        encoder.set_depth(::png::BitDepth::Eight);
        // line art: per-row filters make it several times smaller
        encoder.set_compression(::png::Compression::Default);
        encoder.set_adaptive_filter(::png::AdaptiveFilterType::Adaptive);
        encoder
            .write_header()
            .and_then(|mut writer| writer.write_image_data(&rgb))
            .with_context(|| format!("cannot encode the figure {}", png.display()))?;
    }
    std::fs::write(&png, encoded)
        .with_context(|| format!("cannot write the figure {}", png.display()))?;
    let mut text = String::new();
    figure
        .draw(SVGBackend::with_string(&mut text, (w, h)).into_drawing_area())
        .with_context(|| format!("cannot draw the figure {}", svg.display()))?;
    std::fs::write(&svg, text)
        .with_context(|| format!("cannot write the figure {}", svg.display()))?;
    Ok(())
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];

/// Reference lines and bands: grey and light, under the data.
const REFERENCE: RGBColor = RGBColor(90, 90, 90);
const BAND: RGBColor = RGBColor(225, 238, 225);
const FAILED: RGBColor = RGBColor(170, 0, 0);

const SIZE: (u32, u32) = (960, 640);

/// Height of the strip of failed runs below the data, as a share of the data's y span.
const FAILED_STRIP: f64 = 0.12;

/// One legend entry: how to draw its swatch.
enum Swatch {
    Line(RGBColor),
    Marker(RGBColor),
    Dot(RGBColor),
    Band(RGBColor),
    Cross,
}

/// Draws a legend strip: entries left to right, wrapping to a second row when needed.
/// Returns an error only from the backend.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Swatch, String)],
    left: i32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = drawing_error::<DB::ErrorType>;
    let (w, _) = area.dim_in_pixel();
    let font: TextStyle = ("sans-serif", 14).into_font().into();
    let (mut x, mut y) = (left, 10);
    for (swatch, label) in entries {
        let text_w = area
            .estimate_text_size(label, &font)
            .map(|(w, _)| w as i32)
            .unwrap_or(8 * label.len() as i32);
        let need = 30 + text_w + 22;
        if x + need > w as i32 - 10 && x > left {
            x = left;
            y += 20;
        }
        match swatch {
            Swatch::Line(c) => area
                .draw(&PathElement::new(
                    vec![(x, y), (x + 24, y)],
                    c.stroke_width(3),
                ))
                .map_err(err)?,
            Swatch::Marker(c) => {
                area.draw(&PathElement::new(
                    vec![(x, y), (x + 24, y)],
                    c.stroke_width(2),
                ))
                .map_err(err)?;
                area.draw(&Circle::new((x + 12, y), 4, c.filled()))
                    .map_err(err)?;
            }
            Swatch::Dot(c) => area
                .draw(&Circle::new((x + 12, y), 5, c.filled()))
                .map_err(err)?,
            Swatch::Band(c) => area
                .draw(&Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.filled()))
                .map_err(err)?,
            Swatch::Cross => area
                .draw(&Cross::new((x + 12, y), 5, FAILED.stroke_width(2)))
                .map_err(err)?,
        }
        area.draw(&Text::new(label.as_str(), (x + 30, y - 8), font.clone()))
            .map_err(err)?;
        x += need;
    }
    Ok(())
}
