# Trim and linearise one JSBSim aircraft for `hac import jsbsim` (src/jsbsim/mod.rs).
#
# Run by hac as a child process with the Python that has the official `jsbsim` package
# (`./hac.sh` makes .venv/jsbsim). Reads one JSON request on stdin, writes one JSON answer on
# the file descriptor that was stdout when it started: JSBSim prints banners, XML notes and trim
# diagnostics on stdout itself, so stdout is moved to stderr before jsbsim is imported, and its
# messages are captured with a logger to give a failed trim its reason.
#
# Request: {"aircraft": "B747", "altitude_ft": 20000, "vc_kts": 300} (or "mach": 0.9).
# Answer: {"ok": true, ...} with the trim, the linearisation (A, B, C, D and the names and
# units of its states and inputs) and the properties read, or {"ok": false, "kind": ..., "message":
# ...} with kind one of "no_jsbsim", "unknown_aircraft", "trim", "request".

import json
import os
import sys

answer = os.fdopen(os.dup(1), "w")
os.dup2(2, 1)
os.environ["JSBSIM_DEBUG"] = "0"


def reply(obj):
    answer.write(json.dumps(obj, allow_nan=True))
    answer.write("\n")
    answer.flush()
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
    req = json.loads(sys.stdin.read())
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
fdm.set_dt(1.0 / 120.0)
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

# Components with dynamics in the FCS's pitch channels: FGLinearization runs the FCS statically,
# so these are missing from A and B, and the method assumes nothing between command and surface.
DYNAMIC = {"pid", "integrator", "lag_filter", "lead_lag_filter", "washout_filter",
           "second_order_filter", "kinematic", "actuator"}
fcs_dynamics = []
try:
    import xml.etree.ElementTree as ET

    tree = ET.parse(os.path.join(root, "aircraft", aircraft, aircraft + ".xml"))
    for block in list(tree.getroot().iter("flight_control")) + list(tree.getroot().iter("system")):
        for channel in block.iter("channel"):
            cname = channel.get("name", "")
            if not any(w in cname.lower() for w in ("pitch", "elev", "longitudinal")):
                continue
            for comp in channel:
                if comp.tag in DYNAMIC:
                    fcs_dynamics.append({"channel": cname, "type": comp.tag, "name": comp.get("name", "")})
except (OSError, ET.ParseError) as e:
    fcs_dynamics.append({"channel": "?", "type": "unreadable", "name": str(e)})

lin = jsbsim.FGLinearization(fdm)
A, B, C, D = lin.state_space


def rows(m):
    return [[float(v) for v in r] for r in m]


reply({
    "ok": True,
    "jsbsim": jsbsim.__version__,
    "aircraft": aircraft,
    "properties": read,
    "fcs_dynamics": fcs_dynamics,
    "x_names": list(lin.x_names),
    "x_units": list(lin.x_units),
    "u_names": list(lin.u_names),
    "u_units": list(lin.u_units),
    "x0": [float(v) for v in lin.x0],
    "u0": [float(v) for v in lin.u0],
    "A": rows(A),
    "B": rows(B),
    "C": rows(C),
    "D": rows(D),
})
