//! Log profiles: a lab's own log read from a short TOML description (docs/formats.md, "Log
//! profiles"), the built-in profiles, and `inspect`, which drafts a profile for a log it has
//! never seen.

pub mod builtin;
pub mod inspect;
mod load;
mod plan;
mod read;
pub mod rotation;
pub mod spec;
pub mod table;

pub use load::Profile;
pub use read::read;
pub use spec::ProfileSpec;
