//! Scenes: TOML files, validated into typed errors, built into simulations.
pub mod init;
