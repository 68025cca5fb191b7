//! Reading what users write: TOML errors that point at a line without echoing the file,
//! arrays of an exact length, and names that are safe as a file-name component.

use crate::SimError;
use cdpr_core::math::Real;
use serde::{Deserialize, Deserializer};

/// Parses TOML `text` from `source` into `T`. A syntax or type error names the line and
/// column and what was expected, quoting at most the offending token, never the line itself
/// (a wrong path such as `/etc/passwd` must not print that file).
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, source: &str) -> Result<T, SimError> {
    toml::from_str(text).map_err(|e| {
        let place = e.span().map(|span| {
            let start = span.start.min(text.len());
            let before = text.get(..start).unwrap_or_default();
            let line = before.matches('\n').count() + 1;
            let line_start = before.rfind('\n').map_or(0, |i| i + 1);
            let column = before[line_start..].chars().count() + 1;
            // the key of a `key = value` line, if the line is one (a bare key is safe to
            // quote; anything else in the line is not echoed)
            let key = before[line_start..]
                .split_once('=')
                .map(|(k, _)| k.trim())
                .filter(|k| {
                    !k.is_empty()
                        && k.len() <= 64
                        && k.chars()
                            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
                });
            match key {
                Some(k) => format!("line {line}, column {column}, key `{k}`: "),
                None => format!("line {line}, column {column}: "),
            }
        });
        SimError::File {
            path: source.to_string(),
            message: format!(
                "{}{}",
                place.unwrap_or_default(),
                e.message().trim_end().replace('\n', " ")
            ),
        }
    })
}

/// Deserializes an array of exactly `K` numbers: a longer or shorter one is an error, where
/// serde's own `[T; K]` silently drops extra values.
pub fn exact<'de, D: Deserializer<'de>, const K: usize>(d: D) -> Result<[Real; K], D::Error> {
    let values = Vec::<Real>::deserialize(d)?;
    <[Real; K]>::try_from(values.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!("expected {K} numbers, found {}", values.len()))
    })
}

/// Checks that `name` (the value of key `field`) can be a file-name component on every
/// system: not empty, not `.` or `..`, no `/` or `\`, no control characters, at most 100
/// bytes. Run and scenario names become folder names.
pub fn check_name(field: &str, name: &str) -> Result<(), SimError> {
    let bad = if name.trim().is_empty() {
        Some("it is empty")
    } else if name == "." || name == ".." {
        Some("`.` and `..` are folders, not names")
    } else if name.contains(['/', '\\']) {
        Some("it contains a slash")
    } else if name.chars().any(char::is_control) {
        Some("it contains a control character (a newline or a tab?)")
    } else if name.len() > 100 {
        Some("it is longer than 100 bytes")
    } else if name.starts_with('.') {
        Some("it starts with `.` (hidden, and the results folder's own staging names do)")
    } else {
        None
    };
    match bad {
        None => Ok(()),
        Some(why) => Err(SimError::Config {
            field: field.to_string(),
            message: format!(
                "{:?} is invalid: {why}; a name becomes a folder name",
                name.chars().take(40).collect::<String>()
            ),
        }),
    }
}
