//! Validation of engines and of jammed states.
//!
//! Two questions, two kinds of answer:
//!
//! * **Do two engines compute the same dynamics?** ([`trajectory`]) Both engines run the same
//!   steps from the same data file with the same box control; forces, the pressure tensor, the
//!   box and every position are compared every `every` steps. Pair forces are summed in different
//!   orders, so the engines agree to round-off at first and then part as fast as the dynamics
//!   amplifies differences (chaotically, once contacts rearrange): the step where a quantity
//!   leaves the tolerance is a property of the trajectory, not necessarily a disagreement of the
//!   models. A parameter given to one engine only (a different γ_n) shows at the first step.
//! * **Are two jammed states (or ensembles of them) the same kind of packing?** ([`state`],
//!   [`compare`], [`ensemble`]) Jamming trajectories diverge long before the halt, so end states
//!   can only agree statistically. Each state is judged on its own — is it jammed at the target
//!   pressure (static pressure tensor, force residual, kinetic energy, an at least isostatic
//!   backbone)? — and the two sides are compared quantity by quantity (ρ, ρ_NR, φ_R, Z, Z_NR, the
//!   mean overlap, contacts per size class, S(q) of all particles and of the backbone, d_f)
//!   against the spread expected from the ensembles, or from the data when a side is one state.
//!
//! [`engines`] names the engines (`rust`, `lammps-2021`, `lammps-2024`, each with optional
//! parameter overrides) and [`report`] writes `index.md`, `report.json` and the charts.

pub mod compare;
pub mod engines;
pub mod ensemble;
pub mod report;
pub mod state;
pub mod trajectory;

pub use crate::lammps::deck::trajectory_deck;
pub use compare::{compare, CompareOptions, Comparison, QuantityRow, Verdict};
pub use engines::{EngineKind, EngineSpec};
pub use ensemble::{jam_ensemble, EnsembleOptions, Protocol};
pub use state::{measure, State, StateOptions};
pub use trajectory::{validate, Deviation, Validation};
