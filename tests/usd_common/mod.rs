//! Helpers of the USD tests: Pixar's usd-core (the peer Python with `pxr`)
//! writing and checking stages through tools/usd_peer.py, and murk's CLI.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;

use crate::common;

/// The peer Python with usd-core, or None (skip) / panic under MURK_REQUIRE_PEERS=1.
pub fn usd_python() -> Option<PathBuf> {
    let py = std::env::var_os("MURK_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/opt/murk-venv/bin/python"));
    let ok = Command::new(&py)
        .args([
            "-c",
            "from pxr import Usd, UsdGeom, UsdVol, UsdLux, Sdf, UsdValidation",
        ])
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(py)
    } else {
        common::skip_or_fail(&format!("{}: no python with usd-core (pxr)", py.display()))
    }
}

pub fn tool() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/usd_peer.py")
}

/// The stages of `usd_peer.py make` (made once per test binary), or None.
pub fn stages() -> Option<&'static Path> {
    static DIR: OnceLock<Option<tempfile::TempDir>> = OnceLock::new();
    DIR.get_or_init(|| {
        let py = usd_python()?;
        let shared = common::shared_dir()?;
        let vdb = shared.join("fixtures/vdb");
        let dir = tempfile::tempdir().unwrap();
        let o = Command::new(py)
            .arg(tool())
            .arg("make")
            .arg(dir.path())
            .arg(vdb.join("usd_densityAndHeat.vdb"))
            .arg(vdb.join("usd_smoke_000002.vdb"))
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "usd_peer.py make: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        Some(dir)
    })
    .as_ref()
    .map(|d| d.path())
}

/// usd-core's view of a stage murk wrote (`usd_peer.py check`).
pub fn check(py: &Path, stage: &Path, frame: Option<f64>) -> Value {
    let mut c = Command::new(py);
    c.arg(tool()).arg("check").arg(stage);
    if let Some(f) = frame {
        c.arg(f.to_string());
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "usd_peer.py check {}: {}",
        stage.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `murk ARGS`: (status, stdout, stderr).
pub fn murk(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(common::murk_bin())
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `murk info FILE --json [--frame F]`, parsed.
pub fn info(path: &Path, frame: Option<f64>) -> Value {
    let f = frame.map(|f| f.to_string());
    let mut args = vec!["info", s(path), "--json"];
    if let Some(f) = &f {
        args.extend(["--frame", f]);
    }
    let (code, out, err) = murk(&args);
    assert_eq!(code, 0, "murk info {}: {err}", path.display());
    serde_json::from_str(&out).unwrap()
}

/// Numbers (or arrays of them) equal to within `tol`.
pub fn close(a: &Value, b: &Value, tol: f64) -> bool {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q, tol))
        }
        (Value::Number(_), Value::Number(_)) => {
            (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= tol
        }
        _ => a == b,
    }
}
