//! The exact bytes of a contract message, for transports other than iceoryx2
//! (the Zenoh bridge): [`PlantState::as_bytes`] and its checked inverse
//! [`PlantState::from_bytes`], and the same for [`JointCommand`] and
//! [`Telemetry`].
//!
//! The bytes are the `#[repr(C)]` layout of `docs/CONTRACT.md`'s tables in the
//! host's byte order (little-endian on x86_64 and aarch64): a peer in any
//! language decodes them from those tables alone. The types derive
//! `bytemuck::Pod`, which refuses to compile a type with implicit padding or
//! a field that is not a plain number: every byte is initialised and every bit
//! pattern is a valid value, so both directions are safe code. Decoding checks
//! the length only; it does not judge the values (a non-finite sample is
//! rejected by its consumer, as one arriving over iceoryx2 is).

use super::{JointCommand, PlantState, Telemetry};

/// Bytes that are not one message of the expected type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a {message} is {expected} bytes, got {got}")]
pub struct DecodeError {
    /// The message type (`PlantState`, `JointCommand`, `Telemetry`).
    pub message: &'static str,
    /// Its size (bytes).
    pub expected: usize,
    /// The length received.
    pub got: usize,
}

/// Implements `as_bytes` / `from_bytes` for a `Pod` message type.
macro_rules! exact_bytes {
    ($($ty:ident),*) => {$(
        impl $ty {
            /// Size of the message (bytes): the length of [`Self::as_bytes`].
            pub const SIZE: usize = std::mem::size_of::<$ty>();

            /// The message's bytes, exactly its `#[repr(C)]` layout (host byte order).
            pub fn as_bytes(&self) -> &[u8] {
                bytemuck::bytes_of(self)
            }

            /// The message whose bytes are `bytes` ([`Self::as_bytes`] of it);
            /// refused unless `bytes` is exactly [`Self::SIZE`] long. Any
            /// alignment. The values are not judged (NaN passes).
            pub fn from_bytes(bytes: &[u8]) -> Result<Self, DecodeError> {
                // A `Pod` read fails on the length alone.
                bytemuck::try_pod_read_unaligned(bytes).map_err(|_| DecodeError {
                    message: stringify!($ty),
                    expected: Self::SIZE,
                    got: bytes.len(),
                })
            }
        }
    )*};
}

exact_bytes!(PlantState, JointCommand, Telemetry);

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry() -> Telemetry {
        Telemetry {
            tick: 7,
            state_tick: 6,
            t: 0.007,
            x_ref: [0.1, -0.2],
            x_cmd: [0.3, f64::NAN],
            f_ref: 10.0,
            gains_position: [1.0, 2.0, 3.0],
            gains_force: [4.0, 5.0, 6.0],
            tau: [-1.5, 2.5],
            lateness_ns: -42,
            compute_ns: 1234,
            cycle_ns: 1_000_000,
            state_age_ns: 5678,
            misses: 1,
            stale: 2,
            rejected: 3,
            consecutive_misses: 4,
            flags: 0x80,
            delay_measured: 3,
            delay_used: 2,
        }
    }

    #[test]
    fn every_message_round_trips_bit_for_bit_at_any_alignment() {
        let t = telemetry();
        let b = t.as_bytes();
        assert_eq!(b.len(), 200);
        // Documented offsets: tick at 0, flags at 188, delay_measured at 192,
        // delay_used at 196 (little-endian host).
        assert_eq!(&b[0..8], &7u64.to_ne_bytes());
        assert_eq!(&b[188..192], &0x80u32.to_ne_bytes());
        assert_eq!(&b[192..196], &3u32.to_ne_bytes());
        assert_eq!(&b[196..200], &2u32.to_ne_bytes());
        // Unaligned copy: one byte in.
        let mut shifted = vec![0u8; b.len() + 1];
        shifted[1..].copy_from_slice(b);
        let back = Telemetry::from_bytes(&shifted[1..]).expect("decode");
        assert_eq!(back.as_bytes(), b, "NaN compares by bits");
        assert!(back.x_cmd[1].is_nan(), "decoding does not judge values");

        let s = PlantState {
            tick: 3,
            stamp_ns: 99,
            q: [0.5, -0.5],
            f_n: 9.5,
            flags: 2 | crate::msg::state_flags::APPLIED_REPORTED,
            applied_age: 1,
            ..PlantState::default()
        };
        assert_eq!(s.as_bytes().len(), 128);
        assert_eq!(&s.as_bytes()[124..128], &1u32.to_ne_bytes());
        assert_eq!(PlantState::from_bytes(s.as_bytes()), Ok(s));
        let c = JointCommand {
            tick: 3,
            stamp_ns: 100,
            tau: [1.0, 2.0],
            state_stamp_ns: 99,
            flags: 8,
            reserved: 0,
        };
        assert_eq!(c.as_bytes().len(), 48);
        assert_eq!(JointCommand::from_bytes(c.as_bytes()), Ok(c));
    }

    #[test]
    fn a_wrong_length_is_refused_naming_both_lengths() {
        let t = telemetry();
        let e = Telemetry::from_bytes(&t.as_bytes()[..199]).expect_err("short");
        assert_eq!(
            e,
            DecodeError {
                message: "Telemetry",
                expected: 200,
                got: 199
            }
        );
        assert_eq!(e.to_string(), "a Telemetry is 200 bytes, got 199");
        // A contract-v1 telemetry (192 bytes) is not a message of this one.
        assert!(Telemetry::from_bytes(&t.as_bytes()[..192]).is_err());
        let long = [0u8; 49];
        let e = JointCommand::from_bytes(&long).expect_err("long");
        assert!(
            e.to_string().contains("48") && e.to_string().contains("49"),
            "{e}"
        );
        assert!(PlantState::from_bytes(&[]).is_err());
        // A state's bytes are not a command.
        assert!(JointCommand::from_bytes(PlantState::default().as_bytes()).is_err());
    }
}
