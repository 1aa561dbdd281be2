//! Contacts, rattlers and packing statistics of a jammed packing.
//!
//! **Contacts.** Particles `i` and `j` touch when their overlap
//! `δᵢⱼ = (Dᵢ + Dⱼ)/2 − |rᵢⱼ|` exceeds a tolerance `tol` (default 0, strict: exactly touching
//! spheres carry no force under a Hookean law, and LAMMPS `compute rattlers/atom` uses the same
//! strict test `r² < (Rᵢ + Rⱼ)²`). `rᵢⱼ` is the minimum image in the triclinic cell. Candidate
//! pairs come from the size-aware [`crate::neighbor`] list with skin 0 (or `−tol` when a
//! negative tolerance asks for near-contacts), so building the network costs `O(N log λ)`; an
//! engine that already holds a valid Verlet list passes it instead
//! ([`ContactNetwork::from_neighbor_list`]).
//! Note that LAMMPS `compute contact/atom` counts `r ≤ Rᵢ + Rⱼ`, i.e. it also counts exactly
//! touching pairs; the two agree on any packing without pairs at `δ = 0` to round-off.
//!
//! **Rattlers.** A frictionless particle needs at least `d + 1` contacts with mechanically
//! stable particles to be held in place. Rattlers are found by iterating "fewer than `zmin`
//! contacts with non-rattlers" to its fixed point, which is the complement of the `zmin`-core of
//! the contact graph. LAMMPS `compute rattlers/atom` reaches it by Jacobi sweeps (each sweep
//! recounts all contacts among current non-rattlers), which needs as many sweeps as the longest
//! removal cascade; here a single worklist peel removes each particle once and decrements its
//! neighbours' live counts, in `O(N + contacts)`. The `k`-core is unique, so the result does not
//! depend on particle order. The peel also records in which Jacobi sweep each rattler would
//! have been flagged ([`Rattlers::sweeps`]), so one knows how many tries LAMMPS needs.
//!
//! **Hemisphere diagnostic (opt-in).** Counting is necessary, not sufficient: a particle whose
//! contact normals all lie in one closed hemisphere cannot balance purely repulsive forces
//! (Stiemke's alternative: positive forces with `Σ fₖ nₖ = 0` exist only if no `u ≠ 0` has
//! `u·nₖ ≥ 0` for all `k`). In 2d this is "largest angular gap between contacts ≥ π"; in 3d an
//! exact test reduces to 2d: if a closed hemisphere holds all normals, one with some normal
//! `nₐ` on its boundary does too, so for each `a` the normals projected on the plane `⊥ nₐ`
//! must fit a closed half-plane. [`Hemisphere`] reports how many non-rattlers pass the count but
//! fail this test.
//!
//! **Statistics** ([`PackingStats`]): `φ_R` (rattler number fraction), `ρ = Σ k_d Dᵈ / V` and
//! `ρ_NR` (non-rattlers only), the mean contact numbers `Z = 2N_c/N` and `Z_NR = 2N_c,NR/N_NR`,
//! the isostatic count `d(N_NR − 1) + 1` against the backbone's contacts `N_c,NR`, the rattler
//! fraction per diameter bin and the sensitivity of `φ_R` to the overlap tolerance.

mod hemisphere;
mod network;
mod rattlers;
mod size_bins;
mod statistics;

pub use hemisphere::{in_closed_hemisphere, Hemisphere};
pub use network::ContactNetwork;
pub use rattlers::{rattler_column, rattler_flags, Rattlers};
pub use size_bins::{rattler_fraction_by_size, SizeBin};
pub use statistics::{Analysis, PackingStats, ToleranceRow};

/// The overlap tolerances of the sensitivity scan (σ units).
pub const DEFAULT_TOLERANCE_SCAN: [f64; 3] = [0.0, 1e-12, 1e-9];

#[cfg(test)]
mod tests;
