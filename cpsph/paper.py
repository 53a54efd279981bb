"""The paper's published numbers, in one place (Jiang, Chen, Ren & Li, Acta Physica Sinica 66, 130201, 2017).

Pure data: the benchmark, the scaling tool and the gallery set their results beside these.
"""

# Table 1: centre error |T - T_exact| at (0.5, 0.5, 0.5), dirichlet-constant, dt = 1e-4, at TABLE1_TIMES
TABLE1_TIMES = (0.02, 0.1, 0.3, 0.5)
TABLE1 = {
    41: (0.00023, 0.00105, 0.00281, 0.00382),
    51: (0.00015, 0.00067, 0.00181, 0.00246),
    61: (0.00010, 0.00047, 0.00126, 0.00172),
    81: (0.00006, 0.00026, 0.00071, 0.00097),
    101: (0.00004, 0.00017, 0.00045, 0.00063),
}

# Tables 2-3: seconds per step of n^3 particles on CPUS processors
CPUS = (1, 2, 12, 24, 36, 60)
S_PER_STEP = {
    61: (28.963, 14.491, 2.499, 1.276, 0.946, 0.545),
    81: (68.670, 34.491, 5.910, 3.353, 2.267, 1.285),
    101: (110.985, 55.476, 9.761, 5.375, 3.342, 2.164),
}
# the first step at 81^3 (it includes an all-pairs neighbour marking), on 1 and on 60 CPUs
FIRST_STEP = {(81, 1): 3182.0, (81, 60): 58.4}


def s_per_step(n: int, cpus: int) -> float | None:
    """The paper's seconds per step at n^3 on ``cpus`` processors, or None where it gives none."""
    row = S_PER_STEP.get(n)
    return row[CPUS.index(cpus)] if row is not None and cpus in CPUS else None
