//! The capacity policy of the buffers that follow an assembly's size (contact slots, pore
//! walks, factor arrays, candidate lists): grow to the needed length and an eighth more,
//! exactly, instead of `Vec`'s doubling, and give back what lies more than a quarter over
//! it. Those sizes move by a few entries at a time once a run is under way, so doubling
//! would leave up to half of each buffer unused for the whole run. One policy for every
//! crate of the workspace, so that their buffers behave alike.

/// Room for `n` entries in `v`: when its capacity is short, it becomes `n` and an eighth
/// more. The length is unchanged.
#[inline]
pub fn grow_capacity_to<T>(v: &mut Vec<T>, n: usize) {
    if n > v.capacity() {
        v.reserve_exact(n + n / 8 - v.len());
    }
}

/// Give back capacity beyond a quarter over `n` entries, keeping an eighth of headroom.
#[inline]
pub fn fit_capacity_to<T>(v: &mut Vec<T>, n: usize) {
    if v.capacity() > n + n / 4 {
        v.shrink_to(n + n / 8);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capacity_grows_to_an_eighth_over_what_is_needed_and_shrinks_past_a_quarter() {
        let mut v: Vec<u32> = Vec::new();
        grow_capacity_to(&mut v, 800);
        assert_eq!(v.capacity(), 900);
        v.extend(0..850);
        grow_capacity_to(&mut v, 880);
        assert_eq!(v.capacity(), 900, "enough room: unchanged");
        fit_capacity_to(&mut v, 720);
        assert_eq!(v.capacity(), 900, "within a quarter: kept");
        v.truncate(100);
        fit_capacity_to(&mut v, 100);
        assert!(
            v.capacity() >= 100 && v.capacity() <= 125,
            "{}",
            v.capacity()
        );
        assert_eq!(v.len(), 100);
    }
}
