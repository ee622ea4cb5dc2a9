//! Size caps, checked on totals before anything is allocated or read, so a
//! corrupt header or a typo is refused with its field named instead of
//! aborting on a huge allocation or running for days (docs/user/cli.md#inputs-outputs-and-limits).

/// Film pixels per axis.
pub const MAX_FILM_AXIS: u32 = 1 << 16;
/// Bytes the film may take: the accumulated samples plus the EXR planes
/// written from them (every AOV channel as f32).
pub const MAX_FILM_BYTES: u64 = 8 << 30;
/// Samples per pixel.
pub const MAX_SPP: u32 = 1 << 20;
/// Camera samples of one render: spp × pixels of the window.
pub const MAX_SAMPLES: u64 = 1 << 40;
/// Worker threads (`--threads`).
pub const MAX_THREADS: usize = 4096;
/// |coordinate| of anything placed in the world (camera, vertices, boxes,
/// lights): beyond this, products of two coordinates leave f32's range.
pub const MAX_COORD: f32 = 1e12;
/// Any coefficient, radiance or intensity after its scale (σa, σs, le,
/// light intensities): beyond this a pixel's sum can overflow f32.
pub const MAX_VALUE: f32 = 1e15;
/// Optical depth of a volume's densest point across its extent (σt·diagonal):
/// tracking takes about that many steps per ray through it.
pub const MAX_OPTICAL_DEPTH: f32 = 1e7;
/// Voxels of a dense grid (a .raw file, or a VDB converted to one): 4 GiB of f32.
pub const MAX_DENSE_VOXELS: u64 = 1 << 30;
/// Bytes of a text input read whole (scene TOML, sidecar, OBJ, MTL, glTF JSON).
pub const MAX_TEXT_BYTES: u64 = 1 << 30;
/// Bytes of a binary input read whole (a GLB, a glTF buffer, a cache).
pub const MAX_BINARY_BYTES: u64 = 4 << 30;
/// Bytes of a NanoVDB file, which is read in place through a memory map,
/// and of one grid it decompresses (ZIP, BLOSC) into memory.
pub const MAX_NANOVDB_BYTES: u64 = 16 << 30;
/// Pixels of an EXR read by merge, diff or preview.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;
/// Decoded bytes of an EXR read by merge, diff or preview (all channels as f32).
pub const MAX_IMAGE_BYTES: u64 = 4 << 30;
/// No EXR compression packs more than this many decoded bytes into one
/// stored byte (deflate's limit is 1032:1): a header claiming more is corrupt.
pub const MAX_EXR_RATIO: u64 = 2048;
/// March steps of one render as `render::work` estimates them (camera,
/// shadow and shadow-cache steps; an over-count of empty space). The
/// heaviest benchmark, the 300³ cloud at 512², 16 spp with exact shadow rays
/// (tools/bench_equal_error.py cloud --exact), estimates 2.9e11 and took
/// 1443 s on two cores: 1e12 is hours, a typo such as `step = 1e-6` rather
/// than a render. Past it `murk render` asks for `--no-work-limit`.
pub const MAX_WORK_STEPS: f64 = 1e12;
/// Irradiance points of the dipole pre-pass, as bounded from the surface
/// area and the minimum distance before any dart is thrown (dart throwing
/// places about a quarter of the bound: ~247 000 points, about 16 CPU
/// seconds of pre-pass, where 2¹⁸ left the subsurface layer grainier than
/// the camera noise: benches/README.md#level-sets-nanovdb-the-subsurface-pre-pass).
pub const MAX_PREPASS_POINTS: u64 = 1 << 20;
/// Nesting of a USD layer: prims inside prims, dictionaries inside
/// dictionaries, arrays and tuples. openusd recurses once per level (text
/// parser, binary dictionaries), about 1.5 KB of stack each, and murk reads
/// stages on a thread with `USD_STACK_BYTES`: 4096 levels take about a
/// tenth of it. Production stages nest tens of prims deep; 4096 leaves
/// generated hierarchies room. openusd's own bound (murk's patch) is the same.
pub const MAX_USD_DEPTH: usize = 4096;
/// PointInstancer instances a stage may expand to, over all its instancers:
/// each becomes a region or a placed copy of a mesh (the grids are shared,
/// the triangles are not).
pub const MAX_USD_INSTANCES: usize = 1 << 16;
#[cfg(feature = "usd")]
const _: () = assert!(MAX_USD_DEPTH == openusd::usda::parser::MAX_NESTING);
/// Stack of the thread a USD stage is read on (virtual memory: only the
/// pages a deep stage touches are used).
pub const USD_STACK_BYTES: usize = 64 << 20;
