//! `dp protocol`: the wire protocol of a run for processes written in other languages — every
//! service, its payload type and QoS, and the byte layout of every payload (docs/protocol.md).

use anyhow::Result;
use dp_msgs::layout::{self, PayloadLayout};
use serde_json::{Value, json};

#[derive(clap::Args)]
pub struct Args {
    /// Print JSON (names, sizes, alignments, field offsets, type names, enum values, services)
    /// instead of tables.
    #[arg(long)]
    json: bool,
}

fn payload_json(p: &PayloadLayout) -> Value {
    json!({
        "type_name": p.type_name,
        "rust_name": p.rust_name,
        "size": p.size,
        "align": p.align,
        "fields": p.fields.iter().map(|f| json!({
            "name": f.name,
            "offset": f.offset,
            "size": f.size,
            "elem": f.elem,
            "shape": f.shape,
        })).collect::<Vec<_>>(),
    })
}

/// The whole protocol as one JSON document.
pub fn document() -> Value {
    json!({
        "protocol_version": layout::PROTOCOL_VERSION,
        "dp_version": env!("CARGO_PKG_VERSION"),
        "byte_order": "little-endian (the host's; iceoryx2 is shared memory on one host)",
        "payloads": layout::payloads().iter().map(payload_json).collect::<Vec<_>>(),
        "texts": layout::text_layouts().iter().map(payload_json).collect::<Vec<_>>(),
        "enums": layout::enums().iter().map(|e| json!({
            "name": e.name,
            "size": e.size,
            "values": e.values.iter().map(|(n, v)| json!({"name": n, "value": v})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "services": layout::services().iter().map(|s| json!({
            "name": s.name,
            "type_name": s.type_name,
            "kind": if s.lossless { "lossless" } else { "monitoring" },
            "buffer": s.buffer,
            "max_buffer": s.max_buffer,
            "user_header": {"type_name": "()", "size": 0, "align": 1},
        })).collect::<Vec<_>>(),
        "max_ports_per_service": dp_msgs::services::MAX_PORTS,
    })
}

pub fn run(a: Args) -> Result<()> {
    if a.json {
        println!("{}", serde_json::to_string_pretty(&document())?);
        return Ok(());
    }
    println!("dp wire protocol v{} (docs/protocol.md)\n", layout::PROTOCOL_VERSION);
    println!("{:<18} {:<22} {:<10} buffer", "service", "type", "kind");
    for s in layout::services() {
        let kind = if s.lossless { "lossless" } else { "monitoring" };
        println!("{:<18} {:<22} {:<10} {}", s.name, s.type_name, kind, s.buffer);
    }
    for p in layout::payloads() {
        println!("\n{} ({} bytes, align {})", p.type_name, p.size, p.align);
        for f in &p.fields {
            let shape = if f.shape.is_empty() {
                String::new()
            } else {
                format!("{:?}", f.shape)
            };
            println!("  {:>6}  {:<32} {}{}", f.offset, f.name, f.elem, shape);
        }
    }
    Ok(())
}
