//! Real-coded genetic algorithm with adaptive mutation.
//!
//! One generation:
//! 1. rank the population (feasible by fitness, infeasible last; ties keep index order);
//! 2. copy the `elites` best individuals unchanged (with their fitness: no re-evaluation);
//! 3. fill the rest with offspring: two parents by tournament selection (size
//!    `tournament_size`, the better rank wins), simulated binary crossover with probability
//!    `crossover_prob` (Deb & Agrawal 1995, bounded form as in Deb's NSGA-II code: each variable
//!    crosses with probability 0.5, distribution index `eta_c`), otherwise the children are
//!    copies of the parents; each child is then mutated by bounded polynomial mutation
//!    (distribution index `eta_m`), each variable independently with the adaptive probability
//!    `p_m` of its parent (below);
//! 4. evaluate the offspring in parallel (rayon, order-preserving collect).
//!
//! Adaptive mutation after Srinivas & Patnaik (1994), written for minimisation. With `f` the
//! parent's fitness, `f_min` and `f_avg` the best and mean feasible fitness of the current
//! population:
//!
//! ```text
//! p_m = k2 · (f − f_min) / (f_avg − f_min)   if f ≤ f_avg   (at least average)
//! p_m = k4                                    if f > f_avg, or infeasible
//! p_m = max(p_m, pm_min)
//! ```
//!
//! so the best individuals are barely disturbed while below-average ones are strongly mutated.
//! Constants: `k2 = k4 = 0.5` (the values recommended by Srinivas & Patnaik) and a floor
//! `pm_min = 0.005` (their "default mutation rate" that keeps the best from stagnating). If
//! `f_avg = f_min` (all feasible individuals equally fit) they get `pm_min`, the limit of the
//! formula at the best. Because `p_m` depends only on an individual's *relative* position
//! between `f_min` and `f_avg`, a nearly converged population still mutates its worse half
//! strongly: the population mean then shows short bursts (re-diversification, as S&P intend)
//! while the elites keep the best. The paper's fixed
//! crossover probability (0.8) is used instead of S&P's adaptive `p_c`, as docs/references.md §2 states.

use super::common::{
    cmp_fitness, feasible_min_mean, progress_bar, sanitize, Bounds, GenStats, OptResult, Problem,
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;

/// Settings of [`ga`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaSettings {
    pub population: usize,
    pub generations: usize,
    /// Probability that a pair of parents is recombined by SBX.
    pub crossover_prob: f64,
    /// Number of best individuals copied unchanged into the next generation.
    pub elites: usize,
    /// Tournament size for parent selection (2 = binary tournament).
    pub tournament_size: usize,
    /// SBX distribution index (larger = children closer to the parents).
    pub eta_c: f64,
    /// Polynomial-mutation distribution index.
    pub eta_m: f64,
    /// Srinivas–Patnaik constant for better-than-average individuals.
    pub k2: f64,
    /// Srinivas–Patnaik constant for worse-than-average (and infeasible) individuals.
    pub k4: f64,
    /// Floor of the per-variable mutation probability.
    pub pm_min: f64,
}

impl GaSettings {
    /// The handheld robot's optimisation (docs/references.md §2, eq. 22–23): population 200, crossover 0.8,
    /// adaptive mutation, 100 generations, 40 elites.
    pub fn paper_handheld() -> Self {
        Self {
            population: 200,
            generations: 100,
            crossover_prob: 0.8,
            elites: 40,
            tournament_size: 2,
            eta_c: 15.0,
            eta_m: 20.0,
            k2: 0.5,
            k4: 0.5,
            pm_min: 0.005,
        }
    }

    /// The master manipulator's optimisation (docs/references.md §5): population 200, 120 generations.
    /// The master paper gives no crossover probability or elite count; this bench uses the
    /// handheld paper's 0.8 and 40 so that both GA runs share one configuration.
    pub fn paper_master() -> Self {
        Self {
            generations: 120,
            ..Self::paper_handheld()
        }
    }

    fn validate(&self) {
        assert!(self.population >= 2, "GA: population must be at least 2");
        assert!(
            self.elites < self.population,
            "GA: elites ({}) must be smaller than the population ({})",
            self.elites,
            self.population
        );
        assert!(self.tournament_size >= 1, "GA: tournament size must be ≥ 1");
        assert!(
            (0.0..=1.0).contains(&self.crossover_prob),
            "GA: crossover probability must lie in [0, 1]"
        );
        for (name, k) in [("k2", self.k2), ("k4", self.k4), ("pm_min", self.pm_min)] {
            assert!((0.0..=1.0).contains(&k), "GA: {name} must lie in [0, 1]");
        }
        assert!(
            self.eta_c >= 0.0 && self.eta_m >= 0.0,
            "GA: distribution indices must be ≥ 0"
        );
    }
}

impl Default for GaSettings {
    fn default() -> Self {
        Self::paper_handheld()
    }
}

fn evaluate(problem: Problem<'_>, xs: &[Vec<f64>]) -> Vec<Option<f64>> {
    xs.par_iter().map(|x| sanitize(problem(x))).collect()
}

/// Minimise `problem` over `bounds` with the real-coded GA (see the module docs).
/// Deterministic for a seed, whatever the number of rayon threads.
///
/// Panics on malformed bounds or settings.
pub fn ga(
    problem: Problem<'_>,
    bounds: &Bounds,
    settings: &GaSettings,
    seed: u64,
    progress: bool,
) -> OptResult {
    bounds.validate();
    settings.validate();
    let dim = bounds.dim();
    let n = settings.population;
    let (lo, hi) = (&bounds.lo, &bounds.hi);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let bar = progress_bar(progress, settings.generations as u64, "GA");

    // Initial population: uniform in the box.
    let mut pop: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            (0..dim)
                .map(|j| (lo[j] + rng.random::<f64>() * (hi[j] - lo[j])).clamp(lo[j], hi[j]))
                .collect()
        })
        .collect();
    let mut fit = evaluate(problem, &pop);
    let mut evaluations = n;

    let mut best_x = pop[0].clone();
    let mut best_f: Option<f64> = None;
    let mut history = Vec::with_capacity(settings.generations + 1);

    // Track the best ever (with elites ≥ 1 it is always in the population) and log stats.
    let record = |g: usize,
                  pop: &[Vec<f64>],
                  fit: &[Option<f64>],
                  evaluations: usize,
                  best_x: &mut Vec<f64>,
                  best_f: &mut Option<f64>,
                  history: &mut Vec<GenStats>|
     -> (f64, f64) {
        for (x, f) in pop.iter().zip(fit) {
            if cmp_fitness(f, best_f).is_lt() {
                *best_f = *f;
                best_x.clone_from(x);
            }
        }
        let (min, mean) = feasible_min_mean(fit.iter().copied());
        history.push(GenStats {
            generation: g,
            best: best_f.unwrap_or(f64::INFINITY),
            mean,
            evaluations,
        });
        (min, mean)
    };
    let (mut f_min, mut f_avg) = record(
        0,
        &pop,
        &fit,
        evaluations,
        &mut best_x,
        &mut best_f,
        &mut history,
    );

    let mut order: Vec<usize> = (0..n).collect();
    let mut rank = vec![0usize; n];
    for g in 1..=settings.generations {
        order.sort_by(|&a, &b| cmp_fitness(&fit[a], &fit[b]));
        for (r, &i) in order.iter().enumerate() {
            rank[i] = r;
        }
        let pm_of = |f: Option<f64>| -> f64 {
            let pm = match f {
                Some(f) if f <= f_avg => {
                    if f_avg > f_min {
                        settings.k2 * (f - f_min) / (f_avg - f_min)
                    } else {
                        0.0 // f = f_min = f_avg: the limit of the formula for the best
                    }
                }
                _ => settings.k4,
            };
            pm.max(settings.pm_min)
        };

        let mut next: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut next_fit: Vec<Option<f64>> = Vec::with_capacity(n);
        for &i in &order[..settings.elites] {
            next.push(pop[i].clone());
            next_fit.push(fit[i]);
        }

        let n_children = n - settings.elites;
        let mut children: Vec<Vec<f64>> = Vec::with_capacity(n_children + 1);
        while children.len() < n_children {
            let p1 = tournament(&mut rng, &rank, settings.tournament_size);
            let p2 = tournament(&mut rng, &rank, settings.tournament_size);
            let (mut c1, mut c2) = (pop[p1].clone(), pop[p2].clone());
            if rng.random_bool(settings.crossover_prob) {
                sbx(&mut rng, &mut c1, &mut c2, lo, hi, settings.eta_c);
            }
            polynomial_mutation(&mut rng, &mut c1, lo, hi, pm_of(fit[p1]), settings.eta_m);
            children.push(c1);
            if children.len() < n_children {
                polynomial_mutation(&mut rng, &mut c2, lo, hi, pm_of(fit[p2]), settings.eta_m);
                children.push(c2);
            }
        }
        let child_fit = evaluate(problem, &children);
        evaluations += children.len();
        next.extend(children);
        next_fit.extend(child_fit);
        pop = next;
        fit = next_fit;

        (f_min, f_avg) = record(
            g,
            &pop,
            &fit,
            evaluations,
            &mut best_x,
            &mut best_f,
            &mut history,
        );
        // Elitism invariant: the population still holds the best point ever found.
        if settings.elites > 0 {
            assert_eq!(
                f_min.to_bits(),
                best_f.unwrap_or(f64::INFINITY).to_bits(),
                "GA: elitism lost the best individual"
            );
        }
        bar.inc(1);
        bar.set_message(format!("best {:.6}", best_f.unwrap_or(f64::INFINITY)));
    }
    bar.finish_and_clear();

    OptResult {
        best_x,
        best_f: best_f.unwrap_or(f64::INFINITY),
        history,
        evaluations,
        optimizer: "GA".to_string(),
        seed,
    }
}

/// Tournament selection: `size` uniform draws (with replacement), the best rank wins.
fn tournament(rng: &mut Pcg64Mcg, rank: &[usize], size: usize) -> usize {
    let n = rank.len();
    let mut winner = rng.random_range(0..n);
    for _ in 1..size {
        let c = rng.random_range(0..n);
        if rank[c] < rank[winner] {
            winner = c;
        }
    }
    winner
}

/// Bounded simulated binary crossover (Deb & Agrawal 1995; form of Deb's NSGA-II code).
fn sbx(rng: &mut Pcg64Mcg, c1: &mut [f64], c2: &mut [f64], lo: &[f64], hi: &[f64], eta: f64) {
    let e1 = 1.0 / (eta + 1.0);
    let betaq = |u: f64, beta: f64| -> f64 {
        let alpha = 2.0 - beta.powf(-(eta + 1.0));
        if u <= 1.0 / alpha {
            (u * alpha).powf(e1)
        } else {
            (1.0 / (2.0 - u * alpha)).powf(e1)
        }
    };
    for j in 0..c1.len() {
        if !rng.random_bool(0.5) {
            continue;
        }
        let (y1, y2) = if c1[j] <= c2[j] {
            (c1[j], c2[j])
        } else {
            (c2[j], c1[j])
        };
        if y2 - y1 <= 1e-14 * (hi[j] - lo[j]).max(f64::MIN_POSITIVE) {
            continue;
        }
        let u: f64 = rng.random();
        let b1 = 1.0 + 2.0 * (y1 - lo[j]) / (y2 - y1);
        let b2 = 1.0 + 2.0 * (hi[j] - y2) / (y2 - y1);
        let a = (0.5 * ((y1 + y2) - betaq(u, b1) * (y2 - y1))).clamp(lo[j], hi[j]);
        let b = (0.5 * ((y1 + y2) + betaq(u, b2) * (y2 - y1))).clamp(lo[j], hi[j]);
        if rng.random_bool(0.5) {
            c1[j] = b;
            c2[j] = a;
        } else {
            c1[j] = a;
            c2[j] = b;
        }
    }
}

/// Bounded polynomial mutation (Deb & Goyal 1996; form of Deb's NSGA-II code), each variable
/// with probability `pm`; the result is clamped to the box.
fn polynomial_mutation(
    rng: &mut Pcg64Mcg,
    x: &mut [f64],
    lo: &[f64],
    hi: &[f64],
    pm: f64,
    eta: f64,
) {
    let e1 = 1.0 / (eta + 1.0);
    for j in 0..x.len() {
        if rng.random::<f64>() >= pm {
            continue;
        }
        let width = hi[j] - lo[j];
        if width <= 0.0 {
            continue;
        }
        let d1 = (x[j] - lo[j]) / width;
        let d2 = (hi[j] - x[j]) / width;
        let u: f64 = rng.random();
        let dq = if u <= 0.5 {
            let v = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0);
            v.powf(e1) - 1.0
        } else {
            let v = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0);
            1.0 - v.powf(e1)
        };
        x[j] = (x[j] + dq * width).clamp(lo[j], hi[j]);
    }
}
