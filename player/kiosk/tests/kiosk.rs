use lianpu_kiosk::kiosk::{Request, PAUSE_MS};
use lianpu_kiosk::*;
use lianpu_panel_protocol::message::LedMode;

fn catalogue() -> Catalogue {
    let ch = |id: &str, schemes: &[&str], clips: &[(&str, u32)]| CharacterInfo {
        id: id.into(),
        schemes: schemes.iter().map(|s| s.to_string()).collect(),
        clips: clips
            .iter()
            .map(|&(id, duration_ms)| ClipInfo {
                id: id.into(),
                duration_ms,
            })
            .collect(),
    };
    Catalogue::new(
        vec![
            ch("guan-yu", &["classic", "gold"], &[("a", 2000), ("b", 3000)]),
            ch("bao-zheng", &["classic"], &[("c", 1000)]),
            ch("empty", &[], &[]),
        ],
        &[
            ("guan-yu".into(), "gold".into(), "b".into()),
            ("nobody".into(), "x".into(), "y".into()),
            ("bao-zheng".into(), "classic".into(), "c".into()),
        ],
    )
    .unwrap()
}

#[test]
fn the_catalogue_drops_what_names_nothing() {
    let c = catalogue();
    assert_eq!(
        c.characters.len(),
        2,
        "a character with no clips cannot play"
    );
    assert_eq!(c.attract, vec![(0, 1, 1), (1, 0, 0)]);
    let fallback = Catalogue::new(c.characters.clone(), &[]).unwrap();
    assert_eq!(fallback.attract, vec![(0, 0, 0), (1, 0, 0)]);
    assert!(Catalogue::new(vec![], &[]).is_none());
}

#[test]
fn attract_plays_each_entry_for_its_clip_then_the_next() {
    let mut k = Kiosk::new(catalogue(), 30_000, 0);
    assert_eq!(k.mode(), Mode::Attract { entry: 0 });
    assert_eq!(
        (k.showing().character, k.showing().scheme, k.showing().clip),
        (0, 1, 1)
    );
    k.tick(3000 + PAUSE_MS - 1);
    assert_eq!(
        k.mode(),
        Mode::Attract { entry: 0 },
        "clip b lasts 3 s plus the pause"
    );
    k.tick(3000 + PAUSE_MS);
    assert_eq!(k.mode(), Mode::Attract { entry: 1 });
    assert_eq!(k.showing().started_ms, 3000 + PAUSE_MS);
    assert_eq!(k.clip_ms(5000), 5000 - 3000 - PAUSE_MS);
    let t = 3000 + PAUSE_MS + 1000 + PAUSE_MS;
    k.tick(t);
    assert_eq!(k.mode(), Mode::Attract { entry: 0 }, "the loop wraps");
}

#[test]
fn a_visitor_takes_over_and_the_loop_resumes_after_idle() {
    let mut k = Kiosk::new(catalogue(), 30_000, 0);
    assert_eq!(k.act(&Action::Character("bao-zheng".into()), 500), None);
    assert_eq!(k.mode(), Mode::Visitor { last_input_ms: 500 });
    assert_eq!(k.showing().character, 1);
    assert_eq!(k.showing().started_ms, 500);
    // The visitor's clip loops while they stay.
    k.tick(500 + 1000 + PAUSE_MS);
    assert_eq!(k.showing().started_ms, 500 + 1000 + PAUSE_MS);
    assert!(matches!(k.mode(), Mode::Visitor { .. }));
    k.tick(30_499);
    assert!(matches!(k.mode(), Mode::Visitor { .. }));
    k.tick(30_500);
    assert_eq!(
        k.mode(),
        Mode::Attract { entry: 1 },
        "resumes after the entry it was showing"
    );
}

#[test]
fn schemes_clips_and_characters_cycle() {
    let mut k = Kiosk::new(catalogue(), 30_000, 0);
    k.act(&Action::Character("guan-yu".into()), 10);
    let s = k.showing();
    assert_eq!(
        (s.scheme, s.clip, s.started_ms),
        (1, 1, 10),
        "same character: restart its clip"
    );
    k.act(&Action::NextScheme, 20);
    assert_eq!(k.showing().scheme, 0, "wraps");
    assert_eq!(
        k.showing().started_ms,
        10,
        "a scheme switch does not restart the clip"
    );
    k.act(&Action::NextClip, 30);
    assert_eq!((k.showing().clip, k.showing().started_ms), (0, 30));
    k.act(&Action::PreviousCharacter, 40);
    assert_eq!(k.showing().character, 1);
    k.act(&Action::NextCharacter, 50);
    assert_eq!(k.showing().character, 0);
    assert_eq!(k.act(&Action::NextShape, 60), Some(Request::NextShape));
    assert_eq!(k.act(&Action::Staff, 70), Some(Request::Staff));
    let before = k.showing();
    k.act(&Action::Character("nobody".into()), 80);
    assert_eq!(k.showing(), before, "an unknown id changes nothing");
}

#[test]
fn leds_invite_then_show_the_choice() {
    let config = KioskConfig::parse(
        r#"buttons = ["character:guan-yu", "character:bao-zheng", "next-scheme", ""]"#,
    )
    .unwrap();
    let mut k = Kiosk::new(catalogue(), 30_000, 0);
    assert_eq!(
        k.leds(&config.buttons),
        vec![
            (0, LedMode::Breathe),
            (1, LedMode::Breathe),
            (2, LedMode::On)
        ]
    );
    k.act(&Action::Character("bao-zheng".into()), 1);
    assert_eq!(
        k.leds(&config.buttons),
        vec![(0, LedMode::Off), (1, LedMode::On), (2, LedMode::On)]
    );
    assert_eq!(config.buttons.button_of("bao-zheng"), Some(1));
}

#[test]
fn config_errors_name_the_button() {
    let e = KioskConfig::parse(r#"buttons = ["next-scheme", "dance"]"#).unwrap_err();
    assert!(
        e.to_string().contains("button 1") && e.to_string().contains("dance"),
        "{e}"
    );
    assert!(KioskConfig::parse("frames_per_second = 0").is_err());
    assert!(
        KioskConfig::parse("colour = 1").is_err(),
        "unknown keys are refused"
    );
    let d = KioskConfig::default();
    assert_eq!(d.buttons.on_long_press(4), Some(&Action::Staff));
    assert_eq!(
        d.buttons.on_press(0),
        Some(&Action::Character("guan-yu".into()))
    );
    assert_eq!(d.idle_return_ms, 45_000);
}

#[test]
fn every_config_mistake_names_its_line() {
    let cases = [
        ("idle_return_s = 45\ncolour = 1\n", 2, "unknown field"),
        ("idle_return_s = \"soon\"\n", 1, "f32"),
        ("\n\nframes_per_second = 0\n", 3, "frames_per_second = 0"),
        (
            "buttons = [\n  \"next-scheme\",\n  \"dance\",\n]\n",
            3,
            "button 1",
        ),
        ("[sound]\nvolume = 1.5\n", 2, "volume = 1.5"),
        (
            "[sound]\nquiet = [\n { from = \"22:00\", to = \"7\", volume = 0.2 },\n]\n",
            3,
            "\"7\"",
        ),
        (
            "[hours]\nmonday = \"09:00-17:00\"\ntuesday = \"17:00-09:00\"\n",
            3,
            "tuesday",
        ),
        (
            "[hours]\nclosed = [\"2026-12-25\", \"2026-02-30\"]\n",
            2,
            "2026-02-30",
        ),
        ("[light]\nkey_direction = [0, 0, 0]\n", 2, "direction"),
        ("[hours]\nmonday = \"9-17\"\n", 2, "monday"),
        ("crossfade_s = -1\n", 1, "crossfade_s"),
    ];
    for (text, line, words) in cases {
        let e = KioskConfig::parse(text).unwrap_err();
        assert_eq!(e.line, line, "{text:?}: {e}");
        assert!(e.to_string().contains(words), "{text:?}: {e}");
    }
}

#[test]
fn the_config_sets_hours_sound_light_and_crossfade() {
    use lianpu_kiosk::Civil;
    let c = KioskConfig::parse(
        r#"
crossfade_s = 0.25
[sound]
volume = 0.6
quiet = [{ from = "12:00", to = "13:00", volume = 0.1 }]
[hours]
monday = "10:00-18:00"
saturday = "10:00-12:00, 14:00-20:00"
closed = ["2026-12-25"]
display_off = ["wlopm", "--off", "*"]
[light]
lit = false
"#,
    )
    .unwrap();
    assert_eq!(c.crossfade_ms, 250);
    assert_eq!(KioskConfig::default().crossfade_ms, 400);
    assert_eq!(c.sound.volume_at(12 * 60 + 30), 0.1);
    assert_eq!(c.sound.volume_at(11 * 60), 0.6);
    let monday = |minute| Civil {
        year: 2026,
        month: 12,
        day: 14,
        weekday: 0,
        minute,
    };
    assert!(c.hours.is_open(monday(10 * 60)));
    assert!(!c.hours.is_open(monday(9 * 60)));
    // Tuesday is not listed: closed.
    assert!(!c.hours.is_open(Civil {
        weekday: 1,
        ..monday(11 * 60)
    }));
    assert!(!c.light.lit);
    assert_eq!(c.display_off, ["wlopm", "--off", "*"]);
    // Without [hours] the exhibit never closes.
    assert!(KioskConfig::default().hours.is_open(monday(3 * 60)));
}

#[test]
fn buttons_naming_characters_a_pack_lacks_are_named_with_their_lines() {
    let c = KioskConfig::parse(
        "buttons = [\n  \"character:guan-yu\",\n  \"character:zhang-fei\",\n]\nlong_press = [\"character:nobody\"]\n",
    )
    .unwrap();
    let found = c.check_against(&["guan-yu", "bao-zheng"]);
    assert_eq!(found.len(), 2, "{found:?}");
    assert_eq!(found[0].line, 3);
    assert!(found[0].message.contains("zhang-fei") && found[0].message.contains("bao-zheng"));
    assert_eq!(found[1].line, 5);
    assert!(c
        .check_against(&["guan-yu", "zhang-fei", "nobody"])
        .is_empty());
}

/// A character that cannot be shown is withdrawn: the loop goes on at
/// once with the next entry (no visitor's idle wait), skips it after,
/// and visitors' choices pass it by; with nothing left, nothing plays.
#[test]
fn a_withdrawn_character_is_skipped_by_the_loop_and_by_visitors() {
    let mut k = Kiosk::new(catalogue(), 30_000, 0);
    assert_eq!(k.showing().character, 0);
    assert!(k.withdraw(0, 100));
    assert!(k.is_withdrawn(0));
    assert_eq!(k.mode(), Mode::Attract { entry: 1 }, "the loop went on");
    assert_eq!(k.showing().character, 1);
    assert_eq!(k.showing().started_ms, 100);
    // The loop comes round to entry 0 again and passes it by.
    k.tick(100 + 1000 + PAUSE_MS);
    assert_eq!(k.mode(), Mode::Attract { entry: 1 });
    assert_eq!(k.showing().started_ms, 100 + 1000 + PAUSE_MS);
    // A visitor asking for it, or stepping onto it, gets what can play.
    k.act(&Action::Character("guan-yu".into()), 5000);
    assert_eq!(k.showing().character, 1);
    k.act(&Action::NextCharacter, 5100);
    assert_eq!(k.showing().character, 1);
    k.act(&Action::PreviousCharacter, 5200);
    assert_eq!(k.showing().character, 1);
    // Withdrawn while a visitor watches: back to the loop at once.
    assert!(matches!(k.mode(), Mode::Visitor { .. }));
    assert!(!k.withdraw(1, 6000), "nothing is left to play");
    assert!(matches!(k.mode(), Mode::Attract { .. }));
}
