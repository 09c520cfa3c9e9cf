//! The payloads as bytes: what crosses Zenoh is exactly the `size_of::<T>()` bytes of the
//! repr(C) payload in iceoryx2's shared memory (padding included), in the host's byte order.
//!
//! Every dp_msgs payload is handled by one generic code path; [`with_payload!`] picks the Rust
//! type of a [`Channel`]. Bytes from the network become a payload only after [`WireCheck`]
//! has checked their length and every C enum field against the values of `dp_msgs::layout`
//! (any bit pattern is a valid `u8`/`u32`/`u64`/`f64`, an out-of-range enum is not).

use dp_msgs::Channel;
use dp_msgs::layout;
use iceoryx2::prelude::ZeroCopySend;
use std::fmt::Debug;

/// A payload the bridge can carry: plain data, `#[repr(C)]`, fixed size.
pub trait Payload: Copy + Debug + ZeroCopySend + 'static {}
impl<T: Copy + Debug + ZeroCopySend + 'static> Payload for T {}

/// `with_payload!(channel, T => expr)`: evaluates `expr` with `T` the payload type of `channel`.
#[macro_export]
macro_rules! with_payload {
    ($ch:expr, $t:ident => $body:expr) => {
        match $ch {
            dp_msgs::Channel::Truth | dp_msgs::Channel::TapTruth => {
                type $t = dp_msgs::Truth;
                $body
            }
            dp_msgs::Channel::Meas | dp_msgs::Channel::TapMeas => {
                type $t = dp_msgs::Meas;
                $body
            }
            dp_msgs::Channel::Est | dp_msgs::Channel::TapEst => {
                type $t = dp_msgs::Est;
                $body
            }
            dp_msgs::Channel::Ctl | dp_msgs::Channel::TapCtl => {
                type $t = dp_msgs::Ctl;
                $body
            }
            dp_msgs::Channel::Gains => {
                type $t = dp_msgs::GainUpdate;
                $body
            }
            dp_msgs::Channel::GainAck => {
                type $t = dp_msgs::GainAck;
                $body
            }
            dp_msgs::Channel::Latency => {
                type $t = dp_msgs::Latency;
                $body
            }
            dp_msgs::Channel::Status => {
                type $t = dp_msgs::Status;
                $body
            }
            dp_msgs::Channel::Control => {
                type $t = dp_msgs::RunControl;
                $body
            }
            dp_msgs::Channel::Telemetry => {
                type $t = dp_msgs::Telemetry;
                $body
            }
        }
    };
}

/// The bytes of a payload as it lies in memory (for a sample: in iceoryx2's shared memory).
pub fn bytes_of<T: Payload>(value: &T) -> &[u8] {
    // SAFETY: `T` is a repr(C) plain-data payload; the slice covers exactly its bytes and lives
    // as long as the borrow. The samples the bridge reads lie in shared memory that the
    // publishing process wrote whole (send_copy or loan + write), padding included.
    unsafe { std::slice::from_raw_parts(value as *const T as *const u8, std::mem::size_of::<T>()) }
}

/// The checks bytes from the network pass before they are written as a payload of a channel.
#[derive(Debug, Clone)]
pub struct WireCheck {
    pub channel: Channel,
    pub type_name: String,
    pub size: usize,
    /// (offset, enum name, allowed values) of every C enum field.
    enums: Vec<(usize, String, Vec<u32>)>,
}

impl WireCheck {
    /// From the layout tables of dp_msgs (derived from the Rust types themselves).
    pub fn of(ch: Channel) -> Self {
        let type_name = layout::channel_type(ch);
        let p = layout::payloads()
            .into_iter()
            .find(|p| p.type_name == type_name)
            .expect("every channel's type is in the layout table");
        let enums = layout::enums();
        let mut fields = Vec::new();
        for f in &p.fields {
            if let Some(name) = f.elem.strip_prefix("enum u32 ") {
                let e = enums
                    .iter()
                    .find(|e| e.name == name)
                    .expect("every enum field's type is in the enum table");
                fields.push((f.offset, name.to_string(), e.values.iter().map(|v| v.1).collect()));
            }
        }
        Self {
            channel: ch,
            type_name,
            size: p.size,
            enums: fields,
        }
    }

    /// Whether `bytes` is a valid payload of the channel; the reason when not.
    pub fn check(&self, bytes: &[u8]) -> Result<(), WireError> {
        if bytes.len() != self.size {
            return Err(WireError(format!(
                "{} sample of {} bytes on {}, expected {}",
                self.type_name,
                bytes.len(),
                self.channel.name(),
                self.size
            )));
        }
        for (offset, name, values) in &self.enums {
            let v = u32::from_ne_bytes(bytes[*offset..*offset + 4].try_into().expect("4 bytes"));
            if !values.contains(&v) {
                return Err(WireError(format!(
                    "{} sample on {}: {v} at byte {offset} is no {name} value ({values:?})",
                    self.type_name,
                    self.channel.name()
                )));
            }
        }
        Ok(())
    }
}

/// Bytes that are no valid payload of their channel: the type, the channel and what is wrong
/// (the length, an enum field's value at its byte offset).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct WireError(pub String);

/// Writes checked `bytes` into the uninitialised payload `dst` (an iceoryx2 loan), byte for
/// byte, padding included.
///
/// # Panics
/// When `bytes` is not `size_of::<T>()` long (call [`WireCheck::check`] first).
pub fn write_into<T: Payload>(dst: &mut std::mem::MaybeUninit<T>, bytes: &[u8]) {
    assert_eq!(bytes.len(), std::mem::size_of::<T>(), "checked length");
    // SAFETY: the destination has room for size_of::<T>() bytes and does not overlap `bytes`.
    unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst.as_mut_ptr() as *mut u8, bytes.len()) }
}

/// A payload of channel `ch` from checked bytes (the length and every enum field).
pub fn from_bytes<T: Payload>(ch: Channel, bytes: &[u8]) -> Result<T, WireError> {
    let check = WireCheck::of(ch);
    // SAFETY: `type_name` only returns the name given by the derive's #[type_name] attribute.
    let name = unsafe { <T as ZeroCopySend>::type_name() };
    if name != check.type_name || check.size != std::mem::size_of::<T>() {
        return Err(WireError(format!(
            "{name} is not the payload type of {} ({})",
            ch.name(),
            check.type_name
        )));
    }
    check.check(bytes)?;
    let mut v = std::mem::MaybeUninit::<T>::uninit();
    write_into(&mut v, bytes);
    // SAFETY: every byte written; the enum fields hold valid values (checked), every other field
    // is u8/u32/u64/f64 data, valid for any bit pattern.
    Ok(unsafe { v.assume_init() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use dp_msgs::{EstStatus, Status};

    #[test]
    fn every_channel_maps_to_a_type_of_its_layout_size() {
        for ch in Channel::ALL {
            let size = with_payload!(ch, T => std::mem::size_of::<T>());
            assert_eq!(size, WireCheck::of(ch).size, "{}", ch.name());
        }
    }

    #[test]
    fn bad_lengths_and_enum_values_are_refused() {
        let c = WireCheck::of(Channel::Est);
        assert!(c.check(&vec![0u8; c.size]).is_ok(), "all zero is a Valid estimate");
        assert!(
            c.check(&vec![0u8; c.size - 8])
                .unwrap_err()
                .to_string()
                .contains("expected")
        );
        let mut b = vec![0u8; c.size];
        let off = std::mem::offset_of!(dp_msgs::Est, body.status);
        b[off..off + 4].copy_from_slice(&7u32.to_ne_bytes());
        let e = c.check(&b).unwrap_err().to_string();
        assert!(e.contains("EstStatus") && e.contains('7'), "{e}");
        b[off..off + 4].copy_from_slice(&(EstStatus::Diverged as u32).to_ne_bytes());
        assert!(c.check(&b).is_ok());
        // Status has two enums (role, state): both are checked.
        let s = WireCheck::of(Channel::Status);
        let mut b = vec![0u8; s.size];
        let off = std::mem::offset_of!(Status, state);
        b[off..off + 4].copy_from_slice(&99u32.to_ne_bytes());
        assert!(s.check(&b).unwrap_err().to_string().contains("ProcessState"));
    }

    #[test]
    fn bytes_round_trip_through_a_payload() {
        let c = WireCheck::of(Channel::Meas);
        let src: Vec<u8> = (0..c.size as u8).collect();
        let mut m = std::mem::MaybeUninit::<dp_msgs::Meas>::uninit();
        write_into(&mut m, &src);
        // SAFETY: every byte written; Meas is u64/f64 only.
        let m = unsafe { m.assume_init() };
        assert_eq!(bytes_of(&m), &src[..]);
    }
}
