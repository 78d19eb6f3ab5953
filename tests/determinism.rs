//! Golden digests: the same bits on every run, build, thread count and architecture.
