//! The `rota` program for the youBot (lands with the serve work).
fn main() {}
