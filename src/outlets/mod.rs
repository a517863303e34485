//! Where frames go: CSV files (more outlets follow the same pattern).

pub mod csv;
