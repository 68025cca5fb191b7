//! One series of a chart: its legend text, points and, when it differs from the chart's,
//! how it is drawn.

/// How one series is drawn, whatever the chart's style.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Markers, no line: measured points (sessions), which a line would wrongly join.
    Markers,
    /// A plain line, no markers: a fitted curve, which has no sample points.
    Line,
}

/// One line of a chart.
#[derive(Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points `(x, y)`; a non-finite `y` is a gap (the line breaks there).
    pub points: Vec<(f64, f64)>,
    /// How it is drawn; `None` follows the chart (`markers`, `points_only`).
    pub style: Option<Style>,
}

impl Series {
    /// A series from a label and points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            style: None,
        }
    }

    /// Whether it is drawn with lines and with markers, in a chart drawn with `lines` and
    /// `markers`.
    pub fn drawn_as(&self, lines: bool, markers: bool) -> (bool, bool) {
        match self.style {
            Some(Style::Markers) => (false, true),
            Some(Style::Line) => (true, false),
            None => (lines, markers),
        }
    }
}
