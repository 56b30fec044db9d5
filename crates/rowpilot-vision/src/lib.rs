//! # rowpilot-vision: crop-row detection in pure Rust
//!
//! The thesis's pipeline (chapter 2, sections 5.3–5.5, 8.1, 8.3) and a detector of our own, with no OpenCV and
//! no I/O: images come in as borrowed views (from an iceoryx2 sample, a numpy array or a decoded file), work
//! buffers are owned by the detector and reused, so a detection allocates nothing after the first frame of a size.
//!
//! * [`image`]: borrowed RGB8 / Gray8 views with strides, and owned planes.
//! * [`color`]: RGB→HSV (OpenCV's 8-bit ranges, H in [0, 180)), excess green ExG = 2g − r − b and ExG − ExR.
//! * [`pixfmt`]: camera pixel formats (YUYV 4:2:2, planar 4:2:0/4:2:2/4:4:4, BT.601) → RGB8.
//! * [`threshold`]: fixed, Otsu, and the inverse adaptive mean threshold (eq. 8.1) on an integral image.
//! * [`vp`]: rowpilot's own detector: every row is a line through one vanishing point; the vanishing point is
//!   the one that makes the plants' bottom-row intercepts most concentrated; rows are the peaks of that
//!   distribution; the centre row's position is the weighted median of its own plants (a band least-squares
//!   fit, the idea of the thesis's Method 2, is an option).

mod bitmorph;
pub mod chessboard;
pub mod color;
pub mod draw;
pub mod geometry;
pub mod histogram;
pub mod hough;
pub mod image;
pub mod lines;
pub mod morphology;
pub mod mosaic;
pub mod pixfmt;
pub mod plants;
pub mod roi;
pub mod rownet;
mod simd;
pub mod thesis;
pub mod threshold;
pub mod vp;
pub mod warp;

pub use image::{GrayImage, GrayView, ImageError, RgbView};
pub use lines::Segment;
pub use morphology::Morphology;
pub use roi::Roi;
pub use thesis::{ThesisConfig, ThesisDetector, ThesisMethod};
pub use vp::{Detection, VpConfig, VpDetector};
