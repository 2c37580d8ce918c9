//! The paper's experiments of the handheld robot (docs/references.md §4) on a unit as built, as commands:
//! the workspace ([`workspace`]), the positioning accuracy ([`positioning`]), and the unit's
//! kinematic calibration ([`calibration`], beyond the paper).

pub mod bench;
pub mod calibration;
pub mod cmm;
pub mod command;
pub mod positioning;
pub mod workspace;
