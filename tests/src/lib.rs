//! End-to-end tests across Rota's crates live in `tests/tests/`.
