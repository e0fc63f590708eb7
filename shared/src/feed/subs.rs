//! The iceoryx2 subscriptions of one run and the one take loop of every
//! iceoryx2 reader of a run ([`RunSubs::take`]: [`super::IpcFeed`], the logger).

use iceoryx2::prelude::*;

use super::{FeedError, Message, Sub};
use crate::msg::{JointCommand, PlantState, Telemetry};
use crate::services::{self, Factory, Payload};

/// One run's subscriptions of `state`, `command` and `telemetry`, each if
/// taken: what an iceoryx2 reader of a run takes its messages from.
#[derive(Clone, Copy, Default)]
pub struct RunSubs<'a> {
    /// On `<prefix>/state`.
    pub state: Option<&'a Sub<PlantState>>,
    /// On `<prefix>/command`.
    pub command: Option<&'a Sub<JointCommand>>,
    /// On `<prefix>/telemetry`.
    pub telemetry: Option<&'a Sub<Telemetry>>,
}

impl RunSubs<'_> {
    /// Hands what each subscription holds to `out` (at most `cap` samples per
    /// service; states, then commands, then telemetry, each oldest first) and
    /// returns how many; never blocks. `prefix` names the services in errors.
    pub fn take(
        &self,
        prefix: &str,
        cap: usize,
        out: &mut dyn FnMut(Message),
    ) -> Result<usize, FeedError> {
        let mut n = 0;
        if let Some(s) = self.state {
            n += take_from(s, prefix, cap, &mut |m| out(Message::State(m)))?;
        }
        if let Some(s) = self.command {
            n += take_from(s, prefix, cap, &mut |m| out(Message::Command(m)))?;
        }
        if let Some(s) = self.telemetry {
            n += take_from(s, prefix, cap, &mut |m| out(Message::Telemetry(m)))?;
        }
        Ok(n)
    }
}

/// A subscriber of at most `buffer` samples (the service's largest at most);
/// a full service is told as [`FeedError::NoSlot`].
pub(super) fn subscribe<T: Payload>(
    f: &Factory<T>,
    prefix: &str,
    buffer: usize,
) -> Result<Sub<T>, FeedError> {
    let b = buffer.min(services::max_buffer(f));
    services::subscriber(f, prefix, b).map_err(|e| {
        let max = f.static_config().max_subscribers();
        if services::peers(f).1 >= max {
            FeedError::NoSlot {
                service: T::SERVICE.name(prefix),
                max,
            }
        } else {
            e.into()
        }
    })
}

/// Hands the samples `sub` holds to `out`, oldest first, at most `cap` of
/// them, and returns how many; never blocks. A failed receive is told as
/// [`FeedError::Receive`] naming `<prefix>/<service>`. The one take loop of
/// every iceoryx2 reader of a run ([`RunSubs::take`]: [`IpcFeed`], the
/// logger).
fn take_from<T: Payload + Copy>(
    sub: &Sub<T>,
    prefix: &str,
    cap: usize,
    out: &mut dyn FnMut(T),
) -> Result<usize, FeedError> {
    let mut n = 0;
    while n < cap {
        match sub.receive() {
            Ok(Some(s)) => out(*s.payload()),
            Ok(None) => break,
            Err(e) => {
                return Err(FeedError::Receive {
                    service: T::SERVICE.name(prefix),
                    detail: format!("{e:?}"),
                })
            }
        }
        n += 1;
    }
    Ok(n)
}
