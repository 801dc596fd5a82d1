//! The exhibit's runtime, frame by frame, into an offscreen target on the
//! real pipeline: the attract loop plays with captions, a visitor's choice
//! takes over without a blank frame, a switch crossfades, a button for a
//! character the pack lacks is said to staff, faults at start stay off
//! the exhibit (the staff screen shows them), and the hours close and
//! open the show. (A character whose files are broken cannot reach the
//! show: a pack is refused whole when any member fails its checks. What is
//! left, a character the GPU cannot take, is withdrawn by the kiosk: its
//! rules are tested in `lianpu-kiosk`, and a tree too large for a smaller
//! GPU here.)

use crate::common;

use common::*;
use lianpu_kiosk::{Action, KioskConfig, Mode};
use lianpu_player::show::{FrameInfo, Show, ShowOptions};
use lianpu_render::Target;

/// The show at time 0 on the demo pack with `config`.
fn show_with(rig: &Rig, config: KioskConfig) -> Show {
    Show::new(
        &rig.gpu,
        &rig.renderer,
        rig.pack.clone(),
        config,
        ShowOptions::default(),
        0,
    )
    .unwrap()
}

/// One frame of `show` at `t` into `target`, and the picture.
fn draw(rig: &Rig, show: &mut Show, target: &Target, t: u64) -> (FrameInfo, Vec<u8>) {
    let info = show.frame(
        &rig.gpu,
        &rig.renderer,
        target.colour(),
        &target.attachments,
        t,
    );
    (info, target.read_rgba(&rig.gpu).unwrap())
}

#[test]
fn the_attract_loop_plays_and_a_visitor_takes_over_without_a_blank_frame() {
    let rig = rig();
    let target = Target::new(&rig.gpu, &rig.renderer, 160, 120);
    let mut show = show_with(&rig, KioskConfig::default());
    let first = show.kiosk.showing();
    assert_eq!(
        show.kiosk.catalogue.characters[first.character].id,
        "guan-yu"
    );
    let mut t = 0;
    let frame = |show: &mut Show, t: u64| draw(&rig, show, &target, t);
    let mut captioned = 0;
    for _ in 0..20 {
        let (info, rgba) = frame(&mut show, t);
        assert!(coverage(&rgba) > 0.05, "frame at {t} ms shows no face");
        if info.caption.is_some() {
            // Caption text is near-white, at the bottom of the picture.
            let bottom = &rgba[4 * 160 * 80..];
            if bottom
                .chunks_exact(4)
                .any(|p| p[0] > 200 && p[1] > 200 && p[2] > 180)
            {
                captioned += 1;
            }
        }
        t += 50;
    }
    assert!(
        captioned > 10,
        "the attract clip's caption showed in {captioned} of 20 frames"
    );

    let target_id = "sun-wukong";
    show.act(&Action::Character(target_id.into()), t);
    assert!(matches!(show.kiosk.mode(), Mode::Visitor { .. }));
    let wanted = show.kiosk.catalogue.find(target_id).unwrap();
    let mut frames_to_switch = None;
    for n in 0..400 {
        let (info, rgba) = frame(&mut show, t);
        assert!(
            coverage(&rgba) > 0.05,
            "frame {n} after the press shows no face"
        );
        if info.drawn_character == wanted {
            frames_to_switch = Some(n);
            break;
        }
        t += 50;
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let n = frames_to_switch.expect("the new character appeared");
    eprintln!("the new character was drawn {n} frames after the press");
    // The loop comes back after the idle time.
    t += KioskConfig::default().idle_return_ms;
    let (info, _) = frame(&mut show, t);
    assert!(matches!(show.kiosk.mode(), Mode::Attract { .. }));
    assert!(info.showing.is_some());
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn a_button_for_a_character_the_pack_lacks_is_reported() {
    let rig = rig();
    let config = KioskConfig::parse(
        "buttons = [\"character:guan-yu\", \"character:nobody\"]\nlong_press = [\"\", \"\"]\n",
    )
    .unwrap();
    let mut show = show_with(&rig, config);
    // Said once at start, naming the button and what the pack has.
    assert_eq!(show.messages_shown(), 1);
    let before = show.kiosk.showing();
    show.act(&Action::Character("nobody".into()), 100);
    // The press changes nothing (the attract loop goes on) and is said on
    // screen, once while the message is up.
    assert!(matches!(show.kiosk.mode(), Mode::Attract { .. }));
    assert_eq!(show.kiosk.showing(), before);
    assert_eq!(show.messages_shown(), 2);
    show.act(&Action::Character("nobody".into()), 200);
    assert_eq!(show.messages_shown(), 2);
    // A character the pack has is still taken (a positive control).
    show.act(&Action::Character("cao-cao".into()), 300);
    assert!(matches!(show.kiosk.mode(), Mode::Visitor { .. }));
}

#[test]
fn the_shipped_config_parses_and_fits_the_demo_pack() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/kiosk.toml");
    let config = KioskConfig::parse(&std::fs::read_to_string(&path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(config.frames_per_second >= 30.0, "{config:?}");
    let rig = rig();
    let show = show_with(&rig, config.clone());
    // Every character button names a character of the pack (else the
    // show says so on screen: one message per such button).
    assert_eq!(show.messages_shown(), 0);
    let characters = config
        .buttons
        .press
        .iter()
        .filter(|a| matches!(a, Some(Action::Character(_))))
        .count();
    assert_eq!(characters, show.kiosk.catalogue.characters.len());
}

/// Face pixels among the picture's top 60% (above the caption bar).
fn face_above_captions(rgba: &[u8], w: usize, h: usize) -> usize {
    rgba[..4 * w * (h * 6 / 10)]
        .chunks_exact(4)
        .filter(|p| is_face(p))
        .count()
}

/// Mean difference per channel over the top 60% of 160x120 pictures (the
/// captions below change with the clip).
fn mean_difference(a: &[u8], b: &[u8]) -> f64 {
    let top = 4 * 160 * 72;
    let (a, b) = (&a[..top], &b[..top]);
    let sum: u64 = a
        .iter()
        .zip(b)
        .enumerate()
        .filter(|(i, _)| i % 4 != 3)
        .map(|(_, (x, y))| x.abs_diff(*y) as u64)
        .sum();
    sum as f64 / (a.len() / 4 * 3) as f64
}

#[test]
fn a_switch_crossfades_without_a_blank_frame() {
    let rig = rig();
    let (w, h) = (160usize, 120usize);
    let target = Target::new(&rig.gpu, &rig.renderer, w as u32, h as u32);
    let config = KioskConfig::default();
    assert_eq!(config.crossfade_ms, 400);
    let mut show = show_with(&rig, config);
    let frame = |show: &mut Show, t: u64| draw(&rig, show, &target, t);
    let mut t = 0;
    let mut last = Vec::new();
    for _ in 0..30 {
        last = frame(&mut show, t).1;
        t += 50;
    }
    let normal = face_above_captions(&last, w, h);
    assert!(normal > w * h / 10, "{normal} face pixels");
    let wanted = show.kiosk.catalogue.find("sun-wukong").unwrap();
    show.act(&Action::Character("sun-wukong".into()), t);
    let mut pictures = Vec::new();
    let mut switched_at = None;
    for n in 0..400 {
        let (info, rgba) = frame(&mut show, t);
        let face = face_above_captions(&rgba, w, h);
        assert!(
            face * 2 >= normal,
            "frame {n} after the press: {face} face pixels of {normal}"
        );
        if switched_at.is_none() && info.drawn_character == wanted {
            switched_at = Some(pictures.len());
        }
        pictures.push(rgba);
        if switched_at.is_some_and(|s| pictures.len() > s + 12) {
            break;
        }
        t += 50;
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let s = switched_at.expect("the new character appeared");
    // The new face arrives under the old picture: no jump at the switch...
    let at_switch = mean_difference(&pictures[s], &pictures[s - 1]);
    assert!(
        at_switch < 3.0,
        "the switch frame differs by {at_switch:.1} levels from the one before"
    );
    // ...then the old picture fades: 200 ms in, the frame is neither the
    // old picture nor the new face, and after 400 ms the new face alone.
    let (mid, done) = (&pictures[s + 4], &pictures[s + 10]);
    let from_old = mean_difference(mid, &pictures[s]);
    let to_new = mean_difference(mid, done);
    let whole = mean_difference(&pictures[s], done);
    assert!(
        whole > 8.0,
        "old and new pictures differ by {whole:.1} levels only"
    );
    assert!(
        from_old > whole * 0.2 && to_new > whole * 0.2,
        "half way: {from_old:.1} from the old, {to_new:.1} from the new (they differ by {whole:.1})"
    );
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn outside_opening_hours_the_screen_is_black_and_opening_starts_the_loop() {
    use lianpu_kiosk::Civil;
    let rig = rig();
    let (w, h) = (96usize, 72usize);
    let target = Target::new(&rig.gpu, &rig.renderer, w as u32, h as u32);
    let config =
        KioskConfig::parse("crossfade_s = 0\n[hours]\nmonday = \"10:00-18:00\"\n").unwrap();
    let mut show = show_with(&rig, config);
    let monday = |hh: u16, mm: u16| Civil {
        year: 2026,
        month: 12,
        day: 14,
        weekday: 0,
        minute: hh * 60 + mm,
    };
    let frame = |show: &mut Show, t: u64| draw(&rig, show, &target, t);
    show.set_local_time(monday(9, 59));
    for t in [0, 50, 100] {
        let (info, rgba) = frame(&mut show, t);
        assert!(!show.is_open());
        assert!(info.caption.is_none());
        assert!(
            rgba.chunks_exact(4).all(|p| p[..3] == [0, 0, 0]),
            "closed but not black at {t} ms"
        );
    }
    // A visitor pressing while closed changes nothing on screen.
    show.act(&Action::NextCharacter, 120);
    show.set_local_time(monday(10, 0));
    let (info, rgba) = frame(&mut show, 150);
    assert!(show.is_open());
    assert!(coverage(&rgba) > 0.1, "open but no face");
    // Opening starts the attract loop from its top.
    assert!(matches!(show.kiosk.mode(), Mode::Attract { entry: 0 }));
    assert_eq!(info.showing.unwrap().started_ms, 150);
    show.set_local_time(monday(18, 0));
    let (_, rgba) = frame(&mut show, 200);
    assert!(!show.is_open() && rgba.chunks_exact(4).all(|p| p[..3] == [0, 0, 0]));
}

#[test]
fn a_character_too_large_for_this_gpu_is_left_out_and_the_show_plays_on() {
    // A GPU that binds only the smallest of the demo's trees: the others
    // are what a pack built for a larger GPU is to a smaller one.
    let pack = demo_pack();
    let mut by_nodes: Vec<(u32, String)> = pack
        .manifest
        .characters
        .iter()
        .map(|c| (c.nodes, c.id.clone()))
        .collect();
    by_nodes.sort();
    let smallest = by_nodes[0].0;
    let larger: Vec<String> = by_nodes
        .iter()
        .filter(|(n, _)| *n > smallest)
        .map(|(_, id)| id.clone())
        .collect();
    assert!(
        !larger.is_empty(),
        "the demo's trees are all {smallest} nodes"
    );
    // Node records may be split across buffers; a tree's colours and child
    // offsets (4 bytes a node each) may not.
    let rig = Rig::with_binding_limit(pack, 4 * smallest as u64);
    // Small enough that its per-pixel buffers fit this device's bindings.
    let target = Target::new(&rig.gpu, &rig.renderer, 96, 72);
    // Whichever character the loop begins with, the show starts on one
    // that fits, and says which it left out.
    let mut show = show_with(&rig, KioskConfig::default());
    let id_of = |show: &Show, c: usize| show.kiosk.catalogue.characters[c].id.clone();
    let shown = id_of(&show, show.kiosk.showing().character);
    assert!(!larger.contains(&shown), "the show began with {shown}");
    let too_large = |m: &String| m.contains("too large for this GPU") && m.contains("MiB");
    let said_at_start = show.messages_said().iter().filter(|m| too_large(m)).count();
    // A visitor asks for each larger character: each is left out in plain
    // words, and the face on screen stays.
    let mut t = 0;
    for id in &larger {
        let c = show.kiosk.catalogue.find(id).unwrap();
        show.act(&Action::Character(id.clone()), t);
        for _ in 0..200 {
            let (info, rgba) = draw(&rig, &mut show, &target, t);
            assert!(
                coverage(&rgba) > 0.05,
                "no face at {t} ms after asking for {id}"
            );
            assert!(!larger.contains(&id_of(&show, info.drawn_character)));
            t += 50;
            if show.kiosk.is_withdrawn(c) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(show.kiosk.is_withdrawn(c), "{id} was not left out");
    }
    let said: Vec<&String> = show
        .messages_said()
        .iter()
        .filter(|m| too_large(m))
        .collect();
    assert_eq!(
        said.len(),
        larger.len(),
        "said: {said:?} ({said_at_start} at start)"
    );
    for id in &larger {
        assert!(
            said.iter()
                .any(|m| m.starts_with(&format!("cannot show {id}:"))),
            "{said:?}"
        );
    }
    // Nothing too large was made on the GPU, so nothing failed there.
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn the_cut_stays_within_a_small_gpus_splat_list() {
    // A GPU whose bindings hold Guan Yu's colours (4 bytes a node) and so
    // a splat list of an eighth of his nodes: a 1 px cut wants more. A
    // full list keeps a different set of splats each frame (a face that
    // flickers), so the show coarsens below it even where the splat
    // budget and the frame time (1 fps: every frame is early) would not.
    let pack = demo_pack();
    let nodes = pack
        .manifest
        .characters
        .iter()
        .find(|c| c.id == "guan-yu")
        .unwrap()
        .nodes;
    let rig = Rig::with_binding_limit(pack, 4 * nodes as u64);
    let target = Target::new(&rig.gpu, &rig.renderer, 96, 72);
    let config = KioskConfig {
        frames_per_second: 1.0,
        ..KioskConfig::default()
    };
    let mut show = show_with(&rig, config);
    let mut full = Vec::new();
    let mut t = 0;
    for f in 0..80 {
        let (info, rgba) = draw(&rig, &mut show, &target, t);
        let drawn = &show.kiosk.catalogue.characters[info.drawn_character].id;
        assert_eq!(drawn, "guan-yu", "the loop left Guan Yu");
        assert_eq!(info.splat_room, Some(nodes / 8));
        assert!(coverage(&rgba) > 0.05, "no face at frame {f}");
        if f >= 40 && info.splats >= info.splat_room {
            full.push((f, info.threshold_px));
        }
        t += 50;
    }
    assert!(
        full.is_empty(),
        "frames (and thresholds) that filled the list of {}: {full:?}",
        nodes / 8
    );
    assert_eq!(rig.gpu.error_count(), 0);
    // Where the list holds every node no cut can outgrow it, and the
    // splat budget alone bounds the cut.
    let rig = self::rig();
    let mut show = show_with(&rig, KioskConfig::default());
    let target = Target::new(&rig.gpu, &rig.renderer, 32, 24);
    assert_eq!(draw(&rig, &mut show, &target, 0).0.splat_room, None);
}

/// Pixels of the staff screen's warning colour (red text on its dark box).
fn warning_pixels(rgba: &[u8]) -> usize {
    let [r, g, b] = lianpu_player::text::WARNING_RGB;
    rgba.chunks_exact(4)
        .filter(|p| p[0].abs_diff(r) < 40 && p[1].abs_diff(g) < 40 && p[2].abs_diff(b) < 40)
        .count()
}

/// Pixels of the staff indicator's amber in the frame's bottom right
/// eighth (the face never reaches there).
fn indicator_pixels(rgba: &[u8], (w, h): (u32, u32)) -> usize {
    let [r, g, b, _] = lianpu_player::show::layers::INDICATOR_RGBA;
    (h * 7 / 8..h)
        .flat_map(|y| (w * 7 / 8..w).map(move |x| (y * w + x) as usize * 4))
        .filter(|&i| {
            let p = &rgba[i..i + 4];
            p[0].abs_diff(r) < 24 && p[1].abs_diff(g) < 24 && p[2].abs_diff(b) < 24
        })
        .count()
}

/// A kiosk started without a sound card or a panel says so to staff, not
/// to visitors: nothing of it over the exhibit but the indicator (the
/// corner of the frame, where the staff box began, is background), both
/// lines on the staff screen, and the indicator gone once they are read,
/// or never there where the config turns it off.
#[test]
fn faults_at_start_go_to_the_staff_screen_not_over_the_exhibit() {
    let rig = rig();
    let size = (320, 240);
    let target = Target::new(&rig.gpu, &rig.renderer, size.0, size.1);
    let faults = [
        "no sound card (Failed to get the config for the given device): the show plays silently (looking for one every 5 s)",
        "no panel found; keyboard only",
    ];
    let started = |config: KioskConfig| {
        let mut show = show_with(&rig, config);
        for f in faults {
            show.apply(lianpu_player::control::Control::Message(f.into()), 10);
        }
        show
    };
    let corner = |rgba: &[u8]| {
        // Inside where the staff box's top left corner was (3% margin).
        let i = (12 * size.0 + 12) as usize * 4;
        rgba[i..i + 3].to_vec()
    };
    let mut show = started(KioskConfig::default());
    assert_eq!(show.messages_shown(), 2);
    for t in [100, 5_000, 25_000] {
        let (_, rgba) = draw(&rig, &mut show, &target, t);
        assert_eq!(
            corner(&rgba),
            background(),
            "staff box over the exhibit at {t} ms"
        );
        assert_eq!(
            warning_pixels(&rgba),
            0,
            "staff text over the exhibit at {t} ms"
        );
        assert!(indicator_pixels(&rgba, size) >= 4, "no indicator at {t} ms");
    }
    // The staff screen (a long press) shows both, in the warning colour.
    show.act(&Action::Staff, 26_000);
    let (_, staff) = draw(&rig, &mut show, &target, 26_050);
    assert_ne!(
        corner(&staff),
        background(),
        "no staff box on the staff screen"
    );
    assert!(
        warning_pixels(&staff) > 100,
        "the faults are not on the staff screen"
    );
    assert_eq!(indicator_pixels(&staff, size), 0);
    // Read: once the screen closes (20 s) the exhibit is clean again.
    let (_, after) = draw(&rig, &mut show, &target, 50_000);
    assert_eq!(corner(&after), background());
    assert_eq!(
        indicator_pixels(&after, size),
        0,
        "the indicator stays after reading"
    );
    // A new fault lights it again.
    show.apply(
        lianpu_player::control::Control::Message(faults[1].into()),
        50_100,
    );
    let (_, again) = draw(&rig, &mut show, &target, 50_150);
    assert!(indicator_pixels(&again, size) >= 4);
    // Turned off in the config: nothing at all.
    let config = KioskConfig::parse(&format!(
        "{}\nstaff_indicator = false\n",
        lianpu_kiosk::config::DEFAULT_TOML
    ))
    .unwrap();
    let mut quiet = started(config);
    let (_, rgba) = draw(&rig, &mut quiet, &target, 100);
    assert_eq!(indicator_pixels(&rgba, size), 0);
    assert_eq!(warning_pixels(&rgba), 0);
    assert_eq!(rig.gpu.error_count(), 0);
}

/// Mean difference per colour channel over the pixels where either
/// picture shows the face.
fn face_difference(a: &[u8], b: &[u8]) -> f64 {
    let (sum, n) = a
        .chunks_exact(4)
        .zip(b.chunks_exact(4))
        .filter(|(p, q)| is_face(p) || is_face(q))
        .fold((0u64, 0u64), |(sum, n), (p, q)| {
            let d: u64 = (0..3).map(|i| p[i].abs_diff(q[i]) as u64).sum();
            (sum + d, n + 3)
        });
    sum as f64 / n.max(1) as f64
}

#[test]
fn a_slow_device_lowers_the_resolution_before_the_detail() {
    // 240 frames a second: no frame here is in time, so the show is a
    // kiosk on a GPU far too slow for it. It draws the face at half
    // resolution (upscaled) and only then coarsens, never past splats of
    // 3 px on screen; a face of blobs would be on time no more often.
    let rig = rig();
    let (w, h) = (320u32, 240u32);
    let target = Target::new(&rig.gpu, &rig.renderer, w, h);
    let slow = KioskConfig {
        frames_per_second: 240.0,
        crossfade_ms: 0,
        ..KioskConfig::default()
    };
    let mut show = show_with(&rig, slow);
    let mut last = None;
    // The clip holds still (a millisecond a frame): what changes is how
    // the face is drawn.
    for f in 0..60u64 {
        let (info, rgba) = draw(&rig, &mut show, &target, f);
        let largest = info.threshold_px / info.scale;
        assert!(
            largest <= 3.0 + 1e-3,
            "frame {f}: splats of {:.2} px at scale {} ({largest:.2} px on screen)",
            info.threshold_px,
            info.scale
        );
        assert!(coverage(&rgba) > 0.05, "frame {f} shows no face");
        last = Some((info, rgba));
    }
    let (info, slow_picture) = last.unwrap();
    assert_eq!(info.scale, 0.5, "the resolution was not lowered");
    assert!(
        (info.threshold_px - 1.5).abs() < 1e-3,
        "at half resolution the threshold is {:.2} px, not 3 px on screen",
        info.threshold_px
    );
    // The same moment on a GPU with time to spare (1 fps: every frame is
    // early): full resolution, the finest cut.
    let quick = KioskConfig {
        frames_per_second: 1.0,
        crossfade_ms: 0,
        ..KioskConfig::default()
    };
    let mut show = show_with(&rig, quick);
    let mut quick_picture = Vec::new();
    for f in 0..10 {
        let (info, rgba) = draw(&rig, &mut show, &target, 59);
        assert_eq!(info.scale, 1.0, "frame {f} at 1 fps was drawn smaller");
        quick_picture = rgba;
    }
    keep_picture("slow-device-half-scale", w, h, &slow_picture);
    keep_picture("slow-device-full-scale", w, h, &quick_picture);
    let difference = face_difference(&slow_picture, &quick_picture);
    eprintln!("slow device against quick: {difference:.2} levels over the face");
    assert!(
        difference < 12.0,
        "the slow device's face differs from the quick one's by {difference:.1} levels"
    );
    assert_eq!(rig.gpu.error_count(), 0);
}

/// The demo pack with its caption font left out (`None`) or replaced by
/// `font`'s bytes, unsigned.
fn demo_with_font(font: Option<&[u8]>) -> std::sync::Arc<lianpu_player::library::LoadedPack> {
    use lianpu_format::pack::{hex_sha256, Pack};
    let demo = Pack::open(demo_pack_bytes()).unwrap();
    let mut m = demo.manifest.clone();
    let path = m
        .caption_font
        .clone()
        .expect("the demo pack carries a font");
    let mut files = Vec::new();
    m.files.retain_mut(|f| {
        if f.path != path {
            files.push((f.path.clone(), demo.file(&f.path).unwrap().to_vec()));
            return true;
        }
        let Some(bytes) = font else {
            return false;
        };
        (f.size, f.sha256) = (bytes.len() as u64, hex_sha256(bytes));
        files.push((f.path.clone(), bytes.to_vec()));
        true
    });
    if font.is_none() {
        m.caption_font = None;
    }
    let bytes = lianpu_content::packing::assemble(&m, &files, None, 0).unwrap();
    loaded_pack(bytes, "a pack with its font changed")
}

#[test]
fn a_pack_without_a_readable_caption_font_plays_on_without_captions_and_says_so() {
    // Without a font the text shaper failed inside itself: a pack with no
    // [captions], or whose font file is not one, took the kiosk down at
    // its first caption.
    let rig = rig();
    let (w, h) = (160u32, 120u32);
    let target = Target::new(&rig.gpu, &rig.renderer, w, h);
    let not_a_font = [b"OTTO".as_slice(), &[0u8; 60]].concat();
    for (font, says) in [
        (None, "carries no caption font"),
        (Some(&not_a_font[..]), "cannot be read as a font"),
    ] {
        let pack = demo_with_font(font);
        let mut show = Show::new(
            &rig.gpu,
            &rig.renderer,
            pack,
            KioskConfig::default(),
            ShowOptions::default(),
            0,
        )
        .unwrap();
        let said: Vec<&String> = show
            .messages_said()
            .iter()
            .filter(|m| m.contains(says) && m.contains("without captions"))
            .collect();
        assert_eq!(said.len(), 1, "{:?}", show.messages_said());
        let mut captioned = 0;
        let mut t = 0;
        for _ in 0..40 {
            let (info, rgba) = draw(&rig, &mut show, &target, t);
            assert!(coverage(&rgba) > 0.05, "no face at {t} ms");
            if info.caption.is_some() {
                captioned += 1;
                // No caption box: the rows under the face are the
                // background's, not a dark bar.
                let row = (h as usize - 12) * w as usize * 4;
                let bar = rgba[row..row + 4 * w as usize]
                    .chunks_exact(4)
                    .filter(|p| p[..3] != background())
                    .count();
                assert!(bar < w as usize / 2, "a caption box at {t} ms ({bar} px)");
            }
            t += 250;
        }
        assert!(captioned > 0, "no frame was due a caption");
        // The staff screen opens without text, and nothing is said twice.
        show.act(&Action::Staff, t);
        draw(&rig, &mut show, &target, t + 50);
        assert_eq!(show.messages_shown(), 1, "{:?}", show.messages_said());
        assert_eq!(rig.gpu.error_count(), 0);
    }
}

/// A sound card 2% fast against the display clock the test drives, its
/// position reported in whole periods of 1024 frames at 48 kHz, as a
/// mixer reports it. It plays a clip only when the clip has sound.
struct FastCard {
    /// The display time now (the test's clock), in milliseconds.
    now: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// The clip playing and the display time it started at.
    playing: Option<(lianpu_player::audio::ClipKey, f64)>,
}

const FAST: f64 = 1.02;

impl FastCard {
    fn true_ms(&self, started: f64) -> f64 {
        let now = self.now.load(std::sync::atomic::Ordering::Relaxed) as f64;
        (now - started).max(0.0) * FAST
    }
}

impl lianpu_player::audio::SoundCard for FastCard {
    fn poll(&mut self) -> Option<String> {
        None
    }

    fn set_volume(&mut self, _volume: f32) {}

    fn follow<'w>(
        &mut self,
        key: Option<lianpu_player::audio::ClipKey>,
        wav: &mut dyn FnMut() -> Option<&'w [u8]>,
        _clip_ms: f64,
    ) -> Option<String> {
        if key.is_some() && key == self.playing.map(|(k, _)| k) {
            return None;
        }
        // Joined where the clip is (as the real card seeks when it
        // starts a clip already under way).
        self.playing = key
            .filter(|_| wav().is_some())
            .map(|k| (k, k.started_ms as f64));
        None
    }

    fn position_ms(&mut self, key: lianpu_player::audio::ClipKey) -> Option<f64> {
        let (_, started) = self.playing.filter(|(k, _)| *k == key)?;
        let period = 1024.0 / 48.0;
        Some((self.true_ms(started) / period).floor() * period)
    }

    fn has_device(&self) -> bool {
        true
    }

    fn figures(&self) -> lianpu_player::audio::AudioFigures {
        Default::default()
    }
}

#[test]
fn the_animation_follows_the_sound_card_not_the_display_clock() {
    // The media clock's own tests are good, but nothing checked that the
    // show feeds it the card's position: passing none left sound and
    // mouth to drift apart unseen. A card 2% fast runs 100 ms ahead of
    // the display over a 5 s clip: the face must be posed on its time.
    let rig = rig();
    let target = Target::new(&rig.gpu, &rig.renderer, 64, 48);
    let config = KioskConfig {
        crossfade_ms: 0,
        ..KioskConfig::default()
    };
    let mut show = show_with(&rig, config);
    let now = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    show.use_sound_card(Box::new(FastCard {
        now: now.clone(),
        playing: None,
    }));
    let interval = 1000 / 60;
    let (mut with_sound, mut checked) = (0, 0);
    for f in 0..480u64 {
        let t = f * interval;
        now.store(t, std::sync::atomic::Ordering::Relaxed);
        let (info, _) = draw(&rig, &mut show, &target, t);
        let showing = info.showing.unwrap();
        let display = (t - showing.started_ms) as f64;
        if info.clip_ms > display + 1.0 {
            with_sound += 1;
        }
        // Well into a clip with sound: the card is ahead by 2% of it.
        if display > 3000.0 && (info.clip_ms - display) > 1.0 {
            let card = display * FAST;
            assert!(
                (info.clip_ms - card).abs() < interval as f64 + 22.0,
                "frame {f}: posed at {:.0} ms, the card at {card:.0}, the display at {display:.0}",
                info.clip_ms
            );
            checked += 1;
        }
    }
    println!("{with_sound} of 480 frames posed on the card's time, {checked} checked against it");
    assert!(
        with_sound > 100 && checked > 20,
        "{with_sound} frames on the card's time, {checked} checked"
    );
}

/// Frames of `show` into `target` until `seconds` of wall time have
/// passed, then `more`: the seconds each of those last took.
fn frame_seconds(
    rig: &Rig,
    show: &mut Show,
    target: &Target,
    seconds: f64,
    more: usize,
) -> (Vec<f64>, FrameInfo) {
    let start = std::time::Instant::now();
    let mut t = 0u64;
    // As the show's controller times a frame: from its start to the GPU
    // finishing it (no read-back).
    let mut step = || {
        let t0 = std::time::Instant::now();
        let info = show.frame(
            &rig.gpu,
            &rig.renderer,
            target.colour(),
            &target.attachments,
            t,
        );
        let _ = rig.gpu.device.poll(wgpu::PollType::wait_indefinitely());
        t += 1;
        (t0.elapsed().as_secs_f64(), info)
    };
    while start.elapsed().as_secs_f64() < seconds {
        step();
    }
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..more {
        let (s, info) = step();
        times.push(s);
        last = Some(info);
    }
    (times, last.expect("at least one frame"))
}

/// The widest pack within the format's rules (every splat as large as a
/// reader accepts), as the player loads it.
fn widest_pack() -> std::sync::Arc<lianpu_player::library::LoadedPack> {
    let wide = lianpu_content::stress::widest_pack(demo_pack_bytes(), None).unwrap();
    loaded_pack(wide, "the widest pack within the rules")
}

#[test]
fn the_widest_pack_within_the_rules_is_narrowed_on_a_slow_device_and_says_so() {
    // A pack whose every splat is as large as the format allows (what a
    // careless exporter could sign): the threshold cannot shrink a sample,
    // so at the coarsest detail the controller narrows the widest splat.
    // That the narrowing then holds a rate is the controller's to show
    // against a cost model (lod's
    // samples_wider_than_the_coarsest_threshold_are_narrowed_until_the_rate_holds),
    // and the grace bench's to measure on a device (player/grace-bench.sh,
    // its widest-pack runs): a wall-clock rate asserted here failed by a
    // tenth under CI's load.
    let rig = rig();
    let (w, h) = (960u32, 540u32);
    let target = Target::new(&rig.gpu, &rig.renderer, w, h);
    let config = KioskConfig {
        // No frame is in time at 240 a second on any device this runs on.
        frames_per_second: 240.0,
        crossfade_ms: 0,
        ..KioskConfig::default()
    };
    let mut slow = Show::new(
        &rig.gpu,
        &rig.renderer,
        widest_pack(),
        config,
        ShowOptions::default(),
        0,
    )
    .unwrap();
    let (first, _) = frame_seconds(&rig, &mut slow, &target, 0.0, 1);
    let (_, info) = frame_seconds(&rig, &mut slow, &target, 0.0, 30);
    let rgba = target.read_rgba(&rig.gpu).unwrap();
    eprintln!(
        "first frame {:.0} ms; after 31 frames samples at most {:.1} times their spacing, scale {}",
        first[0] * 1e3,
        info.leaf_reach,
        info.scale
    );
    // The samples come down to three times their spacing, counted by the
    // GPU as it narrows them, and the face is still there.
    assert!(
        info.leaf_reach <= lianpu_anim::lod::MIN_LEAF_REACH + 1e-3,
        "the samples are drawn up to {:.1} times their spacing",
        info.leaf_reach
    );
    assert!(coverage(&rgba) > 0.05, "no face is left");
    let said = slow.messages_said().to_vec();
    let news = said
        .iter()
        .find(|m| m.contains("no sample is drawn wider than"))
        .unwrap_or_else(|| panic!("the show did not say what it did: {said:?}"));
    eprintln!("said: {news}");
    // The GPU's count of the splats it narrowed: most of this pack's.
    let counted = news
        .split('(')
        .nth(1)
        .and_then(|c| c.split(" splats were wider").next())
        .and_then(|c| c.split_once(" of "))
        .and_then(|(n, of)| Some((n.parse::<u32>().ok()?, of.parse::<u32>().ok()?)))
        .unwrap_or_else(|| panic!("no count of narrowed splats in {news:?}"));
    assert!(
        counted.1 > 0 && counted.0 * 2 > counted.1,
        "only {} of {} splats were narrowed in a pack of the widest splats",
        counted.0,
        counted.1
    );
    keep_picture("widest-pack-slow-device", w, h, &rgba);
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn a_scheme_switch_brings_its_texture_within_a_few_frames() {
    let rig = rig();
    let target = Target::new(&rig.gpu, &rig.renderer, 96, 72);
    let mut show = show_with(&rig, KioskConfig::default());
    let mut t = 0;
    let (first, _) = draw(&rig, &mut show, &target, t);
    assert!(first.textured, "the first face is drawn from its texture");
    let before = show.kiosk.showing().scheme;
    show.act(&Action::NextScheme, t);
    assert_ne!(show.kiosk.showing().scheme, before);
    // The loader decodes the new scheme's texture while the colour column
    // stands in; it arrives within a few frames.
    let mut arrived = None;
    for n in 0..100 {
        t += 16;
        let (info, rgba) = draw(&rig, &mut show, &target, t);
        assert!(
            coverage(&rgba) > 0.05,
            "frame {n} after the switch shows no face"
        );
        if info.textured
            && info.showing.as_ref().map(|s| s.scheme) == Some(show.kiosk.showing().scheme)
        {
            arrived = Some(n);
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let n = arrived.expect("the new scheme's texture arrived");
    println!("the texture arrived {n} frames after the switch");
    assert_eq!(rig.gpu.error_count(), 0);
}
