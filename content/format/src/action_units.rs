//! The 23 facial action units of the design, in their fixed order.

pub const ACTION_UNITS: [&str; 23] = [
    "forehead",
    "eyebrow_left",
    "eyebrow_right",
    "upper_eyelid_left",
    "upper_eyelid_right",
    "eyeball_left",
    "eyeball_right",
    "lower_eyelid_left",
    "lower_eyelid_right",
    "nose_bridge",
    "nostril_left",
    "nostril_right",
    "cheek_left",
    "cheek_right",
    "ear_left",
    "ear_right",
    "upper_lip",
    "lower_lip",
    "upper_teeth",
    "lower_teeth",
    "tongue",
    "chin",
    "neck",
];

pub fn index_of(name: &str) -> Option<u8> {
    ACTION_UNITS
        .iter()
        .position(|&n| n == name)
        .map(|i| i as u8)
}

/// Names of the units set in a bit mask (bit i = unit i).
pub fn names_in_mask(mask: u32) -> Vec<&'static str> {
    (0..ACTION_UNITS.len())
        .filter(|i| mask & (1 << i) != 0)
        .map(|i| ACTION_UNITS[i])
        .collect()
}
