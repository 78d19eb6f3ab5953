//! The core path allocates nothing.
