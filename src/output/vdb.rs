//! OpenVDB writer.
