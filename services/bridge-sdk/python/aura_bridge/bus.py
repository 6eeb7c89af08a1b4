"""AURA's bus, as a bridge in Python sees it (the SDK's wire layer; most bridges need only
`aura_bridge.run`): the message layouts (ctypes mirrors of the Rust
#[repr(C)] types in common/bus/src/{header,vector,messages}.rs), the service names and
settings (common/bus/src/names.rs, ports.rs), and a `Member` that joins a running group the
way every Rust module does (common/runtime/src/service.rs, node.rs).

iceoryx2 checks a payload's type name, size and alignment, never its field order: a field
out of place here is read as garbage, silently. `layouts()` reports every offset, and the
Rust test tests/tests/python_bridge.rs compares them with the Rust types.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
import time
from dataclasses import dataclass

# ---- layouts ---------------------------------------------------------------------------

BUS_VERSION = 6  # header.rs: bump with any layout change
MAX_DIM = 8  # vector.rs

# Module numbers (header.rs `Module`).
SUPERVISOR, BRIDGE, EXECUTOR, REPLANNER, OPTIMISER, SYNCHRONISER = range(6)
MODULE_NAMES = ("supervisor", "bridge", "executor", "replanner", "optimiser", "synchroniser")

MODE_APPLY, MODE_HOLD, MODE_SAFE_HOLD = 0, 1, 2  # Actuation.mode
CONTROL_STOP = 0  # RunControl.kind
UNIT_ITERATIONS, UNIT_NANOSECONDS = 0, 1  # Report.unit
WHAT_WORK, HOP_ACTUATION, WHAT_REFUSED = 0, 11, 20  # Report.what (those a bridge sends)

u32, u64, f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


class Header(ctypes.Structure):
    _fields_ = [("version", u32), ("sender", u32), ("run_id", u64), ("cycle", u64), ("stamp_ns", u64)]


class Vector(ctypes.Structure):
    _fields_ = [("dim", u32), ("_pad", u32), ("v", f64 * MAX_DIM)]

    @staticmethod
    def of(values) -> "Vector":
        vec = Vector(dim=len(values))
        vec.v[: len(values)] = list(values)
        return vec

    def values(self) -> list[float]:
        return list(self.v[: min(self.dim, MAX_DIM)])


def _named(name: str):
    """Gives a payload type the #[type_name] the Rust side registered it under."""

    def wrap(cls):
        cls.type_name = staticmethod(lambda: name)
        return cls

    return wrap


@_named("AuraActuation")
class Actuation(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("mode", u32),
        ("_pad", u32),
        ("control", Vector),
        ("duration_s", f64),
        ("end_ns", u64),
    ]


@_named("AuraPlantState")
class PlantState(ctypes.Structure):
    _fields_ = [("header", Header), ("state", Vector)]


@_named("AuraHeartbeat")
class Heartbeat(ctypes.Structure):
    _fields_ = [("header", Header), ("pid", u32), ("_pad", u32)]


@_named("AuraRunControl")
class RunControl(ctypes.Structure):
    _fields_ = [("header", Header), ("kind", u32), ("_pad", u32)]


@_named("AuraReport")
class Report(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("unit", u32),
        ("what", u32),
        ("start_ns", u64),
        ("end_ns", u64),
        ("budget", u64),
        ("done", u64),
        ("flags", u32),
        ("replan", u32),
        ("reroot_ns", u64),
        ("search_ns", u64),
        ("tree_nodes", u64),
    ]


LAYOUTS = (Header, Vector, Actuation, PlantState, Heartbeat, RunControl, Report)


def layouts() -> dict:
    """{type: {"size", "align", "fields": {field: offset}}} of every mirrored type."""
    return {
        t.__name__: {
            "size": ctypes.sizeof(t),
            "align": ctypes.alignment(t),
            "fields": {name: getattr(t, name).offset for name, _ in t._fields_},
        }
        for t in LAYOUTS
    }


# ---- services --------------------------------------------------------------------------


@dataclass(frozen=True)
class ServiceSpec:
    """names.rs `ServiceSpec`: a creator sets these, an opener requires at least these."""

    name: str
    buffer: int
    history: int = 0
    max_publishers: int = 4
    max_subscribers: int = 4


ACTUATION = ServiceSpec("aura/actuation", 4)
PLANT_STATE = ServiceSpec("aura/plant_state", 4)
REPORT = ServiceSpec("aura/report", 2048, max_publishers=12)
HEARTBEAT = ServiceSpec("aura/heartbeat", 64, max_publishers=12)
RUN_CONTROL = ServiceSpec("aura/run_control", 4, history=1, max_subscribers=12)

SERVICES = (ACTUATION, PLANT_STATE, REPORT, HEARTBEAT, RUN_CONTROL)
MAX_NODES = 32  # ports.rs: every service
EVENT_SENT, EVENT_PEER_DIED = 0, 1  # ports.rs: event ids on the service's event twin


def services() -> dict:
    """{service name: its settings} of every service a bridge uses."""
    return {s.name: {k: getattr(s, k) for k in ("buffer", "history", "max_publishers", "max_subscribers")} for s in SERVICES}


def constants() -> dict:
    """The numbers a bridge must agree on with the Rust side (for the cross-language test)."""
    names = ("BUS_VERSION", "MAX_DIM", "BRIDGE", "EXECUTOR", "SUPERVISOR", "MODE_APPLY", "MODE_HOLD",
             "MODE_SAFE_HOLD", "CONTROL_STOP", "UNIT_NANOSECONDS", "WHAT_WORK", "HOP_ACTUATION",
             "WHAT_REFUSED", "EVENT_SENT", "EVENT_PEER_DIED")
    out = {n: globals()[n] for n in names}
    out["type_names"] = {t.__name__: t.type_name() for t in LAYOUTS if hasattr(t, "type_name")}
    return out

HEARTBEAT_PERIOD_S = 0.25  # service.rs: an idle module beats at least this often


def monotonic_ns() -> int:
    """CLOCK_MONOTONIC, the clock every process of a group stamps with."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class ProtocolError(RuntimeError):
    """The bus and this process disagree (layout version, service settings): exit non-zero."""


class Member:
    """One process's membership of a running group, as `Ctx` in service.rs: its node, its
    heartbeat, report and run-control ports, and the stop/heartbeat/refusal rules."""

    def __init__(self, module: int, run_id: int, prefix: str, root: str, config_file: str | None = None):
        import iceoryx2 as iox2  # here, so that the layouts load without the bindings

        self.iox2 = iox2
        self.module, self.run_id = module, run_id
        self._ports = []  # every port, closed before the node
        config = iox2.config.from_file(iox2.FilePath.new(config_file)) if config_file else iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        config.global_cfg.root_path = iox2.Path.new(root if root.endswith("/") else root + "/")
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(MODULE_NAMES[module]))
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.HandleTerminationRequests)
            .create(iox2.ServiceType.Ipc)
        )
        self._heartbeat = self.outbox(HEARTBEAT, Heartbeat)
        self._control = self.inbox(RUN_CONTROL, RunControl)
        self._report = self.outbox(REPORT, Report)
        self._last_beat_ns = 0
        self.refused = 0
        self.waitset = None

    # Ports: a publish-subscribe service and its event twin of the same name, both with the
    # settings of ports.rs, so that whichever process comes first creates what the others open.
    def _pubsub(self, spec: ServiceSpec, t):
        iox2 = self.iox2
        return (
            self.node.service_builder(iox2.ServiceName.new(spec.name))
            .publish_subscribe(t)
            .max_publishers(spec.max_publishers)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer)
            .history_size(spec.history)
            .max_nodes(MAX_NODES)
            .open_or_create()
        )

    def _event(self, spec: ServiceSpec):
        iox2 = self.iox2
        return (
            self.node.service_builder(iox2.ServiceName.new(spec.name))
            .event()
            .max_notifiers(spec.max_publishers)
            .max_listeners(spec.max_subscribers)
            .max_nodes(MAX_NODES)
            .notifier_dead_event(iox2.EventId.new(EVENT_PEER_DIED))
            .open_or_create()
        )

    def outbox(self, spec: ServiceSpec, t) -> "Outbox":
        with _naming(spec, t):
            publisher = self._pubsub(spec, t).publisher_builder().create()
            notifier = self._event(spec).notifier_builder().create()
        self._ports += [publisher, notifier]
        return Outbox(publisher, notifier, self.iox2.EventId.new(EVENT_SENT))

    def inbox(self, spec: ServiceSpec, t) -> "Inbox":
        with _naming(spec, t):
            subscriber = self._pubsub(spec, t).subscriber_builder().buffer_size(spec.buffer).create()
            listener = self._event(spec).listener_builder().create()
        self._ports += [subscriber, listener]
        return Inbox(subscriber, listener, t)

    def close(self) -> None:
        """Releases waitset, ports and node in that order (Python's exit order is arbitrary)."""
        self._guards = []
        if self.waitset is not None:
            self.waitset.delete()
        for port in reversed(self._ports):
            port.delete()
        self._ports = []
        del self.node

    # Messages.
    def header(self, cycle: int) -> Header:
        return Header(version=BUS_VERSION, sender=self.module, run_id=self.run_id, cycle=cycle, stamp_ns=monotonic_ns())

    def heartbeat(self, cycle: int) -> None:
        self._last_beat_ns = monotonic_ns()
        self._heartbeat.send(Heartbeat(header=self.header(cycle), pid=os.getpid()))

    def keep_alive(self, cycle: int) -> None:
        """A heartbeat unless one went out within a fifth of the period (no flooding)."""
        if monotonic_ns() - self._last_beat_ns >= HEARTBEAT_PERIOD_S * 1e9 / 5:
            self.heartbeat(cycle)

    def report(self, cycle: int, what: int, start_ns: int, end_ns: int, done: int = 0, flags: int = 0) -> None:
        self._report.send(
            Report(
                header=self.header(cycle),
                unit=UNIT_NANOSECONDS,
                what=what,
                start_ns=start_ns,
                end_ns=end_ns,
                done=done,
                flags=flags,
            )
        )

    def admit(self, what: str, header: Header, senders: tuple[int, ...], why: str | None = None) -> bool:
        """Whether a received message is for this run, from `senders`, and valid (`why` is
        the body's reason to refuse it, if any). Another layout version is a protocol error:
        nothing this process reads or writes could be trusted."""
        if header.version != BUS_VERSION:
            raise ProtocolError(f"{what}: message layout version {header.version} (this bridge speaks {BUS_VERSION})")
        if header.run_id != self.run_id:
            why = f"message of run {header.run_id} (this is run {self.run_id})"
        elif header.sender not in senders:
            why = f"sent by sender {header.sender} (expected {' or '.join(MODULE_NAMES[s] for s in senders)})"
        if why is None:
            return True
        self.refuse(what, header, why)
        return False

    def refuse(self, what: str, header: Header, why: str) -> None:
        """Counts, logs (the first ten, then every thousandth) and reports a refusal."""
        self.refused += 1
        if self.refused <= 10 or self.refused % 1000 == 0:
            log(f"WARN refused {what}: {why} (refused={self.refused}, sender={header.sender})")
        now = monotonic_ns()
        # Cycle 0: a refused message's own cycle number is not to be trusted.
        self.report(0, WHAT_REFUSED, now, now, done=self.refused, flags=header.sender)

    def stop_requested(self) -> bool:
        """Whether the supervisor has ordered a stop (consumes the orders)."""
        self._control.take_events()
        stop = False
        for c in self._control.drain():
            if self.admit("a run control", c.header, (SUPERVISOR,), None if c.kind == CONTROL_STOP else f"kind = {c.kind}"):
                stop = True
        return stop

    def serve(self, inboxes, step) -> str:
        """node.rs `serve`: sleeps until input, the step's wake-up time or the heartbeat;
        calls `step()` (which returns (wake_by_ns or None, cycle)) at every wake-up. Returns
        "stopped" (the supervisor's order) or "signalled" (SIGTERM/SIGINT)."""
        iox2 = self.iox2
        self.waitset = iox2.WaitSetBuilder.new().signal_handling_mode(
            iox2.SignalHandlingMode.HandleTerminationRequests
        ).create(iox2.ServiceType.Ipc)
        self._guards = [self.waitset.attach_notification(i.listener) for i in (*inboxes, self._control)]
        self.heartbeat(0)  # every port exists: the supervisor may report us up
        wake_by, cycle = None, 0
        while True:
            timeout = HEARTBEAT_PERIOD_S
            if wake_by is not None:
                timeout = min(timeout, max(0.0, (wake_by - monotonic_ns()) * 1e-9))
            if self._sleep(timeout):
                return "signalled"
            if self.stop_requested():
                return "stopped"
            for i in inboxes:
                i.take_events()
            wake_by, cycle = step()
            self.keep_alive(cycle)

    def _sleep(self, timeout_s: float) -> bool:
        """Waits in the waitset; True on a termination request. An interrupt that is not one
        (SIGSTOP then SIGCONT) must not end the module: a zero wait tells them apart."""
        iox2 = self.iox2
        _, result = self.waitset.wait_and_process_with_timeout(iox2.Duration.from_secs_f64(timeout_s))
        if result == iox2.WaitSetRunResult.Interrupt:
            _, result = self.waitset.wait_and_process_with_timeout(iox2.Duration.from_secs_f64(0.0))
        return result == iox2.WaitSetRunResult.TerminationRequest


@contextlib.contextmanager
def _naming(spec: ServiceSpec, t):
    """Turns iceoryx2's refusal of a port (IncompatibleTypes: another layout; a setting
    below the creator's) into a ProtocolError that names the service and the type."""
    try:
        yield
    except Exception as e:
        raise ProtocolError(
            f"service {spec.name} with {t.type_name()} ({ctypes.sizeof(t)} bytes, "
            f"align {ctypes.alignment(t)}): {type(e).__name__}: {e}"
        ) from e


class Outbox:
    """Publishes fixed-size messages, then wakes the subscribers."""

    def __init__(self, publisher, notifier, sent):
        self.publisher, self.notifier, self.sent = publisher, notifier, sent

    def send(self, msg) -> None:
        self.publisher.send_copy(msg)
        self.notifier.notify_with_custom_event_id(self.sent)


class Inbox:
    """Receives fixed-size messages (copied out of shared memory); its listener wakes a waitset."""

    def __init__(self, subscriber, listener, t):
        self.subscriber, self.listener, self.t = subscriber, listener, t

    def take_events(self) -> None:
        self.listener.try_wait()

    def receive(self):
        sample = self.subscriber.receive()
        if sample is None:
            return None
        msg = self.t()
        ctypes.memmove(ctypes.byref(msg), sample.payload_ptr, ctypes.sizeof(self.t))
        sample.delete()  # give the slot back at once: a subscriber may hold only two
        return msg

    def drain(self) -> list:
        out = []
        while (m := self.receive()) is not None:
            out.append(m)
        return out


def vector_problem(field: str, v: Vector, dim: int) -> str | None:
    """vector.rs `Vector::check`: exactly `dim` finite numbers, or the reason not."""
    if v.dim != dim:
        return f"{field}: expected {dim} numbers, got dimension {v.dim}"
    for i, x in enumerate(v.v[:dim]):
        if not math.isfinite(x):
            return f"{field}: component {i} is {x}"
    return None


def log(line: str) -> None:
    """One line on stderr (the supervisor sends it to logs/<module>.log)."""
    print(line, file=sys.stderr, flush=True)
