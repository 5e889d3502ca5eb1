//! The sensor layer's error: what keeps an acquisition from producing a cloud.
//!
//! A scene where a sensor sees little or nothing is not an error (the cloud is small or empty);
//! these are broken settings, inconsistent buffers or an unavailable renderer. Each variant names
//! the scene or the file it concerns, keeps the sensor's own error as its source and says where
//! to look.

use crate::geometry::camera::StereoError;
use crate::sensor::laser::LaserError;
use crate::sensor::stereo::render::RenderError;
use std::path::PathBuf;

/// Why an acquisition (or the lab's sensors) could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum SensorError {
    /// A file under `models/` describes the lab's sensors wrongly (the laser's aim or window,
    /// the stereo rig): the crate error names the file, the field and what was expected.
    #[error(transparent)]
    Config(#[from] crate::Error),
    /// The stereo matcher cannot be set up for the lab's rig and the sensor settings.
    #[error(
        "{path}: stereo {stage}: {source}: check the `stereo` table there and the sensor settings' \
         `sgm` and `stereo_depth_range_m`"
    )]
    StereoSetup {
        /// The world file the rig comes from (`models/world.toml`).
        path: PathBuf,
        /// What was being set up (`rectification`, `disparity range`, `matcher`).
        stage: &'static str,
        /// The stereo error.
        #[source]
        source: StereoError,
    },
    /// The laser scan failed: a scanner setting or the surface optics are out of range.
    #[error(
        "laser scan of scene `{scene}`: {source}: check the sensor settings' `laser` table and the \
         objects' optics under models/"
    )]
    Laser {
        /// The scene's name.
        scene: String,
        /// The laser's error.
        #[source]
        source: LaserError,
    },
    /// The stereo pair could not be rendered (MuJoCo's offscreen renderer).
    #[error("rendering the stereo pair of scene `{scene}`: {source}")]
    Render {
        /// The scene's name.
        scene: String,
        /// The renderer's error (its message says how to make rendering available).
        #[source]
        source: RenderError,
    },
    /// Stereo matching or its quality measurement failed on the rendered pair: the images, the
    /// rig and the matcher's settings disagree.
    #[error(
        "stereo {stage} of scene `{scene}`: {source}: the rendered images must match the rig of \
         models/world.toml (`stereo` width and height) and the sensor settings' `sgm`"
    )]
    Stereo {
        /// The scene's name.
        scene: String,
        /// The step (`matching`, `quality`).
        stage: &'static str,
        /// The stereo error.
        #[source]
        source: StereoError,
    },
}

impl From<SensorError> for crate::Error {
    /// A [`SensorError::Config`] is the file error it carries; the others are kept whole in
    /// [`crate::Error::Simulator`].
    fn from(e: SensorError) -> Self {
        match e {
            SensorError::Config(e) => e,
            other => crate::Error::simulator(other),
        }
    }
}
