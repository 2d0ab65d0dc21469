//! textgrid (being built).
