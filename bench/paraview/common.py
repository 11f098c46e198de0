"""Shared helpers of Tessera's ParaView side-by-side benchmarks (run by pvbatch).

Each script prints one line "PVBENCH {json}" on rank 0; crates/xtask/src/bench_paraview.rs
parses it. The scripts use only paraview.simple and the standard library.
"""

import json
import statistics
import sys


def args(names, options=()):
    """The script's positional arguments by name (after the script path), as strings, plus
    the `key=value` options among `options` that were given. pvbatch's own `--flags` are
    skipped. Exits with a usage line on a missing positional or an unknown option."""
    argv = [a for a in sys.argv[1:] if not a.startswith("--")]
    given = {}
    positional = []
    for a in argv:
        key, eq, value = a.partition("=")
        if eq and key in options:
            given[key] = value
        else:
            positional.append(a)
    if len(positional) != len(names):
        usage = " ".join([n.upper() for n in names] + ["[%s=...]" % o for o in options])
        sys.exit("usage: pvbatch %s %s (got %r)" % (sys.argv[0], usage, argv))
    out = dict(zip(names, positional))
    out.update(given)
    return out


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


def fail(message):
    """Stops the script with a one-line error (rank 0 prints it; mpirun ends the others)."""
    print("PVBENCH-ERROR " + message, file=sys.stderr, flush=True)
    sys.exit(1)
