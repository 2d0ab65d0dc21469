//! The one reader for every file a scene pulls in (the scene itself, meshes, glTF buffers,
//! CSV terrain, protocol profiles): regular files only, never blocking, size-capped per kind.
//!
//! Every input is untrusted. A path can name a FIFO (an `open` that blocks forever, a read
//! that never ends), a character device such as `/dev/zero` (endless bytes), a directory, or
//! a sparse file that claims gigabytes. So the file is opened with `O_NONBLOCK` (a FIFO's
//! open returns at once instead of waiting for a writer), `fstat`ed on the opened
//! descriptor (no race with a rename between check and open), refused unless it is a
//! regular file, refused when its size is over the cap of its [`InputKind`], and read
//! through `take(cap + 1)` so a file that grows while being read cannot exceed the cap
//! either. Symlinks to regular files are followed: the check is on what is opened.

use std::fmt;
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

const MIB: u64 = 1024 * 1024;

/// Largest scene file, bytes (a 65 535-waypoint mission is about 4 MiB of TOML).
pub const SCENE_MAX_BYTES: u64 = 16 * MIB;
/// Largest mesh file (OBJ, STL, glTF JSON, GLB), bytes.
pub const MESH_MAX_BYTES: u64 = 128 * MIB;
/// Largest external glTF buffer (`.bin`) or decoded `data:` URI, bytes.
pub const BUFFER_MAX_BYTES: u64 = 256 * MIB;
/// Largest CSV terrain file, bytes (the point cap, 4 000 000 heights, fits in it).
pub const TERRAIN_MAX_BYTES: u64 = 64 * MIB;
/// Largest RS400 protocol profile, bytes (the built-in profile is about 2 KiB).
pub const PROFILE_MAX_BYTES: u64 = MIB;
/// A MAVLink signing key file: 64 hex digits or a passphrase, never more than a line.
pub const SIGNING_KEY_MAX_BYTES: u64 = 4096;

/// What a file is read as; each kind has its own size cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A scene (TOML).
    Scene,
    /// A mesh file.
    Mesh,
    /// A glTF buffer.
    Buffer,
    /// A CSV heightmap.
    Terrain,
    /// An RS400 protocol profile (TOML).
    Profile,
    /// A MAVLink 2 signing key (`--mavlink-signing-key`).
    SigningKey,
}

impl InputKind {
    /// The size cap, bytes.
    pub const fn max_bytes(self) -> u64 {
        match self {
            Self::Scene => SCENE_MAX_BYTES,
            Self::Mesh => MESH_MAX_BYTES,
            Self::Buffer => BUFFER_MAX_BYTES,
            Self::Terrain => TERRAIN_MAX_BYTES,
            Self::Profile => PROFILE_MAX_BYTES,
            Self::SigningKey => SIGNING_KEY_MAX_BYTES,
        }
    }

    /// What the file is, for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Scene => "scene file",
            Self::Mesh => "mesh file",
            Self::Buffer => "glTF buffer",
            Self::Terrain => "terrain file",
            Self::Profile => "protocol profile",
            Self::SigningKey => "MAVLink signing key file",
        }
    }
}

/// Why a file was not read. The message names the path; the caller names the referring place.
#[derive(Debug)]
pub struct InputError {
    /// The file.
    pub path: PathBuf,
    /// What it was to be read as.
    pub kind: InputKind,
    /// What went wrong.
    pub why: InputProblem,
}

/// The ways reading an input file fails.
#[derive(Debug)]
pub enum InputProblem {
    /// Not a regular file: what it is instead ("a FIFO", "a character device", …).
    NotRegular(&'static str),
    /// Larger than the cap of its kind.
    TooLarge {
        /// Its size (or at least cap + 1 when it grew while being read).
        size: u64,
        /// The cap.
        max: u64,
    },
    /// The OS refused (not found, permission, I/O error).
    Io(std::io::Error),
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (p, k) = (self.path.display(), self.kind.name());
        match &self.why {
            InputProblem::NotRegular(what) => {
                write!(
                    f,
                    "{p} is {what}, not a regular file (a {k} must be a file)"
                )
            }
            InputProblem::TooLarge { size, max } if *max < MIB => write!(
                f,
                "{p} has {size} bytes, more than the {max} bytes a {k} may have"
            ),
            InputProblem::TooLarge { size, max } => write!(
                f,
                "{p} has {size} bytes, more than the {max} bytes ({} MiB) a {k} may have",
                max / MIB
            ),
            InputProblem::Io(e) if e.kind() == std::io::ErrorKind::NotFound => {
                write!(f, "{k} not found: tried {p}")
            }
            InputProblem::Io(e) => write!(f, "cannot read {k} {p}: {e}"),
        }
    }
}

impl std::error::Error for InputError {}

impl InputError {
    /// True when the file does not exist.
    pub fn is_not_found(&self) -> bool {
        matches!(&self.why, InputProblem::Io(e) if e.kind() == std::io::ErrorKind::NotFound)
    }
}

/// Reads a whole regular file of at most `kind.max_bytes()` bytes (see the module doc).
pub fn read(path: &Path, kind: InputKind) -> Result<Vec<u8>, InputError> {
    read_capped(path, kind, kind.max_bytes())
}

/// [`read`] with an explicit cap (a caller with a tighter budget, e.g. the bytes a glTF
/// buffer declares).
pub fn read_capped(path: &Path, kind: InputKind, max: u64) -> Result<Vec<u8>, InputError> {
    let fail = |why| InputError {
        path: path.to_path_buf(),
        kind,
        why,
    };
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(nix::fcntl::OFlag::O_NONBLOCK.bits())
        .open(path)
        .map_err(|e| fail(InputProblem::Io(e)))?;
    let meta = file.metadata().map_err(|e| fail(InputProblem::Io(e)))?;
    let ft = meta.file_type();
    if !ft.is_file() {
        let what = if ft.is_dir() {
            "a directory"
        } else if ft.is_fifo() {
            "a FIFO"
        } else if ft.is_char_device() {
            "a character device"
        } else if ft.is_block_device() {
            "a block device"
        } else if ft.is_socket() {
            "a socket"
        } else {
            "not a file"
        };
        return Err(fail(InputProblem::NotRegular(what)));
    }
    // The size is checked before anything is allocated: a sparse 6 GiB file costs nothing.
    if meta.len() > max {
        return Err(fail(InputProblem::TooLarge {
            size: meta.len(),
            max,
        }));
    }
    let mut buf = Vec::with_capacity(meta.len() as usize);
    file.take(max.saturating_add(1))
        .read_to_end(&mut buf)
        .map_err(|e| fail(InputProblem::Io(e)))?;
    if buf.len() as u64 > max {
        return Err(fail(InputProblem::TooLarge {
            size: buf.len() as u64,
            max,
        }));
    }
    Ok(buf)
}

/// [`read`], then UTF-8; a file that is not UTF-8 is reported with the offset of its first
/// bad byte.
pub fn read_text(path: &Path, kind: InputKind) -> Result<String, TextError> {
    let bytes = read(path, kind).map_err(TextError::Input)?;
    String::from_utf8(bytes).map_err(TextError::Utf8)
}

/// Why [`read_text`] failed.
#[derive(Debug)]
pub enum TextError {
    /// The file could not be read (see [`InputError`]).
    Input(InputError),
    /// The file is not UTF-8.
    Utf8(std::string::FromUtf8Error),
}

impl fmt::Display for TextError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Utf8(e) => write!(
                f,
                "not UTF-8 text: byte 0x{:02x} at offset {}",
                e.as_bytes()
                    .get(e.utf8_error().valid_up_to())
                    .copied()
                    .unwrap_or(0),
                e.utf8_error().valid_up_to()
            ),
        }
    }
}

impl std::error::Error for TextError {}
