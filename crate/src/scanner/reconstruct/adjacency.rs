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

/// Step 3 continued: the weak links between centres of two different segments as edges of
/// offset 0, each weighted by the shorter segment's centres divided by [`WEAK_LINK_DIVISOR`]
/// (at least 1), in the order of `weak`.
pub(super) fn weak_edges(
    weak: &[(u32, u32)],
    peak_segment: &[u32],
    segments: &[Segment],
) -> Vec<Edge> {
    let mut edges = Vec::new();
    for &(a, b) in weak {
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
    edges
}
