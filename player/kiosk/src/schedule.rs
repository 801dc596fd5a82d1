//! When the exhibit is open, and how loud it is: opening hours per
//! weekday with closed dates, and quiet hours that lower the volume. Time
//! comes in as a civil date and minute of the day (the caller reads the
//! local clock); nothing here reads one.

/// A local date and time, as the schedule needs it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Civil {
    pub year: i16,
    pub month: u8,
    pub day: u8,
    /// 0 = Monday … 6 = Sunday.
    pub weekday: u8,
    /// Minutes since midnight, 0..1440.
    pub minute: u16,
}

pub const WEEKDAYS: [&str; 7] = [
    "monday",
    "tuesday",
    "wednesday",
    "thursday",
    "friday",
    "saturday",
    "sunday",
];

/// Minutes `from..to` of a day; `to` may be 1440 (midnight at the end).
pub type Span = (u16, u16);

#[derive(Clone, Debug, PartialEq)]
pub struct Hours {
    /// Per weekday (Monday first), the spans the exhibit is open.
    pub days: [Vec<Span>; 7],
    /// Dates closed all day: (year, month, day).
    pub closed: Vec<(i16, u8, u8)>,
}

impl Hours {
    pub fn always() -> Hours {
        Hours {
            days: std::array::from_fn(|_| vec![(0, 1440)]),
            closed: Vec::new(),
        }
    }

    pub fn is_open(&self, at: Civil) -> bool {
        if self.closed.contains(&(at.year, at.month, at.day)) {
            return false;
        }
        self.days[at.weekday as usize % 7]
            .iter()
            .any(|&(from, to)| (from..to).contains(&at.minute))
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quiet {
    pub span: Span,
    pub volume: f32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Sound {
    pub volume: f32,
    /// Every day, these spans play at their own (lower) volume.
    pub quiet: Vec<Quiet>,
}

impl Default for Sound {
    fn default() -> Sound {
        Sound {
            volume: 0.8,
            quiet: Vec::new(),
        }
    }
}

impl Sound {
    pub fn volume_at(&self, minute: u16) -> f32 {
        self.quiet
            .iter()
            .filter(|q| in_span(q.span, minute))
            .map(|q| q.volume)
            .fold(self.volume, f32::min)
    }
}

/// Quiet spans may run past midnight (22:00-07:00).
fn in_span((from, to): Span, minute: u16) -> bool {
    if from <= to {
        (from..to).contains(&minute)
    } else {
        minute >= from || minute < to
    }
}

/// `HH:MM`, 00:00 to 24:00.
pub fn parse_time(text: &str) -> Result<u16, String> {
    let bad = || format!("{text:?} is not a time of day (HH:MM, 00:00 to 24:00)");
    let (h, m) = text.trim().split_once(':').ok_or_else(bad)?;
    let (h, m): (u16, u16) = (h.parse().map_err(|_| bad())?, m.parse().map_err(|_| bad())?);
    if m >= 60 || h > 24 || (h == 24 && m != 0) || m > 59 {
        return Err(bad());
    }
    Ok(h * 60 + m)
}

/// `HH:MM-HH:MM`.
pub fn parse_span(text: &str) -> Result<Span, String> {
    let (a, b) = text
        .split_once('-')
        .ok_or_else(|| format!("{text:?} is not a span of time (HH:MM-HH:MM)"))?;
    Ok((parse_time(a)?, parse_time(b)?))
}

/// A weekday's opening: `"closed"`, or spans separated by commas
/// (`"09:00-12:00, 13:00-17:00"`), each ending after it starts.
pub fn parse_day(text: &str) -> Result<Vec<Span>, String> {
    if text.trim() == "closed" {
        return Ok(Vec::new());
    }
    text.split(',')
        .map(|s| {
            let span = parse_span(s)?;
            if span.1 <= span.0 {
                return Err(format!(
                    "{:?} ends before it starts (opening hours cannot run past midnight; give the next day its own span)",
                    s.trim()
                ));
            }
            Ok(span)
        })
        .collect()
}

/// `YYYY-MM-DD`, a date that exists.
pub fn parse_date(text: &str) -> Result<(i16, u8, u8), String> {
    let bad = || format!("{text:?} is not a date (YYYY-MM-DD)");
    let mut parts = text.trim().split('-');
    let (Some(y), Some(m), Some(d), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(bad());
    };
    let (y, m, d): (i16, u8, u8) = (
        y.parse().map_err(|_| bad())?,
        m.parse().map_err(|_| bad())?,
        d.parse().map_err(|_| bad())?,
    );
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let days = match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if leap => 29,
        2 => 28,
        _ => return Err(bad()),
    };
    if !(1..=days).contains(&d) || !(1970..=9999).contains(&y) {
        return Err(bad());
    }
    Ok((y, m, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(weekday: u8, hhmm: &str) -> Civil {
        Civil {
            year: 2026,
            month: 12,
            day: 14 + weekday,
            weekday,
            minute: parse_time(hhmm).unwrap(),
        }
    }

    #[test]
    fn hours_open_and_close_on_the_minute() {
        let mut hours = Hours::always();
        hours.days[0] = parse_day("09:00-12:00, 13:00-17:30").unwrap();
        hours.days[6] = parse_day("closed").unwrap();
        assert!(!hours.is_open(at(0, "08:59")));
        assert!(hours.is_open(at(0, "09:00")));
        assert!(!hours.is_open(at(0, "12:00")));
        assert!(hours.is_open(at(0, "17:29")));
        assert!(!hours.is_open(at(0, "17:30")));
        assert!(!hours.is_open(at(6, "10:00")));
        assert!(hours.is_open(at(1, "03:00")));
        hours.closed.push((2026, 12, 15));
        assert!(!hours.is_open(at(1, "03:00")));
    }

    #[test]
    fn quiet_hours_lower_the_volume_and_may_cross_midnight() {
        let sound = Sound {
            volume: 0.8,
            quiet: vec![Quiet {
                span: parse_span("22:00-07:00").unwrap(),
                volume: 0.2,
            }],
        };
        assert_eq!(sound.volume_at(parse_time("12:00").unwrap()), 0.8);
        assert_eq!(sound.volume_at(parse_time("23:30").unwrap()), 0.2);
        assert_eq!(sound.volume_at(parse_time("06:59").unwrap()), 0.2);
        assert_eq!(sound.volume_at(parse_time("07:00").unwrap()), 0.8);
    }

    #[test]
    fn bad_times_and_dates_are_refused() {
        for t in ["9", "25:00", "12:60", "24:01", "aa:bb", "-1:00"] {
            assert!(parse_time(t).is_err(), "{t}");
        }
        assert!(parse_day("17:00-09:00").is_err());
        for d in [
            "2026-02-29",
            "2026-13-01",
            "2026-12",
            "2026-12-32",
            "12-25-2026",
        ] {
            assert!(parse_date(d).is_err(), "{d}");
        }
        assert_eq!(parse_date("2028-02-29"), Ok((2028, 2, 29)));
    }
}
