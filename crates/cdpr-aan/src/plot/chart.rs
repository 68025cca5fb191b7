//! Line and point charts, and panels of them.

use super::*;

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
    pub(super) markers: bool,
    pub(super) lines: bool,
    pub(super) from_zero: bool,
    pub(super) hlines: Vec<(String, f64)>,
    pub(super) bands: Vec<(String, f64, f64)>,
    pub(super) failed: Vec<(f64, String)>,
    pub(super) colour_offset: usize,
    pub(super) log_x: bool,
    pub(super) categories: Option<Vec<String>>,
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
            log_x: false,
            categories: None,
        }
    }

    /// A log-scaled x axis (log-spaced sweeps); every x must be > 0.
    pub fn log_x(mut self) -> Self {
        self.log_x = true;
        self
    }

    /// A categorical x axis: the x values are 1, 2, ..., `labels.len()` and each tick is
    /// labelled with its category (cable numbers, fault kinds), never between two.
    pub fn categories(mut self, labels: Vec<String>) -> Self {
        self.categories = Some(labels);
        self
    }

    /// The chart as drawn: x in log10 on a log axis.
    pub(super) fn drawn(&self) -> Self {
        let tx = |x: f64| {
            if self.log_x {
                if x > 0.0 { x.log10() } else { f64::NAN }
            } else {
                x
            }
        };
        Self {
            title: self.title.clone(),
            x_label: if self.log_x {
                format!("{} (log scale)", self.x_label)
            } else {
                self.x_label.clone()
            },
            y_label: self.y_label.clone(),
            series: self
                .series
                .iter()
                .map(|s| Series {
                    points: s.points.iter().map(|&(x, y)| (tx(x), y)).collect(),
                    ..s.clone()
                })
                .collect(),
            equal_aspect: self.equal_aspect,
            markers: self.markers,
            lines: self.lines,
            from_zero: self.from_zero,
            hlines: self.hlines.clone(),
            bands: self.bands.clone(),
            failed: self
                .failed
                .iter()
                .map(|(x, w)| (tx(*x), w.clone()))
                .collect(),
            colour_offset: self.colour_offset,
            log_x: self.log_x,
            categories: self.categories.clone(),
        }
    }

    /// Adds a series.
    pub fn line(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }

    /// Adds a series drawn in `style` whatever the chart's (measured points as markers, a
    /// fitted curve as a plain line).
    pub fn styled(
        mut self,
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        style: Style,
    ) -> Self {
        self.series.push(Series {
            style: Some(style),
            ..Series::new(label, points)
        });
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

    pub(super) fn colour(&self, i: usize) -> RGBColor {
        COLORS[(i + self.colour_offset) % COLORS.len()]
    }

    pub(super) fn ranges(&self, plot_px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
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
        if let Some(c) = &self.categories {
            xr = (0.5, c.len().max(1) as f64 + 0.5);
        }
        if !self.failed.is_empty() {
            // a strip below the data for the failed runs, apart from every value
            yr.0 -= FAILED_STRIP * (yr.1 - yr.0);
        }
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
    pub(super) fn zoomed(&self) -> bool {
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

    pub(super) fn legend(&self) -> Vec<(Swatch, String)> {
        let mut e: Vec<(Swatch, String)> = Vec::new();
        for (i, s) in self.series.iter().enumerate() {
            if s.label.is_empty() || s.points.is_empty() {
                continue;
            }
            let c = self.colour(i);
            let (lines, markers) = s.drawn_as(self.lines, self.markers);
            e.push((
                if !lines {
                    Swatch::Dot(c)
                } else if markers {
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
                .map(|x| {
                    let x = if self.log_x { 10f64.powf(*x) } else { *x };
                    cdpr_core::math::Short(x).to_string()
                })
                .collect();
            if xs.len() > 4 {
                at.push(format!("and {} more", xs.len() - 4));
            }
            e.push((Swatch::Cross, format!("failed at {}: {why}", at.join(", "))));
        }
        e
    }

    /// Height (px) of the legend strip for `width`.
    pub(super) fn legend_height(&self, width: u32) -> u32 {
        let chars: usize = self.legend().iter().map(|(_, l)| l.len() + 7).sum();
        let rows = (chars as u32 * 8).div_ceil(width.saturating_sub(100).max(200));
        20 * rows.max(1) + 8
    }

    /// Draws the chart into `area`: title, legend strip, plot.
    pub(super) fn draw_on<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        title_size: u32,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        if self.log_x {
            // the log10 copy; its log_x flag only labels the ticks
            self.drawn().render(area, title_size)
        } else {
            self.render(area, title_size)
        }
    }

    /// The two tick-label hints (x, y) for a plot area of `pw` x `ph` pixels showing
    /// `x0..x1`, `y0..y1`: about one label per 90 px of width and 45 px of height, at
    /// least [`MIN_TICKS`] each; a categorical axis gets one per category.
    pub(super) fn hints(
        &self,
        (pw, ph): (u32, u32),
        (x0, x1): (f64, f64),
        (y0, y1): (f64, f64),
    ) -> (usize, usize) {
        let xh = match &self.categories {
            Some(c) => c.len().max(1),
            None => tick_hint(x0, x1, (pw as usize / 90).clamp(3, 12)),
        };
        (xh, tick_hint(y0, y1, (ph as usize / 45).clamp(3, 10)))
    }

    /// The labels of the x and y ticks.
    pub(super) fn tick_labels(
        &self,
        hints: (usize, usize),
        (x0, x1): (f64, f64),
        (y0, y1): (f64, f64),
    ) -> (Ticks, Ticks) {
        let mut xt = Ticks::for_keys(&key_points(x0, x1, hints.0), x0, x1);
        xt.log = self.log_x;
        let mut yt = Ticks::for_keys(&key_points(y0, y1, hints.1), y0, y1);
        if !self.failed.is_empty() {
            // no value labels in the strip of failed runs
            let span = (y1 - y0) / (1.0 + FAILED_STRIP);
            yt.blank_below = y0 + FAILED_STRIP * span * 0.999;
        }
        (xt, yt)
    }

    pub(super) fn category_label(&self, v: f64) -> Option<String> {
        let c = self.categories.as_ref()?;
        let i = v.round();
        Some(
            if (v - i).abs() < 1e-6 && i >= 1.0 && i as usize <= c.len() {
                c[i as usize - 1].clone()
            } else {
                String::new()
            },
        )
    }

    /// Draws the chart as it is (no log transform): title, legend strip, plot.
    pub(super) fn render<DB: DrawingBackend>(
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
        let hints = self.hints((pw, ph), (x0, x1), (y0, y1));
        let (xt, yt) = self.tick_labels(hints, (x0, x1), (y0, y1));
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            // a log axis draws its own ticks at round values (below)
            .x_labels(if self.log_x { 0 } else { hints.0 })
            .y_labels(hints.1)
            .x_label_formatter(&|v| self.category_label(*v).unwrap_or_else(|| xt.label(*v)))
            .y_label_formatter(&|v| yt.label(*v))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(err)?;
        if self.log_x {
            let font: TextStyle = ("sans-serif", 15).into_font().into();
            let base = plot.get_base_pixel();
            for v in log_ticks(10f64.powf(x0), 10f64.powf(x1)) {
                let lx = v.log10();
                chart
                    .draw_series(LineSeries::new(
                        [(lx, y0), (lx, y1)],
                        RGBColor(200, 200, 200).stroke_width(1),
                    ))
                    .map_err(err)?;
                let (px, py) = chart.backend_coord(&(lx, y0));
                let (px, py) = (px - base.0, py - base.1);
                let text = cdpr_core::math::Short(v).to_string();
                let w = plot
                    .estimate_text_size(&text, &font)
                    .map_or(8 * text.len() as i32, |(w, _)| w as i32);
                plot.draw(&PathElement::new(vec![(px, py), (px, py + 5)], BLACK))
                    .map_err(err)?;
                plot.draw(&Text::new(text, (px - w / 2, py + 8), font.clone()))
                    .map_err(err)?;
            }
        }
        for (_, a, b) in &self.bands {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, a.min(*b)), (x1, a.max(*b))],
                    BAND.mix(0.8).filled(),
                )))
                .map_err(err)?;
        }
        for (i, s) in self.series.iter().enumerate() {
            let color = self.colour(i);
            let (lines, markers) = s.drawn_as(self.lines, self.markers);
            for seg in segments(&s.points) {
                if lines {
                    chart
                        .draw_series(LineSeries::new(seg.iter().copied(), color.stroke_width(2)))
                        .map_err(err)?;
                }
                if markers {
                    chart
                        .draw_series(seg.iter().map(|&p| Circle::new(p, 4, color.filled())))
                        .map_err(err)?;
                }
            }
            if self.equal_aspect {
                self.path_markers(&mut chart, &s.points, color, (x1 - x0, y1 - y0))?;
            }
        }
        // limits over the data, so a line under the cables at tau_min still shows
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
        if !self.failed.is_empty() {
            // the strip of failed runs: grey, below every value, a cross per failed run
            let top = y0 + (y1 - y0) * FAILED_STRIP / (1.0 + FAILED_STRIP);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (x1, top)],
                    RGBColor(235, 235, 235).filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    "failed runs (no value)",
                    (x0 + 0.01 * (x1 - x0), top - 0.02 * (y1 - y0)),
                    ("sans-serif", 13).into_font().color(&FAILED),
                )))
                .map_err(err)?;
            for (x, _) in &self.failed {
                chart
                    .draw_series(std::iter::once(Cross::new(
                        (*x, self.failed_y((y0, y1))),
                        7,
                        FAILED.stroke_width(3),
                    )))
                    .map_err(err)?;
            }
        }
        Ok(())
    }

    /// Where a failed run's cross sits: in the strip below the data, under its label.
    pub(super) fn failed_y(&self, (y0, y1): (f64, f64)) -> f64 {
        y0 + 0.35 * (y1 - y0) * FAILED_STRIP / (1.0 + FAILED_STRIP)
    }

    /// A dot at a path's start and an arrowhead an eighth of the way along it.
    pub(super) fn path_markers<DB: DrawingBackend, CT>(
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
    pub(super) fn scaled_height(&self, width: u32) -> u32 {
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
