//! What a bridge tells its peers at connect (its `dp/<run>/@layout/<zid>` queryable): the
//! protocol version, every payload's type name, size, alignment and fields (the tables of
//! `dp_msgs::layout`, what `dp protocol --json` prints), the channel → type map and the
//! channels it carries. Each side compares the other's advert with its own and refuses a
//! mismatch: the same repr(C) bytes mean the same thing on both hosts only when all of it is
//! equal.

use anyhow::{Result, bail};
use dp_msgs::Channel;
use dp_msgs::layout;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldAdvert {
    pub name: String,
    pub offset: usize,
    pub size: usize,
    pub elem: String,
    pub shape: Vec<usize>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PayloadAdvert {
    pub type_name: String,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<FieldAdvert>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Advert {
    pub protocol_version: u32,
    /// The Zenoh id of the bridge.
    pub zid: String,
    /// A name for messages (the host name unless configured).
    pub label: String,
    /// The byte order of the host (`little` or `big`): payloads travel in it.
    pub byte_order: String,
    /// (service name, type name) of every channel.
    pub services: Vec<(String, String)>,
    pub payloads: Vec<PayloadAdvert>,
    /// Services this bridge publishes on Zenoh (iceoryx2 → Zenoh).
    pub to_zenoh: Vec<String>,
    /// Services this bridge writes into its iceoryx2 domain (Zenoh → iceoryx2).
    pub from_zenoh: Vec<String>,
}

impl Advert {
    /// This build's advert.
    pub fn local(zid: &str, label: &str, to_zenoh: &[Channel], from_zenoh: &[Channel]) -> Self {
        let names = |v: &[Channel]| v.iter().map(|c| c.name().to_string()).collect();
        Self {
            protocol_version: layout::PROTOCOL_VERSION,
            zid: zid.to_string(),
            label: label.to_string(),
            byte_order: if cfg!(target_endian = "little") {
                "little"
            } else {
                "big"
            }
            .into(),
            services: layout::services()
                .into_iter()
                .map(|s| (s.name.to_string(), s.type_name))
                .collect(),
            payloads: layout::payloads()
                .into_iter()
                .chain(layout::text_layouts())
                .map(|p| PayloadAdvert {
                    type_name: p.type_name,
                    size: p.size,
                    align: p.align,
                    fields: p
                        .fields
                        .into_iter()
                        .map(|f| FieldAdvert {
                            name: f.name.to_string(),
                            offset: f.offset,
                            size: f.size,
                            elem: f.elem,
                            shape: f.shape,
                        })
                        .collect(),
                })
                .collect(),
            to_zenoh: names(to_zenoh),
            from_zenoh: names(from_zenoh),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("an advert serialises")
    }

    pub fn from_json(s: &str) -> Result<Self> {
        serde_json::from_str(s).map_err(|e| anyhow::anyhow!("unreadable layout advert: {e}"))
    }

    /// Every difference between this (our) advert and a peer's, as sentences; empty when the
    /// two can exchange payloads.
    pub fn differences(&self, peer: &Advert) -> Vec<String> {
        let mut d = Vec::new();
        if self.protocol_version != peer.protocol_version {
            d.push(format!(
                "protocol version {} here, {} there",
                self.protocol_version, peer.protocol_version
            ));
        }
        if self.byte_order != peer.byte_order {
            d.push(format!(
                "{}-endian here, {}-endian there",
                self.byte_order, peer.byte_order
            ));
        }
        for (svc, ty) in &self.services {
            match peer.services.iter().find(|(s, _)| s == svc) {
                None => d.push(format!("service {svc} is unknown there")),
                Some((_, t)) if t != ty => d.push(format!("service {svc} carries {ty} here, {t} there")),
                _ => {}
            }
        }
        for p in &self.payloads {
            let Some(q) = peer.payloads.iter().find(|q| q.type_name == p.type_name) else {
                d.push(format!("type {} is unknown there", p.type_name));
                continue;
            };
            if p.size != q.size || p.align != q.align {
                d.push(format!(
                    "{} is {} bytes (align {}) here, {} bytes (align {}) there",
                    p.type_name, p.size, p.align, q.size, q.align
                ));
            }
            if p.fields != q.fields {
                let first = p
                    .fields
                    .iter()
                    .zip(q.fields.iter())
                    .find(|(a, b)| a != b)
                    .map(|(a, b)| {
                        format!(
                            "{} at {} ({} bytes, {}) here, {} at {} ({} bytes, {}) there",
                            a.name, a.offset, a.size, a.elem, b.name, b.offset, b.size, b.elem
                        )
                    })
                    .unwrap_or_else(|| format!("{} fields here, {} there", p.fields.len(), q.fields.len()));
                d.push(format!("{} fields differ: {first}", p.type_name));
            }
        }
        d
    }

    /// Refuses a peer whose advert differs (the error names the peer and each difference).
    pub fn check_peer(&self, peer: &Advert) -> Result<()> {
        let d = self.differences(peer);
        if !d.is_empty() {
            bail!(
                "refusing the peer bridge {} ({}): its wire layout does not match this one's \
                 (dp protocol v{}): {}",
                peer.label,
                peer.zid,
                self.protocol_version,
                d.join("; ")
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_builds_match_and_any_change_is_named() {
        let a = Advert::local("a1", "host-a", &[Channel::Truth], &[Channel::Ctl]);
        let b = Advert::from_json(&Advert::local("b2", "host-b", &[Channel::Ctl], &[]).to_json()).unwrap();
        assert!(a.differences(&b).is_empty());
        a.check_peer(&b).unwrap();

        let mut v3 = b.clone();
        v3.protocol_version = 3;
        let e = a.check_peer(&v3).unwrap_err().to_string();
        assert!(
            e.contains("protocol version 2 here, 3 there") && e.contains("host-b"),
            "{e}"
        );

        let mut big = b.clone();
        let t = big.payloads.iter_mut().find(|p| p.type_name == "dp.v2.Truth").unwrap();
        let (size, last) = (t.size, t.fields.last().unwrap().offset);
        t.size += 8;
        t.fields.last_mut().unwrap().offset += 8;
        let d = a.differences(&big);
        assert_eq!(d.len(), 2, "{d:?}");
        assert!(
            d[0].contains(&format!(
                "dp.v2.Truth is {size} bytes (align 8) here, {} bytes",
                size + 8
            )),
            "{d:?}"
        );
        assert!(d[1].contains(&format!("body.wind at {last}")), "{d:?}");

        let mut renamed = b;
        renamed.services[0].1 = "dp.v2.Truth2".into();
        assert!(a.differences(&renamed)[0].contains("dp/truth carries dp.v2.Truth here, dp.v2.Truth2 there"));
    }
}
