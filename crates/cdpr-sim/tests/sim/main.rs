//! The simulator's promises, in one test binary (one link step): the paper's claims,
//! integrator order, energy balance, trajectories, configuration errors, safety, maps,
//! sweeps and allocation-free stepping.
#![allow(unsafe_code, clippy::unwrap_used, missing_docs)]

#[path = "../../../cdpr-core/tests/core/alloc_counter.rs"]
mod alloc_counter;

#[global_allocator]
static ALLOC: alloc_counter::Counting = alloc_counter::Counting;

mod benchmark;
mod config;
mod design;
mod hardware;
mod metrics;
mod paper;
mod plant;
mod safety;
mod trajectory;
mod tuning;
