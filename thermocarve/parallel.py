"""ParaView's parallel engine: the reconstruction split across MPI ranks.

Under ``mpiexec -n N pvbatch`` (or a pvserver of N ranks) every rank runs the same
pipeline. The scan and the silhouettes are read on every rank; the octree carving
splits the octree's first-level cubes across the ranks (rank ``r`` carves every N-th,
from the ``r``-th) and the ranks exchange the cubes they kept, so that every rank holds
the whole hull (its memory follows the surface) and extracts the same surface; the
fusion splits the views (each rank works out the visibility and samples of every N-th
view, the costly part) and the ranks exchange those samples, so that each adds them up
in view order: the temperatures are those of one rank, to the last bit. The fused mesh
is handed on by rank 0 (the others hand on an empty piece), so that the pieces
assemble to the one-rank mesh. Serial runs (plain Python, pvpython, one rank) never
import MPI.
"""
from __future__ import annotations

import numpy as np
from vtkmodules.vtkParallelCore import vtkMultiProcessController

__all__ = ["world", "carving_exchange", "samples_exchange"]


def world():
    """``(comm, rank, size)``: mpi4py's world communicator where ParaView runs on several
    ranks, else ``(None, 0, 1)``."""
    controller = vtkMultiProcessController.GetGlobalController()
    if controller is None or controller.GetNumberOfProcesses() < 2:
        return None, 0, 1
    from mpi4py import MPI  # ParaView has initialised MPI; mpi4py shares its world

    comm = MPI.COMM_WORLD
    return comm, comm.Get_rank(), comm.Get_size()


def carving_exchange(comm):
    """A ``gather(full, stats) -> (full, stats)`` for :func:`~thermocarve.filters.carving.octree_carve`:
    every rank's kept cubes joined level by level, the per-level counts added up."""

    def gather(full, stats):
        parts = comm.allgather((full, stats))
        cubes, rows = {}, {}
        for rank_full, rank_stats in parts:
            for level, c in rank_full:
                cubes.setdefault(level, []).append(c)
            for row in rank_stats:
                acc = rows.setdefault(row["level"], {k: 0 for k in row})
                for key, value in row.items():
                    acc[key] = row["level"] if key == "level" else acc[key] + value
        joined = [(level, np.concatenate(cubes[level])) for level in sorted(cubes)]
        return joined, [rows[level] for level in sorted(rows)]

    return gather


def samples_exchange(comm):
    """``(mine, exchange)`` for the fusion: ``mine(index)`` says whether this rank works
    out view ``index``; ``exchange(results)`` gives every rank's results, by view."""
    rank, size = comm.Get_rank(), comm.Get_size()

    def mine(index):
        return index % size == rank

    def exchange(results):
        merged = {}
        for part in comm.allgather(results):
            merged.update(part)
        return merged

    return mine, exchange
