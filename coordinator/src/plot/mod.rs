//! Plots of studies, written as PNG and SVG pairs: response surfaces and classification maps
//! over two parameters, samples coloured by insertion order, convergence curves, and for
//! one-parameter problems the LLE curve with the metamodel and a bifurcation diagram (the
//! figures of Fuhg & Fau 2019).
//!
//! Every plot is a plain struct of borrowed data that implements [`Figure`]; call
//! [`Figure::save`] with a path stem to write `<stem>.png` and `<stem>.svg` atomically, or
//! [`Figure::render_rgb`] to get the pixels in memory. Inputs are in physical units; axis
//! texts come from the caller through [`Labels`]. Non-finite values (failed evaluations)
//! are skipped, not drawn.
//!
//! Text needs a TrueType font at run time (see [`font_status`]); without one the plots are
//! still written, without any text, and a warning is logged.
//!
//! ```no_run
//! use coordinator::plot::{ClassificationMap, Figure, Labels, SampleOrder, Background};
//! # fn main() -> Result<(), coordinator::plot::PlotError> {
//! # let dir = std::path::Path::new("study");
//! let points: Vec<[f64; 2]> = vec![[0.6, 0.1], [0.9, 0.4]]; // reference (K1, K2)
//! let lle = vec![-0.02, 0.01]; // reference LLE at those points
//! let samples: Vec<[f64; 2]> = vec![[0.7, 0.2]];
//! let labels = Labels::new("P2: reference classification", "K₁ [N/m³]", "K₂ [N/m]");
//! ClassificationMap::new(labels, &points, &lle)
//!     .with_domain(((0.5, 1.0), (0.0, 0.5)))
//!     .save(&dir.join("reference-classification"))?; // writes .png and .svg
//! let bg = Background::Classification { points: &points, values: &lle };
//! let labels = Labels::new("P2: samples", "K₁ [N/m³]", "K₂ [N/m]");
//! SampleOrder::new(labels, &samples, 1, bg).save(&dir.join("samples"))?;
//! # Ok(()) }
//! ```

mod curves;
mod draw;
mod font;
mod maps;
mod output;
mod raster;

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingBackend, IntoDrawingArea, SVGBackend};

pub use curves::{
    Band, BandCurves, BandSeries, BifurcationLle, Convergence, ConvergencePoint, LleCurve,
    Prediction, ReferenceLine, Series,
};
pub use font::{font_status, FontStatus, FONT_ENV, FONT_PATHS};
pub use maps::{Background, ClassificationMap, ResponseSurface, SampleOrder, LLE_CLASSES};

/// Default image size in pixels (width, height).
pub const DEFAULT_SIZE: (u32, u32) = (900, 700);

/// The texts of a plot: title and axis descriptions (with units).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Labels {
    /// Title drawn above the plot.
    pub title: String,
    /// Description of the horizontal axis, e.g. `"K₁ [N/m³]"`.
    pub x: String,
    /// Description of the vertical axis.
    pub y: String,
}

impl Labels {
    /// Labels from a title and the two axis descriptions.
    pub fn new(title: impl Into<String>, x: impl Into<String>, y: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x: x.into(),
            y: y.into(),
        }
    }
}

/// Which of the two files a failure concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The raster image.
    Png,
    /// The vector image.
    Svg,
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Format::Png => "PNG",
            Format::Svg => "SVG",
        })
    }
}

/// Why a plot could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Two inputs that must have one entry per point differ in length.
    #[error("{what}: {found} entries for {expected} points")]
    LengthMismatch {
        /// The input that has the wrong length.
        what: &'static str,
        /// Number of points.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// An input that must not be empty has no finite entry.
    #[error("{what}: no finite data to plot")]
    NoData {
        /// The empty input.
        what: &'static str,
    },
    /// An axis range given by the caller is empty, inverted or not finite.
    #[error("{what}: invalid range [{lo}, {hi}]")]
    InvalidRange {
        /// The axis or range.
        what: &'static str,
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// The output stem has no file name.
    #[error("output stem {path:?} has no file name")]
    BadStem {
        /// The stem given.
        path: PathBuf,
    },
    /// The drawing library failed.
    #[error("drawing the {format} image failed: {detail}")]
    Draw {
        /// Which image.
        format: Format,
        /// The library's message.
        detail: String,
    },
    /// Creating, writing or renaming a file failed.
    #[error("{action} {path:?}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// The two files written by [`Figure::save`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// `<stem>.png`.
    pub png: PathBuf,
    /// `<stem>.svg`.
    pub svg: PathBuf,
}

/// An image in memory, 8-bit RGB, row-major, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `3 · width · height` bytes.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// The colour at column `x`, row `y` (from the top); `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }
}

/// Draw failures inside a backend, before they are tagged with the format.
pub(crate) type DrawResult<DB> =
    Result<(), plotters::drawing::DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A plot that can be drawn on any plotters backend.
///
/// Implementors provide [`Figure::draw_on`]; writing files and rendering to memory are
/// provided.
pub trait Figure {
    /// Checks the inputs and draws the whole plot onto `root` (already filled white).
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError>;

    /// Image size in pixels (width, height).
    fn size(&self) -> (u32, u32) {
        DEFAULT_SIZE
    }

    /// Renders the plot to an RGB buffer (what the PNG file holds).
    fn render_rgb(&self) -> Result<RgbImage, PlotError> {
        let (width, height) = self.size();
        let mut data = vec![255u8; 3 * width as usize * height as usize];
        {
            let root = BitMapBackend::with_buffer(&mut data, (width, height)).into_drawing_area();
            self.draw_on(&root, Format::Png)?;
            root.present().map_err(|e| draw_error(Format::Png, e))?;
        }
        Ok(RgbImage {
            width,
            height,
            data,
        })
    }

    /// Renders the plot to an SVG document.
    fn render_svg(&self) -> Result<String, PlotError> {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, self.size()).into_drawing_area();
            root.fill(&plotters::style::WHITE)
                .map_err(|e| draw_error(Format::Svg, e))?;
            self.draw_on(&root, Format::Svg)?;
            root.present().map_err(|e| draw_error(Format::Svg, e))?;
        }
        Ok(text)
    }

    /// Writes `<stem>.png` and `<stem>.svg` (same content), creating parent directories.
    /// Each file is written to a temporary name in the same directory and renamed, so a
    /// reader never sees a partial file.
    fn save(&self, stem: &Path) -> Result<Written, PlotError> {
        let image = self.render_rgb()?;
        let svg = self.render_svg()?;
        output::write_pair(stem, &image, &svg)
    }
}

pub(crate) fn draw_error<E: std::error::Error + Send + Sync>(
    format: Format,
    e: plotters::drawing::DrawingAreaErrorKind<E>,
) -> PlotError {
    PlotError::Draw {
        format,
        detail: e.to_string(),
    }
}
