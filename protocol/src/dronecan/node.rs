//! A DroneCAN node on a bus: it numbers and frames what it publishes, and reassembles and
//! decodes what it hears. The only I/O is the bus's; the 2 s transfer timeout runs on a
//! monotonic clock read here, at the edge.

use thiserror::Error;
use tokio::time::Instant;

use super::bits::DecodeError;
use super::id::{CanId, NodeId, Priority};
use super::msg::{AnyMessage, Message};
use super::rx::{Reassembler, RxOutcome, RxStats};
use super::transfer::Transfer;
use super::tx::{Transmitter, TxError};
use crate::can::{BusError, BusStats, CanBus, CanFrame};

/// A failure of a node.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A message could not be framed.
    #[error(transparent)]
    Tx(#[from] TxError),
}

/// One transfer heard on the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The transfer as reassembled.
    pub transfer: Transfer,
    /// The decoded message: `None` for a type we do not know, `Some(Err)` for a payload
    /// that does not decode.
    pub message: Option<Result<AnyMessage, DecodeError>>,
}

impl Received {
    /// The sender, `None` for an anonymous transfer.
    pub fn source(&self) -> Option<NodeId> {
        self.transfer.can_id.source()
    }
}

/// Counters of a node.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// The bus's counters.
    pub bus: BusStats,
    /// The reassembler's counters.
    pub rx: RxStats,
    /// Transfers of types we do not decode.
    pub unknown_types: u64,
    /// Transfers whose payload did not decode.
    pub decode_errors: u64,
}

/// A frame the node sent or heard, kept by its tap ([`CanNode::tap_frames`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TappedFrame {
    /// Sent by this node (true) or heard from the bus (false).
    pub sent: bool,
    /// The frame.
    pub frame: CanFrame,
}

/// A node: a transmitter, a reassembler and a bus.
#[derive(Debug)]
pub struct CanNode<B: CanBus> {
    bus: B,
    tx: Transmitter,
    rx: Reassembler,
    epoch: Instant,
    unknown_types: u64,
    decode_errors: u64,
    tap: Option<Vec<TappedFrame>>,
}

impl<B: CanBus> CanNode<B> {
    /// A node with ID `node_id` on `bus`.
    pub fn new(bus: B, node_id: NodeId) -> Self {
        Self {
            bus,
            tx: Transmitter::new(node_id),
            rx: Reassembler::default(),
            epoch: Instant::now(),
            unknown_types: 0,
            decode_errors: 0,
            tap: None,
        }
    }

    /// Keeps every frame sent and heard from now on, for [`CanNode::take_tapped`] (a
    /// recorder's view of the bus).
    pub fn tap_frames(mut self) -> Self {
        self.tap = Some(Vec::new());
        self
    }

    /// The frames kept since the last call, in the order they were sent or heard.
    pub fn take_tapped(&mut self) -> Vec<TappedFrame> {
        self.tap.as_mut().map(std::mem::take).unwrap_or_default()
    }

    async fn send(&mut self, frames: Vec<CanFrame>) -> Result<(), NodeError> {
        for frame in frames {
            self.bus.send(&frame).await?;
            if let Some(tap) = self.tap.as_mut() {
                tap.push(TappedFrame { sent: true, frame });
            }
        }
        Ok(())
    }

    /// This node's ID.
    pub fn node_id(&self) -> NodeId {
        self.tx.node_id()
    }

    /// Broadcasts a message.
    pub async fn publish<M: Message>(
        &mut self,
        priority: Priority,
        message: &M,
    ) -> Result<(), NodeError> {
        let frames = self.tx.message(priority, message)?;
        self.send(frames).await
    }

    /// Broadcasts any of our message types.
    pub async fn publish_any(
        &mut self,
        priority: Priority,
        message: &AnyMessage,
    ) -> Result<(), NodeError> {
        let frames = self.tx.any(priority, message)?;
        self.send(frames).await
    }

    /// Waits for the next complete transfer from another node. Bad frames are counted and
    /// skipped.
    pub async fn receive(&mut self) -> Result<Received, NodeError> {
        loop {
            let frame = self.bus.recv().await?;
            if let Some(tap) = self.tap.as_mut() {
                tap.push(TappedFrame { sent: false, frame });
            }
            let now_us = self.epoch.elapsed().as_micros() as u64;
            let RxOutcome::Complete(transfer) = self.rx.accept(&frame, now_us) else {
                continue;
            };
            let message = match transfer.can_id {
                CanId::Message { type_id, .. } => {
                    AnyMessage::decode(type_id, &transfer.payload).transpose()
                }
                _ => None,
            };
            match &message {
                None => self.unknown_types += 1,
                Some(Err(error)) => {
                    self.decode_errors += 1;
                    tracing::debug!(?transfer.can_id, %error, "dropped an undecodable transfer");
                }
                Some(Ok(_)) => {}
            }
            return Ok(Received { transfer, message });
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> NodeStats {
        NodeStats {
            bus: self.bus.stats(),
            rx: self.rx.stats().clone(),
            unknown_types: self.unknown_types,
            decode_errors: self.decode_errors,
        }
    }
}
