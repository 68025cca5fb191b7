//! Physics and promises of the real-time core, in one test binary (one link step).
#![allow(unsafe_code, clippy::unwrap_used, missing_docs)]

mod alloc_counter;

#[global_allocator]
static ALLOC: alloc_counter::Counting = alloc_counter::Counting;

mod controller;
mod estimate;
mod law_contract;
mod laws;
mod model;
mod supervisor;
mod supervisor_hold;
