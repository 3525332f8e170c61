//! The Q-table over (abstract state, abstract action), with copy-on-split.
