//! The [`Transition`] from one step's pores to the next: the groups of the arc rule, their
//! kinds, the step's churn counts, and the fluid transfer that conserves Σw.
//!
//! Storage is proportional to what changed: the groups touched by the step are *listed*
//! explicitly; every other new pore is *kept* one-to-one from an old pore — the pore of
//! the same index unless it was renumbered (`moved`). [`crate::track_groups`], which
//! compares two independent networks, lists every group.
//!
//! **Transfer.** Fluid is carried as `w`, the fluid volume at zero excess pressure. For a
//! group, `W = Σ_O w` (compensated sum); every new pore gets the common pressure
//! `u_g = B_f (W − V_P)/V_P`, i.e. `w_j = V_j (1 + u_g/B_f) = V_j W / V_P`. A group with
//! one new pore gives it `W` exactly, and the rounding residual of a larger group is added
//! to its largest pore, so `Σ w` is conserved to rounding. Kept pores keep their `w`.

use crate::PoreError;
use crate::sum::CompensatedSum;

/// How a group's pores changed between the two steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum GroupKind {
    /// One old pore, one new pore, the same boundary walk (holes and floaters inside may
    /// differ).
    Unchanged,
    /// One old pore, one new pore, a different boundary walk (a floater joined the wall,
    /// a dangling particle attached or left, …).
    Reshaped,
    /// One old pore became several (contacts formed across it).
    Split,
    /// Several old pores became one (contacts between them broke).
    Merged,
    /// Several old pores became several new ones (splits and merges at once).
    Regrouped,
}

/// Topology churn of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Churn {
    /// Contacts that appeared.
    pub contacts_made: usize,
    /// Contacts that vanished.
    pub contacts_broken: usize,
    /// Pores in the previous step.
    pub pores_before: usize,
    /// Pores in this step.
    pub pores_after: usize,
    /// Groups of kind [`GroupKind::Unchanged`] (kept pores included).
    pub unchanged: usize,
    /// Groups of kind [`GroupKind::Reshaped`].
    pub reshaped: usize,
    /// Groups of kind [`GroupKind::Split`].
    pub split: usize,
    /// Groups of kind [`GroupKind::Merged`].
    pub merged: usize,
    /// Groups of kind [`GroupKind::Regrouped`].
    pub regrouped: usize,
    /// Groups with no new pore (pores that closed) merged into a neighbouring group.
    pub closed_merged_away: usize,
    /// Groups with no old pore (pores that opened) merged into a neighbouring group.
    pub opened_merged_away: usize,
}

impl Churn {
    /// Add another step's counts (pore counts are taken from `other`).
    pub fn accumulate(&mut self, other: &Churn) {
        self.contacts_made += other.contacts_made;
        self.contacts_broken += other.contacts_broken;
        self.pores_before = other.pores_before;
        self.pores_after = other.pores_after;
        self.unchanged += other.unchanged;
        self.reshaped += other.reshaped;
        self.split += other.split;
        self.merged += other.merged;
        self.regrouped += other.regrouped;
        self.closed_merged_away += other.closed_merged_away;
        self.opened_merged_away += other.opened_merged_away;
    }
}

/// One group of a [`Transition`]: pore indices of the previous step and of this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Group<'a> {
    /// Old pore indices (the previous step's numbering), ascending.
    pub old: &'a [u32],
    /// New pore indices (this step's numbering), ascending.
    pub new: &'a [u32],
    /// How the group changed.
    pub kind: GroupKind,
}

/// Where a new pore's fluid comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoreSource {
    /// Kept one-to-one from this old pore (same boundary walk).
    Kept(u32),
    /// A member of this listed group ([`Transition::listed_group`]).
    Group(u32),
}

/// The map from one step's pores to the next (see the module docs).
///
/// Every old pore and every new pore is in exactly one group; after empty groups are
/// merged, every group has at least one old and one new pore (unless one of the two steps
/// has no pores at all).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    pub(crate) n_old: usize,
    pub(crate) n_new: usize,
    pub(crate) old_start: Vec<u32>,
    pub(crate) old_members: Vec<u32>,
    pub(crate) new_start: Vec<u32>,
    pub(crate) new_members: Vec<u32>,
    pub(crate) kinds: Vec<GroupKind>,
    /// (new pore, listed group) for every new member of a listed group, sorted.
    pub(crate) listed_new: Vec<(u32, u32)>,
    /// Whether new pores outside the listed groups are kept one-to-one.
    pub(crate) keeps_unlisted: bool,
    /// Kept pores that were renumbered: (new index, old index), sorted by new index.
    pub(crate) moved: Vec<(u32, u32)>,
    pub(crate) churn: Churn,
    iota: Vec<u32>,
}

impl Transition {
    /// Each of `n` pores kept with the same index.
    pub(crate) fn set_identity(&mut self, n: usize, contacts_made: usize, contacts_broken: usize) {
        self.clear(n, n);
        self.keeps_unlisted = true;
        self.ensure_iota(n);
        self.churn = Churn {
            contacts_made,
            contacts_broken,
            pores_before: n,
            pores_after: n,
            unchanged: n,
            ..Churn::default()
        };
    }

    pub(crate) fn clear(&mut self, n_old: usize, n_new: usize) {
        self.n_old = n_old;
        self.n_new = n_new;
        self.old_start.clear();
        self.old_start.push(0);
        self.old_members.clear();
        self.new_start.clear();
        self.new_start.push(0);
        self.new_members.clear();
        self.kinds.clear();
        self.listed_new.clear();
        self.moved.clear();
        self.keeps_unlisted = false;
        self.churn = Churn::default();
    }

    pub(crate) fn ensure_iota(&mut self, n: usize) {
        while self.iota.len() < n {
            self.iota.push(self.iota.len() as u32);
        }
    }

    /// Append a listed group (members ascending).
    pub(crate) fn push_group(&mut self, old: &[u32], new: &[u32], kind: GroupKind) {
        let g = self.kinds.len() as u32;
        self.old_members.extend_from_slice(old);
        self.new_members.extend_from_slice(new);
        self.old_start.push(self.old_members.len() as u32);
        self.new_start.push(self.new_members.len() as u32);
        self.kinds.push(kind);
        self.listed_new.extend(new.iter().map(|&j| (j, g)));
    }

    /// Sort the lookup tables after the last `push_group`.
    pub(crate) fn seal(&mut self) {
        self.listed_new.sort_unstable();
        self.moved.sort_unstable();
        self.ensure_iota(self.n_old.max(self.n_new));
    }

    /// `true` when every pore is kept with the same index.
    pub fn is_identity(&self) -> bool {
        self.keeps_unlisted
            && self.kinds.is_empty()
            && self.moved.is_empty()
            && self.n_old == self.n_new
    }

    /// Number of pores in the previous step.
    pub fn n_old_pores(&self) -> usize {
        self.n_old
    }

    /// Number of pores in this step.
    pub fn n_new_pores(&self) -> usize {
        self.n_new
    }

    /// Number of listed groups: those the step touched (an update), or all of them
    /// ([`crate::track_groups`]).
    pub fn n_listed_groups(&self) -> usize {
        self.kinds.len()
    }

    /// Listed group `g` (`g < n_listed_groups()`).
    pub fn listed_group(&self, g: usize) -> Group<'_> {
        Group {
            old: &self.old_members[self.old_start[g] as usize..self.old_start[g + 1] as usize],
            new: &self.new_members[self.new_start[g] as usize..self.new_start[g + 1] as usize],
            kind: self.kinds[g],
        }
    }

    /// The listed groups.
    pub fn listed_groups(&self) -> impl Iterator<Item = Group<'_>> + '_ {
        (0..self.n_listed_groups()).map(|g| self.listed_group(g))
    }

    /// Where new pore `j`'s fluid comes from.
    pub fn source_of(&self, j: usize) -> PoreSource {
        let j = j as u32;
        if let Ok(k) = self.listed_new.binary_search_by_key(&j, |e| e.0) {
            return PoreSource::Group(self.listed_new[k].1);
        }
        debug_assert!(self.keeps_unlisted, "new pore {j} is in no group");
        match self.moved.binary_search_by_key(&j, |e| e.0) {
            Ok(k) => PoreSource::Kept(self.moved[k].1),
            Err(_) => PoreSource::Kept(j),
        }
    }

    /// Every group: the listed ones, then each kept pore as a one-to-one
    /// [`GroupKind::Unchanged`] group.
    pub fn groups(&self) -> impl Iterator<Item = Group<'_>> + '_ {
        let kept = (0..self.n_new as u32).filter_map(move |j| {
            if !self.keeps_unlisted {
                return None;
            }
            match self.source_of(j as usize) {
                PoreSource::Kept(i) => Some(Group {
                    old: &self.iota[i as usize..i as usize + 1],
                    new: &self.iota[j as usize..j as usize + 1],
                    kind: GroupKind::Unchanged,
                }),
                PoreSource::Group(_) => None,
            }
        });
        self.listed_groups().chain(kept)
    }

    /// For every new pore, one old pore it descends from: its own old pore if kept, the
    /// first (lowest-numbered) old pore of its group otherwise, `u32::MAX` if the group has
    /// none. O(pores), unlike [`Transition::source_of`] per pore; `out` is resized to the
    /// new pore count.
    pub fn predecessors_into(&self, out: &mut Vec<u32>) {
        out.clear();
        out.resize(self.n_new, u32::MAX);
        if self.keeps_unlisted {
            for (j, p) in out.iter_mut().enumerate() {
                *p = j as u32;
            }
            for &(j, i) in &self.moved {
                out[j as usize] = i;
            }
        }
        for g in self.listed_groups() {
            let first = g.old.first().copied().unwrap_or(u32::MAX);
            for &j in g.new {
                out[j as usize] = first;
            }
        }
    }

    /// Churn counts of this step.
    pub fn churn(&self) -> &Churn {
        &self.churn
    }

    /// New fluid contents from old ones: kept pores keep their `w`; the new pores of a
    /// listed group share its `W = Σ_O w` in proportion to `new_sizes` (areas or volumes;
    /// only ratios within a group matter), `w_j = V_j·W/V_P`. `Σ new_w = Σ old_w` to
    /// rounding. `new_w` is resized to the new pore count; it must not alias `old_w`.
    ///
    /// # Errors
    /// [`PoreError::LengthMismatch`] when `old_w` does not have one value per old pore or
    /// `new_sizes` one per new pore; [`PoreError::InvalidValue`] for NaN, infinite or
    /// negative values.
    pub fn transfer(
        &self,
        old_w: &[f64],
        new_sizes: &[f64],
        new_w: &mut Vec<f64>,
    ) -> Result<(), PoreError> {
        check_values("old fluid contents", old_w, self.n_old)?;
        check_values("new pore sizes", new_sizes, self.n_new)?;
        new_w.clear();
        new_w.resize(self.n_new, 0.0);
        if self.keeps_unlisted {
            let common = self.n_old.min(self.n_new);
            new_w[..common].copy_from_slice(&old_w[..common]);
            for &(new, old) in &self.moved {
                new_w[new as usize] = old_w[old as usize];
            }
        }
        for g in 0..self.n_listed_groups() {
            let group = self.listed_group(g);
            let mut total = CompensatedSum::default();
            for &i in group.old {
                total.add(old_w[i as usize]);
            }
            let w_group = total.value();
            match group.new {
                [] => {}
                [j] => new_w[*j as usize] = w_group,
                members => {
                    let mut size = CompensatedSum::default();
                    let mut largest = members[0];
                    for &j in members {
                        size.add(new_sizes[j as usize]);
                        if new_sizes[j as usize] > new_sizes[largest as usize] {
                            largest = j;
                        }
                    }
                    let size = size.value();
                    let mut given = CompensatedSum::default();
                    for &j in members {
                        let w = if size > 0.0 {
                            new_sizes[j as usize] * (w_group / size)
                        } else {
                            w_group / members.len() as f64
                        };
                        new_w[j as usize] = w;
                        given.add(w);
                    }
                    let mut residual = CompensatedSum::default();
                    residual.add(w_group);
                    residual.add(-given.value());
                    new_w[largest as usize] += residual.value();
                }
            }
        }
        Ok(())
    }
}

fn check_values(what: &'static str, values: &[f64], expected: usize) -> Result<(), PoreError> {
    if values.len() != expected {
        return Err(PoreError::LengthMismatch {
            what,
            expected,
            found: values.len(),
        });
    }
    for (index, &value) in values.iter().enumerate() {
        if !(value.is_finite() && value >= 0.0) {
            return Err(PoreError::InvalidValue { what, index, value });
        }
    }
    Ok(())
}
