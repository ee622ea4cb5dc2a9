//! Corrupt VDB input: every shared fixture truncated at a dozen offsets is
//! an error naming the file; flipped header, size and data bytes never
//! panic, hang or allocate wildly (the pre-scan bounds every size), through
//! every reader: density and vec3, streamed from the file or from memory,
//! `info` with and without `--stats`. Plus an ignored throughput probe.

use std::time::Instant;

use std::path::Path;

use crate::support::vdb::fixtures;
use murk::import::vdb::{list_grids, list_grids_with, read_grid, read_grid_from, read_vec3_grid};

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(truncated_files_are_errors, Shared),
        trial!(flipped_bytes_never_panic, Shared),
        trial!(vec3_blocks_corrupted_never_panic, Shared),
        trial!(throughput, Shared).ignored(),
    ]
}

/// The shared VDB fixtures (../shared/fixtures/vdb: nine files from
/// Houdini, Blender, OpenVDB and USD, SOURCES.md), every one of them: a
/// folder that lost its files must not let the loops below run empty.
fn fixture_files() -> Vec<std::path::PathBuf> {
    let d = fixtures();
    let mut v: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "vdb"))
        .collect();
    v.sort();
    assert!(
        v.len() >= FIXTURES,
        "{} holds {} .vdb files, expected {FIXTURES}",
        d.display(),
        v.len()
    );
    v
}

/// The number of shared VDB fixtures.
const FIXTURES: usize = 9;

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
            let named = |r: Result<(), murk::error::Error>| {
                let e = r.expect_err("a truncated file reads OK");
                assert!(e.to_string().contains(f.to_str().unwrap()), "{e}");
            };
            named(read_grid_from(&f, &bytes[..cut], None).map(drop));
            named(read_vec3_grid(&f, None).map(drop));
            named(list_grids_with(&f, true).map(drop));
            cases += 1;
        }
    }
    eprintln!("{cases} truncated cases");
    assert_eq!(cases, 12 * FIXTURES, "every cut of every fixture");
}

/// Every reader on one (possibly corrupt) file: errors name it, nothing panics.
fn read_every_way(f: &Path, b: &[u8]) -> bool {
    let name = f.file_name().unwrap().to_str().unwrap();
    let ok = |r: Result<(), murk::error::Error>| match r {
        Ok(()) => true,
        Err(e) => {
            assert!(e.to_string().contains(name), "{e}");
            false
        }
    };
    let density = ok(read_grid(f, None).map(drop));
    ok(read_grid_from(f, b, None).map(drop));
    ok(read_vec3_grid(f, None).map(drop));
    ok(list_grids_with(f, true).map(drop));
    density
}

fn flipped_bytes_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (mut read, mut refused) = (0usize, 0usize);
    for src in fixture_files() {
        let bytes = std::fs::read(&src).unwrap();
        let n = bytes.len();
        // The header and first descriptor, offsets spread over the file, and
        // pseudo-random ones (node masks, metadata bytes, compressed data).
        let mut h = 0x9e37_79b9_7f4a_7c15u64 ^ n as u64;
        let random = (0..12).map(move |_| {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            (h % n as u64) as usize
        });
        let positions = (0..160)
            .step_by(3)
            .chain((1..24).map(|k| k * n / 24))
            .chain(random);
        for pos in positions.filter(|p| *p < n) {
            for flip in [0xff, 0x80] {
                let mut b = bytes.clone();
                b[pos] ^= flip;
                let f = dir.path().join("flip.vdb");
                std::fs::write(&f, &b).unwrap();
                // Every reader once per position; the density reader for both flips.
                let density = if flip == 0xff {
                    read_every_way(&f, &b)
                } else {
                    read_grid(&f, None).is_ok()
                };
                // Magic and version bytes must be caught.
                if pos < 12 {
                    assert!(!density, "{} flip at {pos} read OK", src.display());
                }
                if density {
                    read += 1;
                } else {
                    refused += 1;
                }
            }
        }
    }
    // Measured 679 read, 923 refused: flips in voxel data and metadata
    // values read as other values, flips in sizes and masks are caught.
    eprintln!("flipped bytes: {read} read, {refused} refused");
    let n = read + refused;
    assert!(n >= 100 * FIXTURES, "{n} flips");
    assert!(
        4 * read >= n && 2 * refused >= n,
        "{read} read, {refused} refused"
    );
}

/// A vec3 grid's blocks corrupted everywhere: errors, never panics.
fn vec3_blocks_corrupted_never_panic() {
    let d = fixtures();
    let bytes = std::fs::read(d.join("houdini185_v224_vec3s_vel.vdb")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("vel.vdb");
    let (mut cases, mut errors) = (0, 0);
    for pos in (0..bytes.len()).step_by(1999) {
        let mut b = bytes.clone();
        b[pos] ^= 0x5a;
        std::fs::write(&f, &b).unwrap();
        errors += read_vec3_grid(&f, None).is_err() as usize;
        read_every_way(&f, &b);
        cases += 1;
    }
    // Measured 59 cases, 35 refused: the rest corrupt vector values only.
    eprintln!("vec3 blocks: {cases} cases, {errors} refused");
    assert!(cases >= 50, "{cases}");
    assert!(
        4 * errors >= cases && errors < cases,
        "{errors} of {cases} refused"
    );
}

/// `cargo test --release --test it -- --ignored vdb_fuzz::throughput`
/// (under `/usr/bin/time -v` for the peak memory); `MURK_VDB_BENCH=FILE`
/// reads another file (e.g. tools/fixtures/make_cloud.py's cloud).
fn throughput() {
    let f = match std::env::var_os("MURK_VDB_BENCH") {
        Some(f) => std::path::PathBuf::from(f),
        None => fixtures().join("houdini_v222_half_fog_smoke.vdb"),
    };
    let mb = std::fs::metadata(&f).unwrap().len() as f64 / 1e6;
    let runs = 5;
    let mut g = None;
    let t = Instant::now();
    for _ in 0..runs {
        g = Some(read_grid(&f, None).unwrap());
    }
    let s = t.elapsed().as_secs_f64() / runs as f64;
    let bytes = std::fs::read(&f).unwrap();
    let t = Instant::now();
    for _ in 0..runs {
        g = Some(murk::import::vdb::read_grid_from(&f, &bytes, None).unwrap());
    }
    let sm = t.elapsed().as_secs_f64() / runs as f64;
    let g = g.unwrap();
    let n = g.active_count() as f64;
    println!(
        "{}: {mb:.2} MB, {n} voxels; streamed from the file {:.1} ms ({:.1} MB/s, {:.2} Mvoxels/s); from memory {:.1} ms; SparseGrid {:.1} MiB",
        f.display(),
        s * 1e3,
        mb / s,
        n / s / 1e6,
        sm * 1e3,
        g.memory_bytes() as f64 / (1 << 20) as f64
    );
}
