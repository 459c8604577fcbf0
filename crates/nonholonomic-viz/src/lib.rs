//! Pictures for `nonholonomic`: time-response plots and stacked panels,
//! heat maps with a colour bar (viridis), animations (GIF) and stroboscopic
//! SVGs drawn from scene data, and self-contained HTML report pages.
//!
//! Everything here is fed by trajectories, names, units and the plain scene
//! data of [`nonholonomic_models::scene`]; nothing here knows model kinds.
//! Text is drawn with an embedded font (DejaVu Sans, see
//! `assets/DejaVuSans-LICENSE.txt`), so PNG and GIF output needs no system
//! fonts.

#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use thiserror::Error;

pub mod animate;
pub mod colormap;
mod font;
pub mod heat;
pub mod html;
pub(crate) mod limits;
pub mod outcome;
pub mod plot;
pub mod ticks;

pub use animate::{MANEUVER_SIZE, SCENE_SIZE, render_scene_frame, write_maneuver, write_scene};
pub use heat::{HeatMap, VerticalLines, write_heat_map};
pub use html::{Page, escape};
pub use nonholonomic_models::scene;
pub use outcome::{
    Report, ReportError, write_animation, write_report, write_sampled, write_sigma_map,
};
pub use plot::{Panel, PanelSeries, PlotSpec, SIZE, write_panels, write_plot};

/// Errors in drawing or writing pictures.
#[derive(Debug, Error)]
pub enum VizError {
    /// The file name does not end in an accepted extension.
    #[error("cannot write '{path}': give a file name ending in {allowed}")]
    Extension {
        /// The file asked for.
        path: PathBuf,
        /// The accepted extensions, e.g. ".svg or .png".
        allowed: String,
    },
    /// The drawing backend failed (e.g. the file cannot be written).
    #[error("cannot draw '{path}': {message}")]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("cannot {action} '{path}': {source}")]
    Io {
        /// "read" or "write".
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The input has nothing to draw, or does not fit together.
    #[error("nothing to draw: {0}")]
    BadInput(String),
}

/// Output formats, chosen by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Format {
    /// Scalable vector graphics (.svg).
    Svg,
    /// Portable network graphics (.png).
    Png,
    /// Animated GIF (.gif, animations only).
    Gif,
}

impl Format {
    /// The file extension, with its dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Svg => ".svg",
            Format::Png => ".png",
            Format::Gif => ".gif",
        }
    }
}

/// The format named by `path`'s extension (case-insensitive), among `allowed`.
pub fn format_of(path: &Path, allowed: &[Format]) -> Result<Format, VizError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let found = match ext.as_deref() {
        Some("svg") => Some(Format::Svg),
        Some("png") => Some(Format::Png),
        Some("gif") => Some(Format::Gif),
        _ => None,
    };
    match found {
        Some(f) if allowed.contains(&f) => Ok(f),
        _ => {
            let names: Vec<&str> = allowed.iter().map(|f| f.extension()).collect();
            Err(VizError::Extension {
                path: path.to_path_buf(),
                allowed: names.join(" or "),
            })
        }
    }
}

/// Result of the drawing code inside a backend (plotters' errors boxed).
pub(crate) type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// A [`VizError::Draw`] for `path`.
pub(crate) fn draw_error(path: &Path) -> impl Fn(Box<dyn std::error::Error>) -> VizError + '_ {
    move |e| VizError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Font size of tick labels [px].
pub(crate) const LABEL_FONT: u32 = 14;
/// Font size of axis descriptions [px].
pub(crate) const DESC_FONT: u32 = 15;

/// Line colours (the "tab10" qualitative palette).
pub(crate) const PALETTE: [plotters::style::RGBColor; 6] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(214, 39, 40),
    plotters::style::RGBColor(44, 160, 44),
    plotters::style::RGBColor(148, 103, 189),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(23, 190, 207),
];

/// The text contents of an SVG file's `<text>` elements (for tests).
#[cfg(test)]
pub(crate) fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|chunk| {
            let start = chunk.find('>')? + 1;
            let end = chunk.find("</text>")?;
            chunk.get(start..end).map(|t| t.trim().to_string())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_come_from_the_extension() {
        let p = Path::new("a/b.PNG");
        assert_eq!(
            format_of(p, &[Format::Svg, Format::Png]).ok(),
            Some(Format::Png)
        );
        let e = format_of(Path::new("x.bmp"), &[Format::Svg, Format::Png]);
        let msg = e.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            msg.contains("give a file name ending in .svg or .png"),
            "{msg}"
        );
        assert!(format_of(Path::new("noext"), &[Format::Gif]).is_err());
    }
}
