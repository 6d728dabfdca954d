//! `rigidseg segment anim.abc`: the USD flags `--prim` and `--all-meshes` choose Alembic meshes
//! too; the mesh comes from the archive (a `--mesh` must agree with its faces, and gives the rest
//! pose).

use crate::error::{Error, Result};
use crate::pipeline::{self, SegmentOptions};
use crate::source::alembic::AlembicFile;
use crate::source::open::{self, Format};
use crate::source::InputOptions;
use crate::usd::{self, MeshResult, Skipped, UsdRun};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Whether `inputs` is one Alembic archive (by `--format abc` or its content).
pub fn applies(inputs: &[PathBuf], input: &InputOptions) -> Result<bool> {
    match (inputs, input.format) {
        ([_], Some(f)) => Ok(f == Format::Abc),
        // A stage (by its name) goes to the USD reader, which opens it with usd-core.
        ([one], None) if super::usd::is_stage(one) => Ok(false),
        ([one], None) if one.exists() => Ok(open::sniff(one)? == Some(Format::Abc)),
        _ => Ok(false),
    }
}

/// report.json's note when the archive's first sample is the rest pose: a clip that leaves joints
/// still shows them only against a pose where they differ, such as the bind pose.
const REST_IS_FIRST_SAMPLE: &str =
    "rest pose: the archive's first sample (give the bind pose with --mesh REST.obj if the clip leaves joints still)";

/// Segments the chosen mesh (or every animated one) of the archive; with `--all-meshes`, meshes
/// not animated or whose topology changes are skipped (an error when none is left).
pub fn run(
    archive: &Path,
    usd_args: &super::usd::UsdArgs,
    input: &InputOptions,
    mesh: Option<&Path>,
    opts: &SegmentOptions,
) -> Result<UsdRun> {
    if usd_args.dump.is_some() {
        return Err(Error::file(
            archive,
            "--dump is for USD stages; an Alembic archive is read directly: drop --dump",
        ));
    }
    if usd_args.usd_out.is_some() {
        return Err(Error::file(
            archive,
            "--usd-out writes a layer over a USD stage, and this is an Alembic archive: segment it without --usd-out (the labels go to OUTDIR's .npy files), or export the scene as USD (bpy.ops.wm.usd_export) and segment that stage with --usd-out",
        ));
    }
    if usd_args.together {
        return together(archive, input, mesh, opts);
    }
    let mut input = input.clone();
    match (&usd_args.prim, &input.object) {
        (Some(p), Some(o)) if p != o => {
            return Err(Error::msg(format!(
                "--prim {p} and --object {o} name different meshes; give one"
            )))
        }
        (Some(p), _) => input.object = Some(p.clone()),
        _ => {}
    }
    if usd_args.all_meshes && input.object.is_some() {
        return Err(Error::msg(
            "--all-meshes reads every animated mesh; drop --prim/--object",
        ));
    }
    if !usd_args.all_meshes {
        let (own, source) = open::open_mesh_and_frames(&[archive.to_path_buf()], &input, mesh)?;
        let mut run = pipeline::segment(&own, source, opts)?;
        run.stream.notes.push(match mesh {
            Some(m) => format!("rest pose: {}", m.display()),
            None => REST_IS_FIRST_SAMPLE.to_string(),
        });
        return Ok(UsdRun {
            results: vec![MeshResult {
                prim: input.object.unwrap_or_default(),
                mesh: own,
                run,
                subdir: PathBuf::new(),
                usd: serde_json::Value::Null,
                alembic: serde_json::Value::Null,
            }],
            skipped: Vec::new(),
        });
    }
    if mesh.is_some() {
        return Err(Error::msg(
            "--mesh names one mesh; --all-meshes takes each mesh from the archive",
        ));
    }
    let file = Arc::new(AlembicFile::open(archive)?);
    let animated: Vec<_> = file.animated().into_iter().cloned().collect();
    if animated.is_empty() {
        file.choose(None)?; // the "no animated mesh" message
    }
    // As for a USD stage: static meshes, and meshes whose faces change, are listed, not read.
    let mut skipped: Vec<Skipped> = file
        .meshes
        .iter()
        .filter(|m| !m.is_animated())
        .map(|m| Skipped {
            prim: m.path.clone(),
            why: "not animated (its points have one sample)".to_string(),
        })
        .collect();
    let mut results = Vec::new();
    for m in &animated {
        let segmented = file.open_mesh(m).and_then(|(own, source)| {
            let run = pipeline::segment(&own, Box::new(source), opts)?;
            Ok((own, run))
        });
        let (own, mut run) = match segmented {
            Ok(r) => r,
            Err(e) => match e.topology_change() {
                Some(why) => {
                    skipped.push(Skipped {
                        prim: m.path.clone(),
                        why: why.to_string(),
                    });
                    continue;
                }
                None => return Err(e),
            },
        };
        run.stream.notes.push(REST_IS_FIRST_SAMPLE.to_string());
        results.push(MeshResult {
            prim: m.path.clone(),
            mesh: own,
            run,
            subdir: usd::prim_dir(&m.path),
            usd: serde_json::Value::Null,
            alembic: serde_json::Value::Null,
        });
    }
    if results.is_empty() {
        let why: Vec<String> = skipped
            .iter()
            .filter(|s| !s.why.starts_with("not animated"))
            .map(|s| format!("{}: {}", s.prim, s.why))
            .collect();
        return Err(Error::file(
            archive,
            format!("no mesh left to segment: {}", why.join("; ")),
        ));
    }
    Ok(UsdRun { results, skipped })
}

/// `--together`: every moving mesh of the archive as one, in world space; report.json's
/// `alembic.members` says where each mesh's points and faces lie in the labels.
fn together(
    archive: &Path,
    input: &InputOptions,
    mesh: Option<&Path>,
    opts: &SegmentOptions,
) -> Result<UsdRun> {
    if input.object.is_some() {
        return Err(Error::msg(
            "--together reads every moving mesh of the archive: drop --prim/--object",
        ));
    }
    let file = Arc::new(AlembicFile::open(archive)?);
    let mut together = file.open_together()?;
    // A rest pose given (the bind pose, say, as OBJ) must have the faces of the meshes together.
    together.mesh = open::with_rest_given(together.mesh, mesh, &InputOptions::default(), || {
        format!("the moving meshes of {} together", archive.display())
    })?;
    let note = match mesh {
        Some(m) => format!("rest pose: {}", m.display()),
        None => "rest pose: the first frame of the meshes together (give the bind pose with --mesh REST.obj if the clip leaves joints still)".to_string(),
    };
    let mut run = pipeline::segment(&together.mesh, Box::new(together.source), opts)?;
    run.stream.notes.push(note);
    let members: Vec<_> = together
        .members
        .iter()
        .map(|m| {
            serde_json::json!({
                "object": m.path,
                "first_point": m.first_point,
                "points": m.points,
                "first_face": m.first_face,
                "faces": m.faces,
            })
        })
        .collect();
    let prim = common_ancestor(together.members.iter().map(|m| m.path.as_str()));
    Ok(UsdRun {
        results: vec![MeshResult {
            prim,
            mesh: together.mesh,
            run,
            subdir: PathBuf::new(),
            usd: serde_json::Value::Null,
            alembic: serde_json::json!({ "members": members }),
        }],
        skipped: together
            .skipped
            .into_iter()
            .map(|(prim, why)| Skipped { prim, why })
            .collect(),
    })
}

/// The longest path every one of `paths` lies under ("/" when they share none).
fn common_ancestor<'a>(mut paths: impl Iterator<Item = &'a str>) -> String {
    let Some(first) = paths.next() else {
        return "/".into();
    };
    let mut common: Vec<&str> = first.split('/').filter(|s| !s.is_empty()).collect();
    let mut several = false;
    for p in paths {
        several = true;
        let parts: Vec<&str> = p.split('/').filter(|s| !s.is_empty()).collect();
        let same = common
            .iter()
            .zip(&parts)
            .take_while(|(a, b)| a == b)
            .count();
        common.truncate(same);
    }
    if !several {
        return first.to_string();
    }
    format!("/{}", common.join("/"))
}
