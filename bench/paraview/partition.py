"""ParaView's kd-tree partition: pvbatch partition.py MESH.vtu RUNS

Reads MESH.vtu (rank 0 holds it: one piece), then RUNS+1 times builds a RedistributeDataSet
filter with "Split cells" (the straddling cells are clipped, as in Tessera and the paper) into as
many partitions as ranks, and times its update plus the gathering of its data information (a
collective, so the time covers every rank's work). The first run is the warm-up.
Run it as `mpirun -np P pvbatch partition.py ...`.
"""

import time

from paraview.simple import Delete, RedistributeDataSet, XMLUnstructuredGridReader

import common

a = common.args(["mesh", "runs"])
runs = int(a["runs"])

reader = XMLUnstructuredGridReader(FileName=[a["mesh"]])
reader.UpdatePipeline()
cells_in = reader.GetDataInformation().GetNumberOfCells()

seconds = []
cells_out = 0
for i in range(runs + 1):
    f = RedistributeDataSet(Input=reader)
    f.BoundaryMode = "Split cells"
    f.NumberOfPartitions = 0  # one per rank
    t = time.perf_counter()
    f.UpdatePipeline()
    cells_out = f.GetDataInformation().GetNumberOfCells()
    dt = time.perf_counter() - t
    if i > 0:
        seconds.append(dt)
    Delete(f)

common.report("partition", a["mesh"], seconds, cells_in=cells_in, cells_out=cells_out)
