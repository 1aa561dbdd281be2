//! LAMMPS formats and the LAMMPS program: data files, dumps, input decks, logs, and running it.

pub mod atoms;
pub mod data;
pub mod deck;
pub mod dump;
pub mod general;
pub mod log;
pub mod particles;
pub mod runner;
