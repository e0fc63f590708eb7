"""The fnnpid contract (docs/CONTRACT.md) for Python peers, on the `iceoryx2`
package from PyPI (its version must equal the Rust crate's: 0.10.0).

* ctypes mirrors of the messages of ``shared/src/msg.rs``: same fields, same
  order, same sizes and alignment (``sizeof`` 128 / 48 / 200, alignment 8),
  and a ``type_name()`` class method returning the Rust ``#[type_name]``, so
  iceoryx2 accepts a Python and a Rust peer on the same service;
* service names under the run prefix and the settings of
  ``shared/src/services.rs`` (history, buffers, publishers, subscribers, nodes,
  safe overflow, the contract-version attribute), in :func:`open_service`;
* the user's iceoryx2 namespace of ``shared/src/namespace.rs`` (root directory
  and ``/dev/shm`` prefix, created and checked the same way), in
  :func:`iox2_config`, which :func:`create_node` uses.

Change a message in ``msg.rs`` and this file must follow (the test
``tests/tests/hardware/python.rs`` checks sizes and type names against the Rust side).
"""

import ctypes
import os
import stat
import time

import iceoryx2 as iox

#: Version of the contract; part of every type name and a service attribute.
CONTRACT_VERSION = 2
#: What contract v2 changed from v1 (``shared::msg::CHANGES_SINCE_V1``).
CHANGES_SINCE_V1 = (
    "a state reports the command the device applied over the period that produced it "
    "(`PlantState.reserved` became `applied_age`, valid with state flag APPLIED_REPORTED = 1 << 2); "
    "`Telemetry` grew from 192 to 200 bytes (`delay_measured`, `delay_used`, telemetry flag "
    "DELAY_DECLARED = 1 << 9)")
#: Attribute key carrying the contract version on every service.
VERSION_ATTRIBUTE = "fnnpid.contract_version"
#: Receive buffer of a loop's own subscription (it reads the newest sample).
LOOP_BUFFER = 2
#: A sample stamped further than this (ns) ahead of the receiver's clock is
#: "from the future" and rejected (`shared::msg::FUTURE_TOLERANCE_NS`).
FUTURE_TOLERANCE_NS = 100_000
#: `runtime.logger_buffer` default: every service's max subscriber buffer in lockstep.
DEFAULT_LOGGER_BUFFER = 16384
#: `runtime.realtime_logger_buffer` default: the same in realtime and triggered mode.
DEFAULT_REALTIME_LOGGER_BUFFER = 2048


#: Shortest period (ns) whose default connection lead is not 0
#: (``shared::scenario::LEAD_MIN_PERIOD_NS``).
LEAD_MIN_PERIOD_NS = 1_000_000
#: The kernel's PM QoS CPU-latency device (``shared::pm_qos::CPU_DMA_LATENCY``).
CPU_DMA_LATENCY = "/dev/cpu_dma_latency"


def cpu_latency_for(runtime: dict, lockstep: bool):
    """``runtime.cpu_latency_us``: the CPU-latency request (µs) a process on
    a clock holds while its loop runs, or None for none. Default 0 on a clock,
    none in lockstep; ``"off"`` turns it off (``RuntimeSpec::cpu_latency_for``)."""
    v = runtime.get("cpu_latency_us")
    if v == "off":
        return None
    if v is None:
        return None if lockstep else 0
    return int(v)


def connection_lead_ns(runtime: dict, period_ns: int) -> int:
    """``runtime.connection_lead_ns``: how long before each cycle a device
    updates its ports' connections; default 200 µs, at most a quarter period,
    for periods of 1 ms or more, else 0 (``RuntimeSpec::connection_lead_ns``)."""
    lead = runtime.get("connection_lead_ns")
    if lead is not None:
        return lead
    return min(200_000, period_ns // 4) if period_ns >= LEAD_MIN_PERIOD_NS else 0


def logger_buffer_for(runtime: dict, lockstep: bool) -> int:
    """Every service's max subscriber buffer for a run in lockstep or on a clock.

    ``runtime`` is the scenario's ``[runtime]`` table. Every process of a run
    must use the same value, or the later ones fail to open the services.
    """
    if lockstep:
        return runtime.get("logger_buffer", DEFAULT_LOGGER_BUFFER)
    return runtime.get("realtime_logger_buffer", DEFAULT_REALTIME_LOGGER_BUFFER)


class StateFlags:
    """Bits of ``PlantState.flags``."""

    FORCE_CLIPPED = 1 << 0
    SAFE_MODE = 1 << 1
    #: ``applied_age`` is set: the command applied over the period that produced the state.
    APPLIED_REPORTED = 1 << 2


class CommandFlags:
    """Bits of ``JointCommand.flags``."""

    SAFE_STOP = 1 << 0
    SATURATED = 1 << 1
    SAFE = 1 << 2
    FINAL = 1 << 3


class TelemetryFlags:
    """Bits of ``Telemetry.flags``."""

    MISS = 1 << 0
    STALE = 1 << 1
    REJECTED = 1 << 2
    SAFE_STOP = 1 << 3
    SATURATED = 1 << 4
    HOLD = 1 << 5
    SAFE = 1 << 6
    FINAL = 1 << 7
    SKIPPED = 1 << 8
    #: ``delay_used`` is the declared delay (the device reported none).
    DELAY_DECLARED = 1 << 9


class _Message(ctypes.Structure):
    """A message of the contract: its ``type_name()`` is the Rust
    ``#[type_name]``, ``fnnpid.<Name>.v<CONTRACT_VERSION>``."""

    @classmethod
    def type_name(cls) -> str:
        return f"fnnpid.{cls.__name__}.v{CONTRACT_VERSION}"


class PlantState(_Message):
    """Plant (or hardware) state at the start of one tick; 128 bytes."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("q", ctypes.c_double * 2),
        ("dq", ctypes.c_double * 2),
        ("ee", ctypes.c_double * 2),
        ("ee_vel", ctypes.c_double * 2),
        ("force", ctypes.c_double * 2),
        ("f_n", ctypes.c_double),
        ("penetration", ctypes.c_double),
        ("flags", ctypes.c_uint32),
        # tick minus the tick of the command applied over the period that
        # produced this state; with StateFlags.APPLIED_REPORTED only, else 0.
        ("applied_age", ctypes.c_uint32),
    ]


class JointCommand(_Message):
    """Joint torque command answering one state; 48 bytes."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("tau", ctypes.c_double * 2),
        ("state_stamp_ns", ctypes.c_uint64),
        ("flags", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]


class Telemetry(_Message):
    """Per-tick controller telemetry; 200 bytes."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("state_tick", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("x_ref", ctypes.c_double * 2),
        ("x_cmd", ctypes.c_double * 2),
        ("f_ref", ctypes.c_double),
        ("gains_position", ctypes.c_double * 3),
        ("gains_force", ctypes.c_double * 3),
        ("tau", ctypes.c_double * 2),
        ("lateness_ns", ctypes.c_int64),
        ("compute_ns", ctypes.c_uint64),
        ("cycle_ns", ctypes.c_uint64),
        ("state_age_ns", ctypes.c_uint64),
        ("misses", ctypes.c_uint64),
        ("stale", ctypes.c_uint64),
        ("rejected", ctypes.c_uint64),
        ("consecutive_misses", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("delay_measured", ctypes.c_uint32),
        ("delay_used", ctypes.c_uint32),
    ]


#: service suffix -> (payload type, history)
SERVICES = {
    "state": (PlantState, 1),
    "command": (JointCommand, 0),
    "telemetry": (Telemetry, 0),
}


def service_name(prefix: str, suffix: str) -> str:
    """``<prefix>/<suffix>``."""
    return f"{prefix}/{suffix}"


def validate_prefix(prefix: str) -> None:
    """1 to 64 characters of A-Z a-z 0-9 _ - (as the Rust side)."""
    ok = 1 <= len(prefix) <= 64 and all(c.isascii() and (c.isalnum() or c in "_-") for c in prefix)
    if not ok:
        raise ValueError(
            f"invalid prefix `{prefix}`: must be 1 to 64 characters of A-Z, a-z, 0-9, `_` or `-`"
        )


def now_ns() -> int:
    """CLOCK_MONOTONIC in ns: the contract's time base (``time.monotonic_ns``)."""
    return time.monotonic_ns()


def sleep_until(deadline_ns: int, now_ns=now_ns, sleep=time.sleep) -> bool:
    """Sleeps until CLOCK_MONOTONIC reaches ``deadline_ns``, or returns at once
    if it has passed; True when it slept. Reads the clock once: a check and a
    second read could hand ``time.sleep`` a negative length, which it refuses
    (a Python plant died of that under load). ``now_ns`` and ``sleep`` are
    parameters for the tests."""
    ahead = deadline_ns - now_ns()
    if ahead <= 0:
        return False
    sleep(ahead / 1e9)
    return True


#: Environment variable naming an iceoryx2 config file used as it is.
CONFIG_ENV = "FNNPID_IOX2_CONFIG"
#: Environment variable naming the iceoryx2 root (the prefix stays per user).
ROOT_ENV = "FNNPID_IOX2_ROOT"
#: Longest root path accepted, in bytes (``shared::namespace::MAX_ROOT_LEN``).
MAX_ROOT_LEN = 128


class NamespaceError(Exception):
    """The user's iceoryx2 root or config is refused (the message says why)."""


def user_prefix(euid: int) -> str:
    """The ``/dev/shm`` name prefix of user ``euid``: ``iox2_u<euid>_``."""
    return f"iox2_u{euid}_"


def _absolute(var: str, value: str) -> str:
    if not value.startswith("/"):
        raise NamespaceError(f"{var}=`{value}`: must be an absolute path")
    root = value.rstrip("/") + "/"
    if root == "/":
        raise NamespaceError(f"{var}=`{value}`: must not be `/`")
    if len(root.encode()) > MAX_ROOT_LEN:
        raise NamespaceError(f"{var}=`{value}`: longer than {MAX_ROOT_LEN} bytes")
    return root


def _default_root(xdg, euid: int):
    """``$XDG_RUNTIME_DIR/iceoryx2/`` when private to ``euid``, else ``/tmp/iceoryx2-<euid>/``."""
    if xdg and xdg.startswith("/"):
        try:
            st = os.lstat(xdg)
            if stat.S_ISDIR(st.st_mode) and st.st_uid == euid and st.st_mode & 0o077 == 0:
                return xdg.rstrip("/") + "/iceoryx2/", "XDG_RUNTIME_DIR"
        except OSError:
            pass
    return f"/tmp/iceoryx2-{euid}/", "the per-user default"


def _unsafe(root: str, euid: int):
    """Why ``root`` is not a safe root for ``euid`` (None: it is), after
    creating it 0700 when missing (``shared::namespace::private_dir``)."""
    path = root.rstrip("/")
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except FileNotFoundError:
        return "cannot create it: its parent directory does not exist"
    except OSError as e:
        return f"cannot create it: {e}"
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        return f"it is a symbolic link (to `{os.readlink(path)}`): whoever made it decides where the files go"
    if not stat.S_ISDIR(st.st_mode):
        return "it is not a directory"
    if st.st_uid != euid:
        return f"it belongs to uid {st.st_uid}, not to this user (uid {euid})"
    if st.st_mode & 0o022:
        return (f"it is writable by its group or by others (mode {st.st_mode & 0o7777:04o}): "
                "anyone could replace its files")
    a = os.path.realpath(os.path.dirname(path))
    while True:
        st = os.stat(a)
        if st.st_uid not in (0, euid):
            why = f"belongs to uid {st.st_uid}"
        elif st.st_mode & 0o022 and not st.st_mode & 0o1000:
            why = (f"is writable by its group or by others without the sticky bit "
                   f"(mode {st.st_mode & 0o7777:04o})")
        else:
            why = None
        if why:
            return f"`{a}` above it {why}: another user could replace the root"
        if a == "/":
            return None
        a = os.path.dirname(a)


def iox2_config(env=None, euid=None):
    """The iceoryx2 ``Config`` every node of a run uses (docs/CONTRACT.md,
    "The iceoryx2 namespace"): the file named by ``FNNPID_IOX2_CONFIG`` as it
    is, else iceoryx2's defaults with the prefix ``iox2_u<euid>_`` and the root
    ``FNNPID_IOX2_ROOT``, else ``$XDG_RUNTIME_DIR/iceoryx2/`` (when that is a
    0700 directory of the user), else ``/tmp/iceoryx2-<euid>/``. The root is
    created 0700 when missing and refused (:class:`NamespaceError`) when it is
    a symbolic link, another user's, writable by others, or replaceable."""
    env = os.environ if env is None else env
    euid = os.geteuid() if euid is None else euid
    file, root = env.get(CONFIG_ENV) or None, env.get(ROOT_ENV) or None
    if file and root:
        raise NamespaceError(f"{CONFIG_ENV} and {ROOT_ENV} are both set: set one "
                             "(a config file gives its own root-path and prefix)")
    if file:
        try:
            cfg = iox.config.from_file(iox.FilePath.new(file))
        except Exception as e:  # the binding raises its own error types
            raise NamespaceError(f"cannot load the iceoryx2 config file `{file}` ({CONFIG_ENV}): {e}")
        root = cfg.global_cfg.root_path.to_string()
        try:
            _absolute(CONFIG_ENV, root)
        except NamespaceError as e:
            raise NamespaceError(f"cannot load the iceoryx2 config file `{file}` ({CONFIG_ENV}): "
                                 f"its global.root-path: {e}")
        origin, fix = f"{CONFIG_ENV}={file}", "point the file's global.root-path at a directory of yours"
    else:
        if root:
            root, origin = _absolute(ROOT_ENV, root), ROOT_ENV
            fix = f"set {ROOT_ENV} to a directory of yours"
        else:
            root, origin = _default_root(env.get("XDG_RUNTIME_DIR"), euid)
            fix = (f"remove it (it is not this user's to use: as its owner, or root) or set "
                   f"{ROOT_ENV} to a directory of yours")
        cfg = iox.config.default()
        cfg.global_cfg.root_path = iox.Path.new(root)
        cfg.global_cfg.prefix = iox.FileName.new(user_prefix(euid))
    why = _unsafe(root, euid)
    if why:
        raise NamespaceError(
            f"the iceoryx2 root `{root}` (from {origin}) is refused: {why}; {fix} "
            '(docs/CONTRACT.md, "The iceoryx2 namespace")')
    return cfg


def create_node(name: str):
    """An iceoryx2 node in the user's namespace (:func:`iox2_config`); signals
    are left to the process (as the Rust peers)."""
    return (
        iox.NodeBuilder.new()
        .name(iox.NodeName.new(name))
        .config(iox2_config())
        .signal_handling_mode(iox.SignalHandlingMode.Disabled)
        .create(iox.ServiceType.Ipc)
    )


class ContractError(Exception):
    """A service of the run exists with another contract version or layout."""


def _describe_existing(name: str) -> str:
    """What the existing service ``name`` was created with (payload type name,
    contract version attribute), as far as the binding shows it: its details
    are only printable, so they are read from that text."""
    import re

    try:
        d = str(iox.Service.details(iox.ServiceName.new(name), iox2_config(),
                                     iox.MessagingPattern.PublishSubscribe, iox.ServiceType.Ipc))
    except Exception as e:  # the binding raises its own error types
        return f"(cannot read: {e})"
    payload = re.search(r'payload: TypeDetail \{.*?type_name: [^{]*\{[^}]*data: "([^"]*)"', d, re.S)
    version = re.search(re.escape(VERSION_ATTRIBUTE) + r'".*?value: StaticString<\d+> \{[^}]*data: "([^"]*)"',
                        d, re.S)
    return (f"`{payload.group(1) if payload else '?'}`, contract version attribute "
            f"{version.group(1) if version else 'none'}")


def open_service(node, prefix: str, suffix: str, logger_buffer: int = DEFAULT_LOGGER_BUFFER):
    """Opens (or creates) ``<prefix>/<suffix>`` with the settings every peer uses.
    A service made by a peer of another contract version or layout raises
    :class:`ContractError` naming this side's type name and version and what to do."""
    validate_prefix(prefix)
    payload, history = SERVICES[suffix]
    verifier = iox.AttributeVerifier.new().require(
        iox.AttributeKey.new(VERSION_ATTRIBUTE), iox.AttributeValue.new(str(CONTRACT_VERSION))
    )
    try:
        return (
            node.service_builder(iox.ServiceName.new(service_name(prefix, suffix)))
            .publish_subscribe(payload)
            .max_publishers(1)
            .max_subscribers(4)
            .max_nodes(8)
            .history_size(history)
            .subscriber_max_buffer_size(max(logger_buffer, LOOP_BUFFER))
            .enable_safe_overflow(True)
            .open_or_create_with_attributes(verifier)
        )
    except Exception as e:  # the binding raises its own error types
        if "Incompatible" not in repr(e) and "Incompatible" not in str(e):
            raise
        name = service_name(prefix, suffix)
        raise ContractError(
            f"service `{name}` exists with another payload type: a peer of another contract version "
            f"or layout (this peer: `{payload.type_name()}`, contract v{CONTRACT_VERSION}; the service "
            f"has: {_describe_existing(name)}); every process of a run must speak one contract "
            f"version: update the older peer (v2: {CHANGES_SINCE_V1}), docs/CONTRACT.md") from e


def peers(service):
    """(publishers, subscribers) now connected to a service."""
    d = service.dynamic_config
    return d.number_of_publishers, d.number_of_subscribers
