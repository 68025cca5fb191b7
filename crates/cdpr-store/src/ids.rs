//! What a patient ID may be: its characters (always checked), and the rule that it is a
//! code, not a name (checked when a patient is added, unless the site's own scheme is
//! allowed): at least one digit, no common first name as a part, no date.

use crate::{MAX_PATIENT_ID, StoreError};

/// Common first names (lower case) a code must not hold as one of its parts: the most
/// given names of the US, UK, Germany, France, Italy, Spain and the Netherlands, and
/// their usual short forms.
pub const COMMON_FIRST_NAMES: &[&str] = &[
    "aaron",
    "adam",
    "adrian",
    "agnes",
    "alan",
    "albert",
    "alex",
    "alexander",
    "alexandra",
    "alice",
    "alicia",
    "amanda",
    "amelia",
    "amy",
    "ana",
    "andrea",
    "andreas",
    "andrew",
    "angela",
    "anja",
    "ann",
    "anna",
    "anne",
    "annie",
    "anthony",
    "antoine",
    "antonio",
    "arthur",
    "barbara",
    "ben",
    "benjamin",
    "bernard",
    "beth",
    "betty",
    "bob",
    "brian",
    "bruno",
    "carl",
    "carla",
    "carlos",
    "carmen",
    "carol",
    "caroline",
    "catherine",
    "charles",
    "charlie",
    "charlotte",
    "chloe",
    "chris",
    "christian",
    "christina",
    "christine",
    "claire",
    "claudia",
    "daniel",
    "daniela",
    "david",
    "deborah",
    "dennis",
    "diana",
    "diego",
    "donald",
    "donna",
    "dorothy",
    "edward",
    "elena",
    "elisabeth",
    "elizabeth",
    "ella",
    "ellen",
    "emily",
    "emma",
    "eric",
    "erik",
    "eva",
    "felix",
    "fiona",
    "francesca",
    "francesco",
    "frank",
    "franz",
    "fred",
    "gabriel",
    "gary",
    "george",
    "giovanni",
    "giulia",
    "giuseppe",
    "grace",
    "hannah",
    "hans",
    "harry",
    "helen",
    "helena",
    "henry",
    "hugo",
    "ian",
    "isabel",
    "isabella",
    "jack",
    "jacob",
    "james",
    "jan",
    "jane",
    "janet",
    "jason",
    "javier",
    "jean",
    "jeff",
    "jennifer",
    "jessica",
    "jim",
    "joan",
    "joe",
    "johann",
    "johannes",
    "john",
    "jonas",
    "jordi",
    "jorge",
    "jose",
    "joseph",
    "josh",
    "juan",
    "judith",
    "julia",
    "julie",
    "karen",
    "karin",
    "kate",
    "katharina",
    "kevin",
    "klaus",
    "laura",
    "lauren",
    "lea",
    "leo",
    "lisa",
    "louis",
    "luca",
    "lucas",
    "lucia",
    "luis",
    "luke",
    "manuel",
    "marc",
    "marco",
    "margaret",
    "maria",
    "marie",
    "mark",
    "martin",
    "mary",
    "matteo",
    "matthew",
    "max",
    "michael",
    "michel",
    "michelle",
    "mike",
    "noah",
    "nancy",
    "nicolas",
    "nicole",
    "olivia",
    "oliver",
    "pablo",
    "paolo",
    "patricia",
    "paul",
    "paula",
    "peter",
    "petra",
    "philippe",
    "pierre",
    "rachel",
    "rebecca",
    "richard",
    "robert",
    "roberto",
    "ruth",
    "ryan",
    "sam",
    "samuel",
    "sandra",
    "sara",
    "sarah",
    "sebastian",
    "simon",
    "sofia",
    "sophie",
    "stefan",
    "stephanie",
    "steve",
    "steven",
    "susan",
    "thomas",
    "tim",
    "timothy",
    "tom",
    "ursula",
    "victor",
    "william",
    "wolfgang",
    "yann",
];

/// Checks a patient ID's characters: 1 to [`MAX_PATIENT_ID`] letters, digits, `-` or `_`,
/// starting with a letter or digit.
pub fn check_patient_id(id: &str) -> Result<(), StoreError> {
    let bad = |why| StoreError::BadPatientId {
        id: id.chars().take(40).collect(),
        why,
    };
    if id.is_empty() {
        return Err(bad("it is empty"));
    }
    if id.chars().count() > MAX_PATIENT_ID {
        return Err(bad("it is longer than 32 characters"));
    }
    if !id
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(bad(
            "it holds a character other than a letter, digit, '-' or '_'",
        ));
    }
    if !id.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err(bad("it must start with a letter or digit"));
    }
    Ok(())
}

/// The parts of an ID: runs of letters split at `-`, `_`, digits and a lower-to-upper
/// case change (`MariaRossi` is `Maria`, `Rossi`), and runs of digits.
fn parts(id: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut start = 0;
    let b = id.as_bytes();
    for i in 1..=b.len() {
        let split = i == b.len()
            || !b[i].is_ascii_alphanumeric()
            || !b[i - 1].is_ascii_alphanumeric()
            || b[i].is_ascii_digit() != b[i - 1].is_ascii_digit()
            || (b[i].is_ascii_uppercase() && b[i - 1].is_ascii_lowercase());
        if split {
            if b[start..i].iter().all(u8::is_ascii_alphanumeric) && start < i {
                out.push(&id[start..i]);
            }
            start = if i < b.len() && !b[i].is_ascii_alphanumeric() {
                i + 1
            } else {
                i
            };
        }
    }
    out
}

/// Checks that an ID is a code, not a name: it holds at least one digit, none of its parts
/// is a common first name ([`COMMON_FIRST_NAMES`]), and it holds no date (a year 1900 to
/// 2099 followed by a month and a day, as in a date of birth). A site whose own scheme
/// breaks this rule adds patients with `--allow-id` (the characters are still checked).
pub fn check_id_is_code(id: &str) -> Result<(), StoreError> {
    check_patient_id(id)?;
    let bad = |why| StoreError::BadPatientId {
        id: id.chars().take(40).collect(),
        why,
    };
    if !id.bytes().any(|c| c.is_ascii_digit()) {
        return Err(bad(
            "it holds no digit, so it may be a name (a code such as P017 has one; --allow-id accepts a site's own scheme)",
        ));
    }
    let parts = parts(id);
    if parts.iter().any(|p| {
        let p = p.to_ascii_lowercase();
        COMMON_FIRST_NAMES.contains(&p.as_str())
    }) {
        return Err(bad(
            "it holds a common first name (--allow-id accepts a site's own scheme)",
        ));
    }
    let digits: Vec<&str> = parts
        .iter()
        .copied()
        .filter(|p| p.bytes().all(|c| c.is_ascii_digit()))
        .collect();
    let date_in = |s: &str| {
        s.len() >= 8
            && (0..=s.len() - 8).any(|k| {
                let (y, m, d) = (&s[k..k + 4], &s[k + 4..k + 6], &s[k + 6..k + 8]);
                is_date(y, m, d)
            })
    };
    let split_date = digits.windows(3).any(|w| {
        w[0].len() == 4 && w[1].len() == 2 && w[2].len() == 2 && is_date(w[0], w[1], w[2])
    });
    if split_date || digits.iter().any(|d| date_in(d)) {
        return Err(bad(
            "it holds a date, which may be a date of birth (--allow-id accepts a site's own scheme)",
        ));
    }
    Ok(())
}

fn is_date(y: &str, m: &str, d: &str) -> bool {
    let n = |s: &str| s.parse::<u32>().unwrap_or(0);
    (1900..=2099).contains(&n(y)) && (1..=12).contains(&n(m)) && (1..=31).contains(&n(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patient_ids_are_short_codes() {
        for ok in ["P01", "a", "site-3_017", "X".repeat(32).as_str()] {
            assert!(check_patient_id(ok).is_ok(), "{ok}");
        }
        for bad in ["", "Jane Doe", "é1", "-x", "_x", "a/b", &"X".repeat(33)] {
            assert!(check_patient_id(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn codes_are_not_names() {
        for ok in [
            "P017",
            "site2-017",
            "P-07",
            "GONE42",
            "KEEP01",
            "S3-2026",
            "A1B2C3",
        ] {
            assert!(check_id_is_code(ok).is_ok(), "{ok}");
        }
        for bad in [
            "Jane_Doe",
            "MariaRossi",
            "Doe-Jane-1975-03-02",
            "jane2",
            "P19750302",
            "DOE-19750302",
            "FREE",
        ] {
            assert!(check_id_is_code(bad).is_err(), "{bad}");
        }
        assert_eq!(parts("MariaRossi2"), ["Maria", "Rossi", "2"]);
        // docs/sessions.md gives the count
        assert_eq!(COMMON_FIRST_NAMES.len(), 205);
        assert_eq!(parts("Doe-Jane-1975"), ["Doe", "Jane", "1975"]);
    }
}
