//! Faults of real filesystems: a stick unmounted in the middle of a copy
//! and a library disk that is, or becomes, full. Each uses a loop-mounted
//! ext4 image, which needs root: without it the test says so and checks
//! nothing.

use crate::common;

use common::*;
use lianpu_packs::{import, ImportError, Library, Outcome};

fn skip(test: &str) -> bool {
    if can_mount() {
        return false;
    }
    eprintln!("{test}: SKIPPED, loop mounts need root, mount and mkfs.ext4");
    true
}

/// The stick is unmounted (lazily, as a pulled stick's filesystem goes)
/// at several points of the copy. After each, the library holds the old
/// pack or the new one, complete and verified, and nothing half-copied.
#[test]
fn a_stick_pulled_mid_copy_loses_nothing() {
    if skip("a_stick_pulled_mid_copy_loses_nothing") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let lib = Library::open(&tmp.path().join("library")).unwrap();
    let old = write(tmp.path(), "old.lpk", &pack(EXHIBIT, 1, Some(&s.secret)));
    import(&lib, &old, &policy, false, &mut |_| {}).unwrap();
    let new = pack(EXHIBIT, 2, Some(&s.secret));
    let (mut kept, mut installed) = (0, 0);
    for pull_at in [1, 2, 3, 5, 8] {
        let mut stick = Mounted::new(
            &tmp.path().join(format!("stick-{pull_at}.img")),
            &tmp.path().join(format!("stick-{pull_at}")),
            64,
        );
        let src = write(&stick.dir, "new.lpk", &new);
        // The copy reads through the page cache; drop it so the reads
        // after the pull reach the (gone) device where the kernel allows.
        let _ = std::process::Command::new("sh")
            .args(["-c", "echo 1 > /proc/sys/vm/drop_caches"])
            .status();
        let mut calls = 0;
        let r = import(&lib, &src, &policy, false, &mut |_| {
            calls += 1;
            if calls == pull_at {
                stick.pull();
            }
        });
        stick.pull();
        match r {
            Ok(Outcome::Installed { .. }) => installed += 1,
            Ok(o) => panic!("{o:?}"),
            Err(e) => {
                assert!(
                    matches!(
                        e,
                        ImportError::Read { .. }
                            | ImportError::Truncated { .. }
                            | ImportError::File(_)
                    ),
                    "{e}"
                );
                kept += 1;
            }
        }
        let seq = current_sequence(&lib, &policy).expect("a current pack");
        assert!(seq == 1 || seq == 2);
        assert!(staging_is_empty(&lib));
        if seq == 2 {
            // Start again from the old pack for the next pull.
            let lock = lib.lock().unwrap();
            lib.rollback(&lock).unwrap();
        }
    }
    println!("stick pulled 5 times: old pack kept {kept}, new pack installed whole {installed}");
}

/// A pack larger than the library disk's free space is refused before
/// anything is copied, and a disk that fills up during the copy leaves
/// the old pack and no partial file.
#[test]
fn a_full_disk_loses_nothing() {
    if skip("a_full_disk_loses_nothing") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let small = pack(EXHIBIT, 1, Some(&s.secret));
    // Room for the old pack and a little: not for the new one as well.
    let mb = (small.len() as u64 * 2 + (24 << 20)) >> 20;
    let disk = Mounted::new(&tmp.path().join("disk.img"), &tmp.path().join("disk"), mb);
    let lib = Library::open(&disk.dir.join("library")).unwrap();
    let one = write(tmp.path(), "one.lpk", &small);
    import(&lib, &one, &policy, false, &mut |_| {}).unwrap();

    // Too large from the start: refused on free space, before copying.
    let free = lianpu_packs::files::free_bytes(&disk.dir).unwrap();
    let filler = disk.dir.join("filler");
    std::fs::write(
        &filler,
        vec![1u8; (free - (small.len() as u64 / 2)) as usize],
    )
    .unwrap();
    let two = write(tmp.path(), "two.lpk", &pack(EXHIBIT, 2, Some(&s.secret)));
    let e = import(&lib, &two, &policy, false, &mut |_| {}).unwrap_err();
    assert!(matches!(e, ImportError::NoSpace { .. }), "{e}");
    assert!(e.to_string().contains("free"), "{e}");
    std::fs::remove_file(&filler).unwrap();

    // Room at the start, none once the copy has begun.
    let mut filled = false;
    let e = import(&lib, &two, &policy, false, &mut |_| {
        if !filled {
            let free = lianpu_packs::files::free_bytes(&disk.dir).unwrap();
            let _ = std::fs::write(&filler, vec![1u8; free as usize]);
            filled = true;
        }
    })
    .unwrap_err();
    assert!(matches!(e, ImportError::Write { .. }), "{e}");
    assert_eq!(current_sequence(&lib, &policy), Some(1));
    assert!(staging_is_empty(&lib));
    std::fs::remove_file(&filler).unwrap();
    // And with room again, the same stick installs.
    import(&lib, &two, &policy, false, &mut |_| {}).unwrap();
    assert_eq!(current_sequence(&lib, &policy), Some(2));
}

/// vfat and exFAT sticks (most that staff carry), through FUSE where the
/// kernel has no driver: a pack named as Windows names it is found among
/// the OS's own files and installed whole, and a stick pulled mid-copy
/// loses nothing.
#[test]
fn vfat_and_exfat_sticks_import_and_a_pull_loses_nothing() {
    if !FuseStick::possible() {
        eprintln!("vfat_and_exfat_sticks_import_and_a_pull_loses_nothing: SKIPPED, needs root, /dev/fuse, fusefat, exfat-fuse, dosfstools and exfatprogs");
        return;
    }
    use lianpu_packs::stick::find_pack;
    let tmp = tempfile::tempdir().unwrap();
    let s = signer();
    let policy = policy(&s);
    let release = |n| pack(EXHIBIT, n, Some(&s.secret));
    for fs in [StickFs::Vfat, StickFs::Exfat] {
        let lib = Library::open(&tmp.path().join(format!("library-{fs:?}"))).unwrap();
        let mut stick = FuseStick::new(
            fs,
            &tmp.path().join(format!("{fs:?}.img")),
            &tmp.path().join(format!("{fs:?}")),
            48,
        );
        std::fs::create_dir(stick.dir.join("System Volume Information")).unwrap();
        write(&stick.dir, "._Hall-2027.LPK", b"Apple's resource fork");
        write(&stick.dir, "Hall-2027.LPK", &release(1));
        let found = find_pack(&stick.dir).unwrap_or_else(|e| panic!("{fs:?}: {e}"));
        assert_eq!(found, Some(stick.dir.join("Hall-2027.LPK")), "{fs:?}");
        let out = import(&lib, &found.unwrap(), &policy, false, &mut |_| {}).unwrap();
        assert!(matches!(out, Outcome::Installed { .. }), "{fs:?}: {out:?}");
        assert_eq!(current_sequence(&lib, &policy), Some(1), "{fs:?}");
        // The next release, the stick pulled after its first progress.
        std::fs::remove_file(stick.dir.join("Hall-2027.LPK")).unwrap();
        let next = write(&stick.dir, "Hall-2027.LPK", &release(2));
        // What was just written is in the page cache, which outlives the
        // daemon: dropped, so the reads after the pull reach the stick.
        let _ = std::process::Command::new("sh")
            .args(["-c", "sync; echo 1 > /proc/sys/vm/drop_caches"])
            .status();
        let mut calls = 0;
        let r = import(&lib, &next, &policy, false, &mut |_| {
            calls += 1;
            if calls == 1 {
                stick.pull();
            }
        });
        stick.pull();
        // 18 MB with progress every 4 MiB: pulled with most of it unread.
        let e = r.expect_err("the pull went unnoticed");
        assert!(
            matches!(
                e,
                ImportError::Read { .. } | ImportError::Truncated { .. } | ImportError::File(_)
            ),
            "{fs:?}: {e}"
        );
        assert_eq!(current_sequence(&lib, &policy), Some(1), "{fs:?}");
        assert!(staging_is_empty(&lib), "{fs:?}");
        println!("{fs:?} stick pulled mid-copy: {e}; the old pack plays on");
    }
}
