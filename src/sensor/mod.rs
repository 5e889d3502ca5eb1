//! The simulated sensors that read the MuJoCo scene: the pan/tilt laser range scanner
//! ([`laser`], ray casting) and the stereo camera ([`stereo`]: offscreen rendering of the image
//! pair, then dense matching and triangulation), with their seeded noise models ([`noise`]).

pub mod laser;
pub mod noise;
pub mod stereo;

pub mod acquire;
pub(crate) mod error;
pub mod ground_truth;

pub use acquire::{Acquisition, SensorSettings, acquire};
pub use error::SensorError;
pub use laser::{LaserScan, LaserScanner, LaserStats, RayFilter, scan};

use serde::{Deserialize, Serialize};

/// The sensor data a trial plans on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Modality {
    /// The rotating laser range scanner alone.
    Laser,
    /// Dense stereo alone.
    Stereo,
    /// Laser and stereo superimposed (stereo registered onto laser by ICP).
    Both,
}

impl Modality {
    /// Every modality, in the paper's column order.
    pub const ALL: [Modality; 3] = [Modality::Laser, Modality::Stereo, Modality::Both];

    /// The lowercase name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Modality::Laser => "laser",
            Modality::Stereo => "stereo",
            Modality::Both => "both",
        }
    }

    /// Parses the lowercase name.
    pub fn parse(s: &str) -> Option<Modality> {
        Modality::ALL.iter().copied().find(|m| m.as_str() == s)
    }
}

impl std::fmt::Display for Modality {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
