//! `surgbench predict`: the predictive distribution of a scenario's metrics over the priors of
//! every uncalibrated parameter ([`crate::sources::PRIORS`]) × seeds, sampled by a Latin
//! hypercube and run on the sweep engine; its percentiles, the trial-to-trial sd and a
//! first-order sensitivity table.

pub mod stats;
