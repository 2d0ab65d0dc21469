//! skybench-saa: the paper's sense-and-avoid system.
