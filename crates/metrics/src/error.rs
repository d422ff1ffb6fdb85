//! What can be wrong with the inputs of a metric. Every degenerate case is an error naming the
//! input (`"pred"`, `"truth"`, `"fixations"`, `"negatives"`, `"mask"`, ...) rather than a silent
//! NaN in a table.

/// A problem with the inputs or parameters of a metric. `what` names the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// An input has no values at all.
    #[error("{what} is empty")]
    Empty { what: &'static str },
    /// Two inputs that must be parallel (per vertex or per face) have different lengths.
    #[error("{what} has {got} values, expected {expected} (the length of the map)")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A NaN or an infinity.
    #[error("{what} has a non-finite value ({value}) at index {index}")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// A constant map: its min-max normalization, z-score and correlation are undefined.
    #[error(
        "{what} is constant (every value is {value}): the metrics are undefined on a constant map"
    )]
    Constant { what: &'static str, value: f64 },
    /// A map that sums to zero cannot be read as a distribution (KL).
    #[error("{what} is all zeros: {metric} needs a map with positive mass")]
    AllZero {
        what: &'static str,
        metric: &'static str,
    },
    /// Negative saliency: KL reads the maps as distributions.
    #[error(
        "{what} has a negative value ({value}) at index {index}: {metric} needs a non-negative map"
    )]
    Negative {
        what: &'static str,
        index: usize,
        value: f64,
        metric: &'static str,
    },
    /// An index (fixation or negative) past the end of the map.
    #[error("{what} has index {index}, but the map has only {len} values")]
    IndexOutOfRange {
        what: &'static str,
        index: usize,
        len: usize,
    },
    /// No fixated location is left (none given, or none inside the mask).
    #[error("no fixations{detail}: the location-based metrics (NSS, AUC) are undefined")]
    NoFixations { detail: String },
    /// Every evaluated location is fixated, so AUC-Judd has no non-fixated locations.
    #[error("every one of the {len} evaluated locations is fixated: AUC-Judd needs non-fixated locations")]
    AllFixated { len: usize },
    /// Shuffled negatives were given but none is usable.
    #[error("no negatives{detail}: the shuffled AUC needs at least one")]
    NoNegatives { detail: String },
    /// The mask keeps no location.
    #[error("the mask selects no location")]
    EmptyMask,
    /// A parameter outside its valid range.
    #[error("invalid parameter {name} = {value}: {message}")]
    InvalidParam {
        name: &'static str,
        value: String,
        message: &'static str,
    },
}
