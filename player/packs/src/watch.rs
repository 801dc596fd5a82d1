//! The import directory and the library, watched: a thread that notices a
//! stick (or a sync tool's new file), waits for it to settle, imports its
//! pack and says what happened, while the exhibit keeps playing; and that
//! notices when a technician's `import` or `rollback` (another process)
//! changes the library's current pack.
//!
//! inotify (through `notify`) wakes the thread at once for files written
//! into either directory; a stick mounted on the import directory changes
//! no inode inotify watches, so both are also looked at every `rescan`.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use crate::import::{import, ImportError, Outcome, Policy, Progress};
use crate::stick::{find_pack, write_report};
use crate::store::Library;

#[derive(Clone, Debug)]
pub struct Settings {
    pub library: PathBuf,
    /// Where sticks are mounted; `None`: only the library is watched.
    pub import_dir: Option<PathBuf>,
    pub policy: Policy,
    /// How often the directory is looked at without being woken.
    pub rescan: Duration,
    /// How long a directory must stay unchanged before it is read.
    pub settle: Duration,
    /// The library's current pack as the caller read it when it chose
    /// what to play: any other is a change to say. (Read by the thread
    /// instead, at nice 19 and after the player's GPU start, a rollback
    /// made in between was taken as the start and never said.)
    pub current: Option<PathBuf>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    /// A pack was found and its import began.
    Started {
        file: String,
    },
    Progress(Progress),
    Done(Outcome),
    /// Nothing installed changed, for this reason.
    Refused {
        reason: String,
        stale: bool,
    },
    /// Another process (a technician's `import` or `rollback`) made this
    /// pack the library's current one.
    CurrentChanged {
        path: PathBuf,
    },
}

/// The watching thread's switch for staff; it stops once the receiver of
/// its events is dropped.
pub struct Service {
    force: Sender<()>,
}

impl Service {
    /// Installs the pack last refused as not newer (staff asked for it).
    pub fn force(&self) {
        let _ = self.force.send(());
    }

    /// Starts watching; returns the switch and what the thread says.
    pub fn spawn(settings: Settings) -> (Service, Receiver<Event>) {
        let (events_tx, events) = mpsc::channel();
        let (force, force_rx) = mpsc::channel();
        std::thread::Builder::new()
            .name("lianpu-import".into())
            .spawn(move || {
                lower_this_thread();
                run(settings, events_tx, force_rx)
            })
            .expect("a thread starts");
        (Service { force }, events)
    }
}

/// Puts the calling thread at the lowest CPU priority (nice 19): an
/// import hashes and copies as fast as the disk goes, and on a small
/// kiosk that would take the frame loop's cores; at nice 19 it takes
/// what the show leaves. Linux applies nice per thread.
pub fn lower_this_thread() {
    let tid = rustix::thread::gettid();
    if let Err(e) = rustix::process::setpriority_process(Some(tid), 19) {
        tracing::debug!("the import thread keeps its priority ({e})");
    }
}

/// One entry as far as noticing a change: name, inode, size, time (s, ns).
type Seen = (String, u64, u64, i64, i64);

/// What the directory holds, as far as deciding whether to look again:
/// its filesystem, and each visible entry's name, inode, size and time.
fn fingerprint(dir: &Path) -> Option<Vec<Seen>> {
    use std::os::unix::fs::MetadataExt;
    let here = std::fs::metadata(dir).ok()?;
    let mut v = vec![(String::new(), here.dev(), here.ino(), 0, 0)];
    for e in std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || name == crate::stick::REPORT {
            continue;
        }
        if let Ok(m) = std::fs::metadata(e.path()) {
            v.push((name, m.ino(), m.len(), m.mtime(), m.mtime_nsec()));
        } else {
            v.push((name, 0, 0, 0, 0));
        }
    }
    v.sort();
    Some(v)
}

fn run(settings: Settings, events: Sender<Event>, force: Receiver<()>) {
    let (wake_tx, wake) = mpsc::channel();
    // Kept for the thread's life: dropping it stops the watch.
    let _watcher = {
        use notify::Watcher;
        let mut w = notify::recommended_watcher(move |_| {
            let _ = wake_tx.send(());
        });
        match &mut w {
            Ok(w) => {
                for dir in settings.import_dir.iter().chain([&settings.library]) {
                    if let Err(e) = w.watch(dir, notify::RecursiveMode::NonRecursive) {
                        tracing::info!(
                            "not watching {} with inotify ({e}); looking every {:?}",
                            dir.display(),
                            settings.rescan
                        );
                    }
                }
            }
            Err(e) => tracing::warn!(
                "inotify is not available ({e}); looking every {:?}",
                settings.rescan
            ),
        }
        w
    };
    let library = Library::at(&settings.library);
    // What was current when the exhibit chose what to play; a change
    // this thread did not make is a technician's.
    let mut current = settings.current.clone();
    let mut handled = None;
    let mut stale: Option<PathBuf> = None;
    // A stick already in at start is looked at at once.
    let mut first = true;
    loop {
        if !first {
            let woken = wake.recv_timeout(settings.rescan);
            if matches!(woken, Err(RecvTimeoutError::Disconnected)) {
                std::thread::sleep(settings.rescan);
            }
        }
        first = false;
        while wake.try_recv().is_ok() {}
        match library.current() {
            Ok(now) if now != current => {
                current = now.clone();
                if let Some(path) = now {
                    tracing::info!("the library's current pack is now {}", path.display());
                    if events.send(Event::CurrentChanged { path }).is_err() {
                        return;
                    }
                }
            }
            Ok(_) => {}
            Err(e) => tracing::debug!("the library's current link: {e}"),
        }
        let Some(import_dir) = settings.import_dir.as_deref() else {
            continue;
        };
        if force.try_recv().is_ok() {
            if let Some(p) = stale.take() {
                match handle(&settings, import_dir, &p, true, &events) {
                    Ok(Handled::Installed(path)) => current = Some(path),
                    Ok(_) => {}
                    Err(()) => return,
                }
            }
        }
        let seen = fingerprint(import_dir);
        if seen == handled {
            continue;
        }
        // A stick being mounted or a file still being written: wait until
        // the directory holds still.
        let settle_from = Instant::now();
        std::thread::sleep(settings.settle);
        let now = fingerprint(import_dir);
        if now != seen {
            tracing::debug!(
                "import directory still changing after {:?}",
                settle_from.elapsed()
            );
            continue;
        }
        handled = now;
        if handled.is_none() {
            continue;
        }
        stale = None;
        match find_pack(import_dir) {
            Ok(None) => {}
            Ok(Some(pack)) => match handle(&settings, import_dir, &pack, false, &events) {
                // This thread's own install was said as `Done`, not as a
                // change of the current pack.
                Ok(Handled::Installed(path)) => current = Some(path),
                Ok(Handled::Stale) => stale = Some(pack),
                Ok(Handled::Other) => {}
                Err(()) => return,
            },
            Err(e) => {
                if refuse(import_dir, &e, false, &events).is_err() {
                    return;
                }
            }
        }
        // `current` is left as it was otherwise: a technician's import or
        // rollback made while this thread settled or imported is a change
        // the next turn says (reading the library here swallowed it).
        // The report written back changes nothing that is looked at.
        handled = fingerprint(import_dir);
    }
}

fn refuse(
    dir: &Path,
    why: &dyn std::fmt::Display,
    stale: bool,
    events: &Sender<Event>,
) -> Result<(), ()> {
    let reason = why.to_string();
    tracing::warn!("import refused: {reason}");
    report(
        dir,
        &format!("refused: {reason}\nnothing installed changed\n"),
    );
    events
        .send(Event::Refused { reason, stale })
        .map_err(|_| ())
}

/// What an import from the import directory did to the library.
enum Handled {
    /// It made this pack the current one.
    Installed(PathBuf),
    /// Refused only as not newer: staff may force it.
    Stale,
    /// Nothing changed (refused, or already current).
    Other,
}

/// Imports `pack`; `Err` once nobody listens for the events.
fn handle(
    settings: &Settings,
    import_dir: &Path,
    pack: &Path,
    force: bool,
    events: &Sender<Event>,
) -> Result<Handled, ()> {
    let file = pack
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    tracing::info!(
        "importing {}{}",
        pack.display(),
        if force { " (forced)" } else { "" }
    );
    events
        .send(Event::Started { file: file.clone() })
        .map_err(|_| ())?;
    let result = Library::open(&settings.library)
        .map_err(ImportError::from)
        .and_then(|lib| {
            import(&lib, pack, &settings.policy, force, &mut |p| {
                let _ = events.send(Event::Progress(p));
            })
        });
    match result {
        Ok(outcome) => {
            let line = match &outcome {
                Outcome::Installed { summary, .. } => format!("installed: {summary}"),
                Outcome::AlreadyCurrent { summary } => {
                    format!("already installed, nothing to do: {summary}")
                }
            };
            tracing::info!("{file}: {line}");
            report(import_dir, &format!("found: {file}\nverified and {line}\n"));
            let handled = match &outcome {
                Outcome::Installed { path, .. } => Handled::Installed(path.clone()),
                Outcome::AlreadyCurrent { .. } => Handled::Other,
            };
            events.send(Event::Done(outcome)).map_err(|_| ())?;
            Ok(handled)
        }
        Err(e) => {
            let stale = e.is_stale();
            refuse(import_dir, &format!("{file}: {e}"), stale, events)?;
            Ok(if stale {
                Handled::Stale
            } else {
                Handled::Other
            })
        }
    }
}

fn report(dir: &Path, body: &str) {
    let text = format!("Lianpu kiosk import report\n\n{body}");
    if let Err(e) = write_report(dir, &text) {
        tracing::debug!("no report written to {} ({e})", dir.display());
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_import_thread_runs_at_the_lowest_priority() {
        let nice = std::thread::spawn(|| {
            super::lower_this_thread();
            rustix::process::getpriority_process(Some(rustix::thread::gettid())).unwrap()
        })
        .join()
        .unwrap();
        assert_eq!(nice, 19);
        // Only that thread: the caller's own priority is as it was.
        let here = rustix::process::getpriority_process(Some(rustix::thread::gettid())).unwrap();
        assert!(here < 19, "{here}");
    }
}
