//! # io: the I/O interface (ur_rtde's `RTDEIOInterface`)
//!
//! Owns [`RtdeIo`]: standard and tool digital outputs and the speed slider, each set through
//! an input recipe and confirmed from the output stream.
//!
//! May depend on: the native [`link`](super::link), the drivers' RTDE values and errors.

use super::link::{Link, LinkHandle};
use super::RtdeConfig;
use crate::drivers::rtde::value::Value;
use crate::drivers::Error;

/// The I/O interface: standard and tool digital outputs, the speed slider.
#[derive(Debug)]
pub struct RtdeIo {
    link: LinkHandle,
}

impl RtdeIo {
    /// Connects (input recipes: standard digital out, tool digital out, speed slider).
    pub async fn connect(cfg: &RtdeConfig) -> Result<Self, Error> {
        let link = Link::start(
            cfg,
            &[
                "timestamp",
                "actual_digital_output_bits",
                "target_speed_fraction",
            ],
            &[
                &["standard_digital_output_mask", "standard_digital_output"],
                &["tool_digital_output_mask", "tool_digital_output"],
                &["speed_slider_mask", "speed_slider_fraction"],
            ],
        )
        .await?;
        Ok(Self {
            link: LinkHandle(link),
        })
    }

    async fn set_bit(&self, recipe: usize, bit: &str, pin: u8, high: bool) -> Result<(), Error> {
        if pin > 7 {
            return Err(Error::InvalidArgument {
                name: "pin",
                value: f64::from(pin),
            });
        }
        let mask = 1u8 << pin;
        self.link
            .0
            .send(
                recipe,
                &[Value::U8(mask), Value::U8(if high { mask } else { 0 })],
            )
            .await?;
        let shift = if bit == "tool" {
            16 + u32::from(pin)
        } else {
            u32::from(pin)
        };
        let t = self.link.0.cfg.timeout;
        self.link
            .0
            .wait_for("digital output", t, |r| {
                r.int("actual_digital_output_bits")
                    .is_some_and(|b| (b >> shift) & 1 == i64::from(high))
            })
            .await
            .map(drop)
    }

    /// Sets standard digital output `pin` (0-7) and waits until the controller reports it.
    pub async fn set_standard_digital_out(&self, pin: u8, high: bool) -> Result<(), Error> {
        self.set_bit(0, "std", pin, high).await
    }

    /// Sets tool digital output `pin` (0-1).
    pub async fn set_tool_digital_out(&self, pin: u8, high: bool) -> Result<(), Error> {
        if pin > 1 {
            return Err(Error::InvalidArgument {
                name: "pin",
                value: f64::from(pin),
            });
        }
        self.set_bit(1, "tool", pin, high).await
    }

    /// Sets the speed slider (0..1).
    pub async fn set_speed_slider(&self, fraction: f64) -> Result<(), Error> {
        if !(0.0..=1.0).contains(&fraction) {
            return Err(Error::InvalidArgument {
                name: "fraction",
                value: fraction,
            });
        }
        self.link
            .0
            .send(2, &[Value::U32(1), Value::Double(fraction)])
            .await?;
        let t = self.link.0.cfg.timeout;
        self.link
            .0
            .wait_for("speed slider", t, |r| {
                r.double("target_speed_fraction")
                    .is_some_and(|f| (f - fraction).abs() < 1e-9)
            })
            .await
            .map(drop)
    }
}
