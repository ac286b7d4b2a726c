//! Clearway, Rota's default planner. Work in progress.
