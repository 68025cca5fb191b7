//! Calendar dates (proleptic Gregorian, UTC) without a date crate: a session's date, the
//! days between sessions, and the time a row was written.

use crate::StoreError;
use std::time::{SystemTime, UNIX_EPOCH};

/// A calendar date.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Date {
    /// Days since 1970-01-01.
    days: i64,
}

/// Days since 1970-01-01 of a civil date (Howard Hinnant's algorithm).
fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The civil date of a day count since 1970-01-01.
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

impl Date {
    /// Parses `YYYY-MM-DD` (years 1900 to 9999), refusing dates that do not exist.
    pub fn parse(text: &str) -> Result<Self, StoreError> {
        let bad = || {
            StoreError::Invalid(format!(
                "date `{}` is invalid: expected YYYY-MM-DD, e.g. 2026-03-02",
                text.chars().take(40).collect::<String>()
            ))
        };
        let b = text.as_bytes();
        if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
            return Err(bad());
        }
        let num = |s: &str| -> Result<u32, StoreError> {
            if s.bytes().all(|c| c.is_ascii_digit()) {
                s.parse().map_err(|_| bad())
            } else {
                Err(bad())
            }
        };
        let (y, m, d) = (num(&text[0..4])?, num(&text[5..7])?, num(&text[8..10])?);
        if !(1900..=9999).contains(&y) || !(1..=12).contains(&m) || d == 0 {
            return Err(bad());
        }
        let days = days_from_civil(y as i64, m, d);
        if civil_from_days(days) != (y as i64, m, d) {
            return Err(bad());
        }
        Ok(Self { days })
    }

    /// Today (UTC).
    pub fn today() -> Self {
        let secs = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as i64);
        Self {
            days: secs.div_euclid(86_400),
        }
    }

    /// Checks the date of a session recorded `today`: not before 2000-01-01 (no session of
    /// this robot is older; an earlier year is a typo), and not more than one day ahead of
    /// `today` (a session is recorded on its day, and one day covers the clock of a
    /// clinic on the other side of UTC's midnight). `--date` exists to enter past sessions.
    pub fn check_session(self, today: Date) -> Result<(), StoreError> {
        self.check_not_before_2000()?;
        if self > today.plus_days(1) {
            return Err(StoreError::Invalid(format!(
                "date {self} is in the future (today is {today}, UTC): a session is recorded on or after its day (a typo?)"
            )));
        }
        Ok(())
    }

    /// Refuses a date before 2000-01-01 (what the store checks of every session; the
    /// future is checked where a session is entered, since a simulated study dates its
    /// visits ahead).
    pub fn check_not_before_2000(self) -> Result<(), StoreError> {
        let earliest = Date {
            days: days_from_civil(2000, 1, 1),
        };
        if self < earliest {
            return Err(StoreError::Invalid(format!(
                "date {self} is before 2000-01-01: a session's date is the day it was walked (a typo?)"
            )));
        }
        Ok(())
    }

    /// Days since 1970-01-01.
    pub fn days(self) -> i64 {
        self.days
    }

    /// The date `n` days later.
    pub fn plus_days(self, n: i64) -> Self {
        Self {
            days: self.days + n,
        }
    }
}

impl std::fmt::Display for Date {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (y, m, d) = civil_from_days(self.days);
        write!(f, "{y:04}-{m:02}-{d:02}")
    }
}

/// Now as RFC 3339 in UTC, to the second: `2026-12-16T05:46:01Z`.
pub fn utc_now_rfc3339() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let (day, s) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    format!(
        "{}T{:02}:{:02}:{:02}Z",
        Date { days: day },
        s / 3600,
        s / 60 % 60,
        s % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_round_trip_and_impossible_ones_are_refused() {
        // checked against `date -u -d 2000-02-29 +%s` / 86400
        assert_eq!(Date::parse("2000-02-29").map(Date::days).ok(), Some(11_016));
        assert_eq!(Date::parse("1970-01-01").map(Date::days).ok(), Some(0));
        for d in ["2026-03-02", "2024-02-29", "1999-12-31"] {
            assert_eq!(
                Date::parse(d).map(|x| x.to_string()).ok().as_deref(),
                Some(d)
            );
        }
        for bad in [
            "2026-02-29",
            "2026-13-01",
            "2026-1-01",
            "26-01-01",
            "2026-01-32",
            "x",
        ] {
            assert!(Date::parse(bad).is_err(), "{bad}");
        }
        let today = Date::parse("2026-03-02").unwrap_or(Date { days: 0 });
        for (d, ok) in [
            ("2026-03-02", true),
            ("2026-03-03", true),
            ("2026-03-04", false),
            ("2062-03-02", false),
            ("2000-01-01", true),
            ("1999-12-31", false),
        ] {
            let checked = Date::parse(d).and_then(|d| d.check_session(today));
            assert_eq!(checked.is_ok(), ok, "{d}: {checked:?}");
        }
        let a = Date::parse("2026-12-30").ok();
        assert_eq!(
            a.map(|a| a.plus_days(3).to_string()).as_deref(),
            Some("2027-01-02")
        );
    }
}
