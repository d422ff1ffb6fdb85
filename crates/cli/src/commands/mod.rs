//! One module per subcommand; shared arguments and writers in [`common`].

pub mod common;
pub mod demo;
pub mod info;
pub mod sample;
pub mod simulate;
