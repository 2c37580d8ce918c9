//! The actuators between the controller's commands and the mechanisms, each a model with
//! the figures it is built from:
//!
//! * [`slider`]: the handheld robot's slider drives (maxon EC 13 + 19:1 planetary + 1 mm ball
//!   screw; continuous force, no-load speed and acceleration limit from the URDF's
//!   `surgbench:actuator`), realising a velocity command within those limits;
//! * [`servo`]: the drives' embedded position loops (1 kHz, docs/references.md §3), from the slider encoders
//!   to the drives' velocity commands;
//! * [`capstan`]: the master arm's capstan cable drives of J1–J3 (motor rotor, cable spring,
//!   friction, motor-side encoder).
//!
//! The plant applies what they output to the mechanisms (`world`, whichever backend integrates
//! them); none of them reads the mechanisms itself.

pub mod capstan;
pub mod servo;
pub mod slider;
