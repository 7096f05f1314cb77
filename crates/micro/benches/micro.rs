//! Benchmark of `poredem-micro`: every descriptor of 20,000 contacts, against the raw cost of
//! one pass over the same contacts that only sums the stress products Σ f_i d_j.
//!
//! Target (issue 6): all descriptors in ≤ 1 ms on one core. Run with `cargo xtask bench micro`
//! (or `cargo bench -p poredem-micro --bench micro`). After criterion's own report, the
//! binary prints the two medians, their ratio and the verdict against the target, all measured
//! in the same run.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::{Draw, Truth, synthetic_contacts};
use criterion::Criterion;
use poredem_micro::{AnalysisConfig, Analyzer, ContactRecord};

const CONTACTS: usize = 20_000;
const TARGET: Duration = Duration::from_millis(1);

/// One pass summing the contact stress products, without validation or anything else: the
/// floor any contact-based descriptor pays to read its input.
fn baseline_one_pass(contacts: &[ContactRecord]) -> [f64; 4] {
    let mut s = [0.0; 4];
    for c in contacts {
        let f = c.force();
        s[0] += f.x * c.branch.x;
        s[1] += f.x * c.branch.y;
        s[2] += f.y * c.branch.x;
        s[3] += f.y * c.branch.y;
    }
    s
}

/// Median over `samples` timings, each the mean of `batch` calls.
fn median_time(samples: usize, batch: u32, mut f: impl FnMut()) -> Duration {
    let mut times: Vec<Duration> = (0..samples)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..batch {
                f();
            }
            start.elapsed() / batch
        })
        .collect();
    times.sort();
    times[samples / 2]
}

fn main() {
    let truth = Truth::coaxial(0.3, 0.4, 0.1, 1.4);
    let (contacts, assembly) = synthetic_contacts(
        &truth,
        &Draw {
            contacts: CONTACTS,
            seed: 42,
            branch_length: None,
            ..Draw::default()
        },
    );
    let mut analyzer = Analyzer::new(AnalysisConfig::default()).expect("default config is valid");

    let mut criterion = Criterion::default().configure_from_args();
    let mut group = criterion.benchmark_group("micro_20000_contacts");
    group.bench_function("baseline_one_pass_sum", |b| {
        b.iter(|| baseline_one_pass(black_box(&contacts)))
    });
    group.bench_function("all_descriptors", |b| {
        b.iter(|| {
            analyzer
                .analyze(black_box(&contacts), black_box(&assembly))
                .expect("valid input")
        })
    });
    group.finish();
    criterion.final_summary();

    // Same-run medians for the ratio and the verdict.
    let baseline = median_time(201, 20, || {
        black_box(baseline_one_pass(black_box(&contacts)));
    });
    let all = median_time(201, 5, || {
        black_box(
            analyzer
                .analyze(black_box(&contacts), &assembly)
                .expect("valid input"),
        );
    });
    let ratio = all.as_secs_f64() / baseline.as_secs_f64();
    println!("micro summary ({CONTACTS} contacts, one core):");
    println!(
        "  baseline one pass summing Σ f_i d_j : median {:>8.1} µs",
        baseline.as_secs_f64() * 1e6
    );
    println!(
        "  all descriptors                    : median {:>8.1} µs",
        all.as_secs_f64() * 1e6
    );
    println!("  ratio all/baseline                 : {ratio:.1}");
    println!(
        "  target ≤ {} µs                     : {}",
        TARGET.as_micros(),
        if all <= TARGET { "met" } else { "NOT met" }
    );
}
