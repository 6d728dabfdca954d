//! Which reader a file needs: by `--format`, else by its content (magic numbers, header and size).
//!
//! To add a format: a [`Format`] variant, its name in [`Format::NAMES`], a line in [`detect`]
//! and an arm in [`open_inputs_with`].

use super::alembic::{ogawa, AlembicFile};
use super::mdd::{self, Mdd};
use super::pc2::{self, Pc2};
use super::vat::{self, Vat, VatOptions};
use super::{FrameSource, ObjSequence};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Obj,
    Pc2,
    Mdd,
    Exr,
    Abc,
}

impl Format {
    pub const NAMES: &'static [(&'static str, Format)] = &[
        ("obj", Format::Obj),
        ("pc2", Format::Pc2),
        ("mdd", Format::Mdd),
        ("exr", Format::Exr),
        ("abc", Format::Abc),
    ];

    /// The name `--format` takes and the report shows.
    pub fn name(self) -> &'static str {
        Format::NAMES
            .iter()
            .find(|(_, f)| *f == self)
            .map_or("?", |(n, _)| n)
    }

    /// The format as a message names it, with its article ("an Alembic").
    fn described(self) -> &'static str {
        match self {
            Format::Obj => "an OBJ",
            Format::Pc2 => "a PC2",
            Format::Mdd => "an MDD",
            Format::Exr => "an OpenEXR vertex-texture",
            Format::Abc => "an Alembic",
        }
    }

    pub fn parse(name: &str) -> Result<Format> {
        let lower = name.to_ascii_lowercase();
        Format::NAMES
            .iter()
            .find(|(n, _)| *n == lower)
            .map(|&(_, f)| f)
            .ok_or_else(|| {
                let names: Vec<&str> = Format::NAMES.iter().map(|(n, _)| *n).collect();
                Error::msg(format!(
                    "--format {name}: unknown format; use one of {}",
                    names.join(", ")
                ))
            })
    }
}

/// How to open the inputs: the format (None: detect), the EXR texture layout and the Alembic
/// mesh to read (None: the only animated one).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputOptions {
    pub format: Option<Format>,
    pub vat: VatOptions,
    pub object: Option<String>,
    /// Alembic: every moving mesh of the archive as one, in world space (`--together`).
    pub together: bool,
    /// The mesh's faces: OBJ poses that have face records must have these.
    pub faces: Option<std::sync::Arc<crate::io::obj::Faces>>,
}

/// Tells the format from the first bytes of a file and its size; None if nothing fits.
pub fn detect(head: &[u8], size: u64) -> Option<Format> {
    if head.starts_with(pc2::MAGIC) {
        return Some(Format::Pc2);
    }
    if head.starts_with(&vat::MAGIC) {
        return Some(Format::Exr);
    }
    if head.starts_with(ogawa::MAGIC) {
        return Some(Format::Abc);
    }
    // MDD has no magic: its header must predict the file size exactly.
    if let Some((_, _, plain, with_rest)) = mdd::header_sizes(head) {
        if size == plain || size == with_rest {
            return Some(Format::Mdd);
        }
    }
    if looks_like_obj(head) {
        return Some(Format::Obj);
    }
    None
}

/// Text whose first record is one an OBJ file starts with.
fn looks_like_obj(head: &[u8]) -> bool {
    if head.contains(&0) {
        return false;
    }
    let text = String::from_utf8_lossy(head);
    let first = text.lines().map(str::trim).find(|l| !l.is_empty());
    first.is_some_and(|l| {
        let word = l.split_whitespace().next().unwrap_or("");
        l.starts_with('#')
            || [
                "v", "vn", "vt", "f", "o", "g", "s", "mtllib", "usemtl", "l", "p",
            ]
            .contains(&word)
    })
}

/// Formats rigidseg does not read but recognises by magic, with what to do instead: the file
/// would otherwise be parsed as OBJ and fail deep inside. (Alembic is read natively.)
pub fn foreign_format(head: &[u8]) -> Option<String> {
    let via_usd = |import: &str, ext: &str| {
        format!(
            "re-export it as USD and segment that: blender -b --python-expr \"import bpy; bpy.ops.wm.read_factory_settings(use_empty=True); bpy.ops.{import}(filepath='IN.{ext}'); bpy.ops.wm.usd_export(filepath='OUT.usdc', export_animation=True)\" && rigidseg segment OUT.usdc --prim /PATH/TO/MESH -o OUT (or export a PC2/MDD cache with the rest mesh as OBJ)"
        )
    };
    let text_start = |prefix: &[u8]| {
        let t = head.strip_prefix(b"\xef\xbb\xbf").unwrap_or(head);
        let t = &t[t
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(t.len())..];
        t.starts_with(prefix)
    };
    let what = if let Some(kind) = usd_kind(head) {
        format!(
            "a USD stage ({kind}), not an OBJ or animation cache; {}",
            USD_HINT
        )
    } else if head.starts_with(b"glTF") {
        format!(
            "a binary glTF (.glb) file, not an animation cache; {}",
            via_usd("import_scene.gltf", "glb")
        )
    } else if text_start(b"{") && head.windows(7).any(|w| w == b"\"asset\"") {
        format!(
            "a glTF (.gltf) file, not an animation cache; {}",
            via_usd("import_scene.gltf", "gltf")
        )
    } else if head.starts_with(b"Kaydara FBX Binary") || text_start(b"; FBX") {
        format!(
            "an FBX file, not an animation cache; {}",
            via_usd("import_scene.fbx", "fbx")
        )
    } else {
        return None;
    };
    Some(what)
}

/// What to do with a USD stage given where OBJ poses or a cache go (map, reduce, farm, --mesh).
pub const USD_HINT: &str = "only `rigidseg segment` and `rigidseg motion` read stages, named .usd, .usda, .usdc or .usdz (`rigidseg segment STAGE --prim PATH -o OUT`); to split its frames across a farm, export the mesh as an Alembic cache (bpy.ops.wm.alembic_export) and give that to map, reduce and farm";

/// What kind of USD layer `head` starts: crate ("PXR-USDC"), text ("#usda") or a USDZ package
/// (a zip whose first file is a .usd, .usda or .usdc layer); None for anything else.
fn usd_kind(head: &[u8]) -> Option<&'static str> {
    if head.starts_with(b"PXR-USDC") {
        return Some("usdc");
    }
    let t = head.strip_prefix(b"\xef\xbb\xbf").unwrap_or(head);
    if t.starts_with(b"#usda ") || t.starts_with(b"#usda\n") {
        return Some("usda");
    }
    if head.starts_with(b"PK\x03\x04") && head.len() >= 30 {
        let name_len = u16::from_le_bytes([head[26], head[27]]) as usize;
        let name = head.get(30..30 + name_len)?.to_ascii_lowercase();
        if [&b".usd"[..], b".usda", b".usdc"]
            .iter()
            .any(|ext| name.ends_with(ext))
        {
            return Some("usdz");
        }
    }
    None
}

/// An error naming the file if it is a format rigidseg recognises but does not read.
pub fn refuse_foreign(path: &Path) -> Result<()> {
    let mut head = Vec::with_capacity(512);
    if let Ok((file, _)) = crate::io::open_regular(path) {
        let _ = file.take(512).read_to_end(&mut head);
    }
    match foreign_format(&head) {
        Some(what) => Err(Error::file(path, what)),
        None => Ok(()),
    }
}

pub fn sniff(path: &Path) -> Result<Option<Format>> {
    let (mut file, size) = crate::io::open_regular(path)?;
    if size == 0 {
        return Err(Error::file(path, "the file is empty"));
    }
    let mut head = Vec::with_capacity(512);
    file.by_ref()
        .take(512)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, &e))?;
    if head.starts_with(ogawa::HDF5_MAGIC) {
        return Err(Error::file(path, ogawa::hdf5_problem()));
    }
    if let Some(what) = foreign_format(&head) {
        return Err(Error::file(path, what));
    }
    let found = detect(&head, size);
    if found.is_none() && is_abc_name(path) {
        return Err(Error::file(
            path,
            "not an Alembic archive (no Ogawa header)",
        ));
    }
    Ok(found)
}

fn is_abc_name(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("abc"))
}

/// The format of one file: `opts.format`, else detected from its content.
fn format_of(path: &Path, opts: &InputOptions) -> Result<Option<Format>> {
    match opts.format {
        Some(f) => Ok(Some(f)),
        None if path.exists() => sniff(path),
        None => Err(Error::file(path, "no such file")),
    }
}

/// Reads a mesh file given with `--mesh`: OBJ, or the mesh of an Alembic archive
/// (`opts.object`, else its only animated mesh).
pub fn read_mesh_file(path: &Path, opts: &InputOptions) -> Result<Mesh> {
    let format = match opts.format {
        Some(Format::Abc) => Some(Format::Abc),
        _ if path.exists() => sniff(path)?,
        _ => return Err(Error::file(path, "no such file")),
    };
    if format == Some(Format::Abc) {
        if opts.together {
            return Ok(Arc::new(AlembicFile::open(path)?).open_together()?.mesh);
        }
        let file = AlembicFile::open(path)?;
        let m = file.choose(opts.object.as_deref())?;
        return file.mesh(m);
    }
    refuse_foreign(path)?;
    crate::io::obj::read_mesh(path)
}

/// The mesh of a command's inputs: an Alembic archive's own faces (a `--mesh` given as well
/// must agree with them and gives the rest pose, as it does for a cache: a character's bind pose
/// shows the joints a clip leaves still), else `mesh` (OBJ or Alembic), else the first OBJ pose.
pub fn input_mesh(inputs: &[PathBuf], opts: &InputOptions, mesh: Option<&Path>) -> Result<Mesh> {
    let plain = InputOptions {
        format: None,
        ..opts.clone()
    };
    if let [one] = inputs {
        if format_of(one, opts)? == Some(Format::Abc) {
            if opts.together {
                let own = Arc::new(AlembicFile::open(one)?).open_together()?.mesh;
                return with_rest_given(own, mesh, &plain, || {
                    format!("the moving meshes of {} together", one.display())
                });
            }
            let file = AlembicFile::open(one)?;
            let m = file.choose(opts.object.as_deref())?;
            let own = file.mesh(m)?;
            return with_rest_given(own, mesh, &plain, || {
                format!("{} in {}", m.path, one.display())
            });
        }
    }
    let mesh_path = match mesh {
        Some(m) => m.to_path_buf(),
        None => require_obj_for_mesh(inputs, opts)?,
    };
    if let Some(object) = &opts.object {
        if format_of(&mesh_path, &plain)? != Some(Format::Abc) {
            return Err(Error::msg(format!(
                "--object {object} names a mesh in an Alembic archive, but neither the input nor --mesh is one"
            )));
        }
    }
    read_mesh_file(&mesh_path, &plain)
}

/// `own` (an archive's mesh) with the positions of `rest` (`--mesh`, read with `opts`) when one
/// is given, which must have its vertices and faces; `what` names `own` in the error.
pub fn with_rest_given(
    own: Mesh,
    rest: Option<&Path>,
    opts: &InputOptions,
    what: impl Fn() -> String,
) -> Result<Mesh> {
    let Some(path) = rest else {
        return Ok(own);
    };
    let given = read_mesh_file(path, opts)?;
    same_mesh(&own, &given)
        .map_err(|p| Error::file(path, format!("--mesh disagrees with {}: {p}", what())))?;
    Ok(Mesh {
        positions: given.positions,
        ..own
    })
}

/// The mesh ([`input_mesh`]) and the frames of a command's inputs.
pub fn open_mesh_and_frames(
    inputs: &[PathBuf],
    opts: &InputOptions,
    mesh: Option<&Path>,
) -> Result<(Mesh, Box<dyn FrameSource>)> {
    let mesh = input_mesh(inputs, opts, mesh)?;
    let source = open_inputs_with(inputs, &with_faces(opts, &mesh), mesh.vertex_count())?;
    Ok((mesh, source))
}

/// `opts` with the mesh's faces, which OBJ poses that have face records must match.
/// (RIGIDSEG_BENCH_NO_FACE_CHECK: only for measuring the check's cost; README, Reliability.)
pub fn with_faces(opts: &InputOptions, mesh: &Mesh) -> InputOptions {
    let check = std::env::var_os("RIGIDSEG_BENCH_NO_FACE_CHECK").is_none();
    InputOptions {
        faces: check.then(|| {
            std::sync::Arc::new(crate::io::obj::Faces {
                face_starts: mesh.face_starts.clone(),
                face_vertices: mesh.face_vertices.clone(),
            })
        }),
        ..opts.clone()
    }
}

/// Whether two meshes have the same vertices and faces (each face the same cycle of vertices,
/// either way round: Alembic winds faces the other way from most DCCs).
pub fn same_mesh(a: &Mesh, b: &Mesh) -> std::result::Result<(), String> {
    if a.vertex_count() != b.vertex_count() || a.face_count() != b.face_count() {
        return Err(format!(
            "{} vertices and {} faces against {} and {}",
            a.vertex_count(),
            a.face_count(),
            b.vertex_count(),
            b.face_count()
        ));
    }
    for f in 0..a.face_count() {
        let (x, y) = (a.face(f), b.face(f));
        let n = x.len();
        let same_cycle = n == y.len()
            && (0..n).any(|k| {
                (0..n).all(|i| x[i] == y[(i + k) % n]) || (0..n).all(|i| x[i] == y[(k + n - i) % n])
            });
        if !same_cycle {
            return Err(format!("face {f} has other vertices"));
        }
    }
    Ok(())
}

/// The first input as the mesh when no `--mesh` is given: only OBJ poses carry faces.
pub fn require_obj_for_mesh(inputs: &[PathBuf], opts: &InputOptions) -> Result<PathBuf> {
    let first = inputs
        .first()
        .ok_or_else(|| Error::msg("no input files given"))?;
    match format_of(first, opts)? {
        Some(Format::Obj) | None => Ok(first.clone()),
        Some(f) => Err(Error::file(
            first,
            format!(
                "a {} cache holds no faces; give the rest mesh with --mesh REST.obj",
                f.name()
            ),
        )),
    }
}

/// Opens the frame source for `rigidseg segment`'s inputs: several pose OBJ files, or one file
/// of any format (`opts.format`, else detected from its content).
pub fn open_inputs_with(
    inputs: &[PathBuf],
    opts: &InputOptions,
    vertex_count: usize,
) -> Result<Box<dyn FrameSource>> {
    for p in inputs {
        if !p.exists() {
            return Err(Error::file(p, "no such file"));
        }
        refuse_foreign(p)?;
    }
    let format = match (opts.format, inputs) {
        (Some(f), _) => f,
        (None, []) => return Err(Error::msg("no input files given")),
        (None, [one]) => sniff(one)?.ok_or_else(|| {
            Error::file(
                one,
                "cannot tell the format (not PC2, MDD, OpenEXR, Alembic or OBJ); give --format",
            )
        })?,
        (None, several) => {
            for p in several {
                if let Some(f) = sniff(p)?.filter(|&f| f != Format::Obj) {
                    return Err(Error::file(
                        p,
                        format!(
                            "is {} cache; caches are read one file at a time (give one cache, or OBJ poses)",
                            f.described()
                        ),
                    ));
                }
            }
            Format::Obj
        }
    };
    if opts.together && format != Format::Abc {
        return Err(Error::msg(format!(
            "--together reads the meshes of a USD stage or an Alembic archive as one, and this is {} input; drop --together",
            format.described()
        )));
    }
    if format != Format::Obj && inputs.len() != 1 {
        return Err(Error::msg(format!(
            "{} caches are read one file at a time; got {} files",
            format.name(),
            inputs.len()
        )));
    }
    Ok(match format {
        Format::Obj => Box::new(ObjSequence::with_faces(
            inputs.to_vec(),
            vertex_count,
            opts.faces.clone(),
        )?),
        Format::Pc2 => Box::new(Pc2::open(&inputs[0])?),
        Format::Mdd => Box::new(Mdd::open(&inputs[0])?),
        Format::Exr => Box::new(Vat::open(&inputs[0], &opts.vat, vertex_count)?),
        Format::Abc if opts.together => {
            let together = Arc::new(AlembicFile::open(&inputs[0])?).open_together()?;
            if together.mesh.vertex_count() != vertex_count {
                return Err(Error::file(
                    &inputs[0],
                    format!(
                        "its moving meshes together have {} vertices but the mesh has {vertex_count}",
                        together.mesh.vertex_count()
                    ),
                ));
            }
            Box::new(together.source)
        }
        Format::Abc => {
            let file = Arc::new(AlembicFile::open(&inputs[0])?);
            let m = file.choose(opts.object.as_deref())?;
            let (mesh, source) = file.open_mesh(m)?;
            if mesh.vertex_count() != vertex_count {
                return Err(Error::file(
                    &inputs[0],
                    format!(
                        "{} has {} vertices but the mesh has {vertex_count}",
                        m.path,
                        mesh.vertex_count()
                    ),
                ));
            }
            Box::new(source)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_by_content() {
        let mut pc2 = pc2::MAGIC.to_vec();
        pc2.extend([0u8; 20]);
        assert_eq!(detect(&pc2, 32), Some(Format::Pc2));
        assert_eq!(
            detect(&[0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0], 100),
            Some(Format::Exr)
        );
        // 2 frames of 3 points: 8 + 8 + 72 bytes, or 36 more with a rest frame.
        let mdd = [0, 0, 0, 2, 0, 0, 0, 3];
        assert_eq!(detect(&mdd, 88), Some(Format::Mdd));
        assert_eq!(detect(&mdd, 124), Some(Format::Mdd));
        assert_eq!(detect(&mdd, 90), None);
        assert_eq!(detect(b"# exported\nv 1 2 3\n", 19), Some(Format::Obj));
        assert_eq!(detect(b"\x01\x02binary", 8), None);
        assert_eq!(Format::parse("PC2").unwrap(), Format::Pc2);
        for &(name, f) in Format::NAMES {
            assert_eq!(Format::parse(f.name()).unwrap(), f, "{name}");
        }
        assert!(Format::parse("fbx")
            .unwrap_err()
            .to_string()
            .contains("unknown format"));
    }
}
