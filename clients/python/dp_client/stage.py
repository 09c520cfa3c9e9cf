"""Taking a pipeline role from Python (`dp run --exec ROLE='python3 script.py'`).

A stage follows the tick protocol of docs/protocol.md:

1. open its ports (every lossless input it is listed for must be subscribed, or the launcher's
   barrier check fails), report ``Ready`` on ``dp/status``;
2. wait for ``Start`` on ``dp/control``;
3. per tick k: wait for the waking input of tick k, read the inputs causality says are queued,
   compute, publish the output of tick k (send + notify);
4. after the last tick report ``Finished`` and wait for ``Stop``.

`Stage.run(step)` does all of it; `step(k, inputs)` returns the output payload of tick k.
"""

import json
import os
import time

from . import payloads as p
from .run import Run

#: Per role: the waking input, the other inputs (read without a wake-up once the waking one is
#: there), and the output channel. Mirrors the Rust stage driver (shared/transport/src/driver.rs) and roles (shared/pipeline/src/roles/).
ROLES = {
    "observer": {"wake": "measurement", "others": ["command", "truth"], "extra": ["gains"], "out": "estimate", "role": p.Role.OBSERVER},
    "controller": {"wake": "estimate", "others": ["truth"], "extra": [], "out": "command", "role": p.Role.CONTROLLER},
    "sensors": {"wake": "truth", "others": [], "extra": [], "out": "measurement", "role": p.Role.SENSORS},
}

#: How long the inputs of tick k that are sent before the waking one may take to be delivered
#: (a publisher delivers to its subscribers one after the other), as child::QUEUED_WAIT.
QUEUED_WAIT_S = 1.0
#: The launcher's start-up limit.
START_TIMEOUT_S = 60.0
#: After the last tick: how long to wait for Stop.
EXIT_TIMEOUT_S = 30.0


class StageError(RuntimeError):
    pass


class Stage:
    """One pipeline role taken by this process; its identity comes from the environment."""

    def __init__(self, role=None, setup=None):
        role = role or os.environ.get("DP_ROLE")
        if role not in ROLES:
            raise StageError(f"cannot take the role {role!r} (one of {', '.join(ROLES)}; start under `dp run --exec`)")
        self.role = role
        self.spec = ROLES[role]
        path = setup or os.environ.get("DP_STAGE_SETUP")
        self.setup = json.load(open(path)) if path else {}
        self.run_ = Run(node_name=f"dp-{role}-py") if not setup else Run(
            prefix=self.setup["ipc_prefix"], root=self.setup["ipc_root"], node_name=f"dp-{role}-py"
        )
        self.ticks = int(self.setup.get("ticks", 0))
        self.dt = float(self.setup.get("control_dt_s", 0.1))
        r = self.run_
        self.control = r.subscriber("control", wake=True)
        self.wake = r.subscriber(self.spec["wake"], wake=True)
        self.others = {c: r.subscriber(c, wake=False) for c in self.spec["others"]}
        self.extra = {c: r.subscriber(c, wake=False) for c in self.spec["extra"]}
        self.out = r.publisher(self.spec["out"])
        self.status_out = r.publisher("status")
        self.ack_out = r.publisher("gain-ack") if role == "observer" else None
        self.queues = {c: [] for c in self.spec["others"]}
        self.tick = 0
        self._next_report = 0.0

    def status(self, state, message):
        s = p.Status()
        s.role = self.spec["role"]
        s.pid = os.getpid()
        s.state = state
        s.tick = self.tick
        s.overruns = 0
        s.message.set(message)
        self.status_out.send(s)

    def _commands(self):
        stop = False
        for c in self.control.drain():
            if c.command == p.RunCommand.STOP:
                stop = True
        return stop

    def barrier(self):
        """Reports Ready and waits for Start (True) or Stop (False)."""
        self.status(p.ProcessState.READY, "waiting for start")
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            verdict = None
            for c in self.control.drain():
                if c.command == p.RunCommand.START and verdict is None:
                    verdict = True
                elif c.command == p.RunCommand.STOP:
                    verdict = False
            if verdict is not None:
                if verdict:
                    self.status(p.ProcessState.RUNNING, "started")
                return verdict
            self.control.wait(0.1)
        raise StageError(f"no Start from dp run within {START_TIMEOUT_S:.0f} s")

    def _await(self, channel, k):
        """The sample of tick k on a channel read without a wake-up."""
        q = self.queues[channel]
        deadline = time.monotonic() + QUEUED_WAIT_S
        while True:
            q.extend(self.others[channel].drain())
            if q:
                v = q.pop(0)
                if v.tick != k:
                    raise StageError(f"lockstep violated: expected {channel} of tick {k}, received tick {v.tick}")
                return v
            if time.monotonic() > deadline:
                raise StageError(f"lockstep violated: {self.spec['wake']} of tick {k + (channel == 'command')} arrived before {channel} of tick {k}")
            time.sleep(0.0001)

    def inputs(self, k, woke):
        """The inputs of tick k: the waking sample and the others (the observer's command is
        that of tick k − 1, None at k = 0)."""
        got = {self.spec["wake"]: woke}
        for c in self.spec["others"]:
            want = k - 1 if (self.role == "observer" and c == "command") else k
            got[c] = None if want < 0 else self._await(c, want)
        return got

    def finish(self, message, stop_seen=False):
        self.status(p.ProcessState.FINISHED, message)
        if stop_seen:
            return
        deadline = time.monotonic() + EXIT_TIMEOUT_S
        while time.monotonic() < deadline:
            if self._commands():
                return
            self.control.wait(0.1)

    def run(self, step, on_gains=None):
        """Runs the role: `step(k, inputs)` → the output payload of tick k (its `tick` is set
        here). `on_gains(update)` → (accepted, message) handles live gain updates (observer);
        without it they are refused with a message."""
        try:
            if not self.barrier():
                return self.finish("stopped before the start", True)
            k = 0
            while k < self.ticks:
                for woke in self.wake.drain():
                    if woke.tick != k:
                        raise StageError(f"lockstep violated: expected {self.spec['wake']} of tick {k}, received tick {woke.tick}")
                    self._gains(k, on_gains)
                    out = step(k, self.inputs(k, woke))
                    out.tick = k
                    out.stamp_ns = time.monotonic_ns()
                    self.out.send(out)
                    self.tick = k
                    k += 1
                    if k == self.ticks:
                        break
                for c in self.spec["others"]:
                    self.queues[c].extend(self.others[c].drain())
                if self._commands():
                    return self.finish(f"stopped at tick {k}", True)
                now = time.monotonic()
                if now >= self._next_report:
                    self._next_report = now + 1.0
                    self.status(p.ProcessState.RUNNING, f"tick {k}")
                if k < self.ticks:
                    self.wake.wait(1.0)
            self.finish(f"{self.ticks} ticks done")
        except Exception as e:
            self.status(p.ProcessState.FAILED, f"{type(e).__name__}: {e}")
            raise

    def _gains(self, k, on_gains):
        updates = self.extra["gains"].drain() if "gains" in self.extra else []
        for u in updates:
            accepted, message = (False, "this Python stage does not take live gains") if on_gains is None else on_gains(u)
            a = p.GainAck()
            a.version = u.version
            a.tick = k
            a.accepted = 1 if accepted else 0
            a.message.set(message)
            a.gains = u
            self.ack_out.send(a)
