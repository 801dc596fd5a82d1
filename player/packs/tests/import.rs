//! Importing real packs from real files: what is installed, what is
//! refused and why, and that a refusal changes nothing installed.

use crate::common;

use common::*;
use lianpu_format::pack::PackError;
use lianpu_packs::{import, ImportError, Library, Outcome, Policy, TrustedKey};

fn quiet() -> impl FnMut(lianpu_packs::Progress) {
    |_| {}
}

fn installed_bytes(lib: &Library) -> Vec<u8> {
    std::fs::read(lib.current().unwrap().unwrap()).unwrap()
}

#[test]
fn installs_keeps_the_previous_and_rolls_back() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    assert_eq!(current_sequence(&lib, &policy), None);

    let one = write(tmp.path(), "one.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    let two = write(tmp.path(), "two.lpk", &pack(EXHIBIT, 2, Some(&s.secret)));
    let mut calls = 0;
    let out = import(&lib, &one, &policy, false, &mut |p| {
        assert!(p.done <= p.total);
        calls += 1;
    })
    .unwrap();
    assert!(calls > 0, "progress is reported");
    match out {
        Outcome::Installed { summary, path } => {
            assert_eq!((summary.sequence, summary.signer.as_str()), (1, "museum"));
            assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&one).unwrap());
        }
        o => panic!("{o:?}"),
    }
    assert_eq!(current_sequence(&lib, &policy), Some(1));
    assert_eq!(lib.previous().unwrap(), None);

    import(&lib, &two, &policy, false, &mut quiet()).unwrap();
    assert_eq!(current_sequence(&lib, &policy), Some(2));
    assert!(lib.previous().unwrap().is_some());
    assert_eq!(lib.installed().unwrap().len(), 2);
    assert!(staging_is_empty(&lib));

    let lock = lib.lock().unwrap();
    lib.rollback(&lock).unwrap();
    drop(lock);
    assert_eq!(current_sequence(&lib, &policy), Some(1));
    assert_eq!(lib.installed().unwrap().len(), 2, "rollback keeps both");

    // The same pack again: nothing to do.
    assert!(matches!(
        import(&lib, &one, &policy, false, &mut quiet()).unwrap(),
        Outcome::AlreadyCurrent { .. }
    ));
    // A third release: the oldest is collected.
    let three = write(tmp.path(), "three.lpk", &pack(EXHIBIT, 3, Some(&s.secret)));
    import(&lib, &three, &policy, false, &mut quiet()).unwrap();
    assert_eq!(current_sequence(&lib, &policy), Some(3));
    assert_eq!(lib.installed().unwrap().len(), 2);
}

#[test]
fn a_stale_pack_is_refused_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let five = write(tmp.path(), "five.lpk", &pack(EXHIBIT, 5, Some(&s.secret)));
    let four = write(tmp.path(), "four.lpk", &pack(EXHIBIT, 4, Some(&s.secret)));
    import(&lib, &five, &policy, false, &mut quiet()).unwrap();
    let e = import(&lib, &four, &policy, false, &mut quiet()).unwrap_err();
    assert!(e.is_stale(), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("sequence 4") && text.contains("sequence 5"),
        "{text}"
    );
    assert_eq!(current_sequence(&lib, &policy), Some(5));
    import(&lib, &four, &policy, true, &mut quiet()).unwrap();
    assert_eq!(current_sequence(&lib, &policy), Some(4));
}

#[test]
fn a_refusal_says_which_pack_is_which() {
    // A replay of the installed release and another build of it carry the
    // same version and sequence: the refusal tells them apart by file,
    // time made and manifest digest.
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let made = |created| pack_made(EXHIBIT, 5, Some(created), Some(&s.secret));
    let first = write(tmp.path(), "first.lpk", &made("2027-01-05T10:00:00Z"));
    let rebuild = write(tmp.path(), "rebuild.lpk", &made("2027-01-06T09:30:00Z"));
    import(&lib, &first, &policy, false, &mut quiet()).unwrap();
    let (_, installed) =
        lianpu_packs::read_head(&lib.current().unwrap().unwrap(), &policy).unwrap();
    let (_, found) = lianpu_packs::read_head(&rebuild, &policy).unwrap();
    assert_ne!(installed.manifest_digest, found.manifest_digest);
    let e = import(&lib, &rebuild, &policy, false, &mut quiet()).unwrap_err();
    assert!(e.is_stale(), "{e}");
    let text = e.to_string();
    for part in [
        "rebuild.lpk",
        "created 2027-01-06T09:30:00Z",
        &found.manifest_digest[..12],
        "created 2027-01-05T10:00:00Z",
        &installed.manifest_digest[..12],
    ] {
        assert!(text.contains(part), "{part:?} is not in: {text}");
    }
}

#[test]
fn without_a_configured_exhibit_the_librarys_own_is_kept() {
    // A kiosk with no [packs] exhibit took any pack: another exhibit's
    // installed over the current one, with no sequence to compare.
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let open = Policy {
        exhibit: None,
        ..policy(&s)
    };
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let ours = write(tmp.path(), "ours.lpk", &pack(EXHIBIT, 3, Some(&s.secret)));
    let theirs = write(
        tmp.path(),
        "theirs.lpk",
        &pack("another-hall", 9, Some(&s.secret)),
    );
    let older = write(tmp.path(), "older.lpk", &pack(EXHIBIT, 2, Some(&s.secret)));
    import(&lib, &ours, &open, false, &mut quiet()).unwrap();
    for force in [false, true] {
        let e = import(&lib, &theirs, &open, force, &mut quiet()).unwrap_err();
        let text = e.to_string();
        assert!(
            matches!(e, ImportError::OtherExhibitInstalled { .. })
                && text.contains("another-hall")
                && text.contains(EXHIBIT),
            "{text}"
        );
    }
    assert!(import(&lib, &older, &open, false, &mut quiet())
        .unwrap_err()
        .is_stale());
    assert_eq!(current_sequence(&lib, &open), Some(3));
    // Told its name, the kiosk changes exhibit.
    let told = Policy {
        exhibit: Some("another-hall".into()),
        ..policy(&s)
    };
    import(&lib, &theirs, &told, false, &mut quiet()).unwrap();
    assert_eq!(current_sequence(&lib, &told), Some(9));
}

#[test]
fn another_exhibits_pack_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let other = write(
        tmp.path(),
        "other.lpk",
        &pack("terracotta-hall", 9, Some(&s.secret)),
    );
    let e = import(&lib, &other, &policy, false, &mut quiet()).unwrap_err();
    assert!(matches!(e, ImportError::OtherExhibit { .. }), "{e}");
    assert!(e.to_string().contains("terracotta-hall"), "{e}");
    assert_eq!(lib.current().unwrap(), None);
}

/// Unsigned and wrongly signed packs are refused as such before any
/// member after the signature is read: their bodies here are damaged in
/// ways that would be reported differently if they had been read.
#[test]
fn unsigned_and_unknown_keys_are_refused_before_the_contents() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let stranger = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let damage = |mut b: Vec<u8>| {
        let n = b.len();
        b[n / 2] ^= 0x40;
        b.truncate(n - 4096);
        b
    };
    let unsigned = write(tmp.path(), "u.lpk", &damage(pack(EXHIBIT, 1, None)));
    let e = import(&lib, &unsigned, &policy, false, &mut quiet()).unwrap_err();
    assert!(
        matches!(
            e,
            ImportError::Pack {
                error: PackError::Unsigned,
                ..
            }
        ),
        "{e}"
    );
    let forged = write(
        tmp.path(),
        "f.lpk",
        &damage(pack(EXHIBIT, 1, Some(&stranger.secret))),
    );
    let e = import(&lib, &forged, &policy, false, &mut quiet()).unwrap_err();
    assert!(
        matches!(
            e,
            ImportError::Pack {
                error: PackError::Signature(_),
                ..
            }
        ),
        "{e}"
    );
    // No trusted key at all: nothing is accepted.
    let none = Policy {
        keys: Vec::new(),
        ..policy.clone()
    };
    let good = write(tmp.path(), "g.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    assert!(import(&lib, &good, &none, false, &mut quiet()).is_err());
    assert_eq!(lib.current().unwrap(), None);
    assert!(staging_is_empty(&lib));
    // A second trusted key signs as well as the first.
    let two_keys = Policy {
        keys: vec![
            TrustedKey {
                name: "old".into(),
                text: stranger.public.clone(),
            },
            policy.keys[0].clone(),
        ],
        ..policy.clone()
    };
    match import(&lib, &good, &two_keys, false, &mut quiet()).unwrap() {
        Outcome::Installed { summary, .. } => assert_eq!(summary.signer, "museum"),
        o => panic!("{o:?}"),
    }
}

/// Every damaged or shortened copy of a newer pack is refused, and the
/// installed one stays byte for byte.
#[test]
fn damaged_and_truncated_packs_change_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let one = write(tmp.path(), "one.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    import(&lib, &one, &policy, false, &mut quiet()).unwrap();
    let before = installed_bytes(&lib);
    let two = pack(EXHIBIT, 2, Some(&s.secret));
    let n = two.len();
    let mut refused = 0;
    // minisign leaves its first comment line unsigned: a flip there that
    // keeps it plain text is not damage to the pack.
    let unsigned = unsigned_comment(&two);
    // Bytes across the whole file: headers, manifest, members, padding.
    for at in (0..n).step_by(n / 97).chain([n - 1, 0, 100, 600]) {
        if unsigned.contains(&at) {
            continue;
        }
        let mut b = two.clone();
        b[at] ^= 0x01;
        let p = write(tmp.path(), "flipped.lpk", &b);
        let e = import(&lib, &p, &policy, false, &mut quiet())
            .expect_err(&format!("a flip at byte {at} was installed"));
        assert!(!e.to_string().is_empty());
        refused += 1;
    }
    for len in [0, 511, 512, 1024, n / 3, n / 2, n - 1024, n - 1] {
        let p = write(tmp.path(), "short.lpk", &two[..len]);
        import(&lib, &p, &policy, false, &mut quiet())
            .expect_err(&format!("a pack cut to {len} bytes was installed"));
        refused += 1;
    }
    println!("{refused} damaged or truncated packs refused");
    assert_eq!(installed_bytes(&lib), before);
    assert_eq!(current_sequence(&lib, &policy), Some(1));
    assert!(staging_is_empty(&lib));
    assert_eq!(lib.installed().unwrap().len(), 1);
}

fn unsigned_comment(pack: &[u8]) -> std::ops::Range<usize> {
    let key = b"untrusted comment:";
    let start = pack
        .windows(key.len())
        .position(|w| w == key)
        .expect("a signature");
    let end = start + pack[start..].iter().position(|&b| b == b'\n').unwrap();
    start + key.len()..end
}

/// The source shrinks while it is copied (a sync tool rewriting it, a
/// stick failing): refused, nothing changes.
#[test]
fn a_file_that_shrinks_while_read_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let bytes = pack(EXHIBIT, 1, Some(&s.secret));
    let src = write(tmp.path(), "p.lpk", &bytes);
    let mut cut = false;
    let e = import(&lib, &src, &policy, false, &mut |_| {
        if !cut {
            let f = std::fs::OpenOptions::new().write(true).open(&src).unwrap();
            f.set_len(bytes.len() as u64 / 4).unwrap();
            cut = true;
        }
    })
    .unwrap_err();
    assert!(cut);
    assert!(
        matches!(e, ImportError::Truncated { .. }),
        "{e} (the pack is {} bytes; the copy reads ahead at most 1 MiB)",
        bytes.len()
    );
    assert!(e.to_string().contains("pulled out"), "{e}");
    assert_eq!(lib.current().unwrap(), None);
    assert!(staging_is_empty(&lib));
}

#[test]
fn fifos_devices_and_directories_are_not_read() {
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let fifo = tmp.path().join("fifo.lpk");
    run("mkfifo", &[fifo.to_str().unwrap()]);
    for p in [
        fifo.as_path(),
        std::path::Path::new("/dev/zero"),
        tmp.path(),
    ] {
        let e = import(&lib, p, &policy, false, &mut quiet()).unwrap_err();
        assert!(e.to_string().contains("not a file"), "{}: {e}", p.display());
    }
}

/// Signed by the trusted key, every hash right, but a member that does
/// not parse: refused by the whole check before it is installed.
#[test]
fn a_signed_pack_whose_contents_do_not_parse_is_refused() {
    use lianpu_content::packing::{assemble, file_entries};
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let demo =
        lianpu_format::pack::Pack::open(lianpu_content::build::demo_pack_for_tests()).unwrap();
    let mut m = demo.manifest.clone();
    m.name = EXHIBIT.into();
    let tree = m.characters[0].tree.clone();
    let files: Vec<(String, Vec<u8>)> = m
        .files
        .iter()
        .map(|f| {
            let bytes = if f.path == tree {
                b"not a splat tree".to_vec()
            } else {
                demo.file(&f.path).unwrap().to_vec()
            };
            (f.path.clone(), bytes)
        })
        .collect();
    m.files = file_entries(&files);
    let p = write(
        tmp.path(),
        "broken.lpk",
        &assemble(&m, &files, Some(&s.secret), 0).unwrap(),
    );
    let e = import(&lib, &p, &policy, false, &mut quiet()).unwrap_err();
    assert!(e.to_string().contains(&tree), "{e}");
    assert_eq!(lib.current().unwrap(), None);
    assert!(staging_is_empty(&lib));
}

#[test]
fn a_library_of_links_is_read_and_converted_at_its_next_change() {
    // A kiosk updated from a player that kept `current` and `previous` as
    // two links: they are read as they are, and the first change writes
    // the state file and removes them.
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let root = tmp.path().join("library");
    let lib = Library::open(&root).unwrap();
    for (file, sequence) in [("old-1.lpk", 1), ("old-2.lpk", 2)] {
        write(
            &root.join("packs"),
            file,
            &pack(EXHIBIT, sequence, Some(&s.secret)),
        );
    }
    std::os::unix::fs::symlink("packs/old-2.lpk", root.join("current")).unwrap();
    std::os::unix::fs::symlink("packs/old-1.lpk", root.join("previous")).unwrap();
    assert_eq!(current_sequence(&lib, &policy), Some(2));
    assert_eq!(lib.previous().unwrap(), Some(root.join("packs/old-1.lpk")));
    // The stale check reads the linked pack's own sequence.
    let one = write(tmp.path(), "one.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    assert!(import(&lib, &one, &policy, false, &mut quiet())
        .unwrap_err()
        .is_stale());
    let lock = lib.lock().unwrap();
    lib.rollback(&lock).unwrap();
    drop(lock);
    assert_eq!(current_sequence(&lib, &policy), Some(1));
    assert_eq!(lib.previous().unwrap(), Some(root.join("packs/old-2.lpk")));
    assert!(root.join("state").is_file());
    assert!(std::fs::symlink_metadata(root.join("current")).is_err());
    assert!(std::fs::symlink_metadata(root.join("previous")).is_err());
    assert_eq!(lib.installed().unwrap().len(), 2);
}

#[test]
fn a_state_naming_a_file_outside_the_packs_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("library");
    let lib = Library::open(&root).unwrap();
    for name in ["../../etc/passwd", "/etc/passwd.lpk", "sub/x.lpk", "x.txt"] {
        std::fs::write(
            root.join("state"),
            format!("format = 1\n[current]\nfile = {name:?}\n"),
        )
        .unwrap();
        let e = lib.current().unwrap_err().to_string();
        assert!(
            e.contains("state file is damaged") && e.contains("names"),
            "{name}: {e}"
        );
    }
    std::fs::write(root.join("state"), "[current]\nfile = 3\n").unwrap();
    let e = lib.current().unwrap_err().to_string();
    assert!(e.contains("state file is damaged"), "{e}");
    // An empty or cut-short state is damaged, not a library of no packs
    // (whose next writer would remove them all).
    write(&root.join("packs"), "kept.lpk", b"a pack");
    for text in [
        "",
        "format = 1\n[current]\n",
        "[current]\nfile = \"kept.lpk\"\n",
    ] {
        std::fs::write(root.join("state"), text).unwrap();
        let e = lib.current().unwrap_err().to_string();
        assert!(e.contains("state file is damaged"), "{text:?}: {e}");
        let lock = lib.lock().unwrap();
        assert!(lib.collect_garbage(&lock).is_err(), "{text:?}");
        assert!(
            root.join("packs/kept.lpk").is_file(),
            "{text:?}: the pack went"
        );
    }
}
