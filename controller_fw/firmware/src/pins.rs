//! The panel's wiring, in one place. Buttons close to ground (pressed
//! reads low). Each button line needs an external 10 kΩ pull-up to 3.3 V
//! beside the internal one: the debouncer passes a line's first edge at
//! once, and the RP2040's weak internal pull-ups (50 to 80 kΩ) let a long
//! cable pick up noise that would read as a 5 ms press. Each button's LED
//! is driven high through a resistor.
//!
//! | button | GPIO | LED GPIO |
//! |---|---|---|
//! | 0 (Guan Yu) | 2 | 10 |
//! | 1 (Bao Zheng) | 3 | 11 |
//! | 2 (Cao Cao) | 4 | 12 |
//! | 3 (Sun Wukong) | 5 | 13 |
//! | 4 (scheme; long: staff) | 6 | 14 |
//! | 5 (clip) | 7 | 15 |
//! | 6 (shape) | 8 | 16 |

use embedded_hal::pwm::SetDutyCycle;
use rp2040_hal::gpio::{DynPinId, FunctionSioInput, Pin, Pins, PullUp};
use rp2040_hal::pwm::{FreeRunning, Pwm0, Pwm5, Pwm6, Pwm7, Slice, Slices};

pub const BUTTONS: usize = 7;

pub type Button = Pin<DynPinId, FunctionSioInput, PullUp>;

/// The LEDs on the hardware PWM slices their GPIOs belong to (10/11: slice
/// 5, 12/13: 6, 14/15: 7, 16: 0), at 1 kHz with 62,500 steps, so breathing
/// and low levels do not flicker.
pub struct Leds {
    s5: Slice<Pwm5, FreeRunning>,
    s6: Slice<Pwm6, FreeRunning>,
    s7: Slice<Pwm7, FreeRunning>,
    s0: Slice<Pwm0, FreeRunning>,
}

/// 125 MHz / 2 / 62,500 = 1 kHz.
const PWM_DIV: u8 = 2;
const PWM_TOP: u16 = 62_499;

fn start<S: rp2040_hal::pwm::SliceId>(s: &mut Slice<S, FreeRunning>) {
    s.set_div_int(PWM_DIV);
    s.set_top(PWM_TOP);
    s.enable();
}

fn duty(c: &mut impl SetDutyCycle, level: u8) {
    let _ = c.set_duty_cycle_fraction(level as u16, 255);
}

impl Leds {
    /// Brightness 0 to 255 of each button's LED.
    pub fn set(&mut self, levels: &[u8; 16]) {
        duty(&mut self.s5.channel_a, levels[0]);
        duty(&mut self.s5.channel_b, levels[1]);
        duty(&mut self.s6.channel_a, levels[2]);
        duty(&mut self.s6.channel_b, levels[3]);
        duty(&mut self.s7.channel_a, levels[4]);
        duty(&mut self.s7.channel_b, levels[5]);
        duty(&mut self.s0.channel_a, levels[6]);
    }
}

/// The test build's stall line (`stall-test`): GPIO 9, unused on a panel.
#[cfg(feature = "stall-test")]
pub type StallLine = Pin<rp2040_hal::gpio::bank0::Gpio9, FunctionSioInput, PullUp>;

pub struct Wired {
    pub buttons: [Button; BUTTONS],
    pub leds: Leds,
    #[cfg(feature = "stall-test")]
    pub stall: StallLine,
}

pub fn take(pins: Pins, mut pwm: Slices) -> Wired {
    let buttons = [
        pins.gpio2.into_pull_up_input().into_dyn_pin(),
        pins.gpio3.into_pull_up_input().into_dyn_pin(),
        pins.gpio4.into_pull_up_input().into_dyn_pin(),
        pins.gpio5.into_pull_up_input().into_dyn_pin(),
        pins.gpio6.into_pull_up_input().into_dyn_pin(),
        pins.gpio7.into_pull_up_input().into_dyn_pin(),
        pins.gpio8.into_pull_up_input().into_dyn_pin(),
    ];
    start(&mut pwm.pwm5);
    start(&mut pwm.pwm6);
    start(&mut pwm.pwm7);
    start(&mut pwm.pwm0);
    pwm.pwm5.channel_a.output_to(pins.gpio10);
    pwm.pwm5.channel_b.output_to(pins.gpio11);
    pwm.pwm6.channel_a.output_to(pins.gpio12);
    pwm.pwm6.channel_b.output_to(pins.gpio13);
    pwm.pwm7.channel_a.output_to(pins.gpio14);
    pwm.pwm7.channel_b.output_to(pins.gpio15);
    pwm.pwm0.channel_a.output_to(pins.gpio16);
    let leds = Leds {
        s5: pwm.pwm5,
        s6: pwm.pwm6,
        s7: pwm.pwm7,
        s0: pwm.pwm0,
    };
    Wired {
        buttons,
        leds,
        #[cfg(feature = "stall-test")]
        stall: pins.gpio9.into_pull_up_input(),
    }
}
