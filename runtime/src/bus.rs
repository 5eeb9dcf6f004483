use crate::{Input, Output, RuntimeError, Waker};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use shared_types::Sample;

/// The environment variable that carries a run's namespace to its processes.
pub const NAMESPACE_ENV: &str = "APFNAV_NAMESPACE";

/// Subscribers may buffer this many samples (a service-wide setting every process must agree
/// on); the logger uses all of it so a slow disk write never loses a sample at the fastest cycle.
pub const MAX_BUFFER: usize = 256;
const MAX_PUBLISHERS: usize = 4;
const MAX_SUBSCRIBERS: usize = 8;
const MAX_NOTIFIERS: usize = 8;
const MAX_LISTENERS: usize = 8;

/// The namespace from the environment, if set.
pub fn namespace_from_env() -> Option<String> {
    std::env::var(NAMESPACE_ENV).ok().filter(|s| !s.is_empty())
}

/// The start of the name of every file iceoryx2 makes for a namespace: `apfnav_<namespace>.`.
/// The dot is a character no namespace may hold, so one namespace's prefix never starts another's
/// (`apfnav_a.` is not the start of `apfnav_a_b.`), and a name is matched by `starts_with` alone.
pub fn resource_prefix(namespace: &str) -> String {
    format!("apfnav_{namespace}.")
}

/// Whether a file named `file_name` is one of namespace `namespace`'s (see [`resource_prefix`]).
pub fn is_resource_of(file_name: &str, namespace: &str) -> bool {
    file_name
        .strip_prefix("apfnav_")
        .and_then(|rest| rest.strip_prefix(namespace))
        .is_some_and(|rest| rest.starts_with('.'))
}

/// One process's iceoryx2 node in a run's namespace. Two runs with different namespaces share
/// nothing: every resource lives under the prefix [`resource_prefix`].
pub struct Bus {
    node: Node<ipc::Service>,
    config: Config,
}

impl Bus {
    /// The iceoryx2 configuration of a namespace.
    pub fn config_for(namespace: &str) -> Result<Config, RuntimeError> {
        if namespace.is_empty()
            || namespace.len() > 64
            || !namespace
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(RuntimeError::msg(
                format!("namespace {namespace:?}"),
                "must be 1-64 characters of A-Z, a-z, 0-9, '_' or '-'",
            ));
        }
        let mut config = Config::default();
        let prefix = resource_prefix(namespace);
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| RuntimeError::new(format!("iceoryx2 prefix {prefix:?}"), e))?;
        Ok(config)
    }

    pub fn open(namespace: &str, node_name: &str) -> Result<Self, RuntimeError> {
        let config = Self::config_for(namespace)?;
        let name: NodeName = node_name
            .try_into()
            .map_err(|e| RuntimeError::new(format!("node name {node_name:?}"), e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| {
                RuntimeError::new(
                    format!("creating iceoryx2 node {node_name:?} in namespace {namespace:?}"),
                    e,
                )
            })?;
        Ok(Self { node, config })
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    fn service_name(name: &str) -> Result<ServiceName, RuntimeError> {
        name.try_into()
            .map_err(|e| RuntimeError::new(format!("service name {name:?}"), e))
    }

    /// Opens (or creates) the pub-sub service of `T` with the settings every process shares.
    pub(crate) fn pubsub<T: Sample>(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        RuntimeError,
    > {
        self.node
            .service_builder(&Self::service_name(T::SERVICE)?)
            .publish_subscribe::<T>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(MAX_BUFFER)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| RuntimeError::new(format!("opening service {}", T::SERVICE), e))
    }

    /// Opens (or creates) the event service paired with `T`'s pub-sub service.
    pub(crate) fn event<T: Sample>(
        &self,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, RuntimeError>
    {
        self.node
            .service_builder(&Self::service_name(T::SERVICE)?)
            .event()
            .max_notifiers(MAX_NOTIFIERS)
            .max_listeners(MAX_LISTENERS)
            .open_or_create()
            .map_err(|e| RuntimeError::new(format!("opening event service {}", T::SERVICE), e))
    }

    pub fn output<T: Sample>(&self) -> Result<Output<T>, RuntimeError> {
        Output::open(self)
    }

    /// An input that keeps up to `buffer` unread samples (older ones are overwritten).
    pub fn input<T: Sample>(&self, buffer: usize) -> Result<Input<T>, RuntimeError> {
        Input::open(self, buffer)
    }

    /// How many subscribers `T`'s service has (readiness checks).
    pub fn subscriber_count<T: Sample>(&self) -> Result<usize, RuntimeError> {
        Ok(self.pubsub::<T>()?.dynamic_config().number_of_subscribers())
    }

    /// How many publishers `T`'s service has (readiness checks).
    pub fn publisher_count<T: Sample>(&self) -> Result<usize, RuntimeError> {
        Ok(self.pubsub::<T>()?.dynamic_config().number_of_publishers())
    }

    /// How many listeners `T`'s event service has: each is woken by every publish on `T`
    /// (what a reader that must stay off the cycle's path must not add).
    pub fn listener_count<T: Sample>(&self) -> Result<usize, RuntimeError> {
        Ok(self.event::<T>()?.dynamic_config().number_of_listeners())
    }

    /// A subscriber without a listener: a publisher's send wakes nobody here (a side input
    /// read at the owner's own pace, such as the planner's goal requests).
    pub fn unnotified<T: Sample>(
        &self,
        buffer: usize,
    ) -> Result<crate::Unnotified<T>, RuntimeError> {
        crate::Unnotified::open(self, buffer)
    }

    pub fn waker<T: Sample>(&self) -> Result<Waker<T>, RuntimeError> {
        Waker::open(self)
    }

    /// Removes the namespace's persistent node counter (a 4-byte shared-memory segment iceoryx2
    /// keeps per prefix). Only call when no process of the namespace runs any more.
    pub fn remove_namespace_segment(namespace: &str) -> Result<bool, RuntimeError> {
        let config = Self::config_for(namespace)?;
        // SAFETY: the caller guarantees that no process of this namespace is alive.
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) }
            .map_err(|e| RuntimeError::new(format!("removing namespace {namespace} segment"), e))
    }

    /// Removes what dead processes of this namespace left behind; returns how many were cleaned.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}
