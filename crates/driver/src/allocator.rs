//! The process's allocator setting: glibc's mmap threshold, fixed once at start by the
//! program and the benchmark (never by the library on its own: it runs inside other
//! people's processes too).
//!
//! Why. glibc serves an allocation of at least its *mmap threshold* with a mapping of its
//! own, which `free` returns to the system. The threshold starts at 128 KiB but is dynamic:
//! each freed mapping larger than it raises it to that size (up to 32 MiB). A run frees a
//! large buffer early (reading a checkpoint or a prepared sample, the first full pore
//! trace), and from then on every array of a few MB lives in a heap arena, where the arrays
//! that grow over a run (contact slots, pore walks, the Cholesky factor) and the per-step
//! temporaries (a rebuilt sparsity pattern) fragment it. The resident set then follows the
//! arena's high-water mark, which depends on the order of allocations: on the benchmark's
//! 9,353-disc coupled run over 2,000 steps, two builds whose heaps peaked 0.15 MB apart
//! (heaptrack) peaked 0.5–1.1 MB apart in resident memory, the smaller heap higher.
//! Fixing the threshold at its initial 128 KiB turns the dynamic rule off: every array
//! above it is a mapping, grown in place by `mremap` and returned when freed, so the
//! resident set follows the live heap (docs/performance.md, "Memory held between steps").
//! Setting the threshold also stops glibc's dynamic rule for the *trim threshold* (the
//! free space at the top of an arena kept rather than returned), which stays at its
//! default 128 KiB. With the threshold fixed, a temporary above 128 KiB is mapped afresh
//! each time: the pressure loads that every step built (228 KB) cost 68,200 page faults in
//! 1,000 coupled steps (4,800 with glibc's defaults) and made the step 11–17 % slower, so
//! they now go into a kept buffer (11,000 faults, 0.07 s of system time). Raising the trim
//! threshold to 32 MiB as well (`GLIBC_TUNABLES`) halved the faults over 2,000 steps
//! (22,000 → 10,400, 0.10 → 0.04 s of system time) but raised the peak by about 0.3 MB,
//! so it is left at the default.
//!
//! Invariant: called once, at the start of `main`, before the work starts. On other
//! platforms (or C libraries) nothing is done.

/// The mmap threshold this module sets: glibc's own initial value, made fixed.
pub const MMAP_THRESHOLD_BYTES: usize = 128 * 1024;

/// Fix glibc's mmap threshold at [`MMAP_THRESHOLD_BYTES`] (see the module docs). Returns
/// whether the C library took the setting (`false` on platforms without glibc). Results
/// do not depend on it: only where the allocator places memory.
pub fn map_large_allocations() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // The workspace's one `unsafe` block. SAFETY: `mallopt` only changes a parameter
        // of glibc's allocator, takes plain integers and is safe to call at any time from
        // any thread (glibc serialises it with the arena locks); it has no memory-safety
        // precondition. 128 KiB fits in a C `int`.
        #[allow(unsafe_code)]
        let accepted =
            unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES as libc::c_int) };
        accepted == 1
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The call is accepted where glibc is, and a mapping-sized allocation still works.
    #[test]
    fn the_threshold_is_accepted_on_glibc() {
        let accepted = map_large_allocations();
        assert_eq!(accepted, cfg!(all(target_os = "linux", target_env = "gnu")));
        let big = vec![1u8; 4 * MMAP_THRESHOLD_BYTES];
        assert_eq!(
            big.iter().map(|&b| usize::from(b)).sum::<usize>(),
            big.len()
        );
    }
}
