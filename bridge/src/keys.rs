//! The Zenoh key expressions of a run `R` (docs/bridge.md, "Key expressions"):
//!
//! | key expression | what |
//! |---|---|
//! | `dp/R/<service>` | the samples of the iceoryx2 service `dp/<service>` (`dp/R/truth`, `dp/R/gain-ack`, …): the payload's repr(C) bytes, nothing else |
//! | `dp/R/@layout/<zid>` | queryable of the bridge with Zenoh id `zid`: its protocol version, payload layouts and channels (JSON) |
//! | `dp/R/@bridge/<zid>` | liveliness token of that bridge: its disappearance is the fault signal |
//!
//! `@layout` and `@bridge` are verbatim chunks: a wildcard such as `dp/R/*` never matches them,
//! so a subscriber to every service of a run never sees the bridges' own traffic.

use anyhow::{Result, bail};
use dp_msgs::Channel;

/// The part of a channel's iceoryx2 service name after `dp/` (`truth` for `dp/truth`).
pub fn service(ch: Channel) -> &'static str {
    ch.name().strip_prefix("dp/").unwrap_or(ch.name())
}

/// `dp/<run>/<service>`: where the samples of `ch` travel.
pub fn channel_key(run: &str, ch: Channel) -> String {
    format!("dp/{run}/{}", service(ch))
}

/// `dp/<run>/@layout/<zid>`: the layout queryable of one bridge.
pub fn layout_key(run: &str, zid: &str) -> String {
    format!("dp/{run}/@layout/{zid}")
}

/// `dp/<run>/@bridge/<zid>`: the liveliness token of one bridge.
pub fn token_key(run: &str, zid: &str) -> String {
    format!("dp/{run}/@bridge/{zid}")
}

/// The tokens of every bridge of a run.
pub fn all_tokens(run: &str) -> String {
    format!("dp/{run}/@bridge/*")
}

/// The bridge's Zenoh id from one of its token keys.
pub fn zid_of_token(key: &str) -> Option<&str> {
    key.rsplit_once("/@bridge/").map(|(_, z)| z)
}

/// A run name fit for a key chunk: the rules of a run's iceoryx2 name (letters, digits, `-`,
/// `_`; 1 to 40 characters), so neither `/`, `*`, `$`, `?`, `#` nor `@` can occur.
pub fn check_run_name(run: &str) -> Result<()> {
    if let Err(e) = dp_transport::RunIpc::for_run(run) {
        bail!("the run name for the Zenoh keys: {e}");
    }
    Ok(())
}

/// A channel by its service name (`dp/truth`), its short name (`truth`), or the short names
/// the docs use for the tick channels (`meas`, `est`, `ctl`).
pub fn parse_channel(s: &str) -> Result<Channel> {
    let short = s.trim().strip_prefix("dp/").unwrap_or(s.trim());
    let alias = match short {
        "meas" => Some(Channel::Meas),
        "est" => Some(Channel::Est),
        "ctl" => Some(Channel::Ctl),
        _ => None,
    };
    if let Some(c) = alias {
        return Ok(c);
    }
    match Channel::ALL.iter().find(|c| service(**c) == short) {
        Some(c) => Ok(*c),
        None => bail!(
            "unknown channel {s:?}: one of {}",
            Channel::ALL.iter().map(|c| service(*c)).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// A comma-separated channel list (`truth,measurement`); `all` is every channel; empty is none.
pub fn parse_channels(s: &str) -> Result<Vec<Channel>> {
    if s.trim() == "all" {
        return Ok(Channel::ALL.to_vec());
    }
    let mut v = Vec::new();
    for part in s.split(',').filter(|p| !p.trim().is_empty()) {
        let c = parse_channel(part)?;
        if v.contains(&c) {
            bail!("channel {} is listed twice in {s:?}", c.name());
        }
        v.push(c);
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_service_names() {
        assert_eq!(channel_key("r1", Channel::Truth), "dp/r1/truth");
        assert_eq!(channel_key("r1", Channel::GainAck), "dp/r1/gain-ack");
        assert_eq!(token_key("r1", "abc"), "dp/r1/@bridge/abc");
        assert_eq!(zid_of_token("dp/r1/@bridge/abc"), Some("abc"));
        // Every key is a valid Zenoh key expression.
        for c in Channel::ALL {
            zenoh::key_expr::KeyExpr::try_from(channel_key("run-1_x", c)).unwrap();
        }
        zenoh::key_expr::KeyExpr::try_from(layout_key("r", "1f")).unwrap();
        zenoh::key_expr::KeyExpr::try_from(all_tokens("r")).unwrap();
    }

    #[test]
    fn channel_lists_parse_and_reject_unknown_names() {
        assert_eq!(
            parse_channels("truth, dp/measurement,ctl").unwrap(),
            vec![Channel::Truth, Channel::Meas, Channel::Ctl]
        );
        assert_eq!(parse_channels("all").unwrap().len(), Channel::ALL.len());
        assert!(parse_channels("").unwrap().is_empty());
        let e = parse_channels("truth,velocity").unwrap_err().to_string();
        assert!(e.contains("velocity") && e.contains("gain-ack"), "{e}");
        assert!(parse_channels("truth,truth").is_err());
        assert!(check_run_name("a/b").is_err() && check_run_name("run-1").is_ok());
    }
}
