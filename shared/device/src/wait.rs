//! How the two halves of a lockstep run wait for each other.
//!
//! * [`Placement::OneCpu`]: plant and controller share one CPU (`fnnpid run`
//!   pins them below four CPUs) and poll with `sched_yield` between looks
//!   ([`shared::clock::poll_until`]): the yield hands the CPU to the peer,
//!   one context switch per hand-over.
//! * [`Placement::Split`]: each has a CPU of its own and polls its subscriber
//!   for up to `spin_ns`, then blocks on an iceoryx2 event ([`Doorbell`]), so
//!   a peer taken off its CPU (a build beside the run) costs a wake-up, not
//!   a CPU burnt spinning against it. The publisher rings only when the
//!   waiter may be blocked: when more than `spin_ns` have passed since the
//!   waiter's own last message (its stamp, on the one CLOCK_MONOTONIC), so
//!   a quiet run makes no system call to hand over.
//!
//! Why the ring is never lost: a waiter blocks only once `spin_ns` have
//! passed since it started waiting (after its message's stamp) and after a
//! last look at its subscriber; a sample published after that look is
//! published later than stamp + `spin_ns`, and its publisher then rings. A
//! blocked wait also wakes every [`BLOCK_SLICE`] to look again (and for the
//! stop signal and the deadline).

use std::ops::ControlFlow;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::{Node, ServiceName};
use shared::clock::{now_ns, poll_between, poll_until};
use shared::services::{self, Ipc, ServiceError};

/// Where a lockstep pair runs and so how it waits (`--lockstep-placement`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Placement {
    /// Both on one CPU, yielding between polls.
    #[default]
    OneCpu,
    /// Each on its own CPU, polling for up to `spin_ns`, then blocking.
    Split,
}

impl Placement {
    /// Every placement, as the command line spells it.
    pub const NAMES: [&'static str; 2] = ["one-cpu", "split"];

    /// `one-cpu` or `split`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "one-cpu" => Ok(Self::OneCpu),
            "split" => Ok(Self::Split),
            _ => Err(format!(
                "`{s}` is not a lockstep placement: use one of {}",
                Self::NAMES.join(", ")
            )),
        }
    }

    /// The command line's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::OneCpu => "one-cpu",
            Self::Split => "split",
        }
    }
}

/// The default of `--spin-us` under [`Placement::Split`] (µs).
pub const DEFAULT_SPIN_US: u64 = 50;

/// A lockstep half's wait, as the command line sets it
/// (`--lockstep-placement`, `--spin-us`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockstepWait {
    /// Where the pair runs.
    pub placement: Placement,
    /// Under [`Placement::Split`], how long to poll before blocking (µs).
    pub spin_us: u64,
}

impl Default for LockstepWait {
    fn default() -> Self {
        Self {
            placement: Placement::default(),
            spin_us: DEFAULT_SPIN_US,
        }
    }
}

/// The longest `--spin-us` (µs).
pub const MAX_SPIN_US: u64 = 100_000;

/// How long one blocked wait lasts before it looks again.
pub const BLOCK_SLICE: Duration = Duration::from_millis(1);

/// A ring is sent this much before the waiter could block (ns): a margin
/// for the two CPUs' reading of the clock.
const RING_MARGIN_NS: u64 = 2_000;

/// What went wrong with the event service of [`Doorbell`].
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    /// The node could not be created.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// The event service or a port of it could not be made.
    #[error("lockstep doorbell `{service}`: {detail}")]
    Open {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// Ringing or waiting failed.
    #[error("lockstep doorbell: {0}")]
    Event(String),
}

/// Which half of the pair this process is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Publishes `state`, waits for `command`.
    Plant,
    /// Publishes `command`, waits for `state`.
    Controller,
}

impl Side {
    fn ours(self) -> &'static str {
        match self {
            Side::Plant => "plant",
            Side::Controller => "controller",
        }
    }

    fn theirs(self) -> &'static str {
        match self {
            Side::Plant => "controller",
            Side::Controller => "plant",
        }
    }
}

/// The event name waking `who`: `<prefix>/wake/<who>`.
fn wake_name(prefix: &str, who: &str) -> String {
    format!("{prefix}/wake/{who}")
}

/// The two event ports of one half of a split pair: a listener on its own
/// `wake` service, a notifier on the peer's.
pub struct Doorbell {
    spin_ns: u64,
    listener: Listener<Ipc>,
    notifier: Notifier<Ipc>,
    // Dropped last: the node must outlive its ports.
    _node: Node<Ipc>,
}

impl Doorbell {
    /// Opens (or creates) both `wake` services of run `prefix` for `side`,
    /// with a node of its own.
    pub fn open(side: Side, prefix: &str, spin_ns: u64) -> Result<Self, WaitError> {
        let node = services::node(&format!("{}-wake", side.ours()))?;
        let port = |who: &str| {
            let full = wake_name(prefix, who);
            let err = |d: String| WaitError::Open {
                service: full.clone(),
                detail: d,
            };
            let name = ServiceName::new(&full).map_err(|e| err(format!("{e:?}")))?;
            node.service_builder(&name)
                .event()
                .max_listeners(2)
                .max_notifiers(2)
                .open_or_create()
                .map_err(|e| err(format!("{e:?}")))
        };
        let mine = port(side.ours())?;
        let peer = port(side.theirs())?;
        let open_err = |who: &str, d: String| WaitError::Open {
            service: wake_name(prefix, who),
            detail: d,
        };
        let listener = mine
            .listener_builder()
            .create()
            .map_err(|e| open_err(side.ours(), format!("{e:?}")))?;
        let notifier = peer
            .notifier_builder()
            .create()
            .map_err(|e| open_err(side.theirs(), format!("{e:?}")))?;
        Ok(Self {
            spin_ns,
            listener,
            notifier,
            _node: node,
        })
    }

    /// After publishing: wakes the peer if it may be blocked, that is if
    /// `spin_ns` (less a margin) have passed since `peer_since_ns`, the
    /// stamp of the peer's last message (`None`: it has sent none, ring).
    pub fn ring(&self, peer_since_ns: Option<u64>) -> Result<(), WaitError> {
        let due = peer_since_ns.map_or(0, |t| (t + self.spin_ns).saturating_sub(RING_MARGIN_NS));
        if now_ns() >= due {
            self.notifier
                .notify()
                .map_err(|e| WaitError::Event(format!("{e:?}")))?;
        }
        Ok(())
    }

    /// Calls `f` until it yields a value, the clock reaches `deadline_ns`, or
    /// a stop is requested (both `Ok(None)`): polling for `spin_ns`, then
    /// blocking on the listener (woken by the peer's [`Self::ring`], or
    /// after [`BLOCK_SLICE`]) and looking again.
    pub fn wait<T, E: From<WaitError>>(
        &self,
        deadline_ns: u64,
        mut f: impl FnMut() -> Result<Option<T>, E>,
    ) -> Result<Option<T>, E> {
        let start = now_ns();
        let spun = poll_between(deadline_ns, &mut f, |now| {
            let spin = now - start < self.spin_ns;
            if spin {
                std::hint::spin_loop();
            }
            Ok(spin)
        })?;
        if let ControlFlow::Break(done) = spun {
            return Ok(done);
        }
        let event = |e| WaitError::Event(format!("{e:?}"));
        // Rings sent while this side was still polling are stale.
        self.listener.try_wait(|_| {}).map_err(event)?;
        let blocked = poll_between(deadline_ns, &mut f, |now| {
            let slice = BLOCK_SLICE.min(Duration::from_nanos(deadline_ns - now));
            self.listener.timed_wait(|_| {}, slice).map_err(event)?;
            Ok(true)
        })?;
        Ok(blocked.break_value().flatten())
    }
}

/// How one half of a lockstep pair waits: [`Placement::OneCpu`] polls with
/// yields ([`poll_until`] after `runtime.poll_spin_ns`), [`Placement::Split`]
/// spins then blocks ([`Doorbell`]).
pub enum Waiter {
    /// Poll, spinning `poll_spin_ns` first, then yielding.
    Yield {
        /// `runtime.poll_spin_ns`.
        poll_spin_ns: u64,
    },
    /// Spin, then block on the doorbell (boxed: its iceoryx2 ports are
    /// large; allocated once, when the run opens it).
    Doorbell(Box<Doorbell>),
}

impl Waiter {
    /// The waiter of `wait` for `side` of run `prefix`; `poll_spin_ns` is
    /// `runtime.poll_spin_ns`, the spin before yielding on one CPU.
    pub fn open(
        wait: LockstepWait,
        poll_spin_ns: u64,
        side: Side,
        prefix: &str,
    ) -> Result<Self, WaitError> {
        Ok(match wait.placement {
            Placement::OneCpu => Self::Yield { poll_spin_ns },
            Placement::Split => Self::Doorbell(Box::new(Doorbell::open(
                side,
                prefix,
                wait.spin_us.min(MAX_SPIN_US) * 1_000,
            )?)),
        })
    }

    /// See [`Doorbell::wait`] and [`poll_until`].
    pub fn wait<T, E: From<WaitError>>(
        &self,
        deadline_ns: u64,
        f: impl FnMut() -> Result<Option<T>, E>,
    ) -> Result<Option<T>, E> {
        match self {
            Self::Yield { poll_spin_ns } => poll_until(*poll_spin_ns, deadline_ns, f),
            Self::Doorbell(d) => d.wait(deadline_ns, f),
        }
    }

    /// See [`Doorbell::ring`]; nothing when yielding.
    pub fn ring(&self, peer_since_ns: Option<u64>) -> Result<(), WaitError> {
        match self {
            Self::Yield { .. } => Ok(()),
            Self::Doorbell(d) => d.ring(peer_since_ns),
        }
    }
}
