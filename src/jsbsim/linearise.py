# Linearise the aircraft trimmed by session.py for `hac import jsbsim` (src/jsbsim/mod.rs).
# Answer: {"ok": true, ...} with the trim, the linearisation (A, B, C, D and the names and units
# of its states and inputs) and the properties read.


# Components with dynamics in the FCS's pitch, roll and yaw channels (each with the axis it
# belongs to): FGLinearization runs the FCS statically,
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
            low = cname.lower()
            if any(w in low for w in ("pitch", "elev", "longitudinal")):
                axis = "longitudinal"
            elif any(w in low for w in ("roll", "yaw", "aileron", "rudder", "lateral")):
                axis = "lateral"
            else:
                continue
            for comp in channel:
                if comp.tag in DYNAMIC:
                    fcs_dynamics.append({"channel": cname, "type": comp.tag,
                                         "name": comp.get("name", ""), "axis": axis})
except (OSError, ET.ParseError) as e:
    fcs_dynamics.append({"channel": "?", "type": "unreadable", "name": str(e)})

# The FCS's clip of each command: a summer that takes a `*-cmd-norm` property as an input and
# clips its sum (<clipto>), as the B747's and the c172p's "Pitch Trim Sum" clip the command plus
# the trim at +-1. With the other inputs (and the command itself) at their trim values this is
# the command's range about trim, the `actuator` limits the import writes.
fcs_clips = []
try:
    for block in list(tree.getroot().iter("flight_control")) + list(tree.getroot().iter("system")):
        for channel in block.iter("channel"):
            for comp in channel:
                clip = comp.find("clipto")
                if comp.tag != "summer" or clip is None:
                    continue
                try:
                    lo, hi = float(clip.findtext("min")), float(clip.findtext("max"))
                    bias = float(comp.findtext("bias") or 0.0)
                    ins = [(i.text or "").strip() for i in comp.findall("input")]
                    terms = [(-1.0 if q.startswith("-") else 1.0, q.lstrip("-")) for q in ins]
                    at_trim = sum(sg * float(fdm[q]) for sg, q in terms) + bias
                except (TypeError, ValueError, KeyError):
                    continue
                for sg, q in terms:
                    if not q.endswith("-cmd-norm"):
                        continue
                    # sum = at_trim + sg * u, within [lo, hi]
                    a, b = (lo - at_trim) / sg, (hi - at_trim) / sg
                    fcs_clips.append({"property": q, "min": min(a, b), "max": max(a, b),
                                      "component": comp.get("name", ""),
                                      "channel": channel.get("name", "")})
except NameError:
    pass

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
    "fcs_clips": fcs_clips,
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
