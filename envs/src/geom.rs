//! TODO: geom (being written).
