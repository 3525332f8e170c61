//! Agglomerative clustering with Ward linkage, heap-free, on caller-provided storage.
