//! One module per subcommand; shared arguments and writers in [`common`].

pub mod common;
pub mod demo;
pub mod diffuse;
pub mod gt;
pub mod info;
pub mod run;
pub mod sample;
pub mod simulate;
