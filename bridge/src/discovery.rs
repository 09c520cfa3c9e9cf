//! The peer bridges: each one that appears is checked (its wire layout against this build's),
//! each checked one that disappears is a fault unless the bridge serves.

use crate::advert::Advert;
use crate::config::BridgeConfig;
use crate::forward::{Kept, POLL};
use crate::health::{FaultKind, Peer, Shared};
use crate::keys;
use anyhow::{Context, Result, anyhow, bail};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// Why an event of the liveliness subscriber came.
pub(crate) enum PeerEvent {
    Up(String),
    Down(String),
}

/// Checks each peer that appears and reports each checked peer that disappears.
pub(crate) fn peer_thread(
    session: zenoh::Session,
    run: String,
    mine: Advert,
    lease: Duration,
    serve: bool,
    shared: Arc<Shared>,
    events: Receiver<PeerEvent>,
) {
    while !shared.stop.load(Ordering::SeqCst) {
        let ev = match events.recv_timeout(POLL) {
            Ok(ev) => ev,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        match ev {
            PeerEvent::Up(zid) => match fetch_advert(&session, &run, &zid) {
                Ok(peer) => match mine.check_peer(&peer) {
                    Ok(()) => {
                        eprintln!(
                            "dp-bridge: run {run}: peer bridge {} ({zid}) checked: dp protocol v{}, same \
                             layouts; it carries {:?} to Zenoh and {:?} from it",
                            peer.label, peer.protocol_version, peer.to_zenoh, peer.from_zenoh
                        );
                        let mut s = shared.state.lock().expect("bridge state");
                        s.peers.retain(|p| p.zid != zid);
                        s.peers.push(Peer {
                            zid,
                            label: peer.label,
                            to_zenoh: peer.to_zenoh,
                            from_zenoh: peer.from_zenoh,
                        });
                        drop(s);
                        shared.changed.notify_all();
                    }
                    Err(e) => {
                        eprintln!("dp-bridge: {e}");
                        shared.fault(FaultKind::LayoutMismatch, e.to_string());
                    }
                },
                Err(e) => {
                    let msg = format!("refusing the peer bridge {zid} of run {run}: {e}");
                    eprintln!("dp-bridge: {msg}");
                    shared.fault(FaultKind::LayoutMismatch, msg);
                }
            },
            PeerEvent::Down(zid) => {
                let mut s = shared.state.lock().expect("bridge state");
                let Some(p) = s.peers.iter().find(|p| p.zid == zid).cloned() else {
                    continue;
                };
                if serve {
                    // Serving: peers come and go.
                    s.peers.retain(|q| q.zid != zid);
                    drop(s);
                    shared.changed.notify_all();
                    eprintln!("dp-bridge: run {run}: peer bridge {} ({zid}) left", p.label);
                    continue;
                }
                drop(s);
                shared.fault(
                    FaultKind::PeerLost,
                    format!(
                        "the peer bridge {} ({}) of run {run} is gone: its liveliness token disappeared \
                         (its process ended or was killed, or the link was cut: nothing heard for the {} ms \
                         lease)",
                        p.label,
                        p.zid,
                        lease.as_millis()
                    ),
                );
            }
        }
    }
}

/// The advert of the bridge `zid` (a few tries: its queryable is declared before its token,
/// but the declaration may still be on its way through a router).
fn fetch_advert(session: &zenoh::Session, run: &str, zid: &str) -> Result<Advert> {
    let key = keys::layout_key(run, zid);
    let mut last = String::from("no reply");
    for _ in 0..5 {
        let replies = session
            .get(key.clone())
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(|e| anyhow!("querying {key}: {e}"))?;
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    let text = sample
                        .payload()
                        .try_to_string()
                        .map_err(|e| anyhow!("the reply on {key} is no text: {e}"))?;
                    return Advert::from_json(&text).with_context(|| format!("the reply on {key}"));
                }
                Err(e) => last = format!("error reply: {:?}", e.payload().try_to_string()),
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    bail!("it did not answer its layout query {key} ({last}): is it a dp-bridge of the same protocol?")
}

/// This bridge's presence on Zenoh: the layout queryable (`dp/<run>/@layout/<zid>`, its
/// [`Advert`]) and the liveliness token (`dp/<run>/@bridge/<zid>`).
pub(crate) fn declare_presence(config: &BridgeConfig, session: &zenoh::Session, zid: &str) -> Result<Kept> {
    let mut keep: Kept = Vec::new();
    let advert = Advert::local(zid, &config.label, &config.to_zenoh, &config.from_zenoh).to_json();
    let lkey = keys::layout_key(&config.run, zid);
    let q = session
        .declare_queryable(lkey.clone())
        .callback(move |query| {
            let _ = query.reply(query.key_expr().clone(), advert.clone()).wait();
        })
        .wait()
        .map_err(|e| anyhow!("declaring the layout queryable {lkey}: {e}"))?;
    keep.push(Box::new(q));
    let tkey = keys::token_key(&config.run, zid);
    let token = session
        .liveliness()
        .declare_token(tkey.clone())
        .wait()
        .map_err(|e| anyhow!("declaring the liveliness token {tkey}: {e}"))?;
    keep.push(Box::new(token));
    Ok(keep)
}

/// The other bridges' tokens of the run appearing and going, as events (this one's own left
/// out); the subscriber is kept alive by the caller.
pub(crate) fn watch_tokens(
    run: &str,
    session: &zenoh::Session,
    zid: &str,
) -> Result<(Box<dyn std::any::Any + Send>, Receiver<PeerEvent>)> {
    let (ev_tx, ev_rx) = sync_channel::<PeerEvent>(256);
    let own = zid.to_string();
    let watch = session
        .liveliness()
        .declare_subscriber(keys::all_tokens(run))
        .history(true)
        .callback(move |sample| {
            let Some(z) = keys::zid_of_token(sample.key_expr().as_str()) else {
                return;
            };
            if z == own {
                return;
            }
            let ev = match sample.kind() {
                SampleKind::Put => PeerEvent::Up(z.to_string()),
                SampleKind::Delete => PeerEvent::Down(z.to_string()),
            };
            let _ = ev_tx.send(ev);
        })
        .wait()
        .map_err(|e| anyhow!("declaring the liveliness subscriber: {e}"))?;
    Ok((Box::new(watch), ev_rx))
}

/// The thread that checks each peer that appears and reports each checked one that goes
/// ([`peer_thread`]).
pub(crate) fn spawn_peer_monitor(
    config: &BridgeConfig,
    session: &zenoh::Session,
    zid: &str,
    shared: &Arc<Shared>,
    events: Receiver<PeerEvent>,
) -> Result<JoinHandle<()>> {
    let (sess, run, sh) = (session.clone(), config.run.clone(), shared.clone());
    let mine = Advert::local(zid, &config.label, &config.to_zenoh, &config.from_zenoh);
    let lease = config.lease;
    let serve = config.peers == 0;
    Ok(std::thread::Builder::new()
        .name("dp-bridge-peers".into())
        .spawn(move || peer_thread(sess, run, mine, lease, serve, sh, events))?)
}
