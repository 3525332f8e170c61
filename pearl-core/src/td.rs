//! TD(λ) with accumulating traces in a fixed-capacity trace set.
