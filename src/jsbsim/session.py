# The start every JSBSim child of hac shares (src/jsbsim/mod.rs): load one aircraft and trim it.
# hac runs it with the Python that has the official `jsbsim` package (`./hac.sh` makes
# .venv/jsbsim), followed by what the child does with the trimmed aircraft (linearise.py for
# `hac import jsbsim`, fly.py for a lockstep flight).
#
# Reads one JSON request line on stdin and answers on the file descriptor that was stdout when it
# started: JSBSim prints banners, XML notes and trim diagnostics on stdout itself, so stdout is
# moved to stderr before jsbsim is imported, and its messages are captured with a logger to give
# a failed trim its reason.
#
# Request: {"aircraft": "B747", "altitude_ft": 20000, "vc_kts": 300} (or "mach": 0.9), with
# "dt" (s, JSBSim's step; 1/120 when absent) and what the rest of the child needs. A failure is
# answered {"ok": false, "kind": ..., "message": ...} with kind one of "no_jsbsim",
# "unknown_aircraft", "trim", "request" (and "property" from fly.py).

import json
import os
import sys

answer = os.fdopen(os.dup(1), "wb")
os.dup2(2, 1)
os.environ["JSBSIM_DEBUG"] = "0"


def say(obj):
    """One JSON line on the answer stream."""
    answer.write((json.dumps(obj, allow_nan=True) + "\n").encode())
    answer.flush()


def reply(obj):
    """The last answer: one JSON line, then exit."""
    say(obj)
    sys.exit(0)


try:
    import jsbsim
except ImportError as e:
    reply({"ok": False, "kind": "no_jsbsim", "message": str(e), "python": sys.executable})

messages = []


class Capture(jsbsim.FGLogger):
    """Collects JSBSim's log messages (the reason of a failed trim is only given there)."""

    def set_level(self, level):
        self.level, self.buf = level, []

    def file_location(self, filename, line):
        pass

    def message(self, text):
        self.buf.append(text)

    def format(self, fmt):
        pass

    def flush(self):
        text = "".join(self.buf).strip()
        if text:
            messages.append(text)


jsbsim.set_logger(Capture())

try:
    req = json.loads(sys.stdin.buffer.readline())
    aircraft = str(req["aircraft"])
    altitude = float(req["altitude_ft"])
except (ValueError, KeyError, TypeError) as e:
    reply({"ok": False, "kind": "request", "message": f"bad request: {e}"})

root = jsbsim.get_default_root_dir()
available = sorted(
    d
    for d in os.listdir(os.path.join(root, "aircraft"))
    if os.path.isfile(os.path.join(root, "aircraft", d, d + ".xml"))
)
if aircraft not in available:
    reply({"ok": False, "kind": "unknown_aircraft", "message": aircraft, "available": available})

fdm = jsbsim.FGFDMExec(root)
fdm.set_debug_level(0)
if not fdm.load_model(aircraft):
    reply({
        "ok": False,
        "kind": "unknown_aircraft",
        "message": f"{aircraft} does not load: " + "; ".join(messages[-3:]),
        "available": available,
    })
fdm.set_dt(float(req.get("dt", 1.0 / 120.0)))
fdm["ic/h-sl-ft"] = altitude
if "mach" in req:
    fdm["ic/mach"] = float(req["mach"])
else:
    fdm["ic/vc-kts"] = float(req["vc_kts"])
fdm["ic/gamma-deg"] = 0.0
fdm["ic/psi-true-deg"] = 0.0
fdm["propulsion/set-running"] = -1
fdm.run_ic()
try:
    fdm.do_trim(1)
except jsbsim.TrimFailureError:
    reasons = [m for m in messages if "trim" in m.lower() or "sorry" in m.lower()]
    reply({
        "ok": False,
        "kind": "trim",
        "message": "; ".join(reasons[-3:]) or "Trim Failed",
    })


# The trim as a person checks it (in the import's header and the flight's report).
props = [
    "velocities/vtrue-fps",
    "velocities/vc-kts",
    "velocities/mach",
    "aero/alpha-rad",
    "attitude/theta-rad",
    "position/h-sl-ft",
    "aero/qbar-psf",
    "fcs/elevator-cmd-norm",
    "fcs/pitch-trim-cmd-norm",
    "fcs/elevator-pos-rad",
    "fcs/throttle-cmd-norm",
    "inertia/weight-lbs",
    "inertia/cg-x-in",
]
pm = fdm.get_property_manager()
read = {p: fdm[p] for p in props if pm.hasNode(p)}
