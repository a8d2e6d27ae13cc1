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

/// A stripe whose width (the mean of three centres on either side of a link) changes by more
/// than this ratio from one column to the next, where a neighbour in the column jumps,
/// crosses a depth edge (see [`cut_at_depth_edges`]).
const WIDTH_STEP: f64 = 1.3;

/// Centres on either side of a link whose widths are averaged for [`WIDTH_STEP`].
const WIDTH_CENTRES: usize = 3;

/// Step 2 continued: cuts the strong links where a stripe crosses a depth edge (issue 12). A
/// stripe of one surface may meet a stripe of another, farther one end to end at nearly the
/// same row (the block's silhouette over the table, a pocket's rim): one chain, two stripe
/// indices. There the stripe's width steps (the two surfaces face the projector differently:
/// the mean width of [`WIDTH_CENTRES`] centres either side changes by more than
/// [`WIDTH_STEP`], the link being where it changes most), and a neighbour in the column jumps
/// by more than [`Detection::max_step_px`] or ends within a column of the link. At a fold of
/// one surface the neighbours run on. Returns the links cut.
pub(super) fn cut_at_depth_edges(
    peaks: &[Peak],
    start: &[u32],
    next: &mut [u32],
    det: &Detection,
) -> usize {
    let mut prev = vec![NONE; next.len()];
    for (i, &j) in next.iter().enumerate() {
        if j != NONE {
            prev[j as usize] = i as u32;
        }
    }
    // The mean width of the centres from `i` on along `towards`.
    let mean = |towards: &[u32], i: usize| {
        let (mut sum, mut k, mut j) = (0.0f64, 0, i as u32);
        while j != NONE && k < WIDTH_CENTRES {
            sum += peaks[j as usize].sigma as f64;
            k += 1;
            j = towards[j as usize];
        }
        (k == WIDTH_CENTRES).then(|| sum / k as f64)
    };
    let ratio: Vec<f64> = (0..next.len())
        .map(|a| {
            let b = next[a];
            if b == NONE {
                return 0.0;
            }
            match (mean(&prev, a), mean(next, b as usize)) {
                (Some(x), Some(y)) if x > 0.0 && y > 0.0 => x.max(y) / x.min(y),
                _ => 0.0,
            }
        })
        .collect();
    let in_column = |i: usize, c: u32| {
        let c = c as usize;
        (start[c] as usize..start[c + 1] as usize).contains(&i)
    };
    // Across the link x -> y, the centre above (or below: `side` -1 or +1) jumps or ends.
    let neighbour_jumps = |x: usize, y: usize, side: isize| {
        let (cx, cy) = (peaks[x].column, peaks[y].column);
        let u = x.checked_add_signed(side).filter(|&u| in_column(u, cx));
        let v = y.checked_add_signed(side).filter(|&v| in_column(v, cy));
        match (u, v) {
            (Some(u), Some(v)) => (peaks[v].row - peaks[u].row).abs() > det.max_step_px,
            (Some(_), None) | (None, Some(_)) => true,
            (None, None) => false,
        }
    };
    let mut cut = Vec::new();
    for a in 0..next.len() {
        let r = ratio[a];
        if r <= WIDTH_STEP {
            continue;
        }
        let (p, b) = (prev[a], next[a] as usize);
        let before = if p != NONE { ratio[p as usize] } else { 0.0 };
        if r < before || r <= ratio[b] {
            continue;
        }
        let mut links = vec![(a, b)];
        if p != NONE {
            links.push((p as usize, a));
        }
        if next[b] != NONE {
            links.push((b, next[b] as usize));
        }
        let edge = links
            .iter()
            .any(|&(x, y)| neighbour_jumps(x, y, -1) || neighbour_jumps(x, y, 1));
        if edge {
            cut.push(a);
        }
    }
    for &a in &cut {
        next[a] = NONE;
    }
    cut.len()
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

    /// Twelve columns, three stripes: up to column 5 rows 10, 20, 30 of width 0.9; from column
    /// 6 the middle one runs on at row 20 but 1.4 wide, and the others `jump` rows away.
    fn depth_edge(jump: f64) -> (Vec<Peak>, Vec<u32>) {
        let mut peaks = Vec::new();
        for c in 0..12u32 {
            let after = c >= 6;
            let sigma = if after { 1.4 } else { 0.9 };
            let shift = if after { jump } else { 0.0 };
            for row in [10.0 - shift, 20.0, 30.0 + shift] {
                peaks.push(Peak {
                    column: c,
                    row,
                    amplitude: 0.5,
                    sigma,
                    whole: true,
                });
            }
        }
        by_column(peaks, 12)
    }

    #[test]
    fn a_stripe_running_on_across_a_depth_edge_is_cut_there() {
        // Issue 12: the neighbours jump 4 px at column 6 and the middle stripe's width steps
        // there: a stripe of another surface met end to end. Only that link (column 5, centre
        // 16, to column 6) is cut.
        let det = Detection::default();
        let (peaks, start) = depth_edge(4.0);
        let (mut next, _) = link_columns(&peaks, &start, 12, &det);
        assert_eq!(next[16], 19);
        assert_eq!(cut_at_depth_edges(&peaks, &start, &mut next, &det), 1);
        assert_eq!(next[16], NONE);
        assert_eq!(next[13], 16);
        assert_eq!(next[19], 22);
        // A fold: the widths step the same way but the neighbours run on; nothing is cut.
        let (peaks, start) = depth_edge(0.0);
        let (mut next, _) = link_columns(&peaks, &start, 12, &det);
        assert_eq!(cut_at_depth_edges(&peaks, &start, &mut next, &det), 0);
        assert!(next.iter().filter(|&&n| n != NONE).count() == 33);
    }
}
