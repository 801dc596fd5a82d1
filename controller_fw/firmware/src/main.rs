//! Lianpu control panel firmware (Raspberry Pi Pico, RP2040). One loop:
//! service USB (a composite device: HID for the button bitmap and LEDs,
//! CDC serial for the framed protocol), and once per millisecond scan the
//! buttons through `PanelCore` (the same logic the host tests and the
//! simulated panel run), send what it produces, and drive the LEDs by
//! software PWM. The hardware watchdog resets a hung panel within 100 ms.

#![no_std]
#![no_main]

mod pins;

use embedded_hal::digital::{InputPin, OutputPin};
use lianpu_panel_protocol::debounce::DebounceConfig;
use lianpu_panel_protocol::frame::{self, Decoder, MAX_FRAME};
use lianpu_panel_protocol::hid::{LedReport, REPORT_DESCRIPTOR};
use lianpu_panel_protocol::panel::PanelCore;
use panic_halt as _;
use rp2040_hal::{self as hal, entry, fugit::ExtU32, pac, usb::UsbBus, Clock};
use usb_device::class_prelude::UsbBusAllocator;
use usb_device::prelude::*;
use usbd_hid::hid_class::HIDClass;
use usbd_serial::SerialPort;

/// The second-stage bootloader for the Pico's W25Q080 flash.
#[link_section = ".boot2"]
#[used]
pub static BOOT2: [u8; 256] = rp2040_boot2::BOOT_LOADER_W25Q080;

const XTAL_FREQ_HZ: u32 = 12_000_000;
/// pid.codes test ids (PROTOCOL.md); the player looks for these.
const USB_VID: u16 = 0x1209;
const USB_PID: u16 = 0x4C50;
const FIRMWARE: [u8; 3] = [0, 1, 0];

#[entry]
fn main() -> ! {
    let mut pac = pac::Peripherals::take().unwrap();
    let mut watchdog = hal::Watchdog::new(pac.WATCHDOG);
    let clocks = hal::clocks::init_clocks_and_plls(
        XTAL_FREQ_HZ,
        pac.XOSC,
        pac.CLOCKS,
        pac.PLL_SYS,
        pac.PLL_USB,
        &mut pac.RESETS,
        &mut watchdog,
    )
    .ok()
    .unwrap();
    let sio = hal::Sio::new(pac.SIO);
    let gpio = hal::gpio::Pins::new(
        pac.IO_BANK0,
        pac.PADS_BANK0,
        sio.gpio_bank0,
        &mut pac.RESETS,
    );
    let (mut buttons, mut leds) = pins::take(gpio);
    let timer = hal::Timer::new(pac.TIMER, &mut pac.RESETS, &clocks);
    let _ = clocks.system_clock.freq();

    let bus = UsbBusAllocator::new(UsbBus::new(
        pac.USBCTRL_REGS,
        pac.USBCTRL_DPRAM,
        clocks.usb_clock,
        true,
        &mut pac.RESETS,
    ));
    let mut serial = SerialPort::new(&bus);
    // Polled every millisecond by the host: the 1 kHz report rate.
    let mut hid = HIDClass::new(&bus, &REPORT_DESCRIPTOR, 1);
    let mut usb = UsbDeviceBuilder::new(&bus, UsbVidPid(USB_VID, USB_PID))
        .strings(&[StringDescriptors::default()
            .manufacturer("Lianpu")
            .product("Lianpu button panel")
            .serial_number("LP-0001")])
        .unwrap()
        .composite_with_iads()
        .build();

    let mut core = PanelCore::new(FIRMWARE, pins::BUTTONS as u8, DebounceConfig::default());
    let mut decoder = Decoder::default();
    let mut frame_buf = [0u8; MAX_FRAME];
    let mut rx = [0u8; 64];
    let mut last_ms = u32::MAX;
    watchdog.start(100_000.micros());
    loop {
        if usb.poll(&mut [&mut serial, &mut hid]) {
            if let Ok(n) = serial.read(&mut rx) {
                for &b in &rx[..n] {
                    if let Some(Ok(msg)) = decoder.push(b) {
                        if let Some(reply) = core.receive(&msg) {
                            let len = frame::encode(&reply, &mut frame_buf);
                            let _ = serial.write(&frame_buf[..len]);
                        }
                    }
                }
            }
            let mut out = [0u8; 8];
            if let Ok(n) = hid.pull_raw_output(&mut out) {
                if let Ok(r) = LedReport::parse(&out[..n]) {
                    core.receive_hid_leds(r);
                }
            }
        }
        let now_us = timer.get_counter().ticks();
        let now_ms = (now_us / 1000) as u32;
        if now_ms == last_ms {
            continue;
        }
        last_ms = now_ms;
        watchdog.feed();
        let mut raw = 0u16;
        for (i, b) in buttons.iter_mut().enumerate() {
            if b.is_low().unwrap_or(false) {
                raw |= 1 << i;
            }
        }
        let (messages, report) = core.scan(raw, now_ms);
        if let Some(r) = report {
            let _ = hid.push_raw_input(&r.encode());
        }
        for m in &messages {
            let len = frame::encode(m, &mut frame_buf);
            // A host not reading the serial port must not stall the scan.
            let _ = serial.write(&frame_buf[..len]);
        }
        // Software PWM: 16 levels at 1 kHz.
        let levels = core.led_levels(now_ms);
        let step = (now_ms % 16) as u8 * 16;
        for (led, &level) in leds.iter_mut().zip(&levels) {
            let _ = if level > step {
                led.set_high()
            } else {
                led.set_low()
            };
        }
    }
}
