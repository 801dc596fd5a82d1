//! The exhibit's runtime, frame by frame, into an offscreen target on the
//! real pipeline: the attract loop plays with captions, a visitor's choice
//! takes over without a blank frame, and a broken character in a pack is
//! reported while the show goes on.

mod common;

use common::*;
use lianpu_kiosk::{Action, KioskConfig, Mode};
use lianpu_player::show::{Show, ShowOptions};
use lianpu_render::Target;

#[test]
fn the_attract_loop_plays_and_a_visitor_takes_over_without_a_blank_frame() {
    let rig = rig();
    let target = Target::new(&rig.gpu, &rig.renderer, 160, 120);
    let mut show = Show::new(
        &rig.gpu,
        &rig.renderer,
        rig.pack.clone(),
        KioskConfig::default(),
        ShowOptions::default(),
        0,
    )
    .unwrap();
    let first = show.kiosk.showing();
    assert_eq!(
        show.kiosk.catalogue.characters[first.character].id,
        "guan-yu"
    );
    let mut t = 0;
    let frame = |show: &mut Show, t: u64| {
        let info = show.frame(
            &rig.gpu,
            &rig.renderer,
            &target.colour_view,
            &target.attachments,
            t,
        );
        let rgba = target.read_rgba(&rig.gpu).unwrap();
        (info, rgba)
    };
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
    let mut show = Show::new(
        &rig.gpu,
        &rig.renderer,
        rig.pack.clone(),
        config,
        ShowOptions::default(),
        0,
    )
    .unwrap();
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
    let show = Show::new(
        &rig.gpu,
        &rig.renderer,
        rig.pack.clone(),
        config.clone(),
        ShowOptions::default(),
        0,
    )
    .unwrap();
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
