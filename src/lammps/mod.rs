//! LAMMPS formats and the LAMMPS program: data files, dumps, input decks, logs, and running it.

pub mod data;
pub mod deck;
pub mod dump;
pub mod log;
pub mod runner;
