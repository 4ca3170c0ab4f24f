//! Atomic output files: written under a temporary name in the destination's folder and renamed over the
//! destination only when complete, so a reader (or a crash) sees either the previous file or the finished new
//! one, never a partial one. A file that is not committed is removed when dropped; after a SIGKILL only the
//! temporary file (`.NAME.<pid>.<n>.part`) is left, beside the untouched destination.

use std::fs::{File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};

/// A destination being written under a temporary name.
#[derive(Debug)]
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    done: bool,
}

impl AtomicFile {
    /// Creates the temporary file beside `dest` (and any missing folders), returning it open for writing.
    pub fn create(dest: &Path) -> io::Result<(AtomicFile, File)> {
        let dir = dest.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir)?;
        let name = dest
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the output path names no file"))?
            .to_string_lossy()
            .into_owned();
        let pid = std::process::id();
        for n in 0..10_000u32 {
            let tmp = dir.join(format!(".{name}.{pid}.{n}.part"));
            match OpenOptions::new().write(true).create_new(true).open(&tmp) {
                Ok(file) => return Ok((AtomicFile { dest: dest.to_path_buf(), tmp, done: false }, file)),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
        Err(io::Error::new(io::ErrorKind::AlreadyExists, format!("no free temporary name beside {}", dest.display())))
    }

    /// Where the bytes go until [`AtomicFile::commit`].
    pub fn tmp_path(&self) -> &Path {
        &self.tmp
    }

    /// The final name.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Makes the temporary file durable and renames it over the destination.
    pub fn commit(mut self) -> io::Result<()> {
        File::open(&self.tmp)?.sync_all()?;
        std::fs::rename(&self.tmp, &self.dest)?;
        self.done = true;
        // The rename itself is durable once the folder is synced (best effort: not every filesystem allows it).
        if let Some(dir) = self.dest.parent().filter(|d| !d.as_os_str().is_empty())
            && let Ok(d) = File::open(dir)
        {
            let _ = d.sync_all();
        }
        Ok(())
    }

    /// Removes the temporary file, leaving the destination as it was.
    pub fn discard(mut self) {
        self.done = true;
        let _ = std::fs::remove_file(&self.tmp);
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `dest` atomically.
pub fn write(dest: &Path, bytes: &[u8]) -> io::Result<()> {
    use std::io::Write;
    let (pending, mut file) = AtomicFile::create(dest)?;
    file.write_all(bytes)?;
    drop(file);
    pending.commit()
}
