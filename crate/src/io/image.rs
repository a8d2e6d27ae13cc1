//! Grayscale stripe images (what the structured-light scanner reads) and their PNG files: 8- and
//! 16-bit grayscale in and out.
//!
//! Entry points: [`StripeImage`] (with its [`Pixels`]), the image the scanner reads and the
//! simulator writes; [`read`] (PNG bytes to a [`StripeImage`]; colour images are converted to
//! their luma, 16-bit stays 16-bit) and [`write_png`].

use std::io::Cursor;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{DynamicImage, ExtendedColorType, ImageEncoder, ImageFormat};

use crate::error::{Error, Result};

/// Pixel values of a grayscale image, row-major, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    /// 8-bit, full scale 255.
    Gray8(Vec<u8>),
    /// 16-bit, full scale 65535.
    Gray16(Vec<u16>),
    /// Floating point, full scale 1 (noise-free simulations; written as 16-bit PNG).
    Float(Vec<f32>),
}

/// A grayscale stripe image.
#[derive(Debug, Clone, PartialEq)]
pub struct StripeImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height` values.
    pub pixels: Pixels,
}

impl StripeImage {
    /// The value at (`column`, `row`) as a fraction of full scale; `None` outside the image.
    pub fn value(&self, column: u32, row: u32) -> Option<f64> {
        if column >= self.width || row >= self.height {
            return None;
        }
        let i = row as usize * self.width as usize + column as usize;
        match &self.pixels {
            Pixels::Gray8(p) => p.get(i).map(|&x| x as f64 / 255.0),
            Pixels::Gray16(p) => p.get(i).map(|&x| x as f64 / 65535.0),
            Pixels::Float(p) => p.get(i).map(|&x| x as f64),
        }
    }

    /// The number of values, which must be `width * height`.
    pub fn len(&self) -> usize {
        match &self.pixels {
            Pixels::Gray8(p) => p.len(),
            Pixels::Gray16(p) => p.len(),
            Pixels::Float(p) => p.len(),
        }
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The eight bytes every PNG file starts with.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// Reads a PNG image as a grayscale stripe image. 8-bit images (and 8-bit colour, converted to
/// luma) give [`Pixels::Gray8`], 16-bit ones [`Pixels::Gray16`]. `file` names the image in
/// errors.
pub fn read(bytes: &[u8], file: &str) -> Result<StripeImage> {
    let bad = |fault: String| Error::Image {
        file: file.into(),
        fault,
    };
    if !bytes.starts_with(&PNG_SIGNATURE) {
        return Err(bad(if bytes.is_empty() {
            "the file is empty".into()
        } else {
            "it is not a PNG file (it does not start with the PNG signature): save the camera's image as 8- or 16-bit grayscale PNG".into()
        }));
    }
    let decoded = image::load_from_memory_with_format(bytes, ImageFormat::Png)
        .map_err(|e| bad(format!("the PNG data is truncated or corrupt ({e})")))?;
    let (width, height) = (decoded.width(), decoded.height());
    let pixels = match decoded {
        DynamicImage::ImageLuma8(b) => Pixels::Gray8(b.into_raw()),
        DynamicImage::ImageLuma16(b) => Pixels::Gray16(b.into_raw()),
        other => {
            let sixteen = matches!(
                other.color(),
                image::ColorType::La16
                    | image::ColorType::Rgb16
                    | image::ColorType::Rgba16
                    | image::ColorType::Rgb32F
                    | image::ColorType::Rgba32F
            );
            if sixteen {
                Pixels::Gray16(other.to_luma16().into_raw())
            } else {
                Pixels::Gray8(other.to_luma8().into_raw())
            }
        }
    };
    let image = StripeImage {
        width,
        height,
        pixels,
    };
    if image.is_empty() || image.len() != width as usize * height as usize {
        return Err(bad(format!(
            "the image has no usable pixels ({width} x {height})"
        )));
    }
    Ok(image)
}

/// Writes a stripe image as grayscale PNG: 8-bit for [`Pixels::Gray8`], 16-bit for
/// [`Pixels::Gray16`] and for [`Pixels::Float`] (clamped to [0, 1], scaled to 65535). Fast
/// compression.
pub fn write_png(image: &StripeImage) -> Vec<u8> {
    let (bytes, color): (Vec<u8>, ExtendedColorType) = match &image.pixels {
        Pixels::Gray8(p) => (p.clone(), ExtendedColorType::L8),
        Pixels::Gray16(p) => (
            p.iter().flat_map(|v| v.to_ne_bytes()).collect(),
            ExtendedColorType::L16,
        ),
        Pixels::Float(p) => (
            p.iter()
                .flat_map(|&v| ((v.clamp(0.0, 1.0) * 65535.0).round() as u16).to_ne_bytes())
                .collect(),
            ExtendedColorType::L16,
        ),
    };
    let mut out = Vec::new();
    let encoder = PngEncoder::new_with_quality(
        Cursor::new(&mut out),
        CompressionType::Fast,
        FilterType::Adaptive,
    );
    // The buffer has exactly width * height samples of the declared type, the one condition
    // under which the encoder can fail on an in-memory writer.
    if image.len() == image.width as usize * image.height as usize {
        let _ = encoder.write_image(&bytes, image.width, image.height, color);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_8_and_16_bit() {
        for pixels in [
            Pixels::Gray8((0..12).map(|i| i as u8 * 20).collect()),
            Pixels::Gray16((0..12).map(|i| i as u16 * 5000 + 7).collect()),
        ] {
            let image = StripeImage {
                width: 4,
                height: 3,
                pixels,
            };
            let back = read(&write_png(&image), "a.png").unwrap();
            assert_eq!(back, image);
        }
    }

    #[test]
    fn rejects_non_png_and_truncated() {
        let e = read(b"P5 4 3 255", "a.png").unwrap_err().to_string();
        assert!(e.contains("not a PNG") && e.ends_with("a.png"), "{e}");
        let image = StripeImage {
            width: 4,
            height: 3,
            pixels: Pixels::Gray8(vec![9; 12]),
        };
        let png = write_png(&image);
        let e = read(&png[..png.len() / 2], "b.png")
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated") && e.ends_with("b.png"), "{e}");
    }
}
