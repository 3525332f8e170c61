//! TODO: pinball (being written).
