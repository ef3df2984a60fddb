//! Binning schemes: which channels a spatiogram has and how values fall into bins.
//!
//! The scheme is data that travels with every spatiogram (its name is part of the
//! wire format), so two spatiograms built differently are never compared silently.

use std::sync::Arc;

use super::error::{Result, SpatiogramError};

/// Largest number of bins per channel a scheme may have; bounds memory per spatiogram.
pub const MAX_BINS_PER_CHANNEL: u16 = 256;

/// One channel of a scheme: `bins` equal bins over `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelSpec {
    pub name: &'static str,
    pub bins: u16,
    pub lo: f64,
    pub hi: f64,
}

impl ChannelSpec {
    /// Bin of a value, or `None` when the value is absent (non-finite) or outside the range.
    /// The top edge belongs to the last bin, so `r = 1` (pure red) is counted.
    pub fn bin_of(&self, value: f64) -> Option<u16> {
        if !value.is_finite() || value < self.lo || value > self.hi {
            return None;
        }
        let t = (value - self.lo) / (self.hi - self.lo);
        let bin = (t * f64::from(self.bins)) as u16;
        Some(bin.min(self.bins - 1))
    }
}

/// What the third channel of an rgY-family scheme measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Luma {
    /// Y = 0.299R + 0.587G + 0.114B over [0, 256) (`rgY<bins>`, the paper's).
    #[default]
    Absolute,
    /// Y divided by the median Y of the landmark's points, over [0, `RELATIVE_LUMA_MAX`]
    /// (`rgYn<bins>`): invariant to sensor gain and overall light level. The pipeline
    /// computes the values; a scheme only says which kind a spatiogram holds.
    Relative,
}

/// Upper end of the relative-luma channel: brighter points fall into its last bin.
pub const RELATIVE_LUMA_MAX: f64 = 2.5;

/// A binning scheme. Cheap to clone (shared).
#[derive(Debug, Clone, PartialEq)]
pub struct Scheme {
    name: Arc<str>,
    channels: Arc<[ChannelSpec]>,
    luma: Luma,
}

impl Default for Scheme {
    /// `rgY32`: the paper's scheme and the SPEC's default.
    fn default() -> Self {
        Self::rgy(32).expect("32 bins is a valid rgY scheme")
    }
}

impl Scheme {
    /// The rgY family: chromaticities r, g over [0, 1] and luma Y over [0, 256).
    pub fn rgy(bins: u16) -> Result<Self> {
        Self::rgy_family(bins, Luma::Absolute)
    }

    /// The relative-luma variant `rgYn<bins>`: r, g as in rgY, and Y / median Y of
    /// the landmark's points over [0, [`RELATIVE_LUMA_MAX`]] in the channel `Yn`.
    pub fn rgyn(bins: u16) -> Result<Self> {
        Self::rgy_family(bins, Luma::Relative)
    }

    fn rgy_family(bins: u16, luma: Luma) -> Result<Self> {
        let family = match luma {
            Luma::Absolute => "rgY",
            Luma::Relative => "rgYn",
        };
        if bins == 0 || bins > MAX_BINS_PER_CHANNEL {
            return Err(SpatiogramError::invalid(
                "scheme",
                format!("{family} needs 1..={MAX_BINS_PER_CHANNEL} bins per channel, got {bins}"),
            ));
        }
        let third = match luma {
            Luma::Absolute => ChannelSpec {
                name: "Y",
                bins,
                lo: 0.0,
                hi: 256.0,
            },
            Luma::Relative => ChannelSpec {
                name: "Yn",
                bins,
                lo: 0.0,
                hi: RELATIVE_LUMA_MAX,
            },
        };
        let unit = |name| ChannelSpec {
            name,
            bins,
            lo: 0.0,
            hi: 1.0,
        };
        Ok(Self {
            name: format!("{family}{bins}").into(),
            channels: vec![unit("r"), unit("g"), third].into(),
            luma,
        })
    }

    /// Parse a scheme name such as `rgY32` or `rgYn32`.
    pub fn parse(name: &str) -> Result<Self> {
        let unknown = || {
            SpatiogramError::invalid(
                "scheme",
                format!(
                    "unknown binning scheme {name:?} (expected rgY<bins> or rgYn<bins>, e.g. rgY32)"
                ),
            )
        };
        let (luma, bins) = match name.strip_prefix("rgYn") {
            Some(bins) => (Luma::Relative, bins),
            None => (
                Luma::Absolute,
                name.strip_prefix("rgY").ok_or_else(unknown)?,
            ),
        };
        if bins.is_empty() || !bins.bytes().all(|b| b.is_ascii_digit()) {
            return Err(unknown());
        }
        let bins: u16 = bins.parse().map_err(|_| unknown())?;
        Self::rgy_family(bins, luma)
    }

    /// Which luma the third channel holds.
    pub fn luma(&self) -> Luma {
        self.luma
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn channels(&self) -> &[ChannelSpec] {
        &self.channels
    }

    /// Error unless `other` is the same scheme.
    pub fn ensure_same(&self, other: &Scheme) -> Result<()> {
        if self.name == other.name {
            Ok(())
        } else {
            Err(SpatiogramError::SchemeMismatch {
                left: self.name.to_string(),
                right: other.name.to_string(),
            })
        }
    }
}

/// rgY of an 8-bit RGB pixel (SPEC §3.5). Chromaticities of a black pixel are
/// undefined and come back as NaN, which the builders treat as "not in this channel".
pub fn rgy_of_rgb(red: u8, green: u8, blue: u8) -> [f64; 3] {
    let (r, g, b) = (f64::from(red), f64::from(green), f64::from(blue));
    let sum = r + g + b;
    let luma = 0.299 * r + 0.587 * g + 0.114 * b;
    if sum == 0.0 {
        [f64::NAN, f64::NAN, luma]
    } else {
        [r / sum, g / sum, luma]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_rgy_names_and_rejects_others() {
        assert_eq!(Scheme::parse("rgY32").unwrap(), Scheme::default());
        assert_eq!(Scheme::parse("rgY16").unwrap().channels()[2].bins, 16);
        let relative = Scheme::parse("rgYn32").unwrap();
        assert_eq!(relative, Scheme::rgyn(32).unwrap());
        assert_eq!(relative.name(), "rgYn32");
        assert_eq!(relative.luma(), Luma::Relative);
        assert_eq!(relative.channels()[2].name, "Yn");
        assert_eq!(Scheme::default().luma(), Luma::Absolute);
        assert!(Scheme::default().ensure_same(&relative).is_err());
        for bad in [
            "", "rgY", "rgY0", "rgY300", "RGB32", "rgY-3", "rgY 32", "rgYn", "rgYn0", "rgYnn32",
        ] {
            let err = Scheme::parse(bad).unwrap_err();
            assert_eq!(err.field(), Some("scheme"), "{bad}");
        }
    }

    #[test]
    fn bins_cover_the_closed_range() {
        let r = Scheme::default().channels()[0];
        assert_eq!(r.bin_of(0.0), Some(0));
        assert_eq!(r.bin_of(1.0), Some(31));
        assert_eq!(r.bin_of(0.5), Some(16));
        assert_eq!(r.bin_of(f64::NAN), None);
        assert_eq!(r.bin_of(1.5), None);
        let y = Scheme::default().channels()[2];
        assert_eq!(y.bin_of(255.0), Some(31));
        assert_eq!(y.bin_of(7.99), Some(0));
        assert_eq!(y.bin_of(8.0), Some(1));
    }

    #[test]
    fn rgy_is_gain_invariant_in_chromaticity() {
        let a = rgy_of_rgb(40, 80, 20);
        let b = rgy_of_rgb(80, 160, 40);
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        assert!((b[2] - 2.0 * a[2]).abs() < 1e-9);
        let black = rgy_of_rgb(0, 0, 0);
        assert!(black[0].is_nan() && black[1].is_nan() && black[2] == 0.0);
    }
}
