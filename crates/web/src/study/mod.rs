//! The paper's double-blind subjective study: its database and, in [`report`], the statistics
//! of its answers (`meshgaze study report`).

pub mod report;
