//! Layered OpenEXR output.
