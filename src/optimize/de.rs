//! Differential evolution through `metaheuristics-nature` 10.1 (`De`, default strategy).
//!
//! Facts about the crate that shape this wrapper (read from its source):
//! * It has no feasibility concept, but its `Fitness` trait is blanket-implemented for any
//!   `PartialOrd + Clone` type with "dominated" meaning `<`. The fitness here is
//!   [`DeFit`]`{ infeasible: bool, value: f64 }` with derived (lexicographic) ordering, so an
//!   infeasible point ranks below every feasible one without an arbitrary penalty constant.
//! * Strategy `C1F1` (the crate default): mutant = best + F·(x_v0 − x_v1), exponential
//!   crossover; F = 0.6, CR = 0.9; greedy one-to-one replacement. The donors v0, v1 are two
//!   distinct random members but may coincide with the target itself.
//! * A mutant component outside the box is **re-sampled uniformly** in the bound range
//!   (`Rng::clamp`), not clamped to the bound.
//! * Its RNG is ChaCha8 (rand 0.8), seeded by `SolverBuilder::seed(u64)`; deterministic.
//! * Without the crate's `rayon` feature (off in this workspace, `std` only) the population is
//!   evaluated sequentially; DE is therefore single-threaded here.
//! * The `callback` hook sees the whole context (`pool`, `pool_y`, `best`, `gen`) before every
//!   termination check, so best *and* mean per generation are available; it runs at gen 0
//!   (initial population) and after each generation.

use super::common::{
    feasible_min_mean, progress_bar, sanitize, Bounds, GenStats, OptResult, Problem,
};
use metaheuristics_nature::{Bounded, De, ObjFunc, Solver};
use serde::Serialize;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Settings of [`de`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeSettings {
    pub population: usize,
    pub generations: usize,
    /// Differential weight F.
    pub f: f64,
    /// Crossover rate CR.
    pub cross: f64,
}

impl DeSettings {
    /// `population × generations` with the crate's default F = 0.6 and CR = 0.9.
    pub fn new(population: usize, generations: usize) -> Self {
        Self {
            population,
            generations,
            f: 0.6,
            cross: 0.9,
        }
    }
}

/// Fitness seen by the crate: lexicographic order, feasible (`false`) before infeasible.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
struct DeFit {
    infeasible: bool,
    value: f64,
}

struct Wrapped<'a> {
    bound: Vec<[f64; 2]>,
    problem: Problem<'a>,
    evaluations: AtomicUsize,
}

impl Bounded for Wrapped<'_> {
    fn bound(&self) -> &[[f64; 2]] {
        &self.bound
    }
}

impl ObjFunc for Wrapped<'_> {
    type Ys = DeFit;
    fn fitness(&self, xs: &[f64]) -> DeFit {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        match sanitize((self.problem)(xs)) {
            Some(value) => DeFit {
                infeasible: false,
                value,
            },
            None => DeFit {
                infeasible: true,
                value: f64::INFINITY,
            },
        }
    }
}

fn to_option(y: &DeFit) -> Option<f64> {
    (!y.infeasible).then_some(y.value)
}

/// Minimise `problem` over `bounds` with metaheuristics-nature's differential evolution.
/// Deterministic for a seed. History conventions as in the module docs of
/// [`crate::optimize`].
///
/// Panics on malformed bounds or a population below 2 (the strategy draws two distinct
/// donors; the crate would panic otherwise).
pub fn de(
    problem: Problem<'_>,
    bounds: &Bounds,
    settings: &DeSettings,
    seed: u64,
    progress: bool,
) -> OptResult {
    bounds.validate();
    assert!(
        settings.population >= 2,
        "DE: population must be at least 2"
    );
    let func = Wrapped {
        bound: bounds
            .lo
            .iter()
            .zip(&bounds.hi)
            .map(|(&l, &h)| [l, h])
            .collect(),
        problem,
        evaluations: AtomicUsize::new(0),
    };
    let generations = settings.generations as u64;
    let bar = progress_bar(progress, generations, "DE");
    let mut history: Vec<GenStats> = Vec::with_capacity(settings.generations + 1);
    let method = De::new().f(settings.f).cross(settings.cross);
    let solver = Solver::build(method, func)
        .pop_num(settings.population)
        .seed(seed)
        .task(|ctx| ctx.gen >= generations)
        .callback(|ctx| {
            let (_, mean) = feasible_min_mean(ctx.pool_y.iter().map(to_option));
            let best = to_option(&ctx.best.get_eval()).unwrap_or(f64::INFINITY);
            history.push(GenStats {
                generation: ctx.gen as usize,
                best,
                mean,
                evaluations: ctx.func.evaluations.load(Ordering::Relaxed),
            });
            if ctx.gen > 0 {
                bar.inc(1);
                bar.set_message(format!("best {best:.6}"));
            }
        })
        .solve();
    bar.finish_and_clear();
    let (xs, ys) = solver.as_best();
    OptResult {
        best_x: xs.to_vec(),
        best_f: to_option(ys).unwrap_or(f64::INFINITY),
        history,
        evaluations: solver.func().evaluations.load(Ordering::Relaxed),
        optimizer: "DE".to_string(),
        seed,
    }
}
