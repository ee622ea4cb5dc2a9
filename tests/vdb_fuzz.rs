//! Corrupt VDB input: every shared fixture truncated at a dozen offsets is
//! an error naming the file; flipped header and size bytes never panic,
//! hang or allocate wildly (the pre-scan bounds every size). Plus an
//! ignored throughput probe for the largest fixture.

mod vdb_common;

use std::time::Instant;

use murk::import::vdb::{list_grids, read_grid};
use vdb_common::fixtures;

fn fixture_files() -> Vec<std::path::PathBuf> {
    let Some(d) = fixtures() else {
        return Vec::new();
    };
    let mut v: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn truncated_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases = 0;
    for src in fixture_files() {
        let bytes = std::fs::read(&src).unwrap();
        let n = bytes.len();
        let cuts = [
            0,
            4,
            8,
            13,
            60,
            200,
            n / 8,
            n / 4,
            n / 2,
            3 * n / 4,
            n - 100,
            n - 1,
        ];
        for cut in cuts {
            let f = dir.path().join(format!("cut_{cut}.vdb"));
            std::fs::write(&f, &bytes[..cut]).unwrap();
            let e = read_grid(&f, None)
                .err()
                .unwrap_or_else(|| panic!("{} cut at {cut} read OK", src.display()));
            assert!(e.to_string().contains(f.to_str().unwrap()), "{e}");
            assert!(
                list_grids(&f).is_err() || cut > n / 2,
                "{} cut {cut}",
                src.display()
            );
            cases += 1;
        }
    }
    eprintln!("{cases} truncated cases");
}

#[test]
fn flipped_bytes_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    for src in fixture_files() {
        let bytes = std::fs::read(&src).unwrap();
        let n = bytes.len();
        // The header and first descriptor, then offsets spread over the file.
        let positions = (0..160).step_by(3).chain((1..24).map(|k| k * n / 24));
        for pos in positions.filter(|p| *p < n) {
            for flip in [0xff, 0x80] {
                let mut b = bytes.clone();
                b[pos] ^= flip;
                let f = dir.path().join("flip.vdb");
                std::fs::write(&f, &b).unwrap();
                let r = read_grid(&f, None);
                // Magic and version bytes must be caught.
                if pos < 12 {
                    assert!(r.is_err(), "{} flip at {pos} read OK", src.display());
                }
                if let Err(e) = r {
                    assert!(e.to_string().contains("flip.vdb"), "{e}");
                }
            }
        }
    }
}

/// `cargo test --release --test vdb_fuzz -- --ignored --nocapture throughput`
/// (under `/usr/bin/time -v` for the peak memory).
#[test]
#[ignore]
fn throughput() {
    let Some(d) = fixtures() else { return };
    let f = d.join("houdini_v222_half_fog_smoke.vdb");
    let mb = std::fs::metadata(&f).unwrap().len() as f64 / 1e6;
    let t = Instant::now();
    let runs = 10;
    let mut g = None;
    for _ in 0..runs {
        g = Some(read_grid(&f, None).unwrap());
    }
    let s = t.elapsed().as_secs_f64() / runs as f64;
    let g = g.unwrap();
    let n = g.active_count() as f64;
    println!(
        "{}: {mb:.2} MB, {n} voxels, {:.1} ms per read, {:.1} MB/s, {:.2} Mvoxels/s, SparseGrid {:.1} MiB",
        f.display(),
        s * 1e3,
        mb / s,
        n / s / 1e6,
        g.memory_bytes() as f64 / (1 << 20) as f64
    );
}
