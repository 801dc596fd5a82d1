//! Crafted input, as an attacker would write it: tables and strings shared
//! to amplify what a reader decodes, tar members that are not plain files,
//! extended headers, members out of order, keys of another algorithm, and
//! packs whose contents are damaged but whose signature is checked first.

use lianpu_format::pack::{self, Pack, PackError, MANIFEST, SIGNATURE};
use lianpu_format::poses::{Displacement, Pose, PoseCategory, PoseLibrary};
use lianpu_format::track::{Easing, Key, Track};

fn pose(name: &str, points: u32) -> Pose {
    Pose {
        name: name.into(),
        category: PoseCategory::Other,
        action_units: 0,
        displacements: (0..points)
            .map(|p| Displacement {
                point: p,
                delta: [0.1, 0.0, 0.0],
            })
            .collect(),
        residuals: Vec::new(),
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

#[test]
fn pose_tables_cannot_be_shared() {
    let lib = PoseLibrary {
        point_count: 64,
        node_count: 1,
        residual_ab_scale: 1e-4,
        residual_d_scale: 1e-5,
        poses: vec![pose("a", 64), pose("b", 64)],
    };
    let mut bytes = lib.encode();
    assert_eq!(PoseLibrary::parse(&bytes).unwrap(), lib);
    // Pose b's directory entry (32 + 48): point its displacements at a's,
    // as a bomb would point thousands of entries at one table.
    let (a_entry, b_entry) = (32, 32 + 48);
    let a_disp = u32_at(&bytes, a_entry + 32);
    bytes[b_entry + 32..b_entry + 36].copy_from_slice(&a_disp.to_le_bytes());
    let err = PoseLibrary::parse(&bytes).unwrap_err().to_string();
    assert!(err.contains("displacements at byte"), "{err}");
}

#[test]
fn pose_and_track_counts_are_capped() {
    // Within every other rule, 300,000 poses verified in 1.4 s and then
    // took 7.4 s to draw a first frame: the counts are capped, and a
    // header over a cap is refused before its tables are read.
    use lianpu_format::poses::MAX_POSES;
    use lianpu_format::track::{MAX_KEYS, MAX_WEIGHTS};
    let lib = |n: u32| PoseLibrary {
        point_count: 1,
        node_count: 1,
        residual_ab_scale: 1e-4,
        residual_d_scale: 1e-5,
        poses: (0..n).map(|i| pose(&format!("p{i}"), 0)).collect(),
    };
    let most = lib(MAX_POSES);
    assert_eq!(
        PoseLibrary::parse(&most.encode()).unwrap().poses.len(),
        4096
    );
    let err = PoseLibrary::parse(&lib(MAX_POSES + 1).encode())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("4097 poses") && err.contains("at most 4096"),
        "{err}"
    );
    // The name check is a set (it was quadratic: 30 s at 100,000).
    let mut dup = most.clone();
    dup.poses[4095].name = "p7".into();
    let err = PoseLibrary::parse(&dup.encode()).unwrap_err().to_string();
    assert!(err.contains("repeats"), "{err}");
    // A track header claiming more than a cap, with no tables behind it.
    let track = Track {
        pose_count: 3,
        audio: String::new(),
        keys: Vec::new(),
    }
    .encode();
    for (at, over, says) in [
        (8, MAX_KEYS + 1, "key count"),
        (12, MAX_WEIGHTS + 1, "weight count"),
        (20, MAX_POSES + 1, "track pose count"),
    ] {
        let mut bytes = track.clone();
        bytes[at..at + 4].copy_from_slice(&over.to_le_bytes());
        let err = Track::parse(&bytes).unwrap_err().to_string();
        assert!(
            err.contains(says) && err.contains(&format!("{over}: a track holds at most")),
            "{err}"
        );
    }
}

#[test]
fn track_strings_cannot_be_shared() {
    let key = |start_ms: u32, en: &str| Key {
        start_ms,
        duration_ms: 100,
        rotation: [0.0; 3],
        still: false,
        easing: Easing::Linear,
        weights: Vec::new(),
        caption_zh: "字".into(),
        caption_en: en.into(),
    };
    let track = Track {
        pose_count: 0,
        audio: String::new(),
        keys: vec![key(0, "a long caption"), key(100, "another")],
    };
    let mut bytes = track.encode();
    assert_eq!(Track::parse(&bytes).unwrap(), track);
    // Key 1's English caption (key at 40 + 48, caption fields at +40):
    // aim it at key 0's, as a bomb aims every key at one long string.
    let (k0, k1) = (40, 40 + 48);
    let k0_en = u32_at(&bytes, k0 + 40);
    bytes[k1 + 40..k1 + 44].copy_from_slice(&k0_en.to_le_bytes());
    let err = Track::parse(&bytes).unwrap_err().to_string();
    assert!(err.contains("strings must follow one another"), "{err}");
}

/// A tar of `(name, type, data)` members with raw names (no checks).
fn tar_of(members: &[(&str, tar::EntryType, &[u8])]) -> Vec<u8> {
    let mut b = tar::Builder::new(Vec::new());
    for (name, kind, data) in members {
        let mut h = tar::Header::new_ustar();
        let raw = &mut h.as_old_mut().name;
        raw[..name.len()].copy_from_slice(name.as_bytes());
        h.set_size(data.len() as u64);
        // As a pack's writer sets them (the reader takes no other header).
        h.set_mode(0o644);
        h.set_uid(0);
        h.set_gid(0);
        h.set_mtime(0);
        h.set_entry_type(*kind);
        if *kind == tar::EntryType::Symlink || *kind == tar::EntryType::Link {
            h.set_link_name("../../etc/passwd").unwrap();
        }
        h.set_cksum();
        b.append(&h, *data).unwrap();
    }
    b.into_inner().unwrap()
}

fn container_error(bytes: &[u8]) -> String {
    match Pack::open(bytes) {
        Err(PackError::Container(m)) => m,
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn tar_members_that_are_not_plain_files_are_refused() {
    use tar::EntryType as T;
    let m: &[u8] = b"{}";
    let cases: &[(&str, T, &str)] = &[
        ("link", T::Symlink, "symbolic link"),
        ("hard", T::Link, "hard link"),
        ("dev", T::Char, "device file"),
        ("blk", T::Block, "device file"),
        ("dir/", T::Directory, "directory"),
        ("fifo", T::Fifo, "FIFO"),
    ];
    for (name, kind, says) in cases {
        let err = container_error(&tar_of(&[(MANIFEST, T::Regular, m), (name, *kind, b"")]));
        assert!(err.contains(says), "{name}: {err}");
    }
    for (name, says) in [
        ("/etc/passwd", "plain relative path"),
        ("../escape", "plain relative path"),
        ("a/./b", "plain relative path"),
        ("a//b", "plain relative path"),
    ] {
        let err = container_error(&tar_of(&[
            (MANIFEST, T::Regular, m),
            (name, T::Regular, b"x"),
        ]));
        assert!(err.contains(says), "{name}: {err}");
    }
    let err = container_error(&tar_of(&[
        (MANIFEST, T::Regular, m),
        ("a", T::Regular, b"x"),
        ("a", T::Regular, b"y"),
    ]));
    assert!(err.contains("twice"), "{err}");
}

#[test]
fn a_member_larger_than_the_file_is_refused() {
    let mut bytes = tar_of(&[(MANIFEST, tar::EntryType::Regular, b"{}")]);
    // Claim 1 MiB of content in the header (octal size field at 124).
    let mut h = tar::Header::from_byte_slice(&bytes[..512]).clone();
    h.set_size(1 << 20);
    h.set_cksum();
    bytes[..512].copy_from_slice(h.as_bytes());
    let err = Pack::open(&bytes).err().expect("refused").to_string();
    assert!(
        err.contains("past the end") || err.contains("container"),
        "{err}"
    );
}

#[test]
fn extended_headers_are_named_as_such() {
    let long = "characters/".to_string() + &"x".repeat(120);
    let mut b = tar::Builder::new(Vec::new());
    let mut h = tar::Header::new_ustar();
    h.set_path(MANIFEST).unwrap();
    h.set_size(2);
    h.set_cksum();
    b.append(&h, &b"{}"[..]).unwrap();
    // The tar crate writes a GNU long-name entry for a path this long.
    let mut h = tar::Header::new_gnu();
    h.set_size(1);
    b.append_data(&mut h, &long, &b"x"[..]).unwrap();
    let err = container_error(&b.into_inner().unwrap());
    assert!(err.contains("extended tar headers"), "{err}");
}

#[test]
fn members_out_of_the_documented_order_are_refused() {
    use tar::EntryType::Regular as R;
    let m: &[u8] = b"{}";
    let err = container_error(&tar_of(&[("a", R, b"x"), (MANIFEST, R, m)]));
    assert!(err.contains("first entry"), "{err}");
    let err = container_error(&tar_of(&[(MANIFEST, R, m), ("b", R, b"x"), ("a", R, b"y")]));
    assert!(err.contains("byte order"), "{err}");
    let err = container_error(&tar_of(&[
        (MANIFEST, R, m),
        ("a", R, b"x"),
        (SIGNATURE, R, b"s"),
    ]));
    assert!(err.contains("out of place"), "{err}");
}

/// A header that spells the same values another way (a space for a
/// leading zero of the checksum, a space for its final NUL) or sets a
/// field the writer leaves alone (a mode bit, checksum made good) is
/// refused, naming the byte.
#[test]
fn headers_other_than_the_writers_are_refused() {
    use tar::EntryType::Regular as R;
    let good = tar_of(&[(MANIFEST, R, b"{}")]);
    assert!(
        !container_error_or_ok(&good).contains("tar header"),
        "the writer's own header reads"
    );
    for (at, to) in [(148usize, b' '), (155, b' '), (100 + 2, b'4')] {
        let mut bytes = good.clone();
        assert_ne!(bytes[at], to, "byte {at} changes");
        bytes[at] = to;
        if at == 102 {
            let mut h = tar::Header::from_byte_slice(&bytes[..512]).clone();
            h.set_cksum();
            bytes[..512].copy_from_slice(h.as_bytes());
        }
        let err = container_error(&bytes);
        assert!(
            err.contains(&format!("tar header differs at byte {at}")),
            "byte {at}: {err}"
        );
    }
}

fn container_error_or_ok(bytes: &[u8]) -> String {
    match Pack::open(bytes) {
        Err(PackError::Container(m)) => m,
        Err(e) => e.to_string(),
        Ok(_) => String::new(),
    }
}

#[test]
fn keys_of_another_algorithm_or_size_are_refused() {
    use base64::Engine;
    let b64 = base64::engine::general_purpose::STANDARD;
    let mut raw = b"Ed".to_vec();
    raw.extend_from_slice(&[7u8; 40]);
    assert!(pack::parse_public_key(&b64.encode(&raw)).is_ok());
    raw[..2].copy_from_slice(b"XX");
    let err = pack::parse_public_key(&b64.encode(&raw)).unwrap_err();
    assert!(err.contains("algorithm"), "{err}");
    let huge = "A".repeat(1 << 20);
    let err = pack::parse_public_key(&huge).unwrap_err();
    assert!(err.contains("bytes"), "{err}");
}

#[test]
fn a_key_file_with_lines_besides_its_two_is_refused() {
    use base64::Engine;
    let mut raw = b"Ed".to_vec();
    raw.extend_from_slice(&[7u8; 40]);
    let key = base64::engine::general_purpose::STANDARD.encode(&raw);
    let file = format!("untrusted comment: minisign public key 0707070707070707\n{key}\n");
    for good in [
        file.clone(),
        file.replace('\n', "\r\n"),
        format!("{file}\n\n"),
        format!("{key}\n"),
        key.clone(),
    ] {
        assert!(
            pack::parse_public_key(&good).is_ok(),
            "{good:?} was refused"
        );
    }
    for (bad, says) in [
        (format!("{file}garbage\n"), "3 lines"),
        (format!("{file}{key}\n"), "3 lines"),
        (format!("{file}\nuntrusted comment: again\n"), "4 lines"),
        (format!("garbage\n{key}\n"), "of its 2 lines the first"),
        (format!("{key}\n{key}\n"), "of its 2 lines the first"),
    ] {
        let err = pack::parse_public_key(&bad).expect_err(&bad);
        assert!(err.contains(says), "{bad:?}: {err}");
    }
}

#[test]
fn the_signature_is_checked_before_the_contents() {
    use tar::EntryType::Regular as R;
    // A manifest that lists a file whose digest is wrong, and no signature:
    // refused as unsigned, so nothing was hashed or parsed first.
    let manifest = br#"{"format":"lianpu-pack","format_version":1,"name":"x","version":"1","sequence":1,"created":"","compiler":"","characters":[],"attract":[],"files":[{"path":"a","size":1,"sha256":"00"}]}"#;
    let bytes = tar_of(&[(MANIFEST, R, manifest), ("a", R, b"x")]);
    assert!(matches!(Pack::open(&bytes), Err(PackError::Digest { .. })));
    let key = "RWQf6LRCGA9i53mlYecO4IzT51TGPpvWucNSCh1CBM0QTaLn73Y7GFO3";
    assert!(matches!(
        Pack::open_signed(&bytes, &[key]),
        Err(PackError::Unsigned)
    ));
    // A signature that does not verify: refused as such, before JSON.
    let garbage_manifest = b"not json at all";
    let sig = b"untrusted comment: x\nRUQAAAAAAAAAAAAA\ntrusted comment: x\nAAAA\n";
    let bytes = tar_of(&[(MANIFEST, R, garbage_manifest), (SIGNATURE, R, sig)]);
    assert!(matches!(
        Pack::open_signed(&bytes, &[key]),
        Err(PackError::Signature(_))
    ));
    // An oversized manifest is refused before anything reads it.
    let big = vec![b' '; pack::MAX_MANIFEST_BYTES + 1];
    let bytes = tar_of(&[(MANIFEST, R, &big)]);
    match Pack::open_signed(&bytes, &[key]) {
        Err(PackError::Manifest(m)) => assert!(m.contains("bytes"), "{m}"),
        other => panic!("{:?}", other.err()),
    }
}
