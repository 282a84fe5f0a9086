//! Unit tests of the C3D reader and writer.
