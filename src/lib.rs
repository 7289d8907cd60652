//! towspread: the spreading of a fibre tow over a spreader bar, simulated
//! with the Discrete Element Method (the model: `docs/model.md`).
//!
//! The engine: [`solver`] (relaxers over the [`solver::Model`] trait),
//! [`neighbor`], [`parallel`], [`team`]. The 2D tow, a model of it
//! ([`models::tow2d`]): [`geometry`], [`tow`], [`particles`], [`force`],
//! [`numerics`], [`observables`], [`fields`], [`wilson`], [`simulation`]
//! (the protocol as stages). No physics module does I/O. Input and output: [`case`], [`io`].
//! Running a case or its sweep, resumable, reported to observers:
//! [`runner`] (the command line is the `towspread-cli` crate).

#![warn(missing_docs)]

pub mod math;
pub mod models;

pub mod ensemble;
pub mod fields;
pub mod force;
pub mod geometry;
pub mod neighbor;
pub mod numerics;
pub mod observables;
pub mod parallel;
pub mod particles;
pub mod simulation;
pub mod solver;
pub mod team;
pub mod tow;
pub mod wilson;

pub mod bench;
pub mod case;
pub mod io;
pub mod plot;
pub mod runner;
