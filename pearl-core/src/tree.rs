//! The SPA-CAT arena: nodes (axis split, classifier split, leaf) and lookup as one walk.
