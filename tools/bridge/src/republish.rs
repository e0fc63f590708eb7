//! The bridge: reads one run with an [`IpcFeed`] and puts every forwarded
//! message's exact bytes on its Zenoh key ([`keys::data`]).
//!
//! Read-only by construction: it holds no iceoryx2 publisher and declares no
//! Zenoh subscriber, so nothing from the network has a way into the run's
//! services. Its iceoryx2 subscriptions are those of any observer: taken after
//! the start-up handshake (`state` last, so a plant told to wait for one more
//! subscriber waits for the bridge's three), safe overflow, so a slow network
//! makes the bridge lose samples, never the loop wait. Zenoh publishers are
//! reliable with `CongestionControl::Block` (a slow far side slows the bridge,
//! whose own iceoryx2 buffer then overflows: lost ticks, accounted as gaps on
//! the far side) and express (no batching: each sample leaves at once).
//!
//! It polls its feed every [`POLL`] when there was nothing, holds the run's
//! liveliness token ([`keys::token`]) from start to end, and exits when the
//! controller's publishers are gone (after [`LINGER`], so its last samples
//! leave before the token goes) or on SIGINT / SIGTERM / SIGHUP.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use shared::feed::{Feed, FeedStatus, IpcFeed, Message};
use shared::services::{self, Service};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use crate::{keys, session, BridgeError};

/// Sleep of the bridge's loop after a pass that found nothing: the largest
/// delay it adds to a sample (the mean is half of it).
pub const POLL: Duration = Duration::from_micros(250);
/// How long the bridge waits after the run ended before it withdraws its
/// token and closes, so its last samples reach the far side first.
pub const LINGER: Duration = Duration::from_millis(200);
/// Receive buffer of the bridge's iceoryx2 subscriptions (samples; capped at
/// the services' largest): 2 s at 1 kHz of a stalled network.
pub const BUFFER: usize = 2048;

/// Arguments of `fnnpid bridge`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  fnnpid bridge --prefix fnnpid-demo --every 10\n  \
fnnpid bridge --prefix fnnpid-demo --ros2 --domain 0\n\n\
Republishes fnnpid/<prefix>/{state,command,telemetry} (docs/CONTRACT.md, \"The run on Zenoh\"),\n\
or with --ros2 the topics /joint_states, /contact_wrench and /fnnpid/{state,command,telemetry}\n\
as rmw_zenoh does (docs/ROS2.md), connecting to the Zenoh router at tcp/127.0.0.1:7447.\n\
Multicast scouting and gossip are off: it talks only to the endpoints named."
)]
pub struct BridgeArgs {
    /// Service prefix of the run to bridge.
    #[arg(long)]
    pub prefix: String,
    /// Endpoint to listen on (repeat for more); the far side connects here.
    /// Default `tcp/127.0.0.1:7447`, with --ros2 `tcp/127.0.0.1:0`.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to (repeat for more), e.g. a far side listening.
    /// Default none, with --ros2 the router `tcp/127.0.0.1:7447`.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Forward every N-th tick only (tick % N == 0; the run's last telemetry
    /// and a safe-stop command always), for slow links.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Publish as a ROS 2 node through rmw_zenoh's key expressions, tokens
    /// and attachments (loopback endpoints only).
    #[arg(long)]
    pub ros2: bool,
    /// ROS_DOMAIN_ID of the ROS 2 view (with --ros2).
    #[arg(long, value_name = "N", default_value_t = 0, requires = "ros2", value_parser = clap::value_parser!(u32).range(0..=232))]
    pub domain: u32,
}

impl BridgeArgs {
    /// `--listen`, or `default` when none was given.
    pub fn listen_or(&self, default: &str) -> Vec<String> {
        if self.listen.is_empty() {
            vec![default.to_string()]
        } else {
            self.listen.clone()
        }
    }

    /// `--connect`, or `default` when none was given.
    pub fn connect_or(&self, default: &str) -> Vec<String> {
        if self.connect.is_empty() {
            vec![default.to_string()]
        } else {
            self.connect.clone()
        }
    }
}

/// What one bridge did, per stream (`[state, command, telemetry]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Bridged {
    /// Messages read from the run.
    pub received: [u64; 3],
    /// Messages put on Zenoh.
    pub forwarded: [u64; 3],
    /// The first tick read.
    pub first: [Option<u64>; 3],
    /// The newest tick read.
    pub last: [Option<u64>; 3],
    /// Ticks between two read ones that were not read (the bridge's buffer
    /// overflowed while it was behind; for commands also the releases the
    /// controller skipped, which send none).
    pub gaps: [u64; 3],
}

impl Bridged {
    /// Counts a message of stream `i` with tick `tick` as read.
    pub(crate) fn read(&mut self, i: usize, tick: u64) {
        self.received[i] += 1;
        if let Some(prev) = self.last[i] {
            self.gaps[i] += tick.saturating_sub(prev).saturating_sub(1);
        }
        self.first[i] = self.first[i].or(Some(tick));
        self.last[i] = Some(self.last[i].map_or(tick, |p| p.max(tick)));
    }

    /// The line of what stream `s` read: its ticks, those before the first
    /// one read (the bridge joined the run then), and those not read in
    /// between. (Not for commands: a skipped release sends none, so their
    /// gaps are not all losses.)
    pub fn describe_read(&self, s: Service) -> String {
        let (i, what) = (index(s), s.suffix());
        match (self.first[i], self.last[i]) {
            (Some(f), Some(l)) => format!(
                "{what} ticks {f}..={l}: {f} before the bridge joined, {} not read in between",
                self.gaps[i]
            ),
            _ => format!("{what}: none read"),
        }
    }
}

pub(crate) fn tick_of(m: &Message) -> u64 {
    match m {
        Message::State(s) => s.tick,
        Message::Command(c) => c.tick,
        Message::Telemetry(t) => t.tick,
    }
}

pub(crate) fn index(s: Service) -> usize {
    match s {
        Service::State => 0,
        Service::Command => 1,
        Service::Telemetry => 2,
    }
}

/// A bridge of one run: the feed, the session, a publisher per stream and
/// the token.
pub struct Bridge {
    feed: IpcFeed,
    thinning: keys::Thinning,
    publishers: [Publisher<'static>; 3],
    token: Option<LivelinessToken>,
    counts: Bridged,
    // Dropped last.
    session: Session,
}

impl Bridge {
    /// Opens the session (listening on `listen`, connecting to `connect`),
    /// declares the publishers and the token of run `prefix`, and the feed.
    pub fn open(
        prefix: &str,
        listen: &[String],
        connect: &[String],
        every: u64,
    ) -> Result<Self, BridgeError> {
        services::validate_prefix(prefix).map_err(BridgeError::Input)?;
        if every == 0 {
            return Err(BridgeError::Input("--every must be 1 or more".into()));
        }
        let session = session::open(listen, connect)?;
        let publisher = |s: Service| publisher(&session, keys::data(prefix, s));
        let publishers = [
            publisher(Service::State)?,
            publisher(Service::Command)?,
            publisher(Service::Telemetry)?,
        ];
        let key = keys::token(prefix, every);
        let token = session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("liveliness token `{key}`"), e))?;
        // State last: see the module's doc.
        let wanted = [Service::Telemetry, Service::Command, Service::State];
        let feed = IpcFeed::new("bridge", prefix, &wanted, BUFFER)?;
        Ok(Self {
            feed,
            thinning: keys::Thinning::new(every),
            publishers,
            token: Some(token),
            counts: Bridged::default(),
            session,
        })
    }

    /// What was bridged so far.
    pub fn counts(&self) -> Bridged {
        self.counts
    }

    /// Withdraws the token (the far side's end of the run) after [`LINGER`]
    /// and closes the session; returns what was bridged.
    pub fn close(mut self) -> Result<Bridged, BridgeError> {
        withdraw_and_close(&self.session, self.token.take())?;
        Ok(self.counts)
    }
}

impl Serve for Bridge {
    fn pass(&mut self) -> Result<usize, BridgeError> {
        let (thinning, publishers, counts) =
            (&mut self.thinning, &self.publishers, &mut self.counts);
        let mut failed = None;
        let n = self.feed.drain(&mut |m: Message| {
            counts.read(index(keys::service_of(&m)), tick_of(&m));
            if failed.is_some() {
                return;
            }
            thinning.offer(&m, &mut |m: &Message| {
                if failed.is_some() {
                    return;
                }
                let i = index(keys::service_of(m));
                let bytes = match m {
                    Message::State(s) => s.as_bytes(),
                    Message::Command(c) => c.as_bytes(),
                    Message::Telemetry(t) => t.as_bytes(),
                };
                match publishers[i].put(bytes).wait() {
                    Ok(()) => counts.forwarded[i] += 1,
                    Err(e) => failed = Some(e.to_string()),
                }
            });
        })?;
        failed.map_or(Ok(n), |e| Err(BridgeError::zenoh("put", e)))
    }

    fn status(&mut self) -> FeedStatus {
        self.feed.status()
    }

    /// `[state, command, telemetry]`.
    fn subscribed(&self) -> Result<Vec<bool>, BridgeError> {
        matching(&self.publishers)
    }
}

/// A publisher of the bridge (both modes) on `key`: reliable, blocking when
/// congested, express (see the module's doc).
pub(crate) fn publisher(session: &Session, key: String) -> Result<Publisher<'static>, BridgeError> {
    session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("publisher on `{key}`"), e))
}

/// Which of `publishers` have a Zenoh subscriber.
pub(crate) fn matching<'a>(
    publishers: impl IntoIterator<Item = &'a Publisher<'static>>,
) -> Result<Vec<bool>, BridgeError> {
    publishers
        .into_iter()
        .map(|p| {
            p.matching_status()
                .wait()
                .map(|m| m.matching())
                .map_err(|e| BridgeError::zenoh("matching status", e))
        })
        .collect()
}

/// The end of a bridge (both modes): after [`LINGER`] withdraws `tokens`,
/// and after [`LINGER`] more (the withdrawals leave before the links close)
/// closes `session`.
pub(crate) fn withdraw_and_close(
    session: &Session,
    tokens: impl IntoIterator<Item = LivelinessToken>,
) -> Result<(), BridgeError> {
    std::thread::sleep(LINGER);
    for t in tokens {
        t.undeclare()
            .wait()
            .map_err(|e| BridgeError::zenoh("withdrawing a token", e))?;
    }
    std::thread::sleep(LINGER);
    session
        .close()
        .wait()
        .map_err(|e| BridgeError::zenoh("closing the session", e))
}

/// A bridge (both modes), as its loop drives it.
pub trait Serve {
    /// Moves what the run published since the last call onto Zenoh; returns
    /// how many messages were read.
    fn pass(&mut self) -> Result<usize, BridgeError>;
    /// Where the run is.
    fn status(&mut self) -> FeedStatus;
    /// Which of its publishers have a Zenoh subscriber.
    fn subscribed(&self) -> Result<Vec<bool>, BridgeError>;
}

/// `fnnpid bridge`: bridges the run until it ends (exit 0) or a stop signal
/// (exit 128 + signal). Bad arguments are [`BridgeError::Input`] or
/// [`BridgeError::Endpoint`] (exit 2 in the CLI).
pub fn run(args: &BridgeArgs) -> Result<ExitCode, BridgeError> {
    if args.ros2 {
        return crate::ros2::run(args);
    }
    shared::signal::install(&shared::signal::TERMINAL_STOP_SIGNALS);
    let listen = args.listen_or(session::DEFAULT_LISTEN);
    for e in listen.iter().chain(&args.connect) {
        session::endpoint(e)?;
    }
    let mut bridge = Bridge::open(&args.prefix, &listen, &args.connect, args.every)?;
    shared::outln!(
        "bridge: prefix {p} listening on [{}] connecting to [{}] every {}; keys {}/{p}/{{state,command,telemetry}}; waiting for the run",
        listen.join(", "),
        args.connect.join(", "),
        args.every,
        keys::ROOT,
        p = args.prefix,
    );
    let names =
        [Service::State, Service::Command, Service::Telemetry].map(|s| keys::data(&args.prefix, s));
    serve(&mut bridge, &names)?;
    let c = bridge.close()?;
    shared::outln!(
        "bridge: forwarded {} state, {} command, {} telemetry samples (of {}, {}, {} read)",
        c.forwarded[0],
        c.forwarded[1],
        c.forwarded[2],
        c.received[0],
        c.received[1],
        c.received[2]
    );
    shared::outln!(
        "bridge: read {}; {}",
        c.describe_read(Service::State),
        c.describe_read(Service::Telemetry)
    );
    Ok(match shared::signal::stop_signal() {
        Some(sig) => ExitCode::from(shared::signal::exit_code(sig)),
        None => ExitCode::SUCCESS,
    })
}

impl BridgeError {
    /// Is it about what the user gave (exit code 2)?
    pub fn is_input(&self) -> bool {
        matches!(self, BridgeError::Input(_) | BridgeError::Endpoint { .. })
    }
}

/// The loop of a bridge (both modes) until the run ends or a stop is asked:
/// passes, sleeping [`POLL`] after one that read nothing; says once that the
/// run is live, and every [`IpcFeed::RETRY`] which of `names` (its
/// publishers') gained or lost a subscriber.
pub(crate) fn serve(bridge: &mut impl Serve, names: &[String]) -> Result<(), BridgeError> {
    let mut live = false;
    let mut subscribed = vec![false; names.len()];
    let mut looked = Instant::now();
    loop {
        let n = bridge.pass()?;
        if looked.elapsed() >= IpcFeed::RETRY {
            looked = Instant::now();
            let now = bridge.subscribed()?;
            for ((name, was), is) in names.iter().zip(&subscribed).zip(&now) {
                if was != is {
                    let what = if *is { "a" } else { "no" };
                    shared::outln!("bridge: {what} subscriber of {name}");
                }
            }
            subscribed = now;
        }
        match bridge.status() {
            FeedStatus::Live if !live => {
                live = true;
                shared::outln!("bridge: the run is live");
            }
            FeedStatus::Ended => return Ok(()),
            _ => {}
        }
        if shared::signal::stop_requested() {
            return Ok(());
        }
        if n == 0 {
            std::thread::sleep(POLL);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Bridged;
    use shared::services::Service;

    #[test]
    fn ticks_before_the_first_read_and_between_reads_are_told_apart() {
        let mut b = Bridged::default();
        assert_eq!(b.describe_read(Service::State), "state: none read");
        for t in [5, 6, 7, 10, 11, 15] {
            b.read(0, t);
        }
        assert_eq!(b.received[0], 6);
        assert_eq!(
            b.describe_read(Service::State),
            "state ticks 5..=15: 5 before the bridge joined, 5 not read in between"
        );
        // A repeated or older tick is not a gap, nor moves the newest back.
        b.read(0, 15);
        b.read(0, 3);
        b.read(0, 16);
        assert_eq!((b.gaps[0], b.last[0]), (5, Some(16)));
    }
}
