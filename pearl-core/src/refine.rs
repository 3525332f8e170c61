//! Heterogeneity, selection of what to refine, and uniform (bisection) refinement.
