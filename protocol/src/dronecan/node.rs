//! A DroneCAN node on a bus: it numbers and frames what it publishes, and reassembles and
//! decodes what it hears. It answers `uavcan.protocol.GetNodeInfo` itself, with its identity
//! and the NodeStatus it last published, as a DroneCAN GUI Tool or an autopilot expects of
//! every node. The only I/O is the bus's; the 2 s transfer timeout runs on a monotonic clock
//! read here, at the edge.

use thiserror::Error;
use tokio::time::Instant;

use std::collections::VecDeque;

use super::bits::DecodeError;
use super::id::{CanId, NodeId, Priority};
use super::identity::NodeIdentity;
use super::msg::{AnyMessage, GetNodeInfo, Message, NodeStatus, Service};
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
    /// GetNodeInfo requests to this node, each answered.
    pub node_info_requests: u64,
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
    identity: NodeIdentity,
    status: NodeStatus,
    node_info_requests: u64,
    /// Frames of answers not sent yet (kept here so that a `receive` cancelled while it sends
    /// loses none of them).
    answers: VecDeque<CanFrame>,
}

impl<B: CanBus> CanNode<B> {
    /// The same node sending CAN FD frames (`fd`; DroneCAN FD) or classic ones. It hears both
    /// either way.
    pub fn with_fd(mut self, fd: bool) -> Self {
        self.tx = self.tx.with_fd(fd);
        self
    }

    /// Switches between sending CAN FD frames and classic ones (a node that answers in the
    /// kind it hears).
    pub fn set_fd(&mut self, fd: bool) {
        self.tx.set_fd(fd);
    }

    /// Whether it sends CAN FD frames.
    pub fn is_fd(&self) -> bool {
        self.tx.is_fd()
    }

    /// A node with ID `node_id` on `bus` that says it is `identity` when asked.
    pub fn new(bus: B, node_id: NodeId, identity: NodeIdentity) -> Self {
        Self {
            bus,
            tx: Transmitter::new(node_id),
            rx: Reassembler::default(),
            epoch: Instant::now(),
            unknown_types: 0,
            decode_errors: 0,
            tap: None,
            identity,
            status: NodeStatus {
                mode: NodeStatus::MODE_INITIALIZATION,
                ..Default::default()
            },
            node_info_requests: 0,
            answers: VecDeque::new(),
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
            self.send_one(frame).await?;
        }
        Ok(())
    }

    async fn send_one(&mut self, frame: CanFrame) -> Result<(), NodeError> {
        self.bus.send(&frame).await?;
        if let Some(tap) = self.tap.as_mut() {
            tap.push(TappedFrame { sent: true, frame });
        }
        Ok(())
    }

    /// Sends the answers' frames still queued, each taken off the queue once it is sent.
    async fn send_answers(&mut self) -> Result<(), NodeError> {
        while let Some(&frame) = self.answers.front() {
            self.send_one(frame).await?;
            self.answers.pop_front();
        }
        Ok(())
    }

    /// Queues the answer to `transfer` if it is a GetNodeInfo request to this node; true
    /// when it was one (the caller does not see it).
    fn answer(&mut self, transfer: &Transfer) -> Result<bool, NodeError> {
        let CanId::Service {
            type_id: GetNodeInfo::DEFAULT_ID,
            request: true,
            ..
        } = transfer.can_id
        else {
            return Ok(false);
        };
        let payload = self
            .identity
            .response(self.status)
            .to_payload_in(self.tx.is_fd())
            .map_err(super::tx::TxError::from)?;
        let Some(frames) = self.tx.response(transfer, GetNodeInfo::SIGNATURE, payload) else {
            return Ok(false);
        };
        self.node_info_requests += 1;
        self.answers.extend(frames?);
        Ok(true)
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

    /// Broadcasts this node's NodeStatus, the status its GetNodeInfo answers give until the
    /// next one.
    pub async fn publish_status(&mut self, status: &NodeStatus) -> Result<(), NodeError> {
        self.status = *status;
        self.publish(Priority::LOWEST, status).await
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
    /// skipped; GetNodeInfo requests to this node are answered, not returned. Cancel-safe: a
    /// frame heard is kept by the bus until it is taken, an answer until it is sent.
    pub async fn receive(&mut self) -> Result<Received, NodeError> {
        loop {
            self.send_answers().await?;
            let frame = self.bus.recv().await?;
            if let Some(tap) = self.tap.as_mut() {
                tap.push(TappedFrame { sent: false, frame });
            }
            let now_us = self.epoch.elapsed().as_micros() as u64;
            let RxOutcome::Complete(transfer) = self.rx.accept(&frame, now_us) else {
                continue;
            };
            if self.answer(&transfer)? {
                continue;
            }
            let message = match transfer.can_id {
                CanId::Message { type_id, .. } => {
                    AnyMessage::decode_in(type_id, &transfer.payload, transfer.fd).transpose()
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
            node_info_requests: self.node_info_requests,
        }
    }
}
