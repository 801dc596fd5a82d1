//! The import directory watched by its thread: a pack written into it is
//! noticed, imported and reported; a bad one is refused and reported; a
//! stale one waits for staff to force it; a technician's import or
//! rollback made beside it is noticed as a change of the current pack.

use crate::common;

use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use common::*;
use lianpu_packs::stick::REPORT;
use lianpu_packs::watch::{Event, Service, Settings};
use lianpu_packs::{import, Library, Outcome};

/// Events until one that `done` accepts, within a minute.
fn until(events: &Receiver<Event>, done: impl Fn(&Event) -> bool) -> Vec<Event> {
    let end = Instant::now() + Duration::from_secs(60);
    let mut seen = Vec::new();
    while Instant::now() < end {
        if let Ok(e) = events.recv_timeout(Duration::from_millis(200)) {
            let stop = done(&e);
            seen.push(e);
            if stop {
                return seen;
            }
        }
    }
    panic!("no such event within a minute; saw {seen:?}");
}

#[test]
fn packs_dropped_in_the_import_directory_are_imported_or_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let import_dir = tmp.path().join("import");
    std::fs::create_dir(&import_dir).unwrap();
    let library = tmp.path().join("library");
    let (service, events) = Service::spawn(Settings {
        library: library.clone(),
        import_dir: Some(import_dir.clone()),
        policy: policy.clone(),
        rescan: Duration::from_millis(300),
        settle: Duration::from_millis(200),
        current: None,
    });

    // Written under a hidden name and renamed, as sync tools do.
    let publish = |name: &str, bytes: &[u8]| {
        let tmp_name = import_dir.join(format!(".{name}.part"));
        std::fs::write(&tmp_name, bytes).unwrap();
        std::fs::rename(&tmp_name, import_dir.join(name)).unwrap();
    };
    publish("hall-2.lpk", &pack(EXHIBIT, 2, Some(&s.secret)));
    let seen = until(&events, |e| {
        matches!(e, Event::Done(_) | Event::Refused { .. })
    });
    assert!(matches!(seen[0], Event::Started { .. }), "{seen:?}");
    assert!(
        seen.iter().any(|e| matches!(e, Event::Progress(_))),
        "{seen:?}"
    );
    assert!(
        matches!(seen.last(), Some(Event::Done(Outcome::Installed { summary, .. })) if summary.sequence == 2),
        "{seen:?}"
    );
    let lib = Library::at(&library);
    assert_eq!(current_sequence(&lib, &policy), Some(2));
    let report = std::fs::read_to_string(import_dir.join(REPORT)).unwrap();
    assert!(
        report.contains("hall-2.lpk") && report.contains("installed"),
        "{report}"
    );

    // Replaced by a damaged newer release: refused, said, nothing changes.
    std::fs::remove_file(import_dir.join("hall-2.lpk")).unwrap();
    let mut bad = pack(EXHIBIT, 3, Some(&s.secret));
    let n = bad.len();
    bad[n - 2048] ^= 0x10;
    publish("hall-3.lpk", &bad);
    let seen = until(&events, |e| matches!(e, Event::Refused { .. }));
    match seen.last() {
        Some(Event::Refused { reason, stale }) => {
            assert!(!stale);
            assert!(reason.contains("hall-3.lpk"), "{reason}");
        }
        e => panic!("{e:?}"),
    }
    assert_eq!(current_sequence(&lib, &policy), Some(2));
    let report = std::fs::read_to_string(import_dir.join(REPORT)).unwrap();
    assert!(
        report.contains("refused") && report.contains("nothing installed changed"),
        "{report}"
    );

    // An older release waits for staff, then installs when forced.
    std::fs::remove_file(import_dir.join("hall-3.lpk")).unwrap();
    publish("hall-1.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    let seen = until(&events, |e| matches!(e, Event::Refused { .. }));
    assert!(
        matches!(seen.last(), Some(Event::Refused { stale: true, .. })),
        "{seen:?}"
    );
    // Nothing more happens while the stick stays in.
    assert!(events.recv_timeout(Duration::from_millis(1500)).is_err());
    assert_eq!(current_sequence(&lib, &policy), Some(2));
    service.force();
    let seen = until(&events, |e| matches!(e, Event::Done(_)));
    assert!(
        matches!(seen.last(), Some(Event::Done(Outcome::Installed { summary, .. })) if summary.sequence == 1),
        "{seen:?}"
    );
    assert_eq!(current_sequence(&lib, &policy), Some(1));
    // Its own installs are said once, as done, never again as a change.
    assert!(events.recv_timeout(Duration::from_millis(1000)).is_err());

    // Two packs at once: neither is read.
    publish("other.lpk", &pack(EXHIBIT, 9, Some(&s.secret)));
    let seen = until(&events, |e| matches!(e, Event::Refused { .. }));
    match seen.last() {
        Some(Event::Refused { reason, .. }) => assert!(reason.contains("2 packs"), "{reason}"),
        e => panic!("{e:?}"),
    }
    assert_eq!(current_sequence(&lib, &policy), Some(1));
}

/// A technician's `import` and `rollback` run beside the watcher (as the
/// CLI does, in another process): each new current pack is said once,
/// with its path, so the exhibit can switch to it; nothing else is said.
#[test]
fn a_current_pack_changed_beside_the_watcher_is_said() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let library = tmp.path().join("library");
    let lib = Library::open(&library).unwrap();
    let p1 = write(tmp.path(), "one.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    let p2 = write(tmp.path(), "two.lpk", &pack(EXHIBIT, 2, Some(&s.secret)));
    import(&lib, &p1, &policy, false, &mut |_| {}).unwrap();
    let (_service, events) = Service::spawn(Settings {
        library: library.clone(),
        import_dir: None,
        policy: policy.clone(),
        rescan: Duration::from_millis(300),
        settle: Duration::from_millis(200),
        current: lib.current().unwrap(),
    });
    // What was current when it started is no change.
    assert!(events.recv_timeout(Duration::from_millis(1000)).is_err());

    let installed = match import(&lib, &p2, &policy, false, &mut |_| {}).unwrap() {
        Outcome::Installed { path, .. } => path,
        o => panic!("{o:?}"),
    };
    let seen = until(&events, |e| matches!(e, Event::CurrentChanged { .. }));
    assert_eq!(
        seen,
        vec![Event::CurrentChanged {
            path: installed.clone()
        }]
    );

    let lock = lib.lock().unwrap();
    let back = lib.rollback(&lock).unwrap();
    drop(lock);
    assert_ne!(back, installed);
    let seen = until(&events, |e| matches!(e, Event::CurrentChanged { .. }));
    assert_eq!(seen, vec![Event::CurrentChanged { path: back }]);
    assert!(events.recv_timeout(Duration::from_millis(1000)).is_err());
    assert_eq!(current_sequence(&lib, &policy), Some(1));
}

/// A technician's rollback made while the watcher waits for the import
/// directory to settle (its first look, at start, always does) is said
/// too: the thread used to read the library's current pack again after
/// each look at the directory and took the rollback for its own, so the
/// running show never switched (the player's rollback test failed this
/// way under load).
#[test]
fn a_rollback_while_the_import_directory_settles_is_said() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let library = tmp.path().join("library");
    let lib = Library::open(&library).unwrap();
    let import_dir = tmp.path().join("import");
    std::fs::create_dir(&import_dir).unwrap();
    for (name, sequence) in [("one.lpk", 1), ("two.lpk", 2)] {
        let p = write(tmp.path(), name, &pack(EXHIBIT, sequence, Some(&s.secret)));
        import(&lib, &p, &policy, false, &mut |_| {}).unwrap();
    }
    let settle = Duration::from_secs(3);
    let (_service, events) = Service::spawn(Settings {
        library: library.clone(),
        import_dir: Some(import_dir.clone()),
        policy: policy.clone(),
        rescan: Duration::from_millis(300),
        settle,
        current: lib.current().unwrap(),
    });
    // Well inside the first look's settling time.
    std::thread::sleep(Duration::from_millis(500));
    let lock = lib.lock().unwrap();
    let back = lib.rollback(&lock).unwrap();
    drop(lock);
    let seen = until(&events, |e| matches!(e, Event::CurrentChanged { .. }));
    assert_eq!(seen, vec![Event::CurrentChanged { path: back }]);
    assert_eq!(current_sequence(&lib, &policy), Some(1));
}

/// A rollback made after the player read the library's current pack and
/// before its import thread ran (it starts after the GPU, at nice 19) is
/// said: the thread starts from what the player read, not from what it
/// finds. Reading it in the thread took the rollback for the start, and
/// the running show never switched (the player's rollback test failed so
/// in every full run of this session, also on the code before it).
#[test]
fn a_rollback_before_the_watcher_starts_is_said() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let library = tmp.path().join("library");
    let lib = Library::open(&library).unwrap();
    for (name, sequence) in [("one.lpk", 1), ("two.lpk", 2)] {
        let p = write(tmp.path(), name, &pack(EXHIBIT, sequence, Some(&s.secret)));
        import(&lib, &p, &policy, false, &mut |_| {}).unwrap();
    }
    let chosen = lib.current().unwrap();
    let lock = lib.lock().unwrap();
    let back = lib.rollback(&lock).unwrap();
    drop(lock);
    let (_service, events) = Service::spawn(Settings {
        library: library.clone(),
        import_dir: None,
        policy: policy.clone(),
        rescan: Duration::from_millis(300),
        settle: Duration::from_millis(200),
        current: chosen,
    });
    let seen = until(&events, |e| matches!(e, Event::CurrentChanged { .. }));
    assert_eq!(seen, vec![Event::CurrentChanged { path: back }]);
}
