//! Heat maps with a colour bar, and grids of small charts.

use super::*;

/// Viridis-like colour for `v` in [0, 1].
pub(super) fn colormap(v: f64) -> RGBColor {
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
pub(super) fn fitting_font(text: &str, width: u32, max: u32) -> u32 {
    // DejaVu Sans averages about 0.55 em per character
    let fit = (width as f64 / (0.58 * text.chars().count().max(1) as f64)) as u32;
    fit.clamp(12, max)
}

/// A vertical colour bar from `lo` to `hi` labelled `label`, in `area`.
pub(super) fn colour_bar<DB: DrawingBackend>(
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

/// The values the colours of a map span: from its smallest to its largest finite value, so a
/// map whose values all lie in a small part of [0, 1] still shows contrast (its bar says
/// which values the colours mean). A uniform map spans [v, v + 1], drawn in the lowest colour.
pub(super) fn colour_range(values: &[f64]) -> (f64, f64) {
    let finite = || values.iter().copied().filter(|v| v.is_finite());
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo <= 1e-12 * (1.0 + lo.abs()) {
        (lo, lo + 1.0)
    } else {
        (lo, hi)
    }
}

/// Width (px) of the colour bar beside a map.
pub(super) const BAR_WIDTH: u32 = 120;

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
        let (lo, hi) = colour_range(&self.values);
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
    /// Cells (as `values`) that break a constraint: greyed, their value kept. Empty: none.
    pub greyed: Vec<bool>,
    /// What the grey cells mean, written under the chart (with `greyed`).
    pub legend: Option<String>,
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
        let (chart_area, foot) = match &self.legend {
            Some(_) => root.split_vertically(650),
            None => root.split_vertically(680),
        };
        if let Some(text) = &self.legend {
            // a grey swatch and what it means
            foot.draw(&Rectangle::new(
                [(20, 8), (40, 24)],
                RGBColor(215, 215, 215).filled(),
            ))
            .map_err(err)?;
            foot.draw(&Text::new(
                text.clone(),
                (48, 9),
                ("sans-serif", fitting_font(text, 820, 15)),
            ))
            .map_err(err)?;
        }
        let (main, bar) = chart_area.split_horizontally(760);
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
            let grey = self.greyed.get(k).copied().unwrap_or(false);
            match v {
                Some(v) if v.is_finite() => {
                    let fill = if grey {
                        RGBColor(215, 215, 215)
                    } else {
                        colormap((v - lo) / span)
                    };
                    chart
                        .draw_series(std::iter::once(Rectangle::new(cell, fill.filled())))
                        .map_err(err)?;
                    let text_colour = if grey {
                        RGBColor(90, 90, 90)
                    } else if (v - lo) / span > 0.6 {
                        BLACK
                    } else {
                        WHITE
                    };
                    chart
                        .draw_series(std::iter::once(Text::new(
                            crate::tables::sig4(*v),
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
