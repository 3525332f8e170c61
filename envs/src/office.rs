//! TODO: office (being written).
