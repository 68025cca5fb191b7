//! Reading what users write: TOML errors that point at a line without echoing the file,
//! arrays of an exact length, and names that are safe as a file-name component.

use crate::SimError;
use serde::Deserialize;
use serde::de::value::MapAccessDeserializer;
use serde::de::{DeserializeSeed, IntoDeserializer, MapAccess};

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

/// The keys a section kept for itself, with their values, in file order.
pub type OwnKeys = Vec<(String, toml::Value)>;

/// Deserializes a file section that is a core configuration plus keys of its own
/// (`[controller]` is [`ControllerConfig`](cdpr_core::controller::ControllerConfig) plus
/// `initial_weights`): the keys in `own` are taken aside as TOML values, every other key
/// goes to `C`'s own deserializer (its names, defaults, `deny_unknown_fields`), straight
/// from the document, so its errors keep their line and column.
pub fn split_section<'de, A, C>(
    map: A,
    own: &'static [(&'static str, Own)],
    moved: fn(&str) -> Option<String>,
) -> Result<(C, OwnKeys), A::Error>
where
    A: MapAccess<'de>,
    C: Deserialize<'de>,
{
    let mut taken = Vec::new();
    let config = C::deserialize(MapAccessDeserializer::new(Split {
        inner: map,
        own,
        moved,
        taken: &mut taken,
    }))?;
    Ok((config, taken))
}

/// A file section made of a core configuration plus keys of its own; see
/// [`deserialize_section`].
pub trait Section: Default + std::ops::DerefMut<Target = Self::Config> {
    /// The core configuration (its own serde derive reads every other key).
    type Config;
    /// What the section is called in messages ("a [controller] table").
    const EXPECTING: &'static str;
    /// The section's own keys and their types.
    const OWN: &'static [(&'static str, Own)];
    /// The sentence naming the new place of a key that moved elsewhere (`None`: it did
    /// not); such a key is refused with it, and its line.
    fn moved(_key: &str) -> Option<String> {
        None
    }
    /// Sets one of the section's own keys (one of [`Section::OWN`]) from its value.
    fn set_own<E: serde::de::Error>(&mut self, key: &str, value: toml::Value) -> Result<(), E>;
}

/// `Deserialize` of a [`Section`]: its own keys are read aside, the rest is the core
/// configuration's, straight from the document (errors keep their line).
pub fn deserialize_section<'de, D, S>(d: D) -> Result<S, D::Error>
where
    D: serde::Deserializer<'de>,
    S: Section,
    S::Config: Deserialize<'de>,
{
    struct Visitor<S>(std::marker::PhantomData<S>);
    impl<'de, S: Section> serde::de::Visitor<'de> for Visitor<S>
    where
        S::Config: Deserialize<'de>,
    {
        type Value = S;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(S::EXPECTING)
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<S, A::Error> {
            let (config, own) = split_section(map, S::OWN, S::moved)?;
            // the section's defaults for its own keys, the configuration as read
            let mut section = S::default();
            *section = config;
            for (key, value) in own {
                section.set_own(&key, value)?;
            }
            Ok(section)
        }
    }
    d.deserialize_map(Visitor(std::marker::PhantomData))
}

/// `Deref` to the configuration (a section reads as the configuration it carries, field
/// `config`) and `Deserialize` by [`deserialize_section`] for a [`Section`].
#[macro_export]
macro_rules! config_section {
    ($section:ty => $config:ty) => {
        impl std::ops::Deref for $section {
            type Target = $config;
            fn deref(&self) -> &$config {
                &self.config
            }
        }

        impl std::ops::DerefMut for $section {
            fn deref_mut(&mut self) -> &mut $config {
                &mut self.config
            }
        }

        impl<'de> serde::Deserialize<'de> for $section {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                $crate::input::deserialize_section(d)
            }
        }
    };
}

/// The type of a key a section keeps for itself: read as that type straight from the
/// document, so a wrong value is named with its line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Own {
    /// `true` or `false`.
    Bool,
    /// A string.
    String,
}

/// A key taken aside by [`split_section`], as a `T`; the error names the key.
pub fn own_value<T: serde::de::DeserializeOwned, E: serde::de::Error>(
    key: &str,
    value: toml::Value,
) -> Result<T, E> {
    T::deserialize(value).map_err(|e| E::custom(format!("key `{key}`: {}", e.message().trim())))
}

struct Split<'a, A> {
    inner: A,
    own: &'static [(&'static str, Own)],
    moved: fn(&str) -> Option<String>,
    taken: &'a mut OwnKeys,
}

/// Reads a key: one of `own` is taken aside (`Ok(None)`), any other goes to the section's
/// seed, inside the document's own key deserialization so its errors carry the key's line.
struct Peek<'a, K> {
    seed: &'a mut Option<K>,
    own: &'static [(&'static str, Own)],
    moved: fn(&str) -> Option<String>,
    taken: &'a mut Option<(String, Own)>,
}

impl<'de, K: DeserializeSeed<'de>> DeserializeSeed<'de> for Peek<'_, K> {
    type Value = Option<K::Value>;

    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        let key = String::deserialize(d)?;
        if let Some(sentence) = (self.moved)(&key) {
            return Err(serde::de::Error::custom(sentence));
        }
        if let Some(&(_, kind)) = self.own.iter().find(|(k, _)| *k == key) {
            *self.taken = Some((key, kind));
            return Ok(None);
        }
        match self.seed.take() {
            Some(seed) => seed.deserialize(key.into_deserializer()).map(Some),
            None => Err(serde::de::Error::custom("a key was read twice")),
        }
    }
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for Split<'_, A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        let mut seed = Some(seed);
        loop {
            let mut taken = None;
            let peek = Peek {
                seed: &mut seed,
                own: self.own,
                moved: self.moved,
                taken: &mut taken,
            };
            match self.inner.next_key_seed(peek)? {
                None => return Ok(None),
                Some(Some(key)) => return Ok(Some(key)),
                Some(None) => {
                    let (key, kind) = taken.unwrap_or((String::new(), Own::String));
                    let value = match kind {
                        Own::Bool => toml::Value::Boolean(self.inner.next_value()?),
                        Own::String => toml::Value::String(self.inner.next_value()?),
                    };
                    self.taken.push((key, value));
                }
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.inner.next_value_seed(seed)
    }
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
