//! TODO: soccer (being written).
