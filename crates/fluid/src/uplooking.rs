//! The up-looking simplicial LLᵀ factorisation of the permuted free-pore system, run on two
//! threads over two disjoint subtrees of the elimination tree, and the planning of those
//! subtrees.
//!
//! **What it computes.** Row by row, row k of L solves L₁₁ l = a (the rows of L before k,
//! restricted to the pattern of row k, which is the reach of A's column k in the
//! elimination tree). In one piece it does exactly what faer's
//! `factorize_simplicial_numeric_llt_with_row_idx` does: the same reach order, the same
//! operations in the same order, so L is the same bit for bit (tested against it).
//!
//! **Where the parallelism comes from.** Row k reads and writes only columns that are
//! descendants of k in the elimination tree. So the rows of two disjoint subtrees can be
//! factorised at the same time, and the rows above them (their common ancestors, the "top")
//! after both. To hand each thread a contiguous piece of every array (safe code: the arrays
//! are split with `split_at_mut`), the elimination order is grouped: positions
//! [0, first_end) hold the first group of subtrees, [first_end, second_end) the second, and
//! [second_end, n) the top. Any order that lists every node after its descendants has the
//! same elimination tree and the same fill, so grouping changes the factor only by the
//! order of rounding ([`group_subtrees`]).
//!
//! A top row's entries in a group's columns, and their updates, are a triangular solve
//! within that group, so each group also computes them, for every top row, in its own
//! task ([`TopPartials`]); up-looking would otherwise do them in the top rows, on one
//! thread, and they are the bulk of the top's work (the last, longest stretch of every
//! group column). Only the top's own block is left for after the join. The top rows add
//! A's entries, the first group's sums and the second's, in that order, so a split factor
//! differs from one piece's by rounding (within 1e-13 of its largest entry on the tested
//! lattice) and is the same bit for bit on one thread and on two.
//!
//! **Invariant.** A [`Split`] is used only after [`Split::holds_for`] has checked, on the
//! current elimination tree, that no node of the first group has its parent in the second
//! and no node of the second its parent in the first (so neither group's rows reach into the
//! other's columns). A carried-over order keeps its split boundaries, but a new pattern
//! can break that property; the factorisation then runs in one piece. Whether a split is
//! used depends on the tree only, never on the thread count.

use crate::system::{FactorIndex, FactorSigned, resize_fitted};
use faer::sparse::SparseColMatRef;

/// Orders whose factor has fewer entries than this are not grouped, so they factorise in
/// one piece (faer's bits) whatever the pool: the two halves would be a few tens of
/// microseconds each, the order of rayon's fork and join.
pub const PARALLEL_FACTOR_MIN_L_NNZ: usize = 16_384;

/// A subtree grouping is kept only when it lets two threads finish in at most this fraction
/// of the one-thread work (estimated from the column counts): below 1/0.85 ≈ 1.18× it is
/// not worth the imbalance of the estimate.
const MIN_PARALLEL_GAIN_FRACTION: f64 = 0.85;

/// Boundaries of the two subtree groups in the elimination order: positions
/// `[0, first_end)`, `[first_end, second_end)`, then the top `[second_end, n)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Split {
    pub first_end: usize,
    pub second_end: usize,
}

impl Split {
    /// Whether the two groups are unions of whole subtrees of `etree` (parents by
    /// position, −1 for a root), i.e. no parent link runs from one group into the other.
    pub fn holds_for(&self, etree: &[FactorSigned]) -> bool {
        let (a, b) = (self.first_end, self.second_end);
        if !(a <= b && b <= etree.len()) {
            return false;
        }
        let in_second = |p: FactorSigned| p >= 0 && (a..b).contains(&(p as usize));
        let in_first = |p: FactorSigned| p >= 0 && (p as usize) < a;
        etree[..a].iter().all(|&p| !in_second(p)) && etree[a..b].iter().all(|&p| !in_first(p))
    }

    /// The split carried to a new order: `map_position` gives each old boundary's new
    /// position (the number of new rows placed before it).
    pub fn carried(&self, map_position: impl Fn(usize) -> usize) -> Self {
        Self {
            first_end: map_position(self.first_end),
            second_end: map_position(self.second_end),
        }
    }
}

/// Estimated work of column j of L: the up-looking factorisation touches each entry of a
/// column once per later entry of it, so about count².
fn column_work(count: FactorIndex) -> f64 {
    let c = f64::from(count);
    c * c
}

/// Groups the elimination order `order` (position → row) into two sets of disjoint
/// subtrees of `etree` (the tree of that order, parents by position) and the top above
/// them, and returns the grouped order with its split; `None` when no grouping would
/// save at least `1 − MIN_PARALLEL_GAIN_FRACTION` of the work on two threads.
///
/// The top is grown greedily from the roots: while the heaviest subtree of the frontier
/// outweighs all the others together, it is replaced by its children (its root joins the
/// top). The frontier's subtrees are then dealt, heaviest first, to the lighter of the two
/// groups. Within each group and in the top the nodes keep their relative order, so every
/// node still comes after its descendants.
pub fn group_subtrees(
    order: &[FactorIndex],
    etree: &[FactorSigned],
    col_counts: &[FactorIndex],
) -> Option<(Vec<usize>, Split)> {
    let n = etree.len();
    if n < 2 {
        return None;
    }
    let work: Vec<f64> = col_counts.iter().map(|&c| column_work(c)).collect();
    let total: f64 = work.iter().sum();
    let mut subtree = work.clone();
    let mut first_child = vec![usize::MAX; n];
    let mut next_sibling = vec![usize::MAX; n];
    let mut frontier = Vec::new();
    // Children have smaller positions than their parents: one ascending pass sums the
    // subtrees; children are linked in descending order, which does not matter here.
    for j in 0..n {
        match usize::try_from(etree[j]) {
            Ok(p) => {
                subtree[p] += subtree[j];
                next_sibling[j] = first_child[p];
                first_child[p] = j;
            }
            Err(_) => frontier.push(j),
        }
    }
    let mut in_top = vec![false; n];
    let mut top_work = 0.0;
    loop {
        let (heaviest_at, &heaviest) = frontier
            .iter()
            .enumerate()
            .max_by(|x, y| subtree[*x.1].total_cmp(&subtree[*y.1]).then(y.0.cmp(&x.0)))?;
        let others: f64 = frontier.iter().map(|&j| subtree[j]).sum::<f64>() - subtree[heaviest];
        if subtree[heaviest] <= others || first_child[heaviest] == usize::MAX {
            break;
        }
        frontier.swap_remove(heaviest_at);
        in_top[heaviest] = true;
        top_work += work[heaviest];
        let mut child = first_child[heaviest];
        while child != usize::MAX {
            frontier.push(child);
            child = next_sibling[child];
        }
    }
    frontier.sort_by(|&x, &y| subtree[y].total_cmp(&subtree[x]).then(x.cmp(&y)));
    // group[j]: 0 = first, 1 = second, 2 = top.
    let mut group = vec![2u8; n];
    let mut loads = [0.0f64; 2];
    for &root in &frontier {
        let g = usize::from(loads[1] < loads[0]);
        loads[g] += subtree[root];
        group[root] = g as u8;
    }
    if top_work + loads[0].max(loads[1]) > MIN_PARALLEL_GAIN_FRACTION * total {
        return None;
    }
    // Descendants of a frontier root take its group (parents come later: descending pass).
    for j in (0..n).rev() {
        if group[j] == 2
            && !in_top[j]
            && let Ok(p) = usize::try_from(etree[j])
        {
            group[j] = group[p];
        }
    }
    let mut grouped = Vec::with_capacity(n);
    for g in 0..3u8 {
        grouped.extend((0..n).filter(|&j| group[j] == g).map(|j| order[j] as usize));
    }
    let first_end = group.iter().filter(|&&g| g == 0).count();
    let second_end = first_end + group.iter().filter(|&&g| g == 1).count();
    Some((
        grouped,
        Split {
            first_end,
            second_end,
        },
    ))
}

/// Work vectors of the factorisation, kept between calls.
#[derive(Clone, Debug, Default)]
pub struct UpLookingWork {
    x: Vec<f64>,
    visited: Vec<isize>,
    reach: Vec<usize>,
    next_in_column: Vec<usize>,
    partials: [TopPartials; 2],
}

/// What one group contributes to the rows of the top: for top row k (position r = k − b
/// in the top, b its first position), the sums −Σ L[i,j]·L[k,j] over the group's columns
/// j, for every top row i ≤ k (i = k: the pivot's), in a packed lower triangle; and the
/// top nodes where the group's part of row k's pattern leaves the group.
#[derive(Clone, Debug, Default)]
struct TopPartials {
    sums: Vec<f64>,
    exits: Vec<usize>,
    exit_start: Vec<usize>,
}

impl UpLookingWork {
    /// Frees the two groups' partial sums of the top (a dense triangle each), which only
    /// a split factorisation reads: held between factorisations they would sit on top of
    /// the next step's peak (a new sparsity pattern built beside the old one).
    pub fn release_partials(&mut self) {
        self.partials = Default::default();
    }
}

impl TopPartials {
    /// Ready for a top of `t` rows: sums zeroed.
    fn reset(&mut self, t: usize) {
        self.sums.clear();
        self.sums.resize(t * (t + 1) / 2, 0.0);
        self.exits.clear();
        self.exit_start.clear();
        self.exit_start.push(0);
    }

    /// Row r's sums (top rows 0..=r).
    fn row(&self, r: usize) -> &[f64] {
        &self.sums[r * (r + 1) / 2..(r + 1) * (r + 2) / 2]
    }

    /// Row r's exits.
    fn exits_of(&self, r: usize) -> &[usize] {
        &self.exits[self.exit_start[r]..self.exit_start[r + 1]]
    }
}

/// A failed pivot: the 1-based row of the first non-positive pivot (faer's convention).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonPositivePivot {
    pub index: usize,
}

/// Up-looking LLᵀ of `a` (upper triangle of the permuted matrix, columns unsorted) into
/// `l_row_idx`/`l_values` under the column pointers `l_col_ptr` (from the column counts of
/// `etree`), diagonal first in each column.
///
/// Without `split` the rows run in one piece, bit for bit as faer's. With `split` (which
/// must hold for `etree`) each group is a rayon task that factorises its own rows and then
/// its part of every top row: the entries of the top rows in its columns, and the
/// partial sums those entries contribute to the top's columns ([`TopPartials`]). The top
/// rows then finish in order: A's entries, plus the first group's sums, plus the
/// second's, then the updates from the top's own columns. Each row's operations and their
/// order are fixed by the split alone, so the bits do not depend on the thread count (on
/// one thread the two tasks run one after the other); they differ from one piece's only
/// by the order of rounding in the top rows.
pub fn factorize(
    l_values: &mut [f64],
    l_row_idx: &mut [FactorIndex],
    l_col_ptr: &[FactorIndex],
    etree: &[FactorSigned],
    a: SparseColMatRef<'_, FactorIndex, f64>,
    split: Option<Split>,
    work: &mut UpLookingWork,
) -> Result<(), NonPositivePivot> {
    let n = etree.len();
    work.x.clear();
    resize_fitted(&mut work.x, n, 0.0);
    work.visited.clear();
    resize_fitted(&mut work.visited, n, -1);
    resize_fitted(&mut work.reach, n, 0);
    resize_fitted(&mut work.next_in_column, n, 0);
    for (next, &start) in work.next_in_column.iter_mut().zip(l_col_ptr) {
        *next = start as usize;
    }
    let Some(split) = split else {
        return Rows::whole(l_col_ptr, etree, a, work, l_row_idx, l_values).factorize(0..n);
    };
    debug_assert!(split.holds_for(etree));
    let (a_end, b_end) = (split.first_end, split.second_end);
    let (l_a, l_b) = (l_col_ptr[a_end] as usize, l_col_ptr[b_end] as usize);
    let top = n - b_end;
    let [partials1, partials2] = &mut work.partials;
    partials1.reset(top);
    partials2.reset(top);
    let (first, second) = {
        let (x1, x2) = work.x.split_at_mut(a_end);
        let (v1, v2) = work.visited.split_at_mut(a_end);
        let (r1, r2) = work.reach.split_at_mut(a_end);
        let (c1, c2) = work.next_in_column.split_at_mut(a_end);
        let (i1, i2) = l_row_idx.split_at_mut(l_a);
        let (w1, w2) = l_values.split_at_mut(l_a);
        let m = b_end - a_end;
        let mut first = Rows {
            base: 0,
            l_base: 0,
            l_col_ptr,
            etree,
            a,
            x: x1,
            visited: v1,
            reach: r1,
            next_in_column: c1,
            l_row_idx: i1,
            l_values: w1,
        };
        let mut second = Rows {
            base: a_end,
            l_base: l_a,
            l_col_ptr,
            etree,
            a,
            x: &mut x2[..m],
            visited: &mut v2[..m],
            reach: &mut r2[..m],
            next_in_column: &mut c2[..m],
            l_row_idx: &mut i2[..l_b - l_a],
            l_values: &mut w2[..l_b - l_a],
        };
        rayon::join(
            move || {
                first.factorize(0..a_end)?;
                first.group_part_of_top(a_end, b_end..n, partials1);
                Ok(())
            },
            move || {
                second.factorize(a_end..b_end)?;
                second.group_part_of_top(b_end, b_end..n, partials2);
                Ok(())
            },
        )
    };
    // The first failing row in row order, as one piece would report it.
    first?;
    second?;
    let [partials1, partials2] = std::mem::take(&mut work.partials);
    let result = Rows::whole(l_col_ptr, etree, a, work, l_row_idx, l_values)
        .finish_top(b_end..n, [&partials1, &partials2]);
    work.partials = [partials1, partials2];
    result
}

/// The arrays one piece of the factorisation works on: node-indexed slices start at node
/// `base`, L's entry slices at entry `l_base`.
struct Rows<'a> {
    base: usize,
    l_base: usize,
    l_col_ptr: &'a [FactorIndex],
    etree: &'a [FactorSigned],
    a: SparseColMatRef<'a, FactorIndex, f64>,
    x: &'a mut [f64],
    visited: &'a mut [isize],
    reach: &'a mut [usize],
    next_in_column: &'a mut [usize],
    l_row_idx: &'a mut [FactorIndex],
    l_values: &'a mut [f64],
}

impl<'a> Rows<'a> {
    /// The whole factor as one piece.
    fn whole(
        l_col_ptr: &'a [FactorIndex],
        etree: &'a [FactorSigned],
        a: SparseColMatRef<'a, FactorIndex, f64>,
        work: &'a mut UpLookingWork,
        l_row_idx: &'a mut [FactorIndex],
        l_values: &'a mut [f64],
    ) -> Self {
        Self {
            base: 0,
            l_base: 0,
            l_col_ptr,
            etree,
            a,
            x: &mut work.x,
            visited: &mut work.visited,
            reach: &mut work.reach,
            next_in_column: &mut work.next_in_column,
            l_row_idx,
            l_values,
        }
    }

    /// Puts in front of the reach (which starts at `start`) the tree path from `i` up to
    /// the first node already marked for this row (`mark`) or at or past `limit`; returns
    /// the reach's new start and the node the walk stopped at. Each path goes in front of
    /// the earlier ones, faer's order, so the reach lists every node after its
    /// descendants.
    fn walk(&mut self, mut i: usize, mark: isize, limit: usize, start: usize) -> (usize, usize) {
        let mut len = 0;
        while i < limit && self.visited[i - self.base] != mark {
            self.reach[len] = i;
            len += 1;
            self.visited[i - self.base] = mark;
            // A root's −1 becomes usize::MAX, past every limit.
            i = self.etree[i] as usize;
        }
        self.reach.copy_within(..len, start - len);
        (start - len, i)
    }

    /// Adds A's column k to the accumulator, for the rows `keep` accepts.
    fn add_column_of_a(&mut self, k: usize, keep: impl Fn(usize) -> bool) {
        for (&i, &aik) in self
            .a
            .row_idx_of_col_raw(k)
            .iter()
            .zip(self.a.val_of_col(k))
        {
            let i = i as usize;
            if keep(i) {
                self.x[i - self.base] += aik;
            }
        }
    }

    /// Row k's step over column j: L[k,j] = x_j / L[j,j], appended to column j, and
    /// x_i −= L[i,j]·L[k,j] for column j's entries so far. With `SPLIT`, the entries at or
    /// past `limit` go to `beyond(i, L[i,j]·L[k,j])` instead. Returns L[k,j].
    fn eliminate<const SPLIT: bool>(
        &mut self,
        j: usize,
        k: usize,
        limit: usize,
        mut beyond: impl FnMut(usize, f64),
    ) -> f64 {
        let (base, l_base) = (self.base, self.l_base);
        let j_start = self.l_col_ptr[j] as usize;
        let slot = &mut self.next_in_column[j - base];
        *slot += 1;
        let row_pos = *slot;
        let xj = self.x[j - base];
        self.x[j - base] = 0.0;
        let dj = self.l_values[j_start - l_base].recip();
        let lkj = xj * dj;
        let range = j_start + 1 - l_base..row_pos - l_base;
        for (&i, &lij) in self.l_row_idx[range.clone()]
            .iter()
            .zip(&self.l_values[range])
        {
            let i = i as usize;
            if !SPLIT || i < limit {
                self.x[i - base] -= lij * lkj;
            } else {
                beyond(i, lij * lkj);
            }
        }
        self.l_values[row_pos - l_base] = lkj;
        self.l_row_idx[row_pos - l_base] = k as FactorIndex;
        lkj
    }

    /// Row k's pivot from what is left of its diagonal, `d`.
    fn pivot(&mut self, k: usize, d: f64) -> Result<(), NonPositivePivot> {
        let k_start = self.l_col_ptr[k] as usize - self.l_base;
        self.l_row_idx[k_start] = k as FactorIndex;
        // Also a NaN pivot.
        if d.is_nan() || d <= 0.0 {
            return Err(NonPositivePivot { index: k + 1 });
        }
        self.l_values[k_start] = d.sqrt();
        Ok(())
    }

    /// Rows `rows` of L, in order, each wholly (its pattern lies in this piece).
    fn factorize(&mut self, rows: std::ops::Range<usize>) -> Result<(), NonPositivePivot> {
        for k in rows {
            let mark = k as isize;
            self.visited[k - self.base] = mark;
            let mut start = self.reach.len();
            let a = self.a;
            for &i in a.row_idx_of_col_raw(k) {
                let i = i as usize;
                if i < k {
                    start = self.walk(i, mark, usize::MAX, start).0;
                }
            }
            self.add_column_of_a(k, |_| true);
            let mut d = self.x[k - self.base];
            self.x[k - self.base] = 0.0;
            for t in start..self.reach.len() {
                let lkj = self.eliminate::<false>(self.reach[t], k, usize::MAX, |_, _| {});
                d -= lkj * lkj;
            }
            self.pivot(k, d)?;
        }
        Ok(())
    }

    /// The group's part of the top rows `top` (the group is nodes `base..end`): for each
    /// top row k, the reach of A's column k within the group, the entries L[k,j] of the
    /// group's columns (appended to them as one piece would), the group's updates of its
    /// own accumulators, and its sums for the top's columns and pivot in `partials`.
    fn group_part_of_top(
        &mut self,
        end: usize,
        top: std::ops::Range<usize>,
        partials: &mut TopPartials,
    ) {
        let (base, b) = (self.base, top.start);
        for k in top {
            let r = k - b;
            let mark = k as isize;
            let mut start = self.reach.len();
            let a = self.a;
            for &i in a.row_idx_of_col_raw(k) {
                let i = i as usize;
                if (base..end).contains(&i) {
                    let (new_start, stop) = self.walk(i, mark, end, start);
                    start = new_start;
                    if stop >= end {
                        // The path left the group: `stop` is a top node (the split holds).
                        partials.exits.push(stop);
                    }
                }
            }
            partials.exit_start.push(partials.exits.len());
            self.add_column_of_a(k, |i| (base..end).contains(&i));
            let sums_start = r * (r + 1) / 2;
            let sums = &mut partials.sums[sums_start..sums_start + r + 1];
            for t in start..self.reach.len() {
                let lkj = self.eliminate::<true>(self.reach[t], k, end, |i, p| sums[i - b] -= p);
                sums[r] -= lkj * lkj;
            }
        }
    }

    /// The top rows `top` after both groups gave their parts: A's entries plus the
    /// groups' sums, then the updates from the top's own columns in the order of the
    /// top's reach (walked from A's top entries and the groups' exits).
    fn finish_top(
        &mut self,
        top: std::ops::Range<usize>,
        partials: [&TopPartials; 2],
    ) -> Result<(), NonPositivePivot> {
        let b = top.start;
        debug_assert_eq!((self.base, self.l_base), (0, 0));
        for k in top {
            let r = k - b;
            let mark = k as isize;
            self.visited[k] = mark;
            let mut start = self.reach.len();
            let a = self.a;
            let a_top = a
                .row_idx_of_col_raw(k)
                .iter()
                .map(|&i| i as usize)
                .filter(|&i| i >= b);
            let exits = partials[0]
                .exits_of(r)
                .iter()
                .chain(partials[1].exits_of(r))
                .copied();
            for i in a_top.chain(exits) {
                if i < k {
                    start = self.walk(i, mark, usize::MAX, start).0;
                }
            }
            self.add_column_of_a(k, |i| i >= b);
            for ((x, &s1), &s2) in self.x[b..=k]
                .iter_mut()
                .zip(partials[0].row(r))
                .zip(partials[1].row(r))
            {
                *x = *x + s1 + s2;
            }
            let mut d = self.x[k];
            self.x[k] = 0.0;
            for t in start..self.reach.len() {
                let lkj = self.eliminate::<false>(self.reach[t], k, usize::MAX, |_, _| {});
                d -= lkj * lkj;
            }
            self.pivot(k, d)?;
        }
        Ok(())
    }
}
