//! The byte layout of every payload, for processes written in other languages
//! (`dp protocol --json`, docs/protocol.md, the Python client's layout test).
//!
//! Each entry is derived from the Rust types themselves (`size_of`, `align_of`, `offset_of!`),
//! so it cannot drift from them; a test checks that the listed fields tile each struct (every
//! byte is a field or padding, no field overlaps another, none is missing).

use crate::payload::*;
use crate::services::{Channel, ChannelKind};
use crate::text::FixedText;
use dp_config::gains::{K5Form, Scaling, Switch, SwitchValue, TipCorrection};
use iceoryx2::prelude::ZeroCopySend;
use std::mem::{align_of, offset_of, size_of};

/// Version of the wire protocol: the `v2` of every type name. 2 since the tick payloads carry
/// the model's own types (`Tick<T>`) and a gain update the one gains type: the same names with
/// v1's bytes would be misread, so the names changed with the layouts.
pub const PROTOCOL_VERSION: u32 = 2;

/// One field of a payload: a number or an array of numbers (a nested struct is listed field
/// by field, its path joined with dots: `body.loads.wind`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    pub name: String,
    /// Byte offset from the start of the payload.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// Element type: `u8`, `u32`, `u64`, `f64`, `enum u32 <Name>` (a C enum, 4 bytes),
    /// `switch u32 <Name>` (a gain switch's code) or `text256`/`text512` (a [`FixedText`]).
    pub elem: String,
    /// Array shape (empty for a scalar), e.g. `[7, 6]` for `[[f64; 6]; 7]`.
    pub shape: Vec<usize>,
}

/// One payload type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PayloadLayout {
    /// The iceoryx2 type name (`dp.v2.Truth`); services refuse a mismatching name.
    pub type_name: String,
    /// The Rust type (`dp_msgs::Truth`).
    pub rust_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<FieldLayout>,
}

/// A C enum used in payloads: its values.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnumLayout {
    pub name: &'static str,
    pub size: usize,
    pub values: Vec<(&'static str, u32)>,
}

/// One service of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceLayout {
    pub name: &'static str,
    pub type_name: String,
    pub lossless: bool,
    /// Receive buffer of a subscriber that is not the recorder (samples).
    pub buffer: usize,
    /// The buffer the service is created with (the recorder's): the largest a subscriber may ask.
    pub max_buffer: usize,
}

fn type_name<T: ZeroCopySend>() -> String {
    // SAFETY: `type_name` only returns the name given by the derive's #[type_name] attribute.
    unsafe { <T as ZeroCopySend>::type_name() }.to_string()
}

/// `field!(Struct, path.to.field, elem, [shape...])`: a field's layout from the type itself.
macro_rules! field {
    ($t:ty, $($f:ident).+, $elem:expr) => {
        field!($t, $($f).+, $elem, [])
    };
    ($t:ty, $($f:ident).+, $elem:expr, [$($n:expr),*]) => {{
        let shape: Vec<usize> = vec![$($n),*];
        let elem: String = $elem.to_string();
        let count: usize = shape.iter().product();
        FieldLayout {
            name: [$(stringify!($f)),+].join("."),
            offset: offset_of!($t, $($f).+),
            size: elem_size(&elem) * count,
            elem,
            shape,
        }
    }};
}

fn elem_size(elem: &str) -> usize {
    match elem {
        "u8" => 1,
        "u32" => 4,
        "u64" | "f64" => 8,
        "text256" => size_of::<FixedText<256>>(),
        "text512" => size_of::<FixedText<512>>(),
        e if e.starts_with("enum u32") || e.starts_with("switch u32") => 4,
        e => panic!("unknown element type {e}"),
    }
}

fn payload<T: ZeroCopySend>(rust_name: &'static str, fields: Vec<FieldLayout>) -> PayloadLayout {
    PayloadLayout {
        type_name: type_name::<T>(),
        rust_name,
        size: size_of::<T>(),
        align: align_of::<T>(),
        fields,
    }
}

/// The fields of [`ObserverGains`] under `gains` of a payload `$t` (a gain update, or the
/// update inside an acknowledgement).
macro_rules! gains {
    ($t:ty, $($p:ident).+) => {
        vec![
            field!($t, $($p).+.omega_o, "f64", [3]),
            field!($t, $($p).+.lambda, "f64", [3]),
            field!($t, $($p).+.k1, "f64", [6, 3]),
            field!($t, $($p).+.k2, "f64", [3, 3]),
            field!($t, $($p).+.t_b, "f64", [3]),
            field!($t, $($p).+.k3, "f64", [3, 3]),
            field!($t, $($p).+.k4, "f64", [3, 3]),
            field!($t, $($p).+.scaling, "switch u32 Scaling"),
            field!($t, $($p).+.k5, "f64", [3, 3]),
            field!($t, $($p).+.k5_form, "switch u32 K5Form"),
            field!($t, $($p).+.q, "f64", [3, 3]),
            field!($t, $($p).+.tip_correction, "switch u32 TipCorrection"),
            field!($t, $($p).+.attitude_lowpass_s, "f64"),
        ]
    };
}

/// The envelope of a [`Tick`] payload.
macro_rules! envelope {
    ($t:ty) => {
        vec![
            field!($t, tick, "u64"),
            field!($t, stamp_ns, "u64"),
            field!($t, step_ns, "u64"),
        ]
    };
}

/// Every payload that travels on a run's services, in the order of [`Channel::ALL`].
pub fn payloads() -> Vec<PayloadLayout> {
    use dp_model::plant::MAX_UNITS as U;
    let gain_update = [vec![field!(GainUpdate, version, "u64")], gains!(GainUpdate, gains)].concat();
    let gain_ack = [
        vec![
            field!(GainAck, version, "u64"),
            field!(GainAck, tick, "u64"),
            field!(GainAck, accepted, "u32"),
            field!(GainAck, message, "text256"),
            field!(GainAck, gains.version, "u64"),
        ],
        gains!(GainAck, gains.gains),
    ]
    .concat();
    vec![
        payload::<Truth>(
            "Tick<PlantOutput>",
            [
                envelope!(Truth),
                vec![
                    field!(Truth, body.t, "f64"),
                    field!(Truth, body.eta, "f64", [6]),
                    field!(Truth, body.nu, "f64", [6]),
                    field!(Truth, body.loads.wind, "f64", [6]),
                    field!(Truth, body.loads.wave1, "f64", [6]),
                    field!(Truth, body.loads.wave2, "f64", [6]),
                    field!(Truth, body.loads.current, "f64", [6]),
                    field!(Truth, body.loads.crane, "f64", [6]),
                    field!(Truth, body.loads.thrust, "f64", [6]),
                    field!(Truth, body.loads.external, "f64", [6]),
                    field!(Truth, body.loads.ballast, "f64", [6]),
                    field!(Truth, body.loads.crane_horizontal, "f64", [3]),
                    field!(Truth, body.tension, "f64"),
                    field!(Truth, body.wire_length, "f64"),
                    field!(Truth, body.wire_unstretched, "f64"),
                    field!(Truth, body.tension_demand, "f64"),
                    field!(Truth, body.unit_demand, "f64", [U]),
                    // Per unit: speed (rev/s), thrust (N), engine torque (N m), fuel index.
                    field!(Truth, body.units, "f64", [U, 4]),
                    field!(Truth, body.n_units, "u64"),
                    field!(Truth, body.ballast.trim_t, "f64"),
                    field!(Truth, body.ballast.heel_t, "f64"),
                    field!(Truth, body.ballast.trim_rate_t_per_h, "f64"),
                    field!(Truth, body.ballast.heel_rate_t_per_h, "f64"),
                    field!(Truth, body.ballast.trim_target_t, "f64"),
                    field!(Truth, body.ballast.heel_target_t, "f64"),
                    field!(Truth, body.wind, "f64", [2]),
                ],
            ]
            .concat(),
        ),
        payload::<Meas>(
            "Tick<Measurement>",
            [
                envelope!(Meas),
                vec![
                    field!(Meas, body.north, "f64"),
                    field!(Meas, body.east, "f64"),
                    field!(Meas, body.heading, "f64"),
                    field!(Meas, body.roll, "f64"),
                    field!(Meas, body.pitch, "f64"),
                    field!(Meas, body.tension, "f64"),
                    field!(Meas, body.wind_speed, "f64"),
                    field!(Meas, body.wind_from, "f64"),
                ],
            ]
            .concat(),
        ),
        payload::<Est>(
            "Tick<Estimated>",
            [
                envelope!(Est),
                vec![
                    field!(Est, body.status, "enum u32 EstStatus"),
                    field!(Est, body.gains_version, "u64"),
                    field!(Est, body.estimate.eta, "f64", [3]),
                    field!(Est, body.estimate.nu, "f64", [3]),
                    field!(Est, body.estimate.bias, "f64", [3]),
                    field!(Est, body.estimate.crane, "f64", [3]),
                    field!(Est, body.estimate.crane_at_setpoint, "f64", [3]),
                    field!(Est, body.estimate.k0, "f64"),
                    field!(Est, body.estimate.innovation, "f64", [3]),
                    field!(Est, body.estimate.xi, "f64", [6]),
                    field!(Est, body.estimate.attitude, "f64", [2]),
                    field!(Est, body.fault, "text512"),
                ],
            ]
            .concat(),
        ),
        payload::<Ctl>(
            "Tick<Actuation>",
            [
                envelope!(Ctl),
                vec![
                    field!(Ctl, body.command.tau, "f64", [3]),
                    field!(Ctl, body.command.feedforward, "f64", [3]),
                    field!(Ctl, body.command.integral, "f64", [3]),
                    field!(Ctl, body.demands, "f64", [U]),
                ],
            ]
            .concat(),
        ),
        payload::<GainUpdate>("GainUpdate", gain_update),
        payload::<GainAck>("GainAck", gain_ack),
        payload::<Latency>(
            "Latency",
            vec![
                field!(Latency, source, "enum u32 LatencySource"),
                field!(Latency, tick, "u64"),
                field!(Latency, len, "u32"),
                field!(Latency, bytes, "u8", [HISTOGRAM_BYTES]),
            ],
        ),
        payload::<Status>(
            "Status",
            vec![
                field!(Status, role, "enum u32 Role"),
                field!(Status, pid, "u32"),
                field!(Status, state, "enum u32 ProcessState"),
                field!(Status, tick, "u64"),
                field!(Status, overruns, "u64"),
                field!(Status, message, "text256"),
            ],
        ),
        payload::<RunControl>(
            "RunControl",
            vec![
                field!(RunControl, seq, "u64"),
                field!(RunControl, command, "enum u32 RunCommand"),
                field!(RunControl, value, "f64"),
            ],
        ),
        payload::<Telemetry>(
            "Telemetry",
            vec![
                field!(Telemetry, tick, "u64"),
                field!(Telemetry, t, "f64"),
                field!(Telemetry, truth, "f64", [3]),
                field!(Telemetry, meas, "f64", [3]),
                field!(Telemetry, est, "f64", [3]),
                field!(Telemetry, crane, "f64", [3]),
                field!(Telemetry, est_crane, "f64", [3]),
                field!(Telemetry, tension, "f64"),
                field!(Telemetry, wire_length, "f64"),
                field!(Telemetry, speed, "f64"),
                field!(Telemetry, overruns, "u64"),
                field!(Telemetry, gains_version, "u64"),
                field!(Telemetry, has_estimate, "u32"),
            ],
        ),
    ]
}

/// The text field (`FixedText<N>`): `len: u32` then `N` bytes of UTF-8.
pub fn text_layouts() -> Vec<PayloadLayout> {
    fn text<const N: usize>(name: &'static str) -> PayloadLayout {
        PayloadLayout {
            type_name: name.into(),
            rust_name: name,
            size: size_of::<FixedText<N>>(),
            align: align_of::<FixedText<N>>(),
            fields: vec![
                FieldLayout {
                    name: "len".into(),
                    offset: 0,
                    size: 4,
                    elem: "u32".into(),
                    shape: vec![],
                },
                FieldLayout {
                    name: "bytes".into(),
                    offset: 4,
                    size: N,
                    elem: "u8".into(),
                    shape: vec![N],
                },
            ],
        }
    }
    vec![text::<256>("text256"), text::<512>("text512")]
}

/// `enum_layout!(Type: Variant, …)`: an enum's name, size and values from the type itself.
macro_rules! enum_layout {
    ($t:ident: $($v:ident),* $(,)?) => {
        EnumLayout {
            name: stringify!($t),
            size: size_of::<$t>(),
            values: vec![$((stringify!($v), $t::$v as u32)),*],
        }
    };
}

/// The C enums of the payloads and their values.
pub fn enums() -> Vec<EnumLayout> {
    vec![
        enum_layout!(EstStatus: Valid, Absent, Diverged),
        enum_layout!(
            LatencySource: ObserverStep,
            PlantTick,
            TruthChannel,
            MeasChannel,
            EstChannel,
            CtlChannel,
            EndToEnd
        ),
        enum_layout!(Role: Plant, Sensors, Observer, Controller, Launcher, Tui),
        enum_layout!(ProcessState: Starting, Ready, Running, Finished, Failed, Degraded),
        enum_layout!(RunCommand: Start, Stop, SetSpeed, Pause, Resume),
        switch::<Scaling>("Scaling"),
        switch::<K5Form>("K5Form"),
        switch::<TipCorrection>("TipCorrection"),
    ]
}

/// A gain switch ([`Switch`]): its codes, by the value's gain-file spelling.
fn switch<E: SwitchValue>(name: &'static str) -> EnumLayout {
    EnumLayout {
        name,
        size: size_of::<Switch<E>>(),
        values: E::ALL.iter().map(|v| (v.name(), Switch::new(*v).code())).collect(),
    }
}

/// The payload type of each channel.
pub fn channel_type(c: Channel) -> String {
    match c {
        Channel::Truth | Channel::TapTruth => type_name::<Truth>(),
        Channel::Meas | Channel::TapMeas => type_name::<Meas>(),
        Channel::Est | Channel::TapEst => type_name::<Est>(),
        Channel::Ctl | Channel::TapCtl => type_name::<Ctl>(),
        Channel::Gains => type_name::<GainUpdate>(),
        Channel::GainAck => type_name::<GainAck>(),
        Channel::Latency => type_name::<Latency>(),
        Channel::Status => type_name::<Status>(),
        Channel::Control => type_name::<RunControl>(),
        Channel::Telemetry => type_name::<Telemetry>(),
    }
}

/// Every service of a run with its payload type and QoS.
pub fn services() -> Vec<ServiceLayout> {
    Channel::ALL
        .iter()
        .map(|&c| ServiceLayout {
            name: c.name(),
            type_name: channel_type(c),
            lossless: c.kind() == ChannelKind::Lossless,
            buffer: c.buffer(),
            max_buffer: c.recorder_buffer(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The listed fields tile each payload: in offset order, no overlap, every gap is padding
    /// smaller than the next field's alignment (at most 7 bytes), and the tail ends at the size.
    #[test]
    fn fields_tile_every_payload() {
        for p in payloads().iter().chain(text_layouts().iter()) {
            let mut end = 0;
            for f in &p.fields {
                assert!(
                    f.offset >= end,
                    "{}.{} overlaps the field before it",
                    p.type_name,
                    f.name
                );
                assert!(
                    f.offset - end < 8,
                    "{}: {} bytes unlisted before {}",
                    p.type_name,
                    f.offset - end,
                    f.name
                );
                end = f.offset + f.size;
            }
            assert!(
                end <= p.size && p.size - end < p.align,
                "{}: fields end at {end} of {}",
                p.type_name,
                p.size
            );
        }
    }

    #[test]
    fn every_service_has_a_versioned_type() {
        let s = services();
        assert_eq!(s.len(), Channel::ALL.len());
        for svc in &s {
            assert!(
                svc.type_name.starts_with(&format!("dp.v{PROTOCOL_VERSION}.")),
                "{svc:?}"
            );
            assert!(payloads().iter().any(|p| p.type_name == svc.type_name), "{svc:?}");
        }
        // The sizes documented in docs/architecture.md.
        let size = |n: &str| payloads().into_iter().find(|p| p.type_name == n).unwrap().size;
        assert_eq!(size("dp.v2.Truth"), 960);
        assert_eq!(size("dp.v2.Measurement"), 88);
        assert_eq!(size("dp.v2.Telemetry"), 184);
    }
}
