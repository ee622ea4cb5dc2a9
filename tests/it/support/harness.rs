//! The test list and its runner (libtest-mimic): each test declares its
//! peers; a missing one makes the test `ignored` with its reason (or failed
//! under MURK_REQUIRE_PEERS=1), and the run ends with the skip count.

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use libtest_mimic::{Arguments, Completion, Failed, Trial};

use super::peers::{self, Peer};

/// One registered test: a plain `fn()` that panics on failure.
pub struct Test {
    name: String,
    run: fn(),
    peers: &'static [Peer],
    ignored: bool,
}

/// `trial!(name)`, `trial!(name, Shared, PyOpenVdb)`: the test function
/// `name` of this module, needing those peers ([`Peer`] variants).
macro_rules! trial {
    ($f:ident $(, $peer:ident)* $(,)?) => {
        $crate::support::harness::Test::new(
            module_path!(),
            stringify!($f),
            $f,
            &[$($crate::support::Peer::$peer),*],
        )
    };
}
pub(crate) use trial;

impl Test {
    pub fn new(module: &str, name: &str, run: fn(), peers: &'static [Peer]) -> Test {
        // "it::vdb_stream" → "vdb_stream::name".
        let module = module.split_once("::").map_or("", |(_, m)| m);
        Test {
            name: format!("{module}::{name}"),
            run,
            peers,
            ignored: false,
        }
    }

    /// Not run unless asked for (`-- --ignored`), as `#[ignore]` does.
    pub fn ignored(self) -> Test {
        Test {
            ignored: true,
            ..self
        }
    }

    fn trial(self) -> Trial {
        let Test {
            name,
            run,
            peers,
            ignored,
        } = self;
        let thread = name.clone();
        Trial::ignorable_test(name, move || {
            let missing = peers::missing(peers);
            if !missing.is_empty() {
                let why = peers::describe(&missing);
                if std::env::var("MURK_REQUIRE_PEERS").as_deref() == Ok("1") {
                    return Err(format!("required peer missing: {why}").into());
                }
                peers::record_skip(&missing);
                return Ok(Completion::ignored_with(format!("skipped: {why}")));
            }
            // A thread named as the test, as libtest does, so that a panic's
            // message names the test it belongs to.
            let start = Instant::now();
            let done = std::thread::Builder::new()
                .name(thread.clone())
                .spawn(move || peers::with_declared(peers, run))
                .unwrap()
                .join();
            TIMES
                .lock()
                .unwrap()
                .push((start.elapsed().as_secs_f64(), thread));
            done.map(|()| Completion::Completed).map_err(|e| {
                let msg = e
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| e.downcast_ref::<&str>().copied())
                    .unwrap_or("(no message)");
                Failed::from(format!("test panicked: {msg}"))
            })
        })
        .with_ignored_flag(ignored)
    }
}

/// Wall time of each test run, for `MURK_TEST_TIMES=N` (CI's budget).
static TIMES: Mutex<Vec<(f64, String)>> = Mutex::new(Vec::new());

/// Runs the modules' tests as libtest would, then prints the skip summary
/// (and, with `MURK_TEST_TIMES=N`, the N slowest tests: where CI time goes).
pub fn main(modules: &[fn() -> Vec<Test>]) {
    let args = Arguments::from_args();
    let mut tests: Vec<Test> = modules.iter().flat_map(|m| m()).collect();
    tests.extend(self::tests());
    let mut names: Vec<&str> = tests.iter().map(|t| t.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        panic!("test {} is registered twice", w[0]);
    }
    let conclusion = libtest_mimic::run(&args, tests.into_iter().map(Test::trial).collect());
    if let Some(summary) = peers::skip_summary() {
        println!("{summary}\n");
    }
    if let Some(n) = std::env::var("MURK_TEST_TIMES")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        let mut t = std::mem::take(&mut *TIMES.lock().unwrap());
        t.sort_by(|a, b| b.0.total_cmp(&a.0));
        let total: f64 = t.iter().map(|x| x.0).sum();
        println!("slowest tests (of {total:.1} s in all, wall per test):");
        for (secs, name) in t.iter().take(n) {
            println!("  {secs:7.2} s  {name}");
        }
    }
    conclusion.exit();
}

fn tests() -> Vec<Test> {
    vec![trial!(sources_hold_no_libtest_attributes)]
}

/// `#[test]` and `#[ignore]` do nothing in this harness (a function so marked
/// is compiled out, unregistered and unseen), so none may remain.
fn sources_hold_no_libtest_attributes() {
    fn walk(dir: &Path, bad: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, bad);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let text = std::fs::read_to_string(&p).unwrap();
                for (i, line) in text.lines().enumerate() {
                    let l = line.trim_start();
                    if l.starts_with("#[test]") || l.starts_with("#[ignore") {
                        bad.push(format!("{}:{}: {l}", p.display(), i + 1));
                    }
                }
            }
        }
    }
    let mut bad = Vec::new();
    walk(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/it"),
        &mut bad,
    );
    assert!(
        bad.is_empty(),
        "register tests in the module's tests() instead:\n{}",
        bad.join("\n")
    );
}
