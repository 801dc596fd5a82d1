//! The appliance's packs as the player uses them: which pack plays at
//! start (the library's current one, else its previous one, else the
//! built-in pack), the technicians' commands (`import`, `packs`,
//! `rollback`), and the thread that brings a pack imported while the
//! exhibit plays to the show.

use std::path::{Path, PathBuf};
use std::sync::mpsc::Sender;
use std::sync::Arc;
use std::time::Duration;

use lianpu_format::pack::parse_public_key;
use lianpu_packs::import::{Outcome, Policy, TrustedKey};
use lianpu_packs::watch::{self, Event, Service};
use lianpu_packs::Library;

use crate::args::DEFAULT_CONFIG;
use crate::control::Control;
use crate::library::{read_small_text, LoadedPack};
use crate::metrics::Metrics;

/// The demo key, whose secret half is in the repository: trusted for
/// imports only when staff pass `--demo`.
pub const DEMO_PUBLIC_KEY: &str = include_str!("../../content/sources/keys/demo.pub");
const DEMO_KEY_NAME: &str = "the DEMO key (--demo; its secret key is public)";

/// Where the packs are and whom they must come from.
#[derive(Clone, Debug)]
pub struct PackSettings {
    pub library: PathBuf,
    pub import_dir: Option<PathBuf>,
    pub policy: Policy,
    /// The pack the package installs read-only (signed with the demo
    /// key): played when the library has nothing that verifies.
    pub builtin: Option<PathBuf>,
    pub demo_trusted: bool,
    /// Trusted keys that could not be read: said on screen; the others
    /// still count.
    pub problems: Vec<String>,
}

impl PackSettings {
    /// From the config's `[packs]`, with `keys` (files) in place of the
    /// config's when given, and the demo key added with `demo`.
    pub fn new(packs: &lianpu_kiosk::Packs, keys: &[PathBuf], demo: bool) -> PackSettings {
        let files: Vec<PathBuf> = if keys.is_empty() {
            packs.keys.iter().map(PathBuf::from).collect()
        } else {
            keys.to_vec()
        };
        let mut trusted = Vec::new();
        let mut problems = Vec::new();
        let mut demo_named = false;
        let demo_key = parse_public_key(DEMO_PUBLIC_KEY).map(|k| k.to_base64());
        for f in &files {
            let text = match read_small_text(f, lianpu_format::pack::MAX_PUBLIC_KEY_BYTES) {
                Ok(t) => t,
                Err(e) => {
                    problems.push(format!("trusted key: {e}"));
                    continue;
                }
            };
            let key = match parse_public_key(&text) {
                Ok(k) => k.to_base64(),
                Err(e) => {
                    problems.push(format!("trusted key {}: {e}", f.display()));
                    continue;
                }
            };
            let name = f
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| f.display().to_string());
            // The demo key under another name is still the demo key.
            if demo_key.as_ref() == Ok(&key) {
                demo_named = true;
                trusted.push(TrustedKey {
                    name: format!("{name} (the DEMO key: its secret key is public)"),
                    text,
                });
                continue;
            }
            trusted.push(TrustedKey { name, text });
        }
        if demo {
            tracing::warn!(
                "{DEMO_KEY_NAME} is trusted: anyone can sign a pack this kiosk installs"
            );
            trusted.push(TrustedKey {
                name: DEMO_KEY_NAME.into(),
                text: DEMO_PUBLIC_KEY.into(),
            });
        }
        PackSettings {
            library: PathBuf::from(&packs.library),
            import_dir: packs.import.as_ref().map(PathBuf::from),
            policy: Policy {
                exhibit: packs.exhibit.clone(),
                keys: trusted,
            },
            builtin: packs.builtin.as_ref().map(PathBuf::from),
            demo_trusted: demo || demo_named,
            problems,
        }
    }

    /// Opens `path` as a pack signed by one of the trusted keys; returns
    /// it and its signer's name.
    pub fn open(&self, path: &Path) -> Result<(LoadedPack, String), crate::library::LoadError> {
        let keys = self.policy.key_texts();
        let (pack, signer) = LoadedPack::open_signed(path, &keys)?;
        Ok((pack, self.policy.keys[signer].name.clone()))
    }
}

/// The command line's changes to the config's `[packs]`: where the
/// library is and whom packs must come from.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Overrides {
    /// The pack library directory.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// A trusted public key file, in place of the config's keys (repeatable).
    #[arg(long = "trust")]
    pub trust: Vec<PathBuf>,
    /// Also trust the demo key. Its secret half is in the repository, so
    /// anyone can sign for it: for trying the player, never in a museum.
    #[arg(long)]
    pub demo: bool,
    /// The exhibit whose packs are accepted, in place of the config's
    /// `[packs] exhibit` (without either, the one the library holds).
    #[arg(long)]
    pub exhibit: Option<String>,
}

impl Overrides {
    pub fn settings(&self, packs: &lianpu_kiosk::Packs) -> PackSettings {
        let mut packs = packs.clone();
        if let Some(l) = &self.library {
            packs.library = l.display().to_string();
        }
        if let Some(e) = &self.exhibit {
            packs.exhibit = Some(e.clone());
        }
        PackSettings::new(&packs, &self.trust, self.demo)
    }

    /// The settings from `config` (strictly: a technician's command stops
    /// on a broken config or an unreadable key) or, where that file is
    /// absent, the defaults.
    pub fn settings_from(&self, config: &Path) -> anyhow::Result<PackSettings> {
        let packs = if config.exists() {
            crate::config::load_config(config)
                .map_err(anyhow::Error::msg)?
                .packs
        } else {
            lianpu_kiosk::Packs::default()
        };
        let s = self.settings(&packs);
        if !s.problems.is_empty() {
            anyhow::bail!("{}", s.problems.join("; "));
        }
        Ok(s)
    }
}

/// `import`: install a pack into the library as a stick would.
#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    pack: PathBuf,
    #[command(flatten)]
    library: Overrides,
    /// The kiosk config naming the library, exhibit and trusted keys.
    #[arg(long, default_value = DEFAULT_CONFIG)]
    config: PathBuf,
    /// Install it even if it is not newer than the installed pack.
    #[arg(long)]
    force: bool,
}

impl ImportArgs {
    pub fn run(self) -> anyhow::Result<()> {
        use anyhow::Context;
        let s = self.library.settings_from(&self.config)?;
        let lib = Library::open(&s.library)?;
        let shown = self.pack.display().to_string();
        let mut last = 0u64;
        let outcome = lianpu_packs::import(&lib, &self.pack, &s.policy, self.force, &mut |p| {
            let pct = 100 * p.done / p.total.max(1);
            if pct >= last + 25 {
                last = pct;
                eprintln!("{shown}: {pct}% of {} bytes", p.total);
            }
        })
        .with_context(|| format!("{shown}: refused; nothing installed changed"))?;
        match outcome {
            Outcome::Installed { summary, path } => println!(
                "installed {summary} as {}; a running player switches to it after its clip",
                path.display()
            ),
            Outcome::AlreadyCurrent { summary } => {
                println!("already installed, nothing to do: {summary}")
            }
        }
        Ok(())
    }
}

/// `packs` and `rollback`: the library named by a config and the command line.
#[derive(clap::Args, Debug)]
pub struct LibraryCommandArgs {
    #[command(flatten)]
    library: Overrides,
    #[arg(long, default_value = DEFAULT_CONFIG)]
    config: PathBuf,
}

impl LibraryCommandArgs {
    /// `packs`: prints the installed packs.
    pub fn list(self) -> anyhow::Result<()> {
        let s = self.library.settings_from(&self.config)?;
        for line in list(&s).map_err(anyhow::Error::msg)? {
            println!("{line}");
        }
        Ok(())
    }

    /// `rollback`: the previous pack plays again.
    pub fn rollback(self) -> anyhow::Result<()> {
        let s = self.library.settings_from(&self.config)?;
        let lib = Library::open(&s.library)?;
        let lock = lib.lock()?;
        let now = lib.rollback(&lock)?;
        drop(lock);
        println!(
            "rolled back: {} is current; a running player switches to it after its clip",
            now.display()
        );
        Ok(())
    }
}

/// The pack the exhibit starts on, and what staff should read about it.
pub struct Start {
    pub pack: Arc<LoadedPack>,
    /// Where it came from, for the staff screen: "current pack, signed by museum".
    pub source: String,
    /// Problems met on the way (a current pack that failed).
    pub notes: Vec<String>,
}

/// The library's current pack now (none when it has none, or its link
/// cannot be read), for [`spawn_imports`] to tell later changes by.
pub fn library_current(s: &PackSettings) -> Option<PathBuf> {
    Library::at(&s.library).current().ok().flatten()
}

/// The library's current pack, else its previous one, else the built-in
/// pack: the first that verifies. `Err` lists why none did.
pub fn choose_start(s: &PackSettings) -> Result<Start, Vec<String>> {
    let lib = Library::at(&s.library);
    let mut notes = Vec::new();
    // One read of the state: current and previous come from the same
    // file, and a damaged one is said once.
    let roles = match lib.state() {
        Ok(state) => [("current", state.current), ("previous", state.previous)],
        Err(e) => {
            notes.push(e.to_string());
            [("current", None), ("previous", None)]
        }
    };
    for (which, record) in roles {
        let Some(record) = record else {
            continue;
        };
        let path = lib.path_of(&record);
        match s.open(&path) {
            Ok((pack, signer)) => {
                let m = &pack.manifest;
                let source = format!(
                    "{which} pack {} {} (sequence {}), signed by {signer}",
                    m.name, m.version, m.sequence
                );
                if which != "current" {
                    notes.push(format!("playing the {source} instead"));
                }
                return Ok(Start {
                    pack: Arc::new(pack),
                    source,
                    notes,
                });
            }
            Err(e) => notes.push(format!("the {which} pack does not verify: {e}")),
        }
    }
    if let Some(builtin) = &s.builtin {
        // The built-in pack comes with the package, read-only, signed
        // with the demo key: it is trusted as part of the software, not
        // as an import.
        match LoadedPack::open_signed(builtin, &[DEMO_PUBLIC_KEY]) {
            Ok((pack, _)) => {
                let source = format!(
                    "built-in pack {} {} ({})",
                    pack.manifest.name,
                    pack.manifest.version,
                    builtin.display()
                );
                if !notes.is_empty() || lib.current().ok().flatten().is_some() {
                    notes.push(format!("playing the {source}"));
                }
                return Ok(Start {
                    pack: Arc::new(pack),
                    source,
                    notes,
                });
            }
            Err(e) => notes.push(format!("the built-in pack does not verify: {e}")),
        }
    }
    if notes.is_empty() {
        notes.push(format!(
            "no pack is installed in {} and there is no built-in pack",
            s.library.display()
        ));
    }
    Err(notes)
}

/// Watches the import directory and the library while the exhibit
/// plays; packs it installs, and packs a technician's `import` or
/// `rollback` makes current, are opened here (off the frame loop) and
/// handed to the show with its notices through `controls`. Returns the
/// service's force switch (staff's long press installs a pack refused as
/// not newer). `current` is the library's current pack as read before the
/// exhibit chose what to play ([`library_current`]).
pub fn spawn_imports(
    s: &PackSettings,
    current: Option<PathBuf>,
    controls: Sender<Control>,
    metrics: Option<Arc<Metrics>>,
) -> Arc<Service> {
    let (service, events) = Service::spawn(watch::Settings {
        library: s.library.clone(),
        import_dir: s.import_dir.clone(),
        policy: s.policy.clone(),
        rescan: Duration::from_secs(2),
        settle: Duration::from_millis(800),
        current,
    });
    let settings = s.clone();
    std::thread::Builder::new()
        .name("lianpu-import-bridge".into())
        .spawn(move || {
            // It verifies each new pack whole, as the import does.
            watch::lower_this_thread();
            while let Ok(event) = events.recv() {
                if let Some(m) = &metrics {
                    match &event {
                        Event::Done(Outcome::Installed { .. }) => m.import("installed"),
                        Event::Done(Outcome::AlreadyCurrent { .. }) => m.import("already_current"),
                        Event::Refused { .. } => m.import("refused"),
                        _ => {}
                    }
                }
                let sent = match event {
                    Event::Started { file } => {
                        controls.send(Control::Notice(Some(format!("importing {file}"))))
                    }
                    Event::Progress(p) => controls.send(Control::Notice(Some(format!(
                        "importing: {:.0}% of {:.1} MB",
                        100.0 * p.done as f64 / p.total.max(1) as f64,
                        p.total as f64 / 1e6
                    )))),
                    Event::Done(Outcome::Installed { summary, path }) => {
                        let _ = controls.send(Control::Notice(None));
                        match settings.open(&path) {
                            Ok((pack, _)) => {
                                let _ = controls.send(Control::Message(format!(
                                    "installed {summary}: it starts after this clip"
                                )));
                                controls.send(Control::Pack(Arc::new(pack)))
                            }
                            Err(e) => controls.send(Control::Message(format!(
                                "installed {summary}, but it does not open: {e}"
                            ))),
                        }
                    }
                    Event::Done(Outcome::AlreadyCurrent { summary }) => {
                        let _ = controls.send(Control::Notice(None));
                        controls.send(Control::Message(format!("already installed: {summary}")))
                    }
                    Event::CurrentChanged { path } => match settings.open(&path) {
                        Ok((pack, signer)) => {
                            let m = &pack.manifest;
                            let _ = controls.send(Control::Message(format!(
                                "the current pack is now {} {} (sequence {}, signed by {signer}): it starts after this clip",
                                m.name, m.version, m.sequence
                            )));
                            controls.send(Control::Pack(Arc::new(pack)))
                        }
                        Err(e) => controls.send(Control::Message(format!(
                            "the library's current pack changed to {}, but it does not verify, so the show keeps what it plays: {e}",
                            path.display()
                        ))),
                    },
                    Event::Refused { reason, stale } => {
                        let _ = controls.send(Control::Notice(None));
                        let hint = if stale {
                            "; a staff long press installs it anyway"
                        } else {
                            ""
                        };
                        controls.send(Control::Message(format!("import refused: {reason}{hint}")))
                    }
                };
                if sent.is_err() {
                    return;
                }
            }
        })
        .expect("a thread starts");
    Arc::new(service)
}

/// `lianpu-player packs`: every installed pack, which is current and
/// previous, and who signed it (verified from its head).
pub fn list(s: &PackSettings) -> Result<Vec<String>, String> {
    let lib = Library::at(&s.library);
    let state = lib.state().map_err(|e| e.to_string())?;
    let current = state.current.map(|r| lib.path_of(&r));
    let previous = state.previous.map(|r| lib.path_of(&r));
    let mut lines = Vec::new();
    for p in lib.installed().map_err(|e| e.to_string())? {
        let role = if Some(&p) == current.as_ref() {
            "current "
        } else if Some(&p) == previous.as_ref() {
            "previous"
        } else {
            "        "
        };
        let what = match lianpu_packs::read_head(&p, &s.policy) {
            Ok((_, summary)) => summary.to_string(),
            Err(e) => format!("NOT VERIFIED: {e}"),
        };
        let name = p.file_name().unwrap_or_default().to_string_lossy();
        lines.push(format!("{role}  {name}  {what}"));
    }
    if lines.is_empty() {
        lines.push(format!("no pack is installed in {}", s.library.display()));
    }
    if let Some(b) = &s.builtin {
        lines.push(format!(
            "built-in  {} ({})",
            b.display(),
            if b.is_file() {
                "played when no installed pack verifies"
            } else {
                "missing"
            }
        ));
    }
    Ok(lines)
}
