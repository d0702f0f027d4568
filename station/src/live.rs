//! One live viewer of `/api/live`: the catch-up, then every update, as
//! JSON text over a WebSocket, for as long as the viewer keeps up.
//!
//! A viewer only listens. Any data message from it closes the socket
//! (commands go by `POST /api/command`); so does a message or frame over
//! the station's limit (refused by the WebSocket layer before it is
//! buffered), a send that does not complete in time (a client that does
//! not read), and silence past the idle limit (no answer to pings). It
//! never reads what a viewer says beyond that, and never blocks the hub.

use crate::hub::Hub;
use crate::limits::ViewerSlot;
use axum::extract::ws::{CloseFrame, Message, WebSocket, close_code};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;
use tokio::time::{Instant, timeout};

/// A viewer's time limits.
#[derive(Debug, Clone, Copy)]
pub struct LiveTimes {
    /// How often the station pings.
    pub ping_every: Duration,
    /// Silence (no pong, no frame) after which the viewer is closed.
    pub idle: Duration,
    /// How long one send may wait on a client that does not read.
    pub send: Duration,
}

async fn send(socket: &mut WebSocket, m: Message, limit: Duration) -> bool {
    matches!(timeout(limit, socket.send(m)).await, Ok(Ok(())))
}

async fn close(socket: &mut WebSocket, code: u16, why: &'static str, limit: Duration) {
    let frame = CloseFrame {
        code,
        reason: why.into(),
    };
    let _ = timeout(limit, socket.send(Message::Close(Some(frame)))).await;
}

/// Serves one viewer until it leaves or breaks a limit.
pub async fn viewer(mut socket: WebSocket, slot: ViewerSlot, hub: Arc<Hub>, t: LiveTimes) {
    let mut rx = hub.subscribe();
    for m in hub.catch_up() {
        if !send(&mut socket, Message::Text(m.as_ref().into()), t.send).await {
            return;
        }
    }
    let mut ping = tokio::time::interval(t.ping_every);
    ping.tick().await;
    let mut heard = Instant::now();
    loop {
        tokio::select! {
            r = rx.recv() => {
                let m = match r {
                    Ok(m) => m,
                    // Fell behind: skip to the latest snapshot.
                    Err(RecvError::Lagged(_)) => match hub.latest_state() {
                        Some(m) => m,
                        None => continue,
                    },
                    Err(RecvError::Closed) => break,
                };
                if !send(&mut socket, Message::Text(m.as_ref().into()), t.send).await {
                    break;
                }
            }
            _ = ping.tick() => {
                if heard.elapsed() > t.idle {
                    close(&mut socket, close_code::AWAY, "no answer to pings", t.send).await;
                    break;
                }
                if !send(&mut socket, Message::Ping(Default::default()), t.send).await {
                    break;
                }
            }
            m = socket.recv() => match m {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(Message::Pong(_))) | Some(Ok(Message::Ping(_))) => heard = Instant::now(),
                Some(Ok(Message::Text(_))) | Some(Ok(Message::Binary(_))) => {
                    close(
                        &mut socket,
                        close_code::POLICY,
                        "a viewer sends nothing: commands go by POST /api/command",
                        t.send,
                    )
                    .await;
                    break;
                }
            },
        }
    }
    drop(slot);
}
