//! Every reader over valid files, then over damaged and truncated ones:
//! round trips hold, and no input makes a reader panic.

use lianpu_format::colours::{self, ColourColumn};
use lianpu_format::features::{FeaturePoint, FeatureRegion, FeatureTable, Part};
use lianpu_format::poses::{Displacement, Pose, PoseCategory, PoseLibrary, Residual};
use lianpu_format::quant;
use lianpu_format::track::{Easing, Key, Track};
use lianpu_format::tree::{NodeKind, NodeRecord, SplatTree, TreeData, UpperNode, NO_REGION};

fn sub(region: u16, children: u8, a: f32, b: f32) -> NodeRecord {
    NodeRecord::Sub {
        alpha: quant::encode_ab(a).unwrap(),
        beta: quant::encode_ab(b).unwrap(),
        d: 3,
        normal: quant::encode_normal([0.0, 0.0, 1.0]),
        radius: 10,
        region,
        children,
        cone: if children == 0 { 1 } else { 3 },
    }
}

/// root -> two regions -> (2 leaves | one inner node -> 3 leaves)
fn small_tree() -> TreeData {
    let upper = |region: u16| UpperNode {
        centre: [0.0, 0.0, 1.0],
        radius: 2.0,
        normal: [0.0, 0.0, 1.0],
        action_unit: 0,
        region,
    };
    TreeData {
        tree_id: 0x1234_5678_9abc_def0,
        region_count: 2,
        d_scale: 1e-4,
        radius_min: 1e-3,
        level_starts: vec![0, 1, 3, 7],
        upper: vec![upper(NO_REGION), upper(0), upper(1)],
        nodes: vec![
            NodeRecord::Upper {
                kind: NodeKind::Cluster,
                upper: 0,
                region: NO_REGION,
                children: 2,
                cone: 0,
            },
            NodeRecord::Upper {
                kind: NodeKind::Region,
                upper: 1,
                region: 0,
                children: 2,
                cone: 0,
            },
            NodeRecord::Upper {
                kind: NodeKind::Region,
                upper: 2,
                region: 1,
                children: 2,
                cone: 0,
            },
            sub(0, 0, 0.2, 0.3),
            sub(0, 0, 0.6, 0.1),
            sub(1, 0, 0.3, 0.3),
            sub(1, 3, 0.5, 0.2),
            sub(1, 0, 0.5, 0.1),
            sub(1, 0, 0.4, 0.3),
            sub(1, 0, 0.6, 0.2),
        ],
    }
}

#[test]
fn tree_cones_round_trip_and_a_version_1_tree_must_leave_them_zero() {
    let bytes = small_tree().encode();
    let t = SplatTree::parse(&bytes).unwrap();
    assert_eq!(t.header.version, 2);
    let cones: Vec<u8> = (0..t.node_count()).map(|i| t.node(i).cone).collect();
    assert_eq!(cones, [0, 0, 0, 1, 1, 1, 3, 1, 1, 1]);
    // The same file as version 1: cone bits there are damage.
    let mut v1 = bytes.clone();
    v1[4..6].copy_from_slice(&1u16.to_le_bytes());
    let err = SplatTree::parse(&v1).unwrap_err().to_string();
    assert!(err.contains("reserved"), "{err}");
    // A version 1 tree with the bits clear still reads: no node has a cone.
    let mut clear = small_tree();
    for n in &mut clear.nodes {
        match n {
            NodeRecord::Sub { cone, .. } | NodeRecord::Upper { cone, .. } => *cone = 0,
        }
    }
    let mut v1 = clear.encode();
    v1[4..6].copy_from_slice(&1u16.to_le_bytes());
    let t = SplatTree::parse(&v1).unwrap();
    assert_eq!(t.header.version, 1);
    assert!((0..t.node_count()).all(|i| t.node(i).cone == 0));
    // A later version is refused by name.
    let mut v3 = bytes;
    v3[4..6].copy_from_slice(&3u16.to_le_bytes());
    let err = SplatTree::parse(&v3).unwrap_err().to_string();
    assert!(err.contains("version 3"), "{err}");
}

#[test]
fn cone_classes_round_up() {
    use lianpu_format::tree::{cone_class, CONE_DEGREES};
    assert_eq!(cone_class(0.0), 1);
    assert_eq!(cone_class(2.0), 1);
    assert_eq!(cone_class(2.01), 2);
    assert_eq!(cone_class(79.0), 7);
    assert_eq!(cone_class(80.5), 0);
    assert_eq!(cone_class(f32::NAN), 0);
    for k in 1..8u8 {
        assert!(CONE_DEGREES[k as usize] >= CONE_DEGREES[k as usize - 1] || k == 1);
        assert_eq!(cone_class(CONE_DEGREES[k as usize]), k);
    }
}

fn features() -> FeatureTable {
    let p = |x: f32, y: f32| FeaturePoint {
        position: [x, y, 0.0],
        normal: [0.0, 0.0, 1.0],
    };
    FeatureTable {
        points: vec![p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0), p(1.0, 1.0)],
        regions: vec![
            FeatureRegion {
                points: [0, 1, 2],
                action_unit: 0,
                part: Part::Skin,
            },
            FeatureRegion {
                points: [1, 3, 2],
                action_unit: 21,
                part: Part::LowerTeeth,
            },
        ],
        action_units: lianpu_format::action_units::ACTION_UNITS
            .iter()
            .map(|s| s.to_string())
            .collect(),
    }
}

fn poses() -> PoseLibrary {
    PoseLibrary {
        point_count: 4,
        node_count: 10,
        residual_ab_scale: 1e-4,
        residual_d_scale: 1e-5,
        poses: vec![
            Pose {
                name: "smile".into(),
                category: PoseCategory::Expression,
                action_units: 0b101,
                displacements: vec![
                    Displacement {
                        point: 1,
                        delta: [0.1, 0.0, 0.0],
                    },
                    Displacement {
                        point: 3,
                        delta: [0.0, 0.2, 0.0],
                    },
                ],
                residuals: vec![Residual {
                    node: 4,
                    d_alpha: 5,
                    d_beta: -3,
                    d_d: 100,
                }],
            },
            Pose {
                name: "aah".into(),
                category: PoseCategory::Phoneme,
                action_units: 1 << 21,
                displacements: vec![],
                residuals: vec![],
            },
        ],
    }
}

fn track() -> Track {
    Track {
        pose_count: 2,
        audio: "characters/x/audio/a.wav".into(),
        keys: vec![
            Key {
                start_ms: 0,
                duration_ms: 500,
                rotation: [0.0, 10.0, 0.0],
                still: false,
                easing: Easing::Cosine,
                weights: vec![(0, 1.0)],
                caption_zh: "你好".into(),
                caption_en: "Hello".into(),
            },
            Key {
                start_ms: 500,
                duration_ms: 250,
                rotation: [0.0; 3],
                still: true,
                easing: Easing::Linear,
                weights: vec![(0, 0.5), (1, 0.5)],
                caption_zh: String::new(),
                caption_en: String::new(),
            },
        ],
    }
}

#[test]
fn round_trips() {
    let t = small_tree().encode();
    let tree = SplatTree::parse(&t).unwrap();
    assert_eq!(tree.node_count(), 10);
    assert_eq!(tree.header.sample_count, 6);
    assert_eq!(tree.level_count(), 4);
    assert_eq!(tree.first_children()[..3], [1, 3, 5]);
    assert_eq!(tree.node(6).children, 3);
    assert!((tree.node(3).alpha - 0.2).abs() <= quant::AB_STEP);
    assert_eq!(tree.complete_levels(t.len()), 4);
    assert_eq!(tree.complete_levels(t.len() - 1), 3);
    assert_eq!(
        FeatureTable::parse(&features().encode()).unwrap(),
        features()
    );
    assert_eq!(PoseLibrary::parse(&poses().encode()).unwrap(), poses());
    assert_eq!(Track::parse(&track().encode()).unwrap(), track());
    let col = colours::encode(tree.header.tree_id, &[[1, 2, 3, 255]; 10]);
    assert_eq!(
        ColourColumn::parse(&col, tree.header.tree_id, 10)
            .unwrap()
            .get(9),
        Some([1, 2, 3, 255])
    );
    assert!(
        ColourColumn::parse(&col, 99, 10).is_err(),
        "a column for another tree was accepted"
    );
}

#[test]
fn structural_lies_are_caught() {
    let mut t = small_tree();
    t.nodes[6] = sub(1, 2, 0.5, 0.2); // children no longer add up to the next level
    assert!(SplatTree::parse(&t.encode())
        .unwrap_err()
        .to_string()
        .contains("children"));
    let mut t = small_tree();
    t.nodes[4] = sub(1, 0, 0.6, 0.1); // a sample in the wrong region
    assert!(SplatTree::parse(&t.encode())
        .unwrap_err()
        .to_string()
        .contains("region"));
    // Samples as large as the format can say (radius code 255): a hostile
    // pack whose splats each cover the screen.
    let mut t = small_tree();
    if let NodeRecord::Sub { radius, .. } = &mut t.nodes[5] {
        *radius = 255;
    }
    let err = SplatTree::parse(&t.encode()).unwrap_err().to_string();
    assert!(err.contains("larger than its region"), "{err}");
    let mut t = small_tree();
    t.upper[1].action_unit = 23;
    let err = SplatTree::parse(&t.encode()).unwrap_err().to_string();
    assert!(err.contains("action unit 23"), "{err}");
    let mut f = features();
    f.regions[0].points = [0, 0, 2];
    assert!(FeatureTable::parse(&f.encode()).is_err());
    let mut p = poses();
    p.poses[0].displacements.reverse();
    assert!(PoseLibrary::parse(&p.encode())
        .unwrap_err()
        .to_string()
        .contains("out of order"));
    let mut k = track();
    k.keys[1].start_ms = 400;
    assert!(Track::parse(&k.encode())
        .unwrap_err()
        .to_string()
        .contains("previous key ends"));
}

/// A small deterministic generator, so a failure repeats.
struct XorShift(u64);
impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

fn walk_tree(data: &[u8]) {
    if let Ok(t) = SplatTree::parse(data) {
        for i in 0..t.node_count() {
            let n = t.node(i);
            if n.kind != NodeKind::Sub {
                t.upper(n.upper).unwrap();
            }
        }
        let _ = t.first_children();
        let _ = t.complete_levels(data.len() / 2);
    }
}

fn hammer(name: &str, valid: &[u8], parse: impl Fn(&[u8])) {
    for cut in 0..valid.len() {
        parse(&valid[..cut]);
    }
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15 ^ valid.len() as u64);
    let mut buf = valid.to_vec();
    for _ in 0..20_000 {
        buf.copy_from_slice(valid);
        for _ in 0..1 + rng.next() % 4 {
            let i = (rng.next() % buf.len() as u64) as usize;
            buf[i] = rng.next() as u8;
        }
        parse(&buf);
    }
    // Huge counts and offsets must not allocate what they claim.
    for at in (0..valid.len().min(64)).step_by(4) {
        buf.copy_from_slice(valid);
        buf[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        parse(&buf);
    }
    eprintln!("{name}: survived");
}

#[test]
fn damaged_files_never_panic() {
    hammer("tree", &small_tree().encode(), walk_tree);
    hammer("features", &features().encode(), |d| {
        drop(FeatureTable::parse(d))
    });
    hammer("poses", &poses().encode(), |d| drop(PoseLibrary::parse(d)));
    hammer("track", &track().encode(), |d| drop(Track::parse(d)));
    hammer("colours", &colours::encode(7, &[[9; 4]; 10]), |d| {
        drop(ColourColumn::parse(d, 7, 10))
    });
}
