//! Box-constrained minimisation for the design optimisations of the bench.
//!
//! Two optimisers share one problem type and one result format:
//!
//! * [`ga`] — an own real-coded genetic algorithm (tournament selection, simulated binary
//!   crossover, elitism, adaptive mutation after Srinivas & Patnaik 1994). This is the method
//!   both papers use (docs/references.md §2: population 200, crossover 0.8, adaptive mutation, 100
//!   generations, 40 elites; docs/references.md §5: population 200, 120 generations).
//! * [`de`] — differential evolution from the `metaheuristics-nature` crate, as an independent
//!   cross-check of the GA's optimum.
//!
//! A problem maps a point of the box to `Some(fitness)` (smaller is better) or `None` when the
//! point is infeasible (e.g. the handheld constraint R − r < L violated). A non-finite fitness
//! (`NaN`, `±inf`) is treated as infeasible as well. Infeasible points rank below every feasible
//! one; among themselves they are tied (the problem gives no measure of violation).
//!
//! Both optimisers are deterministic for a given seed, independent of the number of rayon
//! threads: every random draw is made sequentially on the calling thread in a fixed order, and
//! the fitness evaluations (run in parallel for the GA) are collected in population order.
//! Nothing is cached by floating-point key; elites carry their fitness over unchanged.
//!
//! History convention (both optimisers): entry 0 describes the initial (random) population,
//! entry `g` the population after generation `g`, so a run of `G` generations has `G + 1`
//! entries. `best` is the best feasible fitness found so far (for the GA with `elites ≥ 1` and
//! for DE this is also the best of the current population), `mean` the mean fitness over the
//! *feasible* individuals of the current population, `evaluations` the cumulative number of
//! calls to the problem. If no individual is feasible, `best`/`mean` are `+inf` (serialised as
//! `null` in JSON, `inf` in the CSV).

mod de;
mod ga;

pub use de::{de, DeSettings};
pub use ga::{ga, GaSettings};
mod common;
pub use common::{write_history_csv, Bounds, GenStats, OptResult, Problem};

#[cfg(test)]
mod tests;
