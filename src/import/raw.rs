//! raw importer.
