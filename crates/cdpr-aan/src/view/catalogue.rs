//! What a folder holds for the view: its runs (folders with a time series) and a study's
//! table and figures.

#[allow(clippy::wildcard_imports)]
use super::*;

/// Rows of a study table the page shows.
pub(super) const MAX_TABLE_ROWS: usize = 5000;

/// The table files of a study folder the page shows, the first one present: a sweep, a
/// robustness study, a patient's progress report, a benchmark of laws.
pub(super) const STUDY_TABLES: [&str; 4] = [
    "sweep.csv",
    "robustness.csv",
    "progress.csv",
    "leaderboard.csv",
];

/// Figures of a study folder the page shows beside its table, and the most bytes of each
/// and of all of them (a folder of this program holds a handful of PNGs of about 100 kB).
pub(super) const MAX_FIGURES: usize = 24;
pub(super) const MAX_FIGURE_BYTES: u64 = 8 << 20;
pub(super) const MAX_FIGURES_BYTES: u64 = 48 << 20;

/// The PNG figures of a study folder (regular files, not links), sorted by name, as
/// `{"name", "png"}` with the image in base64; past the limits the rest are left out.
pub(super) fn study_figures(dir: &Path) -> Result<Vec<Value>> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| n.ends_with(".png") && files::is_file(dir, n))
        .collect();
    names.sort();
    let (mut out, mut total) = (Vec::new(), 0u64);
    for name in names.into_iter().take(MAX_FIGURES) {
        let Some(bytes) = files::read(dir, &name, MAX_FIGURE_BYTES).ok().flatten() else {
            continue;
        };
        total += bytes.len() as u64;
        if total > MAX_FIGURES_BYTES {
            break;
        }
        out.push(json!({"name": name, "png": base64(&bytes)}));
    }
    Ok(out)
}

/// A table file of a study folder ([`STUDY_TABLES`]) as rows of text, with the folder's
/// figures.
pub(super) fn study_table(dir: &Path) -> Result<Option<Value>> {
    for name in STUDY_TABLES {
        let Some((f, _)) = files::open(dir, name, files::MAX_FILE_BYTES)? else {
            continue;
        };
        let mut lines = files::Lines::new(f, MAX_LINE_BYTES, dir.join(name).display().to_string());
        let header: Vec<String> = lines
            .next_line()?
            .unwrap_or_default()
            .split(',')
            .map(str::to_string)
            .collect();
        let mut rows: Vec<Vec<String>> = Vec::new();
        while rows.len() < MAX_TABLE_ROWS {
            match lines.next_line()? {
                Some(l) => rows.push(l.split(',').map(str::to_string).collect()),
                None => break,
            }
        }
        round_columns(&mut rows);
        let figures = study_figures(dir)?;
        return Ok(Some(
            json!({"file": name, "header": header, "rows": rows, "figures": figures}),
        ));
    }
    Ok(None)
}

/// Fewest significant digits a table's numbers are shown with.
pub(super) const TABLE_DIGITS: usize = 4;

/// Most significant digits a table's numbers are shown with.
const MAX_TABLE_DIGITS: usize = 9;

/// `v` to `digits` significant digits, in its shortest form (`176.6`, not
/// `176.58000000000473`).
fn to_digits(v: f64, digits: usize) -> String {
    let rounded: f64 = format!("{v:.*e}", digits.saturating_sub(1))
        .parse()
        .unwrap_or(v);
    format!("{rounded}")
}

/// The numbers of a study table rounded to their meaning: each column's decimals to
/// [`TABLE_DIGITS`] significant digits, or as many more (up to [`MAX_TABLE_DIGITS`]) as keep
/// its distinct values distinct (values a part in 1e9 apart count as one); whole numbers and
/// text stay as written.
pub(super) fn round_columns(rows: &mut [Vec<String>]) {
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
    let decimal = |t: &str| {
        t.contains(['.', 'e', 'E'])
            && t.parse::<f64>().is_ok_and(f64::is_finite)
            && !t.contains(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
    };
    for j in 0..columns {
        let mut values: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.get(j))
            .filter(|t| decimal(t))
            .filter_map(|t| t.parse().ok())
            .collect();
        if values.is_empty() {
            continue;
        }
        values.sort_by(f64::total_cmp);
        // values that differ by round-off only (a part in 1e9: one law's runs summed in
        // another order) are one value, not a reason for 14 digits
        values.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * a.abs().max(b.abs()));
        let digits = (TABLE_DIGITS..=MAX_TABLE_DIGITS)
            .find(|&d| {
                let mut shown: Vec<String> = values.iter().map(|v| to_digits(*v, d)).collect();
                shown.dedup();
                shown.len() == values.len()
            })
            .unwrap_or(MAX_TABLE_DIGITS);
        for cell in rows.iter_mut().filter_map(|r| r.get_mut(j)) {
            if decimal(cell)
                && let Ok(v) = cell.parse::<f64>()
            {
                *cell = to_digits(v, digits);
            }
        }
    }
}

/// The runs of a folder: (name, folder).
pub(super) type Runs = Vec<(String, PathBuf)>;

/// Whether `d` holds a time series of its own (regular files, not links).
pub(super) fn has_series(d: &Path) -> bool {
    ["timeseries.csv", "timeseries.csv.gz", "session.mcap"]
        .iter()
        .any(|f| files::is_file(d, f))
}

/// What a folder holds: its runs and a study table.
pub(super) fn catalogue(dir: &Path) -> Result<(Runs, Option<Value>)> {
    if !dir.is_dir() {
        bail!(
            "{} is not a folder: give a results folder of simulate, serve, reproduce, sweep, robustness, progress or benchmark",
            dir.display()
        );
    }
    let mut runs = Vec::new();
    if has_series(dir) {
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "run".into());
        runs.push((name, dir.to_path_buf()));
    } else {
        // the folder's own subfolders: a link to a folder elsewhere is not followed
        let mut subs: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("cannot read {}", dir.display()))?
            .flatten()
            .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
            .map(|e| e.path())
            .filter(|p| has_series(p))
            .collect();
        subs.sort();
        for s in subs {
            let name = s
                .file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned());
            runs.push((name, s));
        }
    }
    let table = study_table(dir)?;
    if runs.is_empty() && table.is_none() {
        bail!(
            "{} holds no time series (timeseries.csv, session.mcap) and no study table: was it made with --summary-only?",
            dir.display()
        );
    }
    Ok((runs, table))
}
