//! scene_file importer.
