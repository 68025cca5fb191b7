//! Line charts as PNG and SVG (plotters), with titles, axis labels and units.
//! The font (DejaVu Sans) is embedded so figures look the same on every machine.

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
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

/// One line of a chart.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points `(x, y)`; a non-finite `y` is a gap (the line breaks there).
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
        }
    }
}

/// A chart: title, axis labels (with units), series, and what to read them against:
/// reference lines and bands (limits, the dead zone), failed points, path markers.
///
/// The style every figure follows: the legend sits in a strip between the title and the
/// plot, never over the data; a line breaks where its data does (a failed run is a gap
/// with a cross on the axis and its reason in the legend); sampled curves carry markers;
/// paths are drawn to scale with a start dot and a direction arrow; the y axis starts at 0
/// when asked (`y_from_zero`), otherwise it is the data's range and the title says "zoomed"
/// if that range is under 1% of the values.
pub struct Chart {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Same scale on both axes (paths in the x-y plane), with start and direction markers.
    pub equal_aspect: bool,
    markers: bool,
    lines: bool,
    from_zero: bool,
    hlines: Vec<(String, f64)>,
    bands: Vec<(String, f64, f64)>,
    failed: Vec<(f64, String)>,
    colour_offset: usize,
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

/// Tick labels for an axis range: as many decimals as the range needs, never "-0".
struct Ticks {
    decimals: usize,
}

impl Ticks {
    fn new(lo: f64, hi: f64) -> Self {
        let step = ((hi - lo) / 8.0).abs().max(1e-12);
        Self {
            decimals: (-step.log10().floor()).clamp(0.0, 9.0) as usize,
        }
    }

    fn label(&self, v: f64) -> String {
        let text = format!("{v:.*}", self.decimals);
        if text
            .trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            // -0.00 is 0
            text.trim_start_matches('-').to_string()
        } else {
            text
        }
    }
}

/// The contiguous runs of finite points of a series (a gap breaks the line).
fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            if let Some(s) = out.last_mut() {
                s.push((x, y));
            }
        } else if out.last().is_some_and(|s| !s.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

impl Chart {
    /// A chart with no series yet.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            equal_aspect: false,
            markers: false,
            lines: true,
            from_zero: false,
            hlines: Vec::new(),
            bands: Vec::new(),
            failed: Vec::new(),
            colour_offset: 0,
        }
    }

    /// Adds a series.
    pub fn line(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }

    /// Same scale on both axes, start dot and direction arrow on each path.
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }

    /// A marker on every point (sampled curves: sweeps, studies).
    pub fn markers(mut self) -> Self {
        self.markers = true;
        self
    }

    /// Markers and no lines: a strip chart of independent runs or categories, which a line
    /// would wrongly join.
    pub fn points_only(mut self) -> Self {
        self.markers = true;
        self.lines = false;
        self
    }

    /// The y axis includes 0 (metrics that are sizes).
    pub fn y_from_zero(mut self) -> Self {
        self.from_zero = true;
        self
    }

    /// A labelled horizontal reference line at `y` (a limit).
    pub fn hline(mut self, label: impl Into<String>, y: f64) -> Self {
        self.hlines.push((label.into(), y));
        self
    }

    /// A labelled horizontal band from `y0` to `y1` (a tunnel, a tolerance).
    pub fn band(mut self, label: impl Into<String>, y0: f64, y1: f64) -> Self {
        self.bands.push((label.into(), y0, y1));
        self
    }

    /// A failed point at `x`: a cross on the axis, its reason in the legend.
    pub fn failed(mut self, x: f64, why: &str) -> Self {
        self.failed.push((x, why.to_string()));
        self
    }

    /// Starts the colours at the `n`-th of the palette (a panel of a figure whose other
    /// panels used the first ones).
    pub fn colours_from(mut self, n: usize) -> Self {
        self.colour_offset = n;
        self
    }

    fn colour(&self, i: usize) -> RGBColor {
        COLORS[(i + self.colour_offset) % COLORS.len()]
    }

    fn ranges(&self, plot_px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
        let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
        let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for &(x, y) in s
                .points
                .iter()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
            {
                xr = (xr.0.min(x), xr.1.max(x));
                yr = (yr.0.min(y), yr.1.max(y));
            }
        }
        for &(x, _) in &self.failed {
            xr = (xr.0.min(x), xr.1.max(x));
        }
        for &(_, y) in &self.hlines {
            yr = (yr.0.min(y), yr.1.max(y));
        }
        for &(_, a, b) in &self.bands {
            yr = (yr.0.min(a.min(b)), yr.1.max(a.max(b)));
        }
        if self.from_zero && yr.0.is_finite() {
            yr = (yr.0.min(0.0), yr.1.max(0.0));
        }
        let pad = |r: (f64, f64), low: bool| {
            if !r.0.is_finite() {
                return (0.0, 1.0);
            }
            let span = (r.1 - r.0).max(1e-9 * (1.0 + r.0.abs()));
            // an axis from zero starts at zero
            let lo = if low && r.0 == 0.0 {
                0.0
            } else {
                r.0 - 0.05 * span
            };
            (lo, r.1 + 0.05 * span)
        };
        let (mut xr, mut yr) = (pad(xr, false), pad(yr, self.from_zero));
        if self.equal_aspect {
            let px = plot_px.0 / plot_px.1;
            let (w, h) = (xr.1 - xr.0, yr.1 - yr.0);
            if w / h < px {
                let grow = (h * px - w) / 2.0;
                xr = (xr.0 - grow, xr.1 + grow);
            } else {
                let grow = (w / px - h) / 2.0;
                yr = (yr.0 - grow, yr.1 + grow);
            }
        }
        (xr, yr)
    }

    /// Whether the y range is under 1% of the values' size (a zoomed axis).
    fn zoomed(&self) -> bool {
        if self.from_zero || self.equal_aspect {
            return false;
        }
        let ys: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|y| y.is_finite())
            .collect();
        let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        ys.len() > 1 && hi > lo && (hi - lo) < 0.01 * hi.abs().max(lo.abs())
    }

    fn legend(&self) -> Vec<(Swatch, String)> {
        let mut e: Vec<(Swatch, String)> = Vec::new();
        for (i, s) in self.series.iter().enumerate() {
            if s.label.is_empty() || s.points.is_empty() {
                continue;
            }
            let c = self.colour(i);
            e.push((
                if !self.lines {
                    Swatch::Dot(c)
                } else if self.markers {
                    Swatch::Marker(c)
                } else {
                    Swatch::Line(c)
                },
                s.label.clone(),
            ));
        }
        if self.equal_aspect && !self.series.is_empty() {
            e.push((
                Swatch::Marker(REFERENCE),
                "dot: start; arrow: direction".into(),
            ));
        }
        for (label, _, _) in &self.bands {
            e.push((Swatch::Band(BAND), label.clone()));
        }
        for (label, _) in &self.hlines {
            e.push((Swatch::Line(REFERENCE), label.clone()));
        }
        // one entry per reason, with every x it struck
        let mut reasons: Vec<(&str, Vec<f64>)> = Vec::new();
        for (x, why) in &self.failed {
            match reasons.iter_mut().find(|(w, _)| *w == why.as_str()) {
                Some((_, xs)) => xs.push(*x),
                None => reasons.push((why, vec![*x])),
            }
        }
        for (why, xs) in reasons {
            let mut at: Vec<String> = xs
                .iter()
                .take(4)
                .map(|x| cdpr_core::math::Short(*x).to_string())
                .collect();
            if xs.len() > 4 {
                at.push(format!("and {} more", xs.len() - 4));
            }
            e.push((Swatch::Cross, format!("failed at {}: {why}", at.join(", "))));
        }
        e
    }

    /// Height (px) of the legend strip for `width`.
    fn legend_height(&self, width: u32) -> u32 {
        let chars: usize = self.legend().iter().map(|(_, l)| l.len() + 7).sum();
        let rows = (chars as u32 * 8).div_ceil(width.saturating_sub(100).max(200));
        20 * rows.max(1) + 8
    }

    /// Draws the chart into `area`: title, legend strip, plot.
    fn draw_on<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        title_size: u32,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        let title = if self.zoomed() {
            format!("{} (y axis zoomed)", self.title)
        } else {
            self.title.clone()
        };
        let size = fitting_font(&title, area.dim_in_pixel().0, title_size);
        let body = area.titled(&title, ("sans-serif", size)).map_err(err)?;
        let (w, _) = body.dim_in_pixel();
        let (legend, plot) = body.split_vertically(self.legend_height(w));
        draw_legend(&legend, &self.legend(), 90)?;
        let build = |x: (f64, f64), y: (f64, f64)| {
            ChartBuilder::on(&plot)
                .margin_left(12)
                .margin_right(24)
                .margin_top(6)
                .margin_bottom(6)
                .x_label_area_size(46)
                .y_label_area_size(86)
                .build_cartesian_2d(x.0..x.1, y.0..y.1)
        };
        // building draws nothing: the first build measures the plot area in pixels, so an
        // equal-aspect chart is exactly to scale
        let probe = build((0.0, 1.0), (0.0, 1.0)).map_err(err)?;
        let (pw, ph) = probe.plotting_area().dim_in_pixel();
        let ((x0, x1), (y0, y1)) = self.ranges((pw.max(1) as f64, ph.max(1) as f64));
        let mut chart = build((x0, x1), (y0, y1)).map_err(err)?;
        let (xt, yt) = (Ticks::new(x0, x1), Ticks::new(y0, y1));
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            // about one label per 45 px of height, per 90 px of width
            .y_labels((ph as usize / 45).clamp(3, 10))
            .x_labels((pw as usize / 90).clamp(3, 12))
            .x_label_formatter(&|v| xt.label(*v))
            .y_label_formatter(&|v| yt.label(*v))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(err)?;
        for (_, a, b) in &self.bands {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, a.min(*b)), (x1, a.max(*b))],
                    BAND.mix(0.8).filled(),
                )))
                .map_err(err)?;
        }
        for (_, y) in &self.hlines {
            chart
                .draw_series(DashedLineSeries::new(
                    [(x0, *y), (x1, *y)],
                    8,
                    5,
                    REFERENCE.stroke_width(2),
                ))
                .map_err(err)?;
        }
        for (i, s) in self.series.iter().enumerate() {
            let color = self.colour(i);
            for seg in segments(&s.points) {
                if self.lines {
                    chart
                        .draw_series(LineSeries::new(seg.iter().copied(), color.stroke_width(2)))
                        .map_err(err)?;
                }
                if self.markers {
                    chart
                        .draw_series(seg.iter().map(|&p| Circle::new(p, 4, color.filled())))
                        .map_err(err)?;
                }
            }
            if self.equal_aspect {
                self.path_markers(&mut chart, &s.points, color, (x1 - x0, y1 - y0))?;
            }
        }
        for (x, _) in &self.failed {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (*x, y0 + 0.02 * (y1 - y0)),
                    7,
                    FAILED.stroke_width(3),
                )))
                .map_err(err)?;
        }
        Ok(())
    }

    /// A dot at a path's start and an arrowhead an eighth of the way along it.
    fn path_markers<DB: DrawingBackend, CT>(
        &self,
        chart: &mut ChartContext<'_, DB, CT>,
        points: &[(f64, f64)],
        color: RGBColor,
        span: (f64, f64),
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
        CT: plotters::coord::CoordTranslate<From = (f64, f64)>,
    {
        let err = drawing_error::<DB::ErrorType>;
        let pts: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if pts.len() < 10 {
            return Ok(());
        }
        chart
            .plotting_area()
            .draw(&Circle::new(pts[0], 6, color.filled()))
            .map_err(err)?;
        let k = pts.len() / 8;
        let (tip, back) = (pts[k], pts[k.saturating_sub(pts.len() / 50)]);
        let (dx, dy) = (tip.0 - back.0, tip.1 - back.1);
        let n = (dx * dx + dy * dy).sqrt();
        if n > 0.0 {
            let size = 0.022 * span.0.max(span.1);
            let (ux, uy) = (dx / n, dy / n);
            let base = (tip.0 - size * ux, tip.1 - size * uy);
            let wing = 0.45 * size;
            chart
                .plotting_area()
                .draw(&Polygon::new(
                    vec![
                        tip,
                        (base.0 - wing * uy, base.1 + wing * ux),
                        (base.0 + wing * uy, base.1 - wing * ux),
                    ],
                    color.filled(),
                ))
                .map_err(err)?;
        }
        Ok(())
    }
}

impl Figure for Chart {
    fn size(&self) -> (u32, u32) {
        if self.equal_aspect {
            (SIZE.0, self.scaled_height(SIZE.0))
        } else {
            SIZE
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        root.fill(&WHITE).map_err(err)?;
        let inner = root.margin(12, 8, 8, 8);
        self.draw_on(&inner, 22)?;
        root.present().map_err(err)?;
        Ok(())
    }
}

impl Chart {
    /// Writes `<stem>.png` and `<stem>.svg` in `dir`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<()> {
        save_figure(self, dir, stem)
    }

    /// For a path: the height (px) at `width` that shows the data to scale without empty
    /// bands (between 300 and 900 px).
    fn scaled_height(&self, width: u32) -> u32 {
        let (mut w, mut h) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let (mut x0, mut y0) = (f64::INFINITY, f64::INFINITY);
        for &(x, y) in self.series.iter().flat_map(|s| s.points.iter()) {
            if x.is_finite() && y.is_finite() {
                (x0, y0, w, h) = (x0.min(x), y0.min(y), w.max(x), h.max(y));
            }
        }
        let (dw, dh) = ((w - x0).max(1e-9), (h - y0).max(1e-9));
        let plot_w = width as f64 - 140.0;
        let extra = 70.0 + 44.0 + self.legend_height(width) as f64;
        ((plot_w * dh / dw) * 1.1 + extra).clamp(300.0, 900.0) as u32
    }
}

/// Charts stacked vertically under one title, each with its own y scale (per-axis panels,
/// a path above its phi, a difference below the curves it compares).
pub struct Panels {
    /// Title of the figure.
    pub title: String,
    /// The panels, top to bottom, with their heights in pixels.
    pub panels: Vec<(Chart, u32)>,
}

impl Panels {
    /// A figure with no panels yet.
    pub fn new(title: &str) -> Self {
        Self {
            title: title.into(),
            panels: Vec::new(),
        }
    }

    /// Adds a panel of `height` pixels.
    pub fn panel(mut self, chart: Chart, height: u32) -> Self {
        self.panels.push((chart, height));
        self
    }

    /// Adds a path panel, as tall as its data needs to be drawn to scale.
    pub fn path_panel(mut self, chart: Chart) -> Self {
        let h = chart.scaled_height(SIZE.0).min(560);
        self.panels.push((chart, h));
        self
    }

    /// Writes `<stem>.png` and `<stem>.svg` in `dir`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<()> {
        save_figure(self, dir, stem)
    }
}

impl Figure for Panels {
    fn size(&self) -> (u32, u32) {
        (SIZE.0, 50 + self.panels.iter().map(|p| p.1).sum::<u32>())
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        root.fill(&WHITE).map_err(err)?;
        let inner = root.margin(10, 8, 8, 8);
        let size = fitting_font(&self.title, inner.dim_in_pixel().0, 22);
        let mut rest = inner
            .titled(&self.title, ("sans-serif", size))
            .map_err(err)?;
        for (chart, h) in &self.panels {
            let (top, below) = rest.split_vertically(*h);
            chart.draw_on(&top, 17)?;
            rest = below;
        }
        root.present().map_err(err)?;
        Ok(())
    }
}

/// Viridis-like colour for `v` in [0, 1].
fn colormap(v: f64) -> RGBColor {
    const KEYS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = v * (KEYS.len() - 1) as f64;
    let i = (x.floor() as usize).min(KEYS.len() - 2);
    let f = x - i as f64;
    let lerp = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(
        lerp(KEYS[i].0, KEYS[i + 1].0),
        lerp(KEYS[i].1, KEYS[i + 1].1),
        lerp(KEYS[i].2, KEYS[i + 1].2),
    )
}

/// A map of values in [0, 1] over an x-y grid, with paths drawn over it.
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// Cell centres along x (m).
    pub xs: Vec<f64>,
    /// Cell centres along y (m).
    pub ys: Vec<f64>,
    /// Values, row-major with y outer, in [0, 1].
    pub values: Vec<f64>,
    /// What the colour means (legend).
    pub value_label: String,
    /// Paths drawn on top.
    pub paths: Vec<Series>,
}

/// A title font size that fits `text` in `width` pixels (at most `max`).
fn fitting_font(text: &str, width: u32, max: u32) -> u32 {
    // DejaVu Sans averages about 0.55 em per character
    let fit = (width as f64 / (0.58 * text.chars().count().max(1) as f64)) as u32;
    fit.clamp(12, max)
}

/// A vertical colour bar from `lo` to `hi` labelled `label`, in `area`.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    label: &str,
    margins: (u32, u32),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = drawing_error::<DB::ErrorType>;
    let span = if hi > lo { hi - lo } else { 1.0 };
    let short = |v: f64| cdpr_core::math::Short(v).to_string();
    let mut scale = ChartBuilder::on(area)
        .margin_top(margins.0)
        .margin_bottom(margins.1)
        .margin_right(8)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..(lo + span))
        .map_err(err)?;
    scale
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| short(*v))
        .y_desc(label)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    scale
        .draw_series((0..64).map(|k| {
            let (a, b) = (k as f64 / 64.0, (k + 1) as f64 / 64.0);
            Rectangle::new(
                [(0.0, lo + a * span), (1.0, lo + b * span)],
                colormap((a + b) / 2.0).filled(),
            )
        }))
        .map_err(err)?;
    Ok(())
}

/// Width (px) of the colour bar beside a map.
const BAR_WIDTH: u32 = 120;

impl Figure for HeatMap {
    fn size(&self) -> (u32, u32) {
        let w = (self.xs[self.xs.len() - 1] - self.xs[0]).abs().max(1e-9);
        let h = (self.ys[self.ys.len() - 1] - self.ys[0]).abs().max(1e-9);
        let height = 780u32;
        let width = ((height - 170) as f64 * w / h) as u32 + 110;
        (width.clamp(460, 1600) + BAR_WIDTH, height)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        root.fill(&WHITE).map_err(err)?;
        let (width, _) = root.dim_in_pixel();
        let body = root
            .margin(10, 4, 4, 4)
            .titled(
                &self.title,
                ("sans-serif", fitting_font(&self.title, width - 20, 22)),
            )
            .map_err(err)?;
        let entries: Vec<(Swatch, String)> = self
            .paths
            .iter()
            .enumerate()
            .map(|(i, s)| (Swatch::Line([RED, BLACK][i % 2]), s.label.clone()))
            .collect();
        let (legend, rest) = body.split_vertically(30);
        draw_legend(&legend, &entries, 80)?;
        let (main, bar) = rest.split_horizontally(width - 8 - BAR_WIDTH);
        let n = self.xs.len();
        let dx = if n > 1 { self.xs[1] - self.xs[0] } else { 1.0 };
        let dy = if self.ys.len() > 1 {
            self.ys[1] - self.ys[0]
        } else {
            1.0
        };
        let (x0, x1) = (self.xs[0] - dx / 2.0, self.xs[n - 1] + dx / 2.0);
        let (y0, y1) = (self.ys[0] - dy / 2.0, self.ys[self.ys.len() - 1] + dy / 2.0);
        let mut chart = ChartBuilder::on(&main)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(err)?;
        let finite = || self.values.iter().copied().filter(|v| v.is_finite());
        let lo = finite().fold(f64::INFINITY, f64::min).min(0.0);
        let hi = finite().fold(f64::NEG_INFINITY, f64::max).max(lo + 1e-12);
        // the colours span 0 to the largest value, so a uniform map says so on its bar
        let hi = if hi <= 1.0 && hi > 0.0 {
            hi.max(1.0)
        } else {
            hi
        };
        chart
            .draw_series(self.values.iter().enumerate().map(|(k, &v)| {
                let (x, y) = (self.xs[k % n], self.ys[k / n]);
                Rectangle::new(
                    [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                    colormap((v - lo) / (hi - lo)).filled(),
                )
            }))
            .map_err(err)?;
        for (i, s) in self.paths.iter().enumerate() {
            let color = [RED, BLACK][i % 2];
            for seg in segments(&s.points) {
                chart
                    .draw_series(LineSeries::new(seg, color.stroke_width(3)))
                    .map_err(err)?;
            }
        }
        colour_bar(&bar, lo, hi, &self.value_label, (14, 64))?;
        root.present().map_err(err)?;
        Ok(())
    }
}

impl HeatMap {
    /// Writes `<stem>.png` and `<stem>.svg` in `dir`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<()> {
        save_figure(self, dir, stem)
    }
}

/// A metric over a two-parameter grid (a 2-D sweep): one cell per point, coloured from the
/// smallest to the largest value with a colour bar that says which is which, failed points
/// grey with a cross, and one cell (the chosen optimum) outlined.
pub struct GridChart {
    /// Title.
    pub title: String,
    /// Name and values of the x parameter (columns).
    pub x: (String, Vec<f64>),
    /// Name and values of the y parameter (rows).
    pub y: (String, Vec<f64>),
    /// Values, row-major with y outer; `None` where the run failed.
    pub values: Vec<Option<f64>>,
    /// What the colour means, with its unit.
    pub value_label: String,
    /// The cell to outline, `(column, row)`.
    pub marked: Option<(usize, usize)>,
}

impl Figure for GridChart {
    fn size(&self) -> (u32, u32) {
        (900, 680)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        root.fill(&WHITE).map_err(err)?;
        let (nx, ny) = (self.x.1.len(), self.y.1.len());
        let finite: Vec<f64> = self
            .values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let span = if hi > lo { hi - lo } else { 1.0 };
        let (main, bar) = root.split_horizontally(760);
        let short = |v: f64| cdpr_core::math::Short(v).to_string();
        let (xs, ys) = (&self.x.1, &self.y.1);
        // a tick at a cell's centre shows its parameter value
        let tick = |values: &[f64], v: f64| {
            let i = v.round();
            if (v - i).abs() < 0.01 && i >= 0.0 && (i as usize) < values.len() {
                short(values[i as usize])
            } else {
                String::new()
            }
        };
        let mut chart = ChartBuilder::on(&main)
            .caption(
                &self.title,
                ("sans-serif", fitting_font(&self.title, 740, 20)),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nx.min(12))
            .y_labels(ny.min(12))
            .x_label_formatter(&|v| tick(xs, *v))
            .y_label_formatter(&|v| tick(ys, *v))
            .x_desc(&self.x.0)
            .y_desc(&self.y.0)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        for (k, v) in self.values.iter().enumerate() {
            let (i, j) = ((k % nx) as f64, (k / nx) as f64);
            let cell = [(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)];
            match v {
                Some(v) if v.is_finite() => {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            cell,
                            colormap((v - lo) / span).filled(),
                        )))
                        .map_err(err)?;
                    let text_colour = if (v - lo) / span > 0.6 { BLACK } else { WHITE };
                    chart
                        .draw_series(std::iter::once(Text::new(
                            short(*v),
                            (i - 0.3, j + 0.05),
                            ("sans-serif", 13).into_font().color(&text_colour),
                        )))
                        .map_err(err)?;
                }
                _ => {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            cell,
                            RGBColor(200, 200, 200).filled(),
                        )))
                        .map_err(err)?;
                    chart
                        .draw_series(std::iter::once(Text::new(
                            "failed",
                            (i - 0.2, j + 0.05),
                            ("sans-serif", 13).into_font().color(&BLACK),
                        )))
                        .map_err(err)?;
                }
            }
        }
        if let Some((i, j)) = self.marked {
            let (i, j) = (i as f64, j as f64);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(i - 0.48, j - 0.48), (i + 0.48, j + 0.48)],
                    RED.stroke_width(4),
                )))
                .map_err(err)?;
        }
        // the colour bar: what the colours mean
        colour_bar(&bar, lo, lo + span, &self.value_label, (60, 66))?;
        root.present().map_err(err)?;
        Ok(())
    }
}

impl GridChart {
    /// Writes `<stem>.png` and `<stem>.svg` in `dir`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<()> {
        save_figure(self, dir, stem)
    }
}
