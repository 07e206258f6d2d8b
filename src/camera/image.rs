//! Image buffers as the camera delivers them: row-major, row 0 at the top.

use serde::{Deserialize, Serialize};

/// A depth frame: planar depth z in metres (f32), `0.0` where the sensor has no return.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` depths, row-major, metres; 0 = invalid.
    pub data: Vec<f32>,
}

impl DepthImage {
    /// An all-invalid frame.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0.0; width * height] }
    }

    /// Depth at (u, v) in metres, `0.0` when invalid or out of bounds.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> f32 {
        if u < self.width && v < self.height { self.data[v * self.width + u] } else { 0.0 }
    }

    /// True when the pixel holds a usable depth (finite, > 0).
    #[inline]
    pub fn is_valid(&self, u: usize, v: usize) -> bool {
        let d = self.get(u, v);
        d.is_finite() && d > 0.0
    }

    /// Fraction of valid pixels.
    pub fn valid_fraction(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().filter(|d| d.is_finite() && **d > 0.0).count() as f64 / self.data.len() as f64
    }

    /// Minimum and maximum valid depth, metres; `None` when no pixel is valid.
    pub fn range(&self) -> Option<(f32, f32)> {
        let mut it = self.data.iter().copied().filter(|d| d.is_finite() && *d > 0.0);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), d| (lo.min(d), hi.max(d))))
    }

    /// Depth in millimetres as 16-bit values (0 = invalid), like a Kinect's registered depth.
    pub fn to_millimetres(&self) -> Vec<u16> {
        self.data
            .iter()
            .map(|d| if d.is_finite() && *d > 0.0 { (d * 1000.0).round().clamp(0.0, 65535.0) as u16 } else { 0 })
            .collect()
    }
}

/// An 8-bit RGB frame, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

/// An 8-bit grayscale frame (the Kinect IR image), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` intensities.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// Luma of an RGB image (ITU-R BT.601 weights).
    pub fn from_rgb(rgb: &RgbImage) -> Self {
        let data = rgb
            .data
            .chunks_exact(3)
            .map(|p| (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32).round().clamp(0.0, 255.0) as u8)
            .collect();
        Self { width: rgb.width, height: rgb.height, data }
    }

    /// Intensity at (u, v); 0 out of bounds.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> u8 {
        if u < self.width && v < self.height { self.data[v * self.width + u] } else { 0 }
    }
}

/// The bounding box of row spans (as for [`grow_spans`]) of a `w`×`h` image, each clipped to
/// it: `(u0, u1, v0, v1)`, the columns `u0..u1` of the rows `v0..v1`; `None` when they hold no
/// pixel.
pub fn span_bounds(spans: &[(usize, usize)], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let rows: Vec<usize> = (0..spans.len().min(h)).filter(|&v| spans[v].0 < spans[v].1.min(w)).collect();
    let u0 = rows.iter().map(|&v| spans[v].0).min()?;
    let u1 = rows.iter().map(|&v| spans[v].1.min(w)).max()?;
    Some((u0, u1, *rows.first()?, *rows.last()? + 1))
}

/// Row spans of a `width`-pixel image (`spans[v] = (lo, hi)`: the columns `lo..hi` of row `v`;
/// `lo ≥ hi`: none) grown by `by` pixels every way: row `v` of the result, for `v < rows`, is
/// the hull of the spans of rows `v − by ..= v + by` (those below `rows`; rows past the end of
/// `spans` have none), each clipped to the image, widened by `by` columns on either side and
/// clipped again; `(0, 0)` where no such row has a span.
pub fn grow_spans(spans: &[(usize, usize)], rows: usize, width: usize, by: usize) -> Vec<(usize, usize)> {
    (0..rows)
        .map(|v| {
            let near = spans.iter().take((v + by + 1).min(rows)).skip(v.saturating_sub(by));
            let (lo, hi) = near
                .map(|&(a, b)| (a.min(width), b.min(width)))
                .filter(|(a, b)| a < b)
                .fold((usize::MAX, 0), |(lo, hi), (a, b)| (lo.min(a), hi.max(b)));
            if lo < hi { (lo.saturating_sub(by), (hi + by).min(width)) } else { (0, 0) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_and_valid_fraction_skip_invalid() {
        let mut d = DepthImage::new(2, 2);
        d.data = vec![0.0, 1.5, f32::NAN, 2.0];
        assert_eq!(d.range(), Some((1.5, 2.0)));
        assert!((d.valid_fraction() - 0.5).abs() < 1e-12);
        assert_eq!(d.to_millimetres(), vec![0, 1500, 0, 2000]);
        assert_eq!(DepthImage::new(3, 1).range(), None);
    }

    #[test]
    fn spans_grow_by_rows_and_columns_within_the_image() {
        // rows 0..5 of a 10-pixel image: a span at row 1, an empty one at row 2, one past the
        // image's right edge at row 3, none given for row 4
        let spans = [(0, 0), (4, 6), (7, 3), (8, 15)];
        assert_eq!(grow_spans(&spans, 5, 10, 0), vec![(0, 0), (4, 6), (0, 0), (8, 10), (0, 0)]);
        assert_eq!(grow_spans(&spans, 5, 10, 1), vec![(3, 7), (3, 7), (3, 10), (7, 10), (7, 10)]);
        assert_eq!(grow_spans(&spans, 2, 10, 5), vec![(0, 10), (0, 10)]);
        assert_eq!(grow_spans(&[], 2, 10, 3), vec![(0, 0), (0, 0)]);
    }
}
