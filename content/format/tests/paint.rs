//! Paint frames and paint textures (FORMAT.md sections 9 and 10): round
//! trips, and each kind of damage refused by name.

use lianpu_format::paint_frames::{self, PaintFrame, PaintFrames};
use lianpu_format::texture::{self, PaintTexture};

fn frames() -> Vec<Option<PaintFrame>> {
    vec![
        Some(PaintFrame {
            uv: [0.25, 0.75],
            du: [0.05, 0.0, -0.01],
            dv: [0.0, -0.05, 0.002],
        }),
        None,
        Some(PaintFrame {
            uv: [1.0, 1.0],
            du: [0.0; 3],
            dv: [0.0; 3],
        }),
    ]
}

#[test]
fn paint_frames_round_trip_within_their_steps() {
    let bytes = paint_frames::encode(7, &frames());
    let f = PaintFrames::parse(&bytes, 7, 3).unwrap();
    assert_eq!(f.len(), 3);
    assert_eq!(f.bytes().len(), 48);
    let a = f.get(0).unwrap().unwrap();
    assert!((a.uv[0] - 0.25).abs() < 1e-4 && (a.uv[1] - 0.75).abs() < 1e-4);
    assert!((a.du[0] - 0.05).abs() < 1e-4 && (a.dv[2] - 0.002).abs() < 1e-5);
    assert_eq!(f.get(1), Some(None));
    // The very corner is a frame, one step in, not the mark of none.
    let c = f.get(2).unwrap().unwrap();
    assert!(c.uv[0] > 0.9999 && c.uv[1] == 1.0);
    assert_eq!(f.get(3), None);
}

#[test]
fn damaged_paint_frames_are_refused() {
    let good = paint_frames::encode(7, &frames());
    let err = |bytes: &[u8], tree: u64, nodes: usize| {
        PaintFrames::parse(bytes, tree, nodes)
            .err()
            .map(|e| e.to_string())
    };
    assert!(err(&good, 8, 3).unwrap().contains("not 0000000000000008"));
    assert!(err(&good, 7, 4).unwrap().contains("3 frames for 4 nodes"));
    assert!(err(&good[..good.len() - 1], 7, 3)
        .unwrap()
        .contains("ends early"));
    let mut longer = good.clone();
    longer.push(0);
    assert!(err(&longer, 7, 3).unwrap().contains("after the frames"));
    let mut nan = good.clone();
    nan[32 + 4..32 + 6].copy_from_slice(&half::f16::NAN.to_le_bytes());
    assert!(err(&nan, 7, 3).unwrap().contains("not a finite number"));
    let mut stray = good.clone();
    stray[48 + 8] = 1;
    assert!(err(&stray, 7, 3)
        .unwrap()
        .contains("no frame but nonzero gradients"));
    for at in 0..good.len() {
        let mut b = good.clone();
        b[at] ^= 0x5a;
        let _ = PaintFrames::parse(&b, 7, 3);
    }
}

/// A 4x2 picture: left half red, right half white.
fn picture() -> Vec<u8> {
    (0..8)
        .flat_map(|i| {
            if i % 4 < 2 {
                [200, 0, 0]
            } else {
                [255, 255, 255]
            }
        })
        .collect()
}

#[test]
fn a_texture_carries_every_level_down_to_one_pixel() {
    let bytes = texture::encode(&picture(), 4, 2);
    let t = PaintTexture::parse(&bytes).unwrap();
    assert_eq!((t.width, t.height, t.level_count()), (4, 2, 3));
    let levels = t.decode_all().unwrap();
    assert_eq!(levels[0][..4], [200, 0, 0, 255]);
    assert_eq!(levels[0][12..16], [255, 255, 255, 255]);
    assert_eq!((t.level_size(1), levels[1].len()), ((2, 1), 8));
    // One pixel: the mean in linear light, brighter than the sRGB mean
    // (227, 127, 127) of red and white.
    let last = &levels[2];
    assert_eq!(last.len(), 4);
    assert!(last[0] > 227 && last[1] > 127, "{last:?}");
}

#[test]
fn damaged_textures_are_refused() {
    let good = texture::encode(&picture(), 4, 2);
    let err = |b: &[u8]| {
        PaintTexture::parse(b)
            .and_then(|t| t.decode_all().map(|_| ()))
            .err()
            .map(|e| e.to_string())
    };
    assert_eq!(err(&good), None);
    let with = |at: usize, v: u32| {
        let mut b = good.clone();
        b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        b
    };
    assert!(err(&with(8, 3)).unwrap().contains("power of two"));
    assert!(err(&with(8, 8192))
        .unwrap()
        .contains("power of two up to 4096"));
    assert!(err(&with(16, 2))
        .unwrap()
        .contains("2 levels; a 4x2 texture has 3"));
    assert!(err(&with(32, 41)).unwrap().contains("not at 56"));
    assert!(err(&good[..good.len() - 3]).unwrap().contains("ends early"));
    let mut longer = good.clone();
    longer.push(0);
    assert!(err(&longer).unwrap().contains("after the last level"));
    // A level of the wrong size: level 0's PNG where level 1 should be.
    let level0 = u32::from_le_bytes(good[36..40].try_into().unwrap()) as usize;
    let png0 = good[56..56 + level0].to_vec();
    let mut rest = good[..32].to_vec();
    let lens: Vec<usize> = (0..3)
        .map(|i| u32::from_le_bytes(good[36 + 8 * i..40 + 8 * i].try_into().unwrap()) as usize)
        .collect();
    let mut pngs: Vec<Vec<u8>> = Vec::new();
    let mut at = 56;
    for l in &lens {
        pngs.push(good[at..at + l].to_vec());
        at += l;
    }
    pngs[1] = png0;
    let mut offset = 56u32;
    for p in &pngs {
        rest.extend_from_slice(&offset.to_le_bytes());
        rest.extend_from_slice(&(p.len() as u32).to_le_bytes());
        offset += p.len() as u32;
    }
    for p in &pngs {
        rest.extend_from_slice(p);
    }
    assert!(err(&rest).unwrap().contains("is a 4x2"), "{:?}", err(&rest));
    for at in 0..good.len() {
        let mut b = good.clone();
        b[at] ^= 0x5a;
        let _ = err(&b);
    }
}
