//! One module per subcommand; shared arguments and writers in [`common`].

pub mod acquisition;
pub mod align;
pub mod alignment;
pub mod batch;
pub mod common;
pub mod convert;
pub mod demo;
pub mod diffuse;
pub mod eval;
pub mod gt;
pub mod info;
pub mod inspect;
pub mod live;
pub mod reach;
pub mod records;
pub mod render;
pub mod run;
pub mod sample;
pub mod simulate;
pub mod study;
pub mod study_report;
pub mod study_serve;
pub mod view;
