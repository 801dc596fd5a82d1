//! What counts as a stick's pack, and what is refused before any pack is
//! opened.

use crate::common;

use common::{run, Mounted};
use lianpu_packs::stick::{find_pack, StickError};

#[test]
fn one_pack_is_found_and_the_rest_ignored() {
    let tmp = tempfile::tempdir().unwrap();
    assert_eq!(
        find_pack(tmp.path()),
        Ok(None),
        "an empty sync folder is idle"
    );
    std::fs::write(tmp.path().join("README.txt"), "hello").unwrap();
    std::fs::write(tmp.path().join("._hall.lpk"), "macOS resource fork").unwrap();
    std::fs::create_dir(tmp.path().join(".Trashes")).unwrap();
    assert_eq!(find_pack(tmp.path()), Ok(None));
    std::fs::write(tmp.path().join("hall-2027.lpk"), "x").unwrap();
    assert_eq!(
        find_pack(tmp.path()),
        Ok(Some(tmp.path().join("hall-2027.lpk")))
    );
    // A link to a pack elsewhere on the same stick is followed.
    std::fs::create_dir(tmp.path().join("releases")).unwrap();
    std::fs::rename(
        tmp.path().join("hall-2027.lpk"),
        tmp.path().join("releases/p.lpk"),
    )
    .unwrap();
    std::os::unix::fs::symlink("releases/p.lpk", tmp.path().join("latest.lpk")).unwrap();
    assert_eq!(
        find_pack(tmp.path()),
        Ok(Some(tmp.path().join("latest.lpk")))
    );
}

#[test]
fn several_packs_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for n in ["a.lpk", "b.LPK"] {
        std::fs::write(tmp.path().join(n), "x").unwrap();
    }
    let e = find_pack(tmp.path()).unwrap_err();
    assert_eq!(e, StickError::Several(vec!["a.lpk".into(), "b.LPK".into()]));
    assert!(e.to_string().contains("2 packs"), "{e}");
}

#[test]
fn odd_names_directories_fifos_and_links_outside_are_refused() {
    type Make = Box<dyn Fn(&std::path::Path)>;
    let cases: Vec<(&str, Make, &str)> = vec![
        (
            "newline",
            Box::new(|d| std::fs::write(d.join("hall\n.lpk"), "x").unwrap()),
            "may hold only",
        ),
        (
            "space",
            Box::new(|d| std::fs::write(d.join("hall 2027.lpk"), "x").unwrap()),
            "may hold only",
        ),
        (
            "not utf-8",
            Box::new(|d| {
                use std::os::unix::ffi::OsStrExt;
                let name = std::ffi::OsStr::from_bytes(b"h\xffall.lpk");
                std::fs::write(d.join(name), "x").unwrap()
            }),
            "may hold only",
        ),
        (
            "directory",
            Box::new(|d| std::fs::create_dir(d.join("hall.lpk")).unwrap()),
            "a directory",
        ),
        (
            "fifo",
            Box::new(|d| run("mkfifo", &[d.join("hall.lpk").to_str().unwrap()])),
            "a FIFO",
        ),
        (
            "link outside",
            Box::new(|d| std::os::unix::fs::symlink("/etc/passwd", d.join("hall.lpk")).unwrap()),
            "outside the stick",
        ),
        (
            "link up and out",
            Box::new(|d| {
                std::fs::write(d.parent().unwrap().join("elsewhere.lpk"), "x").unwrap();
                std::os::unix::fs::symlink("../elsewhere.lpk", d.join("hall.lpk")).unwrap()
            }),
            "outside the stick",
        ),
        (
            "link to a device",
            Box::new(|d| std::os::unix::fs::symlink("/dev/zero", d.join("hall.lpk")).unwrap()),
            "outside the stick",
        ),
    ];
    for (what, make, says) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let stick = tmp.path().join("stick");
        std::fs::create_dir(&stick).unwrap();
        make(&stick);
        let e = find_pack(&stick).expect_err(what);
        assert!(e.to_string().contains(says), "{what}: {e}");
    }
}

/// A mounted stick with no pack is told apart from an idle sync folder.
#[test]
fn a_stick_with_no_pack_is_said() {
    if !common::can_mount() {
        eprintln!("a_stick_with_no_pack_is_said: SKIPPED, loop mounts need root");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let stick = Mounted::new(&tmp.path().join("s.img"), &tmp.path().join("s"), 8);
    std::fs::write(stick.dir.join("holiday.jpg"), "x").unwrap();
    let e = find_pack(&stick.dir).unwrap_err();
    assert_eq!(e, StickError::NoPack);
    assert!(e.to_string().contains("no pack"));
}
