//! Ports that pair a publisher with a notifier and a subscriber with a listener: a sender
//! publishes then notifies, a receiver's listener is attached to the process's `WaitSet`,
//! so nobody polls.
use crate::group::{Group, GroupError};
use crate::header::{Header, Module};
use crate::names::ServiceSpec;
use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use std::fmt::Debug;

type S = ipc::Service;

/// Event id sent when a notifier's process was found dead and cleaned up.
pub const EVENT_PEER_DIED: usize = 1;
/// Event id of "a sample was published".
pub const EVENT_SENT: usize = 0;

#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error(transparent)]
    Group(#[from] GroupError),
    #[error("iceoryx2: {what} `{service}`: {detail}")]
    Iceoryx { what: &'static str, service: String, detail: String },
}

fn err(what: &'static str, service: &str, e: impl Debug) -> BusError {
    BusError::Iceoryx { what, service: service.to_string(), detail: format!("{e:?}") }
}

/// One process's membership of a group: its node and what it stamps messages with.
#[derive(Debug)]
pub struct Bus {
    node: Node<S>,
    config: Config,
    pub module: Module,
    pub run_id: u64,
}

impl Bus {
    /// Joins `group` as `module` (the node is named after the module).
    pub fn join(group: &Group, module: Module, run_id: u64) -> Result<Bus, BusError> {
        let config = group.config()?;
        let name = NodeName::new(module.name()).map_err(|e| err("node name", module.name(), e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<S>()
            .map_err(|e| err("create node", module.name(), e))?;
        Ok(Bus { node, config, module, run_id })
    }

    pub fn node(&self) -> &Node<S> {
        &self.node
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// A header from this process for `cycle`, stamped now.
    pub fn header(&self, cycle: u64) -> Header {
        Header::now(self.module, self.run_id, cycle)
    }

    fn service_name(spec: &ServiceSpec) -> Result<ServiceName, BusError> {
        ServiceName::new(spec.name).map_err(|e| err("service name", spec.name, e))
    }

    fn event_service(
        &self,
        spec: &ServiceSpec,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, BusError> {
        self.node
            .service_builder(&Self::service_name(spec)?)
            .event()
            .max_notifiers(spec.max_publishers)
            .max_listeners(spec.max_subscribers)
            .max_nodes(32)
            .notifier_dead_event(EventId::new(EVENT_PEER_DIED))
            .open_or_create()
            .map_err(|e| err("open event service", spec.name, e))
    }

    /// The sending side of a fixed-size message service.
    pub fn outbox<T: Debug + ZeroCopySend + Copy + 'static>(&self, spec: &ServiceSpec) -> Result<Outbox<T>, BusError> {
        let service = self
            .node
            .service_builder(&Self::service_name(spec)?)
            .publish_subscribe::<T>()
            .max_publishers(spec.max_publishers)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer)
            .history_size(spec.history)
            .max_nodes(32)
            .open_or_create()
            .map_err(|e| err("open service", spec.name, e))?;
        let publisher = service.publisher_builder().create().map_err(|e| err("create publisher", spec.name, e))?;
        let notifier =
            self.event_service(spec)?.notifier_builder().create().map_err(|e| err("create notifier", spec.name, e))?;
        Ok(Outbox { publisher, notifier, name: spec.name })
    }

    /// The receiving side of a fixed-size message service.
    pub fn inbox<T: Debug + ZeroCopySend + Copy + 'static>(&self, spec: &ServiceSpec) -> Result<Inbox<T>, BusError> {
        let service = self
            .node
            .service_builder(&Self::service_name(spec)?)
            .publish_subscribe::<T>()
            .max_publishers(spec.max_publishers)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer)
            .history_size(spec.history)
            .max_nodes(32)
            .open_or_create()
            .map_err(|e| err("open service", spec.name, e))?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(spec.buffer)
            .create()
            .map_err(|e| err("create subscriber", spec.name, e))?;
        let listener =
            self.event_service(spec)?.listener_builder().create().map_err(|e| err("create listener", spec.name, e))?;
        Ok(Inbox { subscriber, listener, name: spec.name })
    }

    /// The sending side of a slice service: a user header `H` and up to `max_len` records `E`.
    pub fn slice_outbox<H, E>(&self, spec: &ServiceSpec, max_len: usize) -> Result<SliceOutbox<H, E>, BusError>
    where
        H: Debug + ZeroCopySend + Copy + Default + 'static,
        E: Debug + ZeroCopySend + Copy + 'static,
    {
        let service = self
            .node
            .service_builder(&Self::service_name(spec)?)
            .publish_subscribe::<[E]>()
            .user_header::<H>()
            .max_publishers(spec.max_publishers)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer)
            .history_size(spec.history)
            .max_nodes(32)
            .open_or_create()
            .map_err(|e| err("open service", spec.name, e))?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_len.max(1))
            .create()
            .map_err(|e| err("create publisher", spec.name, e))?;
        let notifier =
            self.event_service(spec)?.notifier_builder().create().map_err(|e| err("create notifier", spec.name, e))?;
        Ok(SliceOutbox { publisher, notifier, name: spec.name, max_len: max_len.max(1) })
    }

    /// The receiving side of a slice service.
    pub fn slice_inbox<H, E>(&self, spec: &ServiceSpec) -> Result<SliceInbox<H, E>, BusError>
    where
        H: Debug + ZeroCopySend + Copy + Default + 'static,
        E: Debug + ZeroCopySend + Copy + 'static,
    {
        let service = self
            .node
            .service_builder(&Self::service_name(spec)?)
            .publish_subscribe::<[E]>()
            .user_header::<H>()
            .max_publishers(spec.max_publishers)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer)
            .history_size(spec.history)
            .max_nodes(32)
            .open_or_create()
            .map_err(|e| err("open service", spec.name, e))?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(spec.buffer)
            .create()
            .map_err(|e| err("create subscriber", spec.name, e))?;
        let listener =
            self.event_service(spec)?.listener_builder().create().map_err(|e| err("create listener", spec.name, e))?;
        Ok(SliceInbox { subscriber, listener, name: spec.name })
    }
}

/// Publishes fixed-size messages and wakes the subscribers.
#[derive(Debug)]
pub struct Outbox<T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<S, T, ()>,
    notifier: Notifier<S>,
    name: &'static str,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Outbox<T> {
    pub fn send(&self, value: T) -> Result<(), BusError> {
        let sample = self.publisher.loan_uninit().map_err(|e| err("loan", self.name, e))?;
        sample.write_payload(value).send().map_err(|e| err("send", self.name, e))?;
        self.notifier.notify_with_custom_event_id(EventId::new(EVENT_SENT)).map_err(|e| err("notify", self.name, e))?;
        Ok(())
    }
}

/// Receives fixed-size messages; attach [`Inbox::listener`] to a `WaitSet`.
#[derive(Debug)]
pub struct Inbox<T: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<S, T, ()>,
    listener: Listener<S>,
    name: &'static str,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }

    /// Consumes the pending wake-ups; returns whether a peer was reported dead.
    pub fn take_events(&self) -> bool {
        let mut died = false;
        let _ = self.listener.try_wait(|e| died |= e.id == EventId::new(EVENT_PEER_DIED));
        died
    }

    /// The next message, if any.
    pub fn receive(&self) -> Result<Option<T>, BusError> {
        Ok(self.subscriber.receive().map_err(|e| err("receive", self.name, e))?.map(|s| *s.payload()))
    }

    /// Every pending message, oldest first.
    pub fn drain(&self) -> Result<Vec<T>, BusError> {
        let mut out = Vec::new();
        while let Some(v) = self.receive()? {
            out.push(v);
        }
        Ok(out)
    }
}

/// Publishes a user header and a slice of records.
#[derive(Debug)]
pub struct SliceOutbox<H: Debug + ZeroCopySend + Copy + Default + 'static, E: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<S, [E], H>,
    notifier: Notifier<S>,
    name: &'static str,
    max_len: usize,
}

impl<H, E> SliceOutbox<H, E>
where
    H: Debug + ZeroCopySend + Copy + Default + 'static,
    E: Debug + ZeroCopySend + Copy + 'static,
{
    /// The most records one message holds (sized from the scenario).
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// Writes `records` (at most [`SliceOutbox::max_len`], the rest is cut off) into a loaned
    /// sample and publishes it. Returns how many records were sent.
    pub fn send(&self, header: H, records: &[E]) -> Result<usize, BusError> {
        let n = records.len().min(self.max_len);
        let mut sample = self.publisher.loan_slice_uninit(n).map_err(|e| err("loan", self.name, e))?;
        *sample.user_header_mut() = header;
        let sample = sample.write_from_slice(&records[..n]);
        sample.send().map_err(|e| err("send", self.name, e))?;
        self.notifier.notify_with_custom_event_id(EventId::new(EVENT_SENT)).map_err(|e| err("notify", self.name, e))?;
        Ok(n)
    }
}

/// Receives a user header and a slice of records, read in place.
#[derive(Debug)]
pub struct SliceInbox<H: Debug + ZeroCopySend + Copy + Default + 'static, E: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<S, [E], H>,
    listener: Listener<S>,
    name: &'static str,
}

/// A received slice message, borrowed from shared memory until dropped.
pub type SliceSample<H, E> = Sample<S, [E], H>;

impl<H, E> SliceInbox<H, E>
where
    H: Debug + ZeroCopySend + Copy + Default + 'static,
    E: Debug + ZeroCopySend + Copy + 'static,
{
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }

    /// Consumes the pending wake-ups; returns whether a peer was reported dead.
    pub fn take_events(&self) -> bool {
        let mut died = false;
        let _ = self.listener.try_wait(|e| died |= e.id == EventId::new(EVENT_PEER_DIED));
        died
    }

    /// The next message, if any, read in place.
    pub fn receive(&self) -> Result<Option<SliceSample<H, E>>, BusError> {
        self.subscriber.receive().map_err(|e| err("receive", self.name, e))
    }
}
