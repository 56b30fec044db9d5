//! Borrowed image views with strides, and owned grey planes.
//!
//! Pixel `(x, y)` of an RGB8 view is at byte `y * stride + 3 * x`. Views never own pixels, so data from shared
//! memory or numpy is used in place.

/// Why an image cannot be viewed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// Zero width or height.
    #[error("empty image ({width}x{height})")]
    Empty {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
    },
    /// The stride is smaller than a row.
    #[error("stride {stride} is smaller than a row of {row} bytes")]
    Stride {
        /// Given stride.
        stride: usize,
        /// Bytes of one row.
        row: usize,
    },
    /// A window reaches outside its image.
    #[error(
        "window {width}x{height} at ({x}, {y}) does not fit a {image_width}x{image_height} image"
    )]
    Window {
        /// Left column of the window.
        x: usize,
        /// Top row of the window.
        y: usize,
        /// Window width.
        width: usize,
        /// Window height.
        height: usize,
        /// Image width.
        image_width: usize,
        /// Image height.
        image_height: usize,
    },
    /// The buffer is shorter than the image.
    #[error("buffer of {len} bytes is too short for {need} bytes")]
    Short {
        /// Given length.
        len: usize,
        /// Needed length.
        need: usize,
    },
}

fn check(
    len: usize,
    width: usize,
    height: usize,
    stride: usize,
    bpp: usize,
) -> Result<(), ImageError> {
    if width == 0 || height == 0 {
        return Err(ImageError::Empty { width, height });
    }
    let row = width.checked_mul(bpp).ok_or(ImageError::Short {
        len,
        need: usize::MAX,
    })?;
    if stride < row {
        return Err(ImageError::Stride { stride, row });
    }
    let need = stride
        .checked_mul(height - 1)
        .and_then(|v| v.checked_add(row))
        .ok_or(ImageError::Short {
            len,
            need: usize::MAX,
        })?;
    if len < need {
        return Err(ImageError::Short { len, need });
    }
    Ok(())
}

/// A borrowed RGB8 image.
#[derive(Clone, Copy, Debug)]
pub struct RgbView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> RgbView<'a> {
    /// A view of `data` with the given size and row stride in bytes.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, ImageError> {
        check(data.len(), width, height, stride, 3)?;
        Ok(RgbView {
            data,
            width,
            height,
            stride,
        })
    }

    /// A tightly packed view (`stride = 3 * width`).
    pub fn packed(data: &'a [u8], width: usize, height: usize) -> Result<Self, ImageError> {
        Self::new(data, width, height, width.saturating_mul(3))
    }

    /// Width (px).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height (px).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row stride (bytes).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The bytes of row `y` (3 × width).
    #[inline]
    pub fn row(&self, y: usize) -> &'a [u8] {
        let s = y * self.stride;
        &self.data[s..s + 3 * self.width]
    }

    /// The whole underlying slice (rows at `stride`; at least `stride · (h − 1) + 3 w` bytes).
    #[inline]
    pub(crate) fn data(&self) -> &'a [u8] {
        self.data
    }

    /// The `width × height` pixels from `(x, y)` on, as a view of the same bytes (no copy); `Err` when that
    /// window does not lie inside the image or is empty.
    pub fn window(
        &self,
        x: usize,
        y: usize,
        width: usize,
        height: usize,
    ) -> Result<RgbView<'a>, ImageError> {
        if x.saturating_add(width) > self.width || y.saturating_add(height) > self.height {
            return Err(ImageError::Window {
                x,
                y,
                width,
                height,
                image_width: self.width,
                image_height: self.height,
            });
        }
        let start = if width == 0 || height == 0 {
            0
        } else {
            y * self.stride + 3 * x
        };
        RgbView::new(&self.data[start..], width, height, self.stride)
    }

    /// Pixel `(x, y)` as `[r, g, b]`.
    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = y * self.stride + 3 * x;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// A borrowed single-channel 8-bit image.
#[derive(Clone, Copy, Debug)]
pub struct GrayView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayView<'a> {
    /// A view of `data` with the given size and row stride.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, ImageError> {
        check(data.len(), width, height, stride, 1)?;
        Ok(GrayView {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width (px).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height (px).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `y`.
    #[inline]
    pub fn row(&self, y: usize) -> &'a [u8] {
        let s = y * self.stride;
        &self.data[s..s + self.width]
    }
}

/// An owned single-channel plane (8-bit), reused between frames.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GrayImage {
    /// Pixels, row-major, `width * height`.
    pub data: Vec<u8>,
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
}

impl GrayImage {
    /// A zeroed plane.
    pub fn new(width: usize, height: usize) -> Self {
        GrayImage {
            data: vec![0; width * height],
            width,
            height,
        }
    }

    /// Resizes (reallocating only when growing) and leaves the contents unspecified.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }

    /// A view of this plane.
    pub fn view(&self) -> GrayView<'_> {
        GrayView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: self.width,
        }
    }

    /// Pixel `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_check_their_buffers() {
        let buf = vec![0u8; 10 * 4 * 3];
        assert!(RgbView::packed(&buf, 10, 4).is_ok());
        assert!(matches!(
            RgbView::packed(&buf, 10, 5),
            Err(ImageError::Short { .. })
        ));
        assert!(matches!(
            RgbView::new(&buf, 10, 4, 20),
            Err(ImageError::Stride { .. })
        ));
        assert!(matches!(
            RgbView::packed(&buf, 0, 4),
            Err(ImageError::Empty { .. })
        ));
        // A padded last row may be short: only width * 3 bytes are needed there.
        let padded = vec![0u8; 32 * 3 + 30];
        assert!(RgbView::new(&padded, 10, 4, 32).is_ok());
        let v = RgbView::new(&padded, 10, 4, 32).unwrap();
        assert_eq!(v.row(3).len(), 30);
        assert!(GrayView::new(&buf, usize::MAX, 2, usize::MAX).is_err());
    }

    #[test]
    fn windows_are_the_same_pixels_and_stay_inside() {
        let buf: Vec<u8> = (0..7 * 5 * 3).map(|k| k as u8).collect();
        let v = RgbView::packed(&buf, 7, 5).unwrap();
        let w = v.window(2, 1, 4, 3).unwrap();
        assert_eq!((w.width(), w.height(), w.stride()), (4, 3, 21));
        for y in 0..3 {
            for x in 0..4 {
                assert_eq!(w.pixel(x, y), v.pixel(x + 2, y + 1));
            }
        }
        // The last pixel of the image, and the whole image.
        assert_eq!(v.window(6, 4, 1, 1).unwrap().pixel(0, 0), v.pixel(6, 4));
        assert_eq!(v.window(0, 0, 7, 5).unwrap().row(4), v.row(4));
        for (x, y, ww, hh) in [
            (4, 0, 4, 1),
            (0, 3, 1, 3),
            (usize::MAX, 0, 2, 1),
            (0, 0, 0, 2),
        ] {
            assert!(v.window(x, y, ww, hh).is_err(), "{x} {y} {ww} {hh}");
        }
    }
}
