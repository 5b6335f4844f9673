//! Output files: the one rule every file omr-sim writes follows (the CLI's `run.mcap`,
//! plots, `metrics.json`, `compare` CSV and JSON, the report, `recover`'s output, and
//! `omr.simulate(log=)` of omr-py).
//!
//! - **A new name** is created.
//! - **An existing regular file** is replaced atomically: the output is written to a
//!   hidden temporary file beside it (`.NAME.partial-PID`, same directory, so the rename
//!   is atomic) and renamed over it only when complete; a failed or interrupted write
//!   leaves the old file as it was. The new file keeps the old one's permission bits.
//! - **A symbolic link** is followed (a chain too, up to 40 links) and the rule applies to
//!   what it points to: the target is written (or created, for a dangling link) and the
//!   link stays a link.
//! - **Anything else** (a directory, a FIFO, a socket, a block or character device) is
//!   refused with [`OutputError::NotRegular`] naming the argument, before anything is
//!   opened (a FIFO is never opened, so nothing blocks).
//!
//! An [`AtomicFile`] dropped without [`AtomicFile::commit`] (an error, a panic unwinding,
//! the CLI's Ctrl-C handling) removes its temporary file. A process killed outright
//! (SIGKILL, a power cut) cannot: its `.NAME.partial-PID` stays, and is removed the next
//! time the same output is committed, when its PID is no longer running (Linux, through
//! `/proc`; elsewhere it stays). A partial MCAP log is readable as it is with a linear
//! reader, and `omr-sim recover` rewrites it into an indexed file.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an output path was refused or could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// Something that is not a regular file (nor a link to one, nor a new name) is there.
    #[error("`{arg}`: cannot write `{}`: it is {kind}; accepted: a regular file (replaced), a new name, or a symbolic link to either", path.display())]
    NotRegular {
        /// The argument or option the path came from (`log`, `--out`, `OUT`).
        arg: String,
        /// The path (after following links).
        path: PathBuf,
        /// What is there (`a directory`, `a FIFO`, ...).
        kind: &'static str,
    },
    /// Too many symbolic links (a loop).
    #[error("`{arg}`: cannot write `{}`: more than 40 symbolic links (a loop?)", path.display())]
    LinkLoop {
        /// The argument the path came from.
        arg: String,
        /// The path given.
        path: PathBuf,
    },
    /// The file system refused (a missing directory, permissions, a full disk).
    #[error("`{arg}`: cannot write `{}`: {source}", path.display())]
    Io {
        /// The argument the path came from.
        arg: String,
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

impl OutputError {
    /// The path the error is about.
    pub fn path(&self) -> &Path {
        match self {
            Self::NotRegular { path, .. } | Self::LinkLoop { path, .. } | Self::Io { path, .. } => path,
        }
    }

    /// The argument the path came from.
    pub fn arg(&self) -> &str {
        match self {
            Self::NotRegular { arg, .. } | Self::LinkLoop { arg, .. } | Self::Io { arg, .. } => arg,
        }
    }

    /// The same error as a [`std::io::Error`] (its kind kept for `Io`).
    pub fn into_io(self) -> std::io::Error {
        let kind = match &self {
            Self::Io { source, .. } => source.kind(),
            Self::NotRegular { kind: "a directory", .. } => std::io::ErrorKind::IsADirectory,
            _ => std::io::ErrorKind::InvalidInput,
        };
        std::io::Error::new(kind, self.to_string())
    }
}

fn kind_of(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_socket() {
            return "a socket";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_char_device() {
            return "a character device";
        }
    }
    if ft.is_dir() { "a directory" } else { "not a regular file" }
}

/// The file [`AtomicFile::create`] would write for `path`: `path` itself for a new name
/// or a regular file, the final target of a symbolic link; refused for anything else.
pub fn resolve(path: &Path, arg: &str) -> Result<PathBuf, OutputError> {
    let io = |p: &Path, source| OutputError::Io { arg: arg.to_string(), path: p.to_path_buf(), source };
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(io(&p, e)),
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|e| io(&p, e))?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            Ok(m) if m.file_type().is_file() => return Ok(p),
            Ok(m) => {
                return Err(OutputError::NotRegular { arg: arg.to_string(), path: p, kind: kind_of(&m.file_type()) });
            }
        }
    }
    Err(OutputError::LinkLoop { arg: arg.to_string(), path: path.to_path_buf() })
}

/// `dir/.NAME.partial-PID` for the target `dir/NAME`.
pub fn partial_path(target: &Path) -> PathBuf {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    target.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// An output being written: a temporary file beside the target, renamed onto it by
/// [`AtomicFile::commit`], removed if dropped before (see the module docs).
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    arg: String,
    file: File,
    committed: bool,
}

impl AtomicFile {
    /// Checks `path` (the rule of the module docs) and creates the temporary file; `arg`
    /// names the argument in errors. Nothing at `path` changes until [`Self::commit`].
    pub fn create(path: &Path, arg: &str) -> Result<Self, OutputError> {
        let target = resolve(path, arg)?;
        let tmp = partial_path(&target);
        let io = |p: &Path, source| OutputError::Io { arg: arg.to_string(), path: p.to_path_buf(), source };
        // A left-over of this same PID (an earlier process that had it): not ours to keep.
        match std::fs::remove_file(&tmp) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(&tmp, e)),
        }
        // `create_new`: never through a link someone placed at the temporary name.
        // The directory is missing or not writable: the error names the path the user gave.
        let file = OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(|e| io(path, e))?;
        if let Ok(m) = std::fs::metadata(&target) {
            let _ = file.set_permissions(m.permissions());
        }
        Ok(Self { target, tmp, arg: arg.to_string(), file, committed: false })
    }

    /// The file being written (the temporary one).
    pub fn file(&mut self) -> &mut File {
        &mut self.file
    }

    /// A second handle on the temporary file (for a writer that owns its sink, such as the
    /// MCAP logger); the data goes to the same file.
    pub fn try_clone(&self) -> Result<File, OutputError> {
        self.file.try_clone().map_err(|e| self.io(&self.tmp, e))
    }

    /// The temporary file's path.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// The file the output goes to (the link's target for a link).
    pub fn target(&self) -> &Path {
        &self.target
    }

    fn io(&self, p: &Path, source: std::io::Error) -> OutputError {
        OutputError::Io { arg: self.arg.clone(), path: p.to_path_buf(), source }
    }

    /// Flushes the temporary file to disk and renames it onto the target; then removes
    /// the partial files of the same target left by processes no longer running.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        self.file.flush().and_then(|()| self.file.sync_all()).map_err(|e| self.io(&self.tmp, e))?;
        // The target may have become something else since `create` (a race with another
        // program): check again, so a FIFO or directory made meanwhile is not replaced.
        resolve(&self.target, &self.arg)?;
        std::fs::rename(&self.tmp, &self.target).map_err(|e| self.io(&self.target, e))?;
        self.committed = true;
        remove_stale_partials(&self.target);
        Ok(self.target.clone())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path` by the rule of the module docs (a new file, or an atomic
/// replacement; through a link; anything else refused naming `arg`). Returns the file
/// written (the link's target for a link).
pub fn write(path: &Path, arg: &str, bytes: &[u8]) -> Result<PathBuf, OutputError> {
    let mut f = AtomicFile::create(path, arg)?;
    let tmp = f.temp_path().to_path_buf();
    f.file().write_all(bytes).map_err(|e| OutputError::Io { arg: arg.to_string(), path: tmp, source: e })?;
    f.commit()
}

/// Removes `dir/.NAME.partial-PID` files of `target = dir/NAME` whose PID no longer runs
/// (Linux: no `/proc/PID`). Elsewhere nothing is removed. Returns what was removed.
pub fn remove_stale_partials(target: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    if !Path::new("/proc/self").exists() {
        return removed;
    }
    let (Some(dir), Some(name)) = (target.parent(), target.file_name()) else { return removed };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let prefix = format!(".{}.partial-", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(dir) else { return removed };
    for e in entries.flatten() {
        let file_name = e.file_name();
        let Some(pid) = file_name.to_str().and_then(|n| n.strip_prefix(&prefix)) else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        if pid == std::process::id() || Path::new("/proc").join(pid.to_string()).exists() {
            continue;
        }
        if e.file_type().is_ok_and(|t| t.is_file()) && std::fs::remove_file(e.path()).is_ok() {
            removed.push(e.path());
        }
    }
    removed
}
