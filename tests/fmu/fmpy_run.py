"""FMPy's side of tests/fmu.rs: validate an FMU and simulate it with recorded inputs.

    fmpy_run.py FMU CASE.json OUT.json

CASE.json: {"names": [input names], "time": [...], "rows": [[...], ...], "start": {name: value},
            "outputs": [output names], "nan_at": k or null}
OUT.json:  {"problems": [validate_fmu's list], "time": [...], "outputs": {name: [...]},
            "nan": {...} when nan_at is given}

With nan_at, a second run drives the FMU through FMPy's FMU2Slave by hand: the inputs of row k
with a NaN in the first one must make fmi2DoStep fail with `status` 1, and the run must go on
from the untouched state (its outputs afterwards equal the simulate_fmu run's).
"""

import json
import sys

import numpy as np
import fmpy
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu


def main():
    fmu, case_path, out_path = sys.argv[1:4]
    case = json.load(open(case_path))
    names = case["names"]
    rows = np.array(case["rows"], dtype=np.float64)
    time = np.array(case["time"], dtype=np.float64)
    dt = time[1] - time[0]
    signals = np.zeros(len(time), dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    signals["time"] = time
    for i, n in enumerate(names):
        signals[n] = rows[:, i]
    result = fmpy.simulate_fmu(
        fmu,
        stop_time=float(time[-1]) + float(dt),
        output_interval=float(dt),
        input=signals,
        start_values=case["start"],
        output=case["outputs"],
        validate=True,
    )
    out = {
        "problems": validate_fmu(fmu),
        "time": result["time"].tolist(),
        "outputs": {n: result[n].tolist() for n in case["outputs"]},
    }
    if case.get("nan_at") is not None:
        out["nan"] = nan_run(fmu, case, rows, float(dt), case["nan_at"])
    json.dump(out, open(out_path, "w"))


def nan_run(fmu, case, rows, dt, at):
    md = fmpy.read_model_description(fmu)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = fmpy.extract(fmu)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="nan")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    for name, value in case["start"].items():
        if isinstance(value, bool):
            slave.setBoolean([vrs[name]], [value])
        else:
            slave.setInteger([vrs[name]], [int(value)])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    inputs = [vrs[n] for n in case["names"]]
    u = [vrs[n] for n in case["outputs"] if n != "status"]
    outputs = []
    refused = None
    t = 0.0
    for k in range(len(rows)):
        if k == at:
            bad = list(rows[k])
            bad[0] = float("nan")
            slave.setReal(inputs, bad)
            try:
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
                refused = {"raised": False}
            except Exception as e:  # FMPy raises on fmi2Error
                refused = {"raised": True, "message": str(e),
                           "status": slave.getInteger([vrs["status"]])[0],
                           "u": slave.getReal(u)}
        slave.setReal(inputs, list(rows[k]))
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t = (k + 1) * dt
        outputs.append(slave.getReal(u))
    slave.terminate()
    slave.freeInstance()
    return {"refused": refused, "u": outputs}


if __name__ == "__main__":
    main()
