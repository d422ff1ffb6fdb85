//! Log profiles: a lab's own log read from a short TOML description (docs/formats.md, "Log
//! profiles"), the built-in profiles, and `inspect`, which drafts a profile for a log it has
//! never seen.

pub mod inspect;
pub mod spec;
pub mod table;

pub use spec::ProfileSpec;
