//! Step 2 of [`super::reconstruct()`], segments: centres linked across neighbouring columns
//! into stripe segments, strongly or weakly.
//!
//! Entry points: [`link_columns`] (the strong and the weak links) and [`segments_of`] (the
//! segment of every centre, and the segments).

use super::centres::Peak;
use super::{Detection, Segment, NONE};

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
pub(super) fn link_columns(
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
pub(super) fn segments_of(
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

#[cfg(test)]
mod tests {
    use super::super::centres::by_column;
    use super::*;

    #[test]
    fn centres_link_into_segments_strongly_weakly_or_not_at_all() {
        // Ten columns, three stripes: A climbs 0.1 px a column (one segment); B steps 0.8 px
        // between columns 4 and 5 (more than max_join_bend_px: a weak link between two
        // segments of 5, kept as their run has 10 centres); C jumps 3 px there (more than
        // max_step_px: no link, and two chains of 5, under min_segment_px = 6, are dropped).
        let mut peaks = Vec::new();
        for c in 0..10u32 {
            let after = c >= 5;
            for row in [
                10.0 + 0.1 * c as f64,
                if after { 30.8 } else { 30.0 },
                if after { 53.0 } else { 50.0 },
            ] {
                peaks.push(Peak {
                    column: c,
                    row,
                    amplitude: 0.5,
                    sigma: 1.0,
                    whole: true,
                });
            }
        }
        let (peaks, start) = by_column(peaks, 10);
        let det = Detection::default();
        let (next, weak) = link_columns(&peaks, &start, 10, &det);
        // Column c holds A, B, C as centres 3c, 3c + 1, 3c + 2.
        assert_eq!(weak, vec![(13, 16)]);
        assert_eq!(next[0], 3);
        assert_eq!(next[13], NONE);
        assert_eq!(next[14], NONE);
        assert_eq!(next[11], 14);
        let (segment, segments) = segments_of(&peaks, &start, &next, &weak, 10, &det);
        let spans: Vec<(u32, u32, u32)> = segments
            .iter()
            .map(|s| (s.first_column, s.last_column, s.centres))
            .collect();
        assert_eq!(spans, vec![(0, 9, 10), (0, 4, 5), (5, 9, 5)]);
        assert_eq!(&segment[12..18], &[0, 1, NONE, 0, 2, NONE]);
        assert!(segment.iter().skip(2).step_by(3).all(|&s| s == NONE));
    }
}
