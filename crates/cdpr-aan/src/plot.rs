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

/// Draws the legend (upper right) and writes the image: the common end of every figure.
fn legend_and_present<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    root: &DrawingArea<DB, Shift>,
    font: u32,
    opacity: f64,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
{
    let err = drawing_error::<DB::ErrorType>;
    chart
        .configure_series_labels()
        .label_font(("sans-serif", font))
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// One line of a chart.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points `(x, y)`.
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

/// A chart: title, axis labels (with units) and series.
pub struct Chart {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Same scale on both axes (paths in the x-y plane).
    pub equal_aspect: bool,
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

const SIZE: (u32, u32) = (960, 640);

impl Chart {
    /// A chart with no series yet.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            equal_aspect: false,
        }
    }

    /// Adds a series.
    pub fn line(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }

    /// Same scale on both axes.
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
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
        let pad = |r: (f64, f64)| {
            if !r.0.is_finite() {
                return (0.0, 1.0);
            }
            let span = (r.1 - r.0).max(1e-9 * (1.0 + r.0.abs()));
            (r.0 - 0.06 * span, r.1 + 0.06 * span)
        };
        let (mut xr, mut yr) = (pad(xr), pad(yr));
        if self.equal_aspect {
            // plot area is about (SIZE.0 - 100) x (SIZE.1 - 110) pixels
            let px = (SIZE.0 - 100) as f64 / (SIZE.1 - 110) as f64;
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
}

impl Figure for Chart {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        root.fill(&WHITE).map_err(err)?;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 24))
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for (i, s) in self.series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let style = color.stroke_width(2);
            chart
                .draw_series(LineSeries::new(
                    s.points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite()),
                    style,
                ))
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                });
        }
        legend_and_present(&mut chart, &root, 15, 0.85)
    }
}

impl Chart {
    /// Writes `<stem>.png` and `<stem>.svg` in `dir`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<()> {
        save_figure(self, dir, stem)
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

impl Figure for HeatMap {
    fn size(&self) -> (u32, u32) {
        let w = (self.xs[self.xs.len() - 1] - self.xs[0]).abs().max(1e-9);
        let h = (self.ys[self.ys.len() - 1] - self.ys[0]).abs().max(1e-9);
        let height = 760u32;
        let width = ((height - 110) as f64 * w / h) as u32 + 110;
        (width.clamp(400, 1600), height)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = drawing_error::<DB::ErrorType>;
        root.fill(&WHITE).map_err(err)?;
        let n = self.xs.len();
        let dx = if n > 1 { self.xs[1] - self.xs[0] } else { 1.0 };
        let dy = if self.ys.len() > 1 {
            self.ys[1] - self.ys[0]
        } else {
            1.0
        };
        let (x0, x1) = (self.xs[0] - dx / 2.0, self.xs[n - 1] + dx / 2.0);
        let (y0, y1) = (self.ys[0] - dy / 2.0, self.ys[self.ys.len() - 1] + dy / 2.0);
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(18)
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
        chart
            .draw_series(self.values.iter().enumerate().map(|(k, &v)| {
                let (x, y) = (self.xs[k % n], self.ys[k / n]);
                Rectangle::new(
                    [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                    colormap(v).filled(),
                )
            }))
            .map_err(err)?;
        for (i, level) in [0.0, 0.5, 1.0].iter().enumerate() {
            let c = colormap(*level);
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(err)?
                .label(format!("{} = {level}", self.value_label))
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
            let _ = i;
        }
        for (i, s) in self.paths.iter().enumerate() {
            let color = [RED, WHITE, BLACK][i % 3];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(3),
                ))
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
        }
        legend_and_present(&mut chart, &root, 14, 0.9)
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
            .caption(&self.title, ("sans-serif", 20))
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
        let mut scale = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(66)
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
            .y_desc(&self.value_label)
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
