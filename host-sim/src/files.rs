//! Reading a file whose name came from an input (a capture's `world=`, a capture path, a world
//! path): only a regular file, of at most a given size. A FIFO, a device (`/dev/zero`), a
//! socket or a directory is refused without being read; a FIFO swapped in after the check is
//! opened non-blocking, so it cannot hang the caller, and is refused then. The read stops one
//! byte past the limit, so a file that grows while being read cannot take more memory.

use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Why [`read_regular_file`] refused or failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileError {
    /// The file could not be found, opened or read.
    Io(io::ErrorKind),
    /// Not a regular file (a FIFO, a device, a socket, a directory).
    NotRegular,
    /// Larger than the limit.
    TooLarge {
        /// Its length (or, for a file that grew while being read, more than `max`), bytes.
        len: u64,
        /// The limit, bytes.
        max: u64,
    },
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FileError::Io(k) => write!(f, "cannot read: {k}"),
            FileError::NotRegular => write!(
                f,
                "not a regular file (a FIFO, device, socket or directory is not read)"
            ),
            FileError::TooLarge { len, max } => {
                write!(f, "file too large ({len} bytes; at most {max})")
            }
        }
    }
}

impl std::error::Error for FileError {}

impl From<io::Error> for FileError {
    fn from(e: io::Error) -> Self {
        FileError::Io(e.kind())
    }
}

fn check(meta: &std::fs::Metadata, max_len: u64) -> Result<(), FileError> {
    if !meta.is_file() {
        return Err(FileError::NotRegular);
    }
    if meta.len() > max_len {
        return Err(FileError::TooLarge {
            len: meta.len(),
            max: max_len,
        });
    }
    Ok(())
}

/// Opens `path` for reading if it is a regular file of at most `max_len` bytes (symbolic links
/// followed); the returned handle was checked after opening too.
pub fn open_regular_file(path: &Path, max_len: u64) -> Result<File, FileError> {
    // Checked before opening: opening a FIFO for reading blocks until a writer comes.
    check(&std::fs::metadata(path)?, max_len)?;
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)?;
    // And after: the path may have been replaced in between.
    check(&file.metadata()?, max_len)?;
    Ok(file)
}

/// Reads all of `path` if it is a regular file of at most `max_len` bytes (module docs).
pub fn read_regular_file(path: &Path, max_len: u64) -> Result<Vec<u8>, FileError> {
    let file = open_regular_file(path, max_len)?;
    let expected = file.metadata()?.len();
    let mut bytes = Vec::with_capacity(usize::try_from(expected).unwrap_or(0));
    file.take(max_len.saturating_add(1))
        .read_to_end(&mut bytes)?;
    let len = bytes.len() as u64;
    if len > max_len {
        return Err(FileError::TooLarge { len, max: max_len });
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("rota-files-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_regular_file_within_the_limit_is_read_whole() {
        let p = temp_dir("ok").join("a.txt");
        std::fs::write(&p, b"hello").unwrap();
        assert_eq!(read_regular_file(&p, 5).unwrap(), b"hello");
        assert_eq!(
            read_regular_file(&p, 4),
            Err(FileError::TooLarge { len: 5, max: 4 })
        );
    }

    #[test]
    fn devices_directories_and_missing_files_are_refused_unread() {
        let t0 = Instant::now();
        assert_eq!(
            read_regular_file(Path::new("/dev/zero"), 1 << 20),
            Err(FileError::NotRegular)
        );
        assert_eq!(
            read_regular_file(Path::new("/dev/null"), 1 << 20),
            Err(FileError::NotRegular)
        );
        assert_eq!(
            read_regular_file(&temp_dir("dir"), 1 << 20),
            Err(FileError::NotRegular)
        );
        assert_eq!(
            read_regular_file(&temp_dir("missing").join("nope"), 1 << 20),
            Err(FileError::Io(io::ErrorKind::NotFound))
        );
        assert!(t0.elapsed() < Duration::from_secs(1));
    }

    #[test]
    fn a_fifo_is_refused_without_waiting_for_a_writer() {
        let p = temp_dir("fifo").join("pipe");
        let _ = std::fs::remove_file(&p);
        let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let (tx, rx) = std::sync::mpsc::channel();
        let q = p.clone();
        std::thread::spawn(move || tx.send(read_regular_file(&q, 1 << 20)).unwrap());
        let got = rx
            .recv_timeout(Duration::from_secs(5))
            .expect("read_regular_file hung on a FIFO");
        assert_eq!(got, Err(FileError::NotRegular));
        // The non-blocking open alone refuses a FIFO too (the path swapped after the check).
        let f = OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
            .open(&p)
            .expect("a non-blocking open of a FIFO returns at once");
        assert_eq!(
            check(&f.metadata().unwrap(), 1 << 20),
            Err(FileError::NotRegular)
        );
        std::fs::remove_file(&p).unwrap();
    }
}
