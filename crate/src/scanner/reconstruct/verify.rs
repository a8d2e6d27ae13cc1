//! Step 4b of [`super::reconstruct()`], the indices checked against every edge: a run of
//! segments tied to the reference through two stripes stacked across hidden ones (a pocket's
//! rim, a block's top edge over the table) comes out one or two stripes off, a smooth surface
//! millimetres from the true one. Locally nothing shows it, but an edge that indexing did not
//! follow (a weak "same stripe" link, a stack outvoted) then contradicts the indices across
//! it: such a run is ambiguous and is left unindexed.
//!
//! Entry point: [`unindex_contradicted`].

use super::adjacency::Edge;
use super::Segment;

/// The root of `i` in the union-find `parent`.
fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// The edges of `tree` (indices into it) on the path from `a` to `b` through the adjacency
/// lists `adjacent` (`(neighbour, tree edge)`), skipping `cut` edges; `None` when not joined.
fn path(
    adjacent: &[Vec<(u32, u32)>],
    cut: &[bool],
    a: u32,
    b: u32,
    from: &mut [u32],
    seen: &mut Vec<u32>,
) -> Option<Vec<u32>> {
    const UNSEEN: u32 = u32::MAX;
    for &s in seen.iter() {
        from[s as usize] = UNSEEN;
    }
    seen.clear();
    let mut queue = std::collections::VecDeque::from([a]);
    from[a as usize] = u32::MAX - 1;
    seen.push(a);
    while let Some(s) = queue.pop_front() {
        if s == b {
            let mut edges = Vec::new();
            let mut s = b;
            while s != a {
                let t = from[s as usize];
                edges.push(t);
                let (x, _) = adjacent[s as usize]
                    .iter()
                    .copied()
                    .find(|&(_, e)| e == t)
                    .unwrap_or((a, t));
                s = x;
            }
            return Some(edges);
        }
        for &(t, e) in &adjacent[s as usize] {
            if !cut[e as usize] && from[t as usize] == UNSEEN {
                from[t as usize] = e;
                seen.push(t);
                queue.push_back(t);
            }
        }
    }
    None
}

/// A side of a cut is left unindexed only when it is at most this fraction of the other
/// (inverse): a short run hanging off a surface, not two halves of one.
const MAX_LIGHTER_FRACTION: u64 = 20;

/// The segments joined to `s` through the tree edges not `cut`.
fn component(adjacent: &[Vec<(u32, u32)>], cut: &[bool], s: u32) -> Vec<u32> {
    let mut members = vec![s];
    let mut seen = std::collections::HashSet::from([s]);
    let mut k = 0;
    while k < members.len() {
        let t = members[k];
        k += 1;
        for &(u, e) in &adjacent[t as usize] {
            if !cut[e as usize] && seen.insert(u) {
                members.push(u);
            }
        }
    }
    members
}

/// Leaves unindexed the runs of segments cut off by contradicting edges, and returns how many
/// segments it left. The indexed segments are joined along the edges their indices agree
/// with, strongest first (a spanning forest). An edge of at least `min_support` columns whose
/// two segments' indices contradict it (`label(b) != label(a) + offset`) closes a cycle that
/// cannot hold: the weakest tree edge on the path between its ends is cut, and the lighter
/// side of that cut (fewer centres; a side with a reference segment counts as heavier) is
/// left unindexed. `edges` come sorted strongest first.
pub(super) fn unindex_contradicted(
    segments: &[Segment],
    edges: &[Edge],
    reference: &[bool],
    labels: &mut [Option<i32>],
    min_support: u32,
) -> usize {
    let n = segments.len();
    let agrees = |e: &Edge| match (labels[e.a as usize], labels[e.b as usize]) {
        (Some(a), Some(b)) => Some(b == a + e.offset),
        _ => None,
    };
    let contradicting: Vec<&Edge> = edges
        .iter()
        .filter(|e| e.support >= min_support && agrees(e) == Some(false))
        .collect();
    if contradicting.is_empty() {
        return 0;
    }
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut tree: Vec<&Edge> = Vec::new();
    let mut adjacent: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
    for e in edges {
        if agrees(e) == Some(true) {
            let (ra, rb) = (root(&mut parent, e.a), root(&mut parent, e.b));
            if ra != rb {
                parent[rb as usize] = ra;
                let t = tree.len() as u32;
                adjacent[e.a as usize].push((e.b, t));
                adjacent[e.b as usize].push((e.a, t));
                tree.push(e);
            }
        }
    }
    let mut cut = vec![false; tree.len()];
    let mut from = vec![u32::MAX; n];
    let mut seen = Vec::new();
    let mut drop = vec![false; n];
    let weigh = |members: &[u32]| {
        let reference = members.iter().any(|&s| reference[s as usize]);
        let centres: u64 = members
            .iter()
            .filter(|&&s| labels[s as usize].is_some())
            .map(|&s| segments[s as usize].centres as u64)
            .sum();
        (reference, centres)
    };
    for e in &contradicting {
        let Some(on_path) = path(&adjacent, &cut, e.a, e.b, &mut from, &mut seen) else {
            continue;
        };
        let Some(&weakest) = on_path.iter().min_by_key(|&&t| tree[t as usize].support) else {
            continue;
        };
        cut[weakest as usize] = true;
        let w = tree[weakest as usize];
        let side_a = component(&adjacent, &cut, w.a);
        let side_b = component(&adjacent, &cut, w.b);
        let (lighter, heavier) = if weigh(&side_a) < weigh(&side_b) {
            (side_a, side_b)
        } else {
            (side_b, side_a)
        };
        let (reference_l, light) = weigh(&lighter);
        let (_, heavy) = weigh(&heavier);
        if reference_l || light * MAX_LIGHTER_FRACTION > heavy {
            // Not a short run hanging off the rest: undecided, leave it.
            cut[weakest as usize] = false;
            continue;
        }
        for s in lighter {
            drop[s as usize] = true;
        }
    }
    let mut count = 0;
    for s in 0..n as u32 {
        if labels[s as usize].is_some() && drop[s as usize] {
            labels[s as usize] = None;
            count += 1;
        }
    }
    count
}
