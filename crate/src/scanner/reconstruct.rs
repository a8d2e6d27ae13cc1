//! Reconstruction of one stripe image: stripe centres, segments, indices, eq. 7, a meshed patch.
//!
//! Entry point: [`reconstruct()`]. The steps, each a plain loop over the pixel buffer or the
//! centres (no allocation per pixel):
//! 1. **Centres.** In every image column, a stripe centre is a pixel brighter than the pixel
//!    above, at least as bright as the one below and the maximum of the five around it, rising
//!    [`Detection::min_contrast`] above the local background (the darkest pixel within 3/4 of
//!    a spacing). Its sub-pixel row is the vertex of the parabola through the logarithms of the
//!    three pixels less the background (a Gaussian fit: exact for a Gaussian profile), and the
//!    parabola's curvature gives the stripe's width. The pixels two rows away must keep at
//!    least half of what that Gaussian predicts there, or the centre gives no point (a stripe
//!    cut by a silhouette, a shadow's edge or a sharp fold is off by up to a pixel); it still
//!    counts in the order of the stripes of its column.
//! 2. **Segments.** Centres in neighbouring columns are linked when each is the other's
//!    nearest, their rows differ by at most [`Detection::max_step_px`] and the step departs at
//!    most [`Detection::max_bend_px`] from the stripe's own trend over the last two columns (a
//!    stripe is continuous across a fold of the surface; it jumps at an occlusion). A link
//!    that bends more than [`Detection::max_join_bend_px`] or changes height by more than
//!    [`Detection::max_join_brightness`] is *weak*: a fold, or a stripe of a far surface
//!    appearing just where one of a near surface ends. Segments are the chains of strong
//!    links; a chain counts when it and the chains weakly linked to it have at least
//!    [`Detection::min_segment_px`] centres.
//! 3. **Adjacency.** Within a column, successive centres on one continuous surface are
//!    successive stripes (index down by one per centre downwards). A gap counts only when it is
//!    regular: within the range of the gaps just above and below it, widened by
//!    [`Detection::max_gap_ratio`] (on a continuous surface a gap averages the spacings of the
//!    faces it spans; an occlusion shows as a gap out of line, often the width of the
//!    projector's shadow the camera sees). Each pair of segments so stacked is an edge (index
//!    offset 1) weighted by the columns it was seen in; each weak link is an edge of offset 0
//!    weighted by a quarter of the shorter segment. The reference segments are recognised here
//!    (see [`super`]).
//! 4. **Indices.** *Strong* edges (segments stacked over at least half of the columns they
//!    share, and over three times `min_segment_px`: neighbouring stripes of one surface are
//!    stacked wherever both exist, a near and a far stripe at an occluding edge only briefly)
//!    build groups, strongest first (union-find keeping index offsets). A strong edge that
//!    contradicts the offsets already fixed reveals a wrong link: much weaker than the path it
//!    contradicts, it is dropped; otherwise the weakest edge of that path is cut and every edge
//!    between the two sides is dropped, and building starts again. Then groups are joined
//!    through the weak edges between them, but only where those agree: at least 90 % of their
//!    weight (and `min_segment_px` columns) must imply one offset; the links across an
//!    occluding edge imply several, and the groups stay apart. Each group takes its offset from
//!    its reference segments ([`super::Reference`]); a group with none, or whose reference
//!    candidates disagree, stays unindexed.
//! 5. **Points and mesh.** Eq. 7 for every indexed centre, moved to robot coordinates, and two
//!    triangles per quad of centres (stripes n and n + 1, columns c and c + 1; one triangle
//!    when a corner is missing) whose edges are shorter than [`Detection::max_edge_stripes`]
//!    stripe spacings at that depth.

use glam::{DAffine3, DVec3};
use serde::{Deserialize, Serialize};

use super::{Calibration, Pixels, StripeImage};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// "None" in the `u32` indices of this module.
const NONE: u32 = u32::MAX;

/// The least fraction of its fitted Gaussian that the pixels two rows from a centre must keep
/// (less half the least contrast).
const PROFILE_TOLERANCE: f64 = 0.5;

/// A weak "same stripe" edge between two segments counts the shorter one's columns divided by
/// this: it joins what vertical adjacency cannot, but yields to it.
const WEAK_LINK_DIVISOR: u32 = 4;

/// Fewest columns in which a reference candidate's width is measured against both neighbours.
const REFERENCE_COLUMNS: u32 = 16;

/// An edge is strong when its segments are stacked over at least this fraction of the columns
/// they share, and over [`STRONG_COLUMNS`] times `min_segment_px` columns: two neighbouring
/// stripes of one surface are stacked wherever both exist, a near and a far stripe at an
/// occluding edge only briefly.
const STRONG_FRACTION: f64 = 0.5;

/// See [`STRONG_FRACTION`].
const STRONG_COLUMNS: u32 = 3;

/// The share of the weight of the weak edges between two groups that one offset needs for the
/// groups to be joined.
const UNANIMITY: f64 = 0.9;

/// Most rounds of joining groups through weak edges.
const MAX_ROUNDS: usize = 256;

/// Most restarts of the joining step; beyond them, every group still in conflict is left
/// unindexed.
const MAX_RESTARTS: usize = 400;

/// A conflicting edge weaker than this fraction of the weakest edge it contradicts is taken as
/// noise and dropped alone.
const WEAK_EDGE_FRACTION: u32 = 4;

/// Stripe detection settings (the calibration file's optional `"detection"` object; every key
/// optional).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Detection {
    /// Least height of a stripe centre above its local background, fraction of full scale
    /// (default 0.04, 10 levels of 255).
    pub min_contrast: f64,
    /// Largest row change of a stripe between neighbouring columns, pixels (default 1.5).
    pub max_step_px: f64,
    /// Largest departure of that change from the stripe's trend over the two previous columns,
    /// pixels (default 1.0).
    pub max_bend_px: f64,
    /// Largest departure from the trend within one segment, pixels (default 0.35). A stripe
    /// that bends more (a fold, or a stripe of a far surface appearing next to one of a near
    /// surface at an occluding edge) is split into two segments joined by a weak "same stripe"
    /// edge that indexing may cut.
    pub max_join_bend_px: f64,
    /// Largest ratio of the heights of two neighbouring centres within one segment (default
    /// 1.4); a larger change splits the stripe the same way.
    pub max_join_brightness: f64,
    /// Fewest columns of a stripe segment (default 6).
    pub min_segment_px: u32,
    /// How far the gap between two successive centres of a column may fall outside the range
    /// of the gaps just above and below it, as a ratio, for the two to count as successive
    /// stripes (default 1.15). On a continuous surface a gap lies between its neighbours (it
    /// averages the spacings of the faces it spans); an occlusion breaks that.
    pub max_gap_ratio: f64,
    /// Least ratio of a reference stripe's width to the wider of its neighbours (default
    /// 1.45; the reference is twice as wide).
    pub reference_ratio: f64,
    /// Longest triangle edge of the meshed patch, in stripe spacings `W d / Dp` at the
    /// triangle's depth `d` (default 4).
    pub max_edge_stripes: f64,
}

impl Default for Detection {
    fn default() -> Self {
        Detection {
            min_contrast: 0.04,
            max_step_px: 1.5,
            max_bend_px: 1.0,
            max_join_bend_px: 0.35,
            max_join_brightness: 1.4,
            min_segment_px: 6,
            max_gap_ratio: 1.15,
            reference_ratio: 1.45,
            max_edge_stripes: 4.0,
        }
    }
}

impl Detection {
    /// Checks the ranges; the error names `file`.
    pub fn check(&self, file: &str) -> Result<()> {
        let ranges = [
            ("detection.min_contrast", self.min_contrast, 1e-6, 1.0),
            ("detection.max_step_px", self.max_step_px, 0.1, 20.0),
            ("detection.max_bend_px", self.max_bend_px, 0.05, 20.0),
            (
                "detection.max_join_bend_px",
                self.max_join_bend_px,
                0.01,
                20.0,
            ),
            (
                "detection.max_join_brightness",
                self.max_join_brightness,
                1.01,
                100.0,
            ),
            (
                "detection.min_segment_px",
                self.min_segment_px as f64,
                1.0,
                1e5,
            ),
            ("detection.max_gap_ratio", self.max_gap_ratio, 1.01, 3.0),
            ("detection.reference_ratio", self.reference_ratio, 1.05, 5.0),
            (
                "detection.max_edge_stripes",
                self.max_edge_stripes,
                0.1,
                1e3,
            ),
        ];
        for (name, value, lo, hi) in ranges {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(Error::Json {
                    file: file.into(),
                    location: None,
                    fault: format!("{name} = {value} is out of range ({lo} to {hi})"),
                });
            }
        }
        Ok(())
    }
}

/// One detected stripe centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Centre {
    /// Image column.
    pub column: u32,
    /// Sub-pixel row.
    pub row: f64,
    /// Height above the local background, fraction of full scale.
    pub amplitude: f32,
    /// Fitted Gaussian standard deviation along the column, pixels.
    pub sigma_px: f32,
    /// Index into [`Reconstruction::segments`], `None` for a centre in no segment.
    pub segment: Option<u32>,
    /// Stripe index, `None` when unindexed.
    pub stripe: Option<i32>,
    /// Index of its vertex in [`Reconstruction::mesh`]: indexed centres with a whole profile
    /// (a stripe cut by a silhouette, a shadow's edge or a sharp fold is indexed but gives no
    /// point, its centre could be off by a pixel).
    pub vertex: Option<u32>,
}

/// A stripe segment: centres strongly linked across neighbouring columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// First column.
    pub first_column: u32,
    /// Last column.
    pub last_column: u32,
    /// Number of centres.
    pub centres: u32,
    /// Recognised as the reference stripe.
    pub reference: bool,
    /// Stripe index, `None` when unindexed.
    pub stripe: Option<i32>,
}

/// Counts of one reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Stats {
    /// Stripe centres detected.
    pub centres: usize,
    /// Segments (chains of strong links; see the module's step 2).
    pub segments: usize,
    /// Segments recognised as the reference stripe.
    pub reference_segments: usize,
    /// Segments with an index.
    pub indexed_segments: usize,
    /// Centres with an index (the patch's vertices).
    pub indexed_centres: usize,
    /// Contradicting strong links found and resolved by cutting.
    pub conflicts: usize,
    /// Connected groups of segments (of at least three times `min_segment_px` centres) left
    /// unindexed for want of a reference.
    pub groups_without_reference: usize,
    /// Such groups left unindexed because their reference candidates disagree.
    pub groups_with_disagreeing_references: usize,
    /// Centres left out of the mesh because another centre of the same column has the same
    /// index.
    pub duplicates: usize,
    /// Triangles of the patch.
    pub triangles: usize,
}

/// The result of [`reconstruct()`].
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// Every detected centre, by column, then row.
    pub centres: Vec<Centre>,
    /// The segments.
    pub segments: Vec<Segment>,
    /// The patch: one vertex per indexed centre (robot frame, mm), triangles between
    /// neighbouring centres, counter-clockwise seen from the scanner. No normals.
    pub mesh: Mesh,
    /// Counts.
    pub stats: Stats,
}

/// The detected stripes as the page draws them over the image (the paper's Fig. 3, middle and
/// right): one polyline of centres per segment, in image pixels (x = column, y = row, the
/// image's top-left corner at (0, 0), so a pixel's centre is at +0.5), with its index.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Traces {
    /// Per segment: its stripe index, `None` when unindexed.
    pub stripes: Vec<Option<i32>>,
    /// Per segment: recognised as the reference stripe.
    pub reference: Vec<bool>,
    /// Per segment: where its points start in [`Traces::points`]; one more entry at the end.
    pub offsets: Vec<u32>,
    /// The segments' centres, by segment, then by column.
    pub points: Vec<[f32; 2]>,
}

impl Reconstruction {
    /// Every segment's centres as a polyline, with its index ([`Traces`]).
    pub fn traces(&self) -> Traces {
        let n = self.segments.len();
        let mut counts = vec![0u32; n + 1];
        for c in &self.centres {
            if let Some(s) = c.segment.filter(|&s| (s as usize) < n) {
                counts[s as usize + 1] += 1;
            }
        }
        for i in 1..=n {
            counts[i] += counts[i - 1];
        }
        let offsets = counts.clone();
        let mut next = counts;
        let mut points = vec![[0.0f32; 2]; offsets[n] as usize];
        // Centres come by column, so each segment's points come out in column order.
        for c in &self.centres {
            if let Some(s) = c.segment.filter(|&s| (s as usize) < n) {
                let slot = &mut next[s as usize];
                points[*slot as usize] = [c.column as f32 + 0.5, (c.row + 0.5) as f32];
                *slot += 1;
            }
        }
        Traces {
            stripes: self.segments.iter().map(|s| s.stripe).collect(),
            reference: self.segments.iter().map(|s| s.reference).collect(),
            offsets,
            points,
        }
    }
}

/// A centre during detection.
#[derive(Debug, Clone, Copy)]
struct Peak {
    column: u32,
    row: f64,
    amplitude: f32,
    sigma: f32,
    /// The profile is whole (not cut by a silhouette, a shadow's edge or a sharp fold).
    whole: bool,
}

/// Reconstructs one stripe image taken by the scanner `calibration` at `robot_from_scanner`.
/// `file` names the image in errors (an image whose size differs from the calibration's).
///
/// Stripes that cannot be indexed with certainty (no reference reachable, contradicting
/// links) are left out of the mesh rather than guessed; [`Reconstruction::stats`] counts them.
pub fn reconstruct(
    image: &StripeImage,
    calibration: &Calibration,
    robot_from_scanner: &DAffine3,
    file: &str,
) -> Result<Reconstruction> {
    calibration.check_image(image, file)?;
    let (w, h) = (image.width as usize, image.height as usize);
    if image.len() != w * h {
        return Err(Error::Image {
            file: file.into(),
            fault: format!(
                "the pixel buffer holds {} values, not {w} x {h}",
                image.len()
            ),
        });
    }
    let det = &calibration.detection;
    let spacing = calibration.spacing_px();
    let radius = ((0.75 * spacing).ceil() as usize).max(2);
    let contrast = det.min_contrast as f32;
    let peaks = match &image.pixels {
        Pixels::Gray8(p) => detect(p, w, h, 1.0 / 255.0, contrast, radius),
        Pixels::Gray16(p) => detect(p, w, h, 1.0 / 65535.0, contrast, radius),
        Pixels::Float(p) => detect(p, w, h, 1.0, contrast, radius),
    };
    let (peaks, column_start) = by_column(peaks, w);
    let (links, weak) = link_columns(&peaks, &column_start, w, det);
    let (peak_segment, mut segments) = segments_of(&peaks, &column_start, &links, &weak, w, det);
    let adjacency = stack_columns(&peaks, &column_start, &peak_segment, segments.len(), w, det);
    let mut stats = Stats {
        centres: peaks.len(),
        segments: segments.len(),
        ..Stats::default()
    };
    for (s, r) in segments.iter_mut().zip(&adjacency.reference) {
        s.reference = *r;
    }
    stats.reference_segments = adjacency.reference.iter().filter(|r| **r).count();
    let mut edges = adjacency.edges;
    for &(a, b) in &weak {
        let (sa, sb) = (peak_segment[a as usize], peak_segment[b as usize]);
        if sa != NONE && sb != NONE && sa != sb {
            let shorter = segments[sa as usize]
                .centres
                .min(segments[sb as usize].centres);
            edges.push(Edge {
                a: sa,
                b: sb,
                support: (shorter / WEAK_LINK_DIVISOR).max(1),
                offset: 0,
            });
        }
    }
    edges.sort_by(|x, y| {
        y.support
            .cmp(&x.support)
            .then((x.a, x.b, x.offset).cmp(&(y.a, y.b, y.offset)))
    });
    let labels = index_segments(
        &segments,
        &edges,
        &adjacency.reference,
        calibration.reference.index,
        det,
        &mut stats,
    );
    for (s, l) in segments.iter_mut().zip(&labels) {
        s.stripe = *l;
    }
    stats.indexed_segments = labels.iter().filter(|l| l.is_some()).count();

    // Eq. 7 for every indexed centre.
    let mut centres: Vec<Centre> = Vec::with_capacity(peaks.len());
    let mut items: Vec<(i32, u32, DVec3)> = Vec::new();
    let mut positions = Vec::new();
    for (p, &seg) in peaks.iter().zip(&peak_segment) {
        let stripe = (seg != NONE).then(|| labels[seg as usize]).flatten();
        let point = stripe
            .filter(|_| p.whole)
            .and_then(|n| calibration.point_in_scanner(p.column as f64, p.row, n as f64));
        let vertex = point.map(|q| {
            items.push((stripe.unwrap_or(0), p.column, q));
            positions.push(robot_from_scanner.transform_point3(q).as_vec3());
            (positions.len() - 1) as u32
        });
        centres.push(Centre {
            column: p.column,
            row: p.row,
            amplitude: p.amplitude,
            sigma_px: p.sigma,
            segment: (seg != NONE).then_some(seg),
            stripe,
            vertex,
        });
    }
    stats.indexed_centres = positions.len();
    let (triangles, duplicates) = mesh_grid(calibration, &items);
    stats.duplicates = duplicates;
    stats.triangles = triangles.len();
    Ok(Reconstruction {
        centres,
        segments,
        mesh: Mesh {
            positions,
            triangles,
            normals: None,
        },
        stats,
    })
}

/// Step 1: the stripe centres, row by row (so sorted by row within each column).
fn detect<T: Copy + PartialOrd + Into<f32>>(
    pixels: &[T],
    w: usize,
    h: usize,
    scale: f32,
    min_contrast: f32,
    radius: usize,
) -> Vec<Peak> {
    let mut peaks = Vec::new();
    if h < 3 {
        return peaks;
    }
    let lesser = |a: T, b: T| if a < b { a } else { b };
    // Candidates first, branch-free over a whole row (the compiler vectorises it): brighter
    // than the pixel above, at least as bright as the one below and the two two rows away, and
    // half the least contrast above the darker of those two.
    let quick = 0.5 * min_contrast / scale;
    let mut candidate = vec![0u8; w];
    for r in 1..h - 1 {
        let up = &pixels[(r - 1) * w..r * w];
        let mid = &pixels[r * w..(r + 1) * w];
        let down = &pixels[(r + 1) * w..(r + 2) * w];
        let up2 = &pixels[r.saturating_sub(2) * w..][..w];
        let down2 = &pixels[(r + 2).min(h - 1) * w..][..w];
        for (k, flag) in candidate.iter_mut().enumerate() {
            let (x, u, d, u2, d2) = (mid[k], up[k], down[k], up2[k], down2[k]);
            let x_f: f32 = x.into();
            let near: f32 = lesser(u2, d2).into();
            *flag = ((x > u) & (x >= d) & (x >= u2) & (x >= d2) & (x_f - near >= quick)) as u8;
        }
        let lo = r.saturating_sub(radius);
        let hi = (r + radius).min(h - 1);
        for (chunk_index, chunk) in candidate.chunks(8).enumerate() {
            if chunk.iter().all(|&f| f == 0) {
                continue;
            }
            for (offset, &flag) in chunk.iter().enumerate() {
                if flag == 0 {
                    continue;
                }
                let c = chunk_index * 8 + offset;
                let x = mid[c];
                let xf: f32 = x.into() * scale;
                let mut background = x;
                for rr in lo..=hi {
                    background = lesser(background, pixels[rr * w + c]);
                }
                let b: f32 = background.into() * scale;
                let m = (xf - b) as f64;
                if m < min_contrast as f64 {
                    continue;
                }
                let a = (up[c].into() * scale - b) as f64;
                let z = (down[c].into() * scale - b) as f64;
                // A stripe's profile: both neighbours above the background, log-concave.
                if !(a > 0.0 && z > 0.0) {
                    continue;
                }
                let (la, lm, lz) = (a.ln(), m.ln(), z.ln());
                let curvature = la + lz - 2.0 * lm;
                if curvature.is_nan() || curvature >= 0.0 {
                    continue;
                }
                let delta = 0.5 * (la - lz) / curvature;
                let sigma = (-1.0 / curvature).sqrt();
                // The pixels two rows away must not fall far below the fitted Gaussian: a profile
                // cut by a silhouette or a shadow's edge gives a biased centre. Such a centre still
                // takes its place among the stripes of its column, but gives no point.
                let mut whole = true;
                if r >= 2 && r + 2 < h {
                    let fits = |k: f64, value: f32| {
                        let predicted = m * (0.5 * (k - delta).powi(2) * curvature).exp();
                        (value * scale - b) as f64
                            >= PROFILE_TOLERANCE * predicted - 0.5 * min_contrast as f64
                    };
                    whole = fits(-2.0, up2[c].into()) && fits(2.0, down2[c].into());
                }
                peaks.push(Peak {
                    column: c as u32,
                    row: r as f64 + delta.clamp(-1.0, 1.0),
                    amplitude: m as f32,
                    sigma: sigma as f32,
                    whole,
                });
            }
        }
    }
    peaks
}

/// Sorts the centres by column (stable: rows stay sorted); returns them and each column's
/// start (`w + 1` entries).
fn by_column(peaks: Vec<Peak>, w: usize) -> (Vec<Peak>, Vec<u32>) {
    let mut start = vec![0u32; w + 1];
    for p in &peaks {
        start[p.column as usize + 1] += 1;
    }
    for c in 0..w {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut sorted = vec![
        Peak {
            column: 0,
            row: 0.0,
            amplitude: 0.0,
            sigma: 0.0,
            whole: false,
        };
        peaks.len()
    ];
    for p in peaks {
        let slot = &mut fill[p.column as usize];
        sorted[*slot as usize] = p;
        *slot += 1;
    }
    (sorted, start)
}

/// The index of the centre of `list` (sorted by row) nearest to `row`.
fn nearest(list: &[Peak], row: f64) -> Option<usize> {
    if list.is_empty() {
        return None;
    }
    let i = list.partition_point(|p| p.row < row);
    match (i.checked_sub(1), (i < list.len()).then_some(i)) {
        (Some(a), Some(b)) => Some(if row - list[a].row <= list[b].row - row {
            a
        } else {
            b
        }),
        (Some(a), None) => Some(a),
        (None, Some(b)) => Some(b),
        (None, None) => None,
    }
}

/// Step 2: for every centre, the centre it links to in the next column (`NONE` if none), and
/// the weak links: pairs of centres of neighbouring columns close enough to be one stripe but
/// bending or changing brightness too much to be sure of it.
fn link_columns(
    peaks: &[Peak],
    start: &[u32],
    w: usize,
    det: &Detection,
) -> (Vec<u32>, Vec<(u32, u32)>) {
    let mut next = vec![NONE; peaks.len()];
    let mut prev = vec![NONE; peaks.len()];
    let mut weak = Vec::new();
    for c in 0..w.saturating_sub(1) {
        let (a0, a1) = (start[c] as usize, start[c + 1] as usize);
        let b1 = start[c + 2] as usize;
        let here = &peaks[a0..a1];
        let there = &peaks[a1..b1];
        for (ia, a) in here.iter().enumerate() {
            let Some(ib) = nearest(there, a.row) else {
                break;
            };
            let b = &there[ib];
            let step = b.row - a.row;
            if step.abs() > det.max_step_px {
                continue;
            }
            if nearest(here, b.row) != Some(ia) {
                continue;
            }
            // The stripe's trend over the two previous columns.
            let ga = a0 + ia;
            let p1 = prev[ga];
            let bend = if p1 != NONE {
                let p2 = prev[p1 as usize];
                let trend = if p2 != NONE {
                    0.5 * (a.row - peaks[p2 as usize].row)
                } else {
                    a.row - peaks[p1 as usize].row
                };
                (step - trend).abs()
            } else {
                0.0
            };
            if bend > det.max_bend_px {
                continue;
            }
            let brightness = (a.amplitude.max(b.amplitude) / a.amplitude.min(b.amplitude)) as f64;
            if bend > det.max_join_bend_px
                || brightness.is_nan()
                || brightness > det.max_join_brightness
            {
                weak.push((ga as u32, (a1 + ib) as u32));
                continue;
            }
            next[ga] = (a1 + ib) as u32;
            prev[a1 + ib] = ga as u32;
        }
    }
    (next, weak)
}

/// The length of the strong chain of every centre, and each centre's predecessor.
fn chains(next: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let n = next.len();
    let mut prev = vec![NONE; n];
    for (i, &j) in next.iter().enumerate() {
        if j != NONE {
            prev[j as usize] = i as u32;
        }
    }
    let mut length = vec![0u32; n];
    for (i, &p) in prev.iter().enumerate() {
        if p != NONE {
            continue;
        }
        let mut count = 0u32;
        let mut j = i as u32;
        while j != NONE {
            count += 1;
            j = next[j as usize];
        }
        let mut j = i as u32;
        while j != NONE {
            length[j as usize] = count;
            j = next[j as usize];
        }
    }
    (length, prev)
}

/// Step 2 continued: the segment of every centre (`NONE` outside segments) and the segments.
/// A segment is a strong chain; it counts when its run (the chains joined by weak links) has
/// at least `min_segment_px` centres.
fn segments_of(
    peaks: &[Peak],
    start: &[u32],
    next: &[u32],
    weak: &[(u32, u32)],
    w: usize,
    det: &Detection,
) -> (Vec<u32>, Vec<Segment>) {
    let (length, prev) = chains(next);
    // Runs: chains joined by weak links, keyed by each chain's first centre.
    let first = |mut i: usize| {
        while prev[i] != NONE {
            i = prev[i] as usize;
        }
        i
    };
    let mut run: Vec<u32> = (0..peaks.len() as u32).collect();
    fn root(run: &mut [u32], mut i: u32) -> u32 {
        while run[i as usize] != i {
            run[i as usize] = run[run[i as usize] as usize];
            i = run[i as usize];
        }
        i
    }
    for &(a, b) in weak {
        let (ra, rb) = (
            root(&mut run, first(a as usize) as u32),
            root(&mut run, first(b as usize) as u32),
        );
        if ra != rb {
            run[rb as usize] = ra;
        }
    }
    let mut run_length = vec![0u32; peaks.len()];
    for i in 0..peaks.len() {
        if prev[i] == NONE {
            let r = root(&mut run, i as u32);
            run_length[r as usize] += length[i];
        }
    }
    let mut segment = vec![NONE; peaks.len()];
    let mut segments = Vec::new();
    for c in 0..w {
        for i in start[c] as usize..start[c + 1] as usize {
            if prev[i] != NONE {
                continue;
            }
            let r = root(&mut run, i as u32);
            if run_length[r as usize] < det.min_segment_px {
                continue;
            }
            let id = segments.len() as u32;
            let mut j = i as u32;
            let mut last = i;
            while j != NONE {
                segment[j as usize] = id;
                last = j as usize;
                j = next[j as usize];
            }
            segments.push(Segment {
                first_column: peaks[i].column,
                last_column: peaks[last].column,
                centres: length[i],
                reference: false,
                stripe: None,
            });
        }
    }
    (segment, segments)
}

/// A relation between two segments: `label(b) = label(a) + offset`.
#[derive(Debug, Clone, Copy)]
struct Edge {
    a: u32,
    b: u32,
    /// Weight of the evidence (columns where it was seen).
    support: u32,
    offset: i32,
}

/// Result of step 3.
struct Adjacency {
    /// Vertical edges (upper segment a, lower segment b, offset -1), unsorted.
    edges: Vec<Edge>,
    /// Per segment: recognised as the reference stripe.
    reference: Vec<bool>,
}

/// Step 3: vertical adjacency of segments and reference recognition.
fn stack_columns(
    peaks: &[Peak],
    start: &[u32],
    segment: &[u32],
    segment_count: usize,
    w: usize,
    det: &Detection,
) -> Adjacency {
    let mut keys: Vec<u64> = Vec::new();
    let mut measured = vec![0u32; segment_count];
    let mut wide = vec![0u32; segment_count];
    let mut gaps: Vec<f64> = Vec::new();
    let mut regular: Vec<bool> = Vec::new();
    for c in 0..w {
        let list = &peaks[start[c] as usize..start[c + 1] as usize];
        let segs = &segment[start[c] as usize..start[c + 1] as usize];
        if list.len() < 2 {
            continue;
        }
        gaps.clear();
        gaps.extend(list.windows(2).map(|p| p[1].row - p[0].row));
        regular.clear();
        let t = det.max_gap_ratio;
        for k in 0..gaps.len() {
            let g = gaps[k];
            let before = k.checked_sub(1).map(|j| gaps[j]);
            let after = gaps.get(k + 1).copied();
            let (lo, hi) = match (before, after) {
                (Some(p), Some(n)) => (p.min(n), p.max(n)),
                (Some(x), None) | (None, Some(x)) => (x, x),
                (None, None) => (f64::INFINITY, 0.0),
            };
            regular.push(g * t >= lo && g <= hi * t);
        }
        for k in 0..gaps.len() {
            let (a, b) = (segs[k], segs[k + 1]);
            if regular[k] && a != NONE && b != NONE && a != b {
                keys.push(((a as u64) << 32) | b as u64);
            }
        }
        // Reference recognition: width against the wider of both neighbours.
        for k in 1..list.len() - 1 {
            let s = segs[k];
            if s == NONE || !regular[k - 1] || !regular[k] {
                continue;
            }
            if segs[k - 1] == NONE || segs[k + 1] == NONE {
                continue;
            }
            let (above, here, below) = (list[k - 1].sigma, list[k].sigma, list[k + 1].sigma);
            if !(above.is_finite() && here.is_finite() && below.is_finite()) {
                continue;
            }
            measured[s as usize] += 1;
            if here as f64 >= det.reference_ratio * above.max(below) as f64 {
                wide[s as usize] += 1;
            }
        }
    }
    keys.sort_unstable();
    let mut edges: Vec<Edge> = Vec::new();
    for &k in &keys {
        let (a, b) = ((k >> 32) as u32, k as u32);
        match edges.last_mut() {
            Some(e) if e.a == a && e.b == b => e.support += 1,
            _ => edges.push(Edge {
                a,
                b,
                support: 1,
                offset: -1,
            }),
        }
    }
    let reference = measured
        .iter()
        .zip(&wide)
        .map(|(&m, &wd)| m >= REFERENCE_COLUMNS && 2 * wd > m)
        .collect();
    Adjacency { edges, reference }
}

/// Union-find keeping `label(x) - label(parent(x))`.
struct OffsetSets {
    parent: Vec<u32>,
    offset: Vec<i32>,
    size: Vec<u32>,
    path: Vec<u32>,
}

/// What joining two segments did.
enum Join {
    Merged,
    Consistent,
    Conflict,
}

impl OffsetSets {
    fn new(n: usize) -> OffsetSets {
        OffsetSets {
            parent: (0..n as u32).collect(),
            offset: vec![0; n],
            size: vec![1; n],
            path: Vec::new(),
        }
    }

    /// The root of `x` and `label(x) - label(root)`.
    fn find(&mut self, x: u32) -> (u32, i32) {
        let mut r = x;
        self.path.clear();
        while self.parent[r as usize] != r {
            self.path.push(r);
            r = self.parent[r as usize];
        }
        for &n in self.path.iter().rev() {
            let p = self.parent[n as usize];
            if p != r {
                self.offset[n as usize] += self.offset[p as usize];
            }
            self.parent[n as usize] = r;
        }
        (r, if x == r { 0 } else { self.offset[x as usize] })
    }

    /// Records `label(b) = label(a) + d`.
    fn join(&mut self, a: u32, b: u32, d: i32) -> Join {
        let (ra, pa) = self.find(a);
        let (rb, pb) = self.find(b);
        if ra == rb {
            return if pb - pa == d {
                Join::Consistent
            } else {
                Join::Conflict
            };
        }
        // label(rb) - label(ra) = pa + d - pb.
        let delta = pa + d - pb;
        if self.size[ra as usize] >= self.size[rb as usize] {
            self.parent[rb as usize] = ra;
            self.offset[rb as usize] = delta;
            self.size[ra as usize] += self.size[rb as usize];
        } else {
            self.parent[ra as usize] = rb;
            self.offset[ra as usize] = -delta;
            self.size[rb as usize] += self.size[ra as usize];
        }
        Join::Merged
    }
}

/// The tree edges (indices into `edges`) on the path from `from` to `to`, `None` if they are
/// not connected by `tree`.
fn tree_path(
    node_count: usize,
    edges: &[Edge],
    tree: &[usize],
    from: u32,
    to: u32,
) -> Option<Vec<usize>> {
    let mut adjacency: Vec<Vec<(u32, usize)>> = vec![Vec::new(); node_count];
    for &e in tree {
        let Edge { a, b, .. } = edges[e];
        adjacency[a as usize].push((b, e));
        adjacency[b as usize].push((a, e));
    }
    let mut via = vec![(NONE, usize::MAX); node_count];
    via[from as usize] = (from, usize::MAX);
    let mut queue = std::collections::VecDeque::from([from]);
    while let Some(n) = queue.pop_front() {
        if n == to {
            break;
        }
        for &(m, e) in &adjacency[n as usize] {
            if via[m as usize].0 == NONE {
                via[m as usize] = (n, e);
                queue.push_back(m);
            }
        }
    }
    if via[to as usize].0 == NONE {
        return None;
    }
    let mut path = Vec::new();
    let mut n = to;
    while n != from {
        let (p, e) = via[n as usize];
        path.push(e);
        n = p;
    }
    Some(path)
}

/// The nodes reachable from `start` over `tree` without crossing edge `cut`.
fn tree_side(
    node_count: usize,
    edges: &[Edge],
    tree: &[usize],
    cut: usize,
    start: u32,
) -> Vec<bool> {
    let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); node_count];
    for &e in tree {
        if e != cut {
            let Edge { a, b, .. } = edges[e];
            adjacency[a as usize].push(b);
            adjacency[b as usize].push(a);
        }
    }
    let mut seen = vec![false; node_count];
    seen[start as usize] = true;
    let mut stack = vec![start];
    while let Some(n) = stack.pop() {
        for &m in &adjacency[n as usize] {
            if !seen[m as usize] {
                seen[m as usize] = true;
                stack.push(m);
            }
        }
    }
    seen
}

/// Step 4 continued: joins groups through the weak edges between them, where those edges
/// agree: for each pair of groups, the offsets the edges between them imply are weighed, and
/// the groups are joined when one offset carries at least [`UNANIMITY`] of the weight (and
/// `min_votes`); a pair whose edges disagree (the links across an occluding edge do) stays
/// apart. In rounds, strongest agreement first, each group joining at most once per round (its
/// votes change when it grows), until nothing changes.
fn merge_unanimous(sets: &mut OffsetSets, weak: &[Edge], min_votes: u64) {
    use std::collections::HashMap;
    for _ in 0..MAX_ROUNDS {
        // (root a, root b) with a < b -> offset label(b) - label(a) -> weight.
        let mut votes: HashMap<(u32, u32), HashMap<i32, u64>> = HashMap::new();
        for e in weak {
            let (ra, pa) = sets.find(e.a);
            let (rb, pb) = sets.find(e.b);
            if ra == rb {
                continue;
            }
            let delta = pa + e.offset - pb;
            let (key, delta) = if ra < rb {
                ((ra, rb), delta)
            } else {
                ((rb, ra), -delta)
            };
            *votes.entry(key).or_default().entry(delta).or_default() += e.support as u64;
        }
        let mut decided: Vec<(u64, u32, u32, i32)> = votes
            .into_iter()
            .filter_map(|((a, b), ballot)| {
                let total: u64 = ballot.values().sum();
                let (&delta, &best) = ballot
                    .iter()
                    .max_by(|x, y| x.1.cmp(y.1).then(y.0.cmp(x.0)))?;
                (best as f64 >= UNANIMITY * total as f64 && best >= min_votes)
                    .then_some((best, a, b, delta))
            })
            .collect();
        if decided.is_empty() {
            return;
        }
        decided.sort_by(|x, y| y.0.cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        // One merge per group and round: a group's votes change when it grows.
        let mut touched = std::collections::HashSet::new();
        let mut merged = false;
        for (_, a, b, delta) in decided {
            if touched.contains(&a) || touched.contains(&b) {
                continue;
            }
            touched.insert(a);
            touched.insert(b);
            if matches!(sets.join(a, b, delta), Join::Merged) {
                merged = true;
            }
        }
        if !merged {
            return;
        }
    }
}

/// Step 4: the stripe index of every segment.
fn index_segments(
    segments: &[Segment],
    all_edges: &[Edge],
    reference: &[bool],
    reference_index: i32,
    det: &Detection,
    stats: &mut Stats,
) -> Vec<Option<i32>> {
    let count = segments.len();
    // Strong edges: two segments stacked over most of the columns they share.
    let strong = |e: &Edge| {
        let (sa, sb) = (&segments[e.a as usize], &segments[e.b as usize]);
        let shared = sa.last_column.min(sb.last_column) as i64
            - sa.first_column.max(sb.first_column) as i64
            + 1;
        e.offset != 0
            && e.support >= STRONG_COLUMNS * det.min_segment_px
            && e.support as f64 >= STRONG_FRACTION * shared as f64
    };
    let edges: Vec<Edge> = all_edges.iter().copied().filter(|e| strong(e)).collect();
    let weak: Vec<Edge> = all_edges.iter().copied().filter(|e| !strong(e)).collect();
    let edges = &edges[..];
    let mut banned = vec![false; edges.len()];
    let mut unresolved = Vec::new();
    let mut restart = 0;
    let mut sets = loop {
        let mut sets = OffsetSets::new(count);
        let mut tree: Vec<usize> = Vec::new();
        let mut again = false;
        unresolved.clear();
        for (e, &edge) in edges.iter().enumerate() {
            if banned[e] {
                continue;
            }
            let Edge {
                a,
                b,
                support,
                offset,
            } = edge;
            match sets.join(a, b, offset) {
                Join::Merged => tree.push(e),
                Join::Consistent => {}
                Join::Conflict => {
                    let Some(path) = tree_path(count, edges, &tree, a, b) else {
                        banned[e] = true;
                        continue;
                    };
                    let weakest = path
                        .iter()
                        .copied()
                        .min_by(|&x, &y| edges[x].support.cmp(&edges[y].support).then(y.cmp(&x)));
                    let Some(weakest) = weakest else {
                        banned[e] = true;
                        continue;
                    };
                    if support * WEAK_EDGE_FRACTION < edges[weakest].support {
                        banned[e] = true;
                        continue;
                    }
                    if restart == MAX_RESTARTS {
                        unresolved.push(a);
                        continue;
                    }
                    stats.conflicts += 1;
                    let Edge { a: wa, b: wb, .. } = edges[weakest];
                    let side_a = tree_side(count, edges, &tree, weakest, wa);
                    let side_b = tree_side(count, edges, &tree, weakest, wb);
                    for (f, edge) in edges.iter().enumerate() {
                        let (x, y) = (edge.a as usize, edge.b as usize);
                        if (side_a[x] && side_b[y]) || (side_b[x] && side_a[y]) {
                            banned[f] = true;
                        }
                    }
                    banned[weakest] = true;
                    banned[e] = true;
                    again = true;
                    break;
                }
            }
        }
        if !again {
            break sets;
        }
        restart += 1;
    };
    merge_unanimous(&mut sets, &weak, det.min_segment_px as u64);
    // Each group's offset from its reference segments.
    let mut group_offset: Vec<Option<Option<i32>>> = vec![None; count];
    for s in 0..count as u32 {
        if !reference[s as usize] {
            continue;
        }
        let (root, offset) = sets.find(s);
        let implied = reference_index - offset;
        let slot = &mut group_offset[root as usize];
        *slot = match *slot {
            None => Some(Some(implied)),
            Some(Some(o)) if o == implied => Some(Some(o)),
            _ => Some(None),
        };
    }
    for a in unresolved.iter().copied() {
        let (root, _) = sets.find(a);
        group_offset[root as usize] = Some(None);
    }
    // Group sizes, to count the groups left unindexed (fragments of a few centres aside).
    let mut group_centres = vec![0u32; count];
    for s in 0..count as u32 {
        let (root, _) = sets.find(s);
        group_centres[root as usize] += segments[s as usize].centres;
    }
    let mut roots_seen = vec![false; count];
    let mut labels = Vec::with_capacity(count);
    for s in 0..count as u32 {
        let (root, offset) = sets.find(s);
        let first = !roots_seen[root as usize]
            && group_centres[root as usize] >= det.min_segment_px * STRONG_COLUMNS;
        roots_seen[root as usize] = true;
        match group_offset[root as usize] {
            Some(Some(o)) => labels.push(Some(o + offset)),
            Some(None) => {
                if first {
                    stats.groups_with_disagreeing_references += 1;
                }
                labels.push(None);
            }
            None => {
                if first {
                    stats.groups_without_reference += 1;
                }
                labels.push(None);
            }
        }
    }
    labels
}

/// Step 5's mesh over indexed points `(stripe, column, point in scanner frame)`: vertex `i` is
/// `items[i]`. Returns the triangles and the number of points left out as duplicates (two
/// points of one stripe in one column).
pub(crate) fn mesh_grid(
    calibration: &Calibration,
    items: &[(i32, u32, DVec3)],
) -> (Vec<[u32; 3]>, usize) {
    let w = calibration.width_px as usize;
    let Some(lo) = items.iter().map(|i| i.0).min() else {
        return (Vec::new(), 0);
    };
    let hi = items.iter().map(|i| i.0).max().unwrap_or(lo);
    let rows = (hi as i64 - lo as i64 + 1) as usize;
    if rows > 1 << 16 {
        return (Vec::new(), 0);
    }
    const DUPLICATE: u32 = NONE - 1;
    let mut grid = vec![NONE; rows * w];
    let mut duplicates = 0;
    for (i, &(n, c, _)) in items.iter().enumerate() {
        if c as usize >= w {
            continue;
        }
        let slot = &mut grid[(n - lo) as usize * w + c as usize];
        *slot = match *slot {
            NONE => i as u32,
            DUPLICATE => {
                duplicates += 1;
                DUPLICATE
            }
            _ => {
                duplicates += 2;
                DUPLICATE
            }
        };
    }
    let at = |n: usize, c: usize| -> Option<u32> {
        let v = grid[n * w + c];
        (v < DUPLICATE).then_some(v)
    };
    let factor = calibration.detection.max_edge_stripes * calibration.w_mm / calibration.dp_mm;
    let short = |corners: &[u32]| {
        let points: Vec<DVec3> = corners.iter().map(|&v| items[v as usize].2).collect();
        let depth = points
            .iter()
            .map(|p| calibration.dp_mm - p.x)
            .fold(0.0_f64, f64::max);
        let limit = factor * depth;
        (0..points.len())
            .all(|i| (i + 1..points.len()).all(|j| (points[i] - points[j]).length() <= limit))
    };
    let mut triangles = Vec::new();
    for n in 0..rows.saturating_sub(1) {
        for c in 0..w.saturating_sub(1) {
            // Image layout: stripe n + 1 lies above stripe n. a b / d e.
            let a = at(n + 1, c);
            let b = at(n + 1, c + 1);
            let d = at(n, c);
            let e = at(n, c + 1);
            match (a, b, d, e) {
                (Some(a), Some(b), Some(d), Some(e)) if short(&[a, b, d, e]) => {
                    triangles.push([a, d, b]);
                    triangles.push([b, d, e]);
                }
                (Some(_), Some(_), Some(_), Some(_)) => {}
                (Some(a), Some(b), Some(d), None) if short(&[a, b, d]) => triangles.push([a, d, b]),
                (None, Some(b), Some(d), Some(e)) if short(&[b, d, e]) => triangles.push([b, d, e]),
                (Some(a), None, Some(d), Some(e)) if short(&[a, d, e]) => triangles.push([a, d, e]),
                (Some(a), Some(b), None, Some(e)) if short(&[a, b, e]) => triangles.push([a, e, b]),
                _ => {}
            }
        }
    }
    (triangles, duplicates)
}

/// The triangles of [`mesh_grid`] alone.
pub(crate) fn mesh_stripes(
    calibration: &Calibration,
    items: &[(i32, u32, DVec3)],
) -> Vec<[u32; 3]> {
    mesh_grid(calibration, items).0
}
