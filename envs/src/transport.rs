//! TODO: transport (being written).
