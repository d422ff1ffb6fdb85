//! One module per subcommand: its arguments, the pipeline call, progress and printing. Shared
//! arguments are in [`crate::args`]; no command module imports another.

pub mod align;
pub mod batch;
pub mod convert;
pub mod demo;
pub mod diffuse;
pub mod eval;
pub mod info;
pub mod inspect;
pub mod live;
pub mod predict;
pub mod rating;
pub mod render;
pub mod run;
pub mod sample;
pub mod simulate;
pub mod study;
pub mod view;
