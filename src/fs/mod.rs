//! File access in one place: what a file is (`kind`), reading inputs
//! (regular files, size caps, hashed reads: `read`) and writing outputs
//! (atomic, never over an input: `write`). Import, output and the caches
//! read and write through here.

pub mod kind;
pub mod read;
pub mod write;

pub use kind::{FileKind, UsdFormat};
pub use read::{
    guard_inputs, hash_file, open, read_capped, read_hashed, read_text, refuse_overwriting_inputs,
    regular_file,
};
pub use write::{
    check_extension, check_output_dir, refuse_overwrite, temp_file_beside, write_atomic,
    write_atomic_with,
};
