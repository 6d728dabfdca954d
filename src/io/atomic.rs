//! Output sets that appear whole or not at all, and single files replaced atomically.
//!
//! An output directory (OUTDIR) is replaced as one directory: the new files are written and
//! fsynced into a hidden sibling `.NAME.rigidseg-new-PID-N`, every entry of the old OUTDIR the
//! new set does not replace is hard-linked beside them (so `relabel` in place keeps `state.rsg`,
//! and other files stay), and one `renameat2(RENAME_EXCHANGE)` swaps the two directories. A kill
//! at any moment leaves OUTDIR as the old complete set or the new one; hidden siblings of dead runs
//! are removed by the next run. Where the filesystem cannot exchange, the old OUTDIR is renamed
//! aside first and put back by the next run if the kill fell between the two renames.
//!
//! Writers of one OUTDIR exclude each other with an flock on `.NAME.rigidseg-lock` beside it
//! (taken before any frame is read, the file removed when the run ends; a run killed by a signal
//! leaves the file, unlocked, and the next run takes it over): a second run fails at once with
//! one line naming the running one.
//!
//! Carried-over directories keep their mode and (as root) owner; only regular files are copied
//! where a hard link is refused, and nothing crosses into another filesystem. The claim refuses
//! what the commit could not replace whole (a mount inside OUTDIR, a directory the user cannot
//! write) before the long work.

use crate::error::{Error, Result};
use std::ffi::OsString;
use std::fs::{self, File};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

const LOCK_SUFFIX: &str = ".rigidseg-lock";
const NEW_TAG: &str = ".rigidseg-new-";
const OLD_TAG: &str = ".rigidseg-old-";

/// An OUTDIR resolved to (existing real parent, name), with its writer lock held.
struct Claim {
    parent: PathBuf,
    name: OsString,
    lock_path: PathBuf,
    lock: File,
    /// Directories created to hold OUTDIR, outermost first (removed again if nothing came of it).
    created: Vec<PathBuf>,
}

impl Claim {
    fn outdir(&self) -> PathBuf {
        self.parent.join(&self.name)
    }

    fn sibling(&self, tag: &str, suffix: &str) -> PathBuf {
        let mut n = OsString::from(".");
        n.push(&self.name);
        n.push(tag);
        n.push(suffix);
        self.parent.join(n)
    }

    /// Drops the lock: removes what was created for an OUTDIR that never came to be, and the
    /// lock file (while still holding it; acquirers check they locked the file that is there).
    fn release(&self) {
        let _ = fs::remove_file(&self.lock_path);
        if !self.outdir().exists() {
            for d in self.created.iter().rev() {
                let _ = fs::remove_dir(d);
            }
        }
    }
}

/// Claims held for the whole process (taken by [`claim_output`]), released by [`release_all`].
static CLAIMS: Mutex<Vec<Arc<Claim>>> = Mutex::new(Vec::new());
static SERIAL: AtomicUsize = AtomicUsize::new(0);

fn claims() -> std::sync::MutexGuard<'static, Vec<Arc<Claim>>> {
    CLAIMS.lock().unwrap_or_else(|e| e.into_inner())
}

/// Checks that `dir` can be an output directory and takes its writer lock for the rest of the
/// process. Call it before the long work: a bad `-o` (a file, /dev/null, a dangling symlink, an
/// unwritable place, a directory another run is writing) fails here in one line.
pub fn claim_output(dir: &Path) -> Result<()> {
    let claim = acquire(dir)?;
    claims().push(Arc::new(claim));
    Ok(())
}

/// Releases every claim of this process (the CLI calls it before exiting, on success or error).
pub fn release_all() {
    for c in claims().drain(..) {
        c.release();
    }
}

fn held(parent: &Path, name: &OsString) -> Option<Arc<Claim>> {
    claims()
        .iter()
        .find(|c| c.parent == parent && &c.name == name)
        .cloned()
}

/// Where OUTDIR really is: (real parent, name), creating missing parents (returned in `created`).
fn resolve(dir: &Path, created: &mut Vec<PathBuf>) -> Result<(PathBuf, OsString)> {
    match fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => match fs::metadata(dir) {
            Ok(t) if t.is_dir() => {}
            Ok(_) => return Err(Error::file(dir, "exists and is not a directory (a symbolic link to a file); give a directory for the outputs")),
            Err(_) => return Err(Error::file(dir, "is a symbolic link to a missing target; give a directory for the outputs")),
        },
        Ok(m) if !m.is_dir() => {
            return Err(Error::file(
                dir,
                "exists and is not a directory; give a directory for the outputs",
            ))
        }
        _ => {}
    }
    if dir.is_dir() {
        let real = dir.canonicalize().map_err(|e| Error::io(dir, &e))?;
        let (Some(parent), Some(name)) = (real.parent(), real.file_name()) else {
            return Err(Error::file(
                dir,
                "cannot replace the root directory; give a directory inside it",
            ));
        };
        return Ok((parent.to_path_buf(), name.to_os_string()));
    }
    let absolute = std::path::absolute(dir).map_err(|e| Error::io(dir, &e))?;
    let name = match absolute.file_name() {
        Some(n) if !matches!(n.to_str(), Some(".") | Some("..")) => n.to_os_string(),
        _ => return Err(Error::file(dir, "is not a directory name")),
    };
    let parent = absolute.parent().unwrap_or(Path::new("/"));
    let mut missing = Vec::new();
    let mut p = parent;
    while !p.exists() {
        missing.push(p.to_path_buf());
        match p.parent() {
            Some(q) => p = q,
            None => break,
        }
    }
    for m in missing.iter().rev() {
        if let Err(e) = fs::create_dir(m) {
            if e.kind() != std::io::ErrorKind::AlreadyExists {
                return Err(Error::file(
                    dir,
                    format!("cannot create {}: {}", m.display(), Error::reason(&e)),
                ));
            }
        } else {
            created.push(m.clone());
        }
    }
    if !parent.is_dir() {
        return Err(Error::file(
            dir,
            format!("{} is not a directory", parent.display()),
        ));
    }
    let real = parent.canonicalize().map_err(|e| Error::io(parent, &e))?;
    Ok((real, name))
}

fn acquire(dir: &Path) -> Result<Claim> {
    let mut created = Vec::new();
    let result = acquire_inner(dir, &mut created);
    if result.is_err() {
        for d in created.iter().rev() {
            let _ = fs::remove_dir(d);
        }
    }
    result
}

fn acquire_inner(dir: &Path, created: &mut Vec<PathBuf>) -> Result<Claim> {
    let (parent, name) = resolve(dir, created)?;
    let outdir = parent.join(&name);
    if is_mount_point(&parent, &outdir) {
        return Err(Error::file(dir, "is a mount point; rigidseg replaces its output directory as a whole (see README, Reliability): give a directory inside it"));
    }
    let mut lock_name = OsString::from(".");
    lock_name.push(&name);
    lock_name.push(LOCK_SUFFIX);
    let lock_path = parent.join(lock_name);
    let lock = loop {
        let mut file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| {
                Error::file(
                    dir,
                    format!(
                        "cannot write in {}: {}",
                        parent.display(),
                        Error::reason(&e)
                    ),
                )
            })?;
        if !try_lock(&file) {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            let pid = pid.trim();
            let who = if pid.is_empty() {
                "another rigidseg run".to_string()
            } else {
                format!("another rigidseg run (pid {pid})")
            };
            return Err(Error::file(
                dir,
                format!("{who} is writing this output directory; wait for it to finish or give another -o"),
            ));
        }
        // The file may have been removed by its last holder between our open and our lock.
        if same_file(&file, &lock_path) {
            let _ = file.set_len(0);
            let _ = file.rewind();
            let _ = writeln!(file, "{}", std::process::id());
            break file;
        }
    };
    let claim = Claim {
        parent,
        name,
        lock_path,
        lock,
        created: std::mem::take(created),
    };
    recover(&claim);
    if let Err(e) = check_replaceable(dir, &claim.outdir()) {
        claim.release();
        return Err(e);
    }
    let _ = &claim.lock;
    Ok(claim)
}

/// Refuses, before the long work, an existing OUTDIR the commit could not replace whole: one
/// holding a mount (carried over, then emptied with the old tree), a directory this user cannot
/// read or write (the old tree could not be removed and stayed as a hidden sibling), or an
/// entry that can be neither hard-linked nor copied into the new set. `shown` is OUTDIR as given.
fn check_replaceable(shown: &Path, outdir: &Path) -> Result<()> {
    match fs::symlink_metadata(outdir) {
        Ok(meta) if meta.is_dir() => check_tree(shown, outdir, meta.dev(), protected_hardlinks()),
        _ => Ok(()),
    }
}

fn check_tree(shown: &Path, dir: &Path, device: u64, protected: bool) -> Result<()> {
    if let Err(e) = access(dir, libc::R_OK | libc::X_OK) {
        return Err(Error::file(shown, format!("cannot be read ({}): what the new output set does not replace is carried over from it; make it readable (chmod u+rx) or give another -o", Error::reason(&e))));
    }
    if let Err(e) = access(dir, libc::W_OK) {
        return Err(Error::file(shown, format!("is not writable ({}): the old output set is removed from it once the new one is in place; make it writable (chmod u+w) or give another -o", Error::reason(&e))));
    }
    let entries = fs::read_dir(dir).map_err(|e| Error::io(shown, &e))?;
    for e in entries {
        let e = e.map_err(|e| Error::io(shown, &e))?;
        let (path, shown) = (e.path(), shown.join(e.file_name()));
        let meta = e.metadata().map_err(|e| Error::io(&shown, &e))?;
        let ty = meta.file_type();
        if ty.is_dir() {
            // Directories only: overlayfs may give files their lower layer's device.
            if meta.dev() != device {
                return Err(mount_inside_error(&shown));
            }
            check_tree(&shown, &path, device, protected)?;
        } else if !ty.is_symlink() && !may_hard_link(&path, &meta, protected) {
            if !ty.is_file() {
                return Err(not_carried_error(
                    &shown,
                    &meta,
                    &"hard links to another user's files are not permitted here",
                ));
            }
            if access(&path, libc::R_OK).is_err() {
                return Err(Error::file(&shown, "is another user's file in the output directory that this user may neither hard-link nor read, so it cannot be carried over into the new set: move it out of the output directory"));
            }
        }
    }
    Ok(())
}

/// access(2) for the real user: root passes (but not on a read-only filesystem).
fn access(path: &Path, mode: libc::c_int) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes())?;
    // SAFETY: a NUL-terminated path; access only reads it.
    if unsafe { libc::access(c.as_ptr(), mode) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Linux's fs.protected_hardlinks (on unless it reads 0): only owners may hard-link a file,
/// or those who may read and write a regular one.
fn protected_hardlinks() -> bool {
    fs::read_to_string("/proc/sys/fs/protected_hardlinks").map_or(true, |v| v.trim() != "0")
}

/// Whether the kernel lets this user hard-link `path` (the rules of may_linkat).
fn may_hard_link(path: &Path, meta: &fs::Metadata, protected: bool) -> bool {
    // SAFETY: geteuid has no preconditions.
    if !protected || is_root() || meta.uid() == unsafe { libc::geteuid() } {
        return true;
    }
    let mode = meta.mode();
    let set_id =
        mode & libc::S_ISUID != 0 || (mode & libc::S_ISGID != 0 && mode & libc::S_IXGRP != 0);
    meta.is_file() && !set_id && access(path, libc::R_OK | libc::W_OK).is_ok()
}

/// Cleans up after dead runs (we hold the lock, so no live writer owns these): puts back an
/// OUTDIR renamed aside, removes hidden staging siblings and stale temporary files inside OUTDIR.
fn recover(claim: &Claim) {
    let outdir = claim.outdir();
    let mut prefix = OsString::from(".");
    prefix.push(&claim.name);
    let prefix = prefix.to_string_lossy().into_owned();
    let Ok(entries) = fs::read_dir(&claim.parent) else {
        return;
    };
    let mut olds = Vec::new();
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = n.strip_prefix(&prefix) else {
            continue;
        };
        if rest.starts_with(NEW_TAG) {
            let _ = remove_tree(&e.path());
        } else if rest.starts_with(OLD_TAG) {
            olds.push(e.path());
        }
    }
    for old in olds {
        if !outdir.exists() {
            let _ = fs::rename(&old, &outdir);
        } else {
            let _ = remove_tree(&old);
        }
    }
    remove_stale_temps(&outdir, None);
}

/// Removes `.NAME.tmp-PID` files (of `only` NAME, when given) whose process is gone.
fn remove_stale_temps(dir: &Path, only: Option<&str>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if let Some((target, pid)) = parse_temp_name(&n) {
            if only.is_some_and(|o| o != target) {
                continue;
            }
            if pid != std::process::id() && !process_alive(pid) {
                let _ = fs::remove_file(e.path());
            }
        }
    }
}

/// `.NAME.tmp-PID` → (NAME, PID).
fn parse_temp_name(n: &str) -> Option<(&str, u32)> {
    let rest = n.strip_prefix('.')?;
    let at = rest.rfind(".tmp-")?;
    let pid = rest[at + 5..].parse().ok()?;
    Some((&rest[..at], pid))
}

fn is_temp_name(n: &str) -> bool {
    parse_temp_name(n).is_some()
}

/// Files written into a staging directory beside OUTDIR and swapped in as one directory by
/// [`commit`](Self::commit), so a failure or a kill leaves no partial or mixed output. Names may
/// hold subfolders (`World/Body/face_labels.npy`).
pub struct AtomicFiles {
    claim: Arc<Claim>,
    /// True when this set took the lock itself (and releases it when done).
    owns_claim: bool,
    staging: PathBuf,
    names: Vec<PathBuf>,
    committed: bool,
}

impl AtomicFiles {
    pub fn new(dir: &Path) -> Result<AtomicFiles> {
        let mut created = Vec::new();
        let (parent, name) = resolve(dir, &mut created)?;
        let (claim, owns_claim) = match held(&parent, &name) {
            Some(c) => (c, false),
            None => {
                for d in created.iter().rev() {
                    let _ = fs::remove_dir(d);
                }
                (Arc::new(acquire(dir)?), true)
            }
        };
        let serial = SERIAL.fetch_add(1, Ordering::Relaxed);
        let staging = claim.sibling(NEW_TAG, &format!("{}-{serial}", std::process::id()));
        let files = AtomicFiles {
            claim,
            owns_claim,
            staging,
            names: Vec::new(),
            committed: false,
        };
        fs::create_dir(&files.staging).map_err(|e| files.write_error(&e))?;
        Ok(files)
    }

    /// The directory the set replaces.
    pub fn dir(&self) -> PathBuf {
        self.claim.outdir()
    }

    fn write_error(&self, e: &std::io::Error) -> Error {
        Error::file(
            self.dir(),
            format!("cannot write the outputs: {}", Error::reason(e)),
        )
    }

    pub fn add(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let rel = self.stage(name, |f| f.write_all(bytes))?;
        self.record(rel);
        Ok(())
    }

    /// Writes one file of the set, its bytes by `write` (a large file need not be assembled in
    /// memory first), without recording it, so that several files can be written at once from
    /// threads; [`AtomicFiles::record`] adds each to the set afterwards.
    pub fn stage(
        &self,
        name: &str,
        write: impl FnOnce(&mut File) -> std::io::Result<()>,
    ) -> Result<PathBuf> {
        let rel = Path::new(name);
        let plain = rel
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)));
        if name.is_empty() || !plain {
            return Err(Error::msg(format!(
                "internal: output name {name:?} must be a relative path"
            )));
        }
        let path = self.staging.join(rel);
        if let Some(p) = path.parent() {
            fs::create_dir_all(p).map_err(|e| self.write_error(&e))?;
        }
        fault_pause();
        write_synced_with(&path, write).map_err(|e| self.write_error(&e))?;
        Ok(rel.to_path_buf())
    }

    /// Adds a file [`AtomicFiles::stage`] wrote (its name as `stage` returned it) to the set.
    pub fn record(&mut self, rel: PathBuf) {
        self.names.push(rel);
    }

    /// Carries the rest of the old OUTDIR over, fsyncs, and swaps the set into place.
    pub fn commit(mut self) -> Result<()> {
        let outdir = self.claim.outdir();
        if let Some(old) = fs::metadata(&outdir).ok().filter(|m| m.is_dir()) {
            carry_over(&outdir, &self.staging, old.dev())?;
            keep_metadata(&old, &self.staging).map_err(|e| self.write_error(&e))?;
        }
        sync_tree(&self.staging).map_err(|e| self.write_error(&e))?;
        fault_pause();
        swap_in(&self.staging, &outdir, &self.claim)
            .map_err(|e| Error::file(&outdir, format!("cannot replace the outputs: {e}")))?;
        self.committed = true;
        // After the exchange the staging path holds the old set.
        let _ = remove_tree(&self.staging);
        Ok(())
    }
}

impl Drop for AtomicFiles {
    fn drop(&mut self) {
        if !self.committed {
            let _ = remove_tree(&self.staging);
        }
        if self.owns_claim {
            self.claim.release();
        }
    }
}

/// Hard-links every entry of `old` the staged set lacks into it (copies a regular file where
/// the link is refused), and gives each directory the old one's mode and, as root, its owner.
/// Never enters another filesystem: the claim refused a mount inside OUTDIR, so one here was
/// mounted since, and carrying it over would let the removal of the old tree empty it.
fn carry_over(old: &Path, staged: &Path, device: u64) -> Result<()> {
    let fail = |path: &Path, e: std::io::Error| {
        Error::file(
            path,
            format!(
                "cannot carry it over into the new output set: {}",
                Error::reason(&e)
            ),
        )
    };
    for e in fs::read_dir(old).map_err(|e| fail(old, e))? {
        let e = e.map_err(|e| fail(old, e))?;
        let name = e.file_name();
        if is_temp_name(&name.to_string_lossy()) {
            continue;
        }
        let (from, to) = (e.path(), staged.join(&name));
        let meta = e.metadata().map_err(|e| fail(&from, e))?;
        let ty = meta.file_type();
        if ty.is_dir() && meta.dev() != device {
            return Err(mount_inside_error(&from));
        }
        match fs::symlink_metadata(&to) {
            Ok(m) if m.is_dir() && ty.is_dir() => {
                carry_over(&from, &to, device)?;
                keep_metadata(&meta, &to).map_err(|e| fail(&to, e))?;
            }
            Ok(_) => {} // replaced by the new set
            Err(_) if ty.is_dir() => {
                fs::create_dir(&to).map_err(|e| fail(&from, e))?;
                carry_over(&from, &to, device)?;
                keep_metadata(&meta, &to).map_err(|e| fail(&to, e))?;
            }
            Err(_) if ty.is_symlink() => {
                let target = fs::read_link(&from).map_err(|e| fail(&from, e))?;
                std::os::unix::fs::symlink(target, &to).map_err(|e| fail(&from, e))?;
                keep_owner(&meta, &to).map_err(|e| fail(&to, e))?;
            }
            Err(_) => {
                if let Err(link_error) = fs::hard_link(&from, &to) {
                    // Only a regular file may be copied: opening a FIFO blocks, a device is not
                    // ours to read.
                    if !ty.is_file() {
                        return Err(not_carried_error(&from, &meta, &link_error));
                    }
                    fs::copy(&from, &to).map_err(|e| fail(&from, e))?;
                    keep_metadata(&meta, &to).map_err(|e| fail(&to, e))?;
                }
            }
        }
    }
    Ok(())
}

fn mount_inside_error(path: &Path) -> Error {
    Error::file(
        path,
        "is a mount point inside the output directory; rigidseg replaces the output directory as a whole and would leave that filesystem behind: unmount it or move it out of the output directory, or give another -o",
    )
}

/// An entry that is not a regular file and cannot be hard-linked into the new set.
fn not_carried_error(path: &Path, meta: &fs::Metadata, why: &dyn std::fmt::Display) -> Error {
    Error::file(
        path,
        format!(
            "is {} in the output directory that cannot be carried over into the new set ({why}; only regular files are copied): move it out of the output directory",
            special_kind(&meta.file_type())
        ),
    )
}

/// Gives `to` the owner (as root) and the permission bits, sticky and set-id bits included, of
/// the entry `from` describes. The owner goes first: chown clears set-id bits.
fn keep_metadata(from: &fs::Metadata, to: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    keep_owner(from, to)?;
    fs::set_permissions(to, fs::Permissions::from_mode(from.mode() & 0o7777))
}

/// As root, gives `to` (not followed when a symbolic link) the owner of `from`; others can only
/// own what they create, which is the old owner already.
fn keep_owner(from: &fs::Metadata, to: &Path) -> std::io::Result<()> {
    if !is_root() {
        return Ok(());
    }
    std::os::unix::fs::lchown(to, Some(from.uid()), Some(from.gid()))
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// Removes a directory tree without leaving its filesystem: a directory on another device (a
/// filesystem mounted in the tree) is left, with its parents, and the removal reports EXDEV.
/// Works through directory descriptors, as `fs::remove_dir_all` does, so that a directory
/// swapped for a symbolic link meanwhile is not followed.
fn remove_tree(path: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let meta = fs::symlink_metadata(path)?;
    if !meta.is_dir() {
        return fs::remove_file(path);
    }
    let c = std::ffi::CString::new(path.as_os_str().as_bytes())?;
    let dir = open_dir_at(libc::AT_FDCWD, &c, meta.dev())?;
    let emptied = remove_contents(&dir, meta.dev());
    drop(dir);
    emptied?;
    fs::remove_dir(path)
}

fn open_dir_at(
    parent: std::os::unix::io::RawFd,
    name: &std::ffi::CStr,
    device: u64,
) -> std::io::Result<std::os::fd::OwnedFd> {
    use std::os::fd::FromRawFd;
    let flags = libc::O_RDONLY | libc::O_DIRECTORY | libc::O_NOFOLLOW | libc::O_CLOEXEC;
    // SAFETY: a NUL-terminated name relative to a descriptor we hold (or the cwd).
    let fd = unsafe { libc::openat(parent, name.as_ptr(), flags) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: openat returned a new descriptor that nothing else owns.
    let dir = unsafe { std::os::fd::OwnedFd::from_raw_fd(fd) };
    if File::from(dir.try_clone()?).metadata()?.dev() != device {
        return Err(std::io::Error::from_raw_os_error(libc::EXDEV));
    }
    Ok(dir)
}

fn remove_contents(dir: &std::os::fd::OwnedFd, device: u64) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let mut first_error = None;
    for name in dir_names(dir)? {
        let removed = (|| {
            // SAFETY: a zeroed stat is a valid out-parameter for fstatat.
            let mut st: libc::stat = unsafe { std::mem::zeroed() };
            // SAFETY: a NUL-terminated name relative to our descriptor, `st` writable.
            let rc = unsafe {
                libc::fstatat(
                    dir.as_raw_fd(),
                    name.as_ptr(),
                    &mut st,
                    libc::AT_SYMLINK_NOFOLLOW,
                )
            };
            if rc != 0 {
                return Err(std::io::Error::last_os_error());
            }
            let is_dir = st.st_mode & libc::S_IFMT == libc::S_IFDIR;
            if is_dir {
                if st.st_dev != device {
                    return Err(std::io::Error::from_raw_os_error(libc::EXDEV));
                }
                remove_contents(&open_dir_at(dir.as_raw_fd(), &name, device)?, device)?;
            }
            let flag = if is_dir { libc::AT_REMOVEDIR } else { 0 };
            // SAFETY: as above.
            if unsafe { libc::unlinkat(dir.as_raw_fd(), name.as_ptr(), flag) } != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        })();
        // Go on with the others: remove as much as may be removed.
        if let Err(e) = removed {
            first_error.get_or_insert(e);
        }
    }
    first_error.map_or(Ok(()), Err)
}

/// The names in a directory, without `.` and `..`.
fn dir_names(dir: &std::os::fd::OwnedFd) -> std::io::Result<Vec<std::ffi::CString>> {
    use std::os::fd::IntoRawFd;
    // fdopendir takes its descriptor over; give it a copy of ours.
    let fd = dir.try_clone()?.into_raw_fd();
    // SAFETY: a descriptor of an open directory, owned by the stream from here on.
    let stream = unsafe { libc::fdopendir(fd) };
    if stream.is_null() {
        let e = std::io::Error::last_os_error();
        // SAFETY: fdopendir failed, so the descriptor is still ours.
        unsafe { libc::close(fd) };
        return Err(e);
    }
    let mut names = Vec::new();
    // A read error also ends the list; the entries missed then make the rmdir fail.
    loop {
        // SAFETY: a stream fdopendir opened and we have not closed.
        let entry = unsafe { libc::readdir(stream) };
        if entry.is_null() {
            break;
        }
        // SAFETY: readdir's entry holds a NUL-terminated name, valid until the next call.
        let name = unsafe { std::ffi::CStr::from_ptr((*entry).d_name.as_ptr()) };
        if name.to_bytes() != b"." && name.to_bytes() != b".." {
            names.push(name.to_owned());
        }
    }
    // SAFETY: closes the stream and its descriptor, once.
    unsafe { libc::closedir(stream) };
    Ok(names)
}

fn write_synced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_synced_with(path, |f| f.write_all(bytes))
}

fn write_synced_with(
    path: &Path,
    write: impl FnOnce(&mut File) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut f = File::create(path)?;
    write(&mut f)?;
    if durable() {
        f.sync_all()?;
    }
    Ok(())
}

/// fsync unless RIGIDSEG_BENCH_NO_FSYNC is set: only for measuring what durability costs
/// (README, Reliability); never set it in production.
fn durable() -> bool {
    static NO_FSYNC: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    !*NO_FSYNC.get_or_init(|| std::env::var_os("RIGIDSEG_BENCH_NO_FSYNC").is_some())
}

/// fsyncs every directory of the staged tree (files were synced as they were written).
fn sync_tree(dir: &Path) -> std::io::Result<()> {
    for e in fs::read_dir(dir)? {
        let e = e?;
        if e.file_type()?.is_dir() {
            sync_tree(&e.path())?;
        }
    }
    sync_dir(dir)
}

fn sync_dir(dir: &Path) -> std::io::Result<()> {
    if !durable() {
        return Ok(());
    }
    File::open(dir)?.sync_all()
}

/// Puts `staged` at `outdir`: one atomic exchange when OUTDIR exists, else a rename.
fn swap_in(staged: &Path, outdir: &Path, claim: &Claim) -> std::io::Result<()> {
    if !outdir.exists() {
        fs::rename(staged, outdir)?;
        return sync_dir(&claim.parent);
    }
    match exchange(staged, outdir) {
        Ok(()) => {}
        Err(e)
            if matches!(
                e.raw_os_error(),
                Some(libc::EINVAL) | Some(libc::ENOSYS) | Some(libc::EOPNOTSUPP)
            ) =>
        {
            // No exchange here: rename the old set aside (restored by the next run if we die
            // before the second rename), then the new one into place.
            let aside = claim.sibling(OLD_TAG, &std::process::id().to_string());
            fs::rename(outdir, &aside)?;
            fault_pause();
            fs::rename(staged, outdir)?;
            fs::rename(&aside, staged)?;
        }
        Err(e) => return Err(e),
    }
    sync_dir(&claim.parent)
}

#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let ca = std::ffi::CString::new(a.as_os_str().as_bytes())?;
    let cb = std::ffi::CString::new(b.as_os_str().as_bytes())?;
    if std::env::var_os("RIGIDSEG_TEST_NO_EXCHANGE").is_some() && cfg!(debug_assertions) {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    // SAFETY: two NUL-terminated paths; renameat2 reads them and nothing else.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_renameat2,
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_a: &Path, _b: &Path) -> std::io::Result<()> {
    Err(std::io::Error::from_raw_os_error(libc::ENOSYS))
}

fn try_lock(f: &File) -> bool {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a file descriptor we own.
    unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 }
}

fn same_file(f: &File, path: &Path) -> bool {
    match (f.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
        _ => false,
    }
}

fn is_mount_point(parent: &Path, dir: &Path) -> bool {
    match (fs::metadata(parent), fs::metadata(dir)) {
        (Ok(p), Ok(d)) => p.dev() != d.dev(),
        _ => false,
    }
}

fn process_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    let rc = unsafe { libc::kill(pid as libc::pid_t, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Fault tests (debug builds): `RIGIDSEG_TEST_PAUSE_MS=N` sleeps before each write step so that
/// a kill at a random time lands anywhere in the commit.
fn fault_pause() {
    #[cfg(debug_assertions)]
    if let Some(ms) = std::env::var("RIGIDSEG_TEST_PAUSE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
}

/// Refuses a single-file output that exists and is not a regular file (symbolic links are
/// followed): the new file is renamed over the path, which would replace a device or a FIFO
/// (as root, `-o /dev/null` would have replaced the system's /dev/null). Commands call it
/// before their long work; [`write_atomic`] checks again.
pub fn check_output_file(path: &Path) -> Result<()> {
    let Ok(meta) = fs::metadata(path) else {
        return Ok(());
    };
    let ty = meta.file_type();
    if ty.is_file() {
        return Ok(());
    }
    if ty.is_dir() {
        return Err(Error::file(path, "is a directory; give a file name"));
    }
    Err(Error::file(
        path,
        format!("exists and is not a regular file ({}); rigidseg would replace it with the output: give the name of a regular file or of a new one", special_kind(&ty)),
    ))
}

/// Refuses a single-file output that is one of the command's inputs (the same file by device
/// and inode, however it is spelt): the output would be renamed over what is being read (before,
/// `map anim.pc2 -o anim.pc2` replaced the cache with the partial, and `preview OUT -o
/// OUT/state.rsg` the state with a PNG). Inputs that do not exist are skipped (they fail
/// elsewhere, naming themselves).
pub fn check_output_not_input<'a>(
    path: &Path,
    inputs: impl IntoIterator<Item = &'a Path>,
) -> Result<()> {
    let Ok(out) = fs::metadata(path) else {
        return Ok(());
    };
    for input in inputs {
        if fs::metadata(input).is_ok_and(|m| m.dev() == out.dev() && m.ino() == out.ino()) {
            let spelt = if input == path {
                String::new()
            } else {
                format!(" (as {})", input.display())
            };
            return Err(Error::file(
                path,
                format!(
                    "is one of this command's inputs{spelt}; writing the output there would replace it: give the output another name"
                ),
            ));
        }
    }
    Ok(())
}

fn special_kind(ty: &fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if ty.is_fifo() {
        "a FIFO"
    } else if ty.is_char_device() {
        "a character device"
    } else if ty.is_block_device() {
        "a block device"
    } else if ty.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

/// Writes one file atomically: a temporary name beside it, fsync, rename, fsync the directory.
/// Temporary files of dead runs for the same name are removed first.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_then(path, bytes, || {})
}

/// [`write_atomic`], calling `before_rename` once the temporary file is written (fault tests).
pub fn write_atomic_then(path: &Path, bytes: &[u8], before_rename: impl FnOnce()) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::file(path, "not a file name"))?
        .to_string_lossy()
        .into_owned();
    check_output_file(path)?;
    fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, &e))?;
    remove_stale_temps(&dir, Some(&name));
    let temp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let fail = |e: &std::io::Error| {
        let _ = fs::remove_file(&temp);
        Error::file(path, format!("cannot write: {}", Error::reason(e)))
    };
    write_synced(&temp, bytes).map_err(|e| fail(&e))?;
    fault_pause();
    before_rename();
    fs::rename(&temp, path).map_err(|e| fail(&e))?;
    sync_dir(&dir).map_err(|e| Error::io(&dir, &e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_set_replaces_its_files_and_keeps_the_others() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        fs::create_dir_all(out.join("sub")).unwrap();
        fs::write(out.join("keep.txt"), "k").unwrap();
        fs::write(out.join("a.txt"), "old").unwrap();
        fs::write(out.join("sub/x"), "old x").unwrap();
        fs::write(out.join(".a.txt.tmp-999999999"), "stale").unwrap();
        let mut set = AtomicFiles::new(&out).unwrap();
        set.add("a.txt", b"new").unwrap();
        set.add("sub/y", b"new y").unwrap();
        set.commit().unwrap();
        assert_eq!(names(&out), ["a.txt", "keep.txt", "sub"]);
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "new");
        assert_eq!(fs::read_to_string(out.join("sub/x")).unwrap(), "old x");
        assert_eq!(fs::read_to_string(out.join("sub/y")).unwrap(), "new y");
        // Nothing hidden is left beside OUTDIR.
        assert_eq!(names(tmp.path()), ["out"]);
    }

    #[test]
    fn a_dropped_set_leaves_nothing_and_no_new_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("a/b/out");
        let mut set = AtomicFiles::new(&out).unwrap();
        set.add("x", b"1").unwrap();
        drop(set);
        assert_eq!(names(tmp.path()), Vec::<String>::new());
    }

    #[test]
    fn without_exchange_the_old_set_is_put_back_by_the_next_run() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        fs::create_dir(&out).unwrap();
        fs::write(out.join("a"), "old").unwrap();
        // A run died between renaming OUTDIR aside and renaming the new set in.
        fs::rename(&out, tmp.path().join(".out.rigidseg-old-999999999")).unwrap();
        fs::create_dir(tmp.path().join(".out.rigidseg-new-999999999-0")).unwrap();
        let set = AtomicFiles::new(&out).unwrap();
        drop(set);
        assert_eq!(names(tmp.path()), ["out"]);
        assert_eq!(fs::read_to_string(out.join("a")).unwrap(), "old");
    }

    #[test]
    fn a_second_writer_is_refused_while_the_first_holds_the_lock() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let first = acquire(&out).unwrap();
        let err = acquire(&out).err().unwrap().to_string();
        assert!(err.contains("is writing this output directory"), "{err}");
        first.release();
        drop(first);
        acquire(&out).unwrap().release();
    }

    #[test]
    fn bad_output_paths_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        fs::write(&file, "x").unwrap();
        let link = tmp.path().join("dangling");
        std::os::unix::fs::symlink(tmp.path().join("missing"), &link).unwrap();
        for (p, want) in [
            (file.as_path(), "not a directory"),
            (Path::new("/dev/null"), "not a directory"),
            (link.as_path(), "missing target"),
        ] {
            let err = acquire(p).err().unwrap().to_string();
            assert!(err.contains(want), "{p:?}: {err}");
        }
    }

    fn mkfifo(path: &Path) {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
        // SAFETY: a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    }

    #[test]
    fn carry_over_does_not_enter_another_device() {
        let tmp = tempfile::tempdir().unwrap();
        let (old, staged) = (tmp.path().join("old"), tmp.path().join("staged"));
        fs::create_dir_all(old.join("data")).unwrap();
        fs::write(old.join("data/f"), "x").unwrap();
        fs::create_dir(&staged).unwrap();
        // As if old/data were a mount: its device differs from the one given.
        let other = fs::metadata(&old).unwrap().dev() + 1;
        let err = carry_over(&old, &staged, other).unwrap_err().to_string();
        assert!(err.contains("data: is a mount point inside"), "{err}");
        assert!(!staged.join("data/f").exists());
    }

    #[test]
    fn what_cannot_be_hard_linked_is_copied_only_when_regular_keeping_mode_and_owner() {
        use std::os::unix::fs::PermissionsExt;
        // A staging directory on another filesystem: every hard link fails (EXDEV).
        let tmp = tempfile::tempdir().unwrap();
        let Ok(shm) = tempfile::tempdir_in("/dev/shm") else {
            eprintln!("skipping: no /dev/shm");
            return;
        };
        let old = tmp.path().join("old");
        fs::create_dir(&old).unwrap();
        if fs::metadata(&old).unwrap().dev() == fs::metadata(shm.path()).unwrap().dev() {
            eprintln!("skipping: /dev/shm is on the temporary directory's filesystem");
            return;
        }
        let device = fs::metadata(&old).unwrap().dev();
        fs::write(old.join("notes"), "n").unwrap();
        fs::set_permissions(old.join("notes"), fs::Permissions::from_mode(0o2751)).unwrap();
        if is_root() {
            std::os::unix::fs::lchown(old.join("notes"), Some(1234), Some(4321)).unwrap();
            // chown cleared the set-id bit.
            fs::set_permissions(old.join("notes"), fs::Permissions::from_mode(0o2751)).unwrap();
        }
        let staged = shm.path().join("staged");
        fs::create_dir(&staged).unwrap();
        carry_over(&old, &staged, device).unwrap();
        let copied = fs::metadata(staged.join("notes")).unwrap();
        assert_eq!(fs::read_to_string(staged.join("notes")).unwrap(), "n");
        assert_eq!(copied.mode() & 0o7777, 0o2751);
        if is_root() {
            assert_eq!((copied.uid(), copied.gid()), (1234, 4321));
        }
        // A FIFO is never opened (fs::copy blocked there for ever): one line naming it.
        mkfifo(&old.join("pipe"));
        let staged = shm.path().join("staged2");
        fs::create_dir(&staged).unwrap();
        let err = carry_over(&old, &staged, device).unwrap_err().to_string();
        assert!(
            err.contains("pipe: is a FIFO in the output directory")
                && err.contains("move it out of the output directory"),
            "{err}"
        );
    }

    /// Mounts a 1 MB tmpfs at `at`, or None when this machine does not let us.
    fn mount_tmpfs(at: &Path) -> Option<()> {
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
            .arg(at)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("skipping: mount -t tmpfs is not permitted here");
        }
        ok.then_some(())
    }

    fn umount(at: &Path) {
        let _ = std::process::Command::new("umount").arg(at).status();
    }

    #[test]
    fn removing_a_tree_leaves_a_filesystem_mounted_in_it() {
        let tmp = tempfile::tempdir().unwrap();
        let tree = tmp.path().join("tree");
        fs::create_dir_all(tree.join("sub/mnt")).unwrap();
        fs::write(tree.join("sub/mine"), "x").unwrap();
        if mount_tmpfs(&tree.join("sub/mnt")).is_none() {
            return;
        }
        fs::write(tree.join("sub/mnt/precious"), "p").unwrap();
        let removed = remove_tree(&tree);
        let kept = fs::read_to_string(tree.join("sub/mnt/precious"));
        let mine_left = tree.join("sub/mine").exists();
        umount(&tree.join("sub/mnt"));
        assert_eq!(removed.unwrap_err().raw_os_error(), Some(libc::EXDEV));
        assert_eq!(kept.unwrap(), "p");
        assert!(!mine_left, "what was on our filesystem is removed");
        remove_tree(&tree).unwrap();
        assert!(!tree.exists());
    }

    #[test]
    fn temp_names_parse() {
        assert_eq!(
            parse_temp_name(".face_labels.npy.tmp-123"),
            Some(("face_labels.npy", 123))
        );
        assert_eq!(parse_temp_name("face_labels.npy"), None);
    }
}
