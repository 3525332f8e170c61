//! What refinement needs: TD-error dispersion per pair and bounded concrete samples per leaf.
