//! Phonemes to visemes: espeak-ng's phoneme mnemonics (English and
//! Mandarin, `espeak-ng -x` prints them) grouped into MPEG-4's visemes
//! (ISO/IEC 14496-2, the FAP set's parameter 1), each drawn by a key pose
//! of the character's pose library.
//!
//! | MPEG-4 | sounds | pose |
//! |---|---|---|
//! | 0 | silence | neutral |
//! | 1 | p, b, m | `b_m_p` |
//! | 2 | f, v | `f_v` |
//! | 3 | T, D (th) | `th` |
//! | 4 | t, d | `d_s_t` |
//! | 5 | k, g, ng, h, Mandarin h | `k` |
//! | 6 | tS, dZ, S, Z; Mandarin zh ch sh r, j q x | `ch_j_sh` |
//! | 7 | s, z; Mandarin z c s | `d_s_t` |
//! | 8 | n, l | `n` |
//! | 9 | r | `r` |
//! | 10 | A: (a) | `aah` |
//! | 11 | e (e, E, schwa) | `eh` |
//! | 12 | I (i, j) | `ee` |
//! | 13 | Q (o) | `oh` |
//! | 14 | U (u, Mandarin ü) | `ooh_q` |
//! | 14, glide | w | `w` |
//!
//! A diphthong (`aI`, `aU`, `eI`, `oU`, Mandarin `ai`, `Au`, `iE`, `y&`)
//! is two visemes, each over half of its time.

/// A viseme: MPEG-4's number and the pose that draws it (`None`: neutral).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viseme {
    pub mpeg4: u8,
    pub pose: Option<&'static str>,
    /// How strongly it holds its time against its neighbours' (the
    /// dominance model's magnitude): lip closures and lip-teeth contacts
    /// win; the tongue's consonants leave the lips to the vowels around.
    pub dominance: f32,
    /// Before and after its own time its dominance falls by e in this
    /// many seconds: a strong viseme must fall fast, or it would pull the
    /// lips shut a whole vowel early, and a closure is released faster
    /// than it is made (the burst).
    pub falloff_s: f32,
    pub release_s: f32,
    /// How much earlier than its sound it pulls: the mouth shapes a vowel
    /// a frame before it is heard (a face that lags its audio reads as
    /// dubbed); a closure's own anticipation is its fall-off.
    pub lead_s: f32,
}

/// A pause: weak, so that the short breaks between Mandarin syllables do
/// not let the mouth fall to rest, while a long pause does.
pub const SILENCE: Viseme = Viseme {
    mpeg4: 0,
    pose: None,
    dominance: 0.5,
    falloff_s: FALLOFF_S,
    release_s: FALLOFF_S,
    lead_s: 0.0,
};
const fn v(mpeg4: u8, pose: &'static str, dominance: f32) -> Viseme {
    Viseme {
        mpeg4,
        pose: Some(pose),
        dominance,
        falloff_s: FALLOFF_S,
        release_s: FALLOFF_S,
        lead_s: 1.0 / 60.0,
    }
}

/// How far a viseme reaches into its neighbours' time, most visemes.
pub const FALLOFF_S: f32 = 0.015;
/// Lips shut within the frame before the sound, are open four frames
/// before, and open again within a frame after (the burst).
pub const PBM: Viseme = Viseme {
    falloff_s: 0.008,
    release_s: 0.0025,
    lead_s: 0.0,
    ..v(1, "b_m_p", 60.0)
};
pub const FV: Viseme = Viseme {
    falloff_s: 0.008,
    release_s: 0.004,
    lead_s: 0.0,
    ..v(2, "f_v", 12.0)
};
pub const TH: Viseme = v(3, "th", 2.0);
pub const TD: Viseme = v(4, "d_s_t", 0.6);
pub const KG: Viseme = v(5, "k", 0.5);
pub const CH: Viseme = v(6, "ch_j_sh", 4.0);
pub const SZ: Viseme = v(7, "d_s_t", 2.0);
pub const NL: Viseme = v(8, "n", 0.6);
pub const R: Viseme = v(9, "r", 2.0);
pub const AA: Viseme = v(10, "aah", 1.0);
pub const EH: Viseme = v(11, "eh", 1.0);
pub const II: Viseme = v(12, "ee", 1.0);
pub const OH: Viseme = v(13, "oh", 1.0);
pub const UU: Viseme = v(14, "ooh_q", 1.2);
pub const W: Viseme = v(14, "w", 3.0);

/// Every pose a viseme is drawn with: a speaking character's pose library
/// needs them all.
pub const POSES: [&str; 14] = [
    "b_m_p", "f_v", "th", "d_s_t", "k", "ch_j_sh", "n", "r", "aah", "eh", "ee", "oh", "ooh_q", "w",
];

fn vowel(c: char) -> Option<Viseme> {
    Some(match c {
        'a' | 'A' | '&' | 'V' => AA,
        'e' | 'E' | '@' | '3' => EH,
        'i' | 'I' => II,
        'o' | 'O' | '0' | 'Q' => OH,
        'u' | 'U' | 'y' | 'Y' => UU,
        _ => return None,
    })
}

/// The visemes of one espeak-ng phoneme, in order (two for a diphthong);
/// `None` for a mnemonic this table does not know.
pub fn of_phoneme(mnemonic: &str) -> Option<Vec<Viseme>> {
    // Stress, tone and length marks say nothing about the lips (tones
    // are trailing digits: `iE21`; `0` alone is a vowel).
    let mut p: String = mnemonic
        .trim_start_matches(['\'', ',', '%', '='])
        .chars()
        .filter(|c| !matches!(c, ':' | '!' | '#' | '[' | ';'))
        .collect();
    while p.len() > 1 && p.ends_with(|c: char| c.is_ascii_digit()) {
        p.pop();
    }
    if p.is_empty() || p.starts_with('_') || p.starts_with('(') {
        return Some(vec![SILENCE]);
    }
    let starts = |prefixes: &[&str]| prefixes.iter().any(|x| p.starts_with(x));
    let one = |v: Viseme| Some(vec![v]);
    if starts(&["tS", "dZ", "S", "Z", "ts.", "s.", "z.", "C"]) {
        return one(CH);
    }
    if starts(&["ts", "dz", "s", "z"]) {
        return one(SZ);
    }
    let first = p.chars().next()?;
    match first {
        'p' | 'b' | 'm' => one(PBM),
        'f' | 'v' => one(FV),
        'T' | 'D' => one(TH),
        't' | 'd' => one(TD),
        'k' | 'g' | 'N' | 'x' | 'X' | 'h' | 'q' | 'G' => one(KG),
        'n' | 'l' | 'L' | 'J' => one(NL),
        'r' | 'R' | '*' => one(R),
        'w' => one(W),
        'j' => one(II),
        _ => {
            let vs: Vec<Viseme> = p.chars().filter_map(vowel).collect();
            match vs.len() {
                0 => None,
                1 => Some(vs),
                _ => {
                    let mut two = vec![vs[0]];
                    if vs[vs.len() - 1] != vs[0] {
                        two.push(vs[vs.len() - 1]);
                    }
                    Some(two)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn english_and_mandarin_phonemes_find_their_visemes() {
        for (p, want) in [
            ("m", vec![PBM]),
            ("b", vec![PBM]),
            ("p", vec![PBM]),
            ("f", vec![FV]),
            ("tS", vec![CH]),
            ("tS;", vec![CH]),
            ("S;", vec![CH]),
            ("ts.", vec![CH]),
            ("tsh", vec![SZ]),
            ("s", vec![SZ]),
            ("th", vec![TD]),
            ("N", vec![KG]),
            ("aI", vec![AA, II]),
            ("'Au55", vec![AA, UU]),
            ("iE21", vec![II, EH]),
            ("y&", vec![UU, AA]),
            ("i[", vec![II]),
            (";", vec![SILENCE]),
            ("0", vec![OH]),
            ("o@", vec![OH, EH]),
            ("i:", vec![II]),
            ("_|", vec![SILENCE]),
            ("_:", vec![SILENCE]),
            ("(en)", vec![SILENCE]),
        ] {
            assert_eq!(of_phoneme(p), Some(want), "{p}");
        }
        assert_eq!(of_phoneme("?"), None);
    }

    #[test]
    fn every_viseme_pose_is_listed() {
        for v in [PBM, FV, TH, TD, KG, CH, SZ, NL, R, AA, EH, II, OH, UU, W] {
            assert!(POSES.contains(&v.pose.unwrap()), "{v:?}");
        }
    }
}
