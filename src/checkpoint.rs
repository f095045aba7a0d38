//! Checkpoints: the complete state of a run in one file, written atomically,
//! from which `grains run --resume DIR` continues bit for bit.
//!
//! What goes in is decided by the plugins: each registers the resources (and
//! entity components) it owns with [`crate::SimBuilder::persist`] (or
//! [`crate::SimBuilder::persist_with`] /
//! [`crate::SimBuilder::persist_components`]) under a key, and a checkpoint
//! is the map key → the value's postcard bytes, behind a header naming the
//! grains version, the format version, the resolved scenario and the thread
//! count. A key in the file that the resumed simulation did not register, or
//! one it registered that the file lacks, is refused, as is a file from
//! another version or scenario, a truncated or corrupted one (a checksum
//! covers every byte). See `docs/checkpoint.md`.
//!
//! File layout: the magic `GRAINSCK`, the format version (u32 LE), the
//! header length (u64 LE) and the postcard header, the body length (u64 LE)
//! and the postcard body (the map), then the FNV-1a 64 checksum of all the
//! preceding bytes (u64 LE).

use crate::error::GrainsError;
use bevy_ecs::component::Mutable;
use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryFilter;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// The first bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"GRAINSCK";
/// Version of the file layout and of the header; bumped on any change
/// (3: the neighbour list's pairs no longer hold the linear law's dashpot,
/// which the contact model derives; 4: the disk–disk tangential springs
/// are scalars along each pair's tangent, not vectors). An older file is
/// refused with its format number, not converted.
pub const FORMAT_VERSION: u32 = 4;
/// The checkpoint's file name in a run folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";

/// Who wrote a checkpoint and for what.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Header {
    /// `CARGO_PKG_VERSION` of the grains that wrote it.
    pub grains_version: String,
    /// The resolved scenario (`LoadedScenario::resolved_ron`) of the run.
    pub scenario: String,
    /// Where the scenario came from when the run started.
    pub origin: String,
    /// Worker threads of the run.
    pub threads: usize,
    /// The step the checkpoint was taken at.
    pub step: u64,
    /// The phase at that step (`prepare`, `warmup`, `measure`).
    pub phase: String,
}

/// A checkpoint in memory: the header and, per registered key, the
/// postcard bytes of its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// Who wrote it and for what.
    pub header: Header,
    /// Key → serialised value.
    pub entries: BTreeMap<String, Vec<u8>>,
}

/// Save one registered value out of the world.
pub(crate) type SaveFn = Box<dyn Fn(&mut World) -> Result<Vec<u8>, String> + Send + Sync>;
/// Restore one registered value into the world.
pub(crate) type LoadFn = Box<dyn Fn(&mut World, &[u8]) -> Result<(), String> + Send + Sync>;
/// Merge a saved value into the one a resumed build inserted (see
/// [`crate::SimBuilder::persist_with`]).
pub type RestoreFn<R> = fn(&mut R, R) -> Result<(), String>;
/// Check that bytes decode as the registered type, without applying them.
pub(crate) type CheckFn = fn(&[u8]) -> Result<(), String>;

/// One value registered for checkpoints.
pub(crate) struct Persisted {
    pub key: String,
    pub plugin: String,
    pub save: SaveFn,
    pub load: LoadFn,
    pub check: CheckFn,
}

/// The [`CheckFn`] of a type.
pub(crate) fn check_fn<T: DeserializeOwned>() -> CheckFn {
    |b| decode::<T>(b).map(|_| ())
}

fn encode<T: Serialize>(v: &T) -> Result<Vec<u8>, String> {
    postcard::to_stdvec(v).map_err(|e| e.to_string())
}

/// Decode a whole value: bytes left over mean the bytes are not this type.
fn decode<T: DeserializeOwned>(b: &[u8]) -> Result<T, String> {
    let (v, rest) = postcard::take_from_bytes(b).map_err(|e| e.to_string())?;
    if !rest.is_empty() {
        return Err(format!(
            "{} bytes left over after the value: not the registered type",
            rest.len()
        ));
    }
    Ok(v)
}

/// Save and restore functions of a resource; `restore` receives the value
/// in the world (as the resumed simulation built it) and the saved one.
pub(crate) fn resource_fns<R>(restore: Option<RestoreFn<R>>) -> (SaveFn, LoadFn)
where
    R: Resource + Component<Mutability = Mutable> + Serialize + DeserializeOwned,
{
    let name = std::any::type_name::<R>();
    let save: SaveFn = Box::new(move |w: &mut World| {
        let r = w
            .get_resource::<R>()
            .ok_or_else(|| format!("resource {name} is missing from the world"))?;
        encode(r)
    });
    let load: LoadFn = Box::new(move |w: &mut World, b: &[u8]| {
        let saved: R = decode(b)?;
        match (restore, w.get_resource_mut::<R>()) {
            (Some(f), Some(mut cur)) => f(&mut cur, saved),
            (_, Some(mut cur)) => {
                *cur = saved;
                Ok(())
            }
            (_, None) => {
                w.insert_resource(saved);
                Ok(())
            }
        }
    });
    (save, load)
}

/// Save and restore functions of the components `C` of the entities that
/// match `F`, in the order the query visits them (fixed by the build, which
/// a resumed simulation repeats).
pub(crate) fn component_fns<C, F>() -> (SaveFn, LoadFn)
where
    C: Component<Mutability = Mutable> + Serialize + DeserializeOwned,
    F: QueryFilter + 'static,
{
    let save: SaveFn = Box::new(|w: &mut World| {
        let mut q = w.query_filtered::<&C, F>();
        let v: Vec<&C> = q.iter(w).collect();
        encode(&v)
    });
    let load: LoadFn = Box::new(|w: &mut World, b: &[u8]| {
        let saved: Vec<C> = decode(b)?;
        let mut q = w.query_filtered::<&mut C, F>();
        let n = q.iter(w).count();
        if n != saved.len() {
            return Err(format!(
                "the checkpoint holds {} of these entities, the simulation has {n}",
                saved.len()
            ));
        }
        for (mut c, s) in q.iter_mut(w).zip(saved) {
            *c = s;
        }
        Ok(())
    });
    (save, load)
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn bad(path: &Path, message: impl Into<String>) -> GrainsError {
    GrainsError::Checkpoint {
        path: path.display().to_string(),
        message: message.into(),
    }
}

impl Checkpoint {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let h = encode(&self.header)?;
        let b = encode(&self.entries)?;
        let mut out = Vec::with_capacity(h.len() + b.len() + 36);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(h.len() as u64).to_le_bytes());
        out.extend_from_slice(&h);
        out.extend_from_slice(&(b.len() as u64).to_le_bytes());
        out.extend_from_slice(&b);
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    /// Parse a checkpoint file's bytes (`path` names it in errors). The
    /// magic, the format version and the grains version are checked before
    /// anything else, then the length and the checksum, then the body.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, GrainsError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(bad(
                path,
                "not a grains checkpoint (the file does not start with GRAINSCK)",
            ));
        }
        let mut at = MAGIC.len();
        let truncated = |what: &str| {
            bad(
                path,
                format!(
                    "truncated checkpoint: the file ends inside its {what} ({} bytes); it was not written completely",
                    bytes.len()
                ),
            )
        };
        let take = |at: &mut usize, n: usize, what: &str| -> Result<&[u8], GrainsError> {
            let s = bytes
                .get(*at..at.checked_add(n).ok_or_else(|| truncated(what))?)
                .ok_or_else(|| truncated(what))?;
            *at += n;
            Ok(s)
        };
        let format = u32::from_le_bytes(take(&mut at, 4, "format version")?.try_into().unwrap());
        if format != FORMAT_VERSION {
            return Err(bad(
                path,
                format!(
                    "checkpoint format {format}, this grains ({}) reads format {FORMAT_VERSION} only",
                    env!("CARGO_PKG_VERSION")
                ),
            ));
        }
        let hl = u64::from_le_bytes(take(&mut at, 8, "header length")?.try_into().unwrap());
        let hb = take(&mut at, usize::try_from(hl).unwrap_or(usize::MAX), "header")?;
        let header: Header =
            decode(hb).map_err(|e| bad(path, format!("corrupt checkpoint header: {e}")))?;
        if header.grains_version != env!("CARGO_PKG_VERSION") {
            return Err(bad(
                path,
                format!(
                    "written by grains {}, this is grains {}: a checkpoint is only resumed by the version that wrote it",
                    header.grains_version,
                    env!("CARGO_PKG_VERSION")
                ),
            ));
        }
        let bl = u64::from_le_bytes(take(&mut at, 8, "body length")?.try_into().unwrap());
        let bb = take(&mut at, usize::try_from(bl).unwrap_or(usize::MAX), "body")?;
        let end = at;
        let sum = u64::from_le_bytes(take(&mut at, 8, "checksum")?.try_into().unwrap());
        if at != bytes.len() {
            return Err(bad(
                path,
                format!(
                    "corrupt checkpoint: {} bytes after its end",
                    bytes.len() - at
                ),
            ));
        }
        if fnv1a(&bytes[..end]) != sum {
            return Err(bad(
                path,
                "corrupt checkpoint: the checksum does not match its contents",
            ));
        }
        let entries: BTreeMap<String, Vec<u8>> =
            decode(bb).map_err(|e| bad(path, format!("corrupt checkpoint body: {e}")))?;
        Ok(Self { header, entries })
    }

    /// Read and parse a checkpoint file.
    pub fn read(path: &Path) -> Result<Self, GrainsError> {
        let bytes = std::fs::read(path).map_err(|e| {
            bad(
                path,
                if e.kind() == std::io::ErrorKind::NotFound {
                    "no checkpoint here (a run writes one every `run.checkpoint_every` steps and when it is interrupted)".to_string()
                } else {
                    format!("cannot read the checkpoint: {e}")
                },
            )
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Write the checkpoint atomically: into a temporary file in the same
    /// folder, flushed to disk, renamed over `path`, and the folder synced,
    /// so that `path` always holds a complete checkpoint. Returns the size.
    pub fn write(&self, path: &Path) -> Result<u64, GrainsError> {
        let bytes = self
            .to_bytes()
            .map_err(|m| bad(path, format!("cannot encode the checkpoint: {m}")))?;
        let io = |e: std::io::Error| GrainsError::Io {
            message: format!("cannot write the checkpoint: {e}"),
            path: path.display().to_string(),
        };
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = std::path::PathBuf::from(tmp);
        {
            let mut f = std::fs::File::create(&tmp).map_err(io)?;
            f.write_all(&bytes).map_err(io)?;
            f.sync_all().map_err(io)?;
        }
        std::fs::rename(&tmp, path).map_err(io)?;
        if let Some(dir) = path.parent() {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            // make the rename itself durable (directories open read-only on Unix)
            if let Ok(d) = std::fs::File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(bytes.len() as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut entries = BTreeMap::new();
        entries.insert("a".to_string(), vec![1, 2, 3]);
        entries.insert("b".to_string(), vec![]);
        Checkpoint {
            header: Header {
                grains_version: env!("CARGO_PKG_VERSION").into(),
                scenario: "()".into(),
                origin: "test".into(),
                threads: 1,
                step: 7,
                phase: "prepare".into(),
            },
            entries,
        }
    }

    #[test]
    fn bytes_round_trip_and_every_truncation_is_refused() {
        let c = sample();
        let b = c.to_bytes().unwrap();
        let p = Path::new("x");
        assert_eq!(Checkpoint::from_bytes(&b, p).unwrap(), c);
        for n in 0..b.len() {
            let e = Checkpoint::from_bytes(&b[..n], p).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{e}");
        }
        // any flipped byte past the version fields is caught
        for k in 12..b.len() {
            let mut t = b.clone();
            t[k] ^= 0x40;
            assert!(Checkpoint::from_bytes(&t, p).is_err(), "byte {k}");
        }
    }
}
