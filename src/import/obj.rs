//! obj importer.
