//! The symmetric positive definite system on the free (non-fixed) pores,
//! A = diag(s) + c·L_ff, where L is the conduit Laplacian (L_ii = Σ_j k_ij, L_ij = −k_ij)
//! restricted to free pores, s a per-pore storage term and c a scale.
//!
//! The implicit step uses s_i = V_i/B_f and c = Δt; the steady solve s = 0 and c = 1.
//! Owns the sparsity pattern (upper triangle, compressed sparse columns), the map from
//! conduits to value slots, the cached sparse Cholesky factorisation and the workspace,
//! conjugate gradients preconditioned by that factor while it is stale
//! ([`SpdSystem::solve_pcg`]), and a Jacobi-preconditioned conjugate-gradient alternative.
//!
//! **Stale factor.** The numeric factor is kept after the values change (a new step
//! assembles new volumes and conductances on the same pattern), together with the values it
//! was computed from ([`SpdSystem::factor_source`]). It is then the preconditioner of
//! [`SpdSystem::solve_pcg`]; it is dropped only when the pattern changes. Since it is a
//! function of those values, of the pattern and of the elimination order, restoring the
//! three and refactorising ([`SpdSystem::restore_factor`]) gives the same factor bit for
//! bit.
//!
//! **PCG stopping contract.** [`SpdSystem::solve_pcg`] returns the first iterate x (the
//! warm start counts as iterate 0) whose true residual r = b − A x, recomputed from A (not
//! the recursively updated one), satisfies for every row i
//!
//!   |r_i| ≤ tol · (|A| |x| + |b|)_i,
//!
//! i.e. whose componentwise (Oettli–Prager) backward error is at most tol: x is the exact
//! solution of a system whose every stored coefficient and right-hand side entry differs
//! from the assembled one by at most tol relative. A backward-stable direct solve achieves
//! the same kind of bound at a few ε; the computed residual itself carries a rounding of up
//! to γ_(m+1) ≈ (m+1)ε/2 in these units for a row with m entries (in practice about
//! √m·ε/2), so tol must stay above that floor (the default of the implicit step is
//! 2e-15, about 9ε; see `transient.rs` for what it means for the pressures).
//!
//! Invariants: the pattern depends only on the number of pores, the conduit pore pairs and
//! the fixed mask; its analysis (elimination order, elimination tree, column pointers of
//! L) is computed once per pattern and reused for every numeric factorisation while the
//! pattern is unchanged. Values are refilled in place through the precomputed slot map,
//! and the factor's buffers outlive pattern changes, so a step allocates only when the
//! system outgrows every earlier one.
//!
//! **Elimination order.** The fill-reducing order is kept beside the pattern. A fresh AMD
//! ordering is computed for a new system, or when a new pattern comes without a map from
//! its pores to the previous ones. With such a map ([`SpdSystem::set_pattern_tracked`]),
//! the previous order is carried over instead (each new free row takes the position of the
//! old pore it descends from, ties in row order), which skips the AMD ordering, the
//! costliest part of the analysis; it is kept only while the factor it gives holds at most
//! [`REORDER_FILL_RATIO`] times the fill per row of the last fresh AMD ordering, and
//! replaced by a fresh AMD ordering otherwise. The order is a function of the history, so
//! it is part of the serialized state ([`SpdSystem::elimination_order`]): restoring it
//! gives the same factor, bit for bit.
//!
//! **Two-thread factorisation.** A fresh AMD order is grouped, with the same tree and
//! fill, into two sets of disjoint subtrees and their common ancestors (`uplooking`); the
//! split's boundaries are carried with the order and used only while they hold on the
//! current tree. The two groups then factorise at once on a pool of two or more threads.
//! The bits do not depend on the thread count. Factors below
//! `uplooking::PARALLEL_FACTOR_MIN_L_NNZ` entries are not grouped.
//!
//! faer 0.24 API used: `amd::order` for a fresh ordering (on 32-bit indices, [`FactorIndex`]);
//! `simplicial::prefactorize_symbolic_cholesky` (elimination tree and column counts) once
//! per analysis; `permute_self_adjoint_to_unsorted` (P A Pᵀ) at every numeric
//! factorisation. The up-looking LLᵀ itself (which finds each row's pattern as it goes) is this crate's
//! `uplooking::factorize`, which in one piece has the arithmetic of faer's
//! `simplicial::factorize_simplicial_numeric_llt_with_row_idx` (tested bit for bit against
//! it) and in two groups differs from it by rounding only; the solves gather by P and call
//! the sparse triangular solves with L and Lᵀ. These are the steps faer's
//! `SymbolicCholesky` takes for its simplicial kind (the one it picks for these planar
//! networks, and the faster one: see docs/fluid.md "Simplicial or supernodal"). Because
//! the numeric pass is the crate's own, it takes the analysed tree as it is, so a
//! refactorisation on an unchanged pattern permutes the values only. What the lower level
//! saves: `factorize_symbolic_cholesky` computes the row
//! pattern of L once more in a pass of its own (and checks it), and allocates a new
//! analysis on every pattern change; here the numeric pass fills the pattern and every
//! buffer is reused. On the 10,000-disc coupled run, where the pattern changes at nearly
//! every step, that took the fluid stage from 4.2–4.4 to 3.4 ms per step. The high-level
//! `Llt` types also read faer's process-wide parallelism setting, which a library should
//! not change; and `SparseColMat::new_from_argsort` would allocate a fresh value array per
//! step where the slot map refills the existing one.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::solvers::LltError;
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::simplicial;
use faer::sparse::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_lower_triangular_transpose_in_place,
};
use faer::sparse::utils::{permute_self_adjoint_scratch, permute_self_adjoint_to_unsorted};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use poredem_geometry::capacity::{fit_capacity_to, grow_capacity_to};

use crate::error::{FluidError, Result};
use crate::network::Conduit;
use crate::uplooking::{self, PARALLEL_FACTOR_MIN_L_NNZ, Split, UpLookingWork};

/// Marker for "no slot / not a free pore".
pub(crate) const NONE: usize = usize::MAX;

/// Index type of the pattern's and the factor's compressed arrays: row indices, column
/// pointers, the elimination order and the column counts. 32 bits halve their memory and
/// the index traffic of the ordering, the factorisation and the solves against `usize`
/// (docs/fluid.md, "32-bit indices"). They bound the free rows by 2³¹ − 1 (the tree's
/// parents are [`FactorSigned`]) and the stored entries of A and of L by 2³² − 1;
/// [`Pattern::new`] and the analysis return [`FluidError::LinearAlgebra`] beyond.
pub(crate) type FactorIndex = u32;

/// The signed partner of [`FactorIndex`] that faer uses for elimination-tree parents
/// (−1 for a root).
pub(crate) type FactorSigned = i32;

/// Most free rows the factor's indices allow.
const MAX_FACTOR_ROWS: usize = FactorSigned::MAX as usize;

/// Most stored entries (of A's upper triangle, or of L) the factor's indices allow.
const MAX_FACTOR_ENTRIES: usize = FactorIndex::MAX as usize;

/// The error for a system too large for the factor's 32-bit indices.
fn too_large(what: &str, count: usize, allowed: usize) -> FluidError {
    FluidError::LinearAlgebra {
        message: format!(
            "the free-pore system has {count} {what} (allowed: at most {allowed} for the factor's 32-bit indices)"
        ),
    }
}

/// A carried-over elimination order is kept while its factor holds at most this many
/// times the entries per row of the last fresh AMD ordering's factor; beyond it a fresh
/// AMD ordering is computed. Chosen by measurement (docs/fluid.md, "Changing topology"):
/// on the 10,000-disc coupled run, where the pattern changes at nearly every step, the
/// solve stage was cheapest for bounds of 1.05–1.15 (a fresh ordering every 12–30 steps)
/// and 7–9 % dearer at 1.25; at 1.0 nearly every step reorders, at 1.5 the fill costs more.
pub const REORDER_FILL_RATIO: f64 = 1.1;

/// Sparsity pattern of the free-pore system and the slot map of every conduit.
///
/// Every index is a [`FactorIndex`] (32 bits): a pattern lives beside the one it replaces
/// while the fluid takes a new network, and half-width indices keep that overlap small.
#[derive(Clone, Debug)]
pub(crate) struct Pattern {
    /// Pore → free row, or [`NO_ROW`] for a fixed (drained / prescribed) pore.
    pub free_index: Vec<FactorIndex>,
    /// Free row → pore.
    pub free_pores: Vec<FactorIndex>,
    /// Upper triangle including the diagonal; rows sorted within each column.
    pub symbolic: SymbolicSparseColMat<FactorIndex>,
    /// Value slot of each free row's diagonal entry.
    pub diag_pos: Vec<FactorIndex>,
    /// Value slot of each conduit's off-diagonal entry, [`NO_ROW`] unless both ends are
    /// free.
    pub conduit_pos: Vec<FactorIndex>,
}

/// Marker of [`Pattern`]'s index arrays for "no free row / no off-diagonal slot". Never a
/// valid row (rows stay below 2³¹) or slot ([`Pattern::new`] keeps slots below it).
pub(crate) const NO_ROW: FactorIndex = FactorIndex::MAX;

/// The free row of `pore` in `free_index`, if it has one.
#[inline]
pub(crate) fn free_row(free_index: &[FactorIndex], pore: usize) -> Option<usize> {
    let row = free_index[pore];
    (row != NO_ROW).then_some(row as usize)
}

impl Pattern {
    /// Builds the pattern for `n_pores` pores, the given conduits (already validated) and
    /// the fixed mask.
    ///
    /// # Errors
    /// [`FluidError::LinearAlgebra`] if the free rows, the conduits or the stored entries exceed what
    /// [`FactorIndex`] holds ([`Pattern::check_size`]).
    pub fn new(n_pores: usize, conduits: &[Conduit], fixed: &[bool]) -> Result<Self> {
        Self::check_size(n_pores, conduits.len())?;
        Ok(Self::build(n_pores, conduits, fixed))
    }

    /// [`Pattern::new`] for sizes that passed [`Pattern::check_size`].
    pub fn build(n_pores: usize, conduits: &[Conduit], fixed: &[bool]) -> Self {
        debug_assert_eq!(fixed.len(), n_pores);
        debug_assert!(Self::check_size(n_pores, conduits.len()).is_ok());
        let mut free_index = vec![NO_ROW; n_pores];
        let mut free_pores = Vec::with_capacity(n_pores - fixed.iter().filter(|&&f| f).count());
        for (pore, &is_fixed) in fixed.iter().enumerate() {
            if !is_fixed {
                free_index[pore] = free_pores.len() as FactorIndex;
                free_pores.push(pore as FactorIndex);
            }
        }
        let n = free_pores.len();
        // Upper-triangle entry (lo, hi) lives in column hi. The columns are counted, filled
        // with (lo, conduit) keys, then sorted (by row, ties by conduit) and deduplicated
        // (several conduits may join the same two pores), which gives every conduit its
        // value slot on the way.
        let free_ends = |c: &Conduit| {
            let (a, b) = (free_index[c.pores[0]], free_index[c.pores[1]]);
            (a != NO_ROW && b != NO_ROW).then(|| (a.min(b), a.max(b)))
        };
        let mut next = vec![0 as FactorIndex; n + 1];
        for (_, hi) in conduits.iter().filter_map(free_ends) {
            next[hi as usize + 1] += 1;
        }
        for j in 0..n {
            next[j + 1] += next[j];
        }
        let mut keys = vec![0u64; next[n] as usize];
        for (conduit, (lo, hi)) in conduits
            .iter()
            .enumerate()
            .filter_map(|(k, c)| free_ends(c).map(|e| (k, e)))
        {
            let slot = &mut next[hi as usize];
            keys[*slot as usize] = (u64::from(lo) << 32) | conduit as u64;
            *slot += 1;
        }
        // `next[j]` is now where column j's keys end, and column j starts where j − 1's end.
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(keys.len() + n);
        let mut diag_pos = Vec::with_capacity(n);
        let mut conduit_pos = vec![NO_ROW; conduits.len()];
        col_ptr.push(0);
        let mut start = 0usize;
        for (j, &end) in next[..n].iter().enumerate() {
            let end = end as usize;
            let column = &mut keys[start..end];
            start = end;
            column.sort_unstable();
            let mut last = None;
            for &key in column.iter() {
                let row = (key >> 32) as FactorIndex;
                if Some(row) != last {
                    row_idx.push(row);
                    last = Some(row);
                }
                conduit_pos[(key & u64::from(u32::MAX)) as usize] =
                    (row_idx.len() - 1) as FactorIndex;
            }
            diag_pos.push(row_idx.len() as FactorIndex);
            row_idx.push(j as FactorIndex);
            col_ptr.push(row_idx.len() as FactorIndex);
        }
        drop(keys);
        let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Self {
            free_index,
            free_pores,
            symbolic,
            diag_pos,
            conduit_pos,
        }
    }

    /// Whether a pattern of `n_pores` pores and `n_conduits` conduits fits the factor's
    /// 32-bit indices: at most 2³¹ − 1 pores (so free rows), fewer than 2³² − 1 conduits,
    /// and fewer than 2³² − 1 stored entries (each pore's diagonal and at most one entry
    /// per conduit), so that [`NO_ROW`] is never a row or a slot. [`Pattern::new`] can
    /// fail for no other reason, so a caller that checked this first can build the
    /// pattern after it has started to change its own state.
    ///
    /// # Errors
    /// [`FluidError::LinearAlgebra`] naming the count that is too large.
    pub fn check_size(n_pores: usize, n_conduits: usize) -> Result<()> {
        if n_pores > MAX_FACTOR_ROWS {
            return Err(too_large("free rows", n_pores, MAX_FACTOR_ROWS));
        }
        if n_conduits >= MAX_FACTOR_ENTRIES {
            return Err(too_large("conduits", n_conduits, MAX_FACTOR_ENTRIES - 1));
        }
        if n_conduits + n_pores >= MAX_FACTOR_ENTRIES {
            return Err(too_large(
                "stored entries",
                n_conduits + n_pores,
                MAX_FACTOR_ENTRIES - 1,
            ));
        }
        Ok(())
    }

    /// Number of free rows.
    #[inline]
    pub fn n(&self) -> usize {
        self.free_pores.len()
    }

    /// Number of stored entries (upper triangle with diagonal).
    #[inline]
    pub fn nnz(&self) -> usize {
        self.symbolic.row_idx().len()
    }

    /// Whether `other` has the same free rows and the same stored entries.
    pub fn same_structure(&self, other: &Pattern) -> bool {
        self.free_pores == other.free_pores
            && self.symbolic.col_ptr() == other.symbolic.col_ptr()
            && self.symbolic.row_idx() == other.symbolic.row_idx()
    }
}

/// Simplicial Cholesky factor L of P A Pᵀ (P the elimination order), with the analysis of
/// the current pattern and every buffer the factorisations and solves use. The buffers
/// outlive pattern changes (a new analysis refills them), so a step allocates only when
/// the system grows past every earlier size.
struct Factor {
    /// Whether the analysis below belongs to the current pattern and order.
    analysed: bool,
    /// The elimination order: position → free row, and its inverse.
    perm_fwd: Vec<FactorIndex>,
    perm_inv: Vec<FactorIndex>,
    /// Upper triangle of P A Pᵀ, refilled from the assembled values at every numeric
    /// factorisation (faer's permutation, the one its `SymbolicCholesky` applies).
    permuted_col_ptr: Vec<FactorIndex>,
    permuted_row_idx: Vec<FactorIndex>,
    permuted_values: Vec<f64>,
    /// Elimination tree and column counts of P A Pᵀ (computed once per analysis).
    etree: Vec<FactorSigned>,
    col_counts: Vec<FactorIndex>,
    /// Columns of L: pointers from the analysis, row indices and values from the numeric
    /// factorisation (diagonal first in each column). After a successful numeric
    /// factorisation the pointers and row indices move into `l_structure`, checked once,
    /// so the solves that follow (several per step in PCG) do not check them again.
    l_col_ptr: Vec<FactorIndex>,
    l_row_idx: Vec<FactorIndex>,
    l_structure: Option<SymbolicSparseColMat<FactorIndex>>,
    l_values: Vec<f64>,
    /// Right-hand side in elimination order during a solve.
    permuted_rhs: Vec<f64>,
    workspace: MemBuffer,
    workspace_req: StackReq,
    /// The subtree split of the elimination order, kept only if it holds for the
    /// analysed elimination tree (see `uplooking`).
    split: Option<Split>,
    /// Work vectors of the up-looking factorisation.
    uplooking: UpLookingWork,
    /// Whether a numeric factorisation of this analysis succeeded. The values it was
    /// computed from stay in `permuted_values` (only a factorisation refills them), so
    /// no copy of them is kept ([`SpdSystem::factor_source`] gathers them back).
    factorised: bool,
    /// Whether the values the factor was computed from equal the current assembled values
    /// (the factor is exact, not stale).
    numeric_ready: bool,
}

impl Default for Factor {
    fn default() -> Self {
        Self {
            analysed: false,
            perm_fwd: Vec::new(),
            perm_inv: Vec::new(),
            permuted_col_ptr: Vec::new(),
            permuted_row_idx: Vec::new(),
            permuted_values: Vec::new(),
            etree: Vec::new(),
            col_counts: Vec::new(),
            l_col_ptr: Vec::new(),
            l_row_idx: Vec::new(),
            l_structure: None,
            l_values: Vec::new(),
            permuted_rhs: Vec::new(),
            workspace: MemBuffer::new(StackReq::EMPTY),
            workspace_req: StackReq::EMPTY,
            split: None,
            uplooking: UpLookingWork::default(),
            factorised: false,
            numeric_ready: false,
        }
    }
}

impl Factor {
    /// Whether a numeric factorisation of the current analysis exists (exact or stale).
    fn has_numeric(&self) -> bool {
        self.analysed && self.factorised
    }

    /// Forgets the analysis and the numeric factor; the buffers stay for the next one.
    fn invalidate(&mut self) {
        self.analysed = false;
        self.factorised = false;
        self.numeric_ready = false;
    }

    /// Entries of L for the analysed pattern.
    fn l_nnz(&self) -> usize {
        match &self.l_structure {
            Some(structure) => structure.row_idx().len(),
            None => self.l_col_ptr.last().map_or(0, |&nnz| nnz as usize),
        }
    }

    /// Moves L's pointers and row indices back out of `l_structure` for a new
    /// factorisation to refill.
    fn open_structure(&mut self) {
        if let Some(structure) = self.l_structure.take() {
            let (_, _, col_ptr, _, row_idx) = structure.into_parts();
            self.l_col_ptr = col_ptr;
            self.l_row_idx = row_idx;
        }
    }

    /// Drops the buffers that the analysis after a fresh ordering refills from empty
    /// anyway (L's row indices and values, the permuted matrix): the ordering's workspace
    /// then takes their place instead of coming on top of them, which was the heap's peak
    /// of a coupled run (docs/performance.md). Only called without an analysis, so no
    /// factor, stale or exact, is lost.
    fn release_for_ordering(&mut self) {
        debug_assert!(!self.analysed);
        self.open_structure();
        self.l_row_idx = Vec::new();
        self.l_values = Vec::new();
        self.permuted_row_idx = Vec::new();
        self.permuted_values = Vec::new();
    }

    /// Moves L's pointers and row indices into `l_structure` (after a successful numeric
    /// factorisation), checking them once.
    fn close_structure(&mut self) {
        let n = self.perm_fwd.len();
        self.l_structure = Some(SymbolicSparseColMat::new_unsorted_checked(
            n,
            n,
            std::mem::take(&mut self.l_col_ptr),
            None,
            std::mem::take(&mut self.l_row_idx),
        ));
    }

    /// Makes the workspace hold at least `req`.
    fn reserve_workspace(&mut self, req: StackReq) {
        let needed = self.workspace_req.or(req);
        if needed != self.workspace_req {
            self.workspace = MemBuffer::new(needed);
            self.workspace_req = needed;
        }
    }

    /// Fills the upper triangle of P A Pᵀ from `a` (the values in the analysed layout).
    fn permute(&mut self, a: SparseColMatRef<'_, FactorIndex, f64>) {
        let n = self.perm_fwd.len();
        let perm = PermRef::new_checked(&self.perm_fwd, &self.perm_inv, n);
        permute_self_adjoint_to_unsorted(
            &mut self.permuted_values,
            &mut self.permuted_col_ptr,
            &mut self.permuted_row_idx,
            a,
            perm,
            Side::Upper,
            Side::Upper,
            MemStack::new(&mut self.workspace),
        );
    }

    /// The up-looking LLᵀ of the permuted matrix on the analysed tree (see `uplooking`),
    /// filling the row indices and values of L under the column pointers of the analysis:
    /// in two subtree groups (as two rayon tasks) and the top when the split holds, else in
    /// one piece with faer's arithmetic.
    fn numeric(&mut self) -> std::result::Result<(), LltError> {
        debug_assert!(self.analysed);
        self.open_structure();
        let n = self.perm_fwd.len();
        let permuted = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_unsorted_checked(
                n,
                n,
                &self.permuted_col_ptr,
                None,
                &self.permuted_row_idx,
            ),
            &self.permuted_values,
        );
        let result = uplooking::factorize(
            &mut self.l_values,
            &mut self.l_row_idx,
            &self.l_col_ptr,
            &self.etree,
            permuted,
            self.split,
            &mut self.uplooking,
        )
        .map_err(|e| LltError::NonPositivePivot { index: e.index });
        self.uplooking.release_partials();
        if result.is_ok() {
            self.close_structure();
        }
        result
    }

    /// Analyses pattern `a` in elimination order `order` (position → free row) — the
    /// permutation, the elimination tree and the column pointers of L — unless L would
    /// hold more than `max_l_nnz` entries (`None`: nothing analysed). `split` is kept if it
    /// holds for the tree. The numeric factorisation is [`Factor::numeric`].
    fn analyse(
        &mut self,
        a: SparseColMatRef<'_, FactorIndex, f64>,
        order: &[usize],
        split: Option<Split>,
        max_l_nnz: f64,
    ) -> Option<()> {
        let n = order.len();
        let nnz = a.symbolic().row_idx().len();
        self.invalidate();
        self.open_structure();
        self.perm_fwd.clear();
        resize_fitted(&mut self.perm_fwd, n, 0);
        for (position, &row) in self.perm_fwd.iter_mut().zip(order) {
            *position = row as FactorIndex;
        }
        resize_fitted(&mut self.perm_inv, n, 0);
        for (position, &row) in order.iter().enumerate() {
            self.perm_inv[row] = position as FactorIndex;
        }
        resize_fitted(&mut self.permuted_col_ptr, n + 1, 0);
        resize_fitted(&mut self.permuted_row_idx, nnz, 0);
        resize_fitted(&mut self.permuted_values, nnz, 0.0);
        resize_fitted(&mut self.etree, n, 0);
        resize_fitted(&mut self.col_counts, n, 0);
        resize_fitted(&mut self.permuted_rhs, n, 0.0);
        self.reserve_workspace(StackReq::any_of(&[
            permute_self_adjoint_scratch::<FactorIndex>(n),
            simplicial::prefactorize_symbolic_cholesky_scratch::<FactorIndex>(n, nnz),
        ]));
        self.permute(a);
        simplicial::prefactorize_symbolic_cholesky(
            &mut self.etree,
            &mut self.col_counts,
            SymbolicSparseColMatRef::new_unsorted_checked(
                n,
                n,
                &self.permuted_col_ptr,
                None,
                &self.permuted_row_idx,
            ),
            MemStack::new(&mut self.workspace),
        );
        resize_fitted(&mut self.l_col_ptr, n + 1, 0);
        self.l_col_ptr[0] = 0;
        // Summed in usize: past what the indices hold the pointers are wrong, but the
        // analysis then ends here, unused.
        let mut total = 0usize;
        for (next, &count) in self.l_col_ptr[1..].iter_mut().zip(&self.col_counts) {
            total += count as usize;
            *next = total as FactorIndex;
        }
        if total as f64 > max_l_nnz || total > MAX_FACTOR_ENTRIES {
            return None;
        }
        resize_fitted(&mut self.l_row_idx, total, 0);
        resize_fitted(&mut self.l_values, total, 0.0);
        self.split = split.filter(|s| s.holds_for(&self.etree));
        self.analysed = true;
        Some(())
    }

    /// The current analysis' order grouped into two subtree groups and a top (see
    /// `uplooking`), when L is large enough for the two-thread factorisation to pay and the
    /// tree splits well enough; `None` otherwise.
    fn grouped_order(&self) -> Option<(Vec<usize>, Split)> {
        if self.l_nnz() < PARALLEL_FACTOR_MIN_L_NNZ {
            return None;
        }
        uplooking::group_subtrees(&self.perm_fwd, &self.etree, &self.col_counts)
    }

    /// Numeric factorisation of `a` on the analysed pattern (same tree: only the values
    /// are permuted anew): row indices and values of L.
    fn refactorize(
        &mut self,
        a: SparseColMatRef<'_, FactorIndex, f64>,
    ) -> std::result::Result<(), LltError> {
        debug_assert!(self.analysed);
        self.permute(a);
        self.numeric()
    }

    /// Solves L Lᵀ (P x) = P rhs in place.
    fn solve_in_place(&mut self, rhs: &mut [f64], par: Par) {
        let n = self.perm_fwd.len();
        for (x, &row) in self.permuted_rhs.iter_mut().zip(&self.perm_fwd) {
            *x = rhs[row as usize];
        }
        let structure = self
            .l_structure
            .as_ref()
            .expect("a solve follows a successful numeric factorisation");
        let l = SparseColMatRef::new(structure.as_ref(), &self.l_values);
        solve_lower_triangular_in_place(
            l,
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.permuted_rhs, n, 1),
            par,
        );
        solve_lower_triangular_transpose_in_place(
            l,
            Conj::Yes,
            MatMut::from_column_major_slice_mut(&mut self.permuted_rhs, n, 1),
            par,
        );
        for (&x, &row) in self.permuted_rhs.iter().zip(&self.perm_fwd) {
            rhs[row as usize] = x;
        }
    }
}

/// Resizes `v` to `n` entries, keeping its capacity within an eighth to a quarter over
/// `n`. The factor's arrays follow the pattern, which changes by a few entries at nearly
/// every step of a coupled run: `Vec`'s doubling would then keep up to half of each unused
/// for the whole run (about 1.5 MB of L alone on 10,000 discs), and a factor that shrank
/// a lot would keep its old size.
pub(crate) fn resize_fitted<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) {
    grow_capacity_to(v, n);
    v.resize(n, fill);
    fit_capacity_to(v, n);
}

/// Empties `v` and gives it room for `n` entries under the policy of [`resize_fitted`], for
/// a buffer refilled by `extend` (which would otherwise double a capacity that falls short).
pub(crate) fn clear_fitted<T>(v: &mut Vec<T>, n: usize) {
    v.clear();
    grow_capacity_to(v, n);
    fit_capacity_to(v, n);
}

/// The assembled free-pore system with its cached factorisation.
pub(crate) struct SpdSystem {
    pattern: Pattern,
    values: Vec<f64>,
    factor: Factor,
    par: Par,
    /// Elimination order of the current pattern (free rows, first eliminated first), or
    /// `None` to compute a fresh AMD ordering at the next factorisation.
    order: Option<Vec<usize>>,
    /// The subtree split of `order` (see `uplooking`), if it has one.
    split: Option<Split>,
    /// Factor entries per row of the last fresh AMD ordering (0 before the first).
    amd_fill_per_row: f64,
    /// How many symbolic factorisations have been computed (for tests and reports).
    pub symbolic_count: usize,
    /// How many fresh AMD orderings have been computed (for tests and reports).
    pub amd_count: usize,
    /// How many numeric factorisations have been computed (for tests and reports).
    pub numeric_count: usize,
    /// How many of them ran with a subtree split that held (see `uplooking`).
    pub split_count: usize,
    /// How many systems [`SpdSystem::solve_pcg`] has solved within its iteration bound.
    pub pcg_solves: usize,
    /// Iterations of those solves, and of the ones that hit the bound.
    pub pcg_iterations: usize,
}

/// The part of an [`SpdSystem`] that is a function of its history rather than of the
/// current network: the elimination order and the fill reference it is checked against.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct EliminationOrder {
    /// Free rows in elimination order; `None` for "fresh AMD at the next factorisation".
    pub order: Option<Vec<usize>>,
    /// Factor entries per row of the last fresh AMD ordering.
    pub amd_fill_per_row: f64,
    /// The order's subtree split for the two-thread factorisation (absent in states
    /// written before it existed: the factorisation then runs in one piece until the next
    /// fresh ordering, with the same bits).
    #[serde(default)]
    pub split: Option<Split>,
}

impl SpdSystem {
    /// A system on `pattern`, factorised with parallelism `par`.
    pub fn new(pattern: Pattern, par: Par) -> Self {
        let nnz = pattern.nnz();
        Self {
            pattern,
            values: vec![0.0; nnz],
            factor: Factor::default(),
            par,
            order: None,
            split: None,
            amd_fill_per_row: 0.0,
            symbolic_count: 0,
            amd_count: 0,
            numeric_count: 0,
            split_count: 0,
            pcg_solves: 0,
            pcg_iterations: 0,
        }
    }

    /// The elimination order and its fill reference, to serialize.
    pub fn elimination_order(&self) -> EliminationOrder {
        EliminationOrder {
            order: self.order.clone(),
            amd_fill_per_row: self.amd_fill_per_row,
            split: self.split,
        }
    }

    /// Restores a serialized elimination order for the current pattern; the next
    /// factorisation uses it (as it would have in the run that saved it).
    ///
    /// # Errors
    /// [`FluidError::LinearAlgebra`] unless the order is a permutation of the free rows and
    /// the fill reference is finite and ≥ 0.
    pub fn restore_elimination_order(&mut self, state: EliminationOrder) -> Result<()> {
        let n = self.pattern.n();
        if !(state.amd_fill_per_row.is_finite() && state.amd_fill_per_row >= 0.0) {
            return Err(FluidError::LinearAlgebra {
                message: format!(
                    "elimination order: fill reference {} (allowed: finite, >= 0)",
                    state.amd_fill_per_row
                ),
            });
        }
        if let Some(order) = &state.order {
            let mut seen = vec![false; n];
            let valid = order.len() == n
                && order
                    .iter()
                    .all(|&r| r < n && !std::mem::replace(&mut seen[r], true));
            if !valid {
                return Err(FluidError::LinearAlgebra {
                    message: format!(
                        "elimination order: {} entries are not a permutation of the {n} free rows",
                        order.len()
                    ),
                });
            }
        }
        if let Some(split) = state.split
            && !(state.order.is_some()
                && split.first_end <= split.second_end
                && split.second_end <= n)
        {
            return Err(FluidError::LinearAlgebra {
                message: format!(
                    "elimination order: split {}..{} (allowed: with an order, \
                     0 <= first end <= second end <= {n})",
                    split.first_end, split.second_end
                ),
            });
        }
        self.factor.invalidate();
        self.order = state.order;
        self.split = state.split;
        self.amd_fill_per_row = state.amd_fill_per_row;
        Ok(())
    }

    /// The current pattern.
    #[inline]
    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// Installs a new pattern; keeps the symbolic factorisation if the structure is
    /// unchanged. Returns whether it was kept. When the structure changed and `previous`
    /// maps every new pore to the old pore it descends from ([`NONE`] for none), the
    /// current elimination order is carried over to the new pattern (see the module docs);
    /// without it the next factorisation computes a fresh AMD ordering.
    pub fn set_pattern_tracked(&mut self, pattern: Pattern, previous: Option<&[usize]>) -> bool {
        let same = self.pattern.same_structure(&pattern);
        if !same {
            self.factor.invalidate();
            self.values.clear();
            resize_fitted(&mut self.values, pattern.nnz(), 0.0);
            (self.order, self.split) = match (self.order.take(), previous) {
                (Some(order), Some(previous)) => {
                    let (order, split) =
                        carried_order(&self.pattern, &order, self.split, &pattern, previous);
                    (Some(order), split)
                }
                _ => (None, None),
            };
        } else {
            self.factor.numeric_ready = false;
        }
        self.pattern = pattern;
        same
    }

    /// Fills A = diag(storage) + scale·L_ff from per-free-row storage terms and per-conduit
    /// conductances. A conduit with one fixed end adds to the free end's diagonal only.
    pub fn assemble(
        &mut self,
        storage: impl Fn(usize) -> f64,
        conduits: &[Conduit],
        conductances: &[f64],
        scale: f64,
    ) {
        let p = &self.pattern;
        let v = &mut self.values;
        v.iter_mut().for_each(|x| *x = 0.0);
        for (row, &slot) in p.diag_pos.iter().enumerate() {
            v[slot as usize] = storage(row);
        }
        for ((c, &k), &slot) in conduits.iter().zip(conductances).zip(&p.conduit_pos) {
            let ck = scale * k;
            let (a, b) = (p.free_index[c.pores[0]], p.free_index[c.pores[1]]);
            if a != NO_ROW {
                v[p.diag_pos[a as usize] as usize] += ck;
            }
            if b != NO_ROW {
                v[p.diag_pos[b as usize] as usize] += ck;
            }
            if slot != NO_ROW {
                v[slot as usize] -= ck;
            }
        }
        self.factor.numeric_ready = false;
    }

    fn matrix(&self) -> SparseColMatRef<'_, FactorIndex, f64> {
        SparseColMatRef::new(self.pattern.symbolic.as_ref(), &self.values)
    }

    /// Numeric Cholesky factorisation of the assembled values; analyses the pattern first
    /// (elimination order, tree, column pointers) if it has no analysis yet.
    pub fn factorize(&mut self) -> Result<()> {
        let n = self.pattern.n();
        if n == 0 {
            return Ok(());
        }
        let matrix = SparseColMatRef::new(self.pattern.symbolic.as_ref(), &self.values);
        let result = if self.factor.analysed {
            self.factor.refactorize(matrix)
        } else {
            let bound = REORDER_FILL_RATIO * self.amd_fill_per_row * n as f64;
            let split = self.split;
            let carried = self.order.take().and_then(|order| {
                self.factor.analyse(matrix, &order, split, bound)?;
                self.order = Some(order);
                Some(())
            });
            if carried.is_none() {
                self.factor.release_for_ordering();
                let mut order = self.amd_order()?;
                let l_nnz_allowed = self.factor.analyse(matrix, &order, None, f64::INFINITY);
                if l_nnz_allowed.is_none() {
                    self.order = None;
                    return Err(too_large(
                        "factor entries in its fill-reducing order",
                        self.factor.col_counts.iter().map(|&c| c as usize).sum(),
                        MAX_FACTOR_ENTRIES,
                    ));
                }
                self.amd_fill_per_row = self.factor.l_nnz() as f64 / n as f64;
                self.amd_count += 1;
                // Same tree and fill, grouped for the two-thread factorisation.
                self.split = None;
                if let Some((grouped, split)) = self.factor.grouped_order() {
                    self.factor
                        .analyse(matrix, &grouped, Some(split), f64::INFINITY);
                    order = grouped;
                    self.split = Some(split);
                }
                self.order = Some(order);
            }
            self.symbolic_count += 1;
            self.factor.numeric()
        };
        self.numeric_count += 1;
        self.split_count += usize::from(self.factor.split.is_some());
        let f = &mut self.factor;
        f.factorised = false;
        if let Err(e) = result {
            // A failed factorisation leaves no usable factor behind.
            f.numeric_ready = false;
            return Err(match e {
                LltError::NonPositivePivot { index } => {
                    FluidError::NotPositiveDefinite { row: index }
                }
            });
        }
        f.factorised = true;
        f.numeric_ready = true;
        Ok(())
    }

    /// Whether a numeric factor of the current pattern exists, exact or stale (computed
    /// from earlier values): the preconditioner [`SpdSystem::solve_pcg`] needs.
    pub fn has_factor(&self) -> bool {
        self.pattern.n() > 0 && self.factor.has_numeric()
    }

    /// The assembled values the current numeric factor was computed from, or `None`
    /// without one: with the pattern and the elimination order, what determines the
    /// factor (see [`SpdSystem::restore_factor`]).
    ///
    /// They are gathered from the permuted matrix the factorisation read (each stored
    /// entry of A's upper triangle is one entry of P A Pᵀ's), so they are the assembled
    /// values of that moment bit for bit; a checkpoint is the only caller.
    pub fn factor_source(&self) -> Option<Vec<f64>> {
        let f = &self.factor;
        if !f.has_numeric() {
            return None;
        }
        let (col_ptr, row_idx) = (
            self.pattern.symbolic.col_ptr(),
            self.pattern.symbolic.row_idx(),
        );
        let mut source = Vec::with_capacity(row_idx.len());
        for (column, range) in col_ptr.windows(2).enumerate() {
            let q = f.perm_inv[column] as usize;
            for &row in &row_idx[range[0] as usize..range[1] as usize] {
                let p = f.perm_inv[row as usize] as usize;
                let (lo, hi) = (p.min(q), p.max(q));
                let start = f.permuted_col_ptr[hi] as usize;
                let end = f.permuted_col_ptr[hi + 1] as usize;
                let at = f.permuted_row_idx[start..end]
                    .iter()
                    .position(|&r| r as usize == lo)
                    .expect("every stored entry of A is one of P A Pᵀ");
                source.push(f.permuted_values[start + at]);
            }
        }
        Some(source)
    }

    /// Recomputes the numeric factor from `source`, values saved by
    /// [`SpdSystem::factor_source`] on the same pattern and elimination order (restore it
    /// first): the factor is then the saved one bit for bit. The assembled values are left
    /// equal to `source`; the next step assembles its own.
    ///
    /// # Errors
    /// [`FluidError::LinearAlgebra`] unless `source` has one finite value per stored entry;
    /// [`FluidError::NotPositiveDefinite`] if they do not factorise.
    pub fn restore_factor(&mut self, source: &[f64]) -> Result<()> {
        if source.len() != self.pattern.nnz() || !source.iter().all(|v| v.is_finite()) {
            return Err(FluidError::LinearAlgebra {
                message: format!(
                    "factor source: {} values for {} stored entries (allowed: one finite value each)",
                    source.len(),
                    self.pattern.nnz()
                ),
            });
        }
        self.values.copy_from_slice(source);
        self.factorize()
    }

    /// A fresh AMD ordering of the current pattern (free rows, first eliminated first).
    ///
    /// The pattern's columns are sorted and free of duplicates, so faer's `amd::order`
    /// takes it as it is (`order_maybe_unsorted` would first copy it sorted: the same
    /// pattern, so the same order).
    fn amd_order(&self) -> Result<Vec<usize>> {
        let n = self.pattern.n();
        let a = self.pattern.symbolic.as_ref();
        let mut fwd = vec![0 as FactorIndex; n];
        let mut inv = vec![0 as FactorIndex; n];
        let mut buffer = MemBuffer::new(amd::order_scratch::<FactorIndex>(n, a.compute_nnz()));
        amd::order(
            &mut fwd,
            &mut inv,
            a,
            amd::Control::default(),
            MemStack::new(&mut buffer),
        )
        .map_err(|e| FluidError::LinearAlgebra {
            message: format!("{e:?}"),
        })?;
        Ok(fwd.into_iter().map(|row| row as usize).collect())
    }

    /// Solves A x = rhs in place with the current factorisation ([`SpdSystem::factorize`]
    /// must have succeeded since the last assembly).
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let n = self.pattern.n();
        debug_assert_eq!(rhs.len(), n);
        if n == 0 {
            return;
        }
        debug_assert!(
            self.factor.numeric_ready,
            "solve_in_place called on a stale or missing factor"
        );
        self.factor.solve_in_place(rhs, self.par);
    }

    /// y = A x, from the stored upper triangle.
    pub fn multiply(&self, x: &[f64], y: &mut [f64]) {
        self.product::<false>(x, y, &mut []);
    }

    /// y = A x from the stored upper triangle, and with `WITH_ABS` also |A||x| into `abs`,
    /// each summed in the same order (column by column; a column's own entries into one
    /// accumulator, added last), so the two share their rounding pattern.
    fn product<const WITH_ABS: bool>(&self, x: &[f64], y: &mut [f64], abs: &mut [f64]) {
        let a = self.matrix();
        let col_ptr = a.symbolic().col_ptr();
        let row_idx = a.symbolic().row_idx();
        let val = a.val();
        y.iter_mut().for_each(|v| *v = 0.0);
        abs.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.pattern.n() {
            let xj = x[j];
            let (mut acc, mut acc_abs) = (0.0, 0.0);
            for k in col_ptr[j] as usize..col_ptr[j + 1] as usize {
                let i = row_idx[k] as usize;
                let v = val[k];
                if i == j {
                    acc += v * xj;
                    if WITH_ABS {
                        acc_abs += (v * xj).abs();
                    }
                } else {
                    y[i] += v * xj;
                    acc += v * x[i];
                    if WITH_ABS {
                        abs[i] += (v * xj).abs();
                        acc_abs += (v * x[i]).abs();
                    }
                }
            }
            y[j] += acc;
            if WITH_ABS {
                abs[j] += acc_abs;
            }
        }
    }

    /// Conjugate gradients on A x = b preconditioned by the current numeric factor, exact
    /// or stale ([`SpdSystem::has_factor`] must hold), starting from the given `x` (warm
    /// start). Stops at the first iterate that meets the contract of the module docs,
    /// componentwise backward error ≤ `tolerance`, and returns `Some(iterations)` (0 when
    /// the warm start already does); `None` after `max_iterations` without it, with `x`
    /// then holding the last iterate. Every step is sequential (fixed summation order), so
    /// the result does not depend on the thread count.
    ///
    /// The true residual replaces the recursive one at every iteration: one more product
    /// with A per iteration, cheap next to the two triangular solves, and the iteration
    /// then never drifts from the residual the contract is checked on.
    pub fn solve_pcg(
        &mut self,
        b: &[f64],
        x: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
        work: &mut CgWork,
    ) -> Option<usize> {
        let n = self.pattern.n();
        debug_assert_eq!(b.len(), n);
        debug_assert!(self.has_factor(), "solve_pcg called without a factor");
        work.resize(n);
        let outcome = self.pcg_iterate(b, x, tolerance, max_iterations, work);
        match outcome {
            Some(iterations) => {
                self.pcg_solves += 1;
                self.pcg_iterations += iterations;
            }
            None => self.pcg_iterations += max_iterations,
        }
        outcome
    }

    fn pcg_iterate(
        &mut self,
        b: &[f64],
        x: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
        work: &mut CgWork,
    ) -> Option<usize> {
        let n = self.pattern.n();
        let CgWork {
            r, z, p, q, abs, ..
        } = work;
        if self.residual_meets(b, x, r, abs, tolerance) {
            return Some(0);
        }
        self.precondition(r, z);
        p.copy_from_slice(z);
        let mut rz = dot(r, z);
        for iteration in 1..=max_iterations {
            self.multiply(p, q);
            let pq = dot(p, q);
            if !(pq > 0.0 && rz.is_finite()) {
                // Breakdown (p = 0 to rounding): no further progress is possible.
                return None;
            }
            let alpha = rz / pq;
            for i in 0..n {
                x[i] += alpha * p[i];
            }
            if self.residual_meets(b, x, r, abs, tolerance) {
                return Some(iteration);
            }
            self.precondition(r, z);
            let rz_new = dot(r, z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        None
    }

    /// r = b − A x from the stored upper triangle (`abs` gets |A||x|, summed in the same
    /// order), and whether every row meets |r_i| ≤ tol·(|A||x| + |b|)_i.
    fn residual_meets(
        &self,
        b: &[f64],
        x: &[f64],
        r: &mut [f64],
        abs: &mut [f64],
        tolerance: f64,
    ) -> bool {
        self.product::<true>(x, r, abs);
        let mut meets = true;
        for ((ri, &bi), &ai) in r.iter_mut().zip(b).zip(abs.iter()) {
            *ri = bi - *ri;
            meets &= ri.abs() <= tolerance * (ai + bi.abs());
        }
        meets
    }

    /// z = M⁻¹ r with the current (possibly stale) factor M = L Lᵀ.
    fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        debug_assert!(
            self.factor.has_numeric(),
            "precondition called without a factor"
        );
        z.copy_from_slice(r);
        self.factor.solve_in_place(z, Par::Seq);
    }

    /// Jacobi-preconditioned conjugate gradients on A x = b, starting from the given `x`
    /// (warm start), until ‖b − A x‖ ≤ `tolerance`·‖b‖. Returns the iteration count.
    pub fn solve_cg(
        &self,
        b: &[f64],
        x: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
        work: &mut CgWork,
    ) -> Result<usize> {
        let n = self.pattern.n();
        work.resize(n);
        let b_norm = norm(b);
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok(0);
        }
        let CgWork {
            r,
            z,
            p,
            q,
            inv_diag,
            ..
        } = work;
        for (d, &slot) in inv_diag.iter_mut().zip(&self.pattern.diag_pos) {
            *d = 1.0 / self.values[slot as usize];
        }
        self.multiply(x, q);
        for i in 0..n {
            r[i] = b[i] - q[i];
        }
        let mut residual = norm(r) / b_norm;
        if residual <= tolerance {
            return Ok(0);
        }
        for i in 0..n {
            z[i] = inv_diag[i] * r[i];
            p[i] = z[i];
        }
        let mut rz = dot(r, z);
        for iteration in 1..=max_iterations {
            self.multiply(p, q);
            let alpha = rz / dot(p, q);
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
            }
            residual = norm(r) / b_norm;
            if residual <= tolerance {
                return Ok(iteration);
            }
            for i in 0..n {
                z[i] = inv_diag[i] * r[i];
            }
            let rz_new = dot(r, z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        Err(FluidError::CgNotConverged {
            iterations: max_iterations,
            residual,
            tolerance,
        })
    }
}

/// The elimination order of `new` carried over from `order` on `old`: each new free row
/// takes the position of the old pore it descends from (`previous[pore]`, [`NONE`] or a
/// fixed old pore for none: after every carried row), ties in row order. A counting sort,
/// O(rows). The split's boundaries move with the rows (a row without a predecessor lands
/// in the top); whether the split still holds is checked on the new tree.
fn carried_order(
    old: &Pattern,
    order: &[usize],
    split: Option<Split>,
    new: &Pattern,
    previous: &[usize],
) -> (Vec<usize>, Option<Split>) {
    let n_old = old.n();
    let mut position_of_old_row = vec![0usize; n_old];
    for (position, &row) in order.iter().enumerate() {
        position_of_old_row[row] = position;
    }
    let key = |pore: usize| {
        let old_pore = previous.get(pore).copied().unwrap_or(NONE);
        match old.free_index.get(old_pore) {
            Some(&row) if row != NO_ROW => position_of_old_row[row as usize],
            _ => n_old,
        }
    };
    let mut start = vec![0usize; n_old + 2];
    for &pore in &new.free_pores {
        start[key(pore as usize) + 1] += 1;
    }
    for k in 0..=n_old {
        start[k + 1] += start[k];
    }
    // start[p]: the new rows placed before old position p.
    let split = split.map(|s| s.carried(|p| start[p.min(n_old + 1)]));
    let mut carried = vec![0usize; new.n()];
    for (row, &pore) in new.free_pores.iter().enumerate() {
        let k = key(pore as usize);
        carried[start[k]] = row;
        start[k] += 1;
    }
    (carried, split)
}

/// Work vectors of [`SpdSystem::solve_cg`], kept between steps.
#[derive(Clone, Debug, Default)]
pub(crate) struct CgWork {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    inv_diag: Vec<f64>,
    /// |A||x| per row (the scale of the PCG stopping test).
    abs: Vec<f64>,
}

impl CgWork {
    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.r,
            &mut self.z,
            &mut self.p,
            &mut self.q,
            &mut self.inv_diag,
            &mut self.abs,
        ] {
            resize_fitted(v, n, 0.0);
        }
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// faer parallelism for a thread count: 1 → sequential, 0 → all rayon threads.
pub(crate) fn parallelism(threads: usize) -> Par {
    match threads {
        1 => Par::Seq,
        n => Par::rayon(n),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fitted_buffer_keeps_an_eighth_to_a_quarter_of_headroom_as_it_grows_and_shrinks() {
        let mut v: Vec<u64> = Vec::new();
        resize_fitted(&mut v, 80_000, 7);
        assert_eq!(v.len(), 80_000);
        assert!(v.iter().all(|&x| x == 7));
        let grown = v.capacity();
        assert!((80_000..=90_000).contains(&grown), "{grown}");
        // A pattern change a few entries larger fits in the headroom.
        resize_fitted(&mut v, 80_500, 0);
        assert_eq!(v.capacity(), grown);
        // Past it, the buffer grows by an eighth, not to twice its size.
        resize_fitted(&mut v, 91_000, 0);
        assert!(v.capacity() <= 91_000 + 91_000 / 8, "{}", v.capacity());
        // A factor that shrank by half gives the excess back.
        resize_fitted(&mut v, 40_000, 0);
        assert!(v.capacity() <= 40_000 + 40_000 / 4, "{}", v.capacity());
        assert_eq!(v.len(), 40_000);
    }

    /// An nx × ny lattice of pores with conduits to the right and upwards; conductances
    /// vary with the position so the values are not all alike.
    fn lattice(nx: usize, ny: usize) -> (usize, Vec<Conduit>, Vec<f64>) {
        let mut conduits = Vec::new();
        let mut conductances = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let p = j * nx + i;
                for q in [(i + 1 < nx).then(|| p + 1), (j + 1 < ny).then(|| p + nx)]
                    .into_iter()
                    .flatten()
                {
                    conduits.push(Conduit {
                        pores: [p, q],
                        length: 1.0,
                    });
                    conductances.push(1.0 + 0.37 * ((p * 7 + q * 3) % 11) as f64);
                }
            }
        }
        (nx * ny, conduits, conductances)
    }

    fn solve(system: &mut SpdSystem, n_pores: usize, conduits: &[Conduit], k: &[f64]) -> Vec<f64> {
        system.assemble(|row| 0.5 + (row % 5) as f64, conduits, k, 3.0);
        system.factorize().unwrap();
        let mut x: Vec<f64> = (0..system.pattern().n())
            .map(|i| (i as f64).sin())
            .collect();
        assert_eq!(x.len(), n_pores);
        system.solve_in_place(&mut x);
        x
    }

    /// A x equals the right-hand side `solve` used (sin i) to rounding.
    fn assert_solves(system: &SpdSystem, x: &[f64]) {
        let mut ax = vec![0.0; x.len()];
        system.multiply(x, &mut ax);
        for (i, lhs) in ax.iter().enumerate() {
            let rhs = (i as f64).sin();
            assert!(
                (lhs - rhs).abs() <= 1e-12 * (1.0 + rhs.abs()),
                "{lhs} vs {rhs}"
            );
        }
    }

    #[test]
    fn factor_buffers_reused_across_pattern_changes_give_a_fresh_systems_bits() {
        // Growing and shrinking systems: every buffer of the reused factor is refilled,
        // so nothing of an earlier, larger factor may leak into a later solution.
        let sizes = [(6, 6), (3, 3), (9, 8), (5, 5), (9, 9), (2, 7)];
        let (n0, c0, _) = lattice(sizes[0].0, sizes[0].1);
        let mut reused = SpdSystem::new(Pattern::new(n0, &c0, &vec![false; n0]).unwrap(), Par::Seq);
        for &(nx, ny) in &sizes {
            let (n, conduits, k) = lattice(nx, ny);
            let pattern = || Pattern::new(n, &conduits, &vec![false; n]).unwrap();
            reused.set_pattern_tracked(pattern(), None);
            let mut fresh = SpdSystem::new(pattern(), Par::Seq);
            let from_reused = solve(&mut reused, n, &conduits, &k);
            let from_fresh = solve(&mut fresh, n, &conduits, &k);
            assert_eq!(from_reused, from_fresh, "{nx} x {ny} lattice");
            assert_solves(&fresh, &from_fresh);
        }
    }

    #[test]
    fn the_factor_source_is_the_values_of_the_last_factorisation_and_restores_its_factor() {
        let (n, conduits, k) = lattice(7, 6);
        let pattern = || Pattern::new(n, &conduits, &vec![false; n]).unwrap();
        let mut system = SpdSystem::new(pattern(), Par::Seq);
        assert!(system.factor_source().is_none());
        solve(&mut system, n, &conduits, &k);
        let factorised = system.values.clone();
        assert_eq!(system.factor_source().unwrap(), factorised);
        // New values without a factorisation: the factor, and its source, stay stale.
        system.assemble(|row| 0.25 + (row % 3) as f64, &conduits, &k, 0.7);
        assert_ne!(system.values, factorised);
        let source = system.factor_source().unwrap();
        assert_eq!(
            source.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            factorised.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        // A fresh system restored from it holds the same factor bit for bit.
        let mut restored = SpdSystem::new(pattern(), Par::Seq);
        restored
            .restore_elimination_order(system.elimination_order())
            .unwrap();
        restored.restore_factor(&source).unwrap();
        assert_eq!(restored.factor.l_values, system.factor.l_values);
        assert_eq!(restored.factor_source().unwrap(), source);
    }

    #[test]
    fn a_system_that_is_not_positive_definite_is_a_typed_error_and_a_valid_one_then_factorises() {
        let (n, conduits, k) = lattice(4, 3);
        let mut system = SpdSystem::new(
            Pattern::new(n, &conduits, &vec![false; n]).unwrap(),
            Par::Seq,
        );
        // A strongly negative storage term on one row makes A indefinite.
        system.assemble(
            |row| if row == 5 { -100.0 } else { 1.0 },
            &conduits,
            &k,
            1.0,
        );
        match system.factorize() {
            Err(FluidError::NotPositiveDefinite { .. }) => {}
            other => panic!("expected NotPositiveDefinite, got {other:?}"),
        }
        assert!(
            !system.has_factor(),
            "a failed factorisation leaves no factor"
        );
        assert!(system.factor_source().is_none());
        // The same pattern with valid values factorises and solves.
        let x = solve(&mut system, n, &conduits, &k);
        assert_solves(&system, &x);
        assert!(system.has_factor());
    }
    /// The factor's current permuted matrix (upper triangle of P A Pᵀ).
    fn permuted_matrix(f: &Factor) -> SparseColMatRef<'_, FactorIndex, f64> {
        let n = f.perm_fwd.len();
        let structure = SymbolicSparseColMatRef::new_unsorted_checked(
            n,
            n,
            &f.permuted_col_ptr,
            None,
            &f.permuted_row_idx,
        );
        SparseColMatRef::new(structure, &f.permuted_values)
    }

    /// faer's own up-looking factorisation of the factor's current permuted matrix.
    fn faers_factor(f: &mut Factor) -> Vec<f64> {
        let n = f.perm_fwd.len();
        let permuted = permuted_matrix(f);
        let l_col_ptr = f.l_structure.as_ref().unwrap().col_ptr().to_vec();
        let nnz = l_col_ptr[n] as usize;
        let (mut values, mut row_idx) = (vec![0.0; nnz], vec![0 as FactorIndex; nnz]);
        let mut stack = MemBuffer::new(StackReq::any_of(&[
            simplicial::prefactorize_symbolic_cholesky_scratch::<FactorIndex>(
                n,
                f.permuted_row_idx.len(),
            ),
            simplicial::factorize_simplicial_numeric_llt_scratch::<FactorIndex, f64>(n),
        ]));
        let (mut etree, mut counts) = (vec![0 as FactorSigned; n], vec![0 as FactorIndex; n]);
        let etree = simplicial::prefactorize_symbolic_cholesky(
            &mut etree,
            &mut counts,
            permuted.symbolic(),
            MemStack::new(&mut stack),
        );
        assert_eq!(etree.into_inner(), &f.etree[..]);
        simplicial::factorize_simplicial_numeric_llt_with_row_idx::<FactorIndex, f64>(
            &mut values,
            &mut row_idx,
            &l_col_ptr,
            etree,
            permuted,
            Default::default(),
            MemStack::new(&mut stack),
        )
        .unwrap();
        assert_eq!(row_idx, f.l_structure.as_ref().unwrap().row_idx());
        values
    }

    /// A 70 x 70 lattice (4,900 rows, L above `PARALLEL_FACTOR_MIN_L_NNZ`), factorised on a
    /// pool of `threads`; returns the system.
    fn large_lattice_on(threads: usize) -> (SpdSystem, usize, Vec<Conduit>, Vec<f64>) {
        let (n, conduits, k) = lattice(70, 70);
        let mut system = SpdSystem::new(
            Pattern::new(n, &conduits, &vec![false; n]).unwrap(),
            Par::Seq,
        );
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            system.assemble(|row| 0.5 + (row % 5) as f64, &conduits, &k, 3.0);
            system.factorize().unwrap();
        });
        (system, n, conduits, k)
    }

    #[test]
    fn the_split_factor_is_the_same_on_one_and_two_threads_and_faers_to_rounding() {
        let (mut one, ..) = large_lattice_on(1);
        let (mut two, ..) = large_lattice_on(2);
        let split = two.factor.split.expect("the lattice's tree splits");
        assert!(split.holds_for(&two.factor.etree));
        assert!(split.first_end > 0 && split.second_end > split.first_end);
        assert_eq!(one.factor.split, Some(split));
        let differing = |x: &[f64], y: &[f64]| x.iter().zip(y).filter(|(a, b)| a != b).count();
        let faer_one = faers_factor(&mut one.factor);
        assert_eq!(
            differing(&one.factor.l_values, &two.factor.l_values),
            0,
            "bits on 1 and 2 threads ({} of one and {} of two differ from faer's)",
            differing(&one.factor.l_values, &faer_one),
            differing(&two.factor.l_values, &faer_one)
        );
        let faer = faers_factor(&mut two.factor);
        let largest = faer.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = faer
            .iter()
            .zip(&two.factor.l_values)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst <= 1e-13 * largest, "{worst:e} of {largest:e}");
        // In one piece (no split) the factor is faer's bit for bit.
        let f = &mut one.factor;
        let n = f.perm_fwd.len();
        let col_ptr = f.l_structure.as_ref().unwrap().col_ptr().to_vec();
        let nnz = col_ptr[n] as usize;
        let (mut values, mut row_idx) = (vec![0.0; nnz], vec![0 as FactorIndex; nnz]);
        uplooking::factorize(
            &mut values,
            &mut row_idx,
            &col_ptr,
            &f.etree,
            permuted_matrix(f),
            None,
            &mut UpLookingWork::default(),
        )
        .unwrap();
        assert_eq!(row_idx, f.l_structure.as_ref().unwrap().row_idx());
        assert_eq!(values, faers_factor(f), "one piece is faer's bit for bit");
    }

    #[test]
    fn grouping_the_order_into_subtrees_keeps_the_fill_and_the_solution() {
        let (mut grouped, n, conduits, k) = large_lattice_on(2);
        // The AMD order's own fill is recorded before grouping.
        assert_eq!(
            grouped.factor.l_nnz() as f64,
            (grouped.amd_fill_per_row * n as f64).round()
        );
        let split = grouped.split.unwrap();
        // The top (common ancestors) is a small part of the rows.
        assert!(n - split.second_end < n / 10, "{split:?} of {n}");
        let x = solve(&mut grouped, n, &conduits, &k);
        assert_solves(&grouped, &x);
    }

    #[test]
    fn a_carried_split_that_no_longer_holds_is_not_used_and_the_bits_stay_those_of_one_piece() {
        let (mut system, n, mut conduits, mut k) = large_lattice_on(2);
        let split = system.split.unwrap();
        // Link a row of the first group to one of the second: their subtrees now share
        // an ancestor below the top, so the split cannot hold on the new tree.
        let position_of = |row: usize, order: &[usize]| order.iter().position(|&r| r == row);
        let order = system.order.clone().unwrap();
        let (a, b) = (order[0], order[split.first_end]);
        conduits.push(Conduit {
            pores: [a, b],
            length: 1.0,
        });
        k.push(2.5);
        let previous: Vec<usize> = (0..n).collect();
        system.set_pattern_tracked(
            Pattern::new(n, &conduits, &vec![false; n]).unwrap(),
            Some(&previous),
        );
        assert_eq!(system.split, Some(split), "carried with the identity map");
        assert_eq!(position_of(a, system.order.as_ref().unwrap()), Some(0));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let x = pool.install(|| solve(&mut system, n, &conduits, &k));
        assert_solves(&system, &x);
        assert_eq!(system.factor.split, None, "the split no longer holds");
        let faer = faers_factor(&mut system.factor);
        assert_eq!(
            faer, system.factor.l_values,
            "one piece is faer's bit for bit"
        );
    }
}
