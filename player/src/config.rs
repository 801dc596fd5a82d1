//! The kiosk config as the player reads it (`kiosk.toml`), and
//! `check-config`, which lists every mistake in one with its line.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use lianpu_kiosk::KioskConfig;

use crate::args;

/// A config as read: its value, or why it could not be read.
pub type ConfigRead = Result<KioskConfig, String>;

/// Reads and checks `path` (no devices, windows or sound are touched).
pub fn load_config(path: &Path) -> ConfigRead {
    let text = crate::library::read_small_text(path, 1 << 20).map_err(|e| e.to_string())?;
    KioskConfig::parse(&text).map_err(|e| format!("{}:{}: {}", path.display(), e.line, e.message))
}

#[derive(clap::Args, Debug)]
pub struct CheckConfigArgs {
    config: PathBuf,
    #[arg(long)]
    pack: Option<PathBuf>,
    #[arg(long)]
    key: Option<PathBuf>,
}

impl CheckConfigArgs {
    /// Prints each mistake as `file:line: message`; an error when there is one.
    pub fn run(self) -> Result<()> {
        let shown = self.config.display().to_string();
        let text = crate::library::read_small_text(&self.config, 1 << 20)?;
        let mut mistakes = match KioskConfig::parse(&text) {
            Ok(c) => match &self.pack {
                Some(p) => {
                    let loaded = args::open_pack(p, self.key.as_deref())?;
                    let ids: Vec<&str> = loaded
                        .manifest
                        .characters
                        .iter()
                        .map(|c| c.id.as_str())
                        .collect();
                    c.check_against(&ids)
                }
                None => Vec::new(),
            },
            Err(e) => vec![e],
        };
        mistakes.sort_by_key(|m| m.line);
        for m in &mistakes {
            println!("{shown}:{}: {}", m.line, m.message);
        }
        if !mistakes.is_empty() {
            bail!("{shown}: {} mistake(s)", mistakes.len());
        }
        println!("{shown}: no mistakes");
        Ok(())
    }
}
