//! gltf importer.
