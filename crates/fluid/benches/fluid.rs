//! Benchmarks of poredem-fluid on the OpenPNM baseline network (5,002 pores, 7,501
//! conduits; `tests/data/openpnm`, exported by `bench/openpnm`):
//!
//! - the steady Darcy solve, end to end (validation, cluster check, pattern, AMD ordering,
//!   symbolic and numeric Cholesky, solve, conduit flows, Q and K), which is what
//!   OpenPNM's `StokesFlow.run()` does (assembly + BCs + solve), and the same solve with
//!   the symbolic factorisation reused;
//! - one implicit step with the sparsity pattern unchanged (the per-step path of a coupled
//!   run), after a topology change that keeps the pattern, and after one that changes it
//!   (a new symbolic factorisation);
//! - 20 steps of a consolidation run (uniform 50 kPa, drained top and bottom) by Cholesky
//!   and by warm-started Jacobi-preconditioned CG, at a DEM-like and a time-scaled Δt;
//! - one explicit sub-step;
//! - faer's simplicial against supernodal numeric factorisation and solve on the step
//!   matrices of both networks;
//! - on the 10,000-disc assembly of the examples (`examples/common`, prepared in the
//!   benchmark; `POREDEM_BENCH_PARTICLES` to change), one implicit step with the pattern
//!   unchanged (new pore volumes, same conduits) by the default stale-factor PCG and by a
//!   fresh factorisation, against one dry DEM step of the same assembly (target: ≤ 30 %).
//!   `POREDEM_BENCH_ASSEMBLY_ONLY=1` runs this part alone.
//!
//! - `FLUID_LOADS_THREAD_SCAN=1`: only [`poredem_fluid::pressure_loads_closed`] on synthetic
//!   arcs of 250 to 10,000 discs, on one and two threads (the parallel threshold).
//!
//! After the criterion groups a summary prints medians of repeated timings in this run and
//! ratios: Cholesky vs CG, and the steady solve vs OpenPNM's figures — from a same-run
//! `bench/openpnm/run.sh` if its summary.json is found (`$OPENPNM_SUMMARY`, default
//! /tmp/poredem-bench/openpnm/out/summary.json), else the recorded one.

#[allow(dead_code)] // the examples' command line, charts and experiments are not used here
#[path = "../examples/common/mod.rs"]
mod examples_common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BatchSize, Criterion};
use poredem_fluid::io::{NetworkFile, read_network_csv};
use poredem_fluid::{
    ConduitLaw, DarcyTest, Fluid, FluidParams, LinearSolver, Network, SolverOptions, TimeScheme,
};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/openpnm");
/// Pore area given to the (area-less) OpenPNM pores for transient runs, m²: about the
/// mean void area per pore of a 0.44 mm disc packing.
const PORE_AREA: f64 = 2e-8;
/// A DEM-like step, s (Δt/τ_pore ≈ 10² for these pores), and a 100× larger one (the
/// time-scaled runs of SPEC §9).
const DT_DEM: f64 = 1e-7;
const DT_SCALED: f64 = 1e-5;

struct Setup {
    file: NetworkFile,
    conductances: Vec<f64>,
    test: DarcyTest,
    network: Network,
    params: FluidParams,
}

fn setup() -> Setup {
    let file = read_network_csv(format!("{DATA}/pores.csv"), format!("{DATA}/throats.csv"))
        .expect("OpenPNM network CSVs");
    let law = ConduitLaw::pipe(80e-6);
    let conductances = law
        .conductances(file.conduits.iter().map(|c| c.length), 1e-3)
        .unwrap();
    let test = DarcyTest::new(
        file.top_pores(),
        file.bottom_pores(),
        1000.0,
        0.044,
        0.044,
        0.45e-3,
        1e-3,
    );
    let mut drained = file.top_pores();
    drained.extend(file.bottom_pores());
    let network = Network::new(
        vec![PORE_AREA; file.n_pores()],
        file.centroids.clone(),
        file.conduits.clone(),
    )
    .unwrap()
    .with_drained(&drained)
    .unwrap();
    let params = FluidParams {
        thickness: 0.45e-3,
        conduit_law: law,
        ..FluidParams::default()
    };
    Setup {
        file,
        conductances,
        test,
        network,
        params,
    }
}

fn fluid(s: &Setup, solver: LinearSolver) -> Fluid {
    let options = SolverOptions {
        scheme: TimeScheme::Implicit(solver),
        ..SolverOptions::default()
    };
    let mut f = Fluid::new(s.network.clone(), s.params.clone(), options).unwrap();
    f.set_uniform_pressure(5e4).unwrap();
    f.step(DT_DEM).unwrap();
    f
}

const CG: LinearSolver = LinearSolver::ConjugateGradient {
    tolerance: 1e-10,
    max_iterations: 100_000,
};

/// Steps of a consolidation run: from a uniform 50 kPa, drained top and bottom, each
/// implicit step warm-started (for CG) from the previous one. Returns the total CG
/// iterations.
const CONSOLIDATION_STEPS: usize = 20;
fn consolidation(f: &mut Fluid, dt: f64) -> usize {
    f.set_uniform_pressure(5e4).unwrap();
    (0..CONSOLIDATION_STEPS)
        .map(|_| f.step(dt).unwrap().cg_iterations)
        .sum()
}

/// The same network with one interior conduit removed: a different sparsity pattern.
fn with_one_conduit_removed(s: &Setup) -> Network {
    let drained = s.network.drained();
    let victim = s
        .network
        .conduits()
        .iter()
        .position(|c| !drained[c.pores[0]] && !drained[c.pores[1]])
        .unwrap();
    let mut conduits = s.network.conduits().to_vec();
    conduits.remove(victim);
    let drained: Vec<usize> = (0..s.network.n_pores()).filter(|&i| drained[i]).collect();
    Network::new(
        s.network.areas().to_vec(),
        s.network.centroids().to_vec(),
        conduits,
    )
    .unwrap()
    .with_drained(&drained)
    .unwrap()
}

fn bench_steady(c: &mut Criterion, s: &Setup) {
    let mut g = c.benchmark_group("steady_openpnm_5002");
    g.bench_function("darcy_end_to_end", |b| {
        b.iter(|| {
            let r = s
                .test
                .run(s.file.n_pores(), &s.file.conduits, &s.conductances)
                .unwrap();
            black_box(r.hydraulic_conductivity)
        })
    });
    let mut solver = s
        .test
        .solver(s.file.n_pores(), s.file.conduits.clone())
        .unwrap();
    g.bench_function("darcy_symbolic_reused", |b| {
        b.iter(|| {
            let r = s.test.run_with(&mut solver, &s.conductances).unwrap();
            black_box(r.hydraulic_conductivity)
        })
    });
    g.finish();
}

fn bench_implicit(c: &mut Criterion, s: &Setup) {
    let mut g = c.benchmark_group("implicit_step_openpnm_5002");
    let mut f = fluid(s, LinearSolver::Cholesky);
    let areas: Vec<f64> = s.network.areas().iter().map(|a| a * 0.999).collect();
    g.bench_function("cholesky_same_pattern", |b| {
        b.iter(|| {
            f.update_geometry(&areas, None).unwrap();
            black_box(f.step(DT_DEM).unwrap())
        })
    });
    let w = f.fluid_content().to_vec();
    g.bench_function("cholesky_remap_same_pattern", |b| {
        b.iter_batched(
            || (s.network.clone(), w.clone()),
            |(network, w)| {
                f.replace_network(network, w, None).unwrap();
                black_box(f.step(DT_DEM).unwrap())
            },
            BatchSize::SmallInput,
        )
    });
    let other = with_one_conduit_removed(s);
    let mut flip = false;
    g.bench_function("cholesky_remap_new_pattern", |b| {
        b.iter_batched(
            || {
                flip = !flip;
                (
                    if flip {
                        other.clone()
                    } else {
                        s.network.clone()
                    },
                    w.clone(),
                )
            },
            |(network, w)| {
                f.replace_network(network, w, None).unwrap();
                black_box(f.step(DT_DEM).unwrap())
            },
            BatchSize::SmallInput,
        )
    });
    for (name, solver) in [
        ("consolidation_20_steps_cholesky", LinearSolver::Cholesky),
        ("consolidation_20_steps_cg", CG),
    ] {
        for (label, dt) in [("dt_dem", DT_DEM), ("dt_scaled", DT_SCALED)] {
            let mut f = fluid(s, solver);
            g.bench_function(format!("{name}_{label}"), |b| {
                b.iter(|| black_box(consolidation(&mut f, dt)))
            });
        }
    }
    let mut f = Fluid::new(
        s.network.clone(),
        s.params.clone(),
        SolverOptions {
            scheme: TimeScheme::Explicit { safety: 1.0 },
            ..SolverOptions::default()
        },
    )
    .unwrap();
    f.set_uniform_pressure(5e4).unwrap();
    let h = f.explicit_step_limit();
    g.bench_function("explicit_one_substep", |b| {
        b.iter(|| black_box(f.step(h).unwrap()))
    });
    g.finish();
}

/// Median and minimum wall time of `reps` calls of `f`. On a loaded machine the minimum
/// is the better estimate of the CPU cost (a call longer than a scheduler slice is often
/// preempted), so both are printed.
fn timing(reps: usize, mut f: impl FnMut()) -> (Duration, Duration) {
    f(); // warm-up
    let mut times: Vec<Duration> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect();
    times.sort();
    (times[reps / 2], times[0])
}

fn median(reps: usize, f: impl FnMut()) -> Duration {
    timing(reps, f).0
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// OpenPNM's StokesFlow.run (pardiso, median of warm calls) and raw SuperLU solve, s, and
/// where they come from.
fn openpnm_figures() -> (f64, f64, String) {
    let same_run = std::env::var("OPENPNM_SUMMARY")
        .unwrap_or_else(|_| "/tmp/poredem-bench/openpnm/out/summary.json".into());
    let (path, origin) = if std::path::Path::new(&same_run).exists() {
        (
            same_run.clone(),
            format!("bench/openpnm/run.sh output {same_run}"),
        )
    } else {
        (
            format!("{DATA}/summary.json"),
            "recorded summary.json (run bench/openpnm/run.sh for a same-session figure)".into(),
        )
    };
    let text = std::fs::read_to_string(&path).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    (
        v["solve_s"]["pardiso"]["median_warm"].as_f64().unwrap(),
        v["raw_linear_solve_s"]["scipy.spsolve(SuperLU)"]["median"]
            .as_f64()
            .unwrap(),
        origin,
    )
}

fn summary(s: &Setup) {
    let reps = 101;
    let (end_to_end, end_to_end_min) = timing(reps, || {
        black_box(
            s.test
                .run(s.file.n_pores(), &s.file.conduits, &s.conductances)
                .unwrap(),
        );
    });
    let mut solver = s
        .test
        .solver(s.file.n_pores(), s.file.conduits.clone())
        .unwrap();
    let (reused, reused_min) = timing(reps, || {
        black_box(s.test.run_with(&mut solver, &s.conductances).unwrap());
    });
    let mut chol = fluid(s, LinearSolver::Cholesky);
    let (step_chol, step_chol_min) = timing(reps, || {
        black_box(chol.step(DT_DEM).unwrap());
    });
    let mut stale = fluid(s, LinearSolver::STALE_CHOLESKY_PCG);
    let areas: Vec<f64> = s.network.areas().to_vec();
    let squeezed: Vec<f64> = areas.iter().map(|a| a * 0.999).collect();
    let mut flip_areas = false;
    let (step_pcg, step_pcg_min) = timing(reps, || {
        flip_areas = !flip_areas;
        stale
            .update_geometry(if flip_areas { &squeezed } else { &areas }, None)
            .unwrap();
        black_box(stale.step(DT_DEM).unwrap());
    });
    let other = with_one_conduit_removed(s);
    let mut flip = false;
    let (step_new_pattern, step_new_pattern_min) = timing(reps, || {
        flip = !flip;
        let network = if flip {
            other.clone()
        } else {
            s.network.clone()
        };
        let w = chol.fluid_content().to_vec();
        chol.replace_network(network, w, None).unwrap();
        black_box(chol.step(DT_DEM).unwrap());
    });
    let mut consolidation_rows = Vec::new();
    for dt in [DT_DEM, DT_SCALED] {
        let mut direct = fluid(s, LinearSolver::Cholesky);
        let t_direct = median(21, || {
            black_box(consolidation(&mut direct, dt));
        });
        let mut cg = fluid(s, CG);
        let iterations = consolidation(&mut cg, dt);
        let t_cg = median(21, || {
            black_box(consolidation(&mut cg, dt));
        });
        consolidation_rows.push((dt, t_direct, t_cg, iterations));
    }
    let explicit_limit = {
        let f = Fluid::new(
            s.network.clone(),
            s.params.clone(),
            SolverOptions {
                scheme: TimeScheme::Explicit { safety: 1.0 },
                ..SolverOptions::default()
            },
        )
        .unwrap();
        f.explicit_step_limit()
    };
    let permeability = s
        .test
        .run(s.file.n_pores(), &s.file.conduits, &s.conductances)
        .unwrap();
    let (openpnm_run, superlu, origin) = openpnm_figures();

    println!("\n== poredem-fluid summary (medians of {reps} calls, this run) ==");
    println!(
        "network: {} pores, {} conduits; K = {:.6e} m/s, kappa = {:.6e} m^2",
        s.file.n_pores(),
        s.file.conduits.len(),
        permeability.hydraulic_conductivity,
        permeability.intrinsic_permeability
    );
    println!(
        "steady Darcy solve, end to end ........ {:8.3} ms  (min {:.3} ms)",
        ms(end_to_end),
        ms(end_to_end_min)
    );
    println!(
        "steady Darcy solve, symbolic reused ... {:8.3} ms  (min {:.3} ms)",
        ms(reused),
        ms(reused_min)
    );
    println!(
        "OpenPNM StokesFlow.run (pardiso) ...... {:8.3} ms  -> ours end to end {:.1}x faster, symbolic reused {:.1}x",
        openpnm_run * 1e3,
        openpnm_run / end_to_end.as_secs_f64(),
        openpnm_run / reused.as_secs_f64()
    );
    println!(
        "OpenPNM raw SuperLU solve ............. {:8.3} ms  -> ours end to end {:.1}x faster, symbolic reused {:.1}x",
        superlu * 1e3,
        superlu / end_to_end.as_secs_f64(),
        superlu / reused.as_secs_f64()
    );
    println!("  (ratios of medians)");
    println!("  (OpenPNM figures: {origin})");
    println!(
        "implicit step, Cholesky, same pattern . {:8.3} ms  (min {:.3} ms)",
        ms(step_chol),
        ms(step_chol_min)
    );
    println!(
        "implicit step, stale-factor PCG, same pattern, areas alternating by 0.1 % . {:8.3} ms  (min {:.3} ms; {} factorisations, {:.2} iterations/step)",
        ms(step_pcg),
        ms(step_pcg_min),
        stale.numeric_factorisations(),
        stale.pcg_iterations() as f64 / (reps + 1) as f64
    );
    println!(
        "implicit step, Cholesky, new pattern .. {:8.3} ms  (min {:.3} ms; {:.2}x the same-pattern step)",
        ms(step_new_pattern),
        ms(step_new_pattern_min),
        step_new_pattern.as_secs_f64() / step_chol.as_secs_f64()
    );
    for (dt, t_direct, t_cg, iterations) in consolidation_rows {
        let per_step = |t: Duration| ms(t) / CONSOLIDATION_STEPS as f64;
        println!(
            "consolidation step, dt = {dt:.0e} s: Cholesky {:7.3} ms, warm CG {:7.3} ms ({:.0} iterations/step) -> Cholesky {:.1}x faster",
            per_step(t_direct),
            per_step(t_cg),
            iterations as f64 / CONSOLIDATION_STEPS as f64,
            t_cg.as_secs_f64() / t_direct.as_secs_f64()
        );
    }
    println!(
        "explicit sub-step limit ............... {explicit_limit:.3e} s  ({:.0} sub-steps per dt = {DT_DEM:.0e} s)",
        (DT_DEM / explicit_limit).ceil()
    );
}

/// faer's simplicial against its supernodal numeric Cholesky (and what `AUTO` picks) on the
/// implicit-step matrix A = diag(V/B_f) + Δt·L of `fluid`'s undrained pores, AMD-ordered:
/// medians (minima) of `reps` numeric factorisations and of `reps` solves, the two kinds
/// interleaved call by call.
fn factorisation_kinds(label: &str, fluid: &Fluid, dt: f64, reps: usize) {
    use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
    use faer::sparse::linalg::SupernodalThreshold;
    use faer::sparse::linalg::cholesky::{
        CholeskySymbolicParams, LltRef, SymbolicCholeskyRaw, SymmetricOrdering,
        factorize_symbolic_cholesky,
    };
    use faer::sparse::{SparseColMat, Triplet};
    use faer::{Conj, MatMut, Par, Side};
    use std::collections::BTreeMap;

    let network = fluid.network();
    let drained = network.drained();
    let mut row = vec![usize::MAX; network.n_pores()];
    let mut n = 0;
    for p in 0..network.n_pores() {
        if !drained[p] {
            row[p] = n;
            n += 1;
        }
    }
    let bf = fluid.params().bulk_modulus;
    let mut entries: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for (&r, &v) in row.iter().zip(fluid.volumes()) {
        if r != usize::MAX {
            *entries.entry((r, r)).or_default() += v / bf;
        }
    }
    for (c, &k) in network.conduits().iter().zip(fluid.conductances()) {
        let (a, b) = (row[c.pores[0]], row[c.pores[1]]);
        for r in [a, b] {
            if r != usize::MAX {
                *entries.entry((r, r)).or_default() += dt * k;
            }
        }
        if a != usize::MAX && b != usize::MAX {
            *entries.entry((a.min(b), a.max(b))).or_default() -= dt * k;
        }
    }
    let triplets: Vec<Triplet<usize, usize, f64>> = entries
        .iter()
        .map(|(&(r, c), &v)| Triplet::new(r, c, v))
        .collect();
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).unwrap();
    let rhs: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64).collect();
    struct Kind {
        name: &'static str,
        symbolic: faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
        l_values: Vec<f64>,
        work: MemBuffer,
        factor_times: Vec<Duration>,
        solve_times: Vec<Duration>,
    }
    let symbolic_with = |threshold| {
        factorize_symbolic_cholesky(
            a.symbolic(),
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: threshold,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let auto = match symbolic_with(SupernodalThreshold::AUTO).raw() {
        SymbolicCholeskyRaw::Simplicial(_) => "simplicial",
        SymbolicCholeskyRaw::Supernodal(_) => "supernodal",
    };
    let mut kinds: Vec<Kind> = [
        ("simplicial", SupernodalThreshold::FORCE_SIMPLICIAL),
        ("supernodal", SupernodalThreshold::FORCE_SUPERNODAL),
    ]
    .into_iter()
    .map(|(name, threshold)| {
        let symbolic = symbolic_with(threshold);
        let req = StackReq::or(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        );
        Kind {
            name,
            l_values: vec![0.0; symbolic.len_val()],
            symbolic,
            work: MemBuffer::new(req),
            factor_times: Vec::new(),
            solve_times: Vec::new(),
        }
    })
    .collect();
    let mut x = rhs.clone();
    for _ in 0..=reps {
        for k in &mut kinds {
            let t = Instant::now();
            k.symbolic
                .factorize_numeric_llt::<f64>(
                    &mut k.l_values,
                    a.as_ref(),
                    Side::Upper,
                    Default::default(),
                    Par::Seq,
                    MemStack::new(&mut k.work),
                    Default::default(),
                )
                .unwrap();
            k.factor_times.push(t.elapsed());
            x.copy_from_slice(&rhs);
            let t = Instant::now();
            LltRef::new(&k.symbolic, &k.l_values).solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut x, n, 1),
                Par::Seq,
                MemStack::new(&mut k.work),
            );
            k.solve_times.push(t.elapsed());
            black_box(&x);
        }
    }
    println!(
        "{label}: {n} free rows, {} stored entries of A; faer AUTO picks {auto}",
        a.compute_nnz()
    );
    for k in &mut kinds {
        k.factor_times.remove(0); // warm-up
        k.solve_times.remove(0);
        k.factor_times.sort();
        k.solve_times.sort();
        println!(
            "  {:<10} L {:>7} entries: numeric factorisation {:7.3} ms (min {:.3}), solve {:6.3} ms (min {:.3})",
            k.name,
            k.l_values.len(),
            ms(k.factor_times[reps / 2]),
            ms(k.factor_times[0]),
            ms(k.solve_times[reps / 2]),
            ms(k.solve_times[0])
        );
    }
}

/// One implicit step with the pattern unchanged against one dry DEM step, on the
/// examples' disc assembly: medians (and minima) of `reps` calls each, interleaved in
/// blocks so that load from other processes hits both alike.
fn assembly_step_ratio() {
    use examples_common::assembly::{AssemblySpec, build_assembly};
    let particles: usize = std::env::var("POREDEM_BENCH_PARTICLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let started = Instant::now();
    let mut assembly = build_assembly(&AssemblySpec::new(particles, 7)).unwrap();
    println!(
        "\n== {particles}-disc assembly (prepared in {:.1} s): {} pores, {} conduits ==",
        started.elapsed().as_secs_f64(),
        assembly.network.n_pores(),
        assembly.network.n_conduits()
    );
    let mut network = assembly.network.clone();
    let drained: Vec<usize> = assembly
        .bottom
        .iter()
        .chain(&assembly.top)
        .copied()
        .collect();
    network.set_drained(&drained).unwrap();
    let areas: Vec<f64> = network.areas().to_vec();
    let squeezed: Vec<f64> = areas.iter().map(|a| a * 0.999).collect();
    let with_solver = |solver: LinearSolver| {
        let options = SolverOptions {
            scheme: TimeScheme::Implicit(solver),
            ..SolverOptions::default()
        };
        let mut f = Fluid::new(network.clone(), FluidParams::default(), options).unwrap();
        f.set_uniform_pressure(5e4).unwrap();
        f
    };
    // The default solver (stale-factor PCG) and a fresh factorisation every step (the
    // solver before it), stepped alike.
    let mut pcg = with_solver(LinearSolver::STALE_CHOLESKY_PCG);
    let mut fresh = with_solver(LinearSolver::Cholesky);
    // The default solver under a steady squeeze instead (every area 2e-6 smaller each
    // step, ~4 kPa of pressure per step at fixed w): the drift of a loading test.
    let mut drifting = with_solver(LinearSolver::STALE_CHOLESKY_PCG);
    let dt = assembly.simulation.time_step();
    pcg.step(dt).unwrap();
    fresh.step(dt).unwrap();
    drifting.step(dt).unwrap();
    let drifting0 = (drifting.numeric_factorisations(), drifting.pcg_iterations());
    let mut squeeze_step = 0usize;
    let mut drift_areas = areas.clone();
    let mut drift_times = Vec::new();
    let (factorisations0, solves0, iterations0) = (
        pcg.numeric_factorisations(),
        pcg.pcg_solves(),
        pcg.pcg_iterations(),
    );
    let sim = &mut assembly.simulation;
    let (mut dem_times, mut pcg_times, mut fresh_times) = (Vec::new(), Vec::new(), Vec::new());
    let mut flip = false;
    for _ in 0..20 {
        for _ in 0..25 {
            let t = Instant::now();
            sim.step().unwrap();
            dem_times.push(t.elapsed());
        }
        for _ in 0..25 {
            squeeze_step += 1;
            let factor = 1.0 - 2e-6 * squeeze_step as f64;
            for (d, a) in drift_areas.iter_mut().zip(&areas) {
                *d = a * factor;
            }
            let t = Instant::now();
            drifting.update_geometry(&drift_areas, None).unwrap();
            black_box(drifting.step(dt).unwrap());
            drift_times.push(t.elapsed());
        }
        for (fluid, times) in [(&mut pcg, &mut pcg_times), (&mut fresh, &mut fresh_times)] {
            for _ in 0..25 {
                flip = !flip;
                let t = Instant::now();
                fluid
                    .update_geometry(if flip { &squeezed } else { &areas }, None)
                    .unwrap();
                black_box(fluid.step(dt).unwrap());
                times.push(t.elapsed());
            }
        }
    }
    let steps = pcg_times.len();
    for times in [
        &mut dem_times,
        &mut pcg_times,
        &mut fresh_times,
        &mut drift_times,
    ] {
        times.sort();
    }
    let dem = dem_times[dem_times.len() / 2];
    println!(
        "dry DEM step ........................... {:8.3} ms  (min {:.3} ms)",
        ms(dem),
        ms(dem_times[0])
    );
    for (name, times) in [
        ("stale-factor PCG (default)", &pcg_times),
        ("fresh Cholesky every step", &fresh_times),
        ("stale-factor PCG, steady squeeze", &drift_times),
    ] {
        let median = times[times.len() / 2];
        println!(
            "implicit step, pattern unchanged, {name}: {:8.3} ms  (min {:.3} ms) = {:.0} % of the dry DEM step (target <= 30 %; minima {:.0} %)",
            ms(median),
            ms(times[0]),
            100.0 * median.as_secs_f64() / dem.as_secs_f64(),
            100.0 * times[0].as_secs_f64() / dem_times[0].as_secs_f64()
        );
    }
    println!(
        "  stale-factor PCG over {steps} steps (areas alternating by 0.1 %): {} numeric factorisations, {} PCG solves, {:.2} PCG iterations per step",
        pcg.numeric_factorisations() - factorisations0,
        pcg.pcg_solves() - solves0,
        (pcg.pcg_iterations() - iterations0) as f64 / steps as f64
    );
    println!(
        "  stale-factor PCG over {steps} steps of steady squeeze: {} numeric factorisations, {:.2} PCG iterations per step",
        drifting.numeric_factorisations() - drifting0.0,
        (drifting.pcg_iterations() - drifting0.1) as f64 / steps as f64
    );
    factorisation_kinds("factorisation kinds, assembly network", &fresh, dt, 51);
}

/// Synthetic exposed arcs of `n_bodies` discs on a jittered grid: 2–7 arcs per disc with
/// gaps between them (the contact lenses), listed interleaved across bodies as a face walk
/// lists them, on 1,000 pores.
fn synthetic_arcs(n_bodies: usize) -> (Vec<poredem_fluid::ExposedArc>, Vec<glam::DVec2>) {
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let side = (n_bodies as f64).sqrt().ceil() as usize;
    let mut centres = Vec::with_capacity(n_bodies);
    let mut arcs = Vec::new();
    for body in 0..n_bodies {
        let c = glam::DVec2::new(
            (body % side) as f64 + 0.1 * uniform(),
            (body / side) as f64 + 0.1 * uniform(),
        );
        centres.push(c);
        let pieces = 2 + body % 6;
        let t0 = std::f64::consts::TAU * uniform();
        let step = std::f64::consts::TAU / pieces as f64;
        for k in 0..pieces {
            let (a, b) = (t0 + k as f64 * step, t0 + (k as f64 + 0.8) * step);
            arcs.push(poredem_fluid::ExposedArc {
                body,
                pore: (uniform() * 1_000.0) as usize,
                start: c + 0.5 * glam::DVec2::new(a.cos(), a.sin()),
                end: c + 0.5 * glam::DVec2::new(b.cos(), b.sin()),
            });
        }
    }
    // Interleave the bodies' arcs in blocks, as consecutive pore walks do.
    for chunk in arcs.chunks_mut(64) {
        chunk.reverse();
    }
    (arcs, centres)
}

/// `FLUID_LOADS_THREAD_SCAN=1`: medians of 301 `pressure_loads_closed` calls (7 blocks of
/// 43 per pool, alternating, each timed inside its pool) on pools of one and two threads,
/// at sizes from 250 to 10,000 bodies (the crossover that sets `PARALLEL_LOADS_MIN_ARCS`).
fn loads_thread_scan() {
    let pools: Vec<rayon::ThreadPool> = [1, 2]
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    println!("bodies   arcs  loads 1 thread (µs)  2 threads (µs)  2/1 speed-up");
    for n in [250, 500, 1_000, 1_500, 2_000, 3_000, 5_000, 10_000] {
        let (arcs, centres) = synthetic_arcs(n);
        let closed = vec![true; n];
        let pressures: Vec<f64> = (0..1_000).map(|p| 1e3 * (p % 17) as f64).collect();
        let mut times = [Vec::new(), Vec::new()];
        for _ in 0..7 {
            for (k, pool) in pools.iter().enumerate() {
                let times = &mut times[k];
                pool.install(|| {
                    for _ in 0..43 {
                        let t = Instant::now();
                        black_box(
                            poredem_fluid::pressure_loads_closed(
                                &arcs, &centres, &closed, &pressures, 1e-3,
                            )
                            .unwrap(),
                        );
                        times.push(t.elapsed().as_secs_f64() * 1e6);
                    }
                });
            }
        }
        for t in &mut times {
            t.sort_by(f64::total_cmp);
        }
        let (one, two) = (times[0][150], times[1][150]);
        println!(
            "{n:>6}  {:>5}  {one:>19.1}  {two:>14.1}  {:>12.2}",
            arcs.len(),
            one / two
        );
    }
}

fn main() {
    if std::env::var_os("FLUID_LOADS_THREAD_SCAN").is_some() {
        loads_thread_scan();
        return;
    }
    // `POREDEM_BENCH_ASSEMBLY_ONLY=1`: only the disc-assembly comparison (the slow parts,
    // the criterion groups and the OpenPNM summary, are skipped).
    if std::env::var_os("POREDEM_BENCH_ASSEMBLY_ONLY").is_none() {
        let s = setup();
        let mut c = Criterion::default().configure_from_args();
        bench_steady(&mut c, &s);
        bench_implicit(&mut c, &s);
        c.final_summary();
        summary(&s);
        let openpnm = fluid(&s, LinearSolver::Cholesky);
        factorisation_kinds("factorisation kinds, OpenPNM network", &openpnm, DT_DEM, 51);
    }
    assembly_step_ratio();
}
