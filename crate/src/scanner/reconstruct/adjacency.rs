//! Step 3 of [`super::reconstruct()`], adjacency: segments stacked in the columns (an
//! [`Edge`] of offset -1 between neighbouring stripes), the weak links as edges of offset 0,
//! and the reference segments.
//!
//! Entry points: [`stack_columns`] (the vertical edges and the reference segments) and
//! [`weak_edges`].

use super::centres::Peak;
use super::{Detection, Segment, NONE};

/// A weak "same stripe" edge between two segments counts the shorter one's columns divided by
/// this: it joins what vertical adjacency cannot, but yields to it.
const WEAK_LINK_DIVISOR: u32 = 4;

/// Largest ratio of the gaps above and below a gap for a gap between them to count as the
/// fold between two faces' spacings (see [`stack_columns`]).
const MAX_FOLD_GAP_RATIO: f64 = 2.0;

/// Fewest columns in which a reference candidate's width is measured against both neighbours.
const REFERENCE_COLUMNS: u32 = 16;

/// A relation between two segments: `label(b) = label(a) + offset`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Edge {
    pub(super) a: u32,
    pub(super) b: u32,
    /// Weight of the evidence (columns where it was seen).
    pub(super) support: u32,
    pub(super) offset: i32,
}

/// Result of step 3.
pub(super) struct Adjacency {
    /// Vertical edges (upper segment a, lower segment b, offset -1), unsorted.
    pub(super) edges: Vec<Edge>,
    /// Per segment: recognised as the reference stripe.
    pub(super) reference: Vec<bool>,
    /// Per centre: the gap to the next centre of its column is regular (the two are
    /// successive stripes of one surface); false for a column's last centre.
    pub(super) regular_below: Vec<bool>,
}

/// Step 3: vertical adjacency of segments and reference recognition.
pub(super) fn stack_columns(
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
    let mut regular_below = vec![false; peaks.len()];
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
            // Within ratio of a neighbour, or between two neighbours of similar size (a fold
            // between two faces): a gap between a normal one and one that is itself out of line
            // (an occlusion's) could hide a stripe.
            let near = |x: Option<f64>| x.is_some_and(|x| g * t >= x && g <= x * t);
            let between = g * t >= lo && g <= hi * t && hi <= MAX_FOLD_GAP_RATIO * lo;
            regular.push(near(before) || near(after) || between);
        }
        regular_below[start[c] as usize..start[c] as usize + gaps.len()].copy_from_slice(&regular);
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
    Adjacency {
        edges,
        reference,
        regular_below,
    }
}

/// How far the step of a weak link may fall outside the range of the stripe's slopes on
/// either side of it, pixels. A stripe crossing a fold of the surface is continuous: its step
/// at the fold lies between the slopes before and after it. Where a stripe of one surface ends
/// and another stripe of another surface goes on a pixel or so away (a pocket's rim, the top
/// edge of a block over the table behind it), the step jumps out of that range.
const JOIN_JUMP_PX: f64 = 0.3;

/// The slope of the chain of strong links through centre `i` in direction `towards` (`next`
/// or `prev`), rows per column away from `i` as a step into `i`'s side, over up to two
/// columns; `None` for a centre alone.
fn chain_slope(peaks: &[Peak], towards: &[u32], i: u32) -> Option<f64> {
    let j = towards[i as usize];
    if j == NONE {
        return None;
    }
    let k = towards[j as usize];
    let (far, columns) = if k != NONE { (k, 2.0) } else { (j, 1.0) };
    Some((peaks[far as usize].row - peaks[i as usize].row) / columns)
}

/// Step 3 continued: the weak links between centres of two different segments as edges of
/// offset 0, each weighted by the shorter segment's centres divided by [`WEAK_LINK_DIVISOR`]
/// (at least 1), in the order of `weak`. A link whose step jumps out of the range of the
/// slopes of its two chains ([`JOIN_JUMP_PX`]) is no evidence of one stripe and gives no
/// edge. `next` is the strong link of every centre (step 2).
pub(super) fn weak_edges(
    weak: &[(u32, u32)],
    peaks: &[Peak],
    next: &[u32],
    peak_segment: &[u32],
    segments: &[Segment],
) -> Vec<Edge> {
    let mut prev = vec![NONE; next.len()];
    for (i, &j) in next.iter().enumerate() {
        if j != NONE {
            prev[j as usize] = i as u32;
        }
    }
    let mut edges = Vec::new();
    for &(a, b) in weak {
        let (sa, sb) = (peak_segment[a as usize], peak_segment[b as usize]);
        if sa == NONE || sb == NONE || sa == sb {
            continue;
        }
        // Slopes in rows per column, left to right: before a (from a's chain, leftwards) and
        // after b (from b's chain, rightwards).
        let step = peaks[b as usize].row - peaks[a as usize].row;
        let before = chain_slope(peaks, &prev, a).map(|s| -s);
        let after = chain_slope(peaks, next, b);
        let (lo, hi) = match (before, after) {
            (Some(x), Some(y)) => (x.min(y), x.max(y)),
            (Some(x), None) | (None, Some(x)) => (x, x),
            (None, None) => (step, step),
        };
        if step < lo - JOIN_JUMP_PX || step > hi + JOIN_JUMP_PX {
            continue;
        }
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
    edges
}
