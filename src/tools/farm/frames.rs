//! `murk farm SCENE --frames A-B --chunk N`: one render task per chunk of N
//! frames (`murk render --frames`), each frame its own file; no merge and
//! no shared pre-pass (each frame lights its own). OpenJD tasks take their
//! chunk as a STRING task parameter (`1001-1010`, shown as the task's
//! name); Slurm array tasks and Kubernetes indices pass their 0-based index
//! through `--chunk N --chunk-env VAR`.

use std::path::PathBuf;

use serde_json::json;

use super::{s, sh, sh_line, FarmJob};
use crate::error::Result;
use crate::sequence::FrameRange;

/// A sequence job: the range and the frames per task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameChunks {
    pub range: FrameRange,
    pub chunk: u64,
}

impl FrameChunks {
    pub fn count(&self) -> u64 {
        self.range.len().div_ceil(self.chunk.max(1))
    }
}

impl FarmJob {
    /// `out_dir/<scene stem>.####.exr`.
    pub fn frame_pattern(&self) -> PathBuf {
        let stem = self
            .scene
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "frame".into());
        self.out_dir.join(format!("{stem}.####.exr"))
    }

    /// `murk render` of a chunk: `frames` as given (OpenJD's parameter),
    /// or the whole range with `--chunk N --chunk-env VAR`.
    fn chunk_args(&self, fc: &FrameChunks, frames: &str, env: Option<&str>) -> Vec<String> {
        let mut a = vec![
            "render".into(),
            s(&self.scene),
            "--frames".into(),
            frames.into(),
        ];
        if let Some(e) = env {
            a.extend([
                "--chunk".into(),
                fc.chunk.to_string(),
                "--chunk-env".into(),
                e.into(),
            ]);
        }
        self.asset_root_args(&mut a);
        if let Some(spp) = self.spp {
            a.extend(["--spp".into(), spp.to_string()]);
        }
        if let Some(seed) = self.seed {
            a.extend(["--seed".into(), seed.to_string()]);
        }
        a.extend(["-o".into(), s(&self.frame_pattern())]);
        a
    }
}

/// Open Job Description: step `Render` over a STRING task parameter
/// `Frames` listing the chunks.
pub fn openjd_template(job: &FarmJob, fc: &FrameChunks) -> String {
    let chunks: Vec<String> = fc
        .range
        .chunks(fc.chunk)
        .iter()
        .map(|c| c.to_string())
        .collect();
    let t = json!({
        "specificationVersion": "jobtemplate-2023-09",
        "name": job.name(),
        "steps": [{
            "name": "Render",
            "parameterSpace": {
                "taskParameterDefinitions": [
                    {"name": "Frames", "type": "STRING", "range": chunks}
                ]
            },
            "script": {"actions": {"onRun": {
                "command": s(&job.murk),
                "args": job.chunk_args(fc, "{{Task.Param.Frames}}", None),
            }}}
        }]
    });
    serde_json::to_string_pretty(&t).expect("json of strings") + "\n"
}

/// Slurm: an array of one task per chunk and the script that submits it.
pub fn slurm_scripts(job: &FarmJob, fc: &FrameChunks) -> (String, String) {
    let logs = s(&job.out_dir.join("logs"));
    let mut cmd = vec![s(&job.murk)];
    cmd.extend(job.chunk_args(fc, &fc.range.to_string(), Some("SLURM_ARRAY_TASK_ID")));
    let render = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-render\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --output=\"{logs}/render_%a.log\"\n\
         # One task per chunk of {chunk} frames; murk reads its index from SLURM_ARRAY_TASK_ID.\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        name = job.name(),
        last = fc.count() - 1,
        chunk = fc.chunk,
        cmd = sh_line(&cmd),
    );
    let submit = format!(
        "#!/bin/bash\n\
         # Submit the render array (each task writes its frames).\n\
         set -euo pipefail\n\
         mkdir -p {logs}\n\
         sbatch {render}\n",
        logs = sh(&logs),
        render = sh(&format!("{}/render.sbatch", s(&job.out_dir))),
    );
    (render, submit)
}

/// Kubernetes: an Indexed Job of one index per chunk.
pub fn k8s_job(job: &FarmJob, fc: &FrameChunks) -> String {
    let mut cmd = vec!["murk".to_string()];
    cmd.extend(job.chunk_args(fc, &fc.range.to_string(), Some("JOB_COMPLETION_INDEX")));
    let n = fc.count();
    let j = json!({
        "apiVersion": "batch/v1",
        "kind": "Job",
        "metadata": {"name": format!("{}-render", job.name())},
        "spec": {
            "completionMode": "Indexed",
            "completions": n,
            "parallelism": n,
            "backoffLimitPerIndex": 2,
            "template": {"spec": super::pod_spec(job, cmd)},
        }
    });
    serde_json::to_string_pretty(&j).expect("json") + "\n"
}

/// Write a sequence job's files into `job.out_dir`; returns them.
pub fn write(job: &FarmJob, fc: &FrameChunks) -> Result<Vec<PathBuf>> {
    let (render, submit) = slurm_scripts(job, fc);
    let name = job.name();
    let dir = sh(&s(&job.out_dir));
    let k_submit = format!(
        "#!/bin/bash\n\
         # Run the Indexed Job and wait until every index completed.\n\
         set -euo pipefail\n\
         kubectl apply -f {dir}/k8s-render.yaml\n\
         {wait}",
        wait = super::k8s_wait(&format!("{name}-render")),
    );
    let files = vec![
        ("job.template.json", openjd_template(job, fc)),
        ("render.sbatch", render),
        ("submit-slurm.sh", submit),
        ("k8s-render.yaml", k8s_job(job, fc)),
        ("submit-k8s.sh", k_submit),
    ];
    super::write_files(job, files)
}
