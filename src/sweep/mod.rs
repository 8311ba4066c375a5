//! Sweep files, plans and shards.
