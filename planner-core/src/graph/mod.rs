//! The graph algorithms behind the graph file's index, on plain vertex ids and edge
//! lists: nothing here knows about files, configurations or byte layouts.
//!
//! * [`csr`]: forward and reverse adjacency in compressed sparse rows ([`Csr`]), from a
//!   sorted edge list.
//! * [`components`]: strongly connected components (iterative Tarjan, ids in
//!   topological order), weakly connected components (numbered by smallest vertex), and
//!   how the first nest in the second ([`Components`]).
//! * [`condensation`](mod@condensation): the DAG of SCCs.
//! * [`reach`]: the reachability index over that DAG: interval labels for every SCC
//!   and transitive-closure bitsets ([`Closure`]) per WCC, within a byte budget.
//!
//! Every function takes input that `crate::graph_file` has checked (ids below `n`,
//! edges sorted) and turns their output into sections. The unit tests (`tests`) compare
//! each algorithm with the brute-force references in `reference`.

mod components;
mod condensation;
mod csr;
mod reach;

#[cfg(test)]
pub(crate) mod reference;
#[cfg(test)]
mod tests;

pub(crate) use components::Components;
pub(crate) use condensation::condensation;
pub(crate) use csr::Csr;
pub(crate) use reach::{interval_labels, words_per_row, Closure};
