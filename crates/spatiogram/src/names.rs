//! The names enumerated parameters have in config files and requests
//! (`"normalized"`, `"mean"`, …), written once per enum: `as_str` and `FromStr`
//! both come from the one table [`named_enum!`] is given.

use std::fmt;

/// A name that is none of an enum's names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    pub got: String,
    pub expected: &'static [&'static str],
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let quoted: Vec<String> = self.expected.iter().map(|n| format!("{n:?}")).collect();
        let choices = match quoted.split_last() {
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
            None => String::new(),
        };
        write!(f, "must be {choices}, got {:?}", self.got)
    }
}

impl std::error::Error for UnknownName {}

/// `as_str`, `NAMES` and `FromStr` for a fieldless enum from one table of
/// `Variant => "name"` rows.
#[macro_export]
macro_rules! named_enum {
    ($ty:ty { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// Every name, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// The name this value has in config files and requests.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(<$ty>::$variant => $name),+
                }
            }
        }

        impl ::std::str::FromStr for $ty {
            type Err = $crate::names::UnknownName;

            fn from_str(s: &str) -> ::std::result::Result<Self, Self::Err> {
                match s {
                    $($name => Ok(<$ty>::$variant),)+
                    other => Err($crate::names::UnknownName {
                        got: other.to_string(),
                        expected: <$ty>::NAMES,
                    }),
                }
            }
        }

        impl ::std::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use crate::{Combine, FusionStrategy, Measure};

    #[test]
    fn the_chroma_cue_keeps_r_and_g_of_every_rgy_scheme() {
        use crate::{Scheme, YawCue};
        for scheme in [Scheme::rgy(32).unwrap(), Scheme::rgyn(8).unwrap()] {
            assert_eq!(YawCue::Chroma.channels(&scheme), Some(vec![0, 1]));
            assert_eq!(YawCue::All.channels(&scheme), None);
        }
    }

    #[test]
    fn names_round_trip_and_unknown_ones_list_the_choices() {
        for name in Measure::NAMES {
            assert_eq!(name.parse::<Measure>().unwrap().as_str(), *name);
        }
        assert_eq!("product".parse::<Combine>(), Ok(Combine::Product));
        assert_eq!(FusionStrategy::Cluster.to_string(), "cluster");
        let err = "nope".parse::<Measure>().unwrap_err();
        assert_eq!(
            err.to_string(),
            r#"must be "normalized", "raw" or "colour_weighted", got "nope""#
        );
    }
}
