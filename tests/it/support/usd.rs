//! Helpers of the USD tests: Pixar's usd-core (the peer Python with `pxr`)
//! writing and checking stages through tools/peers/usd_peer.py, and murk's CLI.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;

use crate::support::{self, need, Peer};

pub fn tool() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/peers/usd_peer.py")
}

/// The stages of `usd_peer.py make` (made once per run); the test must
/// declare [`Peer::Usd`] and [`Peer::Shared`].
pub fn stages() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let py = need(Peer::Usd);
        let shared = support::shared_dir();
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
        dir
    })
    .path()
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

/// [`check`] of several stages in one usd-core process (its validators load
/// once): one value per stage, in order.
pub fn check_all(py: &Path, stages: &[PathBuf]) -> Vec<Value> {
    let code = "import contextlib, io, json, sys\n\
                sys.path.insert(0, sys.argv[1])\n\
                import usd_peer\n\
                out = []\n\
                for p in sys.argv[2:]:\n\
                \x20   buf = io.StringIO()\n\
                \x20   with contextlib.redirect_stdout(buf):\n\
                \x20       usd_peer.check(p, None)\n\
                \x20   out.append(json.loads(buf.getvalue()))\n\
                json.dump(out, sys.stdout)\n";
    let o = Command::new(py)
        .arg("-c")
        .arg(code)
        .arg(tool().parent().unwrap())
        .args(stages)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "usd_peer.py check: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v.len(), stages.len());
    v
}

/// `murk info FILE --json [--frame F]`, parsed.
pub fn info(path: &Path, frame: Option<f64>) -> Value {
    let f = frame.map(|f| f.to_string());
    let mut args = vec!["info", support::s(path), "--json"];
    if let Some(f) = &f {
        args.extend(["--frame", f]);
    }
    let (code, out, err) = support::run_murk(&args);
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

/// murk's list entry of `kind` with path `p`.
pub fn by_path<'a>(murk: &'a Value, kind: &str, p: &str) -> &'a Value {
    murk[kind]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["path"] == p)
        .unwrap_or_else(|| panic!("murk reports no {kind} at {p}: {murk:#}"))
}

/// The UsdValidation errors (not warnings) of a `check` report.
pub fn errors(v: &Value) -> Vec<String> {
    v["validation"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["type"].as_str().unwrap().ends_with("Error"))
        .map(|e| format!("{}: {}", e["name"], e["message"]))
        .collect()
}

/// `murk convert ARGS`, which must succeed; its stdout.
pub fn convert(args: &[&str]) -> String {
    let (code, out, err) = support::run_murk(&[&["convert"], args].concat());
    assert_eq!(code, 0, "convert {args:?}: {err}");
    out
}

/// `text` written as `dir/name`.
pub fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A Volume prim whose density field reads `./smoke_blob.vdb`; `FIELD`
/// is replaced by the field prim's extra attributes.
pub const VOLUME: &str = r#"
def Volume "V" {
  custom rel field:density = </V/density>
  def OpenVDBAsset "density" { asset filePath = @./smoke_blob.vdb@ FIELD }
}
"#;

/// A temporary folder holding the repo's `smoke_blob.vdb`, which
/// [`VOLUME`] reads.
pub fn blob_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(
        repo.join("fixtures/vdb/smoke_blob.vdb"),
        dir.path().join("smoke_blob.vdb"),
    )
    .unwrap();
    dir
}
