//! Propositions, their names and aliases, and labels (sets of true propositions).

use std::fmt;

use thiserror::Error;

/// The most propositions a vocabulary can hold: a [`Label`] is a 64-bit set.
pub const MAX_PROPS: usize = 64;

/// A set of true propositions, as a bitset over the indices of a [`Vocab`].
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Label(pub u64);

impl Label {
    /// The empty label: no proposition is true.
    pub const EMPTY: Label = Label(0);

    /// The label in which only proposition `p` is true.
    pub fn single(p: Prop) -> Label {
        Label(1 << p.0)
    }

    /// Whether proposition `p` is true in this label.
    pub fn contains(self, p: Prop) -> bool {
        self.0 >> p.0 & 1 == 1
    }

    /// This label with `p` made true.
    pub fn with(self, p: Prop) -> Label {
        Label(self.0 | 1 << p.0)
    }

    /// The propositions of this label, in index order.
    pub fn props(self) -> impl Iterator<Item = Prop> {
        let mut bits = self.0;
        std::iter::from_fn(move || {
            if bits == 0 {
                return None;
            }
            let i = bits.trailing_zeros();
            bits &= bits - 1;
            Some(Prop(i as u8))
        })
    }

    /// This label restricted to the propositions of `mask`.
    pub fn restrict(self, mask: Label) -> Label {
        Label(self.0 & mask.0)
    }
}

impl fmt::Debug for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Label({:#b})", self.0)
    }
}

/// The index of a proposition in its [`Vocab`].
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug, serde::Serialize, serde::Deserialize,
)]
pub struct Prop(pub u8);

/// An error in building a vocabulary or reading a label.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum VocabError {
    /// A name or alias that is already taken.
    #[error("proposition `{0}` is defined twice")]
    Duplicate(String),
    /// More than [`MAX_PROPS`] propositions.
    #[error("too many propositions: at most {MAX_PROPS} are supported")]
    TooMany,
    /// A name that is not an identifier `[a-zA-Z_][a-zA-Z0-9_]*`, or a reserved word.
    #[error("`{0}` is not a valid proposition name")]
    BadName(String),
    /// A name that the vocabulary does not know.
    #[error("unknown proposition `{name}` (known: {known})")]
    Unknown {
        /// The name that was looked up.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
}

/// Words of the formula syntax that cannot name a proposition.
pub(crate) const RESERVED: &[&str] = &[
    "X", "WX", "F", "G", "U", "R", "W", "M", "true", "false", "xor",
];

/// Whether `s` is an identifier that may name a proposition.
pub fn is_valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !RESERVED.contains(&s)
}

/// The propositions of a domain: names, with optional one-letter aliases.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Vocab {
    names: Vec<String>,
    aliases: Vec<Option<char>>,
}

impl Vocab {
    /// An empty vocabulary.
    pub fn new() -> Vocab {
        Vocab::default()
    }

    /// A vocabulary of `(name, alias)` pairs, in index order.
    pub fn from_pairs<'a>(
        pairs: impl IntoIterator<Item = (&'a str, Option<char>)>,
    ) -> Result<Vocab, VocabError> {
        let mut v = Vocab::new();
        for (name, alias) in pairs {
            v.add(name, alias)?;
        }
        Ok(v)
    }

    /// Adds a proposition and returns its index.
    pub fn add(&mut self, name: &str, alias: Option<char>) -> Result<Prop, VocabError> {
        if !is_valid_name(name) {
            return Err(VocabError::BadName(name.to_string()));
        }
        if let Some(a) = alias {
            if !is_valid_name(&a.to_string()) {
                return Err(VocabError::BadName(a.to_string()));
            }
        }
        let taken = |s: &str| self.lookup(s).is_some();
        if taken(name) {
            return Err(VocabError::Duplicate(name.to_string()));
        }
        if let Some(a) = alias {
            if taken(&a.to_string()) || a.to_string() == name {
                return Err(VocabError::Duplicate(a.to_string()));
            }
        }
        if self.names.len() == MAX_PROPS {
            return Err(VocabError::TooMany);
        }
        self.names.push(name.to_string());
        self.aliases.push(alias);
        Ok(Prop((self.names.len() - 1) as u8))
    }

    /// The number of propositions.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are no propositions.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The proposition called `s` (by name or by alias).
    pub fn lookup(&self, s: &str) -> Option<Prop> {
        if let Some(i) = self.names.iter().position(|n| n == s) {
            return Some(Prop(i as u8));
        }
        let mut chars = s.chars();
        let (Some(c), None) = (chars.next(), chars.next()) else {
            return None;
        };
        self.aliases
            .iter()
            .position(|a| *a == Some(c))
            .map(|i| Prop(i as u8))
    }

    /// Like [`Vocab::lookup`], with an error that lists the known names.
    pub fn get(&self, s: &str) -> Result<Prop, VocabError> {
        self.lookup(s).ok_or_else(|| VocabError::Unknown {
            name: s.to_string(),
            known: self.names.join(", "),
        })
    }

    /// The name of proposition `p`.
    pub fn name(&self, p: Prop) -> &str {
        &self.names[p.0 as usize]
    }

    /// The alias of proposition `p`, if it has one.
    pub fn alias(&self, p: Prop) -> Option<char> {
        self.aliases[p.0 as usize]
    }

    /// All propositions, in index order.
    pub fn props(&self) -> impl Iterator<Item = Prop> {
        (0..self.names.len()).map(|i| Prop(i as u8))
    }

    /// The label of every proposition.
    pub fn all(&self) -> Label {
        if self.names.len() == 64 {
            Label(u64::MAX)
        } else {
            Label((1u64 << self.names.len()) - 1)
        }
    }

    /// Parses a comma-separated list of proposition names (spaces allowed, empty = no
    /// proposition) into a label.
    pub fn parse_label(&self, s: &str) -> Result<Label, VocabError> {
        let mut label = Label::EMPTY;
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            label = label.with(self.get(part)?);
        }
        Ok(label)
    }

    /// The label written as comma-separated names, `{}` when empty.
    pub fn format_label(&self, label: Label) -> String {
        if label == Label::EMPTY {
            return "{}".to_string();
        }
        label
            .props()
            .filter(|p| (p.0 as usize) < self.len())
            .map(|p| self.name(p))
            .collect::<Vec<_>>()
            .join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_aliases_resolve_to_one_index() {
        let v = Vocab::from_pairs([("got_wood", Some('a')), ("used_toolshed", Some('b'))]).unwrap();
        assert_eq!(v.lookup("got_wood"), Some(Prop(0)));
        assert_eq!(v.lookup("a"), Some(Prop(0)));
        assert_eq!(v.lookup("b"), Some(Prop(1)));
        assert_eq!(v.lookup("c"), None);
        assert_eq!(v.parse_label("a, used_toolshed").unwrap(), Label(0b11));
        assert!(matches!(
            v.parse_label("a,zz"),
            Err(VocabError::Unknown { .. })
        ));
    }

    #[test]
    fn sixty_four_props_fit_and_the_sixty_fifth_is_refused() {
        let mut v = Vocab::new();
        for i in 0..64 {
            v.add(&format!("p{i}"), None).unwrap();
        }
        assert_eq!(v.all(), Label(u64::MAX));
        assert_eq!(v.add("p64", None), Err(VocabError::TooMany));
        assert!(v.parse_label("p63").unwrap().contains(Prop(63)));
    }

    #[test]
    fn bad_and_duplicate_names_are_refused() {
        let mut v = Vocab::new();
        v.add("a", None).unwrap();
        assert!(matches!(v.add("a", None), Err(VocabError::Duplicate(_))));
        assert!(matches!(v.add("F", None), Err(VocabError::BadName(_))));
        assert!(matches!(v.add("1x", None), Err(VocabError::BadName(_))));
    }
}
