//! The Zenoh session of the bridge and of its far side: peer mode, talking to
//! the endpoints named and to nothing else.
//!
//! Zenoh's defaults would listen on every interface (`tcp/[::]:0` in peer
//! mode), announce and look for peers by UDP multicast on `224.0.0.224:7446`
//! and pass on peers it learnt of by gossip. Here `listen/endpoints` and
//! `connect/endpoints` are exactly the lists given (possibly empty),
//! `scouting/multicast/enabled` and `scouting/gossip/enabled` are `false`,
//! and the admin space stays off (its default). The keys are those of
//! zenoh-config 1.10.

use zenoh::config::EndPoint;
use zenoh::{Config, Session, Wait};

use crate::BridgeError;

/// The bridge's default listen endpoint (loopback only).
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// Checks an endpoint given on a command line: `tcp/<address>:<port>` (the
/// only transport built in), with a port.
pub fn endpoint(text: &str) -> Result<EndPoint, BridgeError> {
    let bad = |why: &str| BridgeError::Endpoint {
        endpoint: text.to_string(),
        why: why.to_string(),
    };
    let ep: EndPoint = text.parse().map_err(|e| bad(&format!("{e}")))?;
    if ep.protocol().as_str() != "tcp" {
        return Err(bad("only the tcp transport is built in"));
    }
    let addr = ep.address();
    let addr = addr.as_str();
    let port = addr.rsplit_once(':').map(|(_, p)| p);
    if port.is_none_or(|p| p.parse::<u16>().is_err()) {
        return Err(bad("no port"));
    }
    Ok(ep)
}

/// The configuration of a session that listens on `listen` and connects to
/// `connect`, exactly (each checked by [`endpoint`]), with scouting off.
pub fn config(listen: &[String], connect: &[String]) -> Result<Config, BridgeError> {
    let list = |eps: &[String]| -> Result<String, BridgeError> {
        let eps = eps
            .iter()
            .map(|e| endpoint(e).map(|ep| format!("\"{ep}\"")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(format!("[{}]", eps.join(",")))
    };
    let mut c = Config::default();
    let set = |c: &mut Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| BridgeError::zenoh(format!("config `{key}` = {value}"), e))
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "listen/endpoints", &list(listen)?)?;
    set(&mut c, "connect/endpoints", &list(connect)?)?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    // A far side started before the bridge keeps trying to connect (peer mode
    // never gives up on a connect endpoint) instead of failing.
    Ok(c)
}

/// Opens a session with [`config`].
pub fn open(listen: &[String], connect: &[String]) -> Result<Session, BridgeError> {
    let c = config(listen, connect)?;
    zenoh::open(c).wait().map_err(|e| {
        BridgeError::zenoh(
            format!(
                "cannot open a session listening on [{}] and connecting to [{}]",
                listen.join(", "),
                connect.join(", ")
            ),
            e,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_names_only_the_given_endpoints_and_scouting_is_off() {
        let c = config(&["tcp/127.0.0.1:7447".into()], &[]).expect("config");
        let get = |k: &str| c.get_json(k).expect(k);
        assert_eq!(get("listen/endpoints"), r#"["tcp/127.0.0.1:7447"]"#);
        assert_eq!(get("connect/endpoints"), "[]");
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("scouting/gossip/enabled"), "false");
        assert_eq!(get("mode"), r#""peer""#);
        let far = config(&[], &["tcp/127.0.0.1:7500".into()]).expect("config");
        assert_eq!(far.get_json("listen/endpoints").expect("listen"), "[]");
    }

    #[test]
    fn a_bad_endpoint_is_refused_naming_it_and_what_is_allowed() {
        for bad in [
            "udp/127.0.0.1:7447",
            "127.0.0.1:7447",
            "tcp/127.0.0.1",
            "quic/[::1]:1",
        ] {
            let e = endpoint(bad).expect_err(bad).to_string();
            assert!(e.contains(bad) && e.contains("tcp/<address>:<port>"), "{e}");
        }
        assert!(endpoint("tcp/[::1]:7447").is_ok());
        assert!(endpoint("tcp/localhost:7447").is_ok());
    }
}
