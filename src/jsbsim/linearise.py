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
