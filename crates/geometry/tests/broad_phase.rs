//! The broad phase finds exactly the pairs an O(N²) search finds, and keeps every
//! overlapping pair between rebuilds.

use glam::DVec2;
use poredem_geometry::{BroadPhase, brute_force_pairs};
use proptest::prelude::*;

fn bodies() -> impl Strategy<Value = Vec<(f64, f64, f64)>> {
    prop::collection::vec((0.0..20.0f64, 0.0..12.0f64, 0.2..0.6f64), 0..300)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn grid_pairs_equal_brute_force_pairs(list in bodies(), skin in 0.01..0.5f64) {
        let centres: Vec<DVec2> = list.iter().map(|b| DVec2::new(b.0, b.1)).collect();
        let radii: Vec<f64> = list.iter().map(|b| b.2).collect();
        let mut grid = BroadPhase::new(skin).unwrap();
        grid.rebuild(&centres, &radii);
        prop_assert_eq!(grid.candidate_pairs(), &brute_force_pairs(&centres, &radii, skin)[..]);
    }

    #[test]
    fn the_search_into_a_callers_list_gives_the_same_pairs_and_keeps_no_copy(
        list in bodies(),
        skin in 0.01..0.5f64,
        stale in prop::collection::vec((0u32..50, 50u32..100), 0..2000),
    ) {
        let centres: Vec<DVec2> = list.iter().map(|b| DVec2::new(b.0, b.1)).collect();
        let radii: Vec<f64> = list.iter().map(|b| b.2).collect();
        let mut grid = BroadPhase::new(skin).unwrap();
        grid.rebuild(&centres, &radii);
        let expected = grid.candidate_pairs().to_vec();
        // A caller's buffer that held an older, possibly much longer, list.
        let mut pairs: Vec<[u32; 2]> = stale.iter().map(|&(i, j)| [i, j]).collect();
        grid.rebuild_into(&centres, &radii, &mut pairs);
        prop_assert_eq!(&pairs, &expected);
        prop_assert!(pairs.capacity() <= pairs.len() + pairs.len() / 4);
        prop_assert!(grid.candidate_pairs().is_empty());
        prop_assert_eq!(grid.rebuilds(), 2);
        // No references kept: the broad phase's own check asks for a rebuild.
        if !centres.is_empty() {
            prop_assert!(grid.needs_rebuild(&centres, &radii));
        }
    }

    #[test]
    fn overlapping_pairs_stay_listed_until_a_rebuild_is_due(
        list in bodies(),
        moves in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 300),
        skin in 0.05..0.4f64,
    ) {
        let mut centres: Vec<DVec2> = list.iter().map(|b| DVec2::new(b.0, b.1)).collect();
        let radii: Vec<f64> = list.iter().map(|b| b.2).collect();
        let mut grid = BroadPhase::new(skin).unwrap();
        grid.rebuild(&centres, &radii);
        // Random small moves, several "steps"; whenever no rebuild is due, every pair that
        // now overlaps must be a candidate.
        for step in 0..10 {
            for (k, c) in centres.iter_mut().enumerate() {
                let m = moves[(k + step) % moves.len()];
                *c += 0.03 * skin * DVec2::new(m.0, m.1);
            }
            if grid.update(&centres, &radii) {
                continue;
            }
            let overlapping = brute_force_pairs(&centres, &radii, 0.0);
            for pair in overlapping {
                prop_assert!(grid.candidate_pairs().binary_search(&pair).is_ok());
            }
        }
    }
}

#[test]
fn invalid_skin_is_rejected() {
    assert!(BroadPhase::new(0.0).is_err());
    assert!(BroadPhase::new(f64::NAN).is_err());
    let message = BroadPhase::new(-1.0).unwrap_err().to_string();
    assert!(message.contains("skin") && message.contains("-1"));
}

#[test]
fn bad_broad_phase_input_is_a_typed_error_and_non_finite_bodies_get_no_pairs() {
    let mut grid = BroadPhase::new(0.1).unwrap();
    let centres = [DVec2::ZERO, DVec2::new(0.5, 0.0), DVec2::new(f64::NAN, 0.0)];
    let err = grid.try_rebuild(&centres, &[0.3, 0.3]).unwrap_err();
    assert!(
        err.to_string().contains("number of bounding radii"),
        "{err}"
    );
    let err = grid.try_rebuild(&centres, &[0.3, 0.3, 0.3]).unwrap_err();
    assert!(err.to_string().contains("centre"), "{err}");
    let err = grid.try_rebuild(&centres[..2], &[0.3, -1.0]).unwrap_err();
    assert!(err.to_string().contains("bounding radius") && err.to_string().contains("-1"));
    // The unchecked rebuild stays finite and pairs only the two good bodies, also with an
    // infinite body that would otherwise stretch the grid without bound.
    grid.rebuild(&centres, &[0.3, 0.3, 0.3]);
    assert_eq!(grid.candidate_pairs(), &[[0, 1]]);
    let far = [
        DVec2::ZERO,
        DVec2::new(0.5, 0.0),
        DVec2::new(f64::INFINITY, 1.0),
    ];
    grid.rebuild(&far, &[0.3, 0.3, 0.3]);
    assert_eq!(grid.candidate_pairs(), &[[0, 1]]);
}
