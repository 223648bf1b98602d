//! mpc-bench
