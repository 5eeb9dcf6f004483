//! serial-io
