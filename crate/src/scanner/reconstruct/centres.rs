//! Step 1 of [`super::reconstruct()`], centres: the stripe centres of every image column, with
//! their sub-pixel rows (a Gaussian fit) and widths.
//!
//! Entry points: [`detect`] (the centres, row by row) and [`by_column`] (the same, column by
//! column), giving [`Peak`]s.

/// The least fraction of its fitted Gaussian that the pixels two rows from a centre must keep
/// (less half the least contrast).
const PROFILE_TOLERANCE: f64 = 0.5;

/// A centre during detection.
#[derive(Debug, Clone, Copy)]
pub(super) struct Peak {
    pub(super) column: u32,
    pub(super) row: f64,
    pub(super) amplitude: f32,
    pub(super) sigma: f32,
    /// The profile is whole (not cut by a silhouette, a shadow's edge or a sharp fold).
    pub(super) whole: bool,
}

/// Step 1: the stripe centres, row by row (so sorted by row within each column).
pub(super) fn detect<T: Copy + PartialOrd + Into<f32>>(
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
pub(super) fn by_column(peaks: Vec<Peak>, w: usize) -> (Vec<Peak>, Vec<u32>) {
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

/// A centre whose fitted width is under this fraction of its column neighbours' (the
/// narrower of the two next to it, within 1.5 spacings) is a stripe's tail cut by a
/// silhouette: its centre is biased towards the edge.
const NARROW_FRACTION: f32 = 0.75;

/// A centre under this fraction of its column neighbours' height and under
/// [`FAINT_NARROW_FRACTION`] of their width is a stripe's tail cut by a silhouette too.
const FAINT_FRACTION: f32 = 0.5;

/// See [`FAINT_FRACTION`].
const FAINT_NARROW_FRACTION: f32 = 0.85;

/// Marks as not whole the centres much narrower than their column neighbours
/// ([`NARROW_FRACTION`]), or fainter and narrower ([`FAINT_FRACTION`]). `start` is each column's first centre ([`by_column`]).
pub(super) fn mark_narrow(peaks: &mut [Peak], start: &[u32], spacing_px: f64) {
    let w = start.len().saturating_sub(1);
    let mut narrow = Vec::new();
    for c in 0..w {
        let (lo, hi) = (start[c] as usize, start[c + 1] as usize);
        for i in lo..hi {
            let p = &peaks[i];
            let near = |j: usize| {
                let q = &peaks[j];
                ((q.row - p.row).abs() <= 1.5 * spacing_px).then_some((q.sigma, q.amplitude))
            };
            let above = (i > lo).then(|| near(i - 1)).flatten();
            let below = (i + 1 < hi).then(|| near(i + 1)).flatten();
            let (reference, bright) = match (above, below) {
                (Some(a), Some(b)) => (a.0.min(b.0), a.1.min(b.1)),
                (Some(x), None) | (None, Some(x)) => x,
                (None, None) => continue,
            };
            let faint = p.amplitude < FAINT_FRACTION * bright
                && p.sigma < FAINT_NARROW_FRACTION * reference;
            if p.sigma < NARROW_FRACTION * reference || faint {
                narrow.push(i);
            }
        }
    }
    for i in narrow {
        peaks[i].whole = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stripe width of the sample scanner: 2.5 px full width at half maximum.
    const SIGMA: f64 = 2.5 / 2.354_820_045;

    /// `w` identical columns of `h` rows: background 0.05 plus a Gaussian of height 0.8
    /// centred on row `centre`; rows from `cut` on (if any) keep only the background.
    fn columns(w: usize, h: usize, centre: f64, cut: Option<usize>) -> Vec<f32> {
        let mut pixels = Vec::with_capacity(w * h);
        for r in 0..h {
            let g = (-(r as f64 - centre).powi(2) / (2.0 * SIGMA * SIGMA)).exp();
            let value = if cut.is_some_and(|c| r >= c) {
                0.05
            } else {
                0.05 + 0.8 * g
            };
            pixels.extend(std::iter::repeat_n(value as f32, w));
        }
        pixels
    }

    #[test]
    fn a_gaussian_profile_gives_its_sub_pixel_row_and_width() {
        for centre in [20.0, 20.3, 20.45, 20.7, 21.15] {
            let peaks = detect(&columns(3, 40, centre, None), 3, 40, 1.0, 0.04, 6);
            assert_eq!(peaks.len(), 3, "centre {centre}: {peaks:?}");
            for (c, p) in peaks.iter().enumerate() {
                assert_eq!(p.column, c as u32);
                assert!((p.row - centre).abs() < 0.05, "{} for {centre}", p.row);
                assert!((p.sigma as f64 - SIGMA).abs() < 0.02, "sigma {}", p.sigma);
                // The height is the brightest pixel's, above the background.
                let nearest = (centre.round() - centre).powi(2) / (2.0 * SIGMA * SIGMA);
                let height = 0.8 * (-nearest).exp();
                assert!(
                    (p.amplitude as f64 - height).abs() < 1e-3,
                    "{}",
                    p.amplitude
                );
                assert!(p.whole);
            }
        }
    }

    #[test]
    fn a_cut_profile_is_found_but_not_whole() {
        // The Gaussian of row 20.3 stops two rows under its peak (row 22 and on are dark).
        let peaks = detect(&columns(2, 40, 20.3, Some(22)), 2, 40, 1.0, 0.04, 6);
        assert_eq!(peaks.len(), 2, "{peaks:?}");
        assert!(peaks
            .iter()
            .all(|p| !p.whole && (p.row - 20.3).abs() < 0.05));
        // Too faint: under the least contrast, nothing.
        let faint: Vec<f32> = columns(2, 40, 20.3, None)
            .iter()
            .map(|v| v * 0.04)
            .collect();
        assert!(detect(&faint, 2, 40, 1.0, 0.04, 6).is_empty());
    }

    #[test]
    fn by_column_keeps_rows_sorted_within_columns() {
        let peak = |column, row| Peak {
            column,
            row,
            amplitude: 0.5,
            sigma: 1.0,
            whole: true,
        };
        let (sorted, start) = by_column(vec![peak(1, 3.0), peak(0, 5.0), peak(1, 9.0)], 3);
        assert_eq!(start, vec![0, 1, 3, 3]);
        let rows: Vec<(u32, f64)> = sorted.iter().map(|p| (p.column, p.row)).collect();
        assert_eq!(rows, vec![(0, 5.0), (1, 3.0), (1, 9.0)]);
    }

    #[test]
    fn a_centre_much_narrower_than_its_neighbours_is_not_whole() {
        // Issue 12: the tail of a stripe cut by a silhouette is narrow and gives no point.
        let peak = |row, sigma| Peak {
            column: 0,
            row,
            amplitude: 0.5,
            sigma,
            whole: true,
        };
        let mut peaks = vec![
            peak(10.0, 0.9),
            peak(16.0, 0.6),
            peak(22.0, 0.9),
            peak(28.0, 0.8),
        ];
        mark_narrow(&mut peaks, &[0, 4], 6.0);
        let whole: Vec<bool> = peaks.iter().map(|p| p.whole).collect();
        assert_eq!(whole, vec![true, false, true, true]);
        // Under half as bright and under 0.85 of the width: a tail too.
        let mut peaks = vec![peak(10.0, 0.9), peak(16.0, 0.72), peak(22.0, 0.9)];
        peaks[1].amplitude = 0.2;
        mark_narrow(&mut peaks, &[0, 3], 6.0);
        assert!(!peaks[1].whole && peaks[0].whole && peaks[2].whole);
        // Neighbours farther than 1.5 spacings say nothing.
        let mut peaks = vec![peak(10.0, 0.9), peak(30.0, 0.6)];
        mark_narrow(&mut peaks, &[0, 2], 6.0);
        assert!(peaks.iter().all(|p| p.whole));
    }
}
