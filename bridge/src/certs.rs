//! `dp zenoh-certs DIR` and `dp-bridge certs DIR`: a test certificate set and ready Zenoh
//! config files, so neither the tests nor a first-time user need an openssl recipe.
//!
//! Written into DIR:
//! - `ca.pem`, `ca-key.pem`: a self-signed test CA;
//! - `server.pem`, `server-key.pem`: the listening host's certificate (server and client use),
//!   for the names given (default `localhost`, `127.0.0.1`, `::1`), signed by the CA;
//! - `client.pem`, `client-key.pem`: the connecting host's certificate (client use);
//! - `users.txt`: the user/password dictionary of the listener (`dp-bridge:<random>`);
//! - `listen.json5`: Zenoh config of the listening host: `quic/` with mutual TLS (client
//!   certificates required) and the user/password dictionary;
//! - `connect.json5`: Zenoh config of the connecting host: the CA, its client certificate and
//!   the user/password;
//! - `listen-tcp.json5`, `connect-tcp.json5`: the same user/password over plain `tcp/`
//!   (authenticated, not encrypted: for a trusted link or a loopback test).
//!
//! Every path in the config files is absolute. The private keys are written with mode 0600.

use anyhow::{Context, Result, anyhow};
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The user name in the generated user/password files.
pub const USER: &str = "dp-bridge";

/// What [`write`] produced.
#[derive(Debug, Clone)]
pub struct CertSet {
    pub dir: PathBuf,
    /// Zenoh config of the listening side (`quic/`, mutual TLS + user/password).
    pub listen: PathBuf,
    /// Zenoh config of the connecting side (`quic/`).
    pub connect: PathBuf,
    /// The same credentials over `tcp/` (user/password only).
    pub listen_tcp: PathBuf,
    pub connect_tcp: PathBuf,
    pub password: String,
    /// The names the server certificate is valid for (its subject alternative names).
    pub names: Vec<String>,
}

fn write_file(path: &Path, text: &str, private: bool) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    if private {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
            .with_context(|| format!("restricting {}", path.display()))?;
    }
    Ok(())
}

/// 16 random bytes from the kernel, as hex (the generated password).
fn random_hex() -> Result<String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .context("reading /dev/urandom for the password")?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

fn params(names: &[String], cn: &str) -> Result<CertificateParams> {
    // rcgen makes an IP subject alternative name of a name that parses as an IP address, a DNS
    // one of any other.
    let mut p = CertificateParams::new(names.to_vec()).map_err(|e| anyhow!("certificate names {names:?}: {e}"))?;
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, cn);
    dn.push(DnType::OrganizationName, "crane-dp test");
    p.distinguished_name = dn;
    Ok(p)
}

/// The host of an address or endpoint: `127.0.0.1` of `quic/127.0.0.1:7447`, `::1` of
/// `[::1]:7447`, `localhost` of `localhost:7447`.
pub fn endpoint_host(addr: &str) -> &str {
    let hp = addr.split_once('/').map_or(addr, |(_, rest)| rest);
    // Endpoint options (`#iface=…`, `?…`) and metadata do not belong to the address.
    let hp = hp.split(['#', '?']).next().unwrap_or(hp);
    if let Some(rest) = hp.strip_prefix('[') {
        return rest.split_once(']').map_or(rest, |(h, _)| h);
    }
    hp.rsplit_once(':').map_or(hp, |(h, _)| h)
}

/// The server certificate's names: `names` and the host of `listen_addr` (the name the
/// connecting host checks the certificate against, `verify_name_on_connect`), added when
/// `names` lacks it. An unspecified address (`0.0.0.0`, `::`) names no host to connect to and
/// is refused.
pub fn server_names(names: &[String], listen_addr: &str) -> Result<Vec<String>> {
    let host = endpoint_host(listen_addr);
    if host.is_empty() {
        anyhow::bail!("--address {listen_addr:?} has no host: give HOST:PORT (the listening host's name or address)");
    }
    if let Ok(ip) = host.parse::<std::net::IpAddr>()
        && ip.is_unspecified()
    {
        anyhow::bail!(
            "--address {listen_addr:?}: {host} is every interface, not an address the connecting host can reach \
             and check the certificate against; give the listening host's own address or name"
        );
    }
    let mut all = names.to_vec();
    let same = |n: &String| match (n.parse::<std::net::IpAddr>(), host.parse::<std::net::IpAddr>()) {
        (Ok(a), Ok(b)) => a == b,
        _ => n.eq_ignore_ascii_case(host),
    };
    if !all.iter().any(same) {
        all.push(host.to_string());
    }
    Ok(all)
}

/// Writes the set into `dir` (created if missing). `names` are the DNS names and IP addresses
/// the server certificate is valid for, to which the host of `listen_addr` is added
/// ([`server_names`]): the connecting host checks the certificate against the host it
/// connects to; `listen_addr` is the endpoint of the listening host (`quic/127.0.0.1:7447`),
/// whose address also goes into `connect.json5`.
pub fn write(dir: &Path, names: &[String], listen_addr: &str) -> Result<CertSet> {
    let names = &server_names(names, listen_addr)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let dir = dir
        .canonicalize()
        .with_context(|| format!("resolving {}", dir.display()))?;
    let p = |n: &str| dir.join(n);
    write_pems(&dir, names)?;
    let password = random_hex()?;
    write_file(&p("users.txt"), &format!("{USER}:{password}\n"), true)?;
    let (listen, connect, listen_tcp, connect_tcp) = zenoh_configs(&dir, listen_addr, &password);
    write_file(&p("listen.json5"), &listen, true)?;
    write_file(&p("connect.json5"), &connect, true)?;
    write_file(&p("listen-tcp.json5"), &listen_tcp, true)?;
    write_file(&p("connect-tcp.json5"), &connect_tcp, true)?;
    Ok(CertSet {
        listen: p("listen.json5"),
        connect: p("connect.json5"),
        listen_tcp: p("listen-tcp.json5"),
        connect_tcp: p("connect-tcp.json5"),
        dir,
        password,
        names: names.clone(),
    })
}

/// The CA, the server certificate for `names` and the client certificate, with their keys
/// (the keys readable by the owner only).
fn write_pems(dir: &Path, names: &[String]) -> Result<()> {
    let p = |n: &str| dir.join(n);
    let rc = |e: rcgen::Error| anyhow!("generating the test certificates: {e}");

    let ca_key = KeyPair::generate().map_err(rc)?;
    let mut ca = params(&[], "crane-dp test CA")?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let ca_cert = ca.self_signed(&ca_key).map_err(rc)?;
    let issuer = Issuer::new(ca, &ca_key);

    let server_key = KeyPair::generate().map_err(rc)?;
    let mut server = params(names, "dp-bridge server")?;
    server.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    server.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
    let server_cert = server.signed_by(&server_key, &issuer).map_err(rc)?;

    let client_key = KeyPair::generate().map_err(rc)?;
    let mut client = params(&["dp-bridge-client".to_string()], "dp-bridge client")?;
    client.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    client.extended_key_usages = vec![ExtendedKeyUsagePurpose::ClientAuth];
    let client_cert = client.signed_by(&client_key, &issuer).map_err(rc)?;

    write_file(&p("ca.pem"), &ca_cert.pem(), false)?;
    write_file(&p("ca-key.pem"), &ca_key.serialize_pem(), true)?;
    write_file(&p("server.pem"), &server_cert.pem(), false)?;
    write_file(&p("server-key.pem"), &server_key.serialize_pem(), true)?;
    write_file(&p("client.pem"), &client_cert.pem(), false)?;
    write_file(&p("client-key.pem"), &client_key.serialize_pem(), true)?;
    Ok(())
}

/// The four Zenoh configuration files' texts (listen, connect, listen-tcp, connect-tcp) for the
/// set in `dir`: QUIC with mutual TLS and user/password, and plain TCP with user/password.
fn zenoh_configs(dir: &Path, listen_addr: &str, password: &str) -> (String, String, String, String) {
    let addr = listen_addr.split_once('/').map_or(listen_addr, |(_, rest)| rest);
    let (listen, connect) = tls_configs(dir, addr, password);
    let (listen_tcp, connect_tcp) = tcp_configs(dir, addr, password);
    (listen, connect, listen_tcp, connect_tcp)
}

/// A path of the set as a JSON5 string.
fn json_path(dir: &Path, name: &str) -> String {
    serde_json::to_string(&dir.join(name).display().to_string()).expect("a string")
}

/// The listening and connecting QUIC configurations: mutual TLS and user/password.
fn tls_configs(dir: &Path, host_port: &str, password: &str) -> (String, String) {
    let s = |n: &str| json_path(dir, n);
    let listen = format!(
        r#"// dp-bridge, listening host: mutual TLS (a client certificate signed by ca.pem is required)
// and user/password (users.txt). Written by `dp-bridge certs`; Zenoh's own JSON5 format.
{{
  mode: "peer",
  listen: {{ endpoints: ["quic/{host_port}"] }},
  connect: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{
    link: {{
      tls: {{
        root_ca_certificate: {ca},
        listen_certificate: {cert},
        listen_private_key: {key},
        enable_mtls: true,
        close_link_on_expiration: true,
      }},
    }},
    auth: {{ usrpwd: {{ user: "{USER}", password: "{password}", dictionary_file: {users} }} }},
  }},
}}
"#,
        ca = s("ca.pem"),
        cert = s("server.pem"),
        key = s("server-key.pem"),
        users = s("users.txt"),
    );
    let connect = format!(
        r#"// dp-bridge, connecting host: checks the listener's certificate against ca.pem, shows its
// client certificate and the user/password. Written by `dp-bridge certs`; Zenoh's JSON5 format.
{{
  mode: "peer",
  connect: {{ endpoints: ["quic/{host_port}"] }},
  // No listening endpoint (Zenoh's default for a peer would be tcp/[::]:0 on every interface).
  listen: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{
    link: {{
      tls: {{
        root_ca_certificate: {ca},
        connect_certificate: {cert},
        connect_private_key: {key},
        enable_mtls: true,
        verify_name_on_connect: true,
      }},
    }},
    auth: {{ usrpwd: {{ user: "{USER}", password: "{password}" }} }},
  }},
}}
"#,
        ca = s("ca.pem"),
        cert = s("client.pem"),
        key = s("client-key.pem"),
    );
    (listen, connect)
}

/// The listening and connecting plain-TCP configurations: user/password only.
fn tcp_configs(dir: &Path, tcp_addr: &str, password: &str) -> (String, String) {
    let s = |n: &str| json_path(dir, n);
    let listen_tcp = format!(
        r#"// dp-bridge, listening host over plain TCP: user/password only (authenticated, NOT
// encrypted). Written by `dp-bridge certs`; Zenoh's JSON5 format.
{{
  mode: "peer",
  listen: {{ endpoints: ["tcp/{tcp_addr}"] }},
  connect: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{ auth: {{ usrpwd: {{ user: "{USER}", password: "{password}", dictionary_file: {users} }} }} }},
}}
"#,
        users = s("users.txt"),
    );
    let connect_tcp = format!(
        r#"// dp-bridge, connecting host over plain TCP: user/password only. Written by
// `dp-bridge certs`; Zenoh's JSON5 format.
{{
  mode: "peer",
  connect: {{ endpoints: ["tcp/{tcp_addr}"] }},
  listen: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{ auth: {{ usrpwd: {{ user: "{USER}", password: "{password}" }} }} }},
}}
"#
    );
    (listen_tcp, connect_tcp)
}

/// The default names of the server certificate.
pub fn default_names() -> Vec<String> {
    vec!["localhost".into(), "127.0.0.1".into(), "::1".into()]
}
