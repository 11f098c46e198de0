"""Shared helpers of Tessera's ParaView side-by-side benchmarks (run by pvbatch).

Each script prints one line "PVBENCH {json}" on rank 0; crates/xtask/src/bench_paraview.rs
parses it. The scripts use only paraview.simple and the standard library.
"""

import json
import statistics
import sys


def args(names, optional=()):
    """The script's positional arguments by name (after the script path), as strings; the
    optional ones that are missing are left out."""
    argv = [a for a in sys.argv[1:] if not a.startswith("--")]
    if not len(names) <= len(argv) <= len(names) + len(optional):
        usage = " ".join([n.upper() for n in names] + ["[%s]" % n.upper() for n in optional])
        sys.exit("usage: pvbatch %s %s" % (sys.argv[0], usage))
    return dict(zip(list(names) + list(optional), argv))


def ranks():
    """The number of pvbatch processes (1 without MPI)."""
    from paraview import servermanager

    pm = servermanager.vtkProcessModule.GetProcessModule()
    return pm.GetNumberOfLocalPartitions()


def report(kind, mesh, seconds, **extra):
    """Prints the result line: every timed run, and the median."""
    out = {
        "schema": "tessera.paraview/1",
        "kind": kind,
        "mesh": mesh,
        "ranks": ranks(),
        "seconds": seconds,
        "median_s": statistics.median(seconds),
    }
    out.update(extra)
    print("PVBENCH " + json.dumps(out), flush=True)
