# Fly the aircraft trimmed by session.py in lockstep with hac's controller (src/jsbsim/lockstep.rs).
#
# Request fields beyond session.py's: "inputs" (properties hac writes, e.g.
# fcs/elevator-cmd-norm), "outputs" (properties hac reads), "steps" (JSBSim steps per controller
# sample), and "physical" (fly the copy session.py makes, for physical uncertainty). First
# answer, one JSON line: {"ok": true, "jsbsim": version, "inputs": [values at the trim],
# "outputs": [values at the trim], "properties": {...}}, or a failure (kind "property": a
# property the aircraft does not have, or an input it cannot write).
#
# Then frames, little-endian f64, no pacing: hac writes one value per input (absolute property
# values), the child writes them, runs JSBSim `steps` times and answers one value per output
# read after the last step. End of stdin ends the flight. A run is deterministic: a fresh
# FGFDMExec, the same trim, the same sequence of frames give the same answers bit for bit.

import struct

try:
    inputs = [str(p) for p in req["inputs"]]
    outputs = [str(p) for p in req["outputs"]]
    steps = int(req["steps"])
    if steps < 1:
        raise ValueError("steps must be at least 1")
except (ValueError, KeyError, TypeError) as e:
    reply({"ok": False, "kind": "request", "message": f"bad request: {e}"})

missing = [p for p in inputs + outputs if not pm.hasNode(p)]
if missing:
    reply({"ok": False, "kind": "property", "message": f"{aircraft} has no property "
           + ", ".join(missing), "missing": missing})
read_only = [p for p in inputs if not pm.get_node(p).get_attribute(jsbsim.Attribute.WRITE)]
if read_only:
    reply({"ok": False, "kind": "property", "message": f"{aircraft}: cannot write "
           + ", ".join(read_only) + " (read-only)", "missing": []})

in_nodes = [pm.get_node(p) for p in inputs]
out_nodes = [pm.get_node(p) for p in outputs]
say({
    "ok": True,
    "jsbsim": jsbsim.__version__,
    "aircraft": aircraft,
    "properties": read,
    "inputs": [n.get_double_value() for n in in_nodes],
    "outputs": [n.get_double_value() for n in out_nodes],
    "surfaces": physical[3] if physical else [],
})

# With "physical", each frame carries nine more values after the inputs: the gain of each of
# SURFACES (1 nominal), the offset of each (0 nominal, rad), and the CG shift aft in inches
# (0 nominal), applied when they change; a surface the FCS does not write is left alone.
extra = 9 if physical else 0
frame_in = struct.Struct("<%dd" % (len(inputs) + extra))
applied = (1.0,) * 4 + (0.0,) * 5
frame_out = struct.Struct("<%dd" % len(outputs))
stdin = sys.stdin.buffer
while True:
    data = stdin.read(frame_in.size)
    if len(data) < frame_in.size:
        break
    values = frame_in.unpack(data)
    for node, value in zip(in_nodes, values):
        node.set_double_value(value)
    if extra and values[-9:] != applied:
        applied = values[-9:]
        index, weight, x0, found = physical
        for k, surface in enumerate(SURFACES):
            if surface in found:
                fdm["hac/effectiveness-" + surface_base(surface)] = applied[k]
                fdm["hac/offset-" + surface_base(surface)] = applied[4 + k]
        # The CG moves by weight * dx / total weight: the mass moves by shift * total / weight.
        total = fdm["inertia/weight-lbs"]
        fdm["inertia/pointmass-location-X-inches[%d]" % index] = x0 + applied[8] * total / weight
    for _ in range(steps):
        fdm.run()
    answer.write(frame_out.pack(*[n.get_double_value() for n in out_nodes]))
    answer.flush()
