//! Design analysis of both papers: the handheld robot's good workspace and space utilisation
//! (docs/references.md §2) and the master arm's dexterity indices (docs/references.md §5).

pub mod handheld;
pub mod master;
