//! `meshgaze sample`: a recording cast against a mesh, per-face hits out.

use std::path::Path;

use anyhow::Result;
use meshgaze_export::write_json;
use meshgaze_pipeline::records::{Provenance, SessionEntry, SessionRecord};
use meshgaze_pipeline::run::{file_hash, sample_into};
use meshgaze_sampling::{SamplingParams, SamplingSummary};

use meshgaze_pipeline::inputs::open_mesh;
use meshgaze_pipeline::Inputs;

use crate::args::SampleArgs as Args;
use crate::progress::{Bars, Stages};

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let mut stages = Stages::start();
    args.sampling.check_for(args.strategy.into())?;
    let params = args.sampling.params(args.strategy.into())?;
    let session = args.gaze_format.stimulus.is_none() && args.mesh.mesh.is_none();
    // With --mesh, the mesh is opened while the recording is read and hashed.
    let start = std::time::Instant::now();
    let ((parts, hash), mesh) = rayon::join(
        || (args.parts(session), file_hash(&args.gaze)),
        || {
            let load = args.mesh.load.options();
            (args.mesh.mesh.as_ref()).map(|p| open_mesh(p, &load, &Bars::default()))
        },
    );
    let (parts, load_s) = parts?;
    let mut mesh = mesh.transpose()?;
    let out = args.out.open()?;
    if !session {
        let mut rays_per_s = 0.0;
        for part in parts {
            let mesh_path = part.mesh.clone();
            let inputs = match mesh.take() {
                Some(prepared) => part.with_mesh(prepared, crate::args::secs(start)),
                None => args.open(part, load_s)?,
            };
            let dir = out.path();
            rays_per_s =
                sample_part(&args, &params, inputs, &mesh_path, dir, &hash, &mut stages)?.1;
        }
        let dir = out.commit()?;
        println!(
            "{:.2} M rays/s; wrote {}; {}",
            rays_per_s / 1e6,
            dir.display(),
            stages.summary()
        );
        return Ok(());
    }
    // === One folder per stimulus
    let mut entries = Vec::new();
    let mut load_s = load_s;
    let mut samples_without_stimulus = 0;
    for part in parts {
        let Some(name) = part.stimulus.clone() else {
            continue;
        };
        println!("== stimulus {name}");
        samples_without_stimulus = part.without_stimulus;
        let mesh = part.mesh.clone();
        let samples = part.recording.samples.len();
        let dir = out.path().join(&name);
        std::fs::create_dir_all(&dir)?;
        let inputs = args.open(part, load_s)?;
        let (summary, rays_per_s) =
            sample_part(&args, &params, inputs, &mesh, &dir, &hash, &mut stages)?;
        println!("{:.2} M rays/s", rays_per_s / 1e6);
        load_s = 0.0;
        entries.push(SessionEntry::new(&name, &mesh, samples, &summary));
    }
    if samples_without_stimulus > 0 {
        println!("{samples_without_stimulus} samples show no stimulus and were not cast");
    }
    let record = SessionRecord {
        provenance: Provenance::now(),
        gaze: &args.gaze,
        scene: args.scene.as_deref(),
        samples_without_stimulus,
        stimuli: &entries,
    };
    write_json(&out.path().join("session.json"), &record)?;
    let dir = out.commit()?;
    println!(
        "wrote {} ({} stimuli); {}",
        dir.display(),
        entries.len(),
        stages.summary()
    );
    Ok(())
}

/// Casts one part of the recording (its inputs, its mesh from `mesh_path`) into `dir`
/// (staged), adding its stages; returns its sampling summary and casting speed (rays/s).
fn sample_part(
    args: &Args,
    params: &SamplingParams,
    mut inputs: Inputs,
    mesh_path: &Path,
    dir: &Path,
    recording_hash: &Option<String>,
    stages: &mut Stages,
) -> Result<(SamplingSummary, f64)> {
    crate::print::fixations(&mut inputs, &args.fixations)?;
    let strict = args.gaze_format.strict;
    let sources = args.sources(mesh_path, recording_hash);
    let run = sample_into(dir, &inputs, params, &sources, &Bars::default(), &mut |s| {
        crate::print::cast(s, strict)
    })?;
    for (name, s) in [
        ("load", inputs.load_s),
        ("BVH", run.bvh_s),
        ("casting", run.cast_s),
        ("visibility", run.visibility_s),
        ("writing", run.write_s),
    ] {
        stages.add(name, s);
    }
    Ok((run.summary, run.rays_per_s))
}
