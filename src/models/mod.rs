//! The models the relaxers of [`crate::solver`] relax (each implements
//! [`crate::solver::Model`]): today the 2D cross-section of the tow.

pub mod chains;
pub mod tow2d;
