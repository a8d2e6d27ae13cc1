//! The structured-light scanner of the paper's step 3 (section 4, eq. 7): one stripe image to a
//! meshed 3D patch in robot coordinates, and a faithful simulator of the scanner.
//!
//! Entry points:
//! - [`Calibration`]: the scanner model (`Ds`, `Dp`, `W`, `P`, image size, principal point,
//!   stripe width, reference stripe), read from JSON with [`Calibration::from_json`]; eq. 7 is
//!   [`Calibration::point_in_scanner`] and its exact inverse [`Calibration::image_of`].
//! - [`reconstruct()`]: a [`StripeImage`] to a [`Reconstruction`] (stripe centres, segments,
//!   indices and the meshed patch in robot coordinates).
//! - [`scan_png`]: PNG bytes in, [`Mesh`] out (the call a wasm binding makes; pair it with
//!   [`Calibration::from_json`] and a pose from [`crate::job::parse_pose`]);
//!   [`scan_images`] merges several images with their poses into one scan.
//! - [`simulate()`]: a mesh, a pose and a calibration to the stripe image the camera would see
//!   and its ground truth ([`Simulation`]).
//! - [`sample_calibration`], [`sample_pose`]: the scanner of the demo job.
//!
//! # The scanner frame and eq. 7
//!
//! Exactly the geometry of eq. 7 (see `METHOD.md`): the calibration plane is `x = 0`; the
//! projector sits at `(Dp, 0, 0)` and the camera at `(Dp, 0, Ds)`, both looking along `-x` with
//! parallel axes; `z` is "up" in the image, `y` is to the image's right. Light plane `n` passes
//! through the projector and meets the calibration plane at `z = W n`, so a point's projector
//! coordinate is `s = z Dp / (W (Dp - x))` and stripe `n` is the plane `s = n`.
//!
//! Pixel `(column, row)` has its centre at those integer coordinates (row 0 at the top of the
//! image, rows growing downwards); with the principal point `(cx, cy)` in the same coordinates,
//! `h = column - cx` and `v = row - cy`. The camera ray of a pixel leaves `(Dp, 0, Ds)` along
//! `(-1, h P, -v P)`, i.e. `Ds - z = v P (Dp - x)` and `y = h P (Dp - x)`. Solving it with the
//! light plane gives eq. 7:
//!
//! ```text
//! x = Dp - Dp Ds / (v P Dp + W n),  y = h P Dp Ds / (v P Dp + W n),  z = W n Ds / (v P Dp + W n)
//! ```
//!
//! **Units.** `Ds`, `Dp` and `W` are millimetres. For `v P Dp` and `W n` to share units, `P`
//! must be dimensionless: **P is the pixel pitch divided by the focal length** (radians per
//! pixel at the image centre; `1/1500` for a 1500 px focal length). In a flat scene the
//! stripes are image rows `W / (P Dp)` pixels apart whatever the depth, and a stripe's row
//! moves with depth (`v = Ds / (P d) - n W / (P Dp)`, `d = Dp - x`), which is why the index of a
//! stripe must come from a reference stripe.
//!
//! `robot_from_scanner` (a rigid 4x4, the scanner on the robot's tool) takes points from this
//! frame to robot coordinates; a reconstructed patch is returned in robot coordinates, mm.
//!
//! # The reference stripe
//!
//! `"reference": {"index": n_ref, "mark": "double_width"}`: stripe `n_ref` is projected twice as
//! wide (full width at half maximum) as the others. A segment is recognised as the reference
//! when, in at least half of the columns (and at least 16) where both its neighbours in the
//! column are measured, its fitted width is at least [`Detection::reference_ratio`] (1.45)
//! times the *wider* of the two; the ratio does not depend on how the surface stretches the
//! pattern, since neighbouring stripes are stretched alike, and comparing with the wider
//! neighbour keeps a stripe next to a compressed face from passing. Indices spread from the
//! reference segments through vertically adjacent segments ([`reconstruct()`]); a connected
//! group whose reference candidates disagree is left unindexed, as is a group with none.
//!
//! # What one uncoded image can and cannot tell
//!
//! Stripe `n`'s row moves with depth, so a stripe's index is known only by counting from the
//! reference across a continuous surface. Where a near surface hides a far one and the camera
//! sees the projector's shadow between them (the projector sits further than the camera from
//! the region the occluder hides, so its shadow reaches beyond what the camera cannot see),
//! the stripes are separated by a dark gap and the two surfaces are indexed separately: the far one from its own reference segment, or not at all. Where the
//! far surface is lit right up to the occluding edge, its stripes continue the near ones out
//! of step; weldpath splits stripes that bend or change brightness there and refuses links
//! that disagree, but a far surface parallel to the near one whose stripes happen to line up
//! within a few tenths of a pixel is indistinguishable from a fold. Place the scanner so that
//! occluding edges cast shadows the camera sees, as [`sample_pose`] does for the sample part.
//!
//! # Points and units of the output
//!
//! The patch is one vertex per indexed stripe centre whose profile is whole (eq. 7, then
//! `robot_from_scanner`), meshed between neighbouring stripes and columns; positions in robot
//! coordinates, mm, `f32`.

pub mod reconstruct;
pub mod simulate;

use glam::{DAffine3, DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::mesh::Mesh;

pub use crate::io::image::{Pixels, StripeImage};
pub use reconstruct::{
    reconstruct, Centre, Detection, Reconstruction, Segment, Stats, Traces, Unindexed,
    UnindexedRegion,
};
pub use simulate::{
    simulate, BitDepth, ImageModel, Score, Simulation, TruthSample, MATCH_PX, NO_STRIPE,
};

/// How the reference stripe is recognised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceMark {
    /// The reference stripe is projected with twice the full width at half maximum of the
    /// others ([`REFERENCE_WIDTH_FACTOR`]).
    DoubleWidth,
}

/// Width of the reference stripe relative to the others (full width at half maximum).
pub const REFERENCE_WIDTH_FACTOR: f64 = 2.0;

/// Longest length a calibration may give (Ds, Dp, W), mm: 100 m.
pub const MAX_LENGTH_MM: f64 = 1e5;

/// Shortest length a calibration may give (Ds, Dp, W), mm: 1 µm.
pub const MIN_LENGTH_MM: f64 = 1e-3;

/// The reference stripe: its index and how it is recognised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// Index `n` of the reference light plane (it meets the calibration plane at `z = W n`).
    pub index: i32,
    /// How the camera recognises it.
    pub mark: ReferenceMark,
}

/// The scanner model: eq. 7's constants, the camera's image and the stripe pattern.
///
/// JSON: `{"weldpath_scanner": 1, "ds_mm": 120, "dp_mm": 500, "w_mm": 2.6667,
/// "p_rad_per_px": 0.00066667, "width_px": 1280, "height_px": 1024, "cx_px": 639.5,
/// "cy_px": 511.5, "stripe_fwhm_px": 2.5, "reference": {"index": 45, "mark": "double_width"}}`,
/// plus an optional `"detection": {...}` ([`Detection`], every key optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Format version, 1.
    pub weldpath_scanner: u32,
    /// `Ds`: camera above projector (along the scanner's `z`), mm.
    pub ds_mm: f64,
    /// `Dp`: projector to the calibration plane (along `-x`), mm.
    pub dp_mm: f64,
    /// `W`: distance between successive light planes in the calibration plane, mm.
    pub w_mm: f64,
    /// `P`: pixel pitch divided by focal length, radians per pixel (dimensionless).
    pub p_rad_per_px: f64,
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Principal point's column, pixels (pixel centres at integers; the image centre is
    /// `(width - 1) / 2`).
    pub cx_px: f64,
    /// Principal point's row, pixels.
    pub cy_px: f64,
    /// Full width at half maximum of an ordinary stripe across its direction in a flat scene,
    /// pixels (before lens blur).
    pub stripe_fwhm_px: f64,
    /// The reference stripe.
    pub reference: Reference,
    /// Stripe detection settings.
    #[serde(default)]
    pub detection: Detection,
}

/// A point's place in the image and the pattern: the inverse of eq. 7.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagePoint {
    /// Column (sub-pixel), `cx + h`.
    pub column: f64,
    /// Row (sub-pixel), `cy + v`.
    pub row: f64,
    /// Projector coordinate `s = z Dp / (W (Dp - x))`; the point is on stripe `n` when
    /// `s = n`.
    pub stripe: f64,
}

impl Calibration {
    /// Parses and checks a calibration file; `file` names it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<Calibration> {
        let c: Calibration = crate::job::from_json(text, file)?;
        c.check(file)?;
        Ok(c)
    }

    /// The calibration as pretty JSON.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Checks every value; the error names `file` and the fault.
    ///
    /// Regressions (fuzzing, issue 6): a `w_mm` of 2.7e85 and a `dp_mm` of 6e-319 (stripes an
    /// infinite number of pixels apart) were accepted.
    pub fn check(&self, file: &str) -> Result<()> {
        let bad = |fault: String| Error::Json {
            file: file.into(),
            location: None,
            fault,
        };
        if self.weldpath_scanner != 1 {
            return Err(bad(format!(
                "weldpath_scanner is {}, this version reads scanner calibrations of version 1",
                self.weldpath_scanner
            )));
        }
        let positive = [
            ("ds_mm", self.ds_mm),
            ("dp_mm", self.dp_mm),
            ("w_mm", self.w_mm),
            ("p_rad_per_px", self.p_rad_per_px),
            ("stripe_fwhm_px", self.stripe_fwhm_px),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(format!(
                    "{name} = {value} must be a positive number: check the scanner's calibration"
                )));
            }
        }
        for (name, value) in [
            ("ds_mm", self.ds_mm),
            ("dp_mm", self.dp_mm),
            ("w_mm", self.w_mm),
        ] {
            if !(MIN_LENGTH_MM..=MAX_LENGTH_MM).contains(&value) {
                return Err(bad(format!(
                    "{name} = {value} mm is beyond any scanner ({MIN_LENGTH_MM} to {MAX_LENGTH_MM} mm): check the units of the calibration"
                )));
            }
        }
        if self.p_rad_per_px < 1e-7 || self.stripe_fwhm_px < 0.1 {
            return Err(bad(format!(
                "p_rad_per_px = {} or stripe_fwhm_px = {} is too small to be a camera's: check the calibration",
                self.p_rad_per_px, self.stripe_fwhm_px
            )));
        }
        if self.p_rad_per_px > 0.1 {
            return Err(bad(format!(
                "p_rad_per_px = {} is too large: it is the pixel pitch divided by the focal length (about 1/1500 for a 1500 px lens), not the pixel size in mm",
                self.p_rad_per_px
            )));
        }
        for (name, value) in [("width_px", self.width_px), ("height_px", self.height_px)] {
            if !(8..=16384).contains(&value) {
                return Err(bad(format!(
                    "{name} = {value} is out of range (8 to 16384 pixels)"
                )));
            }
        }
        for (name, value, size) in [
            ("cx_px", self.cx_px, self.width_px),
            ("cy_px", self.cy_px, self.height_px),
        ] {
            if !(value.is_finite() && value >= 0.0 && value <= size as f64 - 1.0) {
                return Err(bad(format!(
                    "{name} = {value} is outside the image (0 to {} pixels)",
                    size.saturating_sub(1)
                )));
            }
        }
        let spacing = self.spacing_px();
        if !spacing.is_finite() || spacing > self.height_px as f64 {
            return Err(bad(format!(
                "the stripes would be {spacing:.2} pixels apart in the image (W / (P Dp)): more than the image's height, check W, P and Dp"
            )));
        }
        if spacing < 4.0 {
            return Err(bad(format!(
                "the stripes are {spacing:.2} pixels apart in the image (W / (P Dp)): at least 4 are needed to tell them apart"
            )));
        }
        if self.stripe_fwhm_px * REFERENCE_WIDTH_FACTOR > 0.75 * spacing {
            return Err(bad(format!(
                "stripe_fwhm_px = {} is too wide for stripes {spacing:.2} pixels apart: the reference stripe ({}x as wide) must stay under 3/4 of the spacing",
                self.stripe_fwhm_px, REFERENCE_WIDTH_FACTOR
            )));
        }
        self.detection.check(file)
    }

    /// Distance between neighbouring stripes in the image of a flat scene facing the scanner,
    /// pixels: `W / (P Dp)`.
    pub fn spacing_px(&self) -> f64 {
        self.w_mm / (self.p_rad_per_px * self.dp_mm)
    }

    /// Standard deviation of an ordinary stripe's Gaussian profile in a flat scene, pixels.
    pub fn stripe_sigma_px(&self) -> f64 {
        self.stripe_fwhm_px / (2.0 * (2.0 * std::f64::consts::LN_2).sqrt())
    }

    /// The camera's optical centre in the scanner frame, `(Dp, 0, Ds)`.
    pub fn camera_in_scanner(&self) -> DVec3 {
        DVec3::new(self.dp_mm, 0.0, self.ds_mm)
    }

    /// The projector's centre in the scanner frame, `(Dp, 0, 0)`.
    pub fn projector_in_scanner(&self) -> DVec3 {
        DVec3::new(self.dp_mm, 0.0, 0.0)
    }

    /// The direction of pixel (`column`, `row`)'s camera ray in the scanner frame,
    /// `(-1, h P, -v P)` (not normalized: the ray parameter is the depth `Dp - x`).
    pub fn camera_ray(&self, column: f64, row: f64) -> DVec3 {
        let h = column - self.cx_px;
        let v = row - self.cy_px;
        DVec3::new(-1.0, h * self.p_rad_per_px, -v * self.p_rad_per_px)
    }

    /// The direction of the projector ray that lights stripe `stripe` in the epipolar plane of
    /// image column `column` (the plane through both optical centres that the camera sees as
    /// that column): `(-1, h P, W n / Dp)` from the projector, not normalized (the parameter is
    /// the depth `Dp - x`). Its first hit on a surface is where stripe `n` crosses the column.
    pub fn projector_ray(&self, column: f64, stripe: f64) -> DVec3 {
        let h = column - self.cx_px;
        DVec3::new(-1.0, h * self.p_rad_per_px, self.w_mm * stripe / self.dp_mm)
    }

    /// Eq. 7: the point (scanner frame, mm) seen at (`column`, `row`) on stripe `stripe`.
    /// `None` where the denominator `v P Dp + W n` is not positive (the camera ray and the light
    /// plane meet behind the scanner or not at all).
    pub fn point_in_scanner(&self, column: f64, row: f64, stripe: f64) -> Option<DVec3> {
        let (ds, dp, w, p) = (self.ds_mm, self.dp_mm, self.w_mm, self.p_rad_per_px);
        let h = column - self.cx_px;
        let v = row - self.cy_px;
        let denominator = v * p * dp + w * stripe;
        if denominator.is_nan() || denominator <= 0.0 {
            return None;
        }
        Some(DVec3::new(
            dp - dp * ds / denominator,
            h * p * dp * ds / denominator,
            w * stripe * ds / denominator,
        ))
    }

    /// The inverse of eq. 7: where a point (scanner frame, mm) appears in the image and its
    /// projector coordinate: `h = y / (P d)`, `v = (Ds - z) / (P d)`, `s = z Dp / (W d)` with
    /// `d = Dp - x`. `None` for a point not in front of the scanner (`d <= 0`).
    pub fn image_of(&self, point_in_scanner: DVec3) -> Option<ImagePoint> {
        let d = self.dp_mm - point_in_scanner.x;
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let pd = self.p_rad_per_px * d;
        Some(ImagePoint {
            column: self.cx_px + point_in_scanner.y / pd,
            row: self.cy_px + (self.ds_mm - point_in_scanner.z) / pd,
            stripe: point_in_scanner.z * self.dp_mm / (self.w_mm * d),
        })
    }

    /// Checks that `image` has the calibrated size; the error names `file`.
    pub fn check_image(&self, image: &StripeImage, file: &str) -> Result<()> {
        if image.width != self.width_px || image.height != self.height_px {
            return Err(Error::Image {
                file: file.into(),
                fault: format!(
                    "it is {} x {} pixels but the calibration is for {} x {}: use the calibration of the camera that took it",
                    image.width, image.height, self.width_px, self.height_px
                ),
            });
        }
        Ok(())
    }
}

/// The demo scanner: `Ds` 120 mm, `Dp` 500 mm, a 1500 px lens (`P = 1/1500`), stripes 8 px
/// apart (`W = 8/3` mm), 2.5 px wide, a 1280 x 1024 camera with its principal point at the
/// image centre, reference stripe 45 (it crosses the image centre at 500 mm) twice as wide.
pub fn sample_calibration() -> Calibration {
    let p = 1.0 / 1500.0;
    let dp = 500.0;
    Calibration {
        weldpath_scanner: 1,
        ds_mm: 120.0,
        dp_mm: dp,
        w_mm: 8.0 * p * dp,
        p_rad_per_px: p,
        width_px: 1280,
        height_px: 1024,
        cx_px: 639.5,
        cy_px: 511.5,
        stripe_fwhm_px: 2.5,
        reference: Reference {
            index: 45,
            mark: ReferenceMark::DoubleWidth,
        },
        detection: Detection::default(),
    }
}

/// `robot_from_scanner` of the demo job, for [`crate::sample::t_joint`] as
/// [`crate::sample::sample_job`] places it: the camera 500 mm from (60, 15, 20), a point just
/// off the +y fillet weld towards the rib, looking from above the rib side and a little from
/// -x (direction (-0.3, 0.67, 0.67) towards the camera), so the part is 400 to 600 mm in front
/// of it, the weld points lie in the image and the rib's -x face is seen. The camera sits
/// within the part's length (x = -91) and 45 degrees up, so the web hides all of the far side of
/// the base plate, even round the web's end. The image is rolled so that its "up" (from
/// projector to camera) bisects the image directions of the robot's +x and +z: the projector
/// (at about (-183, 382, 286)) sits lower and further towards -x than the camera, so the rib's
/// shadow reaches beyond what the rib hides and the camera sees it as a dark gap, and no edge
/// of the part runs along the stripes.
pub fn sample_pose() -> DAffine3 {
    let calibration = sample_calibration();
    let target = DVec3::new(60.0, 15.0, 20.0);
    let towards_eye = DVec3::new(-0.3, 0.67, 0.67).normalize();
    let camera = target + towards_eye * 500.0;
    let across = |v: DVec3| (v - towards_eye * v.dot(towards_eye)).normalize();
    let up = across(across(DVec3::X) + across(DVec3::Z));
    let x_axis = towards_eye;
    let z_axis = up;
    let y_axis = z_axis.cross(x_axis);
    let rotation = DMat3::from_cols(x_axis, y_axis, z_axis);
    let origin = camera - rotation * calibration.camera_in_scanner();
    DAffine3::from_mat3_translation(rotation, origin)
}

/// Fewest points of a usable patch.
const MIN_PATCH_POINTS: usize = 10;

/// Reads a PNG stripe image and reconstructs it: the meshed patch in robot coordinates, mm.
/// `file` names the image in errors. The one call a browser binding needs (bytes in, mesh out).
///
/// An image in which no stripe could be indexed (fewer than 10 points) is an error
/// ([`Error::Empty`]) that says what to check.
pub fn scan_png(
    png: &[u8],
    file: &str,
    calibration: &Calibration,
    robot_from_scanner: &DAffine3,
) -> Result<Mesh> {
    let image = crate::io::image::read(png, file)?;
    let reconstruction = reconstruct(&image, calibration, robot_from_scanner, file)?;
    patch(reconstruction, file)
}

/// The patch of a reconstruction, or an [`Error::Empty`] naming `file` when it has fewer than
/// 10 points.
pub fn patch(reconstruction: Reconstruction, file: &str) -> Result<Mesh> {
    let stats = reconstruction.stats;
    if reconstruction.mesh.positions.len() >= MIN_PATCH_POINTS {
        return Ok(reconstruction.mesh);
    }
    let fault = if stats.centres < 100 {
        "no stripes found in the image: check that the projector was on and the part in view (or lower detection.min_contrast in the calibration)".to_string()
    } else if stats.reference_segments == 0 {
        format!(
            "{} stripe centres found but not the reference stripe, so none can be numbered: check that the part crosses the reference stripe and that the calibration's reference index is the projector's",
            stats.centres
        )
    } else {
        let region = stats
            .largest_unindexed
            .map(|r| format!("; {r}"))
            .unwrap_or_default();
        format!(
            "{} stripe centres found but fewer than {MIN_PATCH_POINTS} could be numbered from the reference stripe: the image may be of another scanner, or the part too broken up by shadows{region}",
            stats.centres
        )
    };
    Err(Error::Empty {
        file: file.into(),
        fault,
    })
}

/// Several PNG stripe images (bytes, file name, `robot_from_scanner`) reconstructed and merged
/// into one scan in robot coordinates.
pub fn scan_images(images: &[(&[u8], &str, DAffine3)], calibration: &Calibration) -> Result<Mesh> {
    let mut scan = Mesh::default();
    for (bytes, file, pose) in images {
        scan.merge(&scan_png(bytes, file, calibration, pose)?);
    }
    Ok(scan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq7_inverts_its_inverse() {
        let c = sample_calibration();
        let p = DVec3::new(12.5, -40.0, 80.0);
        let i = c.image_of(p).unwrap();
        let q = c.point_in_scanner(i.column, i.row, i.stripe).unwrap();
        assert!((p - q).length() < 1e-9, "{p} vs {q}");
    }

    #[test]
    fn flat_stripes_are_spacing_apart() {
        let c = sample_calibration();
        assert!((c.spacing_px() - 8.0).abs() < 1e-12);
        let a = c
            .image_of(c.point_in_scanner(100.0, 300.0, 40.0).unwrap())
            .unwrap();
        // The same depth on the next stripe: 8 rows up.
        let p = c.point_in_scanner(100.0, 300.0, 40.0).unwrap();
        let d = c.dp_mm - p.x;
        let q = DVec3::new(p.x, p.y, c.w_mm * 41.0 * d / c.dp_mm);
        let b = c.image_of(q).unwrap();
        assert!((a.row - b.row - 8.0).abs() < 1e-9);
    }

    #[test]
    fn sample_pose_is_rigid_and_looks_at_the_target() {
        let pose = sample_pose();
        let r = pose.matrix3;
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let c = sample_calibration();
        let camera = pose.transform_point3(c.camera_in_scanner());
        let axis = pose.transform_vector3(c.camera_ray(c.cx_px, c.cy_px));
        let target = DVec3::new(60.0, 15.0, 20.0);
        let t = (target - camera).dot(axis) / axis.length_squared();
        assert!((camera + axis * t - target).length() < 1e-9);
        assert!((t - 500.0).abs() < 1e-9);
    }
}
