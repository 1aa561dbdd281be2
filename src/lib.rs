//! # powerjam
//!
//! A toolkit that sits beside LAMMPS for jammed packings of frictionless spheres (3d) and
//! disks (2d) with power-law size distributions `N(D) ∝ D^−β` on `σ ≤ D ≤ λσ` (Monti et al.,
//! fractal dimensions of such packings from the static structure factor of triclinic cells).
//!
//! It prepares LAMMPS runs ([`psd`], [`packing`], [`lammps`]), analyses their dumps
//! ([`contacts`], [`sq`], [`fractal`], [`plot`]) and runs a second, native engine ([`dem`]) on
//! the same data files so the two can be compared ([`validate`]).
//!
//! Dimension is a const generic `D ∈ {2, 3}` throughout: a 2d scene stores 2-vectors and never
//! computes a z it does not have. [`packing::AnyPacking`] carries the dimension learned at run
//! time to the code paths that need it.

// Numeric kernels index several per-axis arrays by one axis variable, and `!(a <= b)` is how
// this crate says "not below the bound, NaN included": both lints would rewrite them for the worse.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod app;
pub mod cages;
pub mod cell;
pub mod contacts;
pub mod dem;
pub mod error;
pub mod fractal;
pub mod jam;
pub mod lammps;
pub mod mechanics;
pub mod neighbor;
pub mod output;
pub mod packing;
pub mod plot;
pub mod progress;
pub mod protocol;
pub mod psd;
pub mod sq;
pub mod validate;

pub use cell::{Cell, Matrix, Vector};
pub use error::{Error, Result};
pub use packing::{AnyPacking, Packing};
