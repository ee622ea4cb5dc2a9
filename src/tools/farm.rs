//! Farm rendering: the bucket a `--tile I/N` task renders, and the job
//! descriptions `murk farm` writes for existing schedulers (Open Job
//! Description, Slurm, Kubernetes). Nothing of a scheduler lives here: each
//! file only says "run N `murk render --tile` tasks, then one `murk merge`".
//!
//! Buckets are row bands: tile `I` of `N` covers every column and rows
//! `[⌊I·H/N⌋, ⌊(I+1)·H/N⌋)`, so band heights differ by at most one row and
//! every tile is a plain data window that `murk merge` can stack.

pub mod frames;

use std::path::{Path, PathBuf};

use serde_json::json;

use crate::error::{Error, Result};
use crate::fs::write_atomic;

/// Tile `i` of `n`, 0-based.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileIndex {
    pub i: u32,
    pub n: u32,
}

impl TileIndex {
    /// Parse `I/N` (0-based `I`).
    pub fn parse(s: &str) -> Result<TileIndex> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| Error::setting("tile", format!("expected I/N, got {s:?}")))?;
        let i = parse_u32("tile", i)?;
        let n = parse_u32("tile", n)?;
        TileIndex::new(i, n)
    }

    pub fn new(i: u32, n: u32) -> Result<TileIndex> {
        if n == 0 {
            return Err(Error::setting("tile", "N must be at least 1"));
        }
        if i >= n {
            return Err(Error::setting(
                "tile",
                format!("index {i} out of range 0..{n} (indices are 0-based)"),
            ));
        }
        Ok(TileIndex { i, n })
    }

    /// The pixel window `[x0, x1, y0, y1]` of this tile of a `w`×`h` frame.
    pub fn window(self, w: u32, h: u32) -> Result<[u32; 4]> {
        if self.n > h {
            return Err(Error::setting(
                "tile",
                format!("{} row bands do not fit a {h}-row image", self.n),
            ));
        }
        let band = |k: u32| (h as u64 * k as u64 / self.n as u64) as u32;
        Ok([0, w, band(self.i), band(self.i + 1)])
    }
}

impl std::fmt::Display for TileIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.i, self.n)
    }
}

fn parse_u32(field: &str, s: &str) -> Result<u32> {
    s.trim()
        .parse::<u32>()
        .map_err(|e| Error::setting(field, format!("{s:?} is not a non-negative integer: {e}")))
}

/// The tile index of `--tile` / `--tile-env`: `I/N` alone, or `N` with the
/// 0-based `I` read from the environment variable `env` (`SLURM_ARRAY_TASK_ID`,
/// `JOB_COMPLETION_INDEX`, a farm's task index).
pub fn tile_from_args(
    tile: &str,
    env: Option<&str>,
    lookup: impl Fn(&str) -> Option<String>,
) -> Result<TileIndex> {
    match env {
        None => TileIndex::parse(tile),
        Some(name) => {
            if tile.contains('/') {
                return Err(Error::setting(
                    "tile",
                    format!("with --tile-env {name}, --tile takes only the count N, got {tile:?}"),
                ));
            }
            let n = parse_u32("tile", tile)?;
            let v = lookup(name).ok_or_else(|| {
                Error::setting(
                    "tile-env",
                    format!("environment variable {name} is not set"),
                )
            })?;
            let i = parse_u32(&format!("tile-env {name}"), &v)?;
            TileIndex::new(i, n)
        }
    }
}

/// Replace `{tile}` in an output path by the tile index.
pub fn tile_path(out: &Path, t: TileIndex) -> PathBuf {
    PathBuf::from(out.to_string_lossy().replace("{tile}", &t.i.to_string()))
}

/// What `murk farm` describes: N render tasks and a merge, all absolute paths.
#[derive(Clone, Debug)]
pub struct FarmJob {
    pub murk: PathBuf,
    pub scene: PathBuf,
    pub tiles: u32,
    pub out_dir: PathBuf,
    pub spp: Option<u32>,
    pub seed: Option<u64>,
    /// Container image of the Kubernetes Jobs.
    pub image: String,
    /// PersistentVolumeClaim mounted at `mount` in the Kubernetes pods.
    pub pvc: String,
    pub mount: PathBuf,
    /// The scene has translucent meshes: one `murk prepass` task runs
    /// first and every render task reuses its file (`--prepass`).
    pub prepass: bool,
    /// `--asset-root` folders every task passes on (absolute).
    pub asset_roots: Vec<PathBuf>,
    /// A sequence: one task per chunk of frames (`frames.rs`) instead of
    /// `tiles` row bands of one frame.
    pub frames: Option<frames::FrameChunks>,
}

impl FarmJob {
    fn asset_root_args(&self, a: &mut Vec<String>) {
        for r in &self.asset_roots {
            a.extend(["--asset-root".into(), s(r)]);
        }
    }

    /// Job name: the scene's stem as a DNS label (Kubernetes' rule, fine elsewhere).
    pub fn name(&self) -> String {
        let stem = self
            .scene
            .file_stem()
            .map(|s| s.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        let mut s: String = stem
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .collect();
        s.truncate(40);
        format!("murk-{}", s.trim_matches('-'))
    }

    pub fn tile_file(&self, i: u32) -> PathBuf {
        self.out_dir.join(format!("tile_{i}.exr"))
    }

    pub fn merged_file(&self) -> PathBuf {
        self.out_dir.join("full.exr")
    }

    pub fn prepass_file(&self) -> PathBuf {
        self.out_dir.join("prepass.irr")
    }

    /// `murk prepass` arguments after the binary (same seed as the renders).
    fn prepass_args(&self) -> Vec<String> {
        let mut a = vec!["prepass".into(), s(&self.scene)];
        self.asset_root_args(&mut a);
        if let Some(seed) = self.seed {
            a.extend(["--seed".into(), seed.to_string()]);
        }
        a.extend(["-o".into(), s(&self.prepass_file())]);
        a
    }

    /// `murk render` arguments after the binary, with `tile` and `out` as given.
    fn render_args(&self, tile: &str, env: Option<&str>, out: &str) -> Vec<String> {
        let mut a = vec![
            "render".into(),
            s(&self.scene),
            "--tile".into(),
            tile.into(),
        ];
        if let Some(e) = env {
            a.extend(["--tile-env".into(), e.into()]);
        }
        self.asset_root_args(&mut a);
        if let Some(spp) = self.spp {
            a.extend(["--spp".into(), spp.to_string()]);
        }
        if let Some(seed) = self.seed {
            a.extend(["--seed".into(), seed.to_string()]);
        }
        if self.prepass {
            a.extend(["--prepass".into(), s(&self.prepass_file())]);
        }
        a.extend(["-o".into(), out.into()]);
        a
    }

    fn merge_args(&self) -> Vec<String> {
        let mut a = vec!["merge".to_string()];
        a.extend((0..self.tiles).map(|i| s(&self.tile_file(i))));
        a.extend(["-o".into(), s(&self.merged_file())]);
        a
    }
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// POSIX shell quoting: single quotes, `'` as `'\''`.
fn sh(word: &str) -> String {
    if !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-=:{}".contains(c))
    {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

fn sh_line(words: &[String]) -> String {
    words.iter().map(|w| sh(w)).collect::<Vec<_>>().join(" ")
}

/// Open Job Description template (jobtemplate-2023-09, AWS Deadline Cloud's
/// format) as JSON: step `Render` over an INT task parameter `Tile` in
/// `0..N-1`, step `Merge` depending on it.
pub fn openjd_template(job: &FarmJob) -> String {
    let n = job.tiles;
    let out = format!("{}/tile_{{{{Task.Param.Tile}}}}.exr", s(&job.out_dir));
    let tile = format!("{{{{Task.Param.Tile}}}}/{n}");
    let mut t = json!({
        "specificationVersion": "jobtemplate-2023-09",
        "name": job.name(),
        "steps": [
            {
                "name": "Render",
                "parameterSpace": {
                    "taskParameterDefinitions": [
                        {"name": "Tile", "type": "INT", "range": format!("0-{}", n - 1)}
                    ]
                },
                "script": {"actions": {"onRun": {
                    "command": s(&job.murk),
                    "args": job.render_args(&tile, None, &out),
                }}}
            },
            {
                "name": "Merge",
                "dependencies": [{"dependsOn": "Render"}],
                "script": {"actions": {"onRun": {
                    "command": s(&job.murk),
                    "args": job.merge_args(),
                }}}
            }
        ]
    });
    if job.prepass {
        // One pre-pass task first; every render task depends on its file.
        let steps = t["steps"].as_array_mut().expect("steps");
        steps[0]["dependencies"] = json!([{"dependsOn": "Prepass"}]);
        steps.insert(
            0,
            json!({
                "name": "Prepass",
                "script": {"actions": {"onRun": {
                    "command": s(&job.murk),
                    "args": job.prepass_args(),
                }}}
            }),
        );
    }
    serde_json::to_string_pretty(&t).expect("json of strings") + "\n"
}

/// Slurm: an array job of N tasks (`--array=0-N-1`, I from
/// `SLURM_ARRAY_TASK_ID`) and a merge job (`submit` chains it with
/// `--dependency=afterok`, which waits for every array task).
pub fn slurm_scripts(job: &FarmJob) -> (String, String, String) {
    let name = job.name();
    let logs = s(&job.out_dir.join("logs"));
    let out = s(&job.out_dir.join("tile_{tile}.exr"));
    let mut render_cmd = vec![s(&job.murk)];
    render_cmd.extend(job.render_args(&job.tiles.to_string(), Some("SLURM_ARRAY_TASK_ID"), &out));
    let render = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-render\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --output=\"{logs}/render_%a.log\"\n\
         # One task per row band; murk reads its index from SLURM_ARRAY_TASK_ID.\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        last = job.tiles - 1,
        cmd = sh_line(&render_cmd),
    );
    let mut merge_cmd = vec![s(&job.murk)];
    merge_cmd.extend(job.merge_args());
    let merge = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-merge\n\
         #SBATCH --output=\"{logs}/merge.log\"\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        cmd = sh_line(&merge_cmd),
    );
    let dir = s(&job.out_dir);
    // With a pre-pass, the render array waits for it.
    let (pre, after) = if job.prepass {
        (
            format!(
                "pid=$(sbatch --parsable {})\n",
                sh(&format!("{dir}/prepass.sbatch"))
            ),
            "--dependency=afterok:\"${pid%%;*}\" ".to_string(),
        )
    } else {
        (String::new(), String::new())
    };
    let submit = format!(
        "#!/bin/bash\n\
         # Submit the render array, then the merge once every task succeeded.\n\
         set -euo pipefail\n\
         mkdir -p {logs}\n\
         {pre}\
         jid=$(sbatch --parsable {after}{render})\n\
         sbatch --dependency=afterok:\"${{jid%%;*}}\" {merge}\n",
        logs = sh(&logs),
        render = sh(&format!("{dir}/render.sbatch")),
        merge = sh(&format!("{dir}/merge.sbatch")),
    );
    (render, merge, submit)
}

/// Slurm: the single pre-pass job of a scene with translucent meshes.
pub fn slurm_prepass(job: &FarmJob) -> String {
    let mut cmd = vec![s(&job.murk)];
    cmd.extend(job.prepass_args());
    format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-prepass\n\
         #SBATCH --output=\"{logs}/prepass.log\"\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        name = job.name(),
        logs = s(&job.out_dir.join("logs")),
        cmd = sh_line(&cmd),
    )
}

/// Kubernetes: an Indexed Job (`completionMode: Indexed`, I from
/// `JOB_COMPLETION_INDEX`), a plain merge Job and, for translucent scenes, a
/// pre-pass Job, all mounting the PVC that holds the scene and the output.
pub fn k8s_jobs(job: &FarmJob) -> (String, String, Option<String>) {
    let name = job.name();
    let out = s(&job.out_dir.join("tile_{tile}.exr"));
    let volume = |cmd: Vec<String>| pod_spec(job, cmd);
    let mut render_cmd = vec!["murk".to_string()];
    render_cmd.extend(job.render_args(&job.tiles.to_string(), Some("JOB_COMPLETION_INDEX"), &out));
    let render = json!({
        "apiVersion": "batch/v1",
        "kind": "Job",
        "metadata": {"name": format!("{name}-render")},
        "spec": {
            "completionMode": "Indexed",
            "completions": job.tiles,
            "parallelism": job.tiles,
            "backoffLimitPerIndex": 2,
            "template": {"spec": volume(render_cmd)},
        }
    });
    let mut merge_cmd = vec!["murk".to_string()];
    merge_cmd.extend(job.merge_args());
    let merge = json!({
        "apiVersion": "batch/v1",
        "kind": "Job",
        "metadata": {"name": format!("{name}-merge")},
        "spec": {"backoffLimit": 2, "template": {"spec": volume(merge_cmd)}},
    });
    let prepass = job.prepass.then(|| {
        let mut cmd = vec!["murk".to_string()];
        cmd.extend(job.prepass_args());
        json!({
            "apiVersion": "batch/v1",
            "kind": "Job",
            "metadata": {"name": format!("{name}-prepass")},
            "spec": {"backoffLimit": 2, "template": {"spec": volume(cmd)}},
        })
    });
    // JSON is YAML: kubectl takes these as .yaml files.
    let yaml = |v: &serde_json::Value| serde_json::to_string_pretty(v).expect("json") + "\n";
    (yaml(&render), yaml(&merge), prepass.as_ref().map(yaml))
}

/// A pod running `cmd` in the job's image with the PVC mounted.
fn pod_spec(job: &FarmJob, cmd: Vec<String>) -> serde_json::Value {
    json!({
        "restartPolicy": "Never",
        "containers": [{
            "name": "murk",
            "image": job.image,
            "command": cmd,
            "volumeMounts": [{"name": "data", "mountPath": s(&job.mount)}],
        }],
        "volumes": [{"name": "data", "persistentVolumeClaim": {"claimName": job.pvc}}],
    })
}

/// Shell lines waiting for a Job to complete; they stop with an error if it
/// failed past its retries.
fn k8s_wait(job_name: &str) -> String {
    format!(
        "until kubectl wait --for=condition=complete --timeout=30s job/{job_name} 2>/dev/null; do\n\
         \x20 if kubectl wait --for=condition=failed --timeout=1s job/{job_name} 2>/dev/null; then\n\
         \x20   echo \"job/{job_name} failed\" >&2; exit 1\n\
         \x20 fi\n\
         done\n"
    )
}

/// Write every job description into `job.out_dir`; returns the files written.
pub fn write_farm(job: &FarmJob) -> Result<Vec<PathBuf>> {
    if job.frames.is_none() && job.tiles == 0 {
        return Err(Error::setting("tiles", "must be at least 1"));
    }
    // #SBATCH lines are parsed by sbatch, not a shell: paths go in double
    // quotes there, so they may not hold one (or a line break).
    if s(&job.out_dir).contains(['"', '\n', '\r']) {
        return Err(Error::setting(
            "out-dir",
            format!("{:?} holds a double quote or line break", job.out_dir),
        ));
    }
    if job.out_dir.exists() && !job.out_dir.is_dir() {
        return Err(Error::invalid(
            &job.out_dir,
            "out-dir",
            "is a file, not a folder",
        ));
    }
    std::fs::create_dir_all(&job.out_dir).map_err(|e| Error::io(&job.out_dir, e))?;
    if let Some(fc) = &job.frames {
        return frames::write(job, fc);
    }
    let (render, merge, submit) = slurm_scripts(job);
    let (k_render, k_merge, k_prepass) = k8s_jobs(job);
    let name = job.name();
    let wait = k8s_wait;
    let dir = sh(&s(&job.out_dir));
    let pre = if job.prepass {
        format!(
            "kubectl apply -f {dir}/k8s-prepass.yaml\n{}",
            wait(&format!("{name}-prepass"))
        )
    } else {
        String::new()
    };
    let k_submit = format!(
        "#!/bin/bash\n\
         # Run the Indexed Job (after the pre-pass Job, if any), wait until every\n\
         # index completed, then merge.\n\
         set -euo pipefail\n\
         {pre}\
         kubectl apply -f {dir}/k8s-render.yaml\n\
         {render_wait}\
         kubectl apply -f {dir}/k8s-merge.yaml\n",
        render_wait = wait(&format!("{name}-render")),
    );
    let mut files = vec![
        ("job.template.json", openjd_template(job)),
        ("render.sbatch", render),
        ("merge.sbatch", merge),
        ("submit-slurm.sh", submit),
        ("k8s-render.yaml", k_render),
        ("k8s-merge.yaml", k_merge),
        ("submit-k8s.sh", k_submit),
    ];
    if let Some(k) = k_prepass {
        files.push(("prepass.sbatch", slurm_prepass(job)));
        files.push(("k8s-prepass.yaml", k));
    }
    write_files(job, files)
}

/// Write `(name, text)` files into `job.out_dir`, scripts executable;
/// returns their paths.
fn write_files(job: &FarmJob, files: Vec<(&str, String)>) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (f, text) in files {
        let p = job.out_dir.join(f);
        write_atomic(&p, text.as_bytes())?;
        if f.ends_with(".sh") || f.ends_with(".sbatch") {
            set_executable(&p)?;
        }
        written.push(p);
    }
    Ok(written)
}

#[cfg(unix)]
fn set_executable(p: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).map_err(|e| Error::io(p, e))
}

#[cfg(not(unix))]
fn set_executable(_: &Path) -> Result<()> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_partition_the_rows() {
        for (h, n) in [(17u32, 4u32), (17, 7), (64, 1), (5, 5), (100, 3)] {
            let mut next = 0;
            for i in 0..n {
                let w = TileIndex::new(i, n).unwrap().window(9, h).unwrap();
                assert_eq!((w[0], w[1], w[2]), (0, 9, next));
                assert!(w[3] > w[2] && w[3] - w[2] <= h / n + 1);
                next = w[3];
            }
            assert_eq!(next, h);
        }
        assert!(TileIndex::new(0, 6).unwrap().window(9, 5).is_err());
    }

    #[test]
    fn tile_arguments_parse_or_name_the_problem() {
        let none = |_: &str| None;
        assert_eq!(
            tile_from_args("3/8", None, none).unwrap(),
            TileIndex { i: 3, n: 8 }
        );
        let env = |k: &str| (k == "SLURM_ARRAY_TASK_ID").then(|| "5".to_string());
        assert_eq!(
            tile_from_args("8", Some("SLURM_ARRAY_TASK_ID"), env).unwrap(),
            TileIndex { i: 5, n: 8 }
        );
        for (t, e, msg) in [
            ("8/8", None, "out of range"),
            ("x/8", None, "non-negative"),
            ("3", None, "I/N"),
            ("0/0", None, "at least 1"),
            ("2/8", Some("SLURM_ARRAY_TASK_ID"), "only the count"),
            ("8", Some("UNSET_VAR"), "UNSET_VAR is not set"),
        ] {
            let err = tile_from_args(t, e, env).unwrap_err().to_string();
            assert!(err.contains(msg), "{t}: {err}");
        }
        let bad = |_: &str| Some("-1".to_string());
        assert!(tile_from_args("8", Some("I"), bad).is_err());
        assert_eq!(
            tile_path(Path::new("/o/t_{tile}.exr"), TileIndex { i: 4, n: 9 }),
            PathBuf::from("/o/t_4.exr")
        );
    }

    #[test]
    fn shell_words_are_quoted() {
        assert_eq!(sh("/a/b_{tile}.exr"), "/a/b_{tile}.exr");
        assert_eq!(sh("a b"), "'a b'");
        assert_eq!(sh("it's"), r"'it'\''s'");
        assert_eq!(sh(""), "''");
    }
}
