//! Command-line pieces that several of the player's commands share: a
//! pack file with the key it must be signed with, the default config, and
//! picture sizes. Each command's own arguments live beside the code that
//! runs it.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use crate::library::LoadedPack;

/// The config the technicians' commands read when none is named.
pub const DEFAULT_CONFIG: &str = "/etc/lianpu/kiosk.toml";

#[derive(clap::Args, Clone, Debug)]
pub struct PackArgs {
    #[arg(long)]
    pub pack: PathBuf,
    /// minisign public key: refuse a pack it did not sign.
    #[arg(long)]
    pub key: Option<PathBuf>,
}

impl PackArgs {
    pub fn open(&self) -> Result<LoadedPack> {
        open_pack(&self.pack, self.key.as_deref())
    }
}

/// `pack`, checked against the public key in the file `key` when given.
pub fn open_pack(pack: &Path, key: Option<&Path>) -> Result<LoadedPack> {
    let key = match key {
        Some(k) => Some(crate::library::read_small_text(
            k,
            lianpu_format::pack::MAX_PUBLIC_KEY_BYTES,
        )?),
        None => None,
    };
    Ok(LoadedPack::open(pack, key.as_deref())?)
}

/// `WIDTHxHEIGHT`, each side 16 to 8192 pixels.
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .context("--size is WIDTHxHEIGHT, e.g. 640x480")?;
    let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        bail!("--size {w}x{h}: each side must be 16 to 8192 pixels");
    }
    Ok((w, h))
}
