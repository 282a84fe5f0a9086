"""One-off oracle: print facts about the shared OpenSim example files as OpenSim 4.6 reads them.

Run by hand (it is not a test):

    /work/main/.venv/bin/python tests/python/opensim_oracle_facts.py [DATA_DIR]

DATA_DIR defaults to ../shared/data/opensim-gait2354-subject01 beside the repository.
The Rust integration tests (tests/rust/io_formats.rs) assert the same facts, which were
also checked with awk straight from the files; this script is how they were cross-checked
against OpenSim's own readers. Nothing here reads output of rea.
"""

import json
import math
import os
import sys

import opensim as osim

osim.Logger.setLevelString("Off")  # OpenSim logs to stdout; keep stdout pure JSON

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    HERE, "..", "..", "..", "shared", "data", "opensim-gait2354-subject01")


def sto_facts(rel):
    path = os.path.join(DATA, rel)
    try:
        t = osim.TimeSeriesTable(path)
    except Exception as e:  # OpenSim refuses some files; report that as a fact too
        return {"file": rel, "error": str(e).splitlines()[0]}
    labels = list(t.getColumnLabels())
    time = list(t.getIndependentColumn())
    last = t.getRowAtIndex(t.getNumRows() - 1)
    first = t.getRowAtIndex(0)
    meta = {k: t.getTableMetaDataAsString(k) for k in t.getTableMetaDataKeys()}
    return {"file": rel, "n_rows": t.getNumRows(), "n_cols": t.getNumColumns(),
            "first_label": labels[0], "last_label": labels[-1],
            "t0": time[0], "t_end": time[-1], "first_row_first": first[0],
            "last_row_last": last[len(labels) - 1], "meta": meta}


def trc_facts(rel):
    path = os.path.join(DATA, rel)
    t = osim.TimeSeriesTableVec3(path)
    labels = list(t.getColumnLabels())
    n_missing = 0
    for i in range(t.getNumRows()):
        row = t.getRowAtIndex(i)
        for j in range(t.getNumColumns()):
            if math.isnan(row[j][0]):
                n_missing += 1
    r0 = t.getRowAtIndex(0)
    rl = t.getRowAtIndex(t.getNumRows() - 1)
    meta = {k: t.getTableMetaDataAsString(k) for k in t.getTableMetaDataKeys()}
    return {"file": rel, "n_frames": t.getNumRows(), "n_markers": len(labels),
            "first": labels[0], "last": labels[-1], "t_end": list(t.getIndependentColumn())[-1],
            "first_pos_mm": [r0[0][k] for k in range(3)],
            "last_pos_last_marker_mm": [rl[len(labels) - 1][k] for k in range(3)],
            "n_missing_marker_frames": n_missing, "meta": meta}


def external_loads_facts(rel):
    loads = osim.ExternalLoads(os.path.join(DATA, rel), True)
    out = {"file": rel, "datafile": loads.getDataFileName(), "forces": []}
    for i in range(loads.getSize()):
        f = loads.get(i)
        out["forces"].append({
            "name": f.getName(), "body": f.get_applied_to_body(),
            "force_id": f.getForceIdentifier(), "point_id": f.getPointIdentifier(),
            "torque_id": f.getTorqueIdentifier(),
            "force_in": f.get_force_expressed_in_body(),
            "point_in": f.get_point_expressed_in_body()})
    return out


def marker_set_facts(rel):
    path = os.path.join(DATA, rel)
    if rel.endswith(".osim"):
        model = osim.Model(path)  # keep the model alive while its MarkerSet is used
        ms = model.getMarkerSet()
    else:
        ms = osim.MarkerSet(path)
    m0 = ms.get(0)
    last = ms.get(ms.getSize() - 1)
    loc = last.get_location()
    return {"file": rel, "n": ms.getSize(), "first": m0.getName(),
            "first_parent": m0.getParentFrameName(),
            "last": last.getName(), "last_parent": last.getParentFrameName(),
            "last_location": [loc[0], loc[1], loc[2]]}


def ik_facts(rel):
    tool = osim.InverseKinematicsTool(os.path.join(DATA, rel), False)
    tasks = tool.getIKTaskSet()
    n_marker = n_coord = 0
    weights = {}
    for i in range(tasks.getSize()):
        task = tasks.get(i)
        if osim.IKMarkerTask.safeDownCast(task):
            n_marker += 1
        else:
            n_coord += 1
        weights[task.getName()] = task.getWeight()
    return {"file": rel, "n_marker_tasks": n_marker, "n_coordinate_tasks": n_coord,
            "t0": tool.getStartTime(), "t1": tool.getEndTime(),
            "marker_file": tool.getMarkerDataFileName(),
            "weights_sample": {k: weights[k] for k in ["Sternum", "R.ASIS", "subtalar_angle_r"]}}


def main():
    facts = []
    step = lambda x: (print("#", x, file=sys.stderr, flush=True), x)[1]
    for rel in ["subject01_walk1_ik.mot", "subject01_walk1_grf.mot"]:
        facts.append(sto_facts(step(rel)))
    out_dir = os.path.join(DATA, "opensim-outputs")
    for root, _, files in sorted(os.walk(out_dir)):
        for f in sorted(files):
            if f.endswith((".sto", ".mot")):
                facts.append(sto_facts(step(os.path.relpath(os.path.join(root, f), DATA))))
    facts += [trc_facts(step("subject01_walk1.trc")), trc_facts(step("subject01_static.trc"))]
    facts.append(external_loads_facts(step("subject01_walk1_grf.xml")))
    facts += [marker_set_facts(step("gait2354_Scale_MarkerSet.xml")),
              marker_set_facts(step("subject01_simbody.osim"))]
    facts.append(ik_facts(step("subject01_Setup_IK.xml")))
    print(json.dumps(facts, indent=1))


if __name__ == "__main__":
    main()
