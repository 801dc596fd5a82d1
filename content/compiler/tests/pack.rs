//! Packs built from the real demo sources: contents, invariants,
//! determinism, signatures, and damage of every kind.

use crate::common;

use common::*;
use glam::Vec3;
use lianpu_content::binding::Frame;
use lianpu_content::build;
use lianpu_content::preview::posed_frames;
use lianpu_format::pack::{Pack, PackError};
use lianpu_format::poses::PoseLibrary;
use lianpu_format::quant;
use lianpu_format::track::Track;
use lianpu_format::tree::NodeKind;

#[test]
fn demo_pack_holds_what_the_exhibit_needs() {
    let built = build_with(&demo_sources(), 3000, None).unwrap();
    let pack = Pack::open(&built.bytes).unwrap();
    pack.validate_contents().unwrap();
    let m = &pack.manifest;
    let ids: Vec<&str> = m.characters.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids, ["guan-yu", "bao-zheng", "cao-cao", "sun-wukong"]);
    for c in &m.characters {
        assert!(
            c.schemes.len() >= 3,
            "{} has {} schemes",
            c.id,
            c.schemes.len()
        );
        assert!(c.clips.len() >= 3, "{} has {} clips", c.id, c.clips.len());
        let poses = PoseLibrary::parse(pack.file(&c.poses).unwrap()).unwrap();
        // The 37 key poses, then the rig shapes a performance-capture take
        // drives, then the upper faces a narration's keys play.
        let key_poses = poses
            .poses
            .iter()
            .take_while(|p| !p.name.starts_with("shape_") && !p.name.ends_with("_upper"))
            .count();
        assert_eq!(key_poses, 37, "{}", c.id);
        let takes = c.clips.iter().filter(|k| k.id == "speech").count();
        let shapes = poses
            .poses
            .iter()
            .filter(|p| p.name.starts_with("shape_"))
            .count();
        assert_eq!(shapes > 0, takes > 0, "{}", c.id);
        assert!(
            poses.poses[37..]
                .iter()
                .all(|p| p.name.starts_with("shape_") || p.name.ends_with("_upper")),
            "{}: {:?}",
            c.id,
            poses.poses[37..]
                .iter()
                .map(|p| &p.name)
                .collect::<Vec<_>>()
        );
        for clip in &c.clips {
            assert!(
                pack.file(&clip.audio).is_some(),
                "{}/{} has no audio",
                c.id,
                clip.id
            );
            assert!(
                clip.audio_ms.abs_diff(clip.duration_ms) <= 50,
                "{}/{}: audio {} ms, clip {} ms",
                c.id,
                clip.id,
                clip.audio_ms,
                clip.duration_ms
            );
        }
    }
    assert!(m.characters.iter().any(|c| c.schemes.len() >= 6));
    // inspect says what the residuals cost, per character.
    let summary = lianpu_content::inspect::summarise(&built.bytes).unwrap();
    for (c, s) in m.characters.iter().zip(&summary.characters) {
        let poses = PoseLibrary::parse(pack.file(&c.poses).unwrap()).unwrap();
        let count: usize = poses.poses.iter().map(|p| p.residuals.len()).sum();
        assert!(count > 0, "{}: no residuals", c.id);
        assert_eq!(s.residual_bytes, count * 12, "{}", c.id);
        assert!(s.residual_bytes < s.pose_library_bytes);
    }
    assert!(m
        .characters
        .iter()
        .flat_map(|c| &c.schemes)
        .any(|s| s.split.is_some()));
    // The thesis's three reference clips.
    let gy = &m.characters[0];
    for (id, ms, actions) in [
        ("ref-5", 2700, 5),
        ("ref-10", 2400, 10),
        ("ref-15", 10600, 15),
    ] {
        let clip = gy.clips.iter().find(|c| c.id == id).unwrap();
        let t = Track::parse(pack.file(&clip.track).unwrap()).unwrap();
        assert_eq!((t.duration_ms(), t.keys.len()), (ms, actions), "{id}");
    }
    assert!(!m.attract.is_empty());
}

#[test]
fn a_demo_character_fits_the_byte_budget() {
    let built = build_with(&demo_sources(), 100_000, None).unwrap();
    let summary = lianpu_content::inspect::summarise(&built.bytes).unwrap();
    for c in &summary.characters {
        // 12-byte node records plus the header, level table and the float
        // table of the cluster and region nodes (about 1.5% of all nodes).
        assert!(
            c.bytes_per_node_geometry <= 12.5,
            "{}: {} bytes per node",
            c.id,
            c.bytes_per_node_geometry
        );
        assert!(
            c.bytes_per_node_per_scheme <= 4.001,
            "{}: {} bytes per node per scheme",
            c.id,
            c.bytes_per_node_per_scheme
        );
        assert!(
            c.samples >= 95_000 && c.samples <= 105_000,
            "{}: {} samples",
            c.id,
            c.samples
        );
    }
}

/// The demo pack at every character's full sample count, built once for
/// the tests that check what the exhibit really ships.
fn full_demo() -> &'static lianpu_content::build::Built {
    static FULL: std::sync::OnceLock<lianpu_content::build::Built> = std::sync::OnceLock::new();
    FULL.get_or_init(|| {
        build::build(
            &demo_sources(),
            &lianpu_content::character::Options::default(),
            None,
            &lianpu_content::Progress::hidden(),
        )
        .unwrap()
    })
}

#[test]
fn tree_invariants_hold_for_every_character_at_full_count() {
    let built = full_demo();
    let pack = Pack::open(&built.bytes).unwrap();
    assert_eq!(pack.manifest.characters.len(), 4);
    for (c, internals) in pack.manifest.characters.iter().zip(&built.internals) {
        // 100,000 asked for, less the clear cornea's (about 1%).
        assert!(c.samples >= 98_000, "{}: {} samples", c.id, c.samples);
        let parts = pack.character(&c.id).unwrap();
        let (tree, features) = (&parts.tree, &parts.features);
        let frames: Vec<Frame> = posed_frames(features, &parts.poses, &[]);
        let centre_of = |i: usize| -> (Vec3, f32) {
            let n = tree.node(i);
            match n.kind {
                NodeKind::Sub => (
                    frames[n.region as usize].to_model(Vec3::new(n.alpha, n.beta, n.d)),
                    n.radius,
                ),
                _ => {
                    let u = tree.upper(n.upper).unwrap();
                    (Vec3::from(u.centre), u.radius)
                }
            }
        };
        // Every sample reconstructs within the quantisation bound, and each
        // is reached by exactly one leaf.
        let mut seen = vec![0u32; internals.samples.len()];
        let mut worst = 0.0f32;
        for i in 0..tree.node_count() {
            let n = tree.node(i);
            if n.kind != NodeKind::Sub || n.children != 0 {
                continue;
            }
            let s = internals.tree.sample_of_node[i].expect("a leaf stands for a sample") as usize;
            seen[s] += 1;
            let f = &frames[n.region as usize];
            let bound = 0.5 * quant::AB_STEP * ((f.a - f.c).length() + (f.b - f.c).length())
                + 0.5 * tree.header.d_scale
                + 1e-4;
            let err = centre_of(i).0.distance(internals.samples[s].position);
            worst = worst.max(err / bound);
            assert!(
                err <= bound,
                "{}: sample {s} reconstructs {err} away (bound {bound})",
                c.id
            );
        }
        assert!(
            seen.iter().all(|&k| k == 1),
            "{}: some sample is reached {} times",
            c.id,
            seen.iter().max().unwrap()
        );
        assert_eq!(seen.len() as u32, tree.header.sample_count);
        // Children inside parents, breadth-first order, at most 4 children.
        let first = tree.first_children();
        let mut level_of = vec![0usize; tree.node_count()];
        for l in 0..tree.level_count() {
            for i in tree.level_range(l) {
                level_of[i] = l;
            }
        }
        for i in 0..tree.node_count() {
            let n = tree.node(i);
            assert!(n.children <= 4);
            let (pc, pr) = centre_of(i);
            for k in 0..n.children as usize {
                let child = first[i] as usize + k;
                assert!(
                    child > i && level_of[child] == level_of[i] + 1,
                    "{}: node {child} is not on the level after {i}",
                    c.id
                );
                let (cc, cr) = centre_of(child);
                let reach = pc.distance(cc) + cr;
                assert!(
                    reach <= pr * (1.0 + 1e-4) + 1e-5,
                    "{}: child {child} ({reach}) pokes out of parent {i} (radius {pr})",
                    c.id
                );
            }
        }
        assert!(worst > 0.0, "reconstruction error was never measured");
    }
}

#[test]
fn two_builds_are_byte_identical() {
    let keys = keys();
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(8));
    let a = build_with(&src, 60, Some(&keys.secret)).unwrap();
    let b = build_with(&src, 60, Some(&keys.secret)).unwrap();
    assert!(a.bytes == b.bytes, "two signed builds differ");
    let demo_a = build_with(&demo_sources(), 2000, None).unwrap();
    let demo_b = build_with(&demo_sources(), 2000, None).unwrap();
    assert!(demo_a.bytes == demo_b.bytes, "two demo builds differ");
}

#[test]
fn pack_round_trips_and_tar_lists_it() {
    let keys = keys();
    let built = build_with(&demo_sources(), 2000, Some(&keys.secret)).unwrap();
    verify(&built.bytes, &keys.public).unwrap();
    let pack = Pack::open(&built.bytes).unwrap();
    assert_eq!(pack.manifest, built.manifest);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("demo.lpk");
    std::fs::write(&path, &built.bytes).unwrap();
    let out = std::process::Command::new("tar")
        .arg("tf")
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let listed: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    assert_eq!(listed[0], "manifest.json");
    assert_eq!(listed[1], "manifest.json.minisig");
    assert_eq!(listed.len(), built.manifest.files.len() + 2);
    for f in &built.manifest.files {
        assert!(listed.contains(&f.path), "tar does not list {}", f.path);
        assert_eq!(pack.file(&f.path).unwrap().len() as u64, f.size);
    }
}

/// Where the signature's first line (its untrusted comment) lies in the pack.
fn unsigned_comment(pack: &Pack) -> std::ops::Range<usize> {
    let range = pack.file_range(lianpu_format::pack::SIGNATURE).unwrap();
    let line = pack
        .signature_text()
        .unwrap()
        .iter()
        .position(|&b| b == b'\n')
        .unwrap();
    range.start..range.start + line
}

#[test]
fn every_damaged_byte_fails_verification() {
    let keys = keys();
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(6));
    let built = build_with(&src, 60, Some(&keys.secret)).unwrap();
    verify(&built.bytes, &keys.public).unwrap();
    // minisign does not sign its first comment line: a one-bit change
    // there is by design not detectable; a whole-byte change is.
    let sig_comment = unsigned_comment(&Pack::open(&built.bytes).unwrap());
    let mut bytes = built.bytes.clone();
    for i in 0..bytes.len() {
        for mask in [0xFFu8, 0x01] {
            if mask == 0x01 && sig_comment.contains(&i) {
                continue;
            }
            bytes[i] ^= mask;
            assert!(
                verify(&bytes, &keys.public).is_err(),
                "flipping byte {i} with {mask:#x} of {} went unnoticed",
                bytes.len()
            );
            bytes[i] ^= mask;
        }
    }
}

#[test]
fn truncated_pack_is_refused() {
    let built = build_with(&demo_sources(), 2000, None).unwrap();
    let len = built.bytes.len();
    for cut in (0..len)
        .step_by(4099)
        .chain([len - 1, len - 512, len - 1024, 512, 1])
    {
        match Pack::open(&built.bytes[..cut]).and_then(|p| p.validate_contents()) {
            Err(e) => assert!(!e.to_string().is_empty()),
            Ok(()) => panic!("a pack cut to {cut} of {len} bytes was accepted"),
        }
    }
}

#[test]
fn wrong_key_and_unsigned_pack_are_refused() {
    let (signer, other) = (keys(), keys());
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(6));
    let signed = build_with(&src, 60, Some(&signer.secret)).unwrap();
    let err = verify(&signed.bytes, &other.public).unwrap_err();
    assert!(matches!(err, PackError::Signature(_)), "{err}");
    assert!(err.to_string().contains("key"), "{err}");
    let unsigned = build_with(&src, 60, None).unwrap();
    let err = verify(&unsigned.bytes, &signer.public).unwrap_err();
    assert!(matches!(err, PackError::Unsigned), "{err}");
    assert_eq!(
        err.to_string(),
        "the pack is not signed (no manifest.json.minisig)"
    );
}

#[test]
fn residuals_bring_deformation_error_down() {
    // The README's figures: with residuals every pose of every character is
    // within 0.15 mm of the rig's true morph; without, the skin's RMS is
    // within 0.5 mm for every pose (regions follow the poses).
    for report in &full_demo().report.characters {
        for p in &report.poses {
            assert!(
                p.rms_skin_error_mm <= 0.5,
                "{}/{}: skin RMS {} mm without residuals",
                report.id,
                p.name,
                p.rms_skin_error_mm
            );
            assert!(
                p.max_error_with_residuals_mm <= 0.15,
                "{}/{}: {} mm left after residuals",
                report.id,
                p.name,
                p.max_error_with_residuals_mm
            );
            assert!(p.max_error_with_residuals_mm <= p.max_error_mm + 1e-6);
        }
        let jaw = report.poses.iter().find(|p| p.name == "big_aah").unwrap();
        assert!(
            jaw.residuals > 0 && jaw.max_error_mm > 0.5,
            "{}: big_aah should need residuals: {jaw:?}",
            report.id
        );
    }
}

#[test]
fn facs_table_agrees_with_the_thesis_where_it_is_clear() {
    let built = build_with(&demo_sources(), 2000, None).unwrap();
    let poses = &built.report.characters[0].poses;
    let moves = |name: &str| poses.iter().find(|p| p.name == name).unwrap().moves.clone();
    let blink = moves("blink_left");
    assert!(
        blink.contains(&"upper_eyelid_left") && blink.contains(&"lower_eyelid_left"),
        "{blink:?}"
    );
    assert!(
        !blink.iter().any(|u| u.ends_with("_right")),
        "blink_left moves the right side: {blink:?}"
    );
    let look = moves("look_left");
    assert!(
        look.contains(&"eyeball_left") && look.contains(&"eyeball_right"),
        "{look:?}"
    );
    let jaw = moves("aah");
    assert!(
        jaw.contains(&"lower_lip")
            && jaw.contains(&"chin")
            && jaw.contains(&"lower_teeth")
            && jaw.contains(&"tongue"),
        "{jaw:?}"
    );
    for u in ["upper_teeth", "lower_teeth", "tongue", "lower_lip", "chin"] {
        assert!(!blink.contains(&u), "blink_left moves {u}: {blink:?}");
    }
    for e in ["anger", "surprise", "smile_open"] {
        let m = moves(e);
        for u in [
            "forehead",
            "eyebrow_left",
            "eyebrow_right",
            "cheek_left",
            "upper_lip",
            "lower_lip",
        ] {
            assert!(m.contains(&u), "{e} does not move {u}: {m:?}");
        }
    }
}

/// Re-signs `bytes` with `key` after `edit` changes its manifest and files
/// (what a holder of the key, or a buggy tool, could sign).
fn resigned(
    bytes: &[u8],
    key: &lianpu_content::signing::SecretKey,
    edit: impl FnOnce(&mut lianpu_format::pack::Manifest, &mut Vec<(String, Vec<u8>)>),
) -> Vec<u8> {
    lianpu_content::packing::repacked(bytes, Some(key), |m, files| {
        edit(m, files);
        Ok(())
    })
    .unwrap()
}

#[test]
fn signed_but_inconsistent_packs_are_refused() {
    let signer = keys();
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(6));
    let built = build_with(&src, 60, Some(&signer.secret)).unwrap();
    verify(&built.bytes, &signer.public).unwrap();
    let refused = |bytes: Vec<u8>, says: &str| {
        let err = verify(&bytes, &signer.public).unwrap_err().to_string();
        assert!(err.contains(says), "expected {says:?}: {err}");
    };
    refused(
        resigned(&built.bytes, &signer.secret, |m, files| {
            m.characters.clear();
            m.attract.clear();
            files.clear();
        }),
        "no characters",
    );
    refused(
        resigned(&built.bytes, &signer.secret, |m, _| {
            let s = &mut m.characters[0].schemes[0];
            s.split = Some(["nowhere".into(), "plain".into()]);
        }),
        "names \"nowhere\", which is not one of its plain schemes",
    );
    refused(
        resigned(&built.bytes, &signer.secret, |m, files| {
            let clip = &mut m.characters[0].clips[0];
            clip.audio = "audio/still.wav".into();
            let (_, track) = files.iter_mut().find(|(p, _)| *p == clip.track).unwrap();
            let mut t = lianpu_format::track::Track::parse(track).unwrap();
            t.audio = clip.audio.clone();
            *track = t.encode();
            files.push(("audio/still.wav".into(), b"not a wave file".to_vec()));
            files.sort();
        }),
        "is not a PCM WAV file",
    );
}

#[test]
fn a_signature_made_for_another_pack_is_refused() {
    let signer = keys();
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(6));
    let built = build_with(&src, 60, None).unwrap();
    let pack = Pack::open(&built.bytes).unwrap();
    // A valid signature over this very manifest, but whose trusted comment
    // names another pack (a signature lifted from another release).
    let sig = signer.secret.sign(
        pack.manifest_bytes(),
        "lianpu pack tiny version 0 sequence 0",
    );
    let bytes = lianpu_content::packing::with_signature(&built.bytes, &sig).unwrap();
    let err = verify(&bytes, &signer.public).unwrap_err().to_string();
    assert!(err.contains("trusted comment"), "{err}");
}

#[test]
fn blends_follow_the_rig() {
    // Every blend the clips play, the key pairs they pass between and 100
    // random pairs and triples, against the same weighted sum of the rig's
    // shapes, at every sample of every character. Residuals once applied
    // to the blend's own triangle threw teeth 50 to 200 mm off the face.
    for c in &full_demo().report.characters {
        let b = &c.blends;
        println!(
            "{}: {} blends, max {:.3} mm (skin {:.3}), rms {:.4} mm, worst {}",
            c.id, b.blends, b.max_error_mm, b.max_skin_error_mm, b.rms_error_mm, b.worst
        );
        assert!(
            b.blends >= 100,
            "{}: only {} blends measured",
            c.id,
            b.blends
        );
        assert!(
            b.max_error_mm < 6.0,
            "{}: a sample misses its blend by {:.1} mm ({})",
            c.id,
            b.max_error_mm,
            b.worst
        );
        // 0.99 to 1.01 mm (README); 1.04 to 2.06 before regions followed
        // the poses.
        assert!(
            b.max_skin_error_mm < 1.5,
            "{}: the skin misses a blend by {:.2} mm ({})",
            c.id,
            b.max_skin_error_mm,
            b.worst
        );
    }
}

/// Every bit of the demo pack (signed here), as the player verifies it
/// (`open_signed`, then the contents parsed): each of the 8 bits of every
/// byte outside the members' contents (tar headers and padding, the end
/// of the archive, the manifest, the signature) is flipped on its own,
/// and each one is refused. minisign does not sign its first comment
/// line, so a bit flipped there may go unnoticed by design; a whole byte
/// flipped there (not UTF-8 any more) is refused.
///
/// Inside a member's contents a flipped bit changes nothing the verifier
/// reads but that member's SHA-256, so flipping all 19 MB of them bit by
/// bit (each flip hashing its whole member again) would test SHA-256,
/// not the verifier: there, all 8 bits of 16 bytes of every member (its
/// first 4, its last 4 and 8 spread between) go through the same whole
/// verification. Members the flip does not touch keep their digest, so
/// each verification hashes only what changed.
#[test]
fn every_bit_of_the_demo_pack_is_refused() {
    let keys = keys();
    let demo = Pack::open(build::demo_pack_for_tests()).unwrap();
    let files: Vec<(String, Vec<u8>)> = demo
        .manifest
        .files
        .iter()
        .map(|f| (f.path.clone(), demo.file(&f.path).unwrap().to_vec()))
        .collect();
    let signed =
        lianpu_content::packing::assemble(&demo.manifest, &files, Some(&keys.secret), 0).unwrap();
    let pack = Pack::open(&signed).unwrap();
    // Each listed member's range in the pack and the digest of its bytes.
    let members: Vec<(String, std::ops::Range<usize>, String)> = pack
        .manifest
        .files
        .iter()
        .map(|f| {
            let r = pack.file_range(&f.path).unwrap();
            (
                f.path.clone(),
                r.clone(),
                lianpu_format::pack::hex_sha256(&signed[r]),
            )
        })
        .collect();
    let comment = unsigned_comment(&pack);
    let accepted = |bytes: &[u8], flipped: usize| -> bool {
        let mut digest = |path: &str, range: std::ops::Range<usize>, b: &[u8]| match members
            .iter()
            .find(|(p, r, _)| p == path && *r == range)
        {
            Some((_, r, d)) if !r.contains(&flipped) => d.clone(),
            _ => lianpu_format::pack::hex_sha256(b),
        };
        match Pack::open_signed_with(bytes, &[keys.public.as_str()], &mut digest) {
            Ok((p, _)) => p.validate_contents().is_ok(),
            Err(_) => false,
        }
    };
    assert!(
        accepted(&signed, usize::MAX),
        "the signed demo pack verifies"
    );

    let in_contents = |i: usize| members.iter().any(|(_, r, _)| r.contains(&i));
    let outside: Vec<usize> = (0..signed.len()).filter(|&i| !in_contents(i)).collect();
    let inside: Vec<usize> = members
        .iter()
        .flat_map(|(_, r, _)| {
            let n = r.len();
            let spread = (1..=8).map(move |k| r.start + k * n / 9);
            (r.start..r.start + n.min(4))
                .chain(r.end - n.min(4)..r.end)
                .chain(spread)
        })
        .collect();
    // Two threads, each with its own copy to flip.
    let flip_all = |positions: &[usize]| -> (usize, Vec<String>) {
        let threads = 2;
        let chunk = positions.len().div_ceil(threads);
        std::thread::scope(|scope| {
            let handles: Vec<_> = positions
                .chunks(chunk.max(1))
                .map(|part| {
                    let mut bytes = signed.clone();
                    let comment = comment.clone();
                    let accepted = &accepted;
                    scope.spawn(move || {
                        let (mut flips, mut unnoticed) = (0, Vec::new());
                        for &i in part {
                            let masks: &[u8] = if comment.contains(&i) {
                                &[0xFF]
                            } else {
                                &[1, 2, 4, 8, 16, 32, 64, 128]
                            };
                            for &mask in masks {
                                bytes[i] ^= mask;
                                flips += 1;
                                if accepted(&bytes, i) {
                                    unnoticed.push(format!("byte {i} ^ {mask:#04x}"));
                                }
                                bytes[i] ^= mask;
                            }
                        }
                        (flips, unnoticed)
                    })
                })
                .collect();
            handles.into_iter().fold((0, Vec::new()), |(f, mut u), h| {
                let (flips, unnoticed) = h.join().unwrap();
                u.extend(unnoticed);
                (f + flips, u)
            })
        })
    };
    let (outside_flips, unnoticed) = flip_all(&outside);
    assert!(unnoticed.is_empty(), "went unnoticed: {unnoticed:?}");
    let (inside_flips, unnoticed) = flip_all(&inside);
    assert!(unnoticed.is_empty(), "went unnoticed: {unnoticed:?}");
    println!(
        "demo pack, {} bytes: {outside_flips} flips of the {} bytes outside the members' contents (every bit; {} comment bytes whole) and {inside_flips} inside {} members' contents, all refused",
        signed.len(),
        outside.len(),
        comment.len(),
        members.len()
    );
}

/// `tree`'s file with sub node radius codes set by `code(node, its code,
/// its region's sphere radius)`.
fn recoded(tree: &[u8], code: impl Fn(usize, u8, f32) -> Option<u8>) -> Vec<u8> {
    let t = lianpu_format::tree::SplatTree::parse(tree).unwrap();
    let mut region_sphere = vec![0.0f32; t.header.region_count as usize];
    for i in 0..t.node_count() {
        let n = t.node(i);
        if n.kind == NodeKind::Region {
            region_sphere[n.region as usize] = t.upper(n.upper).unwrap().radius;
        }
    }
    let mut out = tree.to_vec();
    for i in 0..t.node_count() {
        let n = t.node(i);
        let at = t.header.nodes_offset as usize + 12 * i + 10;
        if n.kind == NodeKind::Sub {
            if let Some(q) = code(i, out[at], region_sphere[n.region as usize]) {
                out[at] = q;
            }
        }
    }
    out
}

/// The demo pack with its first character's tree replaced by `edit` of it.
fn with_tree(pack: &[u8], edit: impl Fn(&[u8]) -> Vec<u8>) -> Vec<u8> {
    lianpu_content::packing::repacked(pack, None, |m, files| {
        let f = files
            .iter_mut()
            .find(|f| f.0 == m.characters[0].tree)
            .unwrap();
        f.1 = edit(&f.1);
        Ok(())
    })
    .unwrap()
}

fn contents_error(bytes: &[u8]) -> Option<String> {
    Pack::open(bytes)
        .unwrap()
        .validate_contents()
        .err()
        .map(|e| e.to_string())
}

#[test]
fn splats_larger_than_their_samples_spacing_are_refused() {
    // The region's sphere alone let every sample be as large as its
    // region: a signed pack that took 6 s a frame. A radius is now held to
    // its own samples (FORMAT.md, "Reach").
    let demo = build::demo_pack_for_tests();
    assert_eq!(contents_error(demo), None);
    let summary = lianpu_content::inspect::summarise(demo).unwrap();
    for c in &summary.characters {
        eprintln!(
            "{}: leaf reach {:.2}, area {:.1}, inner {:.3}",
            c.id, c.leaf_reach, c.area_reach, c.inner_reach
        );
    }
    let radius_min = {
        let p = Pack::open(demo).unwrap();
        let t = p.file(&p.manifest.characters[0].tree).unwrap();
        lianpu_format::tree::SplatTree::parse_header(t)
            .unwrap()
            .radius_min
    };
    let largest_within = |sphere: f32| {
        (0..=255u8)
            .rev()
            .find(|&q| quant::decode_radius(q, radius_min) <= sphere)
    };
    // The old attack: every sub node its region's size.
    let err = contents_error(&with_tree(demo, |t| {
        recoded(t, |_, _, sphere| largest_within(sphere))
    }))
    .expect("samples as large as their region were accepted");
    assert!(err.contains("Reach"), "{err}");
    // The widest pack within the rules is accepted...
    let widest = lianpu_content::stress::widest_pack(demo, None).unwrap();
    assert_eq!(contents_error(&widest), None);
    let wide = lianpu_content::inspect::summarise(&widest).unwrap();
    let c = &wide.characters[0];
    eprintln!(
        "widest: leaf reach {:.2}, area {:.1}, inner {:.3}",
        c.leaf_reach, c.area_reach, c.inner_reach
    );
    assert!(c.area_reach > 0.9 * lianpu_format::reach::AREA_REACH);
    assert!(c.inner_reach > 0.9 * lianpu_format::reach::INNER_REACH);
    // ...and two radius steps more (9%) is not: on every sample (the
    // region's area), on one sample (the leaf's own reach: one step is
    // 4.4%, and its share of the area is small), and on one inner node.
    let tree_of = |bytes: &[u8]| {
        let p = Pack::open(bytes).unwrap();
        p.file(&p.manifest.characters[0].tree).unwrap().to_vec()
    };
    let wide_tree = tree_of(&widest);
    let t = lianpu_format::tree::SplatTree::parse(&wide_tree).unwrap();
    // The deepest: well inside its region's sphere.
    let inner = (0..t.node_count())
        .rfind(|&i| t.node(i).kind == NodeKind::Sub && t.node(i).children > 0)
        .unwrap();
    let every_leaf = with_tree(demo, |_| {
        recoded(&wide_tree, |i, q, sphere| {
            let wider = q.saturating_add(2);
            (t.node(i).children == 0 && quant::decode_radius(wider, radius_min) <= sphere)
                .then_some(wider)
        })
    });
    let err = contents_error(&every_leaf).expect("wider samples were accepted");
    assert!(err.contains("discs of its extent"), "{err}");
    let one_inner = with_tree(demo, |_| {
        recoded(&wide_tree, |i, q, _| (i == inner).then(|| q + 6))
    });
    let err = contents_error(&one_inner).expect("a wider inner node was accepted");
    assert!(err.contains("holds its children"), "{err}");
    // One sample as large as its region's sphere, in the region where
    // that is the most samples' spacings; the rest as compiled.
    let room = std::cell::RefCell::new((0usize, 0.0f32));
    let demo_tree = tree_of(demo);
    let dt = lianpu_format::tree::SplatTree::parse(&demo_tree).unwrap();
    recoded(&demo_tree, |i, q, sphere| {
        let ratio = sphere / quant::decode_radius(q, radius_min);
        let mut r = room.borrow_mut();
        if dt.node(i).children == 0 && ratio > r.1 {
            *r = (i, ratio);
        }
        None
    });
    let leaf = room.borrow().0;
    let one_leaf = with_tree(demo, |t| {
        recoded(t, |i, _, sphere| {
            (i == leaf).then(|| largest_within(sphere).unwrap())
        })
    });
    let err = contents_error(&one_leaf).expect("a sample its region's size was accepted");
    assert!(err.contains("times its region's spacing"), "{err}");
}

#[test]
fn paint_textures_and_frames_are_checked_with_the_pack() {
    let demo = build::demo_pack_for_tests();
    let manifest = Pack::open(demo).unwrap().manifest;
    let first = &manifest.characters[0];
    let painted = first.schemes.iter().find(|s| s.paint.is_some()).unwrap();
    let texture = painted.paint.clone().unwrap();
    assert!(first.paint_frames.is_some());
    type Files = Vec<(String, Vec<u8>)>;
    let edited = |edit: &dyn Fn(&mut lianpu_format::pack::Manifest, &mut Files)| {
        lianpu_content::packing::repacked(demo, None, |m, files| {
            edit(m, files);
            Ok(())
        })
        .unwrap()
    };
    let file = |files: &mut Files, path: &str| -> usize {
        files.iter().position(|f| f.0 == path).unwrap()
    };
    // A byte of level 0's image data changed: its PNG checksum fails.
    let damaged = edited(&|_, files| {
        let i = file(files, &texture);
        let at = files[i].1.len() / 3;
        files[i].1[at] ^= 0x40;
    });
    let err = contents_error(&damaged).unwrap();
    assert!(
        err.contains(&texture) && err.contains("texture level"),
        "{err}"
    );
    // Frames for another tree.
    let frames = first.paint_frames.clone().unwrap();
    let other = edited(&|_, files| {
        let i = file(files, &frames);
        files[i].1[16] ^= 1;
    });
    let err = contents_error(&other).unwrap();
    assert!(
        err.contains(&frames) && err.contains("frames are for tree"),
        "{err}"
    );
    // A texture without frames, and a texture on a split.
    let unframed = edited(&|m, _| m.characters[0].paint_frames = None);
    let err = contents_error(&unframed).unwrap();
    assert!(err.contains("has no paint frames"), "{err}");
    let split = first
        .schemes
        .iter()
        .position(|s| s.split.is_some())
        .unwrap();
    let on_split = edited(&|m, _| m.characters[0].schemes[split].paint = Some(texture.clone()));
    let err = contents_error(&on_split).unwrap();
    assert!(
        err.contains("a split face draws its halves' textures"),
        "{err}"
    );
}
