//! The action parameter trees (APTs) of the SPA-CAT's leaves: lookup and bisection.
