//! The bridge refuses to run unauthenticated. A peer that can change the observer's gains of a
//! vessel on DP must prove who it is, so every endpoint must be covered by Zenoh's own
//! authentication, read from the Zenoh config file:
//!
//! | endpoint | accepted when the config has |
//! |---|---|
//! | listen `quic/…` | mutual TLS (`transport/link/tls/enable_mtls: true`, `root_ca_certificate`, `listen_certificate`, `listen_private_key`), or a user/password dictionary |
//! | listen `tcp/…` | a user/password dictionary (`transport/auth/usrpwd/dictionary_file`) |
//! | connect `quic/…` | `root_ca_certificate` (the listener is checked) and a client certificate (`connect_certificate`, `connect_private_key`) or `usrpwd/user` + `password` |
//! | connect `tcp/…` | `transport/auth/usrpwd/user` and `password` |
//!
//! Zenoh itself then refuses a peer that shows no or a wrong certificate or password; the
//! bridge logs each refusal ([`crate::log`]). User/password over `tcp/` authenticates (a
//! challenge on a nonce: the password never crosses the link) but does not encrypt.
//!
//! Zenoh's QUIC link is TLS 1.3 configured by the same `transport/link/tls` keys. Zenoh's
//! `tls/` (TLS over TCP) link is refused: in zenoh-link-tls 1.10 the link's read and write
//! tasks use one rustls connection at once without a lock (eclipse-zenoh/zenoh#2557, open); a
//! write that meets a read in progress fails (`handshake not complete`) and the link closes,
//! which in this project's loopback bench happened in 1 run of 30 within milliseconds of the
//! link opening, and would stop a split run on DP.

use anyhow::{Result, bail};
use serde_json::Value;

/// The endpoints of a `listen/endpoints` or `connect/endpoints` value: a list, or Zenoh's
/// per-mode object (`{ peer: [...], router: [...] }`, of which the peer entry counts).
pub fn endpoint_list(v: &Value) -> Vec<String> {
    let list = match v {
        Value::Object(m) => m.get("peer").cloned().unwrap_or(Value::Null),
        other => other.clone(),
    };
    match list {
        Value::Array(a) => a.iter().filter_map(|e| e.as_str().map(str::to_string)).collect(),
        _ => Vec::new(),
    }
}

fn get(z: &zenoh::Config, key: &str) -> Value {
    z.get_json(key)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(Value::Null)
}

fn set(z: &zenoh::Config, key: &str) -> bool {
    match get(z, key) {
        Value::Null => false,
        Value::String(s) => !s.is_empty(),
        Value::Bool(b) => b,
        _ => true,
    }
}

/// How the bridge's links are authenticated (for its start-up line), or the reason it refuses
/// the configuration; `source` names the config file in the message.
pub fn require(z: &zenoh::Config, source: &str, listen: &[String], connect: &[String]) -> Result<String> {
    if listen.is_empty() && connect.is_empty() {
        bail!("Zenoh config {source}: no endpoint to listen on or connect to (listen/endpoints, connect/endpoints)");
    }
    let tls = "transport/link/tls";
    let dictionary = set(z, "transport/auth/usrpwd/dictionary_file");
    let user = set(z, "transport/auth/usrpwd/user") && set(z, "transport/auth/usrpwd/password");
    let ca = set(z, &format!("{tls}/root_ca_certificate"));
    let mtls = set(z, &format!("{tls}/enable_mtls"));
    let server_cert = set(z, &format!("{tls}/listen_certificate")) && set(z, &format!("{tls}/listen_private_key"));
    let client_cert = set(z, &format!("{tls}/connect_certificate")) && set(z, &format!("{tls}/connect_private_key"));
    let mut how = Vec::new();
    for e in listen.iter().chain(connect) {
        let (proto, _) = e.split_once('/').unwrap_or((e.as_str(), ""));
        if proto == "tls" {
            bail!(
                "Zenoh config {source}: endpoint {e}: Zenoh's tls/ link is not used (zenoh-link-tls 1.10 shares one \
                 TLS stream between its read and write tasks without a lock, eclipse-zenoh/zenoh#2557, and drops \
                 the link at random); use quic/ (TLS 1.3 with the same transport/link/tls settings) or tcp/ with \
                 user/password"
            );
        }
        if proto != "tcp" && proto != "quic" {
            bail!("Zenoh config {source}: endpoint {e}: dp-bridge is built with tcp/ and quic/ only");
        }
    }
    for e in listen {
        if e.starts_with("quic/") {
            if !server_cert {
                bail!("Zenoh config {source}: listening on {e} needs {tls}/listen_certificate and listen_private_key");
            }
            if mtls && ca {
                how.push(format!("{e}: mutual TLS"));
            } else if dictionary {
                how.push(format!("{e}: TLS + user/password"));
            } else {
                bail!(
                    "Zenoh config {source}: listening on {e} without authenticating the peers: set {tls}/enable_mtls: \
                     true with root_ca_certificate (client certificates), or transport/auth/usrpwd/dictionary_file"
                );
            }
        } else if dictionary {
            how.push(format!("{e}: user/password (not encrypted)"));
        } else {
            bail!(
                "Zenoh config {source}: listening on {e} (plain TCP) without authenticating the peers: set \
                 transport/auth/usrpwd/dictionary_file, or listen on quic/ with {tls}/enable_mtls"
            );
        }
    }
    for e in connect {
        if e.starts_with("quic/") {
            if !ca {
                bail!("Zenoh config {source}: connecting to {e} needs {tls}/root_ca_certificate to check the listener");
            }
            if client_cert {
                how.push(format!("{e}: mutual TLS"));
            } else if user {
                how.push(format!("{e}: TLS + user/password"));
            } else {
                bail!(
                    "Zenoh config {source}: connecting to {e} without credentials: set {tls}/connect_certificate and \
                     connect_private_key, or transport/auth/usrpwd/user and password"
                );
            }
        } else if user {
            how.push(format!("{e}: user/password (not encrypted)"));
        } else {
            bail!(
                "Zenoh config {source}: connecting to {e} (plain TCP) without credentials: set \
                 transport/auth/usrpwd/user and password, or connect over quic/ with a client certificate"
            );
        }
    }
    Ok(how.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(json5: &str) -> zenoh::Config {
        zenoh::Config::from_json5(json5).unwrap()
    }

    #[test]
    fn unauthenticated_configs_are_refused_with_the_missing_key() {
        let none = cfg("{}");
        let e = require(&none, "x.json5", &["tcp/127.0.0.1:7447".into()], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.json5") && e.contains("dictionary_file"), "{e}");
        let e = require(&none, "x.json5", &[], &["tcp/127.0.0.1:7447".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("usrpwd/user"), "{e}");
        let e = require(&none, "x.json5", &[], &["quic/127.0.0.1:7447".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("root_ca_certificate"), "{e}");
        assert!(require(&none, "x", &[], &[]).is_err());
        assert!(
            require(&none, "x", &["udp/1.2.3.4:5".into()], &[])
                .unwrap_err()
                .to_string()
                .contains("tcp/ and quic/")
        );
    }

    #[test]
    fn password_or_client_certificates_are_accepted() {
        let pw = cfg(r#"{transport: {auth: {usrpwd: {user: "u", password: "p", dictionary_file: "/d"}}}}"#);
        let how = require(&pw, "x", &["tcp/127.0.0.1:1".into()], &["tcp/127.0.0.1:2".into()]).unwrap();
        assert!(how.contains("user/password"), "{how}");
        let tls = cfg(
            r#"{transport: {link: {tls: {root_ca_certificate: "/ca", listen_certificate: "/c",
               listen_private_key: "/k", connect_certificate: "/c", connect_private_key: "/k",
               enable_mtls: true}}}}"#,
        );
        let how = require(&tls, "x", &["quic/127.0.0.1:1".into()], &["quic/127.0.0.1:2".into()]).unwrap();
        assert_eq!(how.matches("mutual TLS").count(), 2, "{how}");
        // Even fully configured, Zenoh's tls/ link is refused, naming the reason and quic/.
        let e = require(&tls, "x.json5", &["tls/127.0.0.1:1".into()], &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.json5") && e.contains("#2557") && e.contains("quic/"),
            "{e}"
        );
        // TLS without client certificates and without a dictionary: refused.
        let one_way = cfg(
            r#"{transport: {link: {tls: {root_ca_certificate: "/ca", listen_certificate: "/c", listen_private_key: "/k"}}}}"#,
        );
        assert!(require(&one_way, "x", &["quic/127.0.0.1:1".into()], &[]).is_err());
    }
}
