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

# "physical": fly a generated copy of the aircraft that can take hac's physical uncertainty
# (docs/jsbsim.md): a point mass of PHYSICAL_SHARE of the empty weight, taken from the empty
# weight and placed at the empty CG (so the mass and the CG are unchanged until it moves), whose
# X is moved to shift the CG; and, between each surface's FCS component and the position the
# aerodynamics reads, a gain `hac/effectiveness-SURFACE` (1 until changed) and an offset
# `hac/offset-SURFACE` (0 until changed): position = gain * FCS output + offset, so that a
# surface can be made less effective (gain), or jammed at an angle (gain 0, offset the angle).
PHYSICAL_SHARE = 0.05
SURFACES = ("fcs/elevator-pos-rad", "fcs/left-aileron-pos-rad", "fcs/right-aileron-pos-rad",
            "fcs/rudder-pos-rad")
physical = None


def surface_base(surface):
    """`fcs/left-aileron-pos-rad` -> `left-aileron`."""
    return surface.split("/")[1][: -len("-pos-rad")]


def physical_copy():
    """Write the copy into a scratch directory; return (aircraft root, point mass index,
    point mass weight in lb, its X in inches, the surfaces its FCS writes)."""
    import shutil
    import tempfile
    import xml.etree.ElementTree as ET

    scratch = tempfile.mkdtemp(prefix="hac-jsbsim-")
    shutil.copytree(os.path.join(root, "aircraft", aircraft), os.path.join(scratch, aircraft))
    path = os.path.join(scratch, aircraft, aircraft + ".xml")
    tree = ET.parse(path)
    top = tree.getroot()
    mb = top.find("mass_balance")
    empty = mb.find("emptywt") if mb is not None else None
    cg = mb.find("location[@name='CG']") if mb is not None else None
    if empty is None or cg is None:
        reply({"ok": False, "kind": "request",
               "message": f"{aircraft}: no <emptywt> and CG <location> in its mass_balance"})
    to_lb = {"LBS": 1.0, "KG": 2.20462262185}[empty.get("unit", "LBS").upper()]
    to_in = {"IN": 1.0, "FT": 12.0, "M": 39.37007874}[cg.get("unit", "IN").upper()]
    empty_lb = float(empty.text) * to_lb
    weight = PHYSICAL_SHARE * empty_lb
    empty.text = repr((empty_lb - weight) / to_lb)
    xyz = [float(cg.find(a).text) * to_in for a in ("x", "y", "z")]
    index = len(mb.findall("pointmass"))
    pm = ET.SubElement(mb, "pointmass", name="hac-cg")
    ET.SubElement(pm, "weight", unit="LBS").text = repr(weight)
    loc = ET.SubElement(pm, "location", unit="IN")
    for a, v in zip(("x", "y", "z"), xyz):
        ET.SubElement(loc, a).text = repr(v)
    fcs = top.find("flight_control")
    if fcs is None:
        reply({"ok": False, "kind": "request", "message": f"{aircraft}: no <flight_control>"})
    found = []
    for channel in fcs.iter("channel"):
        for k, comp in enumerate(list(channel)):
            out = comp.find("output")
            if out is None or out.text is None or out.text.strip() not in SURFACES:
                continue
            surface = out.text.strip()
            b = surface_base(surface)
            raw, scaled = "hac/" + b + "-unscaled", "hac/" + b + "-scaled"
            out.text = raw
            gain = ET.Element("pure_gain", name="hac-effectiveness-" + b)
            ET.SubElement(gain, "input").text = raw
            ET.SubElement(gain, "gain").text = "hac/effectiveness-" + b
            ET.SubElement(gain, "output").text = scaled
            add = ET.Element("summer", name="hac-offset-" + b)
            ET.SubElement(add, "input").text = scaled
            ET.SubElement(add, "input").text = "hac/offset-" + b
            ET.SubElement(add, "output").text = surface
            at = list(channel).index(comp) + 1
            channel.insert(at, gain)
            channel.insert(at + 1, add)
            if surface not in found:
                found.append(surface)
    if not found:
        reply({"ok": False, "kind": "request",
               "message": f"{aircraft}: its FCS writes none of " + ", ".join(SURFACES)})
    for surface in found:
        for prop, value in (("effectiveness", "1"), ("offset", "0")):
            decl = ET.Element("property", value=value)
            decl.text = "hac/" + prop + "-" + surface_base(surface)
            fcs.insert(0, decl)
    tree.write(path)
    return scratch, index, weight, xyz[0], found


fdm = jsbsim.FGFDMExec(root)
fdm.set_debug_level(0)
if req.get("physical"):
    scratch, pm_index, pm_weight, pm_x, pm_surfaces = physical_copy()
    loaded = fdm.load_model_with_paths(aircraft, scratch, os.path.join(root, "engine"),
                                       os.path.join(root, "systems"))
    physical = (pm_index, pm_weight, pm_x, pm_surfaces)
    # JSBSim has read every file it needs: the copy is not left behind.
    import shutil
    shutil.rmtree(scratch, ignore_errors=True)
else:
    loaded = fdm.load_model(aircraft)
if not loaded:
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
    "metrics/cbarw-ft",
]
pm = fdm.get_property_manager()
read = {p: fdm[p] for p in props if pm.hasNode(p)}
