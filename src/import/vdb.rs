//! vdb importer.
